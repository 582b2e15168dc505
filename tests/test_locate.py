"""edgelbp.locate: window pooling, distances, the region, on real and generated meshes."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numba
import numpy as np
import plyfile
import pymeshlab
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import edgelbp
from edgelbp.errors import ParameterError
from edgelbp.io import load_mesh
from edgelbp.locate import (
    code_evidence,
    cut_region,
    otsu_threshold,
    pool_windows,
    signal_ratio,
    signal_score,
    window_mean,
)
from edgelbp.synthetic import grid_mesh, icosphere

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
ROOT = Path(__file__).resolve().parents[1]


def _two_patterns(v: np.ndarray, inside: np.ndarray, period: float) -> np.ndarray:
    """Stripes outside ``inside``, checks inside (a signal in [0, 100])."""
    stripes = np.sin(2 * np.pi * v[:, 0] / period) > 0
    checks = (np.sin(2 * np.pi * v[:, 0] / period) > 0) ^ (np.sin(2 * np.pi * v[:, 1] / period) > 0)
    return 100.0 * np.where(inside, checks, stripes)


def _auc(score: np.ndarray, truth: np.ndarray) -> float:
    from scipy.stats import rankdata

    r = rankdata(score)
    p, n = truth.sum(), (~truth).sum()
    return float((r[truth].sum() - p * (p + 1) / 2) / (p * n))


def _brute_windows(v, f, labels, admissible, nbins, window):
    """Windows by definition: the connected piece of the in-ball vertex graph holding v."""
    e = np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    out = np.zeros((len(v), labels.shape[1], nbins), np.int64)
    for i in range(len(v)):
        inside = np.linalg.norm(v - v[i], axis=1) < window
        keep = e[inside[e[:, 0]] & inside[e[:, 1]]]
        g = coo_matrix((np.ones(len(keep)), (keep[:, 0], keep[:, 1])), (len(v), len(v)))
        _, comp = connected_components(g, directed=False)
        members = np.flatnonzero((comp == comp[i]) & inside & admissible)
        for k in range(labels.shape[1]):
            out[i, k] = np.bincount(labels[members, k], minlength=nbins)
    return out


def test_pooled_counts_are_the_windows_by_definition():
    v, f = icosphere(3)  # 642 vertices
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 6, size=(len(v), 2))
    admissible = rng.random(len(v)) > 0.2
    counts, n_in = pool_windows(v, f, labels, admissible, 6, 0.35)
    expected = _brute_windows(v, f, labels, admissible, 6, 0.35)
    np.testing.assert_array_equal(counts, expected)
    np.testing.assert_array_equal(n_in, expected[:, 0].sum(axis=1))
    assert 5 < n_in.mean() < 200  # windows are neither single vertices nor the whole sphere


def test_no_pooling_across_a_thin_gap_between_two_sheets():
    # Two parallel grids 0.3 window apart (the ball about a vertex reaches the other sheet).
    v1, f1 = grid_mesh(30, 30)
    v2 = v1 + np.array([0.0, 0.0, 0.6])
    v = np.vstack([v1, v2])
    f = np.vstack([f1, f1 + len(v1)])
    labels = np.zeros((len(v), 1), np.int64)
    labels[len(v1) :] = 1  # the other sheet's label
    counts, n_in = pool_windows(v, f, labels, np.ones(len(v), bool), 2, 2.0)
    assert (counts[: len(v1), 0, 1] == 0).all() and (counts[len(v1) :, 0, 0] == 0).all()
    alone, n_alone = pool_windows(v1, f1, labels[: len(v1)], np.ones(len(v1), bool), 2, 2.0)
    np.testing.assert_array_equal(n_in[: len(v1)], n_alone)
    # Joined along one edge, the sheets do share windows near the seam (the test can fail).
    seam = np.column_stack([np.arange(30), np.arange(30) + len(v1), np.arange(1, 31)])
    counts_joined, _ = pool_windows(
        v, np.vstack([f, seam[:-1]]), labels, np.ones(len(v), bool), 2, 2.0
    )
    assert counts_joined[: len(v1), 0, 1].max() > 0


@pytest.fixture(scope="module")
def cap_sphere():
    v, f = icosphere(5)  # 10,242 vertices, edge ~0.024
    cap = v[:, 2] > 0.3
    h = _two_patterns(v, cap, 0.25)
    query = edgelbp.describe(v, f, h=_two_patterns(v, np.ones(len(v), bool), 0.25), radius=0.1)
    return v, f, h, cap, query


def test_locate_finds_a_cap_of_another_pattern(cap_sphere):
    v, f, h, cap, query = cap_sphere
    # Stripes and checks of one black and one white share their tones: the default weighs
    # them by how well they separate the region, next to nothing here (AUC 0.92 at full weight).
    for rule, weight in (("background", 1.0), ("background", 0), ("otsu", 1.0)):
        res = edgelbp.locate(
            v, f, query, h=h, radius=None, window=0.25, rule=rule, signal_weight=weight
        )
        ok = np.isfinite(res.distance)
        assert ok.all()
        assert _auc(-res.score, cap) > 0.95
        iou = (res.region & cap).sum() / (res.region | cap).sum()
        assert iou > 0.7
        assert res.parameters["window"] == 0.25 and res.radius == 0.1
    assert res.threshold == otsu_threshold(res.distance) and res.background is None
    assert np.array_equal(res.score, res.distance)


def test_background_rule_is_the_nearer_of_query_and_background(cap_sphere):
    # By definition: score = d(w, q) - d(w, b), b the code histogram of the vertices outside
    # the region, region = score <= Otsu's threshold of the score (a fixed point); smooth=0,
    # signal_weight=0: the score is not averaged over the windows, nor the tones added.
    v, f, h, cap, query = cap_sphere
    res = edgelbp.locate(
        v, f, query, h=h, radius=None, window=0.25, smooth=0, signal_weight=0, rule="background"
    )
    assert res.threshold_rule == "background" and res.smooth == 0.0
    outside = res.codes.admissible & ~res.region
    b = np.stack([np.bincount(res.codes.values[outside, k], minlength=16) for k in range(5)])
    # A fixed point up to a 2-cycle of Otsu's cut: b is the histogram outside the region, to
    # within the few vertices the cut flips (the whole mesh's histogram is 0.2 away).
    assert np.abs(res.background - b / outside.sum()).sum(axis=1).max() < 0.01
    counts, n_in = pool_windows(v, f, res.codes.values, res.codes.admissible, 16, 0.25)
    pooled = counts / n_in[:, None, None]
    to_b = edgelbp.distance_matrix(pooled, others=[res.background])[:, 0]
    np.testing.assert_allclose(res.score, res.distance - to_b, atol=1e-9)
    assert res.threshold == otsu_threshold(res.score)
    np.testing.assert_array_equal(res.region, res.score <= res.threshold)
    assert not res.region[~cap].all() and res.region[cap].mean() > 0.9


def test_default_score_is_the_raw_score_averaged_over_each_window(cap_sphere):
    v, f, h, cap, query = cap_sphere
    kw = {"radius": None, "window": 0.25, "signal_weight": 0, "rule": "background"}
    raw = edgelbp.locate(v, f, query, h=h, smooth=0, **kw)
    res = edgelbp.locate(v, f, query, h=h, **kw)
    assert res.smooth == 0.25 and res.parameters["smooth"] == 0.25
    np.testing.assert_array_equal(res.distance, raw.distance)
    # By definition, at a few vertices: the mean of the raw score over the window (a ball on
    # a sphere: connected).
    for i in (0, 100, 5000, 10000):
        inside = np.linalg.norm(v - v[i], axis=1) < 0.25
        assert res.score[i] == pytest.approx(np.nanmean(raw.score[inside]), abs=1e-12)
    np.testing.assert_array_equal(res.score, window_mean(v, f, raw.score, 0.25))
    assert res.threshold == otsu_threshold(res.score)
    np.testing.assert_array_equal(res.region, res.score <= res.threshold)
    # Averaging steadies the score: fewer isolated vertices out of the cap are in the region.
    iou = [(r.region & cap).sum() / (r.region | cap).sum() for r in (raw, res)]
    assert iou[1] >= iou[0] - 0.005 and iou[1] > 0.8
    with pytest.raises(ParameterError, match="smooth must be a length >= 0"):
        edgelbp.locate(v, f, query, h=h, radius=None, window=0.25, smooth=-1.0)


def test_tones_learned_on_the_mesh_join_the_default_score(cap_sphere):
    # By definition: the averaged code score minus its cut over its spread, minus the window
    # mean of the signal's log-likelihood ratio (region against rest) over its spread, times
    # min(1, 2 x the tones' Fisher separation of the region over the codes').
    v, f, _, cap, query = cap_sphere
    # The cap is checked and brighter (60/100 against 0/100 outside): tones tell it too.
    h = _two_patterns(v, cap, 0.25) * np.where(cap, 0.4, 1.0) + np.where(cap, 60.0, 0.0)
    kw = {"radius": None, "window": 0.25, "rule": "background"}
    codes = edgelbp.locate(v, f, query, h=h, signal_weight=0, **kw)
    res = edgelbp.locate(v, f, query, h=h, **kw)
    assert res.signal_weight == 1.0 and codes.signal_weight == 0.0
    tones = signal_score(edgelbp.topology(v, f), h, codes.region, 0.25)
    spread = np.nanstd(codes.score), np.nanstd(tones)

    def separation(x):
        a, b = x[codes.region], x[~codes.region]
        return abs(a.mean() - b.mean()) / np.sqrt(0.5 * (a.var() + b.var()))

    weight = min(1.0, 2 * separation(tones) / separation(codes.score))
    assert 0.1 < weight  # the tones tell the cap here
    expected = (codes.score - codes.threshold) / spread[0] - weight * tones / spread[1]
    np.testing.assert_allclose(res.score, expected, rtol=0, atol=1e-12)
    assert res.threshold == otsu_threshold(res.score)
    assert _auc(-res.score, cap) > _auc(-codes.score, cap) > 0.9
    with pytest.raises(ParameterError, match="signal_weight must be a finite number >= 0"):
        edgelbp.locate(v, f, query, h=h, radius=None, window=0.25, signal_weight=-1)


def test_query_of_two_radii_pools_both(cap_sphere):
    v, f, h, cap, _ = cap_sphere
    whole = _two_patterns(v, np.ones(len(v), bool), 0.25)
    query = edgelbp.describe(v, f, h=whole, radius=[0.05, 0.1])
    res = edgelbp.locate(
        v, f, query, h=h, radius=None, window=0.25, metric="emd", signal_weight=0, rule="background"
    )
    assert res.radii == (0.05, 0.1) and res.radius == 0.1 and res.background.shape == (10, 16)
    assert _auc(-res.score, cap) > 0.95
    # The distance of a window is that of the two-radius descriptor of its vertices, each
    # radius counted over its own admissible vertices.
    i = int(np.flatnonzero(cap)[0])
    inside = np.linalg.norm(v - v[i], axis=1) < 0.25
    stacked = []
    for r in (0.05, 0.1):
        codes = edgelbp.edge_lbp(v, f, h, r)
        stacked.append(edgelbp.histogram_matrix(codes.values, inside & codes.admissible, 15))
    d = edgelbp.distance(query, np.vstack(stacked), "emd")
    assert res.distance[i] == pytest.approx(d, abs=1e-12)
    # Per-label admissibility in pool_windows is each label's own pooling (a sphere has every
    # vertex admissible at both radii: take out some at the larger one).
    a = edgelbp.edge_lbp(v, f, h, 0.05)
    b_adm = res.codes.admissible & (np.random.default_rng(0).random(len(v)) > 0.3)
    both, n_both = pool_windows(
        v, f, np.hstack([a.values, res.codes.values]),
        np.repeat(np.stack([a.admissible, b_adm], 1), 5, axis=1), 16, 0.25,
    )  # fmt: skip
    for part, codes, adm in (
        (both[:, :5], a.values, a.admissible),
        (both[:, 5:], res.codes.values, b_adm),
    ):
        np.testing.assert_array_equal(part, pool_windows(v, f, codes, adm, 16, 0.25)[0])
    np.testing.assert_array_equal(n_both, both[:, 5].sum(axis=1))  # the fewer: b's


def _potts_energy(unary, edges, beta, x):
    """E(x) of cut_region's docstring, for labellings x (..., n) of bool."""
    cost = np.where(x, np.maximum(-unary, 0), np.maximum(unary, 0)).sum(axis=-1)
    return cost + beta * (x[..., edges[:, 0]] != x[..., edges[:, 1]]).sum(axis=-1)


def test_cut_region_is_the_least_potts_energy():
    # Every labelling of a 4 x 4 grid (2^16): the cut's energy is the least of them all.
    v, f = grid_mesh(4, 4)
    edges = edgelbp.topology(v, f).edges
    every = ((np.arange(2**16)[:, None] >> np.arange(16)) & 1).astype(bool)
    rng = np.random.default_rng(3)
    for beta in (0.0, 0.3, 1.0, 5.0):
        unary = rng.normal(0.2, 1.0, len(v))
        region = cut_region(v, f, unary, beta)
        least = _potts_energy(unary, edges, beta, every).min()
        assert _potts_energy(unary, edges, beta, region) == pytest.approx(least, rel=1e-6)
        if beta == 0:
            np.testing.assert_array_equal(region, unary > 0)
    # A strong Potts weight takes all or nothing, by the sign of the total evidence.
    strong = cut_region(v, f, unary, 100.0)
    assert (strong.all() or not strong.any()) and strong[0] == (unary.sum() > 0)


def test_cut_never_crosses_a_thin_gap_between_two_sheets():
    # Two parallel grids 0.6 apart, far nearer than the cut's reach: strong evidence for the
    # region on one sheet, slight evidence against on the other. Sharing no edge, the other
    # sheet keeps its own labelling (out); joined along a seam, the Potts term pulls it in
    # (cutting 29 seam edges costs more than the slight evidence), so the test can fail.
    v1, f1 = grid_mesh(30, 30)
    v = np.vstack([v1, v1 + np.array([0.0, 0.0, 0.6])])
    f = np.vstack([f1, f1 + len(v1)])
    unary = np.r_[np.full(len(v1), 1.0), np.full(len(v1), -0.01)]
    apart = cut_region(v, f, unary, 10.0)
    assert apart[: len(v1)].all() and not apart[len(v1) :].any()
    seam = np.column_stack([np.arange(30), np.arange(30) + len(v1), np.arange(1, 31)])
    joined = cut_region(v, np.vstack([f, seam[:-1]]), unary, 10.0)
    assert joined.all()


def test_cut_rule_by_definition(cap_sphere):
    # From the 'background' rule's score, region and threshold: the per-vertex evidence (codes
    # query against background, tones region against rest), averaged over cut_smooth, plus
    # cut_window_weight x the margin below the threshold, labelled by cut_region.
    v, f, _, cap, query = cap_sphere
    h = _two_patterns(v, cap, 0.25) * np.where(cap, 0.4, 1.0) + np.where(cap, 60.0, 0.0)
    base = edgelbp.locate(v, f, query, h=h, radius=None, window=0.25, rule="background")
    res = edgelbp.locate(v, f, query, h=h, radius=None, window=0.25)  # the default
    assert res.threshold_rule == "cut" and res.threshold == 0.0
    assert (res.beta, res.cut_smooth, res.cut_window_weight) == (3.0, 0.05, 0.25)
    assert res.parameters["beta"] == 3.0 and base.parameters["beta"] == 0.0
    np.testing.assert_array_equal(res.distance, base.distance)
    codes = res.codes
    evidence = code_evidence(codes.values, codes.admissible[:, None], query, ~base.region, 16)
    evidence = evidence + signal_ratio(h, base.region)
    smoothed = window_mean(v, f, evidence, 0.05)
    # In units of its noise: the standard deviation in the region and in the rest, pooled.
    scored = np.isfinite(base.score)
    inside, outside = smoothed[scored & base.region], smoothed[scored & ~base.region]
    noise = np.sqrt((inside.var() + outside.var()) / 2)
    assert 0 < noise < np.std(smoothed[scored])  # the region's separation is not noise
    margin = base.threshold - base.score
    # The region: the cut of the evidence plus a quarter of the margin; the score (a ranking,
    # no Potts term): the evidence plus 1.5 margins.
    unary = smoothed / noise + 0.25 * margin
    np.testing.assert_array_equal(res.region, cut_region(v, f, unary, 3.0))
    np.testing.assert_allclose(res.score, -(smoothed / noise + 1.5 * margin), rtol=0, atol=1e-12)
    # By definition, at one vertex: the log-likelihood ratio of its own codes.
    q = (query.matrix + 1e-3) / (query.matrix + 1e-3).sum(axis=1, keepdims=True)
    outside = codes.admissible & ~base.region
    b = np.stack([np.bincount(codes.values[outside, k], minlength=16) + 1.0 for k in range(5)])
    b /= b.sum(axis=1, keepdims=True)
    i = 7
    expected = sum(np.log(q[k, codes.values[i, k]] / b[k, codes.values[i, k]]) for k in range(5))
    assert evidence[i] - signal_ratio(h, base.region)[i] == pytest.approx(expected, abs=1e-12)
    # The cut holds the cap, as well as the windows' cut at least.
    ious = [(r.region & cap).sum() / (r.region | cap).sum() for r in (base, res)]
    assert ious[1] > 0.9 and ious[1] >= ious[0] - 0.01


def test_cut_rule_parameters_are_checked(cap_sphere):
    v, f, h, _, query = cap_sphere
    for kwargs, message in (
        ({"beta": -1.0}, "beta must be a finite number >= 0"),
        ({"beta": np.nan}, "beta must be a finite number >= 0"),
        ({"beta": "2"}, "beta must be a finite number >= 0"),
        ({"cut_smooth": -0.1}, "cut_smooth must be a length >= 0"),
        ({"cut_smooth": np.nan}, "cut_smooth must be a length >= 0"),
        ({"cut_window_weight": np.inf}, "cut_window_weight must be a finite number >= 0"),
    ):
        with pytest.raises(ParameterError, match=re.escape(message)):
            edgelbp.locate(v, f, query, h=h, radius=None, window=0.25, rule="cut", **kwargs)
    with pytest.raises(ParameterError, match="beta must be"):
        cut_region(v, f, np.zeros(len(v)), -0.5)
    with pytest.raises(ParameterError, match="unary must have shape"):
        cut_region(v, f, np.zeros(3), 1.0)
    codes = np.zeros((len(v), 5), np.int64)
    with pytest.raises(ParameterError, match=re.escape("the query has (3, 16) histograms")):
        code_evidence(codes, np.ones(len(v), bool), query.matrix[:3], np.ones(len(v), bool), 16)


def test_distance_is_the_descriptor_distance_of_the_window(cap_sphere):
    v, f, h, cap, query = cap_sphere
    res = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, metric="emd")
    i = int(np.flatnonzero(cap)[0])
    inside = np.linalg.norm(v - v[i], axis=1) < 0.25  # a convex cap: the ball is connected
    window = inside & res.codes.admissible
    d = edgelbp.histogram_matrix(res.codes.values, window, 15)
    assert res.distance[i] == pytest.approx(edgelbp.distance(query, d, "emd"), abs=1e-12)


def test_identical_for_any_thread_count(cap_sphere):
    v, f, h, _, query = cap_sphere
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one.distance, many.distance)
    np.testing.assert_array_equal(one.window_count, many.window_count)


def test_cut_rule_identical_for_thread_counts_1_and_2(cap_sphere):
    v, f, h, _, query = cap_sphere
    before = numba.get_num_threads()
    runs = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            runs.append(edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, rule="cut"))
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(runs[0].score, runs[1].score)
    np.testing.assert_array_equal(runs[0].region, runs[1].region)
    assert 0 < runs[0].region.sum() < len(v)


def test_too_few_vertices_give_nan_and_stay_outside(cap_sphere):
    v, f, h, _, query = cap_sphere
    res = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, min_vertices=10**6)
    assert np.isnan(res.distance).all() and not res.region.any()
    small = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.05)
    assert (np.isnan(small.distance) == (small.window_count < 64)).all()
    assert np.isnan(small.distance).any()


def test_queries_of_other_parameters_are_refused(cap_sphere):
    v, f, h, _, query = cap_sphere
    with pytest.raises(ParameterError, match="rings=5"):
        edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, rings=4)
    with pytest.raises(ParameterError, match="radius 0.1"):
        edgelbp.locate(v, f, query, h=h, radius=0.2, window=0.25)
    with pytest.raises(ParameterError, match="signal"):
        edgelbp.locate(v, f, query, colors=np.ones((len(v), 3)), radius=0.1, window=0.25)
    with pytest.raises(ParameterError, match="Descriptor"):
        edgelbp.locate(v, f, query.matrix, h=h, radius=0.1, window=0.25)
    with pytest.raises(ParameterError, match="window"):
        edgelbp.locate(v, f, query, h=h, radius=0.1, window=-1)
    with pytest.raises(ParameterError, match="rule must be one of"):
        edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, rule="kmeans")
    with pytest.raises(ParameterError, match="threshold must be a finite distance"):
        edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, threshold="otsu")
    # A descriptor locate cannot pool: three channels.
    rgb = np.random.default_rng(0).random((len(v), 3))
    other = edgelbp.describe(v, f, colors=rgb, radius=0.1, signal="lab")
    with pytest.raises(ParameterError, match=re.escape("channels=['L', 'a', 'b']")):
        edgelbp.locate(v, f, other, h=h, radius=0.1, window=0.25)


def test_a_riu2_query_pools_riu2_bins(cap_sphere):
    # Each window is binned as describe(codes='riu2') bins a mesh: P + 2 bins, the last for
    # the rings whose pattern is not uniform.
    v, f, h, cap, _ = cap_sphere
    whole = _two_patterns(v, np.ones(len(v), bool), 0.25)
    query = edgelbp.describe(v, f, h=whole, radius=0.1, codes="riu2")
    assert query.matrix.shape == (5, 17) and query.matrix[:, 16].max() > 0
    res = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, metric="emd", rule="otsu")
    i = int(np.flatnonzero(cap)[0])
    inside = np.linalg.norm(v - v[i], axis=1) < 0.25  # a convex cap: the ball is connected
    keep = np.flatnonzero(inside & res.codes.admissible)
    values, trans = res.codes.values[keep], res.codes.transitions[keep]
    bins = np.where(trans <= 2, values, 16)
    d = np.stack([np.bincount(bins[:, k], minlength=17) for k in range(5)]) / len(keep)
    assert res.distance[i] == pytest.approx(edgelbp.distance(query, d, "emd"), abs=1e-12)
    for rule in ("background", "cut"):
        found = edgelbp.locate(v, f, query, h=h, radius=0.1, window=0.25, rule=rule)
        assert _auc(-found.score, cap) > 0.95
        assert (found.region & cap).sum() / (found.region | cap).sum() > 0.7


def test_otsu_splits_two_modes():
    rng = np.random.default_rng(1)
    x = np.r_[rng.normal(0.1, 0.01, 500), rng.normal(0.5, 0.02, 300), np.nan]
    t = otsu_threshold(x)
    assert (x[:500] <= t).all() and (x[500:800] > t).all()
    gap = (x[:500].max(), x[500:800].min())
    assert abs(t - 0.5 * sum(gap)) < 0.1 * (gap[1] - gap[0])  # the middle of the gap
    assert otsu_threshold([np.nan]) != otsu_threshold([np.nan])  # NaN
    assert otsu_threshold([0.3, 0.3]) == 0.3


def test_otsu_of_values_apart_by_rounding_only():
    # Too few representable steps between them for 256 bins: numpy's histogram refuses them
    # ("Too many bins for data range"), so a near-constant score made locate fail.
    one = np.nextafter(1.0, 2.0)
    assert otsu_threshold([1.0, one, np.nextafter(one, 2.0), 1.0]) == np.nextafter(one, 2.0)
    assert otsu_threshold([1.0, 1.0 + 1e-12]) < 1.0 + 1e-12  # still split when bins can be made


def test_locate_on_a_uniformly_coloured_sample_mesh():
    # bone.ply has one colour: every window's distance to its own descriptor is the same up to
    # rounding, so there is nothing to split and every vertex with a distance is in the region.
    mesh = load_mesh(SAMPLES / "bone.ply")
    v, f, c = mesh.vertices, mesh.faces, mesh.colors
    r = 0.04 * float(np.linalg.norm(np.ptp(v, axis=0)))
    q = edgelbp.describe(v, f, c, radius=r)
    res = edgelbp.locate(v, f, q, c, radius=r, window=3.75 * r)
    has = np.isfinite(res.distance)
    assert has.any() and np.array_equal(res.region, has)


def test_pymeshlab_bunny_half_and_half():
    mesh = load_mesh(SAMPLES / "bunny.obj")
    v, f = mesh.vertices, mesh.faces
    scale = np.ptp(v, axis=0).max()
    inside = v[:, 0] > np.median(v[:, 0])
    period = 0.08 * scale
    h = _two_patterns(v, inside, period)
    query = edgelbp.describe(
        v, f, h=_two_patterns(v, np.ones(len(v), bool), period), radius=0.03 * scale
    )
    res = edgelbp.locate(v, f, query, h=h, radius=0.03 * scale, window=0.08 * scale)
    ok = np.isfinite(res.distance)
    assert ok.mean() > 0.9
    assert _auc(-res.score[ok], inside[ok]) > 0.9
    old = edgelbp.locate(v, f, query, h=h, radius=0.03 * scale, window=0.08 * scale, rule="otsu")
    assert _auc(-old.distance[ok], inside[ok]) > 0.9
    # The two-model region is the half the query describes, and no worse than Otsu's.
    iou = (res.region & inside).sum() / (res.region | inside).sum()
    assert iou > 0.8
    assert iou >= (old.region & inside).sum() / (old.region | inside).sum() - 0.02


def _generator():
    spec = importlib.util.spec_from_file_location(
        "gen", ROOT / "scripts" / "make_pattern_dataset.py"
    )
    gen = importlib.util.module_from_spec(spec)
    sys.modules["gen"] = gen  # dataclasses look their module up
    spec.loader.exec_module(gen)
    return gen


def _tiny_set(tmp_path_factory, variant: str):
    out = tmp_path_factory.mktemp(f"two_{variant}")
    meta = _generator().make_two_pattern_dataset(
        out, size="tiny", variant=variant, vertices=3000, progress=False
    )
    return out, meta


@pytest.fixture(scope="module")
def two_tiny(tmp_path_factory):
    return _tiny_set(tmp_path_factory, "bw")


@pytest.fixture(scope="module")
def two_photo(tmp_path_factory):
    return _tiny_set(tmp_path_factory, "photo")


def test_each_step_of_the_default_helps_on_photograph_patterns(two_photo):
    # One radius, the raw two-model score (the rule before); + the codes of R/2 and the score
    # averaged over the window; + the tones learned on the mesh (the default). Measured on
    # this set: AUC 0.864, 0.905, 0.945; IoU 0.499, 0.598, 0.683.
    from scipy.stats import rankdata

    out, meta = two_photo
    steps = {
        "before": ([0.04], {"smooth": 0, "signal_weight": 0, "rule": "background"}),
        "codes": ([0.02, 0.04], {"signal_weight": 0, "rule": "background"}),
        "default": ([0.02, 0.04], {"rule": "background"}),
    }
    scores = {k: [] for k in steps}
    for m in meta["models"]:
        mesh, sample = load_mesh(out / m["file"]), load_mesh(out / m["query"])
        truth = np.asarray(plyfile.PlyData.read(str(out / m["file"]))["vertex"]["truth"]) > 0
        for name, (radii, kwargs) in steps.items():
            q = edgelbp.describe(sample.vertices, sample.faces, colors=sample.colors, radius=radii)
            res = edgelbp.locate(
                mesh.vertices, mesh.faces, q, colors=mesh.colors, radius=None, window=0.15,
                **kwargs,
            )  # fmt: skip
            assert res.radii == tuple(radii)
            ok = np.isfinite(res.score)
            r, t = rankdata(-res.score[ok]), truth[ok]
            auc = (r[t].sum() - t.sum() * (t.sum() + 1) / 2) / (t.sum() * (~t).sum())
            scores[name].append((auc, (res.region & truth).sum() / (res.region | truth).sum()))
    auc, iou = ({k: np.mean(scores[k], axis=0)[j] for k in steps} for j in (0, 1))
    assert auc["default"] > auc["codes"] + 0.02 and auc["codes"] > auc["before"] + 0.02
    assert iou["default"] > iou["codes"] + 0.04 and iou["codes"] > iou["before"] + 0.04
    assert auc["default"] > 0.9 and iou["default"] > 0.6


def test_cut_rule_beats_otsu_on_photograph_patterns(two_photo):
    # Generated two-pattern meshes of 3,000 vertices: the cut's region against Otsu's cut of
    # the distances (measured: mean IoU 0.715 against 0.290; rule 'background' 0.683).
    out, meta = two_photo
    ious = {"otsu": [], "background": [], "cut": []}
    for m in meta["models"]:
        mesh, sample = load_mesh(out / m["file"]), load_mesh(out / m["query"])
        truth = np.asarray(plyfile.PlyData.read(str(out / m["file"]))["vertex"]["truth"]) > 0
        q = edgelbp.describe(
            sample.vertices, sample.faces, colors=sample.colors, radius=[0.02, 0.04]
        )
        for rule in ious:
            res = edgelbp.locate(
                mesh.vertices, mesh.faces, q, colors=mesh.colors, radius=None, window=0.15,
                rule=rule,
            )  # fmt: skip
            ious[rule].append((res.region & truth).sum() / (res.region | truth).sum())
    iou = {k: float(np.mean(x)) for k, x in ious.items()}
    assert iou["cut"] > iou["otsu"] + 0.25
    assert iou["cut"] > iou["background"] and iou["cut"] > 0.65


def test_two_pattern_dataset_truth_and_queries(two_tiny):
    out, meta = two_tiny
    assert len(meta["models"]) == 4
    kinds = {m["query_kind"] for m in meta["models"]}
    assert kinds == {"model", "fragment"}
    fractions = []
    for m in meta["models"]:
        data = plyfile.PlyData.read(str(out / m["file"]))
        truth = np.asarray(data["vertex"]["truth"])
        assert set(np.unique(truth)) == {0, 1}
        fractions.append(m["region_fraction"])
        assert m["class"] != m["outer"]
        query = load_mesh(out / m["query"])
        full = load_mesh(out / m["file"])
        if m["query_kind"] == "fragment":
            assert query.n_vertices < 0.5 * full.n_vertices  # a piece, not the model
    assert len(set(fractions)) == 4 and 0.1 < min(fractions) and max(fractions) < 0.5


def test_two_pattern_dataset_is_reproducible(two_tiny, tmp_path):
    out, meta = two_tiny
    _generator().make_two_pattern_dataset(
        tmp_path, size="tiny", variant="bw", vertices=3000, progress=False
    )
    for m in meta["models"]:
        assert (tmp_path / m["file"]).read_bytes() == (out / m["file"]).read_bytes()
        assert (tmp_path / m["query"]).read_bytes() == (out / m["query"]).read_bytes()


def test_experiment_script_on_the_tiny_set(two_tiny, tmp_path):
    import json
    import subprocess

    out, _ = two_tiny
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_localisation_experiment.py"), str(out),
         "-o", str(tmp_path), "--tag", "t", "--pictures", "1", "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "t-metrics.json").read_text())
    assert len(result["models"]) == 4
    for row in result["models"]:
        for method in ("edgelbp", "edgelbp_cut", "edgelbp_otsu", "baseline"):
            assert 0.0 <= row[method]["auc"] <= 1.0 and 0.0 <= row[method]["iou"] <= 1.0
    assert (tmp_path / f"t-{result['models'][0]['name']}.png").stat().st_size > 1000
    # On black-and-white patterns edgeLBP finds the region, and better than L* histograms.
    means = result["means"]["all"]
    assert means["edgelbp"]["auc"] > 0.7
    assert means["edgelbp"]["auc"] > means["baseline"]["auc"] + 0.1
    # The two-model rule (the default) ranks and cuts better than Otsu on the distance alone
    # (measured 0.92 / 0.61 against 0.86 / 0.53 on this set).
    assert means["edgelbp"]["auc"] > means["edgelbp_otsu"]["auc"] + 0.03
    assert means["edgelbp"]["iou"] > means["edgelbp_otsu"]["iou"] + 0.03
    assert {"pick half", "test half"} <= set(result["means"])


def test_a_mesh_without_admissible_vertices_is_refused_with_its_cause():
    # A triangle soup (every face its own vertices): no ring closes, so there is nothing to
    # pool; the error names the cause instead of returning a map of NaN.
    from edgelbp.errors import NoAdmissibleVertexError

    v, f = icosphere(3)
    h = np.random.default_rng(0).random(len(v))
    query = edgelbp.describe(v, f, h=h, radius=[0.15, 0.3])
    soup_v, soup_f = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    with pytest.raises(NoAdmissibleVertexError, match="merge them first"):
        edgelbp.locate(soup_v, soup_f, query, h=h[f].ravel(), radius=0.3, window=0.8)


def test_a_three_channel_signal_is_refused_naming_the_signal_not_the_query(tmp_path):
    # was: the pattern filter described its query with signal='lab', then locate said "the
    # query has channels=['L', 'a', 'b'] ... describe the query with a one-channel signal"
    import edgelbp.plugin as plugin

    airplane = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "colored_airplane.ply"
    mesh = load_mesh(airplane)
    query = edgelbp.describe(mesh.vertices, mesh.faces, mesh.colors, radius=0.1)
    with pytest.raises(ParameterError, match=r"signal 'lab' has 3 channels \(L, a, b\)"):
        edgelbp.locate(
            mesh.vertices, mesh.faces, query, mesh.colors, radius=0.1, window=0.3, signal="lab"
        )
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(airplane))
    ms.load_new_mesh(str(airplane))
    window = pymeshlab.PercentageValue(15)
    quality = ms.current_mesh().vertex_scalar_array().copy()
    with pytest.raises(plugin.FilterError, match="use 'lightness'"):
        ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(
            query=0, signal="lab", window=window
        )
    assert np.array_equal(ms.current_mesh().vertex_scalar_array(), quality)  # nothing written
    step = ("compute_scalar_by_edgelbp_pattern_distance_per_vertex", {"query": 0, "signal": "lab"})
    script = plugin.save_filter_script([step], tmp_path / "locate.mlx")
    with pytest.raises(plugin.ScriptError, match=r"locate\.mlx:\d+: .*signal 'lab' has 3"):
        plugin.apply_filter_script(ms, script)


def test_an_interrupt_stops_the_pooling_between_chunks(interrupt):
    # was: one kernel call pooled 65,536 windows, so Ctrl-C waited for all of them on most
    # meshes; now it acts after the chunk of 16,384 being pooled
    import os
    import signal

    from edgelbp import synthetic
    from edgelbp.locate import _POOL_CHUNK

    v, f = synthetic.torus(3.0, 1.0, 300, 200)  # 60,000 vertices: 4 chunks
    h = np.sin(5 * v[:, 0]) * np.cos(3 * v[:, 1])
    radius = 2 * edgelbp.mean_edge_length(v, f)
    codes = edgelbp.edge_lbp(v, f, h, radius, rings=3)
    pooled = []

    def chunks(iterable, **kwargs):
        for i, item in enumerate(iterable):
            if i == 1:  # "Ctrl-C" once the first chunk is pooled
                os.kill(os.getpid(), signal.SIGUSR1)
            pooled.append(item)
            yield item

    with pytest.raises(interrupt):
        pool_windows(v, f, codes.values, codes.admissible, 16, 2 * radius, progress=chunks)
    assert len(v) > 3 * _POOL_CHUNK and len(pooled) < 3, pooled

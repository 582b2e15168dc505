"""Property-based checks of edge_lbp over random small meshes and random signals.

Meshes: jittered grids (jitter large enough to fold triangles), random subsets of the faces of
a small icosphere (boundaries, islands, bow-tie vertices), with random faces flipped. Signals:
continuous noise, small integers (many exact ties) or constants. Whatever comes in, edge_lbp
must not crash, and its output must be self-consistent.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edgelbp.mesh import mean_edge_length
from edgelbp.rings import Reason, edge_lbp
from edgelbp.synthetic import grid_mesh, icosphere

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def meshes(draw):
    kind = draw(st.sampled_from(["grid", "icosphere"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    if kind == "grid":
        rows, cols = draw(st.integers(3, 9)), draw(st.integers(3, 9))
        v, f = grid_mesh(rows, cols, diagonal=draw(st.sampled_from(["alternate", "same"])))
        v = v.copy()
        v[:, :2] += draw(st.sampled_from([0.0, 0.1, 0.3, 0.45])) * rng.uniform(-1, 1, (len(v), 2))
        v[:, 2] += draw(st.sampled_from([0.0, 0.2, 1.0])) * rng.normal(size=len(v))
    else:
        v, f = icosphere(draw(st.integers(1, 2)))
        v = v * (1.0 + draw(st.sampled_from([0.0, 0.05, 0.2])) * rng.normal(size=len(v)))[:, None]
        keep = rng.uniform(size=len(f)) < draw(st.sampled_from([0.3, 0.7, 0.9, 1.0]))
        keep[rng.integers(len(f))] = True
        f = f[keep]
    flip = rng.uniform(size=len(f)) < draw(st.sampled_from([0.0, 0.0, 0.1, 0.5]))
    f = np.where(flip[:, None], f[:, ::-1], f)
    return v, np.ascontiguousarray(f)


@st.composite
def problems(draw):
    v, f = draw(meshes())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["continuous", "integers", "constant"]))
    if kind == "continuous":
        h = rng.normal(size=len(v)) + np.sin(3 * v[:, 0])
    elif kind == "integers":
        h = rng.integers(0, draw(st.integers(2, 4)), size=len(v)).astype(np.float64)
    else:
        h = np.full(len(v), draw(st.floats(-1e3, 1e3)))
    radius = draw(st.floats(0.3, 4.0)) * mean_edge_length(v, f)
    params = {
        "rings": draw(st.integers(1, 5)),
        "samples": draw(st.integers(3, 20)),
        "hole_tolerance": draw(st.sampled_from([0.0, 0.5, 1.0])),
    }
    return v, f, h, kind, radius, params


def _check_consistent(res, v, f, radius, rings, samples):
    n = len(v)
    assert res.values.shape == (n, rings) and res.values.dtype == np.int16
    assert res.transitions.shape == (n, rings) and res.transitions.dtype == np.int16
    assert res.admissible.shape == (n,) and res.admissible.dtype == bool
    assert res.reason.shape == (n,) and res.reason.dtype == np.int8
    assert np.all(np.isin(res.reason, [r.value for r in Reason]))
    assert np.array_equal(res.admissible, res.reason == Reason.ADMISSIBLE)
    assert np.allclose(res.radii, radius * np.arange(1, rings + 1) / rings)
    assert res.samples == samples
    ok = res.admissible
    values, trans = res.values[ok], res.transitions[ok]
    assert np.all((values >= 0) & (values <= samples))
    assert np.all(res.values[~ok] == -1) and np.all(res.transitions[~ok] == -1)
    # Circular transitions: even, at most P, at most twice the smaller run count, and zero
    # exactly when all bits agree.
    assert np.all(trans % 2 == 0) and np.all((trans >= 0) & (trans <= samples))
    assert np.all(trans <= 2 * np.minimum(values, samples - values))
    assert np.array_equal(trans == 0, (values == 0) | (values == samples))
    # The start point lies on the largest ring; NaN where there is none.
    assert np.all(np.isfinite(res.start[ok]))
    assert np.allclose(np.linalg.norm(res.start[ok] - v[ok], axis=1), radius, rtol=1e-9)
    assert np.all(np.isnan(res.start[~ok]))
    unreferenced = ~np.isin(np.arange(n), f)
    assert np.all(res.reason[unreferenced] == Reason.UNREFERENCED)
    assert not np.any(res.reason[~unreferenced] == Reason.UNREFERENCED)


def _same(a, b):
    for name in ("values", "transitions", "admissible", "reason"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@SETTINGS
@given(problems())
def test_random_meshes_and_signals(problem):
    v, f, h, kind, radius, params = problem
    res = edge_lbp(v, f, h, radius, **params)
    _check_consistent(res, v, f, radius, params["rings"], params["samples"])
    if kind == "constant":
        assert np.all(res.values[res.admissible] == 0)

    # Exact invariances, whatever the ties: flipping every face (normals reverse, the ring is
    # walked the other way, the samples are the same set), doubling h, and doubling the mesh
    # with the radius (powers of two scale every intermediate result exactly).
    _same(res, edge_lbp(v, f[:, ::-1].copy(), h, radius, **params))
    _same(res, edge_lbp(v, f, 2.0 * h, radius, **params))
    _same(res, edge_lbp(2.0 * v, f, h, 2.0 * radius, **params))


@SETTINGS
@given(problems(), st.integers(0, 2**32 - 1))
def test_random_reindexing(problem, seed):
    """Renumbering vertices and faces changes nothing when h has no ties (with ties, the
    start point's last tie-break is an index, so the numbering may legitimately matter)."""
    v, f, h, kind, radius, params = problem
    rng = np.random.default_rng(seed)
    if kind != "continuous":
        h = rng.normal(size=len(v))
    res = edge_lbp(v, f, h, radius, **params)
    perm = rng.permutation(len(v))
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(v))
    faces = inverse[f][rng.permutation(len(f))]
    shift = rng.integers(0, 3, size=len(faces))
    faces = np.take_along_axis(faces, (np.arange(3)[None, :] + shift[:, None]) % 3, axis=1)
    other = edge_lbp(v[perm], faces, h[perm], radius, **params)
    assert np.array_equal(res.values[perm], other.values)
    assert np.array_equal(res.transitions[perm], other.transitions)
    assert np.array_equal(res.reason[perm], other.reason)

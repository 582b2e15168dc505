"""meshLBP: ordered ring facets (sizes, order, growth) and values worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp.baselines.meshlbp import describe_meshlbp, facet_signal, mesh_lbp, ordered_rings
from edgelbp.errors import NoAdmissibleVertexError, ParameterError, SignalError
from edgelbp.synthetic import grid_mesh, icosphere

# A valence-6 grid: every cell (col i, row j) is split along the same diagonal into
# T1 = (a, b, e) and T2 = (a, e, d), with a = (i, j), b = (i + 1, j), d = (i, j + 1),
# e = (i + 1, j + 1); grid_mesh stores T1 of cell (i, j) at 2 (j (W - 1) + i) and T2 after it.
H = W = 20


def _t1(i, j, w=W):
    return 2 * (j * (w - 1) + i)


def _t2(i, j, w=W):
    return _t1(i, j, w) + 1


@pytest.fixture(scope="module")
def grid():
    return grid_mesh(H, W, diagonal="same")


def _share_vertex(faces, f, g):
    return len(set(faces[f]) & set(faces[g])) >= 1


def _vertex_growth(faces, disk):
    """Facets outside ``disk`` that share a vertex with it (the reference ring)."""
    verts = set(faces[sorted(disk)].ravel())
    return {f for f in range(len(faces)) if f not in disk and verts & set(faces[f])}


def test_ring_sizes_on_regular_mesh(grid):
    v, f = grid
    rings, reason = ordered_rings(v, f, _t1(9, 9), rings=7)
    assert reason == "admissible"
    assert [len(r) for r in rings] == [12, 24, 36, 48, 60, 72, 84]
    rings, _ = ordered_rings(v, f, _t2(10, 8), rings=5)
    assert [len(r) for r in rings] == [12, 24, 36, 48, 60]


def test_first_ring_by_hand(grid):
    # The 12 facets sharing a vertex with T1(c, r), listed from the cells around it.
    v, f = grid
    c, r = 9, 9
    expected = {
        _t2(c, r), _t1(c - 1, r), _t2(c, r - 1), _t1(c - 1, r - 1), _t2(c - 1, r - 1),
        _t1(c + 1, r), _t2(c + 1, r), _t2(c + 1, r - 1), _t1(c, r - 1),
        _t1(c + 1, r + 1), _t2(c + 1, r + 1), _t1(c, r + 1),
    }  # fmt: skip
    rings, _ = ordered_rings(v, f, _t1(c, r), rings=1)
    assert set(rings[0].tolist()) == expected
    # The three Fout facets (edge-adjacent to the centre) are in the ring.
    assert {_t2(c, r), _t2(c + 1, r), _t2(c, r - 1)} <= expected


@pytest.mark.parametrize("mesh", ["grid", "sphere"])
def test_rings_are_circular_and_grow_by_vertex_neighbours(grid, mesh):
    v, f = grid if mesh == "grid" else icosphere(3)
    centres = [_t1(9, 9), _t2(6, 12)] if mesh == "grid" else [0, 17, 400, 1279]
    for centre in centres:
        rings, reason = ordered_rings(v, f, centre, rings=4)
        assert reason == "admissible"
        disk = {centre}
        for ring in rings:
            members = ring.tolist()
            assert len(set(members)) == len(members)  # no facet twice
            assert set(members) == _vertex_growth(f, disk)
            # Circular order: consecutive facets (and last-first) share an edge or a vertex.
            for a, b in zip(members, members[1:] + members[:1], strict=True):
                assert _share_vertex(f, a, b), (centre, a, b)
            disk |= set(members)


def test_consecutive_ring_facets_share_an_edge_on_regular_mesh(grid):
    v, f = grid
    rings, _ = ordered_rings(v, f, _t1(9, 9), rings=3)
    for ring in rings:
        members = ring.tolist()
        for a, b in zip(members, members[1:] + members[:1], strict=True):
            assert len(set(f[a]) & set(f[b])) == 2


def test_values_by_hand(grid):
    # h = x: facet means are i + 2/3 (T1) and i + 1/3 (T2). Around T1(c, r) (mean c + 2/3), the
    # ring-1 facets with a strictly larger mean are T1(c+1, r), T1(c+1, r+1), T2(c+1, r-1),
    # T2(c+1, r), T2(c+1, r+1): 5. T1(c, r-1) and T1(c, r+1) tie (not counted), 5 are smaller.
    v, f = grid
    c, r = 9, 9
    res = mesh_lbp(v, f, v[:, 0], rings=1, samples=12)
    assert res.values[_t1(c, r), 0] == 5
    assert mesh_lbp(v, f, -v[:, 0], rings=1, samples=12).values[_t1(c, r), 0] == 5
    # h = y: means j + 1/3 (T1) and j + 2/3 (T2); larger than r + 1/3 around T1(c, r):
    # T2(c, r), T2(c+1, r), T2(c+1, r+1), T1(c, r+1), T1(c+1, r+1): 5 again.
    assert mesh_lbp(v, f, v[:, 1], rings=1, samples=12).values[_t1(c, r), 0] == 5
    # A bright spot, h = 1 at the centre's vertex (c, r) only: the centre's mean is 1/3, the 5
    # other facets around (c, r) tie with it and the 7 others are 0, so the value is 0.
    h = np.zeros(len(v))
    h[r * W + c] = 1.0
    assert mesh_lbp(v, f, h, rings=1, samples=12).values[_t1(c, r), 0] == 0
    # And the opposite: a dark spot gives 12 - 5 = 7 brighter ring facets.
    assert mesh_lbp(v, f, -h, rings=1, samples=12).values[_t1(c, r), 0] == 7


def test_sampling_takes_every_kth_facet(grid):
    v, f = grid
    rng = np.random.default_rng(0)
    h = rng.random(len(v))
    hf = facet_signal(f, h)
    centre = _t1(9, 9)
    rings, _ = ordered_rings(v, f, centre, rings=3)
    res = mesh_lbp(v, f, h, rings=3, samples=12)
    for k, ring in enumerate(rings, start=1):
        sampled = ring[np.arange(12) * k]  # every k-th of 12 k facets
        assert res.values[centre, k - 1] == int((hf[sampled] > hf[centre]).sum())
    # With P equal to the ring size every facet is sampled.
    full = mesh_lbp(v, f, h, rings=2, samples=24)
    assert full.values[centre, 1] == int((hf[rings[1]] > hf[centre]).sum())


def test_boundary_facets_are_not_admissible(grid):
    v, f = grid
    res = mesh_lbp(v, f, v[:, 0], rings=3)
    assert not res.admissible[_t1(0, 0)] and res.reason[_t1(0, 0)] == 1
    assert res.admissible[_t1(9, 9)]
    assert np.all(res.values[~res.admissible] == -1)
    # Only facets whose 3 rings stay off the border are admissible: cells 3..15 here.
    cols = (np.arange(len(f)) // 2) % (W - 1)
    assert not res.admissible[(cols < 2) | (cols > W - 4)].any()
    assert res.reason_counts()["boundary"] == int((~res.admissible).sum())


def test_closed_mesh_all_admissible_and_descriptor():
    v, f = icosphere(3)
    res = mesh_lbp(v, f, v[:, 2], rings=7, samples=12)
    assert res.admissible.all()
    assert set(np.unique(res.ring_sizes[:, 0])) <= {11, 12}  # valence-5 vertices: 11
    d = describe_meshlbp(v, f, v[:, 2])
    assert d.shape == (7, 13)
    assert np.allclose(d.sum(axis=1), 1.0)
    # Scaling h by 4 (exact in floating point) keeps every facet comparison; negating does not.
    h = np.random.default_rng(2).random(len(v))
    d = describe_meshlbp(v, f, h)
    assert np.array_equal(d, describe_meshlbp(v, f, 4.0 * h))
    assert not np.array_equal(d, describe_meshlbp(v, f, -h))
    # Constant h: every value 0.
    flat = describe_meshlbp(v, f, np.ones(len(v)))
    assert np.all(flat[:, 0] == 1.0)


def test_errors(grid):
    v, f = grid
    with pytest.raises(SignalError, match="one value per vertex"):
        mesh_lbp(v, f, np.zeros(3))
    with pytest.raises(ParameterError, match="rings"):
        mesh_lbp(v, f, v[:, 0], rings=0)
    with pytest.raises(ParameterError, match="facet"):
        ordered_rings(v, f, len(f) + 5)
    small_v, small_f = grid_mesh(4, 4, diagonal="same")
    with pytest.raises(NoAdmissibleVertexError, match="no facet is admissible"):
        describe_meshlbp(small_v, small_f, small_v[:, 0], rings=3)

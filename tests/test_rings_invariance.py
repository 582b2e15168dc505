"""edgeLBP does not depend on how the same surface is placed, scaled, numbered or oriented,
nor on the number of Numba threads.

The meshes are irregular on purpose (a bumpy, noisy icosphere and a jittered, bumpy grid with a
hole) and h is a smooth field plus noise, so that no symmetry hides a dependence. The values
must be identical, not close: a rigid motion changes coordinates by rounding only, and no
sample of a generic signal sits within rounding of h(v).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from edgelbp.mesh import mean_edge_length
from edgelbp.rings import Reason, edge_lbp
from edgelbp.synthetic import grid_mesh, icosphere


def _bumpy_sphere(seed: int = 0):
    v, f = icosphere(3)
    rng = np.random.default_rng(seed)
    radial = 1.0 + 0.08 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1]) + 0.01 * rng.normal(size=len(v))
    return v * radial[:, None], f


def _bumpy_plane_with_hole(seed: int = 1):
    v, f = grid_mesh(28, 28)
    rng = np.random.default_rng(seed)
    v = v.copy()
    v[:, :2] += 0.2 * rng.uniform(-1.0, 1.0, size=(len(v), 2))
    v[:, 2] = 0.6 * np.sin(v[:, 0] / 3.0) * np.cos(v[:, 1] / 4.0) + 0.05 * rng.normal(size=len(v))
    centroid = v[f].mean(axis=1)
    hole = np.linalg.norm(centroid[:, :2] - [9.0, 17.0], axis=1) < 2.5
    return v, f[~hole]


def _signal(v: np.ndarray, seed: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.ptp(v, axis=0).max()
    x, y, z = (v / scale).T
    return np.sin(7 * x) + np.cos(5 * y + 1.0) + 0.5 * z + 0.2 * rng.normal(size=len(v))


MESHES = {"sphere": _bumpy_sphere(), "plane": _bumpy_plane_with_hole()}


@pytest.fixture(scope="module", params=list(MESHES))
def case(request):
    v, f = MESHES[request.param]
    h = _signal(v)
    radius = 3.0 * mean_edge_length(v, f)
    res = edge_lbp(v, f, h, radius, rings=5, samples=15)
    return v, f, h, radius, res


def _assert_same(a, b, start_map=None):
    assert np.array_equal(a.values, b.values)
    assert np.array_equal(a.transitions, b.transitions)
    assert np.array_equal(a.admissible, b.admissible)
    assert np.array_equal(a.reason, b.reason)
    if start_map is not None:
        ok = a.admissible
        assert np.allclose(start_map(a.start[ok]), b.start[ok], rtol=0, atol=1e-9)
        assert np.all(np.isnan(b.start[~ok]))


def test_meshes_are_nontrivial(case):
    v, f, h, radius, res = case
    # Enough admissible vertices, and on the plane also boundary ones (rim and hole).
    assert res.n_admissible > 0.3 * len(v)
    assert len(np.unique(res.values[res.admissible])) > 8
    if len(v) == 28 * 28:
        assert res.reason_counts()["boundary"] > 100
        assert np.all(res.reason[~res.admissible] != Reason.ADMISSIBLE)


def test_rigid_motion(case):
    v, f, h, radius, res = case
    rng = np.random.default_rng(10)
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.diag(r))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    shift = rng.normal(size=3) * 10.0
    moved = edge_lbp(v @ rotation.T + shift, f, h, radius, rings=5, samples=15)
    _assert_same(res, moved, start_map=lambda s: s @ rotation.T + shift)


def test_uniform_scale(case):
    v, f, h, radius, res = case
    for scale in (3.7, 0.013):
        scaled = edge_lbp(v * scale, f, h, radius * scale, rings=5, samples=15)
        _assert_same(res, scaled, start_map=lambda s, scale=scale: s * scale)


def test_signal_affine_map(case):
    """The bits compare h values only: an increasing affine map of h changes nothing."""
    v, f, h, radius, res = case
    other = edge_lbp(v, f, 3.0 * h + 11.0, radius, rings=5, samples=15)
    _assert_same(res, other, start_map=lambda s: s)


def test_reindexing(case):
    v, f, h, radius, res = case
    rng = np.random.default_rng(11)
    perm = rng.permutation(len(v))  # new vertex i is old vertex perm[i]
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(v))
    faces = inverse[f][rng.permutation(len(f))]
    # Rotate each face's vertex order (orientation kept).
    shift = rng.integers(0, 3, size=len(faces))
    faces = np.take_along_axis(faces, (np.arange(3)[None, :] + shift[:, None]) % 3, axis=1)
    other = edge_lbp(v[perm], faces, h[perm], radius, rings=5, samples=15)
    assert np.array_equal(res.values[perm], other.values)
    assert np.array_equal(res.transitions[perm], other.transitions)
    assert np.array_equal(res.admissible[perm], other.admissible)
    assert np.array_equal(res.reason[perm], other.reason)
    ok = other.admissible
    assert np.allclose(res.start[perm][ok], other.start[ok], rtol=0, atol=1e-12)


def test_flipped_orientation(case):
    v, f, h, radius, res = case
    flipped = edge_lbp(v, f[:, ::-1].copy(), h, radius, rings=5, samples=15)
    _assert_same(res, flipped, start_map=lambda s: s)


def _run_with_threads(n_threads: int, v, f, h, radius):
    previous = numba.get_num_threads()
    numba.set_num_threads(n_threads)
    try:
        return edge_lbp(v, f, h, radius, rings=5, samples=15)
    finally:
        numba.set_num_threads(previous)


def test_thread_count_does_not_change_results():
    assert numba.config.NUMBA_NUM_THREADS >= 2, "needs 2 Numba threads (set NUMBA_NUM_THREADS)"
    v, f = icosphere(4)  # 2562 vertices: many scheduling blocks
    rng = np.random.default_rng(3)
    v = v * (1.0 + 0.02 * rng.normal(size=len(v)))[:, None]
    keep = v[f].mean(axis=1)[:, 2] < 0.6  # open it, so that some vertices are not admissible
    f = f[keep]
    h = _signal(v)
    radius = 3.0 * mean_edge_length(v, f)
    one = _run_with_threads(1, v, f, h, radius)
    two = _run_with_threads(2, v, f, h, radius)
    assert one.n_admissible > 1000 and one.n_admissible < len(v)
    for name in ("values", "transitions", "admissible", "reason", "radii"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    assert np.array_equal(one.start, two.start, equal_nan=True)


def test_reindexing_symmetric_mesh_start_on_mirror_plane():
    """Regression (found by test_rings_properties): on a mirror-symmetric mesh, a start point
    p~ on the mirror plane leaves two inner-ring points at exactly the same distance from it.
    Which one starts the inner ring must not depend on the vertex numbering."""
    v, f = icosphere(2)
    vertex = 110  # (0, 0.85, -0.53): on the icosphere's mirror plane x = 0
    on_plane = np.abs(v[:, 0]) < 1e-12
    rng = np.random.default_rng(0)
    h = rng.normal(size=len(v))
    radius = 0.5
    # Bright vertices on the plane, away from the vertex: the largest ring's brightest cut
    # point lies on the plane; everything else is random, so the two mirror choices differ.
    h[on_plane & (np.linalg.norm(v - v[vertex], axis=1) > 0.375)] += 100.0
    res = edge_lbp(v, f, h, radius, rings=5, samples=15)
    assert abs(res.start[vertex, 0]) < 1e-12
    for seed in range(3):
        r = np.random.default_rng(seed)
        perm = r.permutation(len(v))
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(len(v))
        other = edge_lbp(v[perm], inverse[f][r.permutation(len(f))], h[perm], radius, 5, 15)
        assert np.array_equal(res.values[perm], other.values), (
            f"permutation {seed}: vertices "
            f"{perm[np.flatnonzero((res.values[perm] != other.values).any(axis=1))].tolist()} "
            "changed"
        )


def test_stamp_clock_wrap_leaves_no_stale_marks():
    # The per-thread marks are stamps from a clock; when the clock would overflow, the
    # marks are cleared. Marks that collide with the stamps after the wrap must not matter.
    from edgelbp._kernels import rings as _kernels
    from edgelbp.rings import _prepare

    v, f = grid_mesh(25, 25)
    h = np.random.default_rng(3).random(len(v))
    topo, args = _prepare(v, f, h, 4.0, 5, 15, 0.5)
    mesh, radii = _kernels.Mesh(*args[:10]), args[10]
    centre = 12 * 25 + 12
    expected = edge_lbp(v, f, h, 4.0, rings=5, samples=15)
    stale = _kernels.Marks(
        np.ones(len(topo.faces), np.int32),  # every face "already in the region"
        np.ones((len(topo.edges), 2), np.uint32),
        np.array([_kernels._CLOCK_MAX - 1]),
    )
    ws = _kernels._alloc_workspace(512, 5, 15)
    val, tr = np.full((1, 5), -1, np.int16), np.full((1, 5), -1, np.int16)
    reason, st = np.zeros(1, np.int8), np.full((1, 3), np.nan)
    done = _kernels.edge_lbp_block(
        mesh, radii, 15, 0.5, stale, ws, centre, centre + 1, val, tr, reason, st
    )
    assert done == centre + 1
    assert reason[0] == Reason.ADMISSIBLE
    assert np.array_equal(val[0], expected.values[centre])
    assert np.array_equal(tr[0], expected.transitions[centre])
    assert np.array_equal(st[0], expected.start[centre])
    assert stale[2][0] == 1 + len(radii)  # the clock restarted


def test_topology_with_int64_indices_gives_the_same_codes():
    # The kernel reads faces, face edges and vertex faces as uint32 views of topology()'s int32
    # arrays; a Topology built by hand with int64 ones must be converted, not reinterpreted.
    import dataclasses

    from edgelbp.mesh import topology

    v, f = icosphere(3)
    h = np.random.default_rng(5).random(len(v))
    topo = topology(v, f)
    wide = dataclasses.replace(
        topo,
        faces=topo.faces.astype(np.int64),
        face_edges=topo.face_edges.astype(np.int64),
        vertex_face_idx=topo.vertex_face_idx.astype(np.int64),
    )
    radius = 4 * mean_edge_length(v, f)
    expected = edge_lbp(topo, None, h, radius)
    got = edge_lbp(wide, None, h, radius)
    assert expected.n_admissible == len(v)
    assert np.array_equal(got.values, expected.values)
    assert np.array_equal(got.start, expected.start)


def test_workspace_growth_gives_the_codes_of_a_large_workspace():
    # edge_lbp starts each thread with room for 512 region faces and doubles it when a vertex
    # needs more (the kernel stops there and is called again from that vertex); the codes must
    # be those of a workspace that was large enough from the start.
    from edgelbp._kernels import rings as _kernels
    from edgelbp.rings import _prepare

    v, f = grid_mesh(41, 41)
    h = np.random.default_rng(4).random(len(v))
    topo, args = _prepare(v, f, h, 15.0, 5, 15, 0.5)
    n = len(v)
    mesh = _kernels.Mesh(*args[:10])
    marks = _kernels._new_marks(len(topo.faces), len(topo.edges))

    def block(cap):
        out = (np.full((n, 5), -1, np.int16), np.full((n, 5), -1, np.int16))
        out += (np.zeros(n, np.int8), np.full((n, 3), np.nan))
        ws = _kernels._alloc_workspace(cap, 5, 15)
        stop = _kernels.edge_lbp_block(mesh, args.radii, 15, 0.5, marks, ws, 0, n, *out)
        return stop, out

    assert block(512)[0] < n  # some region outgrows what edge_lbp starts with
    stop, (val, tr, reason, st) = block(8192)
    assert stop == n
    got = edge_lbp(v, f, h, 15.0, rings=5, samples=15, reorder=False)
    assert got.n_admissible > 0
    assert np.array_equal(got.values, val) and np.array_equal(got.transitions, tr)
    assert np.array_equal(got.reason, reason)
    assert np.array_equal(got.start, st, equal_nan=True)

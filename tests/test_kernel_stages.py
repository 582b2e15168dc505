"""The ring kernel's SPEC stages, each called on its own on a small flat grid."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp._kernels import rings as k
from edgelbp.mesh import topology
from edgelbp.rings import _face_forward, _prepare, _ring_is_clockwise, _sample_points
from edgelbp.synthetic import grid_mesh

SIZE = 21
CENTRE = (SIZE // 2) * SIZE + SIZE // 2
P = 15

# The stages have no Python entry point; these are Python-callable copies of the same code.
_seed_region = k.callable_stage(k._seed_region)
_grow_region = k.callable_stage(k._grow_region)
_cut_ring = k.callable_stage(k._cut_ring)
_choose_loop = k.callable_stage(k._choose_loop)
_order_ring = k.callable_stage(k._order_ring)
_start_point = k.callable_stage(k._start_point)
_sample_ring = k.callable_stage(k._sample_ring)


def _setup(h=None, radius=2.5, rings=1):
    v, f = grid_mesh(SIZE, SIZE)
    if h is None:
        h = v[:, 0].copy()
    topo, args = _prepare(v, f, h, radius, rings, P, 0.5)
    mesh = k.Mesh(*args[:10])
    marks = k.Marks(
        np.full(topo.n_faces, -1, np.int32),
        np.full((topo.n_edges, 2), k._NONE, np.uint32),
        np.zeros(1, np.int64),
    )
    ws = k._alloc_workspace(2048, rings, P)
    return topo, mesh, marks, ws


def _grow(mesh, marks, ws, r):
    x, y, z = mesh.V[CENTRE]
    nf = _seed_region(CENTRE, mesh, x, y, z, 1, marks.face_tag, ws)
    reason, nf, head, nblocked = _grow_region(mesh, x, y, z, r * r, 1, marks.face_tag, ws, nf, 0, 0)
    return reason, nf


def _cut(mesh, marks, ws, r):
    reason, nf = _grow(mesh, marks, ws, r)
    x, y, z = mesh.V[CENTRE]
    return _cut_ring(mesh, x, y, z, r * r, 1, marks.edge_mark, ws, nf, 0, 0, 0)


def _point_segment_d2(p, a, b):
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    d = a + t[:, None] * ab - p
    return np.einsum("ij,ij->i", d, d)


@pytest.mark.parametrize("r", [1.5, 2.5, 3.7])
def test_region_is_the_faces_that_meet_the_open_disc(r):
    topo, mesh, marks, ws = _setup()
    reason, nf = _grow(mesh, marks, ws, r)
    assert reason == k.ADMISSIBLE
    got = set(ws.region_faces[:nf].tolist())
    assert len(got) == nf  # each face once
    # On a plane a triangle meets the disc about a vertex iff one of its edges does.
    v, f = topo.vertices, topo.faces
    p = np.broadcast_to(v[CENTRE], (len(f), 3))
    gap = np.min([_point_segment_d2(p, v[f[:, j]], v[f[:, (j + 1) % 3]]) for j in range(3)], axis=0)
    assert got == set(np.flatnonzero(gap < r * r).tolist())
    # The stored squared distances are those of the faces' vertices.
    d2 = ((v[f[ws.region_faces[:nf]]] - v[CENTRE]) ** 2).sum(axis=2)
    assert np.array_equal(ws.region_d2[:nf], d2)


def test_region_reaching_the_boundary_is_refused():
    topo, mesh, marks, ws = _setup()
    assert _grow(mesh, marks, ws, SIZE / 2 + 0.5)[0] == k.BOUNDARY


def test_cuts_are_the_edge_circle_crossings():
    r = 2.5
    topo, mesh, marks, ws = _setup()
    reason, ncut, ncrossing, nmade = _cut(mesh, marks, ws, r)
    assert reason == k.ADMISSIBLE
    v, e = topo.vertices, topo.edges
    d = np.linalg.norm(v[e] - v[CENTRE], axis=2)
    # No vertex lies on the circle (r^2 is not an integer): a cut per edge with one end inside.
    assert ncut == int(((d[:, 0] < r) != (d[:, 1] < r)).sum())
    cuts = ws.new_cuts[:ncut]
    # Cut ids are dense, in the order they are made.
    assert nmade == ncut and np.array_equal(cuts, np.arange(ncut))
    assert np.allclose(np.linalg.norm(ws.cut_pos[cuts] - v[CENTRE], axis=1), r)
    # Each cut point is on two chords, to two other cut points.
    assert (ws.cut_link[cuts] != k._NONE).all()
    assert (ws.cut_link[cuts, 0] != ws.cut_link[cuts, 1]).all()
    # h = x is linear: interpolated h is the cut's x.
    assert np.allclose(ws.cut_h[cuts], ws.cut_pos[cuts, 0])


def test_face_forward_gives_each_face_edge_its_orientation():
    # The kernel takes edge j's ends from the face's corners j, j + 1 in the order bit j says.
    v, f = grid_mesh(6, 6)
    f[::2] = f[::2, ::-1]  # half the faces turned over
    topo = topology(v, f)
    forward = _face_forward(topo.faces, topo.face_edges, topo.edges)
    assert forward.dtype == np.uint8 and 0 < forward.min() and forward.max() < 7
    for j in range(3):
        bit = (forward >> j) & 1 == 1
        here, there = topo.faces[:, j], topo.faces[:, (j + 1) % 3]
        ends = np.stack([np.where(bit, here, there), np.where(bit, there, here)], axis=1)
        assert np.array_equal(topo.edges[topo.face_edges[:, j]], ends)


def test_chaining_gives_one_loop_close_to_the_circle():
    r = 3.7
    topo, mesh, marks, ws = _setup()
    reason, ncut, _, _ = _cut(mesh, marks, ws, r)
    reason, npoints, best_row = _choose_loop(ws, ncut, 0.0)
    assert reason == k.ADMISSIBLE
    assert npoints == ncut
    length = ws.loop_seg[best_row, :npoints].sum()
    # An inscribed polygon: shorter than the circle, and close to it.
    assert 0.97 * 2 * np.pi * r < length < 2 * np.pi * r
    assert set(ws.loop_cuts[best_row, :npoints].tolist()) == set(ws.new_cuts[:ncut].tolist())


def test_canonical_order_starts_at_the_smallest_key_and_turns_to_the_smaller_neighbour():
    r = 2.5
    topo, mesh, marks, ws = _setup()
    _, ncut, _, _ = _cut(mesh, marks, ws, r)
    _, npoints, best_row = _choose_loop(ws, ncut, 0.5)
    _order_ring(0, ws, npoints, best_row)
    ids = ws.ring_cuts[0, : ws.ring_len[0]]
    keys = ws.cut_key[ids]
    assert ws.ring_len[0] == npoints
    assert keys[0] == keys.min()
    assert keys[1] < keys[-1]
    # Consecutive points are chord neighbours, and ring_seg holds their distances.
    pos = ws.cut_pos[ids]
    seg = np.linalg.norm(np.roll(pos, -1, axis=0) - pos, axis=1)
    assert np.allclose(ws.ring_seg[0, :npoints], seg)
    for a, b in zip(ids, np.roll(ids, -1), strict=True):
        assert b in ws.cut_link[a]
    # The grid's normal is +z; the canonical order's turn agrees with the signed area.
    x, y, _ = (pos - mesh.V[CENTRE]).T
    area = 0.5 * (x * np.roll(y, -1) - np.roll(x, -1) * y).sum()
    assert _ring_is_clockwise(ws, 0, mesh.V[CENTRE], np.array([0.0, 0.0, 1.0])) == (area < 0)


def _ring(h, r=2.5):
    topo, mesh, marks, ws = _setup(h)
    _, ncut, _, _ = _cut(mesh, marks, ws, r)
    _, npoints, best_row = _choose_loop(ws, ncut, 0.5)
    _order_ring(0, ws, npoints, best_row)
    return topo, mesh, ws, ws.ring_cuts[0, :npoints]


def test_start_point_is_the_maximum_of_h():
    v, _ = grid_mesh(SIZE, SIZE)
    topo, mesh, ws, ids = _ring(v[:, 0] + 0.1 * v[:, 1])
    q = _start_point(ws, 0)
    assert q == np.argmax(ws.cut_h[ids])


def test_start_point_on_flat_h_is_farthest_from_the_others():
    topo, mesh, ws, ids = _ring(np.zeros(SIZE * SIZE))
    q = _start_point(ws, 0)
    pos = ws.cut_pos[ids]
    sums = np.linalg.norm(pos[:, None] - pos[None], axis=2).sum(axis=1)
    assert sums[q] >= sums.max() * (1 - 1e-12)


def test_sampling_counts_the_samples_above_the_centre():
    x = grid_mesh(SIZE, SIZE)[0][:, 0].copy()
    topo, mesh, ws, ids = _ring(x)
    ws.ring_start[0] = _start_point(ws, 0)
    ones, trans = _sample_ring(0, ws, mesh.h[CENTRE], P)
    pos = _sample_points(ws, 0)
    # h = x: samples right of the centre are above it; one arc above, one below.
    above = pos[:, 0] > x[CENTRE]
    assert ones == above.sum()
    assert trans == 2
    assert np.allclose(ws.sample_h[0], pos[:, 0])
    # Sample 0 is the start point, the others spaced L / P along the ring.
    start = ws.cut_pos[ids[ws.ring_start[0]]]
    assert np.array_equal(pos[0], start)
    length = ws.ring_seg[0, : len(ids)].sum()
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert (step <= length / P + 1e-12).all() and (step > 0.8 * length / P).all()

"""Internal renumbering: the kernel runs on a space-filling-curve order, results mapped back.

The codes must not depend on it, bit for bit (values, transitions, reason, start), and a
shuffled input must give the shuffled result. Meshes: PyMeshLab's sample meshes, a PyMeshLab
sphere, tori (ordered and shuffled), a grid with integer radii (vertices exactly on spheres).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymeshlab
import pytest

from edgelbp import edge_lbp, lightness, mean_edge_length, ring_geometry, synthetic
from edgelbp.mesh import locality_order, renumber, topology

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
FIELDS = ("values", "transitions", "reason", "start", "admissible")


def _load(name):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / name))
    m = ms.current_mesh()
    v = m.vertex_matrix()
    if m.has_vertex_color():
        h = lightness(m.vertex_color_matrix()[:, :3])
    else:
        h = np.sin(7 * v[:, 0] / np.ptp(v[:, 0])) + v[:, 1]
    return v, m.face_matrix(), h


def _torus(shuffle: int | None = None):
    v, f = synthetic.torus(3.0, 1.0, 60, 24)
    rng = np.random.default_rng(5)
    h = np.round(np.sin(5 * v[:, 0]) * np.cos(4 * v[:, 2]) + 0.3 * rng.standard_normal(len(v)), 1)
    if shuffle is not None:
        perm = np.random.default_rng(shuffle).permutation(len(v))
        v, h, f = v[perm], h[perm], np.argsort(perm)[f]
        f = f[np.random.default_rng(shuffle + 1).permutation(len(f))]
    return v, f, h


def _same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name


def _cases():
    yield "bunny10k_textured.obj", *_load("bunny10k_textured.obj")
    yield "cow.obj", *_load("cow.obj")
    yield "rangemaps/face000.ply", *_load("rangemaps/face000.ply")
    yield "torus", *_torus()
    yield "shuffled torus", *_torus(shuffle=11)
    v, f = synthetic.grid_mesh(17, 17, spacing=1.0)
    yield "grid", v, f, np.random.default_rng(2).integers(0, 2, len(v)).astype(float)


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_reordering_is_bit_identical(case):
    _, v, f, h = case
    radius = 5.0 if len(v) == 17 * 17 else 4 * mean_edge_length(v, f)
    a = edge_lbp(v, f, h, radius)
    b = edge_lbp(v, f, h, radius, reorder=False)
    assert a.n_admissible > 0
    _same(a, b)
    # ring_geometry goes through the same renumbering: its polylines too.
    for vertex in np.flatnonzero(a.admissible)[:: max(1, a.n_admissible // 5)]:
        ga = ring_geometry(v, f, h, int(vertex), radius)
        gb = ring_geometry(v, f, h, int(vertex), radius, reorder=False)
        assert ga.values.tobytes() == a.values[vertex].tobytes()
        assert len(ga.polylines) == len(gb.polylines)
        for p, q in zip(ga.polylines, gb.polylines, strict=True):
            assert p.tobytes() == q.tobytes()
        assert ga.sample_h.tobytes() == gb.sample_h.tobytes()


def test_shuffled_input_gives_the_shuffled_result():
    v, f, _ = _torus()
    # Continuous h: no start-point ties, which the input's edge numbering would break.
    h = np.random.default_rng(4).standard_normal(len(v))
    radius = 4 * mean_edge_length(v, f)
    base = edge_lbp(v, f, h, radius)
    perm = np.random.default_rng(9).permutation(len(v))
    g = np.argsort(perm)[f]
    shuffled = edge_lbp(v[perm], g, h[perm], radius)
    # Values and reasons are intrinsic; the face and edge order only decide canonical ties.
    for name in ("values", "transitions", "reason"):
        assert np.array_equal(getattr(shuffled, name), getattr(base, name)[perm]), name
    assert np.allclose(shuffled.start, base.start[perm], equal_nan=True)


def test_locality_order_is_a_permutation_grouping_neighbours():
    v, f, _ = _torus(shuffle=3)
    order = locality_order(v)
    assert np.array_equal(np.sort(order), np.arange(len(v)))
    topo = topology(v, f)
    r = renumber(topo)
    # Renumbered edges keep the input orientation and name their input id.
    assert np.array_equal(r.order[r.edges], topo.edges[r.edge_key])
    # Faces keep their corners' order; face_edges and face_neighbors follow the renumbering.
    back = r.order[r.faces]
    assert {tuple(x) for x in back} == {tuple(x) for x in topo.faces}
    ends = r.order[r.edges[r.face_edges]]  # (m, 3, 2): each face's edges, input vertex ids
    corner = back[:, :, None]
    nxt = np.roll(back, -1, axis=1)[:, :, None]
    assert np.all((ends == corner).any(axis=2) & (ends == nxt).any(axis=2))
    nb = r.face_neighbors
    inner = nb >= 0
    mine, theirs = back[np.where(inner)[0]], back[nb[inner]]
    assert np.all((mine[:, :, None] == theirs[:, None, :]).any(axis=2).sum(axis=1) == 2)
    span_in = np.abs(topo.edges[:, 0] - topo.edges[:, 1]).mean()
    span_out = np.abs(r.edges[:, 0] - r.edges[:, 1]).mean()
    assert span_out < span_in / 10

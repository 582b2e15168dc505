"""The procedural meshes (edgelbp.synthetic) and the mesh topology (edgelbp.mesh).

The synthetic meshes are what every kernel test stands on, so their own properties (counts,
Euler characteristic, consistent outward orientation, vertices on the exact surface) are
checked here first; then ``topology`` on hand-made meshes whose answer is known.
"""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp import synthetic
from edgelbp.errors import MeshError
from edgelbp.mesh import mean_edge_length, topology, validate_mesh, vertex_normals


def _directed_edges(faces: np.ndarray) -> np.ndarray:
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def _euler(vertices: np.ndarray, faces: np.ndarray) -> int:
    edges = np.unique(np.sort(_directed_edges(faces), axis=1), axis=0)
    return len(vertices) - len(edges) + len(faces)


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p = vertices[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def _assert_well_formed(vertices, faces, euler, outward=None):
    assert vertices.dtype == np.float64 and vertices.ndim == 2 and vertices.shape[1] == 3
    assert faces.dtype == np.int64 and faces.ndim == 2 and faces.shape[1] == 3
    assert faces.min() >= 0 and faces.max() < len(vertices)
    # Every vertex is used and no face is degenerate.
    assert np.array_equal(np.unique(faces), np.arange(len(vertices)))
    assert np.all(np.linalg.norm(_face_normals(vertices, faces), axis=1) > 1e-12)
    # Consistent orientation: each directed edge occurs once (a reversed copy is the neighbour).
    directed = _directed_edges(faces)
    assert len(np.unique(directed, axis=0)) == len(directed)
    assert _euler(vertices, faces) == euler
    if outward is not None:
        centroids = vertices[faces].mean(axis=1)
        dots = np.einsum("ij,ij->i", _face_normals(vertices, faces), outward(centroids))
        assert np.all(dots > 0)


def _up(points: np.ndarray) -> np.ndarray:
    return np.tile([0.0, 0.0, 1.0], (len(points), 1))


# --------------------------------------------------------------------------------------------
# synthetic
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("diagonal", ["alternate", "same"])
def test_grid_mesh_layout(diagonal):
    v, f = synthetic.grid_mesh(4, 6, spacing=0.5, diagonal=diagonal)
    assert v.shape == (24, 3) and f.shape == (2 * 3 * 5, 3)
    _assert_well_formed(v, f, euler=1, outward=_up)
    # Vertex index = row * width + col, x = col, y = row.
    idx = 2 * 6 + 5
    assert np.array_equal(v[idx], [5 * 0.5, 2 * 0.5, 0.0])
    area = 0.5 * np.linalg.norm(_face_normals(v, f), axis=1)
    assert np.allclose(area, 0.125)
    diagonals = {
        tuple(sorted(e))
        for e in _directed_edges(f)
        if abs(v[e[0], 0] - v[e[1], 0]) > 0 and abs(v[e[0], 1] - v[e[1], 1]) > 0
    }
    slopes = {np.sign((v[b, 1] - v[a, 1]) * (v[b, 0] - v[a, 0])) for a, b in diagonals}
    assert slopes == ({1.0} if diagonal == "same" else {1.0, -1.0})


def test_triangle_lattice():
    v, f = synthetic.triangle_lattice(5, 6, spacing=2.0)
    assert v.shape == (30, 3) and f.shape == (40, 3)
    _assert_well_formed(v, f, euler=1, outward=_up)
    edges = np.unique(np.sort(_directed_edges(f), axis=1), axis=0)
    assert np.allclose(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1), 2.0)
    # Interior vertices have six neighbours.
    degree = np.bincount(edges.ravel(), minlength=len(v))
    interior = [r * 6 + c for r in range(1, 4) for c in range(1, 5)]
    assert np.all(degree[interior] == 6)


def test_grid_mesh_rejects_bad_arguments():
    with pytest.raises(ValueError, match="height"):
        synthetic.grid_mesh(1, 5)
    with pytest.raises(ValueError, match="spacing"):
        synthetic.grid_mesh(3, 3, spacing=0.0)
    with pytest.raises(ValueError, match="diagonal"):
        synthetic.grid_mesh(3, 3, diagonal="random")


@pytest.mark.parametrize("subdivisions", [0, 1, 3])
def test_icosphere(subdivisions):
    v, f = synthetic.icosphere(subdivisions, radius=2.5)
    assert len(v) == 10 * 4**subdivisions + 2 and len(f) == 20 * 4**subdivisions
    _assert_well_formed(v, f, euler=2, outward=lambda c: c)
    assert np.allclose(np.linalg.norm(v, axis=1), 2.5)
    edges = np.unique(np.sort(_directed_edges(f), axis=1), axis=0)
    length = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert length.max() / length.min() < 1.3  # no badly shaped triangles


def test_uv_sphere():
    v, f = synthetic.uv_sphere(16, 8, radius=1.5)
    assert len(v) == 16 * 7 + 2
    _assert_well_formed(v, f, euler=2, outward=lambda c: c)
    assert np.allclose(np.linalg.norm(v, axis=1), 1.5)


@pytest.mark.parametrize("capped", [False, True])
def test_cylinder(capped):
    v, f = synthetic.cylinder(1.5, 4.0, 24, 8, capped=capped)
    assert len(v) == 24 * 9 + 2 * capped
    axial = np.array([1.0, 1.0, 0.0])

    def outward(c):
        cap = np.abs(c[:, 2:3]) > 2.0 - 1e-9
        return np.where(cap, c * [0.0, 0.0, 1.0], c * axial)

    _assert_well_formed(v, f, euler=2 if capped else 0, outward=outward)
    side = np.abs(np.hypot(v[:, 0], v[:, 1]) - 1.5) < 1e-12
    assert side.sum() == 24 * 9
    assert np.isclose(v[:, 2].min(), -2.0) and np.isclose(v[:, 2].max(), 2.0)


def test_torus():
    v, f = synthetic.torus(3.0, 1.0, 40, 16)
    assert len(v) == 640 and len(f) == 1280

    def outward(c):
        ring = np.column_stack([c[:, 0], c[:, 1], np.zeros(len(c))])
        return c - 3.0 * ring / np.linalg.norm(ring, axis=1, keepdims=True)

    _assert_well_formed(v, f, euler=0, outward=outward)
    tube = np.hypot(np.hypot(v[:, 0], v[:, 1]) - 3.0, v[:, 2])
    assert np.allclose(tube, 1.0)
    with pytest.raises(ValueError, match="minor"):
        synthetic.torus(1.0, 2.0, 8, 8)


@pytest.mark.parametrize("n_rings", [1, 2, 6])
def test_disc(n_rings):
    v, f = synthetic.disc(3.0, n_rings)
    assert len(v) == 1 + 3 * n_rings * (n_rings + 1) and len(f) == 6 * n_rings**2
    _assert_well_formed(v, f, euler=1, outward=_up)
    assert np.allclose(v[:, 2], 0.0)
    # The boundary is exactly the outer circle, and the triangles tile the disc's polygon.
    und, count = np.unique(np.sort(_directed_edges(f), axis=1), axis=0, return_counts=True)
    boundary = np.unique(und[count == 1])
    assert len(boundary) == 6 * n_rings
    assert np.allclose(np.linalg.norm(v[boundary], axis=1), 3.0)
    polygon_area = 0.5 * 6 * n_rings * 9.0 * np.sin(2 * np.pi / (6 * n_rings))
    assert np.isclose(0.5 * np.linalg.norm(_face_normals(v, f), axis=1).sum(), polygon_area)


def test_surface_of_revolution_cup():
    # A closed cup: bottom pole, outside wall up, rim, inside wall down, inner bottom pole.
    r = np.array([0.0, 1.0, 1.2, 1.2, 1.0, 0.0])
    z = np.array([0.0, 0.0, 1.0, 2.0, 0.2, 0.2])
    v, f = synthetic.surface_of_revolution(r, z, 20)
    assert len(v) == 2 + 4 * 20
    _assert_well_formed(v, f, euler=2)
    # Outside wall (between profile points 1 and 2) faces away from the axis; inside wall
    # (between profile points 3 and 4) faces the axis; the outer bottom faces down.
    # Vertex layout: pole 0, then circles of 20 (profile point i: 1 + 20 (i - 1) ...), pole 81.
    n = _face_normals(v, f)
    c = v[f].mean(axis=1)
    radial = np.einsum("ij,ij->i", n[:, :2], c[:, :2])
    outside = np.all((f >= 1) & (f <= 40), axis=1)
    inside = np.all((f >= 41) & (f <= 80), axis=1)
    bottom = np.any(f == 0, axis=1)
    assert outside.sum() == inside.sum() == 40 and bottom.sum() == 20
    assert np.sum(f == 81) == 20
    assert np.all(radial[outside] > 0) and np.all(radial[inside] < 0)
    assert np.all(n[bottom, 2] < 0)
    # Volume by the divergence theorem: frustum minus the cavity (a cone above z = 0.2).
    volume = np.einsum("ij,ij->i", v[f[:, 0]], n).sum() / 6.0
    outer = np.pi * 1.0 / 3.0 * (1.0 + 1.0 * 1.2 + 1.2**2) + np.pi * 1.2**2 * 1.0
    cavity = np.pi * 1.8 / 3.0 * (1.0 + 1.0 * 1.2 + 1.2**2)
    discretisation = np.sin(2 * np.pi / 20) * 20 / (2 * np.pi)  # inscribed polygon area ratio
    assert np.isclose(volume, (outer - cavity) * discretisation, rtol=1e-9)


def test_surface_of_revolution_rejects_bad_profiles():
    with pytest.raises(ValueError, match="same length"):
        synthetic.surface_of_revolution([1.0, 1.0], [0.0], 8)
    with pytest.raises(ValueError, match="first and last"):
        synthetic.surface_of_revolution([1.0, 0.0, 1.0], [0.0, 1.0, 2.0], 8)
    with pytest.raises(ValueError, match=">= 0"):
        synthetic.surface_of_revolution([1.0, -1.0], [0.0, 1.0], 8)
    with pytest.raises(ValueError, match="n_around"):
        synthetic.surface_of_revolution([1.0, 1.0], [0.0, 1.0], 2)


# --------------------------------------------------------------------------------------------
# topology
# --------------------------------------------------------------------------------------------

TETRAHEDRON_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRAHEDRON_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def _assert_csr_consistent(t):
    n, m, e = t.n_vertices, t.n_faces, t.n_edges
    assert t.faces.dtype == np.int32 and t.edges.dtype == np.int32
    assert t.face_edges.dtype == np.int32 and t.face_edges.shape == (m, 3)
    assert np.all(t.edges[:, 0] < t.edges[:, 1])
    assert len(np.unique(t.edges, axis=0)) == e
    for f in range(m):
        for j in range(3):
            a, b = sorted((t.faces[f, j], t.faces[f, (j + 1) % 3]))
            assert tuple(t.edges[t.face_edges[f, j]]) == (a, b)
    for ptr, idx, size in [
        (t.edge_face_ptr, t.edge_face_idx, e),
        (t.vertex_face_ptr, t.vertex_face_idx, n),
        (t.vertex_edge_ptr, t.vertex_edge_idx, n),
    ]:
        assert len(ptr) == size + 1 and ptr[0] == 0 and ptr[-1] == len(idx)
        assert np.all(np.diff(ptr) >= 0)
    for k in range(e):
        faces_of_edge = t.edge_face_idx[t.edge_face_ptr[k] : t.edge_face_ptr[k + 1]]
        assert all(k in t.face_edges[f] for f in faces_of_edge)
    assert sorted(t.edge_face_idx.tolist()) == sorted(np.repeat(np.arange(m), 3).tolist())
    for v in range(n):
        faces_of_v = t.vertex_face_idx[t.vertex_face_ptr[v] : t.vertex_face_ptr[v + 1]]
        assert set(faces_of_v.tolist()) == set(np.flatnonzero((t.faces == v).any(axis=1)))
        edges_of_v = t.vertex_edge_idx[t.vertex_edge_ptr[v] : t.vertex_edge_ptr[v + 1]]
        assert set(edges_of_v.tolist()) == set(np.flatnonzero((t.edges == v).any(axis=1)))
    count = np.diff(t.edge_face_ptr)
    assert np.array_equal(t.boundary_edges, count == 1)
    assert np.array_equal(t.nonmanifold_edges, count > 2)
    assert np.array_equal(t.referenced, np.isin(np.arange(n), t.faces))


def test_topology_tetrahedron():
    t = topology(TETRAHEDRON_V, TETRAHEDRON_F)
    assert t.n_edges == 6
    assert np.all(np.diff(t.edge_face_ptr) == 2)
    assert not t.boundary_edges.any() and not t.nonmanifold_edges.any()
    _assert_csr_consistent(t)
    # Outward normals: each vertex normal points away from the centroid.
    centre = TETRAHEDRON_V.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", t.normals, TETRAHEDRON_V - centre) > 0)
    assert np.allclose(np.linalg.norm(t.normals, axis=1), 1.0)


def test_topology_single_triangle():
    t = topology(TETRAHEDRON_V[:3], [[0, 1, 2]])
    assert t.n_edges == 3 and t.boundary_edges.all() and not t.nonmanifold_edges.any()
    assert np.allclose(t.normals, [0.0, 0.0, 1.0])
    _assert_csr_consistent(t)


def test_topology_flat_grid():
    v, f = synthetic.grid_mesh(5, 6, diagonal="alternate")
    t = topology(v, f)
    _assert_csr_consistent(t)
    assert np.allclose(t.normals, [0.0, 0.0, 1.0])
    assert t.n_edges == 5 * 5 + 6 * 4 + 4 * 5  # horizontal + vertical + one diagonal per cell
    assert t.boundary_edges.sum() == 2 * (4 + 5)
    assert not t.nonmanifold_edges.any() and t.referenced.all()
    assert np.array_equal(topology(v, f[:, ::-1]).normals, -t.normals)


def test_topology_icosphere_and_torus():
    for v, f in [synthetic.icosphere(2), synthetic.torus(2.0, 0.5, 12, 6)]:
        t = topology(v, f)
        _assert_csr_consistent(t)
        assert not t.boundary_edges.any() and not t.nonmanifold_edges.any()
        assert t.n_edges == 3 * len(f) // 2


def test_topology_cleans_faces_and_flags_nonmanifold_and_unreferenced():
    v = np.vstack([TETRAHEDRON_V, [[0.0, -1.0, 0.0], [5.0, 5.0, 5.0]]])
    f = np.array(
        [
            [0, 1, 2],
            [2, 1, 0],  # same triangle, other orientation: a duplicate
            [0, 1, 2],  # exact duplicate
            [1, 1, 3],  # repeats an index
            [0, 1, 3],
            [1, 0, 4],  # third face on edge (0, 1)
        ]
    )
    t = topology(v, f)
    assert np.array_equal(t.faces, [[0, 1, 2], [0, 1, 3], [1, 0, 4]])
    _assert_csr_consistent(t)
    e01 = np.flatnonzero((t.edges[:, 0] == 0) & (t.edges[:, 1] == 1))
    assert t.nonmanifold_edges[e01].all() and t.nonmanifold_edges.sum() == 1
    assert np.array_equal(t.referenced, [True, True, True, True, True, False])
    assert np.array_equal(t.normals[5], [0.0, 0.0, 0.0])


def test_vertex_normals_and_mean_edge_length():
    v, f = synthetic.icosphere(3)
    n = vertex_normals(v, f)
    assert np.all(np.einsum("ij,ij->i", n, v) > 0.999)
    v2, f2 = synthetic.grid_mesh(3, 4, spacing=2.0, diagonal="same")
    # 3 rows of 3 horizontal edges, 4 columns of 2 vertical ones, 6 diagonals.
    expected = (9 * 2.0 + 8 * 2.0 + 6 * 2.0 * np.sqrt(2)) / 23
    assert np.isclose(mean_edge_length(v2, f2), expected)


@pytest.mark.parametrize(
    ("vertices", "faces", "match"),
    [
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), "(?i)no vertices|empty"),
        (TETRAHEDRON_V, np.zeros((0, 3), dtype=int), "(?i)no faces|empty"),
        (TETRAHEDRON_V[:, :2], TETRAHEDRON_F, "(?i)vertices.*shape"),
        (TETRAHEDRON_V, TETRAHEDRON_F[:, :2], "(?i)faces.*shape"),
        (np.where(np.eye(4, 3) > 0, np.nan, TETRAHEDRON_V), TETRAHEDRON_F, "(?i)nan"),
        (np.where(np.eye(4, 3) > 0, np.inf, TETRAHEDRON_V), TETRAHEDRON_F, "(?i)infinite"),
        (TETRAHEDRON_V, TETRAHEDRON_F + 1, "(?i)indic"),
        (TETRAHEDRON_V, TETRAHEDRON_F - 1, "(?i)indic"),
        (TETRAHEDRON_V, [[0, 0, 1], [2, 2, 3]], "(?i)repeat|no surface|degenerate"),
    ],
)
def test_topology_rejects_bad_meshes(vertices, faces, match):
    with pytest.raises(MeshError, match=match):
        topology(vertices, faces)


def test_validate_mesh_returns_clean_arrays():
    v, f = validate_mesh(TETRAHEDRON_V.astype(np.float32), TETRAHEDRON_F.astype(np.uint8))
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert v.flags.c_contiguous and f.flags.c_contiguous
    assert np.array_equal(f, TETRAHEDRON_F)

"""Mesh topology from plain arrays: edges, CSR adjacency, boundary, normals.

Everything here takes ``vertices (n, 3)`` and ``faces (m, 3)`` numpy arrays and returns numpy
arrays; there is no hidden state and no dependency on PyMeshLab or Open3D.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._kernels import topology as _topo
from ._kernels.cache import announce_compile
from .errors import MeshError

__all__ = [
    "Renumbering",
    "Topology",
    "locality_order",
    "mean_edge_length",
    "renumber",
    "topology",
    "validate_mesh",
    "vertex_normals",
]


# What topology() and renumber() compile on first use.
TOPOLOGY_KERNELS = (
    _topo.counting_sort,
    _topo.face_neighbors_into,
    _topo.vertex_normals_into,
    _topo._number_runs,
    _topo._lowest,
    _topo._gather_renamed,
)


def validate_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """Check a triangle mesh and return it as ``float64 (n, 3)`` and ``int64 (m, 3)`` arrays.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
        Vertex coordinates.
    faces : array_like, shape (m, 3)
        Triangles as vertex indices (0-based).

    Returns
    -------
    vertices : ndarray of float64, shape (n, 3), C-contiguous
    faces : ndarray of int64, shape (m, 3), C-contiguous

    Raises
    ------
    MeshError
        Empty mesh, wrong shapes, NaN or infinite coordinates, face indices out of range.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(
            f"vertices must have shape (n, 3), got {v.shape}: pass one x, y, z row per vertex"
        )
    if v.shape[0] == 0:
        raise MeshError("the mesh has no vertices: load a non-empty triangle mesh")
    if f.size == 0:
        raise MeshError(
            "the mesh has no faces (a point cloud?): edgeLBP needs a triangle mesh; "
            "reconstruct a surface first (e.g. MeshLab's screened Poisson filter)"
        )
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(
            f"faces must have shape (m, 3), got {f.shape}: triangulate polygons before calling"
        )
    if v.dtype.kind == "c":  # float64 would drop the imaginary parts, with a warning only
        raise MeshError(
            f"vertices must be real numbers, got dtype {v.dtype}: pass np.real(vertices) if "
            "the imaginary parts are 0"
        )
    if not np.issubdtype(v.dtype, np.number):
        raise MeshError(f"vertices must be numbers, got dtype {v.dtype}")
    if not np.issubdtype(f.dtype, np.integer):
        if (
            np.issubdtype(f.dtype, np.floating)
            and np.all(np.isfinite(f))
            and np.all(f == np.round(f))
        ):
            f = f.astype(np.int64)
        else:
            raise MeshError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    v = np.ascontiguousarray(v, dtype=np.float64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise MeshError(
            f"{int(bad.sum())} vertices have NaN or infinite coordinates (first: vertex "
            f"{int(np.flatnonzero(bad)[0])}): remove or repair them before computing edgeLBP"
        )
    f = np.ascontiguousarray(f, dtype=np.int64)
    lo, hi = int(f.min()), int(f.max())
    if lo < 0 or hi >= v.shape[0]:
        raise MeshError(
            f"face indices must lie in [0, {v.shape[0] - 1}], found {lo if lo < 0 else hi}: "
            "the faces refer to vertices that do not exist (0-based indices expected)"
        )
    return v, f


@dataclass(frozen=True)
class Topology:
    """Adjacency of a triangle mesh, as flat arrays the kernels can read.

    ``faces`` is the input without faces that repeat a vertex index and without duplicate faces
    (the same three vertices twice), which carry no surface and would otherwise look
    non-manifold. Edge ``e`` joins ``edges[e, 0] < edges[e, 1]``; ``face_edges[f, j]`` is the
    edge between ``faces[f, j]`` and ``faces[f, (j + 1) % 3]``. The ``*_ptr``/``*_idx`` pairs are
    CSR: the faces of edge ``e`` are ``edge_face_idx[edge_face_ptr[e]:edge_face_ptr[e + 1]]``.
    ``face_neighbors[f, j]`` is the face across ``face_edges[f, j]``: -1 on a boundary edge, -2 on
    a non-manifold one.
    """

    vertices: np.ndarray
    faces: np.ndarray
    edges: np.ndarray
    face_edges: np.ndarray
    edge_face_ptr: np.ndarray
    edge_face_idx: np.ndarray
    face_neighbors: np.ndarray
    vertex_face_ptr: np.ndarray
    vertex_face_idx: np.ndarray
    vertex_edge_ptr: np.ndarray
    vertex_edge_idx: np.ndarray
    boundary_edges: np.ndarray
    nonmanifold_edges: np.ndarray
    normals: np.ndarray
    referenced: np.ndarray

    @property
    def n_vertices(self) -> int:
        return self.vertices.shape[0]

    @property
    def n_faces(self) -> int:
        return self.faces.shape[0]

    @property
    def n_edges(self) -> int:
        return self.edges.shape[0]

    @cached_property
    def locality_renumbering(self) -> Renumbering:
        """:func:`renumber` by :func:`locality_order`, computed on first use and kept.

        ``edge_lbp`` runs its kernel on it; a Topology passed to several calls (channels,
        radii) renumbers once, not on every call (0.1 s of serial work at 100K vertices).
        """
        return renumber(self)


def clean_faces(faces: np.ndarray) -> np.ndarray:
    """Drop faces that repeat a vertex index and later copies of duplicate faces (order kept)."""
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.shape[0] == 0:
        return f.reshape(0, 3)
    if f.min() < 0:  # the kernel indexes by vertex: no negative index may reach it
        raise MeshError("face indices must be >= 0 (0-based vertex indices expected)")
    return f[_topo.clean_mask(f, int(f.max()) + 1)]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit length; zero where the normal is undefined).

    The weight of a face is its area because the face normal is taken from the unnormalised
    cross product. Each vertex sums its faces in face order (one serial pass), so the result
    does not depend on threads.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
        raise MeshError(
            f"face indices must lie in [0, {v.shape[0] - 1}]: the faces refer to vertices "
            "that do not exist (0-based indices expected)"
        )
    return _topo.vertex_normals(v, f)


def topology(vertices, faces) -> Topology:
    """Build the adjacency of a triangle mesh.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)

    Returns
    -------
    Topology
        Unique edges, edge-face, vertex-face and vertex-edge adjacency as CSR arrays, boundary
        (one face) and non-manifold (three or more faces) edge flags, area-weighted unit normals
        and which vertices any face references.

    Raises
    ------
    MeshError
        As :func:`validate_mesh`, or when no face is left after dropping degenerate ones.

    Notes
    -----
    ``edgelbp._kernels.topology``: vectorised numpy around a few small Numba loops, linear
    time: every grouping is a stable counting sort, so the arrays are those of stable sorts
    and ``np.unique``.
    """
    v, f = validate_mesh(vertices, faces)
    announce_compile(*TOPOLOGY_KERNELS)
    n = v.shape[0]
    f = f[_topo.clean_mask(f, n)]
    m = f.shape[0]
    if m == 0:
        raise MeshError(
            "every face repeats a vertex index, so the mesh has no surface: check the face list"
        )
    edges, half_edge = _topo.unique_edges(f, n)
    n_edges = edges.shape[0]
    face_of_half = np.repeat(np.arange(m, dtype=np.int32), 3)
    ef_ptr, ef_idx = _topo.csr(half_edge, face_of_half, n_edges)
    count = np.diff(ef_ptr)
    vf_ptr, vf_idx = _topo.csr(f.ravel(), face_of_half, n)
    ve_ptr, ve_idx = _topo.csr(
        edges.ravel().astype(np.int64), np.repeat(np.arange(n_edges, dtype=np.int32), 2), n
    )
    return Topology(
        vertices=v,
        faces=f.astype(np.int32),
        edges=edges,
        face_edges=half_edge.astype(np.int32).reshape(m, 3),
        edge_face_ptr=ef_ptr,
        edge_face_idx=ef_idx,
        face_neighbors=_topo.face_neighbors(half_edge, ef_ptr, ef_idx).reshape(m, 3),
        vertex_face_ptr=vf_ptr,
        vertex_face_idx=vf_idx,
        vertex_edge_ptr=ve_ptr,
        vertex_edge_idx=ve_idx,
        boundary_edges=count == 1,
        nonmanifold_edges=count > 2,
        normals=_topo.vertex_normals(v, f),
        referenced=np.diff(vf_ptr) > 0,
    )


def mean_edge_length(vertices, faces) -> float:
    """Mean length of the unique edges of a triangle mesh."""
    v, f = validate_mesh(vertices, faces)
    e, _ = _topo.unique_edges(clean_faces(f), v.shape[0])
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def locality_order(vertices: np.ndarray) -> np.ndarray:
    """A vertex order along a space-filling (Morton, Z-order) curve, ties by index.

    Vertices close in space come close in this order, whatever the input order: the ring
    kernel, which reads a vertex's neighbourhood, then finds it in nearby memory.

    Parameters
    ----------
    vertices : ndarray of float64, shape (n, 3)

    Returns
    -------
    order : ndarray of int64, shape (n,)
        ``vertices[order]`` is the mesh's vertex array in curve order.
    """
    return np.argsort(_topo.morton_codes(np.ascontiguousarray(vertices)), kind="stable")


@dataclass(frozen=True)
class Renumbering:
    """A mesh with its vertices in another order, in the arrays the ring kernel reads.

    Vertex ``i`` is the input's ``order[i]`` (``rank`` is the inverse: input vertex ``v`` is
    ``rank[v]``). Faces keep their corners' order and edges their orientation; ``edge_key[k]``
    is the input id of edge ``k``. Fields are as in :class:`Topology`.
    """

    order: np.ndarray
    rank: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    face_edges: np.ndarray
    edges: np.ndarray
    edge_key: np.ndarray
    face_neighbors: np.ndarray
    vertex_face_ptr: np.ndarray
    vertex_face_idx: np.ndarray

    @classmethod
    def identity(cls, topo: Topology) -> Renumbering:
        """The mesh as it is (its own arrays, edge keys 0..n_edges - 1)."""
        index = np.arange(topo.n_vertices)
        return cls(
            order=index,
            rank=index,
            vertices=topo.vertices,
            faces=topo.faces,
            face_edges=topo.face_edges,
            edges=topo.edges,
            edge_key=np.arange(topo.n_edges, dtype=np.uint32),
            face_neighbors=topo.face_neighbors,
            vertex_face_ptr=topo.vertex_face_ptr,
            vertex_face_idx=topo.vertex_face_idx,
        )

    def to_new(self, a: np.ndarray) -> np.ndarray:
        """A per-vertex array of the input, in the new vertex order."""
        return np.ascontiguousarray(a[self.order])

    def to_input(self, a: np.ndarray) -> np.ndarray:
        """A per-vertex array in the new order, back in the input's order."""
        return a[self.rank]


def renumber(topo: Topology, order: np.ndarray | None = None) -> Renumbering:
    """Renumber a mesh's vertices (by :func:`locality_order` by default), faces and edges.

    Parameters
    ----------
    topo : Topology
    order : ndarray of int, shape (n,), optional
        A permutation of the vertices: new vertex i is ``order[i]``.

    Returns
    -------
    Renumbering
    """
    order = locality_order(topo.vertices) if order is None else np.asarray(order, np.int64)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.shape[0])
    faces, face_edges, edges, edge_key, neighbors, vf_ptr, vf_idx = _topo.renumber(
        order, topo.faces, topo.face_edges, topo.edges, topo.face_neighbors
    )
    return Renumbering(
        order=order,
        rank=rank,
        vertices=np.ascontiguousarray(topo.vertices[order]),
        faces=faces,
        face_edges=face_edges,
        edges=edges,
        edge_key=edge_key,
        face_neighbors=neighbors,
        vertex_face_ptr=vf_ptr,
        vertex_face_idx=vf_idx,
    )

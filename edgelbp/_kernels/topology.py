"""Mesh topology: face cleaning, unique edges, CSR adjacency, normals, Morton renumbering.

Called only through :func:`edgelbp.mesh.topology`, :func:`edgelbp.mesh.renumber` and
:func:`edgelbp.mesh.vertex_normals`, which validate the input. Every grouping is a stable
counting sort (radix sort for keys of several integers), O(n + m), so the results equal the
stable ``np.argsort`` / ``np.unique`` ones of the numpy formulation bit for bit, and normal sums
run in the order ``np.bincount`` uses.

Only the loops numpy cannot do in linear time, or does several times slower, are Numba
kernels (``counting_sort``, ``_number_runs``, ``face_neighbors_into``, ``vertex_normals_into``,
``_lowest``, ``_gather_renamed``), each with one signature and writing into arrays the caller
allocates; the rest is vectorised numpy around them. Each Numba function, and each
``np.empty`` / ``min`` / ``max`` / ``copy`` specialisation inside one, costs compile time on a
cold cache: the former ten kernels (allocating inside) took 8.1 s of CPU to compile on a 2-vCPU
AMD EPYC (Zen 1, loaded machine), these take 2.3 s, for the same run time on a 163K-vertex
sphere.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TINY = np.finfo(np.float64).tiny  # a constant to the kernels (np.finfo costs compile time)


@njit(cache=True)
def counting_sort(order, keys, n, ptr, out):
    """Stable counting sort of ``order`` by ``keys[order]`` (integers in [0, n)) into ``out``.

    An empty ``order`` stands for every index in turn (keys read in sequence, not gathered).
    Fills ``ptr`` (n + 1) with the CSR pointers: key k is at ``out[ptr[k]:ptr[k + 1]]``.
    All arrays int64, one-dimensional and contiguous, allocated by the caller.
    """
    every = order.shape[0] == 0
    for k in range(n + 1):
        ptr[k] = 0
    for i in range(out.shape[0]):
        ptr[keys[i if every else order[i]] + 1] += 1
    for k in range(n):
        ptr[k + 1] += ptr[k]
    for i in range(out.shape[0]):
        o = i if every else order[i]
        k = keys[o]
        out[ptr[k]] = o
        ptr[k] += 1
    # ptr[k] now holds the start of key k + 1.
    for k in range(n, 0, -1):
        ptr[k] = ptr[k - 1]
    ptr[0] = 0


_EVERY = np.empty(0, np.int64)


def sort_by(keys: np.ndarray, n: int, order: np.ndarray | None = None):
    """``order`` (default: every index) stably sorted by ``keys[order]``, and the pointers.

    Returns ``(sorted_order, ptr)``, both int64; ``keys`` are integers in [0, n).
    """
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    order = _EVERY if order is None else np.ascontiguousarray(order, dtype=np.int64)
    out = np.empty(order.shape[0] if order.shape[0] else keys.shape[0], np.int64)
    ptr = np.empty(n + 1, np.int64)
    counting_sort(order, keys, n, ptr, out)
    return out, ptr


def clean_mask(faces: np.ndarray, n: int) -> np.ndarray:
    """Faces to keep: no repeated vertex index, and only the first copy of a duplicate face.

    Two faces are duplicates when they hold the same three vertices in any order.
    """
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    keep = (a != b) & (b != c) & (c != a)
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    mid = a + b + c - lo - hi
    order = None
    for key in (hi, mid, lo):
        order, _ = sort_by(key, n, order)
    # Sorted lexicographically with ties in input order: the first of a run is the first copy.
    # A face repeating an index never equals one that does not, so those need no skipping.
    same = np.ones(order.shape[0] - 1, dtype=bool)
    for key in (lo, mid, hi):
        s = key[order]
        same &= s[1:] == s[:-1]
    keep[order[1:][same]] = False
    return keep


@njit(cache=True)
def _number_runs(order, lo, hi, half_edge, first):
    # Half-edges sorted by (lo, hi): each run of equal pairs is one edge, numbered in order;
    # first[e] is a half-edge of edge e. Returns the number of edges.
    count = 0
    for i in range(order.shape[0]):
        h = order[i]
        if i == 0 or lo[h] != lo[order[i - 1]] or hi[h] != hi[order[i - 1]]:
            first[count] = h
            count += 1
        half_edge[h] = count - 1
    return count


def unique_edges(faces: np.ndarray, n: int):
    """Unique edges sorted by (low, high) vertex, and the edge of each half-edge.

    Half-edge ``3 f + j`` runs from ``faces[f, j]`` to ``faces[f, (j + 1) % 3]``. Returns
    ``edges`` (int32, (n_edges, 2), low first) and ``half_edge`` (int64, 3 m).
    """
    after = faces[:, [1, 2, 0]]
    lo = np.minimum(faces, after).ravel()
    hi = np.maximum(faces, after).ravel()
    order, _ = sort_by(hi, n)
    order, _ = sort_by(lo, n, order)
    half_edge = np.empty(order.shape[0], dtype=np.int64)
    first = np.empty(order.shape[0], dtype=np.int64)
    first = first[: _number_runs(order, lo, hi, half_edge, first)]
    return np.stack([lo[first], hi[first]], axis=1).astype(np.int32), half_edge


def csr(keys: np.ndarray, values: np.ndarray, n: int):
    """CSR of ``values`` grouped by ``keys`` in [0, n), input order kept in each group.

    Returns ``ptr`` (int64, n + 1) and ``idx`` (int32).
    """
    order, ptr = sort_by(keys, n)
    return ptr, values[order].astype(np.int32, copy=False)


@njit(cache=True)
def face_neighbors_into(half_edge, ef_ptr, ef_idx, out):
    """Face across each half-edge: the other face of a two-face edge, -1 boundary, -2 else."""
    for h in range(half_edge.shape[0]):
        e = half_edge[h]
        count = ef_ptr[e + 1] - ef_ptr[e]
        if count == 2:
            first = ef_idx[ef_ptr[e]]
            out[h] = ef_idx[ef_ptr[e] + 1] if first == h // 3 else first
        elif count == 1:
            out[h] = -1
        else:
            out[h] = -2


def face_neighbors(half_edge: np.ndarray, ef_ptr: np.ndarray, ef_idx: np.ndarray) -> np.ndarray:
    """Face across each half-edge (``face_neighbors_into``), int32."""
    out = np.empty(half_edge.shape[0], np.int32)
    face_neighbors_into(half_edge, ef_ptr, ef_idx, out)
    return out


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, zero where undefined (see ``vertex_normals_into``)."""
    out = np.zeros((vertices.shape[0], 3))
    vertex_normals_into(vertices, faces, out, np.zeros(vertices.shape[0]))
    return out


@njit(cache=True)
def vertex_normals_into(vertices, faces, out, ref):
    """Area-weighted unit vertex normals into ``out`` (zeroed, (n, 3)), zero where undefined.

    ``ref`` (zeroed, (n,)) receives each vertex's sum of face-normal lengths. Face normals are
    the cross products ``np.cross`` computes, term for term; the per-vertex sums run over faces
    in order, as ``np.bincount`` does, so the result is the numpy one bit for bit (see
    mesh.vertex_normals).
    """
    n = vertices.shape[0]
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        a0 = vertices[i1, 0] - vertices[i0, 0]
        a1 = vertices[i1, 1] - vertices[i0, 1]
        a2 = vertices[i1, 2] - vertices[i0, 2]
        b0 = vertices[i2, 0] - vertices[i0, 0]
        b1 = vertices[i2, 1] - vertices[i0, 1]
        b2 = vertices[i2, 2] - vertices[i0, 2]
        c0 = a1 * b2 - a2 * b1
        c1 = a2 * b0 - a0 * b2
        c2 = a0 * b1 - a1 * b0
        scale = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        for j in range(3):
            v = faces[f, j]
            out[v, 0] += c0
            out[v, 1] += c1
            out[v, 2] += c2
            ref[v] += scale
    for v in range(n):
        length = np.sqrt(out[v, 0] * out[v, 0] + out[v, 1] * out[v, 1] + out[v, 2] * out[v, 2])
        # Below this the direction is rounding noise (opposite faces cancelling), not a normal.
        if length > 1e-12 * (ref[v] if ref[v] > _TINY else _TINY):
            for c in range(3):
                out[v, c] /= length
        else:
            for c in range(3):
                out[v, c] = 0.0


def _spread(x: np.ndarray) -> np.ndarray:
    # The 21 low bits of x, moved to every third bit (bit i to bit 3 i); in place.
    x &= 0x1FFFFF
    for shift, mask in (
        (32, 0x1F00000000FFFF),
        (16, 0x1F0000FF0000FF),
        (8, 0x100F00F00F00F00F),
        (4, 0x10C30C30C30C30C3),
        (2, 0x1249249249249249),
    ):
        x |= x << shift
        x &= mask
    return x


def morton_codes(vertices: np.ndarray) -> np.ndarray:
    """Z-order (Morton) code of each vertex, positions quantised to 2**21 steps per axis.

    One scale for the three axes (the largest extent), so that the curve's cells are cubes.
    """
    axes = np.ascontiguousarray(vertices.T)  # one row per axis: contiguous reductions
    lo = axes.min(axis=1)
    extent = float((axes.max(axis=1) - lo).max())
    scale = (2**21 - 1) / extent if extent > 0 else 0.0
    codes = np.zeros(axes.shape[1], dtype=np.int64)
    for c in range(3):
        codes |= _spread(((axes[c] - lo[c]) * scale).astype(np.int64)) << c
    return codes


@njit(cache=True)
def _lowest(rank, rows, out):
    # out[i] = the lowest rank of the vertices of row i (a face, an edge).
    for i in range(rows.shape[0]):
        low = rank[rows[i, 0]]
        for j in range(1, rows.shape[1]):
            r = rank[rows[i, j]]
            if r < low:
                low = r
        out[i] = low


@njit(cache=True)
def _gather_renamed(order, rows, rank, out):
    # out[i, j] = rank[rows[order[i], j]]; negative entries (no neighbour) are kept.
    for i in range(order.shape[0]):
        for j in range(rows.shape[1]):
            x = rows[order[i], j]
            out[i, j] = rank[x] if x >= 0 else x


def _inverse(order: np.ndarray) -> np.ndarray:
    rank = np.empty(order.shape[0], dtype=np.int64)
    rank[order] = np.arange(order.shape[0])
    return rank


def _renamed(order, rows, rank) -> np.ndarray:
    out = np.empty(rows.shape, np.int32)
    _gather_renamed(order, np.ascontiguousarray(rows, np.int32), rank, out)
    return out


def _sorted_by_lowest(rank, rows, n):
    key = np.empty(rows.shape[0], np.int64)
    _lowest(rank, np.ascontiguousarray(rows, np.int32), key)
    return sort_by(key, n)[0]


def renumber(order, faces, face_edges, edges, face_neighbors):
    """The mesh with vertex ``order[i]`` renamed i, faces and edges renumbered to match.

    Faces and edges are put in order of their lowest new vertex (ties in the old order), so
    that what one vertex touches lies close in memory. Faces keep their corner order and edges
    their orientation: new edge ``k`` runs from the new name of ``edges[edge_key[k], 0]`` to
    that of ``edges[edge_key[k], 1]``. Returns new faces, face_edges, edges, edge_key (the old
    id of each new edge), face_neighbors, and the vertex-face CSR of the new faces.
    """
    n, m = order.shape[0], faces.shape[0]
    rank = _inverse(order)
    face_order = _sorted_by_lowest(rank, faces, n)
    edge_order = _sorted_by_lowest(rank, edges, n)
    new_faces = _renamed(face_order, faces, rank)
    vf_ptr, vf_idx = csr(new_faces.ravel(), np.repeat(np.arange(m, dtype=np.int32), 3), n)
    return (
        new_faces,
        _renamed(face_order, face_edges, _inverse(edge_order)),
        _renamed(edge_order, edges, rank),
        edge_order.astype(np.uint32),
        _renamed(face_order, face_neighbors, _inverse(face_order)),
        vf_ptr,
        vf_idx,
    )

"""Numba kernels for mesh topology: face cleaning, unique edges, CSR adjacency, normals.

Called only through :func:`edgelbp.mesh.topology` and :func:`edgelbp.mesh.vertex_normals`,
which validate the input. Every sort here is a stable counting sort (radix sort for keys of
several integers), O(n + m), so the results equal the stable ``np.argsort`` / ``np.unique``
ones of the numpy formulation bit for bit, and sums run in the order ``np.bincount`` uses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TINY = np.finfo(np.float64).tiny  # a constant to the kernels (np.finfo costs compile time)


@njit(cache=True)
def counting_order(keys, n):
    """Stable permutation sorting ``keys`` (integers in [0, n)), and the CSR pointers.

    Returns ``order`` (int64, len(keys)) with ``keys[order]`` non-decreasing and equal keys in
    input order, and ``ptr`` (int64, n + 1) with key k at ``order[ptr[k]:ptr[k + 1]]``.
    """
    ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(keys.shape[0]):
        ptr[keys[i] + 1] += 1
    for k in range(n):
        ptr[k + 1] += ptr[k]
    pos = ptr[:-1].copy()
    order = np.empty(keys.shape[0], dtype=np.int64)
    for i in range(keys.shape[0]):
        k = keys[i]
        order[pos[k]] = i
        pos[k] += 1
    return order, ptr


@njit(cache=True)
def _refine(order, keys, n):
    # One pass of an LSD radix sort: stable counting sort of ``order`` by ``keys[order]``.
    ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(order.shape[0]):
        ptr[keys[order[i]] + 1] += 1
    for k in range(n):
        ptr[k + 1] += ptr[k]
    out = np.empty_like(order)
    for i in range(order.shape[0]):
        k = keys[order[i]]
        out[ptr[k]] = order[i]
        ptr[k] += 1
    return out


@njit(cache=True)
def clean_mask(faces, n):
    """Faces to keep: no repeated vertex index, and only the first copy of a duplicate face.

    Two faces are duplicates when they hold the same three vertices in any order.
    """
    m = faces.shape[0]
    s = np.empty((m, 3), dtype=np.int64)
    keep = np.empty(m, dtype=np.bool_)
    for i in range(m):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        keep[i] = a != b and b != c and c != a
        if a > b:
            a, b = b, a
        if b > c:
            b, c = c, b
        if a > b:
            a, b = b, a
        s[i, 0], s[i, 1], s[i, 2] = a, b, c
    order = np.arange(m)
    for col in (2, 1, 0):
        order = _refine(order, s[:, col].copy(), n)
    # Sorted lexicographically with ties in input order: the first of a run is the first copy.
    prev = -1
    for i in range(m):
        f = order[i]
        if not keep[f]:
            continue
        if prev >= 0 and s[f, 0] == s[prev, 0] and s[f, 1] == s[prev, 1] and s[f, 2] == s[prev, 2]:
            keep[f] = False
        else:
            prev = f
    return keep


@njit(cache=True)
def unique_edges(faces, n):
    """Unique edges sorted by (low, high) vertex, and the edge of each half-edge.

    Half-edge ``3 f + j`` runs from ``faces[f, j]`` to ``faces[f, (j + 1) % 3]``. Returns
    ``edges`` (int32, (n_edges, 2), low first) and ``half_edge`` (int64, 3 m).
    """
    m = faces.shape[0]
    lo = np.empty(3 * m, dtype=np.int64)
    hi = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        for j in range(3):
            a = faces[f, j]
            b = faces[f, (j + 1) % 3]
            lo[3 * f + j] = min(a, b)
            hi[3 * f + j] = max(a, b)
    order = _refine(np.arange(3 * m), hi, n)
    order = _refine(order, lo, n)
    half_edge = np.empty(3 * m, dtype=np.int64)
    count = 0
    for i in range(3 * m):
        h = order[i]
        if i == 0 or lo[h] != lo[order[i - 1]] or hi[h] != hi[order[i - 1]]:
            count += 1
        half_edge[h] = count - 1
    edges = np.empty((count, 2), dtype=np.int32)
    for i in range(3 * m):
        h = order[i]
        edges[half_edge[h], 0] = lo[h]
        edges[half_edge[h], 1] = hi[h]
    return edges, half_edge


@njit(cache=True)
def csr(keys, values, n):
    """CSR of ``values`` grouped by ``keys`` in [0, n), input order kept in each group.

    Returns ``ptr`` (int64, n + 1) and ``idx`` (int32).
    """
    order, ptr = counting_order(keys, n)
    idx = np.empty(keys.shape[0], dtype=np.int32)
    for i in range(order.shape[0]):
        idx[i] = values[order[i]]
    return ptr, idx


@njit(cache=True)
def face_neighbors(half_edge, ef_ptr, ef_idx):
    """Face across each half-edge: the other face of a two-face edge, -1 boundary, -2 else."""
    out = np.empty(half_edge.shape[0], dtype=np.int32)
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
    return out


@njit(cache=True)
def vertex_normals(vertices, faces):
    """Area-weighted unit vertex normals, zero where undefined (see mesh.vertex_normals).

    Face normals are the cross products ``np.cross`` computes, term for term; the per-vertex
    sums run over faces in order, as ``np.bincount`` does, so the result is the numpy one bit
    for bit.
    """
    n = vertices.shape[0]
    out = np.zeros((n, 3))
    ref = np.zeros(n)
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
    tiny = _TINY
    for v in range(n):
        length = np.sqrt(out[v, 0] * out[v, 0] + out[v, 1] * out[v, 1] + out[v, 2] * out[v, 2])
        # Below this the direction is rounding noise (opposite faces cancelling), not a normal.
        if length > 1e-12 * max(ref[v], tiny):
            for c in range(3):
                out[v, c] /= length
        else:
            for c in range(3):
                out[v, c] = 0.0
    return out


@njit(cache=True)
def _spread(x):
    # The 21 low bits of x, moved to every third bit (bit i to bit 3 i).
    x &= 0x1FFFFF
    x = (x | (x << 32)) & 0x1F00000000FFFF
    x = (x | (x << 16)) & 0x1F0000FF0000FF
    x = (x | (x << 8)) & 0x100F00F00F00F00F
    x = (x | (x << 4)) & 0x10C30C30C30C30C3
    x = (x | (x << 2)) & 0x1249249249249249
    return x


@njit(cache=True)
def morton_codes(vertices):
    """Z-order (Morton) code of each vertex, positions quantised to 2**21 steps per axis.

    One scale for the three axes (the largest extent), so that the curve's cells are cubes.
    """
    n = vertices.shape[0]
    # Explicit loops, not .min() / .max(): those reductions were 1 s of the cold compile.
    lo = vertices[0].copy()
    hi = vertices[0].copy()
    for v in range(1, n):
        for c in range(3):
            lo[c] = min(lo[c], vertices[v, c])
            hi[c] = max(hi[c], vertices[v, c])
    extent = 0.0
    for c in range(3):
        extent = max(extent, hi[c] - lo[c])
    scale = (2**21 - 1) / extent if extent > 0 else 0.0
    codes = np.empty(n, dtype=np.int64)
    for v in range(n):
        code = 0
        for c in range(3):
            q = np.int64((vertices[v, c] - lo[c]) * scale)
            code |= _spread(q) << c
        codes[v] = code
    return codes


@njit(cache=True)
def renumber(order, faces, face_edges, edges, face_neighbors):
    """The mesh with vertex ``order[i]`` renamed i, faces and edges renumbered to match.

    Faces and edges are put in order of their lowest new vertex (ties in the old order), so
    that what one vertex touches lies close in memory. Faces keep their corner order and edges
    their orientation: new edge ``k`` runs from the new name of ``edges[edge_key[k], 0]`` to
    that of ``edges[edge_key[k], 1]``. Returns new faces, face_edges, edges, edge_key (the old
    id of each new edge), face_neighbors, and the vertex-face CSR of the new faces.
    """
    n = order.shape[0]
    m = faces.shape[0]
    n_edges = edges.shape[0]
    rank = np.empty(n, dtype=np.int64)
    for i in range(n):
        rank[order[i]] = i
    key = np.empty(m, dtype=np.int64)
    for f in range(m):
        key[f] = min(rank[faces[f, 0]], rank[faces[f, 1]], rank[faces[f, 2]])
    face_order, _ = counting_order(key, n)
    ekey = np.empty(n_edges, dtype=np.int64)
    for e in range(n_edges):
        ekey[e] = min(rank[edges[e, 0]], rank[edges[e, 1]])
    edge_order, _ = counting_order(ekey, n)
    face_rank = np.empty(m, dtype=np.int64)
    for i in range(m):
        face_rank[face_order[i]] = i
    edge_rank = np.empty(n_edges, dtype=np.int64)
    for i in range(n_edges):
        edge_rank[edge_order[i]] = i
    new_faces = np.empty((m, 3), dtype=np.int32)
    new_face_edges = np.empty((m, 3), dtype=np.int32)
    new_neighbors = np.empty((m, 3), dtype=np.int32)
    for i in range(m):
        f = face_order[i]
        for j in range(3):
            new_faces[i, j] = rank[faces[f, j]]
            new_face_edges[i, j] = edge_rank[face_edges[f, j]]
            g = face_neighbors[f, j]
            new_neighbors[i, j] = face_rank[g] if g >= 0 else g
    new_edges = np.empty((n_edges, 2), dtype=np.int32)
    edge_key = np.empty(n_edges, dtype=np.uint32)
    for i in range(n_edges):
        e = edge_order[i]
        new_edges[i, 0] = rank[edges[e, 0]]
        new_edges[i, 1] = rank[edges[e, 1]]
        edge_key[i] = e
    # int64 keys, as topology() passes them: one compiled csr and counting_order, not two.
    corner_vertex = np.empty(3 * m, dtype=np.int64)
    face_of_corner = np.empty(3 * m, dtype=np.int32)
    for i in range(3 * m):
        corner_vertex[i] = new_faces[i // 3, i % 3]
        face_of_corner[i] = i // 3
    vf_ptr, vf_idx = csr(corner_vertex, face_of_corner, n)
    return new_faces, new_face_edges, new_edges, edge_key, new_neighbors, vf_ptr, vf_idx

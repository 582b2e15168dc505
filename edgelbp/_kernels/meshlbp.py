"""Numba kernels of meshLBP (Werghi et al. 2015): ordered ring facets and their binary codes.

Arrays in, arrays out; call them only through :mod:`edgelbp.baselines.meshlbp`, which validates
the input and builds the adjacency.

Ring construction (Werghi's Fout/Fgap scheme). The disk is the set of facets already collected
(the central facet, then rings 1..k). Its outer boundary is a closed loop of vertices
``v_0 .. v_{L-1}``, walked along the half-edges of the disk facets (so that the disk is on the
left for consistently oriented faces). Ring ``k + 1`` is, for each ``v_i`` in turn, the fan of
facets outside the disk around ``v_i``: it starts at the "Fout" facet across the boundary edge
``(v_{i-1}, v_i)``, rotates away from the disk through the "Fgap" facets and ends at the Fout
facet across ``(v_i, v_{i+1})``, which is also where the fan of ``v_{i+1}`` starts and is taken
once. On a regular mesh (valence 6) rings hold 12, 24, 36, ... facets.

A facet is admissible when every ring is built without meeting a mesh-boundary or non-manifold
edge and every disk except the last has a single simple boundary loop (no pinched vertex, no
enclosed hole); otherwise its reason is recorded.

Marks on facets and vertices are stamps (the central facet's id times the ring count plus the
ring), so they never need resetting between central facets.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# Reasons a facet is not admissible (the values of ``edgelbp.rings.Reason``).
ADMISSIBLE = 0
BOUNDARY = 1
MULTIPLY_CONNECTED = 2
NON_MANIFOLD = 3
DEGENERATE = 4

_MAX_FAN = 1024  # a vertex with more incident facets is treated as degenerate


@njit(cache=True, inline="always")
def _across(f, e, ef_ptr, ef_idx):
    """The other facet of edge ``e`` (seen from facet ``f``); -1 on a boundary, -2 non-manifold."""
    a = ef_ptr[e]
    b = ef_ptr[e + 1]
    if b - a == 1:
        return -1
    if b - a != 2:
        return -2
    g = ef_idx[a]
    if g == f:
        return ef_idx[a + 1]
    return g


@njit(cache=True, inline="always")
def _local(F, f, v):
    for j in range(3):
        if F[f, j] == v:
            return j
    return -1


@njit(cache=True)
def _rings_of(c, mesh, n_rings, work):
    """Build the ordered rings of central facet ``c`` into ``ring_buf`` / ``ring_ptr``.

    ``mesh`` is (F, face_edges, edge_face_ptr, edge_face_idx) and ``work`` the workspace
    (:func:`new_workspace`), both tuples of arrays.

    ``ring_ptr[k]:ring_ptr[k + 1]`` delimits ring ``k + 1`` in ``ring_buf``. Returns the reason
    code: ADMISSIBLE when all ``n_rings`` rings were built, else why not (the rings built so far
    stay in the buffers).
    """
    F, face_edges, ef_ptr, ef_idx = mesh
    fmark, vmark, vnext, vowner, loop, owner, ring_buf, ring_ptr = work
    cap = ring_buf.shape[0]
    loop_cap = loop.shape[0]
    base = c * (n_rings + 1)
    disk = base + 1  # facet stamp: in the disk grown from c
    for k in range(n_rings + 1):
        ring_ptr[k] = 0
    fmark[c] = disk
    L = 3
    for j in range(3):
        loop[j] = F[c, j]
        owner[j] = c
    count = 0
    for k in range(n_rings):
        start = count
        for i in range(L):
            v = loop[i]
            prev = loop[(i - 1 + L) % L]
            nxt = loop[(i + 1) % L]
            # Fout across the boundary edge (prev, v), owned by a disk facet.
            inner = owner[(i - 1 + L) % L]
            jp = _local(F, inner, prev)
            if jp < 0:
                return DEGENERATE
            g = _across(inner, face_edges[inner, jp], ef_ptr, ef_idx)
            if g == -1:
                return BOUNDARY
            if g == -2:
                return NON_MANIFOLD
            # Rotate about v away from the disk (Fgap facets) up to the Fout across (v, nxt).
            came = prev
            steps = 0
            while True:
                steps += 1
                if steps > _MAX_FAN:
                    return DEGENERATE
                if fmark[g] == disk:
                    return MULTIPLY_CONNECTED  # the fan runs into the disk: pinched vertex
                jv = _local(F, g, v)
                if jv < 0:
                    return DEGENERATE
                a = F[g, (jv + 1) % 3]
                b = F[g, (jv + 2) % 3]
                if a == came:
                    out = b
                    e = face_edges[g, (jv + 2) % 3]  # edge (b, v)
                elif b == came:
                    out = a
                    e = face_edges[g, jv]  # edge (v, a)
                else:
                    return DEGENERATE
                # A fan's first facet is the previous fan's last one: keep it once.
                if steps > 1:
                    if count >= cap:
                        return DEGENERATE
                    ring_buf[count] = g
                    count += 1
                if out == nxt:
                    break
                g2 = _across(g, e, ef_ptr, ef_idx)
                if g2 == -1:
                    return BOUNDARY
                if g2 == -2:
                    return NON_MANIFOLD
                came = out
                g = g2
        # A facet can touch the loop at two places; keep its first occurrence.
        w = start
        for t in range(start, count):
            f = ring_buf[t]
            if fmark[f] == disk:
                continue
            fmark[f] = disk
            ring_buf[w] = f
            w += 1
        count = w
        ring_ptr[k + 1] = count
        if count - start < 3:
            return DEGENERATE
        if k == n_rings - 1:
            break
        # Outer boundary of the grown disk: half-edges of the new ring's facets whose other
        # facet is outside, chained tail to head.
        vstamp = base + k + 2
        n_half = 0
        first_v = -1
        for t in range(start, count):
            f = ring_buf[t]
            for j in range(3):
                o = _across(f, face_edges[f, j], ef_ptr, ef_idx)
                if o == -1:
                    return BOUNDARY
                if o == -2:
                    return NON_MANIFOLD
                if fmark[o] == disk:
                    continue
                a = F[f, j]
                if vmark[a] == vstamp:
                    return MULTIPLY_CONNECTED  # pinched: two boundary half-edges leave a
                vmark[a] = vstamp
                vnext[a] = F[f, (j + 1) % 3]
                vowner[a] = f
                n_half += 1
                if first_v < 0:
                    first_v = a
        if n_half < 3 or n_half > loop_cap:
            return DEGENERATE
        v = first_v
        L = 0
        while True:
            if vmark[v] != vstamp:
                return DEGENERATE  # the faces are not consistently oriented
            loop[L] = v
            owner[L] = vowner[v]
            L += 1
            v = vnext[v]
            if v == first_v or L >= n_half:
                break
        if v != first_v or L != n_half:
            return MULTIPLY_CONNECTED  # several boundary loops: the disk encloses a hole
    return ADMISSIBLE


@njit(cache=True, inline="always")
def _sample_index(j, size, P):
    """Index of the j-th of P samples on a ring of ``size`` facets (every k-th on ring k)."""
    return (j * size) // P


@njit(cache=True)
def _lbp_range(lo, hi, mesh, h, n_rings, P, work, values, reason, sizes):
    ring_buf, ring_ptr = work[6], work[7]
    for c in range(lo, hi):
        r = _rings_of(c, mesh, n_rings, work)
        reason[c] = r
        hc = h[c]
        for k in range(n_rings):
            size = ring_ptr[k + 1] - ring_ptr[k]
            sizes[c, k] = size if size > 0 else 0
            if r != ADMISSIBLE:
                values[c, k] = -1
                continue
            cnt = 0
            for j in range(P):
                f = ring_buf[ring_ptr[k] + _sample_index(j, size, P)]
                if h[f] > hc:
                    cnt += 1
            values[c, k] = cnt


@njit(cache=True)
def new_workspace(n_faces, n_vertices, n_rings, cap):
    """One thread's workspace of :func:`_rings_of`: facet and vertex stamps, the boundary's
    successor and owning facet per vertex, the loop's vertices and owners, every ring's facets
    (``ring_buf``, capacity ``cap``) and the ring offsets (``ring_ptr``)."""
    return (
        np.full(n_faces, -1, dtype=np.int64),
        np.full(n_vertices, -1, dtype=np.int64),
        np.zeros(n_vertices, dtype=np.int64),
        np.zeros(n_vertices, dtype=np.int64),
        np.zeros(cap, dtype=np.int64),
        np.zeros(cap, dtype=np.int64),
        np.zeros(cap, dtype=np.int64),
        np.zeros(n_rings + 1, dtype=np.int64),
    )


@njit(cache=True, parallel=True)
def mesh_lbp_all(mesh, h, n_rings, P, n_vertices, n_chunks, cap, values, reason, sizes):
    """meshLBP of every facet: ``values[f, k]`` = #{sampled facets of ring k+1 with h > h[f]}.

    ``mesh`` is (F, face_edges, edge_face_ptr, edge_face_idx). ``values`` is -1 and
    ``reason[f]`` non-zero where facet ``f`` is not admissible; ``sizes`` holds the ring sizes
    (0 for rings not built). Facets are split into ``n_chunks`` contiguous chunks, each with its
    own workspace (the results do not depend on the split).
    """
    m = mesh[0].shape[0]
    for t in prange(n_chunks):
        lo = (m * t) // n_chunks
        hi = (m * (t + 1)) // n_chunks
        work = new_workspace(m, n_vertices, n_rings, cap)
        _lbp_range(lo, hi, mesh, h, n_rings, P, work, values, reason, sizes)


@njit(cache=True)
def mesh_lbp_rings_one(c, mesh, n_rings, work):
    """Ordered rings of one facet (for pictures and tests); returns the reason code."""
    return _rings_of(c, mesh, n_rings, work)

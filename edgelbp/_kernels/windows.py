"""Pooling per-vertex codes over surface windows: the localisation kernels.

Arrays in, arrays out; call them only through :func:`edgelbp.locate.locate`, which validates
the input.

The window of vertex v is the set of vertices reached from v over mesh edges without leaving
the open ball of radius ``window`` about v: the connected part of the surface's vertex graph
inside the ball that contains v. So a window never jumps a thin gap between two sheets (their
vertices are in the ball but not connected to v inside it). Each window is grown by a
breadth-first walk from v, so its cost is proportional to its size (never to the mesh), and
its code histogram is counted over the vertices reached: an integer count per (ring, value), so the
result does not depend on the visiting order, the block split or the thread count. Each code
column (a ring of one radius) counts the vertices admissible for it, so the codes of several
radii pool in one walk. :func:`mean_over_windows` averages a float per vertex over the same
windows (locate's score averaging; weighted, the relief's low-pass), summed in walk order,
which the mesh alone fixes.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, error_model="numpy")
def ball_walk(v, V, adj_ptr, adj_idx, r2, stamp, queue):
    """Breadth-first walk from v over mesh edges inside the open ball of squared radius r2.

    Fills ``queue[:n]`` with the vertices reached, in walk order, and returns n; marks them
    ``stamp[u] = v + 1`` (so ``stamp`` is reused across vertices without clearing).
    """
    vx, vy, vz = V[v, 0], V[v, 1], V[v, 2]
    tag = np.int32(v + 1)
    stamp[v] = tag
    queue[0] = v
    head, tail = 0, 1
    while head < tail:
        u = queue[head]
        head += 1
        for e in range(adj_ptr[u], adj_ptr[u + 1]):
            w = adj_idx[e]
            if stamp[w] == tag:
                continue
            dx = V[w, 0] - vx
            dy = V[w, 1] - vy
            dz = V[w, 2] - vz
            if dx * dx + dy * dy + dz * dz < r2:
                stamp[w] = tag
                queue[tail] = w
                tail += 1
    return tail


@njit(cache=True, error_model="numpy")
def _pool_one(v, V, adj_ptr, adj_idx, codes, admissible, w2, nbins, stamp, queue, out):
    # Integer counts: the same histogram whatever the order the walk visits the window in.
    # Column k counts the vertices admissible for it (several radii: each its own); returns
    # the fewest admissible vertices of any column.
    rings = codes.shape[1]
    for i in range(ball_walk(v, V, adj_ptr, adj_idx, w2, stamp, queue)):
        u = queue[i]
        for k in range(rings):
            if admissible[u, k]:
                out[k * nbins + codes[u, k]] += 1
    fewest = np.int32(2**31 - 1)
    for k in range(rings):
        count = np.int32(0)
        for c in range(nbins):
            count += out[k * nbins + c]
        fewest = min(fewest, count)
    return fewest


@njit(cache=True, parallel=True, error_model="numpy")
def pool_counts(V, adj_ptr, adj_idx, codes, admissible, window, nbins, chunk, nblocks):
    """Code counts of the window of each vertex of ``chunk``.

    Parameters
    ----------
    V : float64 (n, 3)
    adj_ptr, adj_idx : int64 (n + 1,), int32 (2 E,)
        Vertex adjacency over the mesh edges (CSR).
    codes : int16 (n, k)
        Per-vertex codes (one column per ring, of each radius), values in 0..nbins - 1
        where admissible.
    admissible : bool (n, k)
        Which vertices count in each column.
    window : float
        Radius of the ball.
    nbins : int
        samples + 1.
    chunk : int64 (m,)
        The vertices whose windows are pooled.
    nblocks : int
        Number of blocks the chunk is split into (each allocates its workspace once).

    Returns
    -------
    counts : int32 (m, k * nbins)
        Row i, entry j * nbins + c: vertices of the window admissible for column j with code
        c there.
    n_in : int32 (m,)
        The fewest admissible vertices of any column in the window (all columns alike for
        one radius).
    """
    n = V.shape[0]
    m = chunk.shape[0]
    rings = codes.shape[1]
    counts = np.zeros((m, rings * nbins), np.int32)
    n_in = np.zeros(m, np.int32)
    w2 = window * window
    step = (m + nblocks - 1) // nblocks
    for b in prange(nblocks):
        # Stamps are vertex ids + 1, so each block's workspace is zeroed once, not per vertex.
        stamp = np.zeros(n, np.int32)
        queue = np.empty(n, np.int32)
        for i in range(b * step, min(m, (b + 1) * step)):
            n_in[i] = _pool_one(
                chunk[i],
                V,
                adj_ptr,
                adj_idx,
                codes,
                admissible,
                w2,
                nbins,
                stamp,
                queue,
                counts[i],
            )
    return counts, n_in


@njit(cache=True, error_model="numpy")
def ball_position(V, u, vx, vy, vz, r):
    """Position of vertex u about (vx, vy, vz) in units of r, and its weight (1 - d^2/r^2)^2."""
    p0 = (V[u, 0] - vx) / r
    p1 = (V[u, 1] - vy) / r
    p2 = (V[u, 2] - vz) / r
    q = 1.0 - (p0 * p0 + p1 * p1 + p2 * p2)
    return p0, p1, p2, q * q


@njit(cache=True, parallel=True, error_model="numpy")
def mean_over_windows(V, adj_ptr, adj_idx, values, window, chunk, nblocks, weighted):
    """Mean of the finite ``values`` over the window of each vertex of ``chunk``: plain
    (locate's score averaging), or ``weighted`` by (1 - d^2 / window^2)^2 as the relief's fits
    weigh their ball (the relief's low-pass).

    Parameters
    ----------
    V, adj_ptr, adj_idx
        As in :func:`pool_counts`.
    values : float64 (n,)
        Per-vertex values; NaN ones are left out.
    window : float
        Radius of the ball.
    chunk : int64 (m,)
    nblocks : int
    weighted : bool

    Returns
    -------
    mean : float64 (m,)
        NaN where the window holds no finite value. Each window is summed in its walk order,
        which depends on the mesh alone: the same bits for any thread count.
    """
    n = V.shape[0]
    m = chunk.shape[0]
    out = np.empty(m, np.float64)
    w2 = window * window
    step = (m + nblocks - 1) // nblocks
    for b in prange(nblocks):
        stamp = np.zeros(n, np.int32)
        queue = np.empty(n, np.int32)
        for i in range(b * step, min(m, (b + 1) * step)):
            v = chunk[i]
            vx, vy, vz = V[v, 0], V[v, 1], V[v, 2]
            total = 0.0
            wsum = 0.0
            for j in range(ball_walk(v, V, adj_ptr, adj_idx, w2, stamp, queue)):
                u = queue[j]
                x = values[u]
                if x == x:
                    if weighted:
                        w = ball_position(V, u, vx, vy, vz, window)[3]
                        total += w * x
                        wsum += w
                    else:
                        total += x
                        wsum += 1.0
            out[i] = total / wsum if wsum > 0.0 else np.nan
    return out

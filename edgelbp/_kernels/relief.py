"""Relief at a stated scale: local surface fits over a ball, the relief kernels.

Arrays in, arrays out; call them only through :func:`edgelbp.signals.relief`, which validates
the input.

The neighbourhood of vertex v at scale r is the set of vertices reached from v over mesh edges
without leaving the open ball of radius r about v (as in ``windows``: it never jumps the gap
between two sheets), each weighted by (1 - d^2 / r^2)^2, d the distance to v. Over it the kernel
fits, in coordinates divided by r (so the fits are scale-free):

- a plane (weighted centroid c, normal n = eigenvector of the least eigenvalue of the weighted
  covariance, turned to agree with v's vertex normal): column 0 is (v - c) . n, the height of v
  over the smoothed surface; column 2 is the angle between v's normal and n;
- a quadric z = a + b x + c y + d x^2 + e x y + f y^2 in the plane's frame centred at v: column 1
  is -a, the height of v over the fitted quadric (column 0's value where the fit is singular).

Every vertex is computed alone, in the order of its breadth-first walk, so the result does not
depend on the block split or the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .windows import ball_position, ball_walk


@njit(cache=True, error_model="numpy")
def _solve6(a, b):
    # Gaussian elimination with partial pivoting on a 6 x 6 system (a, b overwritten);
    # returns False when a pivot is negligible (the fit is singular).
    n = 6
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if abs(a[p, k]) < 1e-10:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            m = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= m * a[k, j]
            b[i] -= m * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= a[k, j] * b[j]
        b[k] = s / a[k, k]
    return True


@njit(cache=True, error_model="numpy")
def _fit_one(v, V, N, adj_ptr, adj_idx, r, stamp, queue, out):
    vx, vy, vz = V[v, 0], V[v, 1], V[v, 2]
    nv = N[v]
    if nv[0] == 0.0 and nv[1] == 0.0 and nv[2] == 0.0:
        return  # a vertex in no face: no normal, no relief
    tail = ball_walk(v, V, adj_ptr, adj_idx, r * r, stamp, queue)
    # Weighted centroid and covariance, in units of r about v.
    wsum = 0.0
    c = np.zeros(3)
    for i in range(tail):
        p0, p1, p2, w = ball_position(V, queue[i], vx, vy, vz, r)
        wsum += w
        c[0] += w * p0
        c[1] += w * p1
        c[2] += w * p2
    c /= wsum
    cov = np.zeros((3, 3))
    p = np.empty(3)
    for i in range(tail):
        p0, p1, p2, w = ball_position(V, queue[i], vx, vy, vz, r)
        p[0], p[1], p[2] = p0 - c[0], p1 - c[1], p2 - c[2]
        for a in range(3):
            for b in range(3):
                cov[a, b] += w * p[a] * p[b]
    if tail < 3:
        return  # an isolated vertex or a single edge: flat by definition
    _, vec = np.linalg.eigh(cov)  # ascending eigenvalues: column 0 is the plane's normal
    n = vec[:, 0].copy()
    dot = n[0] * nv[0] + n[1] * nv[1] + n[2] * nv[2]
    if dot < 0.0:
        n = -n
        dot = -dot
    t1 = vec[:, 1].copy()
    t2 = np.cross(n, t1)
    # v sits at the origin: its height over the plane through c is -(c . n).
    plane = -(c[0] * n[0] + c[1] * n[1] + c[2] * n[2])
    out[0] = plane
    out[2] = np.arccos(min(dot, 1.0))
    out[1] = plane
    if tail < 6:
        return
    ata = np.zeros((6, 6))
    atz = np.zeros(6)
    row = np.empty(6)
    for i in range(tail):
        p0, p1, p2, w = ball_position(V, queue[i], vx, vy, vz, r)
        x = p0 * t1[0] + p1 * t1[1] + p2 * t1[2]
        y = p0 * t2[0] + p1 * t2[1] + p2 * t2[2]
        z = p0 * n[0] + p1 * n[1] + p2 * n[2]
        row[0], row[1], row[2] = 1.0, x, y
        row[3], row[4], row[5] = x * x, x * y, y * y
        for a in range(6):
            atz[a] += w * row[a] * z
            for b in range(6):
                ata[a, b] += w * row[a] * row[b]
    if _solve6(ata, atz):
        out[1] = -atz[0]


@njit(cache=True, parallel=True, error_model="numpy")
def fit_relief(V, N, adj_ptr, adj_idx, r, nblocks):
    """Plane height, quadric height and normal deviation of every vertex at scale ``r``.

    Parameters
    ----------
    V, N : float64 (n, 3)
        Positions and unit vertex normals (zero rows for vertices in no face).
    adj_ptr, adj_idx : int64 (n + 1,), int32 (2 E,)
        Vertex adjacency over the mesh edges (CSR).
    r : float
        Radius of the ball (the scale).
    nblocks : int
        Number of blocks the vertices are split into (each allocates its workspace once).

    Returns
    -------
    float64 (n, 3)
        Per vertex: height over the fitted plane / r, height over the fitted quadric / r, angle
        (radians) between the vertex normal and the plane's normal. Zero for vertices in no face.
    """
    n = V.shape[0]
    out = np.zeros((n, 3))
    step = (n + nblocks - 1) // nblocks
    for b in prange(nblocks):
        stamp = np.zeros(n, np.int32)
        queue = np.empty(n, np.int32)
        for v in range(b * step, min(n, (b + 1) * step)):
            _fit_one(v, V, N, adj_ptr, adj_idx, r, stamp, queue, out[v])
    return out

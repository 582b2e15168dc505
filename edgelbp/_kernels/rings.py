"""The ring operator's Numba kernels.

Arrays in, arrays out; call them only through :mod:`edgelbp.rings`, which validates the input.
The definitions (ring, admissibility, start point, sampling) are those of SPEC.md; the
comments here explain the implementation choices only.

Per-vertex cost is proportional to the neighbourhood: the region is grown face by face from the
vertex (never scanning the mesh), and the per-thread marks on faces and edges are stamps from a
per-thread clock, so they are reset only when the int32 clock wraps (every ~2^31 / (N_r + 1)
vertices).

Indices are kept unsigned (uint32 arrays, ``np.uint32(...)`` where one is computed): Numba
checks every signed index for a negative value to wrap around, and that check cost a fifth of
the kernel's time.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

# Reasons a vertex is not admissible (mirrored by ``rings.Reason``).
ADMISSIBLE = 0
BOUNDARY = 1
MULTIPLY_CONNECTED = 2
NON_MANIFOLD = 3
DEGENERATE = 4
UNREFERENCED = 5
_OVERFLOW = -1  # workspace too small: the caller grows it and retries the vertex

_CLOCK_MAX = np.int64(2**31 - 1)
_NONE = np.uint32(2**32 - 1)  # no neighbouring cut point; no edge stamp yet


@njit(cache=True, inline="always", error_model="numpy")
def _d2(V, i, vx, vy, vz):
    dx = V[i, 0] - vx
    dy = V[i, 1] - vy
    dz = V[i, 2] - vz
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always", error_model="numpy")
def _edge_gap2(V, a, b, ca, cb, vx, vy, vz):
    """Squared distance from the vertex to edge a -> b, whose ends are at ``ca``, ``cb``.

    Evaluated from the edge's first endpoint ``a = edges[e, 0]``, with the arithmetic of
    ``_edge_cuts``, so that growing the region (the segment meets the ball of radius r when
    this is < r^2) and cutting the edge always agree.
    """
    gap = min(ca, cb)
    dx = V[b, 0] - V[a, 0]
    dy = V[b, 1] - V[a, 1]
    dz = V[b, 2] - V[a, 2]
    A = dx * dx + dy * dy + dz * dz
    B = (V[a, 0] - vx) * dx + (V[a, 1] - vy) * dy + (V[a, 2] - vz) * dz
    if B >= 0.0 or -B >= A:
        return gap
    return min(gap, ca - B * B / A)


@njit(cache=True, inline="always", error_model="numpy")
def _add_face(V, F, f, vx, vy, vz, stamp, face_tag, faces, face_d2, nf):
    # Face f joins the region as its nf-th face. The squared distances of its vertices are
    # computed once per vertex v and reused by every ring (region growth, inside test, cuts).
    face_tag[f] = stamp
    faces[nf] = f
    for j in range(3):
        face_d2[nf, j] = _d2(V, F[f, j], vx, vy, vz)
    return nf + 1


@njit(cache=True, inline="always", error_model="numpy")
def _edge_cuts(V, a, b, ca, cb, vx, vy, vz, r2):
    """Parameters t along edge a = edges[e, 0] -> b = edges[e, 1] where it crosses the sphere.

    Returns (count, t_lo, t_hi). A vertex at distance exactly r is outside and its cut is the
    vertex itself (t exactly 0 or 1). The roots use the cancellation-free forms of the
    quadratic A t^2 + 2 B t + C = 0, and the two-cut test uses the same d_min^2 < r^2 as
    ``_edge_gap2``, so faces sharing the edge always agree. ``ca`` and ``cb`` are the squared
    distances of a and b to the vertex, as ``_d2`` computes them.
    """
    ina = ca < r2
    inb = cb < r2
    if ina and inb:
        return 0, 0.0, 0.0
    dx = V[b, 0] - V[a, 0]
    dy = V[b, 1] - V[a, 1]
    dz = V[b, 2] - V[a, 2]
    A = dx * dx + dy * dy + dz * dz
    B = (V[a, 0] - vx) * dx + (V[a, 1] - vy) * dy + (V[a, 2] - vz) * dz
    C = ca - r2
    if ina:  # a inside, b outside: the larger root
        if cb == r2:
            return 1, 1.0, 1.0
        s = np.sqrt(max(B * B - A * C, 0.0))
        den = B + s
        t = -C / den if den > 0.0 else 1.0
        t = min(max(t, 0.0), 1.0)
        return 1, t, t
    if inb:  # a outside, b inside: the smaller root
        s = np.sqrt(max(B * B - A * C, 0.0))
        den = -B + s
        t = C / den if den > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        return 1, t, t
    if B >= 0.0 or -B >= A:
        return 0, 0.0, 0.0
    dmin2 = ca - B * B / A
    if not dmin2 < r2:
        return 0, 0.0, 0.0
    s = np.sqrt(A * (r2 - dmin2))
    den = -B + s
    thi = 1.0 if cb == r2 else min(den / A, 1.0)
    tlo = max(C / den, 0.0)
    if tlo > thi:
        tlo = thi
    return 2, tlo, thi


@njit(cache=True, error_model="numpy")
def _alloc_workspace(cap, nr, P):
    # Sizes follow from the face capacity: per ring a face adds at most 3 edges and 6 cuts;
    # cut ids run on across the rings, so every ring's loop stays addressable until sampling.
    faces = np.empty(cap, np.uint32)
    face_d2 = np.empty((cap, 3), np.float64)
    act = np.empty(cap, np.uint32)
    pend = np.empty(3 * cap, np.int32)
    pend_gap = np.empty(3 * cap, np.float64)
    slot_n = np.empty(3 * cap * nr, np.int8)
    cut_pos = np.empty((6 * cap * nr, 3), np.float64)
    cut_h = np.empty(6 * cap * nr, np.float64)
    cut_key = np.empty(6 * cap * nr, np.int64)
    cut_nb = np.empty((6 * cap * nr, 2), np.uint32)
    cut_seen = np.empty(6 * cap * nr, np.bool_)
    loop = np.empty(6 * cap, np.uint32)
    best = np.empty(6 * cap, np.uint32)
    loop_seg = np.empty(6 * cap, np.float64)
    best_seg = np.empty(6 * cap, np.float64)
    ring_ids = np.empty((nr, 6 * cap), np.uint32)
    ring_seg = np.empty((nr, 6 * cap), np.float64)
    ring_n = np.empty(nr, np.int64)
    ring_rev = np.empty(nr, np.bool_)
    ring_start = np.empty(nr, np.uint32)
    samp_pos = np.empty((nr, P, 3), np.float64)
    samp_h = np.empty((nr, P), np.float64)
    evs = np.empty(6, np.uint32)
    ring_xyz = np.empty((3, 6 * cap), np.float64)
    cand = np.empty(6 * cap, np.uint32)
    tots = np.empty(6 * cap, np.float64)
    ring_cuts = np.empty(6 * cap, np.uint32)
    return (
        faces,
        act,
        pend,
        slot_n,
        cut_pos,
        cut_h,
        cut_key,
        cut_nb,
        cut_seen,
        loop,
        best,
        loop_seg,
        best_seg,
        ring_ids,
        ring_seg,
        ring_n,
        ring_rev,
        ring_start,
        samp_pos,
        samp_h,
        evs,
        face_d2,
        ring_xyz,
        cand,
        tots,
        ring_cuts,
        pend_gap,
    )


@njit(cache=True, error_model="numpy")
def _vertex(v, mesh, radii, P, hole_tol, tags, ws, out_val, out_tr, out_start, oriented):
    """edgeLBP of vertex v: fills out_val/out_tr (nr,) and out_start (3,); returns the reason.

    ``mesh`` is (V, F, face_edges, edges, edge_key, face_nb, vf_ptr, vf_idx, normals, h), with
    F, face_edges, edges and vf_idx as uint32. Edge e is oriented edges[e, 0] -> edges[e, 1]
    (cut parameters, cut order) and cut points are ordered by ``edge_key[e]``, so a caller that
    renumbers the mesh internally gets the same bits by passing the original orientation and
    ids. ``tags`` is the per-thread (face_tag, edge_mark, clock): int32 face
    stamps, uint32 edge (stamp, slot) pairs (one cache line) and the thread's clock (1,).
    Every call, retries included, takes fresh stamps.
    With ``oriented`` the rings' counter-clockwise direction and the sample positions are also
    found (for pictures): values and transitions do not depend on them.
    """
    V, F, face_edges, edges, edge_key, face_nb, vf_ptr, vf_idx, normals, h = mesh
    face_tag, edge_mark, clock = tags
    (
        faces,
        act,
        pend,
        slot_n,
        cut_pos,
        cut_h,
        cut_key,
        cut_nb,
        cut_seen,
        loop,
        best,
        loop_seg,
        best_seg,
        ring_ids,
        ring_seg,
        ring_n,
        ring_rev,
        ring_start,
        samp_pos,
        samp_h,
        evs,
        face_d2,
        ring_xyz,
        cand,
        tots,
        ring_cuts,
        pend_gap,
    ) = ws
    cap = faces.shape[0]
    nr = radii.shape[0]
    if vf_ptr[v + 1] == vf_ptr[v]:
        return UNREFERENCED
    nx, ny, nz = normals[v, 0], normals[v, 1], normals[v, 2]
    if nx == 0.0 and ny == 0.0 and nz == 0.0:
        return DEGENERATE
    vx, vy, vz = V[v, 0], V[v, 1], V[v, 2]
    if clock[0] > _CLOCK_MAX - nr - 1:
        face_tag[:] = -1
        edge_mark[:, 0] = _NONE
        clock[0] = 0
    stamp = clock[0] + 1  # faces; ring k's edges use stamp + k
    clock[0] = stamp + nr

    nf = 0
    for i in range(vf_ptr[v], vf_ptr[v + 1]):
        f = vf_idx[i]
        if face_tag[f] != stamp:
            if nf == cap:
                return _OVERFLOW
            nf = _add_face(V, F, f, vx, vy, vz, stamp, face_tag, faces, face_d2, nf)
    head = 0
    npend = 0
    nact = 0
    nact_from = 0
    nslot = 0
    for k in range(nr):
        r = radii[k]
        r2 = r * r
        # Grow the region: half-edges blocked at the previous radius first, then new faces.
        keep = 0
        for i in range(npend):
            g = pend[i]
            if g >= 0 and face_tag[np.uint32(g)] == stamp:
                continue
            if pend_gap[i] < r2:
                if g == -1:
                    return BOUNDARY
                if g < -1:
                    return NON_MANIFOLD
                if nf == cap:
                    return _OVERFLOW
                nf = _add_face(V, F, np.uint32(g), vx, vy, vz, stamp, face_tag, faces, face_d2, nf)
            else:
                pend[keep] = g
                pend_gap[keep] = pend_gap[i]
                keep += 1
        npend = keep
        while head < nf:
            li = np.uint32(head)
            f = faces[li]
            head += 1
            for j in range(3):
                g = face_nb[f, j]
                # Most edges lead back into the region: skip them before any geometry.
                if g >= 0 and face_tag[np.uint32(g)] == stamp:
                    continue
                j1 = j + 1 if j < 2 else 0
                dp = face_d2[li, j]
                dq = face_d2[li, j1]
                gap = 0.0
                if not (dp < r2 or dq < r2):
                    e = face_edges[f, j]
                    if edges[e, 0] == F[f, j]:
                        gap = _edge_gap2(V, edges[e, 0], edges[e, 1], dp, dq, vx, vy, vz)
                    else:
                        gap = _edge_gap2(V, edges[e, 0], edges[e, 1], dq, dp, vx, vy, vz)
                if gap < r2:
                    if g == -1:
                        return BOUNDARY
                    if g < -1:
                        return NON_MANIFOLD
                    if nf == cap:
                        return _OVERFLOW
                    nf = _add_face(
                        V, F, np.uint32(g), vx, vy, vz, stamp, face_tag, faces, face_d2, nf
                    )
                else:
                    # Blocked at this radius: kept with its gap for the larger ones.
                    pend[npend] = g
                    pend_gap[npend] = gap
                    npend += 1

        # Chords of the faces that cross the sphere; faces wholly inside stay inside.
        for i in range(nact_from, nf):
            act[nact] = i
            nact += 1
        nact_from = nf
        estamp = stamp + k
        ncut = 0
        keep = 0
        for i in range(nact):
            li = act[i]
            f = faces[li]
            dd0 = face_d2[li, 0]
            dd1 = face_d2[li, 1]
            dd2 = face_d2[li, 2]
            in0 = dd0 < r2
            if in0 and dd1 < r2 and dd2 < r2:
                continue
            act[keep] = li
            keep += 1
            # Cut events around the face boundary, in walking order. An edge with both ends
            # inside has no cut and gets no slot; cuts are along edges[e, 0] -> edges[e, 1].
            nev = 0
            for j in range(3):
                j1 = j + 1 if j < 2 else 0
                dp = dd0 if j == 0 else (dd1 if j == 1 else dd2)
                dq = dd1 if j == 0 else (dd2 if j == 1 else dd0)
                if dp < r2 and dq < r2:
                    continue
                e = face_edges[f, j]
                a = edges[e, 0]
                b = edges[e, 1]
                forward = F[f, j] == a
                if edge_mark[e, 0] != estamp:
                    edge_mark[e, 0] = estamp
                    s = np.uint32(nslot)
                    nslot += 1
                    edge_mark[e, 1] = s
                    if forward:
                        c, tlo, thi = _edge_cuts(V, a, b, dp, dq, vx, vy, vz, r2)
                    else:
                        c, tlo, thi = _edge_cuts(V, a, b, dq, dp, vx, vy, vz, r2)
                    slot_n[s] = c
                    for rt in range(c):
                        t = tlo if rt == 0 else thi
                        cid = np.uint32(2 * s + rt)
                        if t == 0.0:
                            for d in range(3):
                                cut_pos[cid, d] = V[a, d]
                            cut_h[cid] = h[a]
                        elif t == 1.0:
                            for d in range(3):
                                cut_pos[cid, d] = V[b, d]
                            cut_h[cid] = h[b]
                        else:
                            for d in range(3):
                                cut_pos[cid, d] = V[a, d] + t * (V[b, d] - V[a, d])
                            # h(a) + t (h(b) - h(a)) is exactly h(a) on flat colour.
                            cut_h[cid] = h[a] + t * (h[b] - h[a])
                        cut_key[cid] = 2 * np.int64(edge_key[e]) + rt
                        cut_nb[cid, 0] = _NONE
                        cut_nb[cid, 1] = _NONE
                        cut_seen[cid] = False
                        ring_cuts[ncut] = cid
                        ncut += 1
                else:
                    s = edge_mark[e, 1]
                    c = slot_n[s]
                for rr in range(c):
                    rt = rr if forward else c - 1 - rr
                    evs[nev] = 2 * s + rt
                    nev += 1
            if nev == 0:
                continue
            if nev & 1:
                return DEGENERATE
            # The first event is an exit when the walk starts inside; pair exit -> next entry.
            first = 0 if in0 else 1
            for q in range(nev // 2):
                # Wrap by comparison: an integer modulo here costs more than the geometry.
                qa = first + 2 * q
                qb = qa + 1
                ca = evs[np.uint32(qa if qa < nev else qa - nev)]
                cb = evs[np.uint32(qb if qb < nev else qb - nev)]
                # A chord links two cut points; on a manifold each cut point has two.
                if cut_nb[ca, 0] == _NONE:
                    cut_nb[ca, 0] = cb
                elif cut_nb[ca, 1] == _NONE:
                    cut_nb[ca, 1] = cb
                else:
                    return DEGENERATE
                if cut_nb[cb, 0] == _NONE:
                    cut_nb[cb, 0] = ca
                elif cut_nb[cb, 1] == _NONE:
                    cut_nb[cb, 1] = ca
                else:
                    return DEGENERATE
        nact = keep

        # Chain the cut points into closed loops; the longest is the ring, the others holes.
        best_len = -1.0
        second = -1.0
        nbest = 0
        dist_best = 0
        # The ring's cuts in increasing id, as they were made.
        for ic in range(ncut):
            c0 = ring_cuts[ic]
            if cut_seen[c0]:
                continue
            if cut_nb[c0, 1] == _NONE:
                return DEGENERATE  # an open chain: the region is not a surface here
            cut_seen[c0] = True
            loop[0] = c0
            nl = 0  # segments so far, then points
            length = 0.0
            ndist = 0
            prev = c0
            px, py, pz = cut_pos[c0, 0], cut_pos[c0, 1], cut_pos[c0, 2]
            cur = cut_nb[c0, 0]
            while True:
                cx, cy, cz = cut_pos[cur, 0], cut_pos[cur, 1], cut_pos[cur, 2]
                dx = cx - px
                dy = cy - py
                dz = cz - pz
                sl = np.sqrt(dx * dx + dy * dy + dz * dz)
                loop_seg[nl] = sl
                nl += 1
                length += sl
                if sl > 0.0:
                    ndist += 1
                if cur == c0:
                    break
                if cut_seen[cur] or cut_nb[cur, 1] == _NONE:
                    return DEGENERATE
                cut_seen[cur] = True
                loop[nl] = cur
                nxt = cut_nb[cur, 1] if cut_nb[cur, 0] == prev else cut_nb[cur, 0]
                prev = cur
                cur = nxt
                px, py, pz = cx, cy, cz
            if length > best_len:
                second = best_len
                best_len = length
                loop, best = best, loop
                loop_seg, best_seg = best_seg, loop_seg
                nbest = nl
                dist_best = ndist
            elif length > second:
                second = length
        if nbest == 0:
            return DEGENERATE  # the region is a closed surface inside the ball
        if second >= 0.0 and second >= hole_tol * best_len:
            return MULTIPLY_CONNECTED
        if dist_best < 3:
            return DEGENERATE
        # Canonical traversal: from the cut with the smallest key toward its smaller neighbour,
        # so the raw order depends neither on face orientation nor on the growth order.
        imin = 0
        for q in range(1, nbest):
            if cut_key[best[q]] < cut_key[best[imin]]:
                imin = q
        step = 1
        before = imin - 1 if imin > 0 else nbest - 1
        after = imin + 1 if imin < nbest - 1 else 0
        if nbest > 2 and cut_key[best[before]] < cut_key[best[after]]:
            step = -1
        # Segment lengths come from the chaining, so sampling needs no square roots.
        idx = imin
        for q in range(nbest):
            ring_ids[k, q] = best[idx]
            if step == 1:
                ring_seg[k, q] = best_seg[idx]
                idx = idx + 1 if idx < nbest - 1 else 0
            else:
                idx = idx - 1 if idx > 0 else nbest - 1
                ring_seg[k, q] = best_seg[idx]
        ring_n[k] = nbest
        ring_rev[k] = False
        if oriented:
            ox, oy, oz = 0.0, 0.0, 0.0
            for q in range(nbest):
                ca = ring_ids[k, q]
                cb = ring_ids[k, q + 1 if q < nbest - 1 else 0]
                ax = cut_pos[ca, 0] - vx
                ay = cut_pos[ca, 1] - vy
                az = cut_pos[ca, 2] - vz
                bx = cut_pos[cb, 0] - vx
                by = cut_pos[cb, 1] - vy
                bz = cut_pos[cb, 2] - vz
                ox += ay * bz - az * by
                oy += az * bx - ax * bz
                oz += ax * by - ay * bx
            ring_rev[k] = nx * ox + ny * oy + nz * oz < 0.0

    # Start point on the largest ring: max h, then farthest from the others, then lowest index.
    K = nr - 1
    nK = ring_n[K]
    hmax = cut_h[ring_ids[K, 0]]
    for q in range(1, nK):
        if cut_h[ring_ids[K, q]] > hmax:
            hmax = cut_h[ring_ids[K, q]]
    ncand = 0
    for q in range(nK):
        if cut_h[ring_ids[K, q]] == hmax:
            cand[ncand] = q
            ncand += 1
    ibest = cand[0]
    if ncand > 1:
        # Flat colour makes every point a candidate and this O(nK^2) sum the dominant cost on
        # black-and-white data. Both branches add the distances to q in the order u = 0, 1, ...
        # (and (-d)^2 = d^2 exactly), so they give the same bits; the second runs in SIMD lanes.
        if 4 * ncand < nK:
            for i in range(ncand):
                q = cand[i]
                tot = 0.0
                for u in range(nK):
                    dx = cut_pos[ring_ids[K, u], 0] - cut_pos[ring_ids[K, q], 0]
                    dy = cut_pos[ring_ids[K, u], 1] - cut_pos[ring_ids[K, q], 1]
                    dz = cut_pos[ring_ids[K, u], 2] - cut_pos[ring_ids[K, q], 2]
                    tot += np.sqrt(dx * dx + dy * dy + dz * dz)
                tots[q] = tot
        else:
            for u in range(nK):
                for d in range(3):
                    ring_xyz[d, u] = cut_pos[ring_ids[K, u], d]
                tots[u] = 0.0
            xs = ring_xyz[0]
            ys = ring_xyz[1]
            zs = ring_xyz[2]
            for u in range(nK):
                x = xs[u]
                y = ys[u]
                z = zs[u]
                for q in range(nK):
                    dx = xs[q] - x
                    dy = ys[q] - y
                    dz = zs[q] - z
                    tots[q] += np.sqrt(dx * dx + dy * dy + dz * dz)
        # Candidates in increasing q: the strict > keeps the lowest index on exact ties.
        best_sum = -1.0
        for i in range(ncand):
            if tots[cand[i]] > best_sum:
                best_sum = tots[cand[i]]
                ibest = cand[i]
    cs = ring_ids[K, ibest]
    sx, sy, sz = cut_pos[cs, 0], cut_pos[cs, 1], cut_pos[cs, 2]
    out_start[0] = sx
    out_start[1] = sy
    out_start[2] = sz
    ring_start[K] = ibest
    for k in range(nr):
        nk = ring_n[k]
        if k != K:
            ring_start[k] = _closest_to_start(
                cut_pos, cut_h, ring_ids[k], nk, sx, sy, sz, vx, vy, vz, nx, ny, nz
            )
        i0 = ring_start[k]
        # Samples at arc length j L / P, walked in the canonical direction; the oriented
        # (counter-clockwise) order is a relabelling j -> P - j, applied below.
        total = 0.0
        for q in range(i0, nk):
            total += ring_seg[k, q]
        for q in range(i0):
            total += ring_seg[k, q]
        seg = 0
        a = i0
        b = a + 1 if a < nk - 1 else 0
        seglen = ring_seg[k, a]
        acc = 0.0
        hv = h[v]
        ones = 0
        trans = 0
        bit0 = False
        prevbit = False
        for j in range(P):
            target = j * total / P
            while acc + seglen < target and seg < nk - 1:
                acc += seglen
                seg += 1
                a = b
                b = a + 1 if a < nk - 1 else 0
                seglen = ring_seg[k, a]
            if seglen > 0.0:
                u = min(max((target - acc) / seglen, 0.0), 1.0)
            else:
                u = 0.0
            if u == 0.0:
                hs = cut_h[ring_ids[k, a]]
            else:
                hs = cut_h[ring_ids[k, a]] + u * (cut_h[ring_ids[k, b]] - cut_h[ring_ids[k, a]])
            jj = j
            if ring_rev[k] and j > 0:
                jj = P - j
            if oriented:
                samp_h[k, jj] = hs
                ia = ring_ids[k, a]
                ib = ring_ids[k, b]
                for d in range(3):
                    samp_pos[k, jj, d] = cut_pos[ia, d] + u * (cut_pos[ib, d] - cut_pos[ia, d])
            bit = hv < hs
            if bit:
                ones += 1
            if j == 0:
                bit0 = bit
            elif bit != prevbit:
                trans += 1
            prevbit = bit
        if prevbit != bit0:
            trans += 1
        out_val[k] = ones
        out_tr[k] = trans
    return ADMISSIBLE


@njit(cache=True)
def _closest_to_start(pos, hs, ids, nk, sx, sy, sz, vx, vy, vz, nx, ny, nz):
    """Index of the ring point closest to the start point p~ of the largest ring.

    Mirror-symmetric neighbourhoods put two points at the same distance (up to rounding that
    depends on the vertex numbering), so near-ties (relative 1e-9) go to the larger h, then to
    the first point counter-clockwise from p~: never to an index.
    """
    dbest = np.inf
    for q in range(nk):
        dx = pos[ids[q], 0] - sx
        dy = pos[ids[q], 1] - sy
        dz = pos[ids[q], 2] - sz
        dbest = min(dbest, dx * dx + dy * dy + dz * dz)
    tol = dbest * (1.0 + 1e-9)
    ux, uy, uz = sx - vx, sy - vy, sz - vz
    ibest = -1
    hbest = -np.inf
    abest = np.inf
    for q in range(nk):
        dx = pos[ids[q], 0] - sx
        dy = pos[ids[q], 1] - sy
        dz = pos[ids[q], 2] - sz
        if dx * dx + dy * dy + dz * dz > tol:
            continue
        hq = hs[ids[q]]
        wx, wy, wz = pos[ids[q], 0] - vx, pos[ids[q], 1] - vy, pos[ids[q], 2] - vz
        cx = uy * wz - uz * wy
        cy = uz * wx - ux * wz
        cz = ux * wy - uy * wx
        ang = np.arctan2(nx * cx + ny * cy + nz * cz, ux * wx + uy * wy + uz * wz)
        if ang < 0.0:
            ang += 2.0 * np.pi
        htol = 1e-12 * max(abs(hq), abs(hbest), 1.0)
        if ibest < 0 or hq > hbest + htol or (abs(hq - hbest) <= htol and ang < abest):
            ibest = q
            hbest = hq
            abest = ang
    return ibest


@njit(cache=True, parallel=True, error_model="numpy")
def edge_lbp_all(
    V,
    F,
    face_edges,
    edges,
    edge_key,
    face_nb,
    vf_ptr,
    vf_idx,
    normals,
    h,
    radii,
    P,
    hole_tol,
    block,
    nthreads,
):
    """edgeLBP of every vertex; ``nthreads`` must be ``numba.get_num_threads()``.

    Returns values, transitions (n, nr) int16, reason (n,) int8,
    start (n, 3) float64. Results do not depend on the number of threads."""
    n = V.shape[0]
    nr = radii.shape[0]
    values = np.full((n, nr), -1, np.int16)
    trans = np.full((n, nr), -1, np.int16)
    reason = np.zeros(n, np.int8)
    start = np.full((n, 3), np.nan)
    face_tag = np.full((nthreads, F.shape[0]), -1, np.int32)
    edge_mark = np.full((nthreads, edges.shape[0], 2), _NONE, np.uint32)
    clocks = np.zeros((nthreads, 1), np.int64)
    nblocks = (n + block - 1) // block
    mesh = (V, F, face_edges, edges, edge_key, face_nb, vf_ptr, vf_idx, normals, h)
    for blk in prange(nblocks):
        tid = numba.get_thread_id()
        tags = (face_tag[tid], edge_mark[tid], clocks[tid])
        cap = 512
        ws = _alloc_workspace(cap, nr, P)
        val = np.empty(nr, np.int64)
        tr = np.empty(nr, np.int64)
        st = np.empty(3, np.float64)
        lo = blk * block
        hi = min(n, lo + block)
        v = lo
        while v < hi:
            res = _vertex(v, mesh, radii, P, hole_tol, tags, ws, val, tr, st, False)
            if res == _OVERFLOW:
                cap *= 2
                ws = _alloc_workspace(cap, nr, P)
                continue
            reason[v] = res
            if res == ADMISSIBLE:
                for k in range(nr):
                    values[v, k] = val[k]
                    trans[v, k] = tr[k]
                for d in range(3):
                    start[v, d] = st[d]
            v += 1
    return values, trans, reason, start


@njit(cache=True, error_model="numpy")
def edge_lbp_one(
    v, V, F, face_edges, edges, edge_key, face_nb, vf_ptr, vf_idx, normals, h, radii, P, hole_tol
):
    """edgeLBP of one vertex with its geometry: the oriented rings and the samples.

    Returns reason, values (nr,), transitions (nr,), start (3,), ring points (nr, K, 3) with
    counts (nr,) (each ring counter-clockwise from its start point), samples (nr, P, 3) and
    their h (nr, P) in counter-clockwise order.
    """
    nr = radii.shape[0]
    tags = (
        np.full(F.shape[0], -1, np.int32),
        np.full((edges.shape[0], 2), _NONE, np.uint32),
        np.zeros(1, np.int64),
    )
    mesh = (V, F, face_edges, edges, edge_key, face_nb, vf_ptr, vf_idx, normals, h)
    val = np.full(nr, -1, np.int64)
    tr = np.full(nr, -1, np.int64)
    st = np.full(3, np.nan)
    cap = 512
    while True:
        ws = _alloc_workspace(cap, nr, P)
        res = _vertex(v, mesh, radii, P, hole_tol, tags, ws, val, tr, st, True)
        if res != _OVERFLOW:
            break
        cap *= 2
    cut_pos = ws[4]
    ring_ids, _, ring_n, ring_rev, ring_start, samp_pos, samp_h = ws[13:20]
    kmax = 1
    if res == ADMISSIBLE:
        for k in range(nr):
            kmax = max(kmax, ring_n[k])
    pts = np.full((nr, kmax, 3), np.nan)
    counts = np.zeros(nr, np.int64)
    if res == ADMISSIBLE:
        for k in range(nr):
            nk = ring_n[k]
            counts[k] = nk
            for q in range(nk):
                src = (ring_start[k] - q) % nk if ring_rev[k] else (ring_start[k] + q) % nk
                for d in range(3):
                    pts[k, q, d] = cut_pos[ring_ids[k, src], d]
        return res, val, tr, st, pts, counts, samp_pos.copy(), samp_h.copy()
    return res, val, tr, st, pts, counts, np.full((nr, P, 3), np.nan), np.full((nr, P), np.nan)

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

One function per SPEC stage, called per vertex by ``_vertex`` in this order: ``_seed_region`` /
``_grow_region`` (region growth), ``_cut_ring`` (cut points and chords), ``_choose_loop``
(chaining into loops, the ring, holes), ``_order_ring`` (canonical order), ``_start_point``
(with ``_closest_to_start`` for the inner rings) and ``_sample_ring`` (samples and code); the
orientation SPEC gives the rings (counter-clockwise about the normal) changes no value or
transition, so it is found only for pictures, in ``edgelbp.rings``, from the workspace (the
kernel compiles nothing only pictures need). The stages read the named tuples ``Mesh``,
``Marks`` and ``Workspace``. They allocate nothing and are compiled without Numba's reference
counting (``_nrt=False``): with it, every workspace field read is an atomic increment and
decrement, which made the split kernel 12-20% slower than the single function it replaced.

The one entry point is ``edge_lbp_block`` (a range of vertices, without the GIL); the caller
allocates the workspaces and marks in numpy and runs blocks on its own threads. What that
layout saves in compile time (cold compile of the ring kernel, 37 s -> 13 s of CPU on an AMD
EPYC): each compiled function re-optimises and re-emits the code of every function it calls,
so the former chain stages -> ``_vertex`` -> parfor gufunc -> ``edge_lbp_all`` (and again
``edge_lbp_one``) handled the stage code five times; Python entry points for the stages
(unboxing the 25-array workspace) cost 3 s; allocations inside the kernels 2-4 s. Counters
start as ``np.int64(0)``: a literal 0 made Numba compile a stage twice (``Literal[int](0)``
on the first typing pass, then int64).

Compile target: the kernels are compiled for the host CPU (Numba's default); the package does
not pin one. Numba's cache keys each entry on the CPU name and feature string, so a cache is
never used on a different CPU (it recompiles there). Pinning ``haswell`` would fault (illegal
instruction) on x86 CPUs without AVX2/FMA, and ``NUMBA_CPU_NAME`` is process-wide, so it
would also retarget the user's own Numba code. On one Skylake-SP (AVX-512) host
``NUMBA_CPU_NAME=haswell`` made one thread 1.37x faster; users there can set it themselves.
On an AMD EPYC (Zen 1, host target znver1) the brick 256 x 256 grid mesh against
scikit-image's five-ring LBP measured 30.3x / 25.5x (znver1), 25.0x / 25.5x (haswell) and
26.0x / 34.0x (generic) in two rounds on a shared, loaded 2-vCPU VM: no target is clearly
better there.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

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
    if ina or inb:
        # One end inside: with a inside (sign 1) the larger root -C / (B + s), with b inside
        # (sign -1) the smaller root C / (-B + s). One formula with the sign (products by
        # +-1 are exact, so the same bits as two branches) and selects: which end is inside
        # is a coin toss the CPU would mispredict.
        sign = 1.0 if ina else -1.0
        s = np.sqrt(max(B * B - A * C, 0.0))
        den = sign * B + s
        t = (-sign * C) / den if den > 0.0 else (1.0 if ina else 0.0)
        t = min(max(t, 0.0), 1.0)
        if ina and cb == r2:
            t = 1.0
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


# The stages and _vertex are only called from compiled code: no Python entry point (it cost
# 3 s of a 20 s cold compile), no NRT. Tests call Python-callable copies (``callable_stage``).
_stage = njit(
    cache=True, error_model="numpy", _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True
)


def callable_stage(stage):
    """A copy of a stage that Python can call (for tests), compiled on first use, not cached."""
    return njit(stage.py_func, error_model="numpy", _nrt=False)


# The mesh as the kernels read it. F, face_edges and vf_idx are uint32. Edge e is oriented
# edges[e, 0] -> edges[e, 1] (cut parameters, cut order; ``edges`` of the topology) and cut
# points are ordered by edge_key[e], so a caller that renumbers the mesh internally gets the
# same bits by passing each edge's original orientation and id. The orientation is given per
# face: bit j of the uint8 face_forward[f] is set when face edge j, from corner j to corner
# j + 1, is oriented that way (edges[e, 0] == F[f, j]), so that the kernels take an edge's
# ends from the face's own row instead of a dependent load of edges[e].
Mesh = namedtuple("Mesh", "V F face_edges face_forward edge_key face_nb vf_ptr vf_idx normals h")

# Per-thread marks, reset only when the clock wraps: int32 face stamps (the face is in the
# current vertex's region), uint32 edge (stamp, cuts) pairs (one cache line; the edge was cut
# at ring `stamp - face stamp`, its c cuts are ids first .. first + c - 1, stored as
# first << 2 | c) and the thread's clock (1,).
Marks = namedtuple("Marks", "face_tag edge_mark clock")

# One thread's scratch for one vertex; sized by the face capacity ``cap`` (see _alloc_workspace).
Workspace = namedtuple(
    "Workspace",
    [
        # Region: faces in the order they joined, and their vertices' squared distances.
        "region_faces",  # (cap,) face ids
        "region_d2",  # (cap, 3)
        "crossing",  # (cap,) region positions of the faces that cross the current sphere
        "blocked_face",  # (3 cap,) face across an edge the region could not cross yet (-1, -2)
        "blocked_gap2",  # (3 cap,) that edge's squared distance to the vertex
        # Cut points, numbered in the order they are made, across all rings: dense, so that
        # one vertex's cut points stay in few cache lines.
        "cut_pos",  # (6 cap nr, 3)
        "cut_h",  # (6 cap nr,)
        "cut_key",  # (6 cap nr,) canonical order: 2 * edge_key + rt
        "cut_link",  # (6 cap nr, 2) the cut points joined to it by a chord (_NONE: none yet)
        "cut_chained",  # (6 cap nr,) already on a loop
        "new_cuts",  # (6 cap,) cut ids made at the current ring, in increasing id
        "face_cuts",  # (6,) one face's cut points in walking order
        # Loops: row best_row holds the longest so far, the other row the current loop.
        "loop_cuts",  # (2, 6 cap)
        "loop_seg",  # (2, 6 cap) segment lengths, loop_seg[q]: from point q to q + 1
        # Rings, in canonical order.
        "ring_cuts",  # (nr, 6 cap) cut ids
        "ring_seg",  # (nr, 6 cap) segment lengths
        "ring_len",  # (nr,) number of points
        "ring_start",  # (nr,) index in ring_cuts[k] of the ring's start point
        "ring_xyz",  # (3, 6 cap) the largest ring's points, one row per coordinate
        "start_candidates",  # (6 cap,) ring indices of the points with max h
        "dist_sum",  # (6 cap,) sum of distances to the other ring points
        # Samples in the canonical direction (read by ``orient_rings`` for pictures).
        "sample_h",  # (nr, P)
        "sample_seg",  # (nr, P) index in ring_cuts[k] of the point the sample's segment starts at
        "sample_u",  # (nr, P) the sample's fraction of that segment
    ],
)


def _alloc_workspace(cap: int, nr: int, P: int) -> Workspace:
    """One thread's workspace for faces capacity ``cap``, ``nr`` rings and ``P`` samples."""
    # Plain numpy (not compiled): the caller allocates it and grows it on _OVERFLOW. Sizes
    # follow from the face capacity: per ring a face adds at most 3 edges and 6 cuts;
    # cut ids run on across the rings, so every ring's loop stays addressable until sampling.
    return Workspace(
        np.empty(cap, np.uint32),
        np.empty((cap, 3), np.float64),
        np.empty(cap, np.uint32),
        np.empty(3 * cap, np.int32),
        np.empty(3 * cap, np.float64),
        np.empty((6 * cap * nr, 3), np.float64),
        np.empty(6 * cap * nr, np.float64),
        np.empty(6 * cap * nr, np.int64),
        np.empty((6 * cap * nr, 2), np.uint32),
        np.empty(6 * cap * nr, np.bool_),
        np.empty(6 * cap, np.uint32),
        np.empty(6, np.uint32),
        np.empty((2, 6 * cap), np.uint32),
        np.empty((2, 6 * cap), np.float64),
        np.empty((nr, 6 * cap), np.uint32),
        np.empty((nr, 6 * cap), np.float64),
        np.empty(nr, np.int64),
        np.empty(nr, np.uint32),
        np.empty((3, 6 * cap), np.float64),
        np.empty(6 * cap, np.uint32),
        np.empty(6 * cap, np.float64),
        np.empty((nr, P), np.float64),
        np.empty((nr, P), np.uint32),
        np.empty((nr, P), np.float64),
    )


@_stage
def _seed_region(v, mesh, vx, vy, vz, stamp, face_tag, ws):
    """The faces around v start the region. Returns their number, or _OVERFLOW."""
    cap = ws.region_faces.shape[0]
    nf = 0
    for i in range(mesh.vf_ptr[v], mesh.vf_ptr[v + 1]):
        f = mesh.vf_idx[i]
        if face_tag[f] != stamp:
            if nf == cap:
                return _OVERFLOW
            nf = _add_face(
                mesh.V, mesh.F, f, vx, vy, vz, stamp, face_tag, ws.region_faces, ws.region_d2, nf
            )
    return nf


@njit(cache=True, inline="always", error_model="numpy")
def _why_not_crossed(g, nf, cap):
    # The region must cross an edge into face g (-1: a boundary edge, < -1: non-manifold).
    if g == -1:
        return BOUNDARY
    if g < -1:
        return NON_MANIFOLD
    if nf == cap:
        return _OVERFLOW
    return ADMISSIBLE


@_stage
def _grow_region(mesh, vx, vy, vz, r2, stamp, face_tag, ws, nf, head, nblocked):
    """SPEC region growth to radius r: add every face across an edge that meets the open ball.

    ``nf`` faces are in the region, the first ``head`` of them expanded; ``nblocked`` edges
    were blocked at the previous radius. Returns (reason, nf, head, nblocked) with reason
    ADMISSIBLE when the region grew (or BOUNDARY, NON_MANIFOLD, _OVERFLOW).
    """
    V = mesh.V
    F = mesh.F
    face_nb = mesh.face_nb
    faces = ws.region_faces
    face_d2 = ws.region_d2
    blocked_face = ws.blocked_face
    blocked_gap2 = ws.blocked_gap2
    cap = faces.shape[0]
    # Edges blocked at the previous radius first, then the new faces.
    keep = 0
    for i in range(nblocked):
        g = blocked_face[i]
        if g >= 0 and face_tag[np.uint32(g)] == stamp:
            continue
        if blocked_gap2[i] < r2:
            why = _why_not_crossed(g, nf, cap)
            if why != ADMISSIBLE:
                return why, nf, head, keep
            nf = _add_face(V, F, np.uint32(g), vx, vy, vz, stamp, face_tag, faces, face_d2, nf)
        else:
            blocked_face[keep] = g
            blocked_gap2[keep] = blocked_gap2[i]
            keep += 1
    nblocked = keep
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
                forward = (mesh.face_forward[f] >> j) & 1 != 0
                a = F[f, j] if forward else F[f, j1]
                b = F[f, j1] if forward else F[f, j]
                da = dp if forward else dq
                db = dq if forward else dp
                gap = _edge_gap2(V, a, b, da, db, vx, vy, vz)
            if gap < r2:
                why = _why_not_crossed(g, nf, cap)
                if why != ADMISSIBLE:
                    return why, nf, head, nblocked
                nf = _add_face(V, F, np.uint32(g), vx, vy, vz, stamp, face_tag, faces, face_d2, nf)
            else:
                # Blocked at this radius: kept with its gap for the larger ones.
                blocked_face[nblocked] = g
                blocked_gap2[nblocked] = gap
                nblocked += 1
    return ADMISSIBLE, nf, head, nblocked


@njit(cache=True, inline="always", error_model="numpy")
def _link(cut_link, a, b):
    # A chord links two cut points; on a manifold each cut point has two.
    if cut_link[a, 0] == _NONE:
        cut_link[a, 0] = b
    elif cut_link[a, 1] == _NONE:
        cut_link[a, 1] = b
    else:
        return False
    return True


@_stage
def _cut_ring(mesh, vx, vy, vz, r2, edge_stamp, edge_mark, ws, nf, ncrossing, crossing_from, nmade):
    """SPEC cut points and chords of the faces that cross the sphere of radius r.

    Faces ``crossing_from`` .. ``nf`` of the region are new; the first ``ncrossing`` of
    ``ws.crossing`` crossed the previous sphere (faces wholly inside stay inside). Each edge is
    cut once per ring (``edge_stamp``), its cuts numbered on from ``nmade`` (the vertex's cut
    points so far) along edges[e, 0] -> edges[e, 1]; each crossing face joins its cut points
    pairwise by chords (``ws.cut_link``). Returns (reason, ncut, ncrossing, nmade); the ring's
    cut ids are ``ws.new_cuts[:ncut]``.
    """
    V = mesh.V
    F = mesh.F
    h = mesh.h
    face_edges = mesh.face_edges
    face_forward = mesh.face_forward
    edge_key = mesh.edge_key
    faces = ws.region_faces
    face_d2 = ws.region_d2
    crossing = ws.crossing
    cut_pos = ws.cut_pos
    cut_h = ws.cut_h
    cut_key = ws.cut_key
    cut_link = ws.cut_link
    cut_chained = ws.cut_chained
    new_cuts = ws.new_cuts
    face_cuts = ws.face_cuts
    for i in range(crossing_from, nf):
        crossing[ncrossing] = i
        ncrossing += 1
    ncut = 0
    keep = 0
    for i in range(ncrossing):
        li = crossing[i]
        f = faces[li]
        dd0 = face_d2[li, 0]
        dd1 = face_d2[li, 1]
        dd2 = face_d2[li, 2]
        in0 = dd0 < r2
        if in0 and dd1 < r2 and dd2 < r2:
            continue
        crossing[keep] = li
        keep += 1
        # Cut points around the face boundary, in walking order. An edge with both ends
        # inside has no cut and gets no mark; cuts are along edges[e, 0] -> edges[e, 1].
        nfc = 0
        for j in range(3):
            dp = dd0 if j == 0 else (dd1 if j == 1 else dd2)
            dq = dd1 if j == 0 else (dd2 if j == 1 else dd0)
            if dp < r2 and dq < r2:
                continue
            e = face_edges[f, j]
            forward = (face_forward[f] >> j) & 1 != 0
            if edge_mark[e, 0] != edge_stamp:
                edge_mark[e, 0] = edge_stamp
                j1 = j + 1 if j < 2 else 0
                a = F[f, j] if forward else F[f, j1]
                b = F[f, j1] if forward else F[f, j]
                # One call site (each inlined copy costs compile time): d2 of a, then of b.
                da = dp if forward else dq
                db = dq if forward else dp
                c, tlo, thi = _edge_cuts(V, a, b, da, db, vx, vy, vz, r2)
                first_cut = np.uint32(nmade)
                edge_mark[e, 1] = np.uint32(first_cut << 2 | c)
                nmade += c
                for rt in range(c):
                    t = tlo if rt == 0 else thi
                    cid = np.uint32(first_cut + rt)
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
                    cut_link[cid, 0] = _NONE
                    cut_link[cid, 1] = _NONE
                    cut_chained[cid] = False
                    new_cuts[ncut] = cid
                    ncut += 1
            else:
                first_cut = np.uint32(edge_mark[e, 1] >> 2)
                c = np.int64(edge_mark[e, 1] & 3)
            for rr in range(c):
                rt = rr if forward else c - 1 - rr
                face_cuts[nfc] = first_cut + rt
                nfc += 1
        if nfc == 0:
            continue
        if nfc & 1:
            return DEGENERATE, ncut, keep, nmade
        # The first cut point is an exit when the walk starts inside; pair exit -> next entry.
        first = 0 if in0 else 1
        for q in range(nfc // 2):
            # Wrap by comparison: an integer modulo here costs more than the geometry.
            qa = first + 2 * q
            qb = qa + 1
            exit_cut = face_cuts[np.uint32(qa if qa < nfc else qa - nfc)]
            entry_cut = face_cuts[np.uint32(qb if qb < nfc else qb - nfc)]
            if not _link(cut_link, exit_cut, entry_cut):
                return DEGENERATE, ncut, keep, nmade
            if not _link(cut_link, entry_cut, exit_cut):
                return DEGENERATE, ncut, keep, nmade
    return ADMISSIBLE, ncut, keep, nmade


@_stage
def _choose_loop(ws, ncut, hole_tol):
    """SPEC ring choice: chain the cut points into closed loops; the longest is the ring.

    A second loop at least ``hole_tol`` times as long makes the vertex MULTIPLY_CONNECTED;
    shorter ones are holes. Returns (reason, npoints, best_row): the ring's points and segment
    lengths are ``ws.loop_cuts[best_row, :npoints]``, ``ws.loop_seg[best_row, :npoints]``.
    """
    cut_pos = ws.cut_pos
    cut_link = ws.cut_link
    cut_chained = ws.cut_chained
    new_cuts = ws.new_cuts
    best_len = -1.0
    second = -1.0
    npoints = 0
    distinct_best = 0
    best_row = 0
    # The ring's cuts in increasing id, as they were made.
    for ic in range(ncut):
        c0 = new_cuts[ic]
        if cut_chained[c0]:
            continue
        if cut_link[c0, 1] == _NONE:
            return DEGENERATE, 0, best_row  # an open chain: the region is not a surface here
        row = 1 - best_row
        loop = ws.loop_cuts[row]
        loop_seg = ws.loop_seg[row]
        cut_chained[c0] = True
        loop[0] = c0
        nl = 0  # segments so far, then points
        length = 0.0
        ndistinct = 0  # segments of nonzero length
        prev = c0
        px, py, pz = cut_pos[c0, 0], cut_pos[c0, 1], cut_pos[c0, 2]
        cur = cut_link[c0, 0]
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
                ndistinct += 1
            if cur == c0:
                break
            if cut_chained[cur] or cut_link[cur, 1] == _NONE:
                return DEGENERATE, 0, best_row
            cut_chained[cur] = True
            loop[nl] = cur
            # The link that is not prev (links are symmetric, so prev is one of the two),
            # without a branch: which one it is is a coin toss the CPU mispredicts.
            nxt = cut_link[cur, 0] ^ cut_link[cur, 1] ^ prev
            prev = cur
            cur = nxt
            px, py, pz = cx, cy, cz
        if length == 0.0:
            continue  # the star of a vertex on the sphere whose neighbours are inside: no loop
        if length > best_len:
            second = best_len
            best_len = length
            best_row = row
            npoints = nl
            distinct_best = ndistinct
        elif length > second:
            second = length
    if npoints == 0:
        return DEGENERATE, 0, best_row  # the region is a closed surface inside the ball
    if second >= 0.0 and second >= hole_tol * best_len:
        return MULTIPLY_CONNECTED, npoints, best_row
    if distinct_best < 3:
        return DEGENERATE, npoints, best_row
    return ADMISSIBLE, npoints, best_row


@_stage
def _order_ring(k, ws, npoints, best_row):
    """SPEC canonical traversal of ring k: from the cut with the smallest key toward its
    smaller neighbour, so the order depends neither on face orientation nor on growth order.

    Fills ``ws.ring_cuts[k]``, ``ws.ring_seg[k]`` (copied from the chaining, so sampling needs
    no square roots) and ``ws.ring_len[k]``.
    """
    cut_key = ws.cut_key
    best = ws.loop_cuts[best_row]
    best_seg = ws.loop_seg[best_row]
    ring_cuts = ws.ring_cuts[k]
    ring_seg = ws.ring_seg[k]
    imin = 0
    for q in range(1, npoints):
        if cut_key[best[q]] < cut_key[best[imin]]:
            imin = q
    step = 1
    before = imin - 1 if imin > 0 else npoints - 1
    after = imin + 1 if imin < npoints - 1 else 0
    if npoints > 2 and cut_key[best[before]] < cut_key[best[after]]:
        step = -1
    idx = imin
    for q in range(npoints):
        ring_cuts[q] = best[idx]
        if step == 1:
            ring_seg[q] = best_seg[idx]
            idx = idx + 1 if idx < npoints - 1 else 0
        else:
            idx = idx - 1 if idx > 0 else npoints - 1
            ring_seg[q] = best_seg[idx]
    ws.ring_len[k] = npoints


@_stage
def _start_point(ws, K):
    """SPEC start point p~ on the largest ring K: the maximum of h; ties go to the largest sum
    of distances to the other distinct ring points, then to the lowest index in the canonical
    order.

    Ring points that coincide (a mesh vertex on the sphere is the cut point of each of its
    edges that cross it; the copies are chained by zero-length segments) count once in the
    sums, so the tie-break sees the ring's geometry, not how many edges meet there. Sums whose
    relative difference is below 1e-9 are tied: black-and-white fields on symmetric meshes tie
    on the sums themselves, and rounding (which depends on the summation order) must not choose;
    the lowest canonical index among the candidates within 1e-9 of the largest sum wins.
    Returns its index in ``ws.ring_cuts[K]``.
    """
    cut_pos = ws.cut_pos
    cut_h = ws.cut_h
    ids = ws.ring_cuts[K]
    nK = ws.ring_len[K]
    cand = ws.start_candidates
    dist_sum = ws.dist_sum
    hmax = cut_h[ids[0]]
    for q in range(1, nK):
        if cut_h[ids[q]] > hmax:
            hmax = cut_h[ids[q]]
    ncand = 0
    for q in range(nK):
        if cut_h[ids[q]] == hmax:
            cand[ncand] = q
            ncand += 1
    ibest = cand[0]
    if ncand > 1:
        # Flat colour makes every point a candidate and this O(nK^2) sum the dominant cost on
        # black-and-white data. Both branches add the distances to q in the order u = 0, 1, ...
        # (and (-d)^2 = d^2 exactly), so they give the same bits; the second runs in SIMD lanes.
        ring_seg = ws.ring_seg[K]
        if 4 * ncand < nK:
            for i in range(ncand):
                q = cand[i]
                tot = 0.0
                for u in range(nK):
                    if ring_seg[u - 1 if u > 0 else nK - 1] == 0.0:
                        continue  # a copy of point u - 1
                    dx = cut_pos[ids[u], 0] - cut_pos[ids[q], 0]
                    dy = cut_pos[ids[u], 1] - cut_pos[ids[q], 1]
                    dz = cut_pos[ids[u], 2] - cut_pos[ids[q], 2]
                    tot += np.sqrt(dx * dx + dy * dy + dz * dz)
                dist_sum[q] = tot
        else:
            ring_xyz = ws.ring_xyz
            for u in range(nK):
                for d in range(3):
                    ring_xyz[d, u] = cut_pos[ids[u], d]
                dist_sum[u] = 0.0
            xs = ring_xyz[0]
            ys = ring_xyz[1]
            zs = ring_xyz[2]
            for u in range(nK):
                if ring_seg[u - 1 if u > 0 else nK - 1] == 0.0:
                    continue  # a copy of point u - 1
                x = xs[u]
                y = ys[u]
                z = zs[u]
                for q in range(nK):
                    dx = xs[q] - x
                    dy = ys[q] - y
                    dz = zs[q] - z
                    dist_sum[q] += np.sqrt(dx * dx + dy * dy + dz * dz)
        best_sum = 0.0
        for i in range(ncand):
            best_sum = max(best_sum, dist_sum[cand[i]])
        # Candidates in increasing q: the first within the tolerance is the lowest index.
        tied = best_sum * (1.0 - 1e-9)
        for i in range(ncand):
            if dist_sum[cand[i]] >= tied:
                ibest = cand[i]
                break
    return ibest


@_stage
def _sample_ring(k, ws, hv, P):
    """SPEC sampling and code of ring k: P samples at arc length j L / P from the ring's start
    point; bit j is h(v) < h(sample j). Returns (value, circular transitions).

    Samples are walked in the canonical direction (values and transitions do not depend on
    it). Each sample's h, segment and fraction go to ``ws.sample_h``, ``ws.sample_seg`` and
    ``ws.sample_u``, from which ``edgelbp.rings`` finds positions and the counter-clockwise
    order (the relabelling j -> P - j) for pictures.
    """
    cut_h = ws.cut_h
    ids = ws.ring_cuts[k]
    ring_seg = ws.ring_seg[k]
    nk = ws.ring_len[k]
    i0 = ws.ring_start[k]
    total = 0.0
    for q in range(i0, nk):
        total += ring_seg[q]
    for q in range(i0):
        total += ring_seg[q]
    seg = 0
    a = i0
    b = a + 1 if a < nk - 1 else 0
    seglen = ring_seg[a]
    acc = 0.0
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
            seglen = ring_seg[a]
        if seglen > 0.0:
            u = min(max((target - acc) / seglen, 0.0), 1.0)
        else:
            u = 0.0
        # A sample on a ring point takes that point's h (and position) exactly.
        if u == 0.0:
            hs = cut_h[ids[a]]
        elif u == 1.0:
            hs = cut_h[ids[b]]
        else:
            hs = cut_h[ids[a]] + u * (cut_h[ids[b]] - cut_h[ids[a]])
        ws.sample_h[k, j] = hs
        ws.sample_seg[k, j] = a
        ws.sample_u[k, j] = u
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
    return ones, trans


# Inlined (Numba IR) into edge_lbp_block: one compiled level less, 1 s of the cold compile.
@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def _vertex(v, mesh, radii, P, hole_tol, marks, ws, out_val, out_tr, out_start):
    """edgeLBP of vertex v: fills out_val/out_tr (nr,) and out_start (3,); returns the reason.

    The SPEC stages in order, each its own function: region growth, cuts and chords, loops and
    the ring, canonical order, the start point, sampling. Every call, retries included, takes
    fresh stamps from ``marks.clock``. The rings' counter-clockwise direction is not needed
    for values and transitions; ``edgelbp.rings.ring_geometry`` finds it from ``ws`` afterwards
    (for pictures), so that the kernel compiles nothing only pictures need.
    """
    face_tag = marks.face_tag
    clock = marks.clock
    nr = radii.shape[0]
    if mesh.vf_ptr[v + 1] == mesh.vf_ptr[v]:
        return UNREFERENCED
    nx, ny, nz = mesh.normals[v, 0], mesh.normals[v, 1], mesh.normals[v, 2]
    if nx == 0.0 and ny == 0.0 and nz == 0.0:
        return DEGENERATE
    vx, vy, vz = mesh.V[v, 0], mesh.V[v, 1], mesh.V[v, 2]
    if clock[0] > _CLOCK_MAX - nr - 1:
        face_tag[:] = -1
        marks.edge_mark[:, 0] = _NONE
        clock[0] = 0
    stamp = clock[0] + 1  # faces; ring k's edges use stamp + k
    clock[0] = stamp + nr

    nf = _seed_region(v, mesh, vx, vy, vz, stamp, face_tag, ws)
    if nf < 0:
        return nf
    # Counters start as int64, not literal 0: a literal makes Numba compile each stage twice,
    # once for Literal[int](0) on the first typing pass and again for int64.
    head = nblocked = ncrossing = crossing_from = nmade = np.int64(0)
    for k in range(nr):
        r2 = radii[k] * radii[k]
        res, nf, head, nblocked = _grow_region(
            mesh, vx, vy, vz, r2, stamp, face_tag, ws, nf, head, nblocked
        )
        if res != ADMISSIBLE:
            return res
        res, ncut, ncrossing, nmade = _cut_ring(
            mesh,
            vx,
            vy,
            vz,
            r2,
            stamp + k,
            marks.edge_mark,
            ws,
            nf,
            ncrossing,
            crossing_from,
            nmade,
        )
        if res != ADMISSIBLE:
            return res
        crossing_from = nf
        res, npoints, best_row = _choose_loop(ws, ncut, hole_tol)
        if res != ADMISSIBLE:
            return res
        _order_ring(k, ws, npoints, best_row)

    K = nr - 1
    ibest = _start_point(ws, K)
    cs = ws.ring_cuts[K, ibest]
    sx, sy, sz = ws.cut_pos[cs, 0], ws.cut_pos[cs, 1], ws.cut_pos[cs, 2]
    out_start[0] = sx
    out_start[1] = sy
    out_start[2] = sz
    ws.ring_start[K] = ibest
    hv = mesh.h[v]
    for k in range(nr):
        if k != K:
            ws.ring_start[k] = _closest_to_start(
                ws.cut_pos,
                ws.cut_h,
                ws.ring_cuts[k],
                ws.ring_len[k],
                sx,
                sy,
                sz,
                ws.dist_sum,
            )
        out_val[k], out_tr[k] = _sample_ring(k, ws, hv, P)
    return ADMISSIBLE


@_stage
def _closest_to_start(pos, hs, ids, nk, sx, sy, sz, d2):
    """Index of the ring point closest to the start point p~ of the largest ring.

    Mirror-symmetric neighbourhoods put two points at the same distance (up to rounding that
    depends on the vertex numbering), so near-ties (relative 1e-9) go to the larger h, then to
    the first in the canonical traversal, as on the largest ring. Not to the first point
    counter-clockwise from p~: that turns with the normal, so flipping the faces would move
    the start and change the code.
    """
    # The squared distances go to the scratch ``d2`` on the first pass, so that the second
    # reads them instead of gathering the points again.
    dbest = np.inf
    for q in range(nk):
        dx = pos[ids[q], 0] - sx
        dy = pos[ids[q], 1] - sy
        dz = pos[ids[q], 2] - sz
        d2[q] = dx * dx + dy * dy + dz * dz
        dbest = min(dbest, d2[q])
    tol = dbest * (1.0 + 1e-9)
    ibest = -1
    hbest = -np.inf
    for q in range(nk):
        if d2[q] > tol:
            continue
        hq = hs[ids[q]]
        if ibest < 0 or hq > hbest + 1e-12 * max(abs(hq), abs(hbest), 1.0):
            ibest = q
            hbest = hq
    return ibest


def _new_marks(n_faces: int, n_edges: int) -> Marks:
    """One thread's marks for a mesh of ``n_faces`` faces and ``n_edges`` edges."""
    return Marks(
        np.full(n_faces, -1, np.int32),
        np.full((n_edges, 2), _NONE, np.uint32),
        np.zeros(1, np.int64),
    )


@njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
def edge_lbp_block(mesh, radii, P, hole_tol, marks, ws, lo, hi, values, trans, reason, start):
    """edgeLBP of vertices lo .. hi - 1, written to row v - lo of the outputs.

    ``values``, ``trans`` (hi - lo, nr) int16 and ``start`` (hi - lo, 3) float64 must come
    filled with -1 and NaN: rows of vertices that are not admissible are left alone.
    ``reason`` is (hi - lo,) int8. ``marks`` and ``ws`` are the calling thread's own
    (``_new_marks``, ``_alloc_workspace``). Returns the first vertex not done: ``hi``, or the
    vertex whose region outgrew ``ws``, to be called again from there with a larger one.

    Runs without the GIL: the caller runs blocks on several Python threads, each with its
    marks and workspace, so results do not depend on the thread count or the scheduling.
    After a block of one vertex, ``ws`` holds its rings and samples (``ring_cuts``,
    ``ring_len``, ``ring_start``, ``sample_h``, ``sample_seg``, ``sample_u``).
    """
    for v in range(lo, hi):
        i = v - lo
        res = _vertex(v, mesh, radii, P, hole_tol, marks, ws, values[i], trans[i], start[i])
        if res == _OVERFLOW:
            return v
        reason[i] = res
    return hi

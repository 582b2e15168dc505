"""The edgeLBP operator: validated wrappers over the Numba ring kernel.

``edge_lbp`` computes, for every vertex, the edgeLBP value of each of the ``rings`` concentric
rings (docs/method.md): the ring of radius r is the boundary of the connected component, containing
the vertex, of the part of the surface inside the open ball of radius r; it is walked
counter-clockwise about the vertex normal from a start point, sampled at ``samples``
equidistant points, and each sample whose h is strictly greater than h(v) sets one bit.
"""

from __future__ import annotations

import enum
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from ._kernels import rings as _kernels
from ._kernels.cache import announce_compile
from ._parameters import check_int, check_radius, check_ring_parameters
from .errors import MeshError, SignalError
from .mesh import TOPOLOGY_KERNELS, Renumbering, Topology, topology

__all__ = ["Reason", "EdgeLBPResult", "RingGeometry", "edge_lbp", "ring_geometry", "ring_radii"]


class Reason(enum.IntEnum):
    """Why a vertex is (not) admissible."""

    ADMISSIBLE = _kernels.ADMISSIBLE
    BOUNDARY = _kernels.BOUNDARY  # a ring region reaches the mesh boundary
    MULTIPLY_CONNECTED = _kernels.MULTIPLY_CONNECTED  # a second loop at least hole_tolerance long
    NON_MANIFOLD = _kernels.NON_MANIFOLD  # a ring region reaches a non-manifold edge
    DEGENERATE = _kernels.DEGENERATE  # no normal, fewer than 3 distinct ring points, no ring
    UNREFERENCED = _kernels.UNREFERENCED  # no face uses the vertex


@dataclass(frozen=True)
class EdgeLBPResult:
    """Per-vertex edgeLBP codes.

    Attributes
    ----------
    values : ndarray of int16, shape (n, rings)
        edgeLBP value of ring k (0..samples), -1 where the vertex is not admissible.
    transitions : ndarray of int16, shape (n, rings)
        Circular 0/1 transitions of ring k's bits, -1 where not admissible.
    admissible : ndarray of bool, shape (n,)
    reason : ndarray of int8, shape (n,)
        A :class:`Reason` per vertex.
    start : ndarray of float64, shape (n, 3)
        Start point on the largest ring, NaN where not admissible.
    radii : ndarray of float64, shape (rings,)
    samples : int
    hole_tolerance : float
    """

    values: np.ndarray
    transitions: np.ndarray
    admissible: np.ndarray
    reason: np.ndarray
    start: np.ndarray
    radii: np.ndarray
    samples: int
    hole_tolerance: float

    @property
    def n_admissible(self) -> int:
        return int(self.admissible.sum())

    def reason_counts(self) -> dict[str, int]:
        """Number of vertices per :class:`Reason` name (only the reasons that occur)."""
        counts = np.bincount(self.reason.astype(np.int64), minlength=len(Reason))
        return {r.name.lower(): int(counts[r]) for r in Reason if counts[r] > 0}


@dataclass(frozen=True)
class RingGeometry:
    """The rings of one vertex, for pictures and checks.

    ``polylines[k]`` is ring k's closed polyline (last point not repeated), counter-clockwise
    about ``normal`` and starting at that ring's start point; ``samples[k, j]`` and
    ``sample_h[k, j]`` are its P samples in the same order and ``bits[k, j]`` their bits.
    """

    vertex: int
    admissible: bool
    reason: Reason
    normal: np.ndarray
    start: np.ndarray
    radii: np.ndarray
    polylines: list[np.ndarray]
    samples: np.ndarray
    sample_h: np.ndarray
    bits: np.ndarray
    values: np.ndarray
    transitions: np.ndarray

    def perimeters(self) -> np.ndarray:
        """Length of each closed ring polyline."""
        return np.array(
            [np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum() for p in self.polylines]
        )


def _block_size(n: int, nthreads: int) -> int:
    # Blocks are handed to threads dynamically (load balance); each call re-reads its
    # arguments, so blocks are kept large enough for that to vanish in the per-vertex work.
    return max(256, -(-n // (16 * nthreads)))


def _ring_is_clockwise(ws, k: int, centre: np.ndarray, normal: np.ndarray) -> bool:
    """Whether ring k's canonical order turns clockwise about the normal (SPEC orientation).

    The sum of the cross products of consecutive points about the centre, term by term in
    float64 (Python floats round as the kernel would).
    """
    pts = (ws.cut_pos[ws.ring_cuts[k, : ws.ring_len[k]]] - centre).tolist()
    ox = oy = oz = 0.0
    for (ax, ay, az), (bx, by, bz) in zip(pts, pts[1:] + pts[:1], strict=True):
        ox += ay * bz - az * by
        oy += az * bx - ax * bz
        oz += ax * by - ay * bx
    nx, ny, nz = normal.tolist()
    return nx * ox + ny * oy + nz * oz < 0.0


def _sample_points(ws, k: int) -> np.ndarray:
    """Positions (P, 3) of ring k's samples in the canonical order, from the kernel's record.

    A sample on a ring point is that point exactly, as its h is.
    """
    ids = ws.ring_cuts[k, : ws.ring_len[k]]
    seg = ws.sample_seg[k]
    a = ws.cut_pos[ids[seg]]
    b = ws.cut_pos[ids[(seg + 1) % len(ids)]]
    u = ws.sample_u[k][:, None]
    return np.where(u == 1.0, b, a + u * (b - a))


def ring_radii(radius: float, rings: int) -> np.ndarray:
    """Uniform radii r_k = k * radius / rings, k = 1..rings (the paper's choice).

    Raises
    ------
    ParameterError
        A radius that is not a positive finite length, or fewer than one ring.
    """
    radius = check_radius(radius)
    rings = check_int("rings", rings, 1, "use at least one ring (the paper uses 5)")
    return radius * np.arange(1, rings + 1, dtype=np.float64) / rings


def _check_signal(h, n: int) -> np.ndarray:
    if np.asarray(h).dtype.kind == "c":  # float64 would drop the imaginary parts
        raise SignalError(
            "h must be real, got complex values: pass np.real(h) if the imaginary parts are 0"
        )
    try:
        h = np.asarray(h, dtype=np.float64)
    except (TypeError, ValueError):
        raise SignalError("h must be a numeric array with one value per vertex") from None
    if h.ndim != 1 or h.shape[0] != n:
        raise SignalError(
            f"h must have one value per vertex ({n}), got shape {h.shape}: compute the signal "
            "on the same vertex array (see edgelbp.compute_signal)"
        )
    bad = ~np.isfinite(h)
    if bad.any():
        raise SignalError(
            f"h has {int(bad.sum())} NaN or infinite values (first at vertex "
            f"{int(np.flatnonzero(bad)[0])}): fill or remove them before computing edgeLBP"
        )
    return np.ascontiguousarray(h)


def _unsigned(a: np.ndarray) -> np.ndarray:
    # Numba checks every signed index for a negative (wrap-around) value and no unsigned one;
    # on the indices the kernel reads most, that check was a fifth of its time. No copy for
    # the int32 arrays topology() builds.
    return np.ascontiguousarray(a, dtype=np.int32).view(np.uint32)


def _face_forward(faces: np.ndarray, face_edges: np.ndarray, edges: np.ndarray) -> np.ndarray:
    # Bit j: face edge j runs from corner j to corner j + 1 as the edge is oriented. The ring
    # kernel then takes an edge's ends from the face's row instead of loading edges[e].
    forward = np.zeros(len(faces), np.uint8)
    for j in range(3):
        forward |= (edges[face_edges[:, j], 0] == faces[:, j]).astype(np.uint8) << j
    return forward


class _KernelArgs(NamedTuple):
    """The ring kernel's mesh (the first ten, ``Mesh(*args[:10])``) and parameters."""

    vertices: np.ndarray
    faces: np.ndarray
    face_edges: np.ndarray
    face_forward: np.ndarray
    edge_key: np.ndarray
    face_neighbors: np.ndarray
    vertex_face_ptr: np.ndarray
    vertex_face_idx: np.ndarray
    normals: np.ndarray
    h: np.ndarray
    radii: np.ndarray
    samples: int
    hole_tolerance: float


def _prepare_mesh(vertices, faces, h, radius, rings, samples, hole_tolerance, reorder):
    radius, rings, samples, hole_tolerance = check_ring_parameters(
        radius, rings, samples, hole_tolerance
    )
    announce_compile(_kernels.edge_lbp_block, *TOPOLOGY_KERNELS)
    topo = vertices if isinstance(vertices, Topology) else topology(vertices, faces)
    h = _check_signal(h, topo.n_vertices)
    # The kernel runs on the mesh renumbered along a space-filling curve, so that a vertex's
    # neighbourhood lies in nearby memory whatever the input order (a shuffled 100K torus ran
    # at half speed). Edges keep their input orientation and their input ids as keys and
    # normals are computed in input order, so the codes are those of the input numbering bit
    # for bit. reorder=False (tests, benchmarks) keeps the input numbering.
    mesh = topo.locality_renumbering if reorder else Renumbering.identity(topo)
    args = _KernelArgs(
        mesh.vertices,
        _unsigned(mesh.faces),
        _unsigned(mesh.face_edges),
        _face_forward(mesh.faces, mesh.face_edges, mesh.edges),
        # Cut points are ordered by edge id (the canonical traversal): the input's ids.
        mesh.edge_key,
        mesh.face_neighbors,
        mesh.vertex_face_ptr,
        _unsigned(mesh.vertex_face_idx),
        mesh.to_new(topo.normals),
        mesh.to_new(h),
        ring_radii(radius, rings),
        samples,
        hole_tolerance,
    )
    return topo, mesh, args


def _prepare(vertices, faces, h, radius, rings, samples, hole_tolerance):
    """The kernel's arguments in the input numbering (for tests calling kernel stages)."""
    topo, _, args = _prepare_mesh(vertices, faces, h, radius, rings, samples, hole_tolerance, False)
    return topo, args


def _run_kernel(
    args: _KernelArgs, n_faces: int, lo: int, hi: int, update: Callable[[int], object] | None = None
):
    """The ring kernel on vertices lo .. hi - 1, on numba.get_num_threads() Python threads.

    ``update(n)`` is called, one thread at a time, after each block of n vertices.

    Returns values, transitions (hi - lo, rings) int16, reason (hi - lo,) int8, start
    (hi - lo, 3) and the last workspace used (for one vertex, its rings).
    """
    mesh = _kernels.Mesh(*args[:10])
    nr, n_edges = len(args.radii), len(args.edge_key)
    values = np.full((hi - lo, nr), -1, np.int16)
    transitions = np.full((hi - lo, nr), -1, np.int16)
    reason = np.zeros(hi - lo, np.int8)
    start = np.full((hi - lo, 3), np.nan)
    nthreads = min(numba.get_num_threads(), -(-(hi - lo) // 256))
    block = _block_size(hi - lo, nthreads)
    blocks = iter(range(lo, hi, block))
    take = threading.Lock()
    stop = False  # an interrupt (Ctrl-C) came: the threads take no further block
    last = []
    fixed = (mesh, args.radii, args.samples, args.hole_tolerance)
    outputs = (values, transitions, reason, start)

    def work():
        # Each thread has its own marks and workspace and takes the next block when done:
        # every vertex gets the same bits whichever thread computes it.
        marks = _kernels._new_marks(n_faces, n_edges)
        ws = _kernels._alloc_workspace(512, nr, args.samples)
        while True:
            with take:
                b = None if stop else next(blocks, None)
            if b is None:
                last.append(ws)
                return
            first, end = b, min(hi, b + block)
            while b < end:
                i, j = b - lo, end - lo
                b = _kernels.edge_lbp_block(
                    *fixed, marks, ws, b, end, *(out[i:j] for out in outputs)
                )
                if b < end:  # vertex b's region outgrew the workspace
                    ws = _kernels._alloc_workspace(2 * len(ws.region_faces), nr, args.samples)
            if update is not None:
                with take:
                    update(end - first)

    if nthreads <= 1:
        work()  # an interrupt is raised when the block being computed returns
    else:
        with ThreadPoolExecutor(nthreads) as pool:
            try:
                for done in [pool.submit(work) for _ in range(nthreads)]:
                    done.result()
            except BaseException:
                # The main thread is interrupted while the threads compute: they finish their
                # block and stop, instead of the whole mesh (minutes on a large scan).
                stop = True
                raise
    return values, transitions, reason, start, last[-1]


def edge_lbp(
    vertices: np.ndarray,
    faces: np.ndarray,
    h: np.ndarray,
    radius: float,
    rings: int = 5,
    samples: int = 15,
    hole_tolerance: float = 0.5,
    *,
    reorder: bool = True,
    update: Callable[[int], object] | None = None,
) -> EdgeLBPResult:
    """Per-vertex edgeLBP values of a triangle mesh.

    Parameters
    ----------
    vertices : ndarray, shape (n, 3)
        Vertex coordinates (or a :class:`~edgelbp.mesh.Topology`, then ``faces`` is ignored).
    faces : ndarray, shape (m, 3)
        Triangles (0-based vertex indices). Faces repeating an index and duplicate faces are
        ignored.
    h : ndarray, shape (n,)
        The scalar the pattern lives in (L*, grey, curvature, ...).
    radius : float
        R_max, the radius of the largest ring, in model units. Ring k has radius
        k * radius / rings.
    rings : int, default 5
        N_r, number of concentric rings.
    samples : int, default 15
        P, samples per ring; values lie in 0..P.
    hole_tolerance : float, default 0.5
        A second boundary loop of a ring region at least this fraction of the longest loop
        makes the vertex multiply connected (not admissible); shorter loops are holes and are
        ignored. 0 rejects any second loop.
    reorder : bool, default True
        Run the kernel on the mesh renumbered along a space-filling curve (results mapped
        back), so that speed does not depend on the input's vertex order. The codes are the
        same bit for bit either way; False is for tests and benchmarks.
    update : callable, optional
        Called with the number of vertices done after each block of them (a progress bar's
        ``update``), from one thread at a time.

    Returns
    -------
    EdgeLBPResult
        Values, circular transitions, admissibility with its reason, and start points.

    Raises
    ------
    ParameterError, MeshError, SignalError
        On invalid parameters, meshes or signals (each message says what to do).

    Notes
    -----
    Choices where the paper is open follow docs/method.md: a vertex at distance exactly r is outside
    the ball (and stays admissible); the start point is the maximum of h on the largest ring,
    ties broken by the largest sum of distances to the other distinct ring points (sums within
    a relative 1e-9 are equal), then by the lowest index in a canonical traversal (from the cut
    point on the lowest-numbered edge); zero-length loops are not loops; inner rings
    start at their point closest to it; samples are spaced L / P along the perimeter L. Values
    and transitions do not depend on the walking direction, so the kernel samples in the
    canonical direction and relabels samples into counter-clockwise order.

    References
    ----------
    .. [1] E. Moscoso Thompson and S. Biasotti, "Edge-based LBP description of surfaces with
       colorimetric patterns", Eurographics Workshop on 3D Object Retrieval, 2018.
    """
    topo, mesh, args = _prepare_mesh(
        vertices, faces, h, radius, rings, samples, hole_tolerance, reorder
    )
    values, transitions, reason, start, _ = _run_kernel(
        args, len(topo.faces), 0, topo.n_vertices, update
    )
    reason = mesh.to_input(reason)
    return EdgeLBPResult(
        values=mesh.to_input(values),
        transitions=mesh.to_input(transitions),
        admissible=reason == Reason.ADMISSIBLE,
        reason=reason,
        start=mesh.to_input(start),
        radii=args.radii,
        samples=args.samples,
        hole_tolerance=args.hole_tolerance,
    )


def ring_geometry(
    vertices: np.ndarray,
    faces: np.ndarray,
    h: np.ndarray,
    vertex: int,
    radius: float,
    rings: int = 5,
    samples: int = 15,
    hole_tolerance: float = 0.5,
    *,
    reorder: bool = True,
) -> RingGeometry:
    """The rings, samples and bits of one vertex (the paper's ring figure).

    Parameters are those of :func:`edge_lbp`, plus ``vertex``, the index of the vertex.
    Where the vertex is not admissible, ``polylines`` is empty and the arrays are NaN.
    """
    topo, mesh, args = _prepare_mesh(
        vertices, faces, h, radius, rings, samples, hole_tolerance, reorder
    )
    if isinstance(vertex, bool) or int(vertex) != vertex or not 0 <= vertex < topo.n_vertices:
        raise MeshError(f"vertex must be an index in [0, {topo.n_vertices - 1}], got {vertex!r}")
    vertex = int(vertex)
    v = int(mesh.rank[vertex])
    val, tr, res, st, ws = _run_kernel(args, len(topo.faces), v, v + 1)
    reason = Reason(int(res[0]))
    ok = reason == Reason.ADMISSIBLE
    nr, P = ws.sample_h.shape
    polylines = []
    samp = np.full((nr, P, 3), np.nan)
    samp_h = np.full((nr, P), np.nan)
    for k in range(nr) if ok else ():
        # Counter-clockwise from the ring's start point; samples relabelled j -> P - j when
        # the canonical order is clockwise.
        reverse = _ring_is_clockwise(ws, k, args.vertices[v], args.normals[v])
        nk, q = ws.ring_len[k], np.arange(ws.ring_len[k])
        src = (ws.ring_start[k] + (-q if reverse else q)) % nk
        polylines.append(ws.cut_pos[ws.ring_cuts[k, src]])
        j = np.arange(P)
        dst = (P - j) % P if reverse else j
        samp[k, dst] = _sample_points(ws, k)
        samp_h[k, dst] = ws.sample_h[k]
    hv = args.h[v]
    return RingGeometry(
        vertex=vertex,
        admissible=ok,
        reason=reason,
        normal=topo.normals[vertex].copy(),
        start=st[0],
        radii=args.radii,
        polylines=polylines,
        samples=samp,
        sample_h=samp_h,
        bits=(hv < samp_h) if ok else np.zeros(samp_h.shape, bool),
        values=val[0],
        transitions=tr[0],
    )

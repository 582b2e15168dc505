"""meshLBP, the facet-ring LBP of Werghi et al. (2015), the paper's main baseline.

Facets play the pixels of the image LBP. The scalar of a facet is the mean of its vertices' h.
Around a central facet, ring 1 is the ordered ring of facets made of the three edge-adjacent
"Fout" facets and the "Fgap" facets that bridge them around the shared vertices (12 facets when
every vertex has valence 6); ring k + 1 is grown from ring k the same way, around the outer
boundary of the facets collected so far (24, 36, ... facets on a regular mesh). The
construction is in :mod:`edgelbp._kernels.meshlbp`.

On ring k, ``P`` facets are taken at equally spaced indices ``floor(j L_k / P)``,
``j = 0..P-1`` (every k-th facet of a regular ring of ``12 k`` facets with ``P = 12``, as the
authors' toolbox does) and the meshLBP value is the number of sampled facets whose h is strictly
greater than the central facet's: the weight alpha(j) = 1 of edgeLBP, so that the comparison with
edgeLBP differs only in the rings. The descriptor is, like edgeLBP's, the ``N_r x (P + 1)``
matrix of per-ring histograms of the values over the admissible facets (rows sum to 1), and is
compared with the Bhattacharyya distance of :mod:`edgelbp.distances`.

A facet is admissible when all its rings are complete and closed: no ring reaches a mesh
boundary or a non-manifold edge, and the facets gathered before each ring form a disk whose
boundary is one simple loop (a pinched vertex or an enclosed hole makes the ring order
ambiguous). The reasons use the values of :class:`edgelbp.rings.Reason`.

References
----------
N. Werghi, C. Tortorici, S. Berretti, A. Del Bimbo, "Local binary patterns on triangular meshes:
concept and applications", Computer Vision and Image Understanding 139 (2015) 161-177.
N. Werghi, S. Berretti, A. Del Bimbo, "The mesh-LBP: a framework for extracting local binary
patterns from discrete manifolds", IEEE Transactions on Image Processing 24 (2015) 220-235.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from .._kernels import meshlbp as _k
from ..errors import NoAdmissibleVertexError, ParameterError, SignalError
from ..mesh import Topology, topology

__all__ = [
    "MeshLBPResult",
    "facet_signal",
    "mesh_lbp",
    "ordered_rings",
    "describe_meshlbp",
    "DEFAULT_RINGS",
    "DEFAULT_SAMPLES",
]

#: Defaults of the authors' toolbox.
DEFAULT_RINGS = 7
DEFAULT_SAMPLES = 12

#: Reason names, by code (as :class:`edgelbp.rings.Reason`).
REASONS = {
    _k.ADMISSIBLE: "admissible",
    _k.BOUNDARY: "boundary",
    _k.MULTIPLY_CONNECTED: "multiply_connected",
    _k.NON_MANIFOLD: "non_manifold",
    _k.DEGENERATE: "degenerate",
}


@dataclass(frozen=True)
class MeshLBPResult:
    """Per-facet meshLBP codes.

    Attributes
    ----------
    values : ndarray of int16, shape (m, rings)
        meshLBP value of ring k (0..samples), -1 where the facet is not admissible.
    admissible : ndarray of bool, shape (m,)
    reason : ndarray of int8, shape (m,)
        Reason codes (values of :class:`edgelbp.rings.Reason`).
    ring_sizes : ndarray of int32, shape (m, rings)
        Number of facets of each ring (0 for rings not built).
    faces : ndarray of int32, shape (m, 3)
        The facets the values refer to: the input faces without degenerate or duplicate ones.
    samples : int
    """

    values: np.ndarray
    admissible: np.ndarray
    reason: np.ndarray
    ring_sizes: np.ndarray
    faces: np.ndarray
    samples: int

    @property
    def n_admissible(self) -> int:
        return int(self.admissible.sum())

    def reason_counts(self) -> dict[str, int]:
        """Number of facets per reason name (only the reasons that occur)."""
        counts = np.bincount(self.reason.astype(np.int64), minlength=len(REASONS))
        return {name: int(counts[code]) for code, name in REASONS.items() if counts[code] > 0}


def _check_int(name: str, value, minimum: int, fix: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}: {fix}")
    return int(value)


def facet_signal(faces: np.ndarray, h: ArrayLike) -> np.ndarray:
    """Per-facet scalar: the mean of the facet's three vertex values.

    Raises
    ------
    SignalError
        When h does not have one finite value per vertex.
    """
    f = np.asarray(faces, dtype=np.int64)
    values = np.asarray(h, dtype=np.float64)
    n = int(f.max()) + 1 if f.size else 0
    if values.ndim != 1 or values.shape[0] < n:
        raise SignalError(
            f"h must have one value per vertex (at least {n}), got shape {values.shape}: pass a "
            "per-vertex scalar such as edgelbp.signals.lightness(colors)"
        )
    if not np.all(np.isfinite(values)):
        raise SignalError("h holds NaN or infinite values: fill or drop them before meshLBP")
    return values[f].mean(axis=1)


def _capacity(rings: int) -> int:
    # Ring k holds about 12 k facets; irregular meshes stay well within 5x that.
    return 32 * rings * (rings + 1) + 64


def _kernel_args(topo: Topology):
    return (
        np.ascontiguousarray(topo.faces, dtype=np.int64),
        np.ascontiguousarray(topo.face_edges, dtype=np.int64),
        np.ascontiguousarray(topo.edge_face_ptr, dtype=np.int64),
        np.ascontiguousarray(topo.edge_face_idx, dtype=np.int64),
    )


def mesh_lbp(
    vertices: ArrayLike,
    faces: ArrayLike,
    h: ArrayLike,
    rings: int = DEFAULT_RINGS,
    samples: int = DEFAULT_SAMPLES,
) -> MeshLBPResult:
    """meshLBP values of every facet.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Consistently oriented triangles.
    h : array_like, shape (n,)
        Per-vertex scalar (for colour patterns, :func:`edgelbp.signals.lightness`); facets take
        the mean of their vertices.
    rings : int
        N_r >= 1 (toolbox default 7).
    samples : int
        P >= 1 facets sampled per ring (toolbox default 12).

    Returns
    -------
    MeshLBPResult

    Raises
    ------
    MeshError
        Malformed mesh.
    SignalError
        h of the wrong length or non-finite.
    ParameterError
        rings or samples not positive integers.
    """
    rings = _check_int("rings", rings, 1, "the toolbox default is 7")
    samples = _check_int("samples", samples, 1, "the toolbox default is 12")
    topo = topology(vertices, faces)
    hv = np.asarray(h, dtype=np.float64).reshape(-1)
    if hv.shape[0] != topo.n_vertices:
        raise SignalError(
            f"h must have one value per vertex ({topo.n_vertices}), got {hv.shape[0]}: compute it "
            "on the same mesh"
        )
    hf = facet_signal(topo.faces, hv)
    m = topo.n_faces
    values = np.empty((m, rings), dtype=np.int64)
    reason = np.empty(m, dtype=np.int64)
    sizes = np.zeros((m, rings), dtype=np.int64)
    # A few chunks per thread balance the load; each chunk allocates its own marks.
    chunks = max(1, min(4 * numba.get_num_threads(), m // 2048))
    _k.mesh_lbp_all(
        _kernel_args(topo), hf, rings, samples, topo.n_vertices, chunks, _capacity(rings),
        values, reason, sizes,
    )  # fmt: skip
    return MeshLBPResult(
        values=values.astype(np.int16),
        admissible=reason == _k.ADMISSIBLE,
        reason=reason.astype(np.int8),
        ring_sizes=sizes.astype(np.int32),
        faces=topo.faces,
        samples=samples,
    )


def ordered_rings(
    vertices: ArrayLike, faces: ArrayLike, facet: int, rings: int = DEFAULT_RINGS
) -> tuple[list[np.ndarray], str]:
    """The ordered rings of facets around one central facet.

    Parameters
    ----------
    vertices, faces : array_like
        The mesh (facet indices refer to the faces without degenerate or duplicate ones, which
        are the input faces for a clean mesh).
    facet : int
        Index of the central facet.
    rings : int

    Returns
    -------
    rings : list of ndarray of int64
        Facet indices of rings 1, 2, ... in circular order (consecutive facets share an edge or
        a vertex); only the rings that could be built.
    reason : str
        'admissible', or why the construction stopped ('boundary', ...).
    """
    rings = _check_int("rings", rings, 1, "the toolbox default is 7")
    topo = topology(vertices, faces)
    if isinstance(facet, bool) or not isinstance(facet, int | np.integer):
        raise ParameterError(f"facet must be an integer index, got {facet!r}")
    if not 0 <= facet < topo.n_faces:
        raise ParameterError(f"facet must lie in [0, {topo.n_faces - 1}], got {facet}")
    work = _k.new_workspace(topo.n_faces, topo.n_vertices, rings, _capacity(rings))
    code = _k.mesh_lbp_rings_one(int(facet), _kernel_args(topo), rings, work)
    buf, ptr = work[6], work[7]
    out = [buf[ptr[k] : ptr[k + 1]].copy() for k in range(rings) if ptr[k + 1] > ptr[k]]
    return out, REASONS[int(code)]


def histogram(result: MeshLBPResult) -> np.ndarray:
    """Per-ring normalised histograms (rings, samples + 1) over the admissible facets.

    Raises
    ------
    NoAdmissibleVertexError
        When no facet is admissible.
    """
    if result.n_admissible == 0:
        raise NoAdmissibleVertexError(
            "no facet is admissible for meshLBP (reasons: "
            f"{result.reason_counts()}): use fewer rings, or a mesh with more facets away from "
            "its boundary"
        )
    rings = result.values.shape[1]
    chosen = result.values[result.admissible].astype(np.int64)
    offsets = np.arange(rings, dtype=np.int64) * (result.samples + 1)
    counts = np.bincount((chosen + offsets).ravel(), minlength=rings * (result.samples + 1))
    return counts.reshape(rings, result.samples + 1) / chosen.shape[0]


def describe_meshlbp(
    vertices: ArrayLike,
    faces: ArrayLike,
    h: ArrayLike,
    rings: int = DEFAULT_RINGS,
    samples: int = DEFAULT_SAMPLES,
) -> np.ndarray:
    """meshLBP descriptor: ``(rings, samples + 1)`` per-ring histograms, rows summing to 1.

    See :func:`mesh_lbp` for the parameters; raises ``NoAdmissibleVertexError`` when no facet
    is admissible.
    """
    return histogram(mesh_lbp(vertices, faces, h, rings=rings, samples=samples))

"""The scalar h on the vertices that edgeLBP encodes.

Colour signals (the conference paper): ``lightness``, the CIELab L* of the sRGB colour, and
``gray``, 0.21 R + 0.72 G + 0.07 B. ``lab`` (:data:`CHANNEL_SIGNALS`) is the three-channel
CIELab colour, L*, a* and b*, for patterns that differ in hue rather than lightness: it has no
place in :func:`compute_signal` (one value per vertex) and comes from :func:`compute_channels`.
Geometric signals for relief patterns (the journal paper):
``mean_curvature`` and ``shape_index``. ``quality`` is the mesh's own per-vertex scalar, and any
finite array of length n is accepted as it is.

Everything here is plain numpy (``np.bincount``), with no scipy.

References
----------
.. [1] IEC 61966-2-1:1999, "Default RGB colour space - sRGB".
.. [2] M. Meyer, M. Desbrun, P. Schroeder, A. H. Barr, "Discrete differential-geometry operators
   for triangulated 2-manifolds", Visualization and Mathematics III (2003).
.. [3] J. J. Koenderink, A. J. van Doorn, "Surface shape and curvature scales", Image and Vision
   Computing 10(8) (1992).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .errors import MeshError, SignalError
from .mesh import Topology, clean_faces, validate_mesh, vertex_normals

__all__ = [
    "CHANNEL_SIGNALS",
    "RELIEF_FIT",
    "RELIEF_FITS",
    "RELIEF_SCALE",
    "RELIEF_SMOOTHING",
    "QUIET_KEEP",
    "QUIET_SCALE",
    "SIGNALS",
    "ball_mean",
    "compute_channels",
    "compute_signal",
    "gaussian_curvature",
    "gray",
    "lab",
    "lightness",
    "mean_curvature",
    "quiet_vertices",
    "quietest",
    "reads_colours",
    "relief",
    "relief_fits",
    "shape_index",
]

SIGNALS = ("lightness", "gray", "quality", "mean_curvature", "shape_index", "relief")
_COLOUR_SIGNALS = ("lightness", "gray")
#: Signals with several channels, and the names of their channels.
CHANNEL_SIGNALS = {"lab": ("L", "a", "b")}

# Y row of the sRGB (linear) -> XYZ matrix for the D65 white, normalised so that white has Y = 1
# (the values scikit-image uses). L* needs only Y: X and Z enter a* and b*.
_SRGB_TO_Y = np.array([0.212671, 0.715160, 0.072169])
_GRAY_WEIGHTS = np.array([0.21, 0.72, 0.07])
# X and Z rows of the same matrix, each divided by the D65 white's X or Z (scikit-image's
# values), so that X/Xn and Z/Zn enter f as Y does.
_SRGB_TO_XZ = np.array([[0.412453, 0.357580, 0.180423], [0.019334, 0.119193, 0.950227]]) / np.array(
    [[0.95047], [1.08883]]
)
_LAB_EPSILON = (6.0 / 29.0) ** 3
_LAB_KAPPA = (29.0 / 3.0) ** 3


# --------------------------------------------------------------------------------------------
# Colours
# --------------------------------------------------------------------------------------------


def _unit_rgb(colors: ArrayLike) -> np.ndarray:
    """Validate per-vertex colours and return their RGB channels as float64 in [0, 1]."""
    c = np.asarray(colors)
    if c.ndim != 2 or c.shape[1] not in (3, 4):
        raise SignalError(
            f"colours must be an (n, 3) RGB or (n, 4) RGBA array, got shape {c.shape}: "
            "pass one colour per vertex"
        )
    c = c[:, :3]  # alpha plays no part in the signal
    if c.dtype == np.bool_ or not (
        np.issubdtype(c.dtype, np.integer) or np.issubdtype(c.dtype, np.floating)
    ):
        raise SignalError(
            f"colours must be floats in [0, 1] or 8-bit integers, got dtype {c.dtype}: "
            "convert them with np.asarray(colors, dtype=float) / 255 or .astype(np.uint8)"
        )
    if np.issubdtype(c.dtype, np.integer):
        if c.size and (c.min() < 0 or c.max() > 255):
            raise SignalError(
                f"integer colours are read as 8-bit values in [0, 255], but they span "
                f"[{c.min()}, {c.max()}]: rescale them to 0..255 (e.g. 16-bit values // 257) "
                "or pass floats in [0, 1]"
            )
        return c.astype(np.float64) / 255.0
    c = c.astype(np.float64)
    bad = ~np.isfinite(c)
    if bad.any():
        raise SignalError(
            f"colours contain {int(bad.sum())} NaN or infinite values (first at vertex "
            f"{int(np.nonzero(bad.any(axis=1))[0][0])}): fill them (e.g. with 0) or colour "
            "those vertices before computing the signal"
        )
    outside = (c < 0.0) | (c > 1.0)
    if outside.any():
        hint = (
            "they look like 8-bit values: divide by 255 or pass a uint8 array"
            if c.min() >= 0.0 and c.max() <= 255.0 and np.all(c == np.round(c))
            else "clip them with np.clip(colors, 0, 1) or rescale them to [0, 1]"
        )
        raise SignalError(
            f"float colours must lie in [0, 1], but {int(outside.sum())} value(s) do not "
            f"(range [{c.min():.6g}, {c.max():.6g}]): {hint}"
        )
    return c


def lightness(colors: ArrayLike) -> np.ndarray:
    """CIELab lightness L* of sRGB vertex colours (D65 white).

    The sRGB values are linearised with the sRGB transfer function (linear below 0.04045, a 2.4
    power above), the relative luminance Y is taken with the sRGB primaries, and
    L* = 116 f(Y) - 16 with the CIE f (cube root, linear near black).

    Parameters
    ----------
    colors : array_like, shape (n, 3) or (n, 4)
        Gamma-encoded sRGB colours, as floats in [0, 1] or as 8-bit integers (uint8) in
        [0, 255]. An alpha channel is ignored.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        L* in [0, 100]: 0 for black, 100 for white, about 53.39 for sRGB mid-grey (0.5).

    Raises
    ------
    SignalError
        On a wrong shape or dtype, NaN/inf, or float values outside [0, 1].

    References
    ----------
    .. [1] IEC 61966-2-1:1999; CIE 15:2004 (CIELab).
    """
    return _lab(colors, lightness_only=True)[:, 0]


def _lab_f(t: np.ndarray) -> np.ndarray:
    # The CIE f: cube root above epsilon, linear below (continuous, with f(eps) = 6/29).
    return np.where(t > _LAB_EPSILON, np.cbrt(t), (_LAB_KAPPA * t + 16.0) / 116.0)


def _lab(colors: ArrayLike, lightness_only: bool) -> np.ndarray:
    rgb = _unit_rgb(colors)
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    y = linear @ _SRGB_TO_Y
    lstar = np.where(y > _LAB_EPSILON, 116.0 * np.cbrt(y) - 16.0, _LAB_KAPPA * y)
    lstar = np.clip(lstar, 0.0, 100.0)
    if lightness_only:
        return lstar[:, None]
    fx, fz = _lab_f(linear @ _SRGB_TO_XZ.T).T
    fy = _lab_f(y)
    return np.column_stack([lstar, 500.0 * (fx - fy), 200.0 * (fy - fz)])


def lab(colors: ArrayLike) -> np.ndarray:
    """CIE L*a*b* of sRGB vertex colours (D65 white), the channels of ``signal='lab'``.

    The same path as :func:`lightness` (sRGB linearisation, the sRGB primaries, the CIE f), with
    X and Z beside Y; column 0 is exactly :func:`lightness`.

    Parameters
    ----------
    colors : array_like, shape (n, 3) or (n, 4)
        Gamma-encoded sRGB colours, floats in [0, 1] or uint8; alpha is ignored.

    Returns
    -------
    numpy.ndarray, shape (n, 3), float64
        L* in [0, 100], a* (green - red) and b* (blue - yellow), each about -128..128 for sRGB
        colours; 0, 0 for greys. Matches ``skimage.color.rgb2lab`` to about 1e-12 (to 2e-4
        near black, where scikit-image rounds the CIE constants 0.008856 and 7.787).

    Raises
    ------
    SignalError
        As :func:`lightness`.
    """
    return _lab(colors, lightness_only=False)


def gray(colors: ArrayLike) -> np.ndarray:
    """Gray level 0.21 R + 0.72 G + 0.07 B of the (gamma-encoded) vertex colours.

    Parameters
    ----------
    colors : array_like, shape (n, 3) or (n, 4)
        Floats in [0, 1] or 8-bit integers in [0, 255] (scaled to [0, 1]); alpha is ignored.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        Values in [0, 1].

    Raises
    ------
    SignalError
        As :func:`lightness`.
    """
    return np.clip(_unit_rgb(colors) @ _GRAY_WEIGHTS, 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------


def _face_terms(v: np.ndarray, f: np.ndarray):
    """Per-corner quantities of every triangle.

    Returns the cotangent of each corner angle (m, 3), the corner angles (m, 3), the face areas
    (m,) and the two edge vectors leaving each corner, towards corners c+1 and c+2 (m, 3, 3).
    Degenerate faces (zero area) get cotangent 0 and area 0, so they add nothing to the
    Laplacian or the areas; a sliver's angles (0, 0, pi) still count in the angle sums, where
    they fill the angle the sliver occupies.
    """
    p = v[f]  # (m, 3 corners, 3 coords)
    # At corner c, the two edges leave towards corners c+1 and c+2.
    u = np.roll(p, -1, axis=1) - p
    w = np.roll(p, -2, axis=1) - p
    cross = np.cross(u, w)  # the same face normal (times 2A) at every corner
    sin2a = np.linalg.norm(cross, axis=2)  # |u x w| = 2A, for each corner
    dot = np.einsum("mcj,mcj->mc", u, w)
    # A face is degenerate when its area is negligible next to its edge lengths.
    scale = np.einsum("mcj,mcj->mc", u, u).max(axis=1)
    degenerate = sin2a[:, 0] <= 1e-12 * scale
    safe = np.where(degenerate[:, None], 1.0, sin2a)
    cot = np.where(degenerate[:, None], 0.0, dot / safe)
    angle = np.arctan2(sin2a, dot)
    area = np.where(degenerate, 0.0, 0.5 * sin2a[:, 0])
    return cot, angle, area, u, w


def _mixed_area(n: int, f: np.ndarray, cot: np.ndarray, area: np.ndarray, u, w) -> np.ndarray:
    """Mixed Voronoi area of every vertex (Meyer et al. 2003, Fig. 4)."""
    # Voronoi part of corner c: (|u|^2 cot(angle at c+2) + |w|^2 cot(angle at c+1)) / 8, where
    # u runs c -> c+1 (opposite corner c+2) and w runs c -> c+2 (opposite corner c+1).
    uu = np.einsum("mcj,mcj->mc", u, u)
    ww = np.einsum("mcj,mcj->mc", w, w)
    voronoi = (uu * np.roll(cot, -2, axis=1) + ww * np.roll(cot, -1, axis=1)) / 8.0
    obtuse = cot < 0.0
    face_obtuse = obtuse.any(axis=1)
    corner_area = np.where(
        face_obtuse[:, None],
        np.where(obtuse, area[:, None] / 2.0, area[:, None] / 4.0),
        voronoi,
    )
    return np.bincount(f.ravel(), weights=corner_area.ravel(), minlength=n)


def _boundary_vertices(n: int, f: np.ndarray) -> np.ndarray:
    """Vertices on an edge that belongs to exactly one face."""
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges = edges[edges[:, 0] != edges[:, 1]]  # faces with a repeated index are not edges
    keys = edges[:, 0] * np.int64(n) + edges[:, 1]
    unique, counts = np.unique(keys, return_counts=True)
    single = unique[counts == 1]
    boundary = np.zeros(n, dtype=bool)
    boundary[single // n] = True
    boundary[single % n] = True
    return boundary


def _curvatures(vertices: ArrayLike, faces: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean and Gaussian curvature of every vertex (see the public functions)."""
    v, f = validate_mesh(vertices, faces)
    f = clean_faces(f)  # a duplicated face would count twice in every sum
    n = len(v)
    cot, angle, area, u, w = _face_terms(v, f)
    mixed = _mixed_area(n, f, cot, area, u, w)
    normals = vertex_normals(v, f)

    # Cotangent Laplacian L(x_i) = sum_j (cot a_ij + cot b_ij) (x_i - x_j): the edge from
    # corner c+1 to corner c+2 is weighted by the cotangent at corner c.
    i = np.roll(f, -1, axis=1).ravel()
    j = np.roll(f, -2, axis=1).ravel()
    weight = cot.ravel()
    diff = v[i] - v[j]
    lap = np.zeros((n, 3))
    for k in range(3):
        lap[:, k] = np.bincount(i, weights=weight * diff[:, k], minlength=n) - np.bincount(
            j, weights=weight * diff[:, k], minlength=n
        )
    ok = mixed > 0
    # Mean-curvature normal K = L / (2A) = 2 H n, so H = (L . n) / (4A); projecting onto the
    # normal gives H its sign (positive where the surface bends away from the normal).
    mean = np.zeros(n)
    mean[ok] = np.einsum("ij,ij->i", lap[ok], normals[ok]) / (4.0 * mixed[ok])

    angle_sum = np.bincount(f.ravel(), weights=angle.ravel(), minlength=n)
    full = np.where(_boundary_vertices(n, f), np.pi, 2.0 * np.pi)
    gauss = np.zeros(n)
    gauss[ok] = (full[ok] - angle_sum[ok]) / mixed[ok]
    return mean, gauss


def mean_curvature(vertices: ArrayLike, faces: ArrayLike) -> np.ndarray:
    """Discrete mean curvature H = (k1 + k2) / 2 at every vertex.

    The cotangent Laplacian over the mixed Voronoi area gives the mean-curvature normal
    K = 2 H n (Meyer et al. 2003); H is its projection onto the area-weighted vertex normal,
    divided by 2. Sign: a sphere whose faces are oriented with outward normals has H = +1/R;
    flipping the face orientation flips the sign.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Consistently oriented triangles.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        H in inverse model units. Vertices in no (non-degenerate) face get 0. On mesh-boundary
        vertices the estimate is one-sided and unreliable; edgeLBP never makes them admissible.

    Raises
    ------
    MeshError
        On malformed vertices or faces.

    References
    ----------
    .. [1] Meyer, Desbrun, Schroeder, Barr (2003), section 3.
    """
    return _curvatures(vertices, faces)[0]


def gaussian_curvature(vertices: ArrayLike, faces: ArrayLike) -> np.ndarray:
    """Discrete Gaussian curvature K = k1 k2: angle defect over the mixed Voronoi area.

    The defect is 2 pi minus the sum of the corner angles at the vertex (pi minus the sum on the
    mesh boundary). Vertices in no (non-degenerate) face get 0.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        K in inverse squared model units (1/R^2 on a sphere of radius R).

    Raises
    ------
    MeshError
        On malformed vertices or faces.
    """
    return _curvatures(vertices, faces)[1]


def shape_index(vertices: ArrayLike, faces: ArrayLike) -> np.ndarray:
    """Koenderink's shape index S in [-1, 1] at every vertex.

    With the principal curvatures k1,2 = H +- sqrt(max(H^2 - K, 0)) (so k1 >= k2),
    S = (2 / pi) arctan((k1 + k2) / (k1 - k2)), evaluated as (2 / pi) arctan2(H, sqrt(...)) so
    that umbilics (k1 = k2) get S = sign(H): +1 on a sphere with outward normals (a cap), -1 on
    a cup, +0.5 on a cylinder (a ridge), -0.5 on a rut, 0 on a saddle, and 0 where the surface
    is flat (H = K = 0, where S is undefined). The sign follows :func:`mean_curvature`, hence the
    face orientation.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Consistently oriented triangles.

    Returns
    -------
    numpy.ndarray, shape (n,), float64

    Raises
    ------
    MeshError
        On malformed vertices or faces.

    References
    ----------
    .. [1] Koenderink, van Doorn (1992).
    """
    mean, gauss = _curvatures(vertices, faces)
    half_gap = np.sqrt(np.maximum(mean * mean - gauss, 0.0))  # (k1 - k2) / 2
    return (2.0 / np.pi) * np.arctan2(mean, half_gap)


# --------------------------------------------------------------------------------------------
# Dispatch
# --------------------------------------------------------------------------------------------


def _per_vertex(values: ArrayLike, n: int, what: str) -> np.ndarray:
    """Validate a user-supplied per-vertex scalar array."""
    a = np.asarray(values)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 1:
        raise SignalError(
            f"{what} must be a 1-D array with one value per vertex, got shape {a.shape}: "
            "for colours pass colors=... with signal='lightness' or 'gray'"
        )
    if a.dtype == np.bool_:
        a = a.astype(np.float64)
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise SignalError(f"{what} must be numeric, got dtype {a.dtype}: pass a float array")
    if len(a) != n:
        raise SignalError(
            f"{what} has {len(a)} values but the mesh has {n} vertices: pass one value per "
            "vertex, in vertex order (the array must not be per face)"
        )
    a = a.astype(np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        raise SignalError(
            f"{what} contains {int(bad.sum())} NaN or infinite values (first at vertex "
            f"{int(np.nonzero(bad)[0][0])}): replace them with finite values "
            "(e.g. np.nan_to_num, or the mean of the neighbours)"
        )
    return a


def reads_colours(signal: Any) -> bool:
    """Whether the named ``signal`` is computed from the vertex colours (an array is not)."""
    return isinstance(signal, str) and (signal in _COLOUR_SIGNALS or signal in CHANNEL_SIGNALS)


def compute_signal(
    signal: str | ArrayLike,
    vertices: ArrayLike,
    faces: ArrayLike,
    colors: ArrayLike | None = None,
    quality: ArrayLike | None = None,
    radius: float | None = None,
) -> np.ndarray:
    """The scalar h on the vertices, by name or from an array.

    Parameters
    ----------
    signal : str or array_like
        One of :data:`SIGNALS` -- ``'lightness'`` (CIELab L*, needs ``colors``), ``'gray'``
        (needs ``colors``), ``'quality'`` (needs ``quality``), ``'mean_curvature'``,
        ``'shape_index'`` -- or an array with one finite value per vertex, used as it is.
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Only the geometric signals read the faces.
    colors : array_like, shape (n, 3) or (n, 4), optional
        Vertex colours, floats in [0, 1] or uint8.
    quality : array_like, shape (n,), optional
        The mesh's per-vertex quality.
    radius : float, optional
        edgeLBP's R_max in model units, for ``'relief'``: it is fitted at ``RELIEF_SCALE *
        radius`` (default: at its own default scale). The other signals do not read it.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        Finite values.

    Raises
    ------
    SignalError
        Unknown signal name; a colour signal without colours or ``'quality'`` without quality;
        an array of the wrong length, shape or dtype, or with NaN/inf.
    MeshError
        Malformed vertices (or faces, for the geometric signals).
    """
    v = np.asarray(vertices)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(
            f"vertices must be an (n, 3) array of coordinates, got shape {v.shape}: "
            "pass one x, y, z row per vertex"
        )
    n = len(v)
    if not isinstance(signal, str):
        return _per_vertex(signal, n, "the signal array")
    if signal in CHANNEL_SIGNALS:
        raise SignalError(
            f"signal {signal!r} has {len(CHANNEL_SIGNALS[signal])} channels, not one value per "
            "vertex: use it with edgelbp.describe or compute_channels, or take 'lightness' "
            "(its L*) here"
        )
    if signal not in SIGNALS:
        raise SignalError(
            f"unknown signal {signal!r}: use one of {', '.join(SIGNALS)}, or pass an array "
            "with one value per vertex"
        )
    if signal in _COLOUR_SIGNALS:
        if colors is None:
            raise SignalError(
                f"signal {signal!r} needs per-vertex colours, but the mesh has none: use "
                "signal='quality' or a geometric signal ('mean_curvature', 'shape_index'), "
                "or colour the mesh first"
            )
        c = np.asarray(colors)
        if c.ndim >= 1 and len(c) != n:
            raise SignalError(
                f"there are {len(c)} colours but the mesh has {n} vertices: pass one colour "
                "per vertex (per-face or texture colours must be transferred to the vertices "
                "first)"
            )
        return lightness(c) if signal == "lightness" else gray(c)
    if signal == "quality":
        if quality is None:
            raise SignalError(
                "signal 'quality' needs a per-vertex quality array, but none was given: pass "
                "quality=..., or use 'lightness'/'gray' with colours or a geometric signal"
            )
        return _per_vertex(quality, n, "the vertex quality")
    if signal == "relief":
        return relief(v, faces, None if radius is None else RELIEF_SCALE * radius)
    h = mean_curvature(v, faces) if signal == "mean_curvature" else shape_index(v, faces)
    return h


def compute_channels(
    signal: str | ArrayLike,
    vertices: ArrayLike,
    faces: ArrayLike,
    colors: ArrayLike | None = None,
    quality: ArrayLike | None = None,
    radius: float | None = None,
) -> np.ndarray:
    """The signal's channels on the vertices: (n, 3) for ``'lab'``, else (n, 1).

    Parameters and errors as :func:`compute_signal`, which gives every one-channel signal;
    ``'lab'`` needs ``colors`` (CIE L*, a*, b*, :func:`lab`).

    Returns
    -------
    numpy.ndarray, shape (n, channels), float64
    """
    if not (isinstance(signal, str) and signal in CHANNEL_SIGNALS):
        h = compute_signal(signal, vertices, faces, colors=colors, quality=quality, radius=radius)
        return h[:, None]
    n = len(np.asarray(vertices))
    if colors is None or len(np.asarray(colors)) != n:
        # compute_signal's own message for a colour signal without (enough) colours, naming
        # the signal asked for.
        try:
            compute_signal("lightness", vertices, faces, colors=colors)
        except SignalError as exc:
            raise SignalError(str(exc).replace("'lightness'", repr(signal), 1)) from None
    return lab(colors)


# --------------------------------------------------------------------------------------------
# Relief at the ring's scale
# --------------------------------------------------------------------------------------------

#: What :func:`relief` measures: the column of ``_kernels.relief.fit_relief`` each name reads.
RELIEF_FITS = {"quadric": 1, "plane": 0, "normal": 2}
#: The default scale of :func:`relief`, as a fraction of edgeLBP's R_max (held-out choice of
#: scripts/run_cpp_experiment.py --select, docs/results/relief-small-selection.md).
RELIEF_SCALE = 1.0
#: The default fit of :func:`relief` (the same held-out choice).
RELIEF_FIT = "quadric"
#: The default low-pass of :func:`relief`, the radius of the ball its height is averaged over
#: as a fraction of its scale: none. The band-pass picked on half the shapes (0.5 at 0.7 R_max,
#: docs/results/relief-band-selection.md) did worse than this default on the other half.
RELIEF_SMOOTHING = 0.0
#: Where a relief descriptor pools its codes (:func:`quiet_vertices`): the fraction ``keep`` of
#: the vertices whose relief is quietest over a ball of ``scale`` x R_max. Held-out choice on
#: the pick half of the shapes, with the radii R_max / 2 and R_max (docs/results "Pooling where
#: the relief is quiet"; at R_max alone the pick half preferred 0.4, 2% more mAP).
QUIET_SCALE = 2.0
QUIET_KEEP = 0.3


def relief(
    vertices: ArrayLike,
    faces: ArrayLike,
    scale: float | None = None,
    fit: str = RELIEF_FIT,
    smoothing: float = RELIEF_SMOOTHING,
) -> np.ndarray:
    """Relief of every vertex over the surface smoothed at a stated scale (or a band-pass).

    About each vertex v, the vertices reached over mesh edges inside the ball of radius
    ``scale`` (never across a gap to another sheet) are weighted by (1 - d^2 / scale^2)^2 and
    fitted with a plane (weighted PCA), then with a quadric height field in the plane's frame.
    ``fit='quadric'`` gives the signed height of v over the quadric, ``'plane'`` over the plane,
    both divided by ``scale`` (positive where v stands out along its outward normal);
    ``'normal'`` the angle in radians between v's normal and the plane's. Unlike the one-ring
    curvatures, the fit averages over about (scale / edge)^2 vertices, so a bump of about the
    scale gives a smooth signal. The quadric absorbs the base shape's curvature at
    that scale, not its details of that size (a leg, an ear), which then show as relief too.
    With ``smoothing`` > 0 the height is then averaged over the ball of radius
    ``smoothing * scale`` (same weights): a band-pass between the two radii, whose low-pass
    takes out what the tessellation adds to each vertex's height.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Consistently oriented triangles (the sign follows the face orientation).
    scale : float, optional
        Radius of the fit in model units. Default ``RELIEF_SCALE`` (1.0) times edgeLBP's default
        R_max, 4% of the bounding-box diagonal; :func:`compute_signal` (and so ``describe``
        and the filters) passes ``scale=RELIEF_SCALE * R`` for edgeLBP's radius R.
        It should span a few edges: below two, the fit sees only the
        one ring and is as noisy as :func:`mean_curvature`.
    fit : {'quadric', 'plane', 'normal'}
        Default ``RELIEF_FIT`` ('quadric'), the held-out choice with ``RELIEF_SCALE``.
    smoothing : float
        Radius of the low-pass as a fraction of ``scale``, >= 0. Default ``RELIEF_SMOOTHING``
        (0: the height itself, bit for bit the signal before the low-pass existed). 0.5 at
        ``scale`` 0.7 R_max was the pick half's choice of docs/results/relief-band-selection.md
        and the better signal on all 144 models there, but not on the held-out half.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        Dimensionless (heights in units of ``scale``), so invariant to rigid motions and to a
        uniform scaling of the mesh with ``scale`` scaled alike. 0 on vertices in no face.

    Raises
    ------
    MeshError
        On malformed vertices or faces.
    ParameterError
        On a scale that is not a positive finite length, an unknown fit or a smoothing that
        is not a finite fraction >= 0.

    References
    ----------
    .. [1] E. Moscoso Thompson, S. Biasotti, "Description and retrieval of geometric patterns on
       surface meshes using an edge-based LBP approach", Pattern Recognition 82 (2018).
    .. [2] D. Levin, "The approximation power of moving least-squares", Mathematics of
       Computation 67 (1998).
    """
    from .errors import ParameterError

    if fit not in RELIEF_FITS:
        raise ParameterError(f"unknown relief fit {fit!r}: use one of {', '.join(RELIEF_FITS)}")
    if isinstance(smoothing, bool) or not (
        isinstance(smoothing, int | float) and np.isfinite(smoothing) and smoothing >= 0
    ):
        raise ParameterError(
            f"smoothing must be a finite fraction of the scale >= 0, got {smoothing!r}: e.g. "
            "0.5, or 0 for the unsmoothed height"
        )
    walk = _ball_walks(vertices, faces)
    scale = _relief_scale(scale, walk.topo)
    h = _fit_relief(walk, scale)[:, RELIEF_FITS[fit]].copy()
    return h if smoothing == 0 else _smooth_ball(walk, h, smoothing * scale)


def ball_mean(vertices: ArrayLike, faces: ArrayLike, h: ArrayLike, radius: float) -> np.ndarray:
    """Weighted mean of ``h`` over each vertex's ball, the low-pass of :func:`relief`.

    The ball of vertex v holds the vertices reached from v over mesh edges without leaving the
    open ball of ``radius`` about it, each weighted by (1 - d^2 / radius^2)^2.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
    h : array_like, shape (n,)
        Finite values, one per vertex.
    radius : float
        Radius of the ball in model units.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        The same bits whatever the thread count.

    Raises
    ------
    MeshError, SignalError, ParameterError
        On a malformed mesh, an ``h`` of the wrong length or not finite, a bad radius.
    """
    from ._parameters import check_radius
    from .errors import ParameterError

    try:
        radius = check_radius(radius)
    except ParameterError:
        raise ParameterError(
            f"radius must be a positive finite length in model units, got {radius!r}: a few edges"
        ) from None
    walk = _ball_walks(vertices, faces)
    return _smooth_ball(walk, _per_vertex(h, walk.topo.n_vertices, "h"), radius)


def quiet_vertices(
    vertices: ArrayLike,
    faces: ArrayLike,
    h: ArrayLike,
    radius: float,
    *,
    scale: float = QUIET_SCALE,
    keep: float = QUIET_KEEP,
    among: ArrayLike | None = None,
) -> np.ndarray:
    """The vertices where ``h`` is quietest: where a relief descriptor should pool its codes.

    A relief signal is the pattern's part plus the base shape's own detail at the ring's
    scale (an ear, a lip, a foot), which no fit scale removes. The pattern covers the surface
    evenly; the shape's detail is local and lifts the signal's energy where it is. So the
    energy of ``h`` is averaged over each vertex's ball (:func:`ball_mean` of h^2, radius
    ``scale * radius``) and the ``keep`` fraction of the vertices (of ``among``) with the
    lowest is kept. ``describe(..., pool='quiet')`` pools the codes of these, ``among`` its
    admissible vertices.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
    h : array_like, shape (n,)
        The signal the codes are computed on, e.g. :func:`relief`.
    radius : float
        edgeLBP's R_max in model units.
    scale : float
        Radius of the energy's ball as a multiple of ``radius``, > 0. Default ``QUIET_SCALE``.
    keep : float
        Fraction of the vertices kept, in (0, 1]. Default ``QUIET_KEEP``.
    among : array_like of bool, shape (n,), optional
        The vertices ranked (default all); the others are never kept.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True at the kept vertices (ties at the threshold kept too).

    Raises
    ------
    MeshError, SignalError, ParameterError
        On a malformed mesh, an ``h`` of the wrong length or not finite, a bad radius, scale
        or keep.
    """
    from ._parameters import check_radius
    from .errors import ParameterError

    radius = check_radius(radius)
    for label, value, ok, example in (
        ("scale", scale, lambda x: x > 0, "2 (twice R_max)"),
        ("keep", keep, lambda x: 0 < x <= 1, "0.3 (the quietest 30%)"),
    ):
        if isinstance(value, bool) or not (
            isinstance(value, int | float) and np.isfinite(value) and ok(value)
        ):
            raise ParameterError(f"{label} is out of range, got {value!r}: e.g. {example}")
    walk = _ball_walks(vertices, faces)
    n = walk.topo.n_vertices
    h = _per_vertex(h, n, "h")
    ranked = np.ones(n, bool) if among is None else np.asarray(among)
    if ranked.dtype != np.bool_ or ranked.shape != (n,) or not ranked.any():
        raise ParameterError(
            f"among must be a bool array of one value per vertex ({n}) with a True, got "
            f"{ranked.dtype} of shape {ranked.shape}"
        )
    return quietest(_smooth_ball(walk, h * h, scale * radius), keep, ranked)


def quietest(energy: np.ndarray, keep: float, among: np.ndarray) -> np.ndarray:
    """The rule of :func:`quiet_vertices` on an energy already computed (n,): the ``keep``
    fraction of the vertices of ``among`` (bool, n) with the lowest, ties at the threshold
    kept. For trying several fractions on one energy (``run_cpp_experiment.py --select``)."""
    return among & (energy <= np.quantile(energy[among], keep))


def relief_fits(vertices: ArrayLike, faces: ArrayLike, scale: float | None = None) -> np.ndarray:
    """Every fit of :func:`relief` at once, one column per name of :data:`RELIEF_FITS`.

    Unsmoothed (``smoothing=0``).

    Returns
    -------
    numpy.ndarray, shape (n, 3), float64
        Columns: plane height, quadric height (both / ``scale``), normal deviation (radians).
    """
    walk = _ball_walks(vertices, faces)
    return _fit_relief(walk, _relief_scale(scale, walk.topo))


class _BallWalks(NamedTuple):
    # What the ball-walk kernels of _kernels.relief read: the mesh, its vertex adjacency
    # (CSR) and the blocks the vertices are split into.
    topo: Topology
    adj_ptr: np.ndarray
    adj_idx: np.ndarray
    blocks: int


def _ball_walks(vertices: ArrayLike, faces: ArrayLike) -> _BallWalks:
    import numba

    from .locate import _vertex_adjacency
    from .mesh import topology

    topo = topology(vertices, faces)
    adj_ptr, adj_idx = _vertex_adjacency(topo)
    # Each block allocates two n-vectors once; the vertices are independent, so the split
    # changes nothing in the result.
    blocks = max(1, min(topo.n_vertices // 256, 8 * numba.get_num_threads()))
    return _BallWalks(topo, adj_ptr, adj_idx, blocks)


def _relief_scale(scale: float | None, topo: Topology) -> float:
    # The fits' scale as given, or RELIEF_SCALE x the default radius of this mesh.
    from ._parameters import check_radius
    from .errors import ParameterError
    from .radius import DEFAULT_RADIUS

    if scale is None:
        scale = RELIEF_SCALE * DEFAULT_RADIUS.resolve(topo.vertices)
    try:
        return check_radius(scale)
    except ParameterError:
        raise ParameterError(
            f"scale must be a positive finite length in model units, got {scale!r}: a few "
            "edges, e.g. edgeLBP's R_max"
        ) from None


def _fit_relief(walk: _BallWalks, scale: float) -> np.ndarray:
    from ._kernels.cache import announce_compile
    from ._kernels.relief import fit_relief

    announce_compile(fit_relief)
    topo = walk.topo
    return fit_relief(topo.vertices, topo.normals, walk.adj_ptr, walk.adj_idx, scale, walk.blocks)


def _smooth_ball(walk: _BallWalks, h: np.ndarray, radius: float) -> np.ndarray:
    from ._kernels.cache import announce_compile
    from ._kernels.windows import mean_over_windows

    announce_compile(mean_over_windows)
    every = np.arange(walk.topo.n_vertices, dtype=np.int64)
    return mean_over_windows(
        walk.topo.vertices, walk.adj_ptr, walk.adj_idx, np.asarray(h, np.float64), radius,
        every, walk.blocks, True,
    )  # fmt: skip

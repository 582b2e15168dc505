"""Colours of the pictures: edgeLBP codes on a perceptual colormap, bits, overlays.

Codes 0..P get the P + 1 colours of a perceptual colormap (viridis by default: dark violet for
0, yellow for P) sampled at m / P, so every code has exactly one colour and a picture can be read
back pixel by pixel; vertices that are not admissible (code -1) are grey, a colour no perceptual
colormap of matplotlib's passes through. Only numpy and matplotlib's colormap data are used:
this module imports without Open3D.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError

__all__ = [
    "DEFAULT_COLORMAP",
    "PERCEPTUAL_COLORMAPS",
    "NOT_ADMISSIBLE_GREY",
    "BIT_COLORS",
    "RING_COLOR",
    "EDGE_COLOR",
    "START_COLOR",
    "ARROW_COLOR",
    "BACKGROUND",
    "code_table",
    "code_colors",
    "bit_colors",
    "as_rgb",
    "lighten",
    "to_uint8",
]

#: Colormap of the codes.
DEFAULT_COLORMAP = "viridis"
#: Perceptually uniform colormaps of matplotlib that may be used for codes.
PERCEPTUAL_COLORMAPS = ("viridis", "cividis", "plasma", "inferno", "magma")
#: Grey of the vertices that are not admissible (the same as ``edgelbp.io.code_colors``).
NOT_ADMISSIBLE_GREY = (0.55, 0.55, 0.55)
#: Colour of a ring sample whose bit is 0 (dark blue) and 1 (yellow).
BIT_COLORS = ((0.13, 0.25, 0.75), (1.0, 0.83, 0.0))
#: Colour of the ring polylines.
RING_COLOR = (0.08, 0.08, 0.08)
#: Colour of the mesh edges drawn under the rings.
EDGE_COLOR = (0.42, 0.42, 0.42)
#: Colour of the start point marker (red).
START_COLOR = (0.89, 0.10, 0.11)
#: Colour of the arrows of the start-point field (red: it stands out on black-and-white patterns).
ARROW_COLOR = (0.89, 0.10, 0.11)
#: Background of the offscreen pictures.
BACKGROUND = (1.0, 1.0, 1.0)


def _check_samples(samples: int) -> int:
    if isinstance(samples, bool) or int(samples) != samples or samples < 1:
        raise ParameterError(
            f"samples must be a positive integer (the P of the codes 0..P), got {samples!r}"
        )
    return int(samples)


def code_table(samples: int, colormap: str = DEFAULT_COLORMAP) -> np.ndarray:
    """The colour of each code 0..P.

    Parameters
    ----------
    samples : int
        P, samples per ring: codes lie in 0..P.
    colormap : str
        One of :data:`PERCEPTUAL_COLORMAPS`.

    Returns
    -------
    ndarray of float64, shape (P + 1, 3)
        Row m: sRGB in [0, 1] of code m, the colormap at m / P.

    Raises
    ------
    ParameterError
        Bad ``samples`` or a colormap that is not perceptual.
    """
    p = _check_samples(samples)
    if colormap not in PERCEPTUAL_COLORMAPS:
        raise ParameterError(
            f"colormap {colormap!r} is not one of the perceptual colormaps: use one of "
            f"{', '.join(PERCEPTUAL_COLORMAPS)}"
        )
    import matplotlib  # the colormap data only; pyplot is not loaded

    cmap = matplotlib.colormaps[colormap]
    return np.asarray(cmap(np.arange(p + 1) / p), dtype=np.float64)[:, :3]


def code_colors(
    values: ArrayLike,
    samples: int,
    colormap: str = DEFAULT_COLORMAP,
    grey: ArrayLike = NOT_ADMISSIBLE_GREY,
) -> np.ndarray:
    """RGB colours of edgeLBP codes: the colormap's for 0..P, grey for -1.

    Parameters
    ----------
    values : array_like of int, shape (n,)
        Codes of one ring (a column of ``EdgeLBPResult.values``), -1 where not admissible.
    samples : int
        P.
    colormap : str
        See :func:`code_table`.
    grey : RGB
        Colour of the vertices that are not admissible.

    Returns
    -------
    ndarray of float64, shape (n, 3)

    Raises
    ------
    ParameterError
        Values that are not integers in -1..P.
    """
    table = code_table(samples, colormap)
    v = np.asarray(values)
    if v.ndim != 1:
        raise ParameterError(
            f"values must be a 1-D array of codes (one ring), got shape {v.shape}: pass "
            "result.values[:, k - 1] for ring k"
        )
    if v.size and (not np.issubdtype(v.dtype, np.number) or np.any(v != np.round(v))):
        raise ParameterError("codes must be integers in -1..P: pass EdgeLBPResult.values")
    v = v.astype(np.int64)
    bad = (v < -1) | (v > samples)
    if bad.any():
        raise ParameterError(
            f"code {int(v[bad][0])} is outside -1..{samples}: pass the samples the codes were "
            "computed with"
        )
    out = np.empty((v.size, 3))
    admissible = v >= 0
    out[admissible] = table[v[admissible]]
    out[~admissible] = as_rgb(grey)
    return out


def bit_colors(bits: ArrayLike) -> np.ndarray:
    """RGB of ring samples by bit: :data:`BIT_COLORS` (0 dark blue, 1 yellow); shape (..., 3)."""
    b = np.asarray(bits, dtype=bool)
    return np.where(b[..., None], np.array(BIT_COLORS[1]), np.array(BIT_COLORS[0]))


def as_rgb(color: ArrayLike) -> np.ndarray:
    """One colour as float RGB in [0, 1] (RGB or RGBA, floats in [0, 1] or 0..255 integers)."""
    c = np.asarray(color)
    if c.shape not in ((3,), (4,)):
        raise ParameterError(f"a colour is 3 (RGB) or 4 (RGBA) numbers, got shape {c.shape}")
    c = c[:3].astype(np.float64) / (255.0 if np.issubdtype(c.dtype, np.integer) else 1.0)
    if not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > 1:
        raise ParameterError(f"colour components must lie in [0, 1], got {c.tolist()}")
    return c


def lighten(colors: ArrayLike, amount: float) -> np.ndarray:
    """Mix colours with white: 0 keeps them, 1 gives white (so overlays stand out)."""
    c = np.asarray(colors, dtype=np.float64)[..., :3]
    return c + float(amount) * (1.0 - c)


def to_uint8(colors: ArrayLike) -> np.ndarray:
    """Float colours in [0, 1] as uint8 0..255 (rounded), the values a rendered image holds."""
    return np.clip(np.rint(np.asarray(colors, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)

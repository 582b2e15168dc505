"""Colour-histogram baselines of the paper: Hist1 and Hist2.

Both are 16-bin histograms of the CIELab lightness L* of the vertex colours, counted over the
vertices and normalised to sum to 1. Hist1's bins span the mesh's own range
``[min L*, max L*]`` (a mesh of a single lightness puts everything in the first bin); Hist2's
span the fixed range ``[0, 100]``. They are returned as ``(1, 16)`` matrices, one-ring
descriptors, so that the Bhattacharyya distance of :mod:`edgelbp.distances` applies unchanged.

Note that for pure black-and-white colours (L* only 0 or 100) the two coincide whenever a mesh
holds both colours: the paper's differences come from grey levels in its textures.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError, SignalError
from ..signals import lightness

__all__ = ["lightness_histogram", "hist1", "hist2", "BINS"]

#: Number of bins of the paper's histograms.
BINS = 16


def lightness_histogram(
    values: ArrayLike, bins: int = BINS, value_range: tuple[float, float] | None = (0.0, 100.0)
) -> np.ndarray:
    """Normalised histogram of per-vertex values as a ``(1, bins)`` matrix.

    Parameters
    ----------
    values : array_like, shape (n,)
    bins : int
    value_range : (low, high) or None
        Bin range; ``None`` uses ``[min, max]`` of the values (all in bin 0 when they are equal).
        Values outside the range are clipped into the end bins.

    Returns
    -------
    ndarray of float64, shape (1, bins), summing to 1.
    """
    if isinstance(bins, bool) or not isinstance(bins, int | np.integer) or bins < 2:
        raise ParameterError(f"bins must be an integer >= 2, got {bins!r}: the paper uses 16")
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise SignalError("no values to count: the mesh has no vertices with a colour")
    if not np.all(np.isfinite(x)):
        raise SignalError("the values hold NaN or infinite entries: fix the vertex colours")
    lo, hi = (float(x.min()), float(x.max())) if value_range is None else map(float, value_range)
    if not hi >= lo:
        raise ParameterError(f"value_range must be (low, high) with low <= high, got {value_range}")
    if hi == lo:
        idx = np.zeros(x.size, dtype=np.int64)
    else:
        idx = np.clip(np.floor((x - lo) / (hi - lo) * bins).astype(np.int64), 0, bins - 1)
    counts = np.bincount(idx, minlength=bins).astype(np.float64)
    return (counts / counts.sum()).reshape(1, bins)


def hist1(colors: ArrayLike, bins: int = BINS) -> np.ndarray:
    """Hist1: L* histogram with bins spanning the mesh's own [min L*, max L*].

    Parameters
    ----------
    colors : array_like, shape (n, 3) or (n, 4)
        sRGB vertex colours (uint8, or floats in [0, 1]).

    Returns
    -------
    ndarray, shape (1, bins)
    """
    return lightness_histogram(lightness(colors), bins=bins, value_range=None)


def hist2(colors: ArrayLike, bins: int = BINS) -> np.ndarray:
    """Hist2: L* histogram with bins spanning the fixed range [0, 100]."""
    return lightness_histogram(lightness(colors), bins=bins, value_range=(0.0, 100.0))

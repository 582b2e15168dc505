"""The one validator of the ring parameters (radius, rings, samples, hole_tolerance).

Shared by :func:`edgelbp.edge_lbp`, :func:`edgelbp.ring_geometry`, :func:`edgelbp.describe` and
:class:`edgelbp.Descriptor`, so that each refuses the same values with the same message. No
kernels are imported here: the descriptor module must load without Numba compiling anything.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from .errors import ParameterError

__all__ = ["check_int", "check_radius", "check_hole_tolerance", "check_ring_parameters"]

# Values and transitions are stored as int16.
MAX_SAMPLES = 32767
# Rings past this are a typo (the paper uses 5): the arrays of 10**12 rings cannot be allocated.
MAX_RINGS = 32767


def check_int(name: str, value: Any, minimum: int, fix: str) -> int:
    """``value`` as an int >= minimum; bools, floats and None are refused (ParameterError)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}: {fix}")
    return int(value)


def _as_float(value: Any) -> float:
    # float("1") and float(True) work, but a string or a flag passed as a length is a mistake.
    if isinstance(value, bool | str | bytes):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def check_radius(radius: Any) -> float:
    """R_max as a positive finite float; ``True``, None and strings are refused."""
    r = _as_float(radius)
    if not math.isfinite(r) or r <= 0:
        # The command line and the plugin take shares of the diagonal; arrays take lengths.
        share = isinstance(radius, str) and radius.strip().endswith("%")
        hint = (
            f"; for {radius.strip()} of the bounding-box diagonal pass "
            f"{radius.strip()[:-1].strip()} / 100 * edgelbp.radius.bounding_box_diagonal(V)"
            if share
            else " (a few mean edge lengths is a good start)"
        )
        raise ParameterError(
            f"radius must be a positive finite length, got {radius!r}: pass the radius of the "
            f"largest ring in model units{hint}"
        )
    return r


def check_hole_tolerance(value: Any) -> float:
    """The hole tolerance as a float in [0, 1]; bools and None are refused."""
    t = _as_float(value)
    if not 0.0 <= t <= 1.0:
        raise ParameterError(
            f"hole_tolerance must be a fraction in [0, 1], got {value!r}: 0 rejects any second "
            "loop of a ring, 0.5 (the default) ignores loops shorter than half of the longest"
        )
    return t


def check_ring_parameters(radius, rings, samples, hole_tolerance) -> tuple[float, int, int, float]:
    """Validate the four ring parameters together.

    Returns
    -------
    radius : float
    rings : int
    samples : int
    hole_tolerance : float

    Raises
    ------
    ParameterError
        Naming the first bad parameter and a sensible value.
    """
    radius = check_radius(radius)
    rings = check_int("rings", rings, 1, "use at least one ring (the paper uses 5)")
    if rings > MAX_RINGS:
        raise ParameterError(f"rings must be at most {MAX_RINGS}, got {rings}: the paper uses 5")
    samples = check_int("samples", samples, 3, "use at least 3 samples per ring (paper: 15)")
    if samples > MAX_SAMPLES:
        raise ParameterError(
            f"samples must be at most {MAX_SAMPLES}, got {samples}: the paper uses 15"
        )
    return radius, rings, samples, check_hole_tolerance(hole_tolerance)

"""The ring radius as users give it: an absolute length or a percentage of the bounding box.

MeshLab states lengths either as absolute values (``pymeshlab.PureValue``) or as a percentage
of the bounding-box diagonal (``pymeshlab.PercentageValue``); the command line writes the same
two forms as ``0.05`` and ``2%``. :class:`Radius` keeps which form was given so that a
collection described with ``2%`` can record it and use it again on a new query mesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ParameterError

__all__ = ["Radius", "DEFAULT_RADIUS", "parse_radius", "bounding_box_diagonal"]

_FIX = (
    "pass the radius of the largest ring as a length in model units (e.g. 0.05) or as a "
    "percentage of the bounding-box diagonal (e.g. 2%)"
)


def _fix(name: str) -> str:
    """What to pass instead of a bad ``name``: the radius, or another length given in the same
    two forms (locate's window, view's --detail)."""
    if name == "radius":
        return _FIX
    return (
        f"pass the {name} as a length in model units or as a percentage of the bounding-box "
        "diagonal (e.g. 15%)"
    )


@dataclass(frozen=True)
class Radius:
    """A radius given as an absolute length or as a percentage of the bounding-box diagonal.

    Attributes
    ----------
    value : float
        The length (model units), or the percentage in (0, 100].
    relative : bool
        True when ``value`` is a percentage of the bounding-box diagonal.
    """

    value: float
    relative: bool = False

    def resolve(self, vertices: Any) -> float:
        """The absolute radius for a mesh with these vertices.

        Parameters
        ----------
        vertices : array_like, shape (n, 3)
            Every vertex counts for the bounding box, as in MeshLab.

        Returns
        -------
        float
            A positive finite length.
        """
        if not self.relative:
            return self.value
        diagonal = bounding_box_diagonal(vertices)
        if not math.isfinite(diagonal):
            raise ParameterError(
                f"a radius of {self} of the bounding-box diagonal is infinite: the mesh's "
                "coordinates are too large for double precision; rescale the mesh (e.g. to "
                "metres or millimetres)"
            )
        if not diagonal > 0:
            raise ParameterError(
                f"a radius of {self} of the bounding-box diagonal is 0 for a mesh whose "
                "vertices all coincide: give an absolute radius, or load a real surface"
            )
        return self.value / 100.0 * diagonal

    def __str__(self) -> str:
        return f"{self.value:g}%" if self.relative else f"{self.value:g}"


def bounding_box_diagonal(vertices: Any) -> float:
    """Length of the diagonal of the axis-aligned bounding box of ``vertices``."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ParameterError(f"vertices must be a non-empty (n, 3) array, got shape {v.shape}")
    with np.errstate(over="ignore"):  # an infinite diagonal is the caller's to name
        return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


#: The radius of the largest ring when none is given, everywhere (codes, describe, distance,
#: view, demo and the PyMeshLab filters): 4% of the bounding-box diagonal. On the pattern
#: datasets the experiments' held-out choice, 0.4 of the pattern period, is 3.9-7.1% of the
#: diagonal (median 4.7%); a share of the diagonal, unlike a count of mean edge lengths, is the
#: same on a mesh and on its resampled copies. docs/method.md ("The default radius") says more.
DEFAULT_RADIUS = Radius(4.0, relative=True)


def _shown(given: Any) -> str:
    """``given`` as the user wrote it: PyMeshLab's value types by their value, not their id."""
    kind = type(given).__name__
    if kind in ("PercentageValue", "PureValue") and callable(getattr(given, "value", None)):
        return f"{kind}({given.value():g})"
    return repr(given)


def _checked(value: float, relative: bool, given: Any, name: str = "radius") -> Radius:
    if not math.isfinite(value) or value <= 0:
        fix = _fix(name)
        raise ParameterError(f"{name} must be positive and finite, got {_shown(given)}: {fix}")
    if relative and value > 100:
        why = (
            "a ring larger than the whole bounding box leaves no vertex admissible"
            if name == "radius"
            else "the bounding-box diagonal is the largest length on the mesh"
        )
        raise ParameterError(
            f"a percentage {name} must lie in (0, 100], got {_shown(given)}: {why}; use a few "
            "percent"
        )
    return Radius(float(value), relative)


def parse_radius(radius: Any, name: str = "radius") -> Radius:
    """Read a radius in any of the forms users give it.

    Parameters
    ----------
    radius : str, float, Radius, pymeshlab.PureValue or pymeshlab.PercentageValue
        ``'2%'`` / ``PercentageValue(2)``: 2 percent of the bounding-box diagonal;
        ``'0.05'`` / ``0.05`` / ``PureValue(0.05)``: an absolute length.
    name : str, default 'radius'
        What the length is, for the messages (``'window'`` for locate's window).

    Returns
    -------
    Radius

    Raises
    ------
    ParameterError
        For anything else, a non-positive or non-finite value, or a percentage above 100.

    Examples
    --------
    >>> parse_radius("2%")
    Radius(value=2.0, relative=True)
    >>> parse_radius(0.5)
    Radius(value=0.5, relative=False)
    """
    fix = _fix(name)
    if isinstance(radius, Radius):
        return _checked(radius.value, radius.relative, radius, name)
    # PyMeshLab's length types, recognised by name so this module does not import pymeshlab.
    kind = type(radius).__name__
    if kind in ("PercentageValue", "PureValue") and callable(getattr(radius, "value", None)):
        return _checked(float(radius.value()), kind == "PercentageValue", radius, name)
    if isinstance(radius, bool):
        raise ParameterError(f"{name} must be a number, got {radius!r}: {fix}")
    if isinstance(radius, (int, float, np.integer, np.floating)):
        return _checked(float(radius), False, radius, name)
    if isinstance(radius, str):
        text = radius.strip()
        relative = text.endswith("%")
        number = text[:-1].strip() if relative else text
        try:
            value = float(number)
        except ValueError:
            raise ParameterError(f"cannot read the {name} {radius!r}: {fix}") from None
        return _checked(value, relative, radius, name)
    raise ParameterError(f"{name} must be a number or a string, got {type(radius).__name__}: {fix}")


def parse_radii(radius: Any) -> list[Radius]:
    """One radius or several: a list/tuple of radii, or a comma-separated string ('2%,4%').

    Each item is read by :func:`parse_radius`; :func:`radius_text` is how ``describe``
    records them.
    """
    if isinstance(radius, str) and "," in radius:
        radius = radius.split(",")
    return [parse_radius(r) for r in (radius if isinstance(radius, list | tuple) else [radius])]


def radius_text(radius: Any) -> str:
    """The radius (or radii) as ``describe`` records it: ``'2%'``, ``'0.05'``, ``'2%,4%'``."""
    return ",".join(str(r) for r in parse_radii(radius))

"""One describe-then-compare interface for edgeLBP and the paper's baselines.

Every method turns a coloured mesh into a feature array and compares feature arrays with a
distance, so that any experiment runs on any method::

    method = get_method("meshlbp")
    features = [method.describe(v, f, colors) for v, f, colors in models]
    d = method.distance_matrix(features)

========== ============================================ =========================== ==========
name       features                                     parameters (defaults)       distance
========== ============================================ =========================== ==========
edgelbp    edgeLBP matrix (rings, samples + 1)          radius (required), rings=5, Bhattach.
                                                        samples=15, signal, ...
meshlbp    meshLBP matrix (rings, samples + 1)          rings=7, samples=12         Bhattach.
hist1      L* histogram on [min L*, max L*], (1, 16)    bins=16                     Bhattach.
hist2      L* histogram on [0, 100], (1, 16)            bins=16                     Bhattach.
========== ============================================ =========================== ==========

All features are matrices whose rows are distributions, so :func:`edgelbp.distances.
distance_matrix` compares any of them (Bhattacharyya by default, as in the paper's tables).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, SignalError

__all__ = [
    "Method",
    "METHODS",
    "get_method",
    "default_metric",
    "feature_distance_matrix",
    "method_names",
]


def _lightness_of(colors) -> np.ndarray:
    from .signals import lightness

    if colors is None:
        raise SignalError(
            "this method needs vertex colours: pass colors (n, 3) sRGB, uint8 or floats in [0, 1]"
        )
    return lightness(colors)


def _describe_edgelbp(vertices, faces, colors, **params) -> np.ndarray:
    from .descriptor import describe

    if "radius" not in params:
        raise ParameterError(
            "edgeLBP needs radius=R_max in model units: pass params={'radius': ...} (the paper "
            "scales it to the size of the pattern)"
        )
    return describe(vertices, faces, colors, **params).matrix


def _describe_meshlbp(vertices, faces, colors, *, rings=7, samples=12, h=None) -> np.ndarray:
    from .baselines.meshlbp import describe_meshlbp

    values = _lightness_of(colors) if h is None else h
    return describe_meshlbp(vertices, faces, values, rings=rings, samples=samples)


def _describe_hist1(vertices, faces, colors, *, bins=16) -> np.ndarray:
    from .baselines.histograms import hist1

    if colors is None:
        _lightness_of(colors)
    return hist1(colors, bins=bins)


def _describe_hist2(vertices, faces, colors, *, bins=16) -> np.ndarray:
    from .baselines.histograms import hist2

    if colors is None:
        _lightness_of(colors)
    return hist2(colors, bins=bins)


@dataclass(frozen=True)
class Method:
    """A retrieval method: a describe function, its default parameters and its distance.

    Attributes
    ----------
    name : str
        Registry key ('edgelbp', 'meshlbp', 'hist1', 'hist2').
    label : str
        Display name used in tables and plots ('edgeLBP', ...).
    defaults : Mapping
        Parameters used when :meth:`describe` is not given them.
    metric : str
        Distance of :mod:`edgelbp.distances` used by :meth:`distance_matrix`.
    """

    name: str
    label: str
    function: Callable[..., np.ndarray] = field(repr=False)
    defaults: Mapping[str, Any] = field(default_factory=dict)
    metric: str = "bhattacharyya"

    def describe(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        colors: ArrayLike | None,
        params: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ) -> np.ndarray:
        """Feature array of one coloured mesh.

        Parameters
        ----------
        vertices : (n, 3), faces : (m, 3), colors : (n, 3|4) sRGB
        params : mapping, optional
            Method parameters (merged over ``defaults``; keyword arguments override both).

        Returns
        -------
        ndarray of float64, 2-D, rows summing to 1.
        """
        merged = {**self.defaults, **(params or {}), **kwargs}
        return np.asarray(self.function(vertices, faces, colors, **merged), dtype=np.float64)

    def distance_matrix(
        self,
        features: Iterable[ArrayLike] | np.ndarray,
        others: Iterable[ArrayLike] | np.ndarray | None = None,
        metric: str | None = None,
    ) -> np.ndarray:
        """Distances among ``features`` (or from ``features`` to ``others``)."""
        return feature_distance_matrix(features, metric=metric or self.metric, others=others)

    def distance(self, a: ArrayLike, b: ArrayLike, metric: str | None = None) -> float:
        """Distance between two feature arrays."""
        from .distances import distance

        return float(distance(np.asarray(a), np.asarray(b), metric=metric or self.metric))


METHODS: Mapping[str, Method] = MappingProxyType(
    {
        "edgelbp": Method(
            "edgelbp", "edgeLBP", _describe_edgelbp, MappingProxyType({"rings": 5, "samples": 15})
        ),
        "meshlbp": Method(
            "meshlbp", "meshLBP", _describe_meshlbp, MappingProxyType({"rings": 7, "samples": 12})
        ),
        "hist1": Method("hist1", "Hist1", _describe_hist1, MappingProxyType({"bins": 16})),
        "hist2": Method("hist2", "Hist2", _describe_hist2, MappingProxyType({"bins": 16})),
    }
)


def method_names() -> tuple[str, ...]:
    """Registered method names, in table order."""
    return tuple(METHODS)


def get_method(name: str) -> Method:
    """The registered method called ``name`` (case-insensitive).

    Raises
    ------
    ParameterError
        For an unknown name.
    """
    key = name.lower() if isinstance(name, str) else name
    if key not in METHODS:
        raise ParameterError(f"unknown method {name!r}: use one of {', '.join(METHODS)}")
    return METHODS[key]


def default_metric(name: str) -> str:
    """Distance of a method; Bhattacharyya for names that are not registered."""
    key = name.lower() if isinstance(name, str) else name
    return METHODS[key].metric if key in METHODS else "bhattacharyya"


def label_of(name: str) -> str:
    """Display label of a method name (the name itself when not registered)."""
    key = name.lower() if isinstance(name, str) else name
    return METHODS[key].label if key in METHODS else str(name)


def feature_distance_matrix(
    features: Iterable[ArrayLike] | np.ndarray,
    metric: str = "bhattacharyya",
    others: Iterable[ArrayLike] | np.ndarray | None = None,
) -> np.ndarray:
    """Pairwise distances of feature matrices (any method's), via :mod:`edgelbp.distances`.

    ``features`` may be a sequence of 2-D matrices, an ``(N, rows, bins)`` stack, or an
    ``(N, bins)`` array of one-row histograms.
    """
    from .distances import distance_matrix

    def stack(x):
        arr = np.asarray(x if isinstance(x, np.ndarray) else [np.asarray(a) for a in x], float)
        if arr.ndim == 2:
            arr = arr[:, None, :]
        return arr

    a = stack(features)
    return distance_matrix(a, metric=metric, others=None if others is None else stack(others))

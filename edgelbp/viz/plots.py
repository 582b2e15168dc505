"""The retrieval report's plots in one style (matplotlib, 'Agg' backend).

- :func:`plot_pr_curves`: precision-recall curves of several methods;
- :func:`plot_confusion`: the confusion matrix of nearest-neighbour classification;
- :func:`plot_tier_image`: the tier image (black: nearest neighbour, red: first tier, blue:
  second tier; models sorted by class), as SPEC.md describes it;
- :func:`plot_robustness`: distances between meshes and their simplifications, normalised,
  per resolution (the paper's robustness figure);
- :func:`plot_results`: the paper's results figure (PR curves above the confusion matrices and
  tier images of two methods).

Every function draws on ``ax`` when given and returns the figure; :func:`save_figure` writes
it as PNG atomically. A method keeps its colour in every plot (:data:`METHOD_COLORS`), and the
figure text uses :data:`STYLE`. The pyplot state machine is not used: figures are
``matplotlib.figure.Figure`` objects, so nothing depends on a display or leaks between calls.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError

__all__ = [
    "STYLE",
    "METHOD_COLORS",
    "TIER_COLORS",
    "method_color",
    "new_figure",
    "plot_pr_curves",
    "plot_confusion",
    "plot_tier_image",
    "plot_robustness",
    "plot_results",
    "figure_png",
    "save_figure",
]

#: matplotlib settings of every plot.
STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": False,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.6,
    "lines.markersize": 3.5,
    "savefig.dpi": 120,
    "figure.dpi": 100,
}

#: Colour of each method, the same in every plot (Okabe-Ito, readable by colour-blind eyes).
METHOD_COLORS = {
    "edgelbp": "#0072b2",
    "meshlbp": "#d55e00",
    "hist1": "#009e73",
    "hist2": "#cc79a7",
}
_OTHER_COLORS = ("#e69f00", "#56b4e9", "#f0e442", "#000000", "#999999")

#: Tier image colours: none, nearest neighbour, first tier, second tier.
TIER_COLORS = ("#ffffff", "#000000", "#d62728", "#1f4fd6")


def method_color(name: str, index: int = 0) -> str:
    """The colour of a method: its own for the registered ones, else one of a fixed cycle."""
    key = str(name).lower()
    for method, colour in METHOD_COLORS.items():
        if key == method or key.startswith(method):
            return colour
    return _OTHER_COLORS[index % len(_OTHER_COLORS)]


def _label(name: str) -> str:
    from ..methods import label_of

    return label_of(name)


def new_figure(width: float, height: float, **kwargs: Any) -> Any:
    """A matplotlib Figure of ``width`` x ``height`` inches in the report's style."""
    import matplotlib
    from matplotlib.figure import Figure

    with matplotlib.rc_context(STYLE):
        return Figure(figsize=(width, height), **kwargs)


def _axes(ax: Any, size: tuple[float, float]) -> tuple[Any, Any]:
    if ax is not None:
        return ax.figure, ax
    fig = new_figure(*size, layout="constrained")
    return fig, fig.add_subplot()


def _styled(function):  # noqa: ANN001, ANN202  # a decorator keeping the signature
    import functools

    @functools.wraps(function)
    def wrapper(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        import matplotlib

        with matplotlib.rc_context(STYLE):
            return function(*args, **kwargs)

    return wrapper


def _curve(result: Any) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(result, "recall") and hasattr(result, "precision"):
        return np.asarray(result.recall, float), np.asarray(result.precision, float)
    try:
        recall, precision = result
    except (TypeError, ValueError):
        raise ParameterError(
            "a precision-recall curve is a RetrievalMetrics or a (recall, precision) pair"
        ) from None
    return np.asarray(recall, float), np.asarray(precision, float)


@_styled
def plot_pr_curves(results: Mapping[str, Any], ax: Any = None, title: str | None = None) -> Any:
    """Precision-recall curves of several methods on one axes.

    Parameters
    ----------
    results : mapping of method name to RetrievalMetrics or (recall, precision)
    ax : matplotlib Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _axes(ax, (4.6, 3.6))
    for i, (name, res) in enumerate(results.items()):
        recall, precision = _curve(res)
        ax.plot(recall, precision, marker="o", color=method_color(name, i), label=_label(name))
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.grid(True)
    if results:
        ax.legend(loc="lower left")
    if title:
        ax.set_title(title)
    return fig


def _class_ticks(ax: Any, classes: Sequence[str]) -> None:
    k = len(classes)
    short = [c if len(c) <= 10 else c[:9] + "." for c in classes]
    ax.set_xticks(range(k), short, rotation=90, fontsize=7)
    ax.set_yticks(range(k), short, fontsize=7)


@_styled
def plot_confusion(
    confusion: Any,
    classes: Sequence[str] | None = None,
    ax: Any = None,
    title: str | None = None,
) -> Any:
    """Confusion matrix of nearest-neighbour classification (rows: true class).

    Parameters
    ----------
    confusion : RetrievalMetrics or (k, k) array of counts
    classes : sequence of str, optional
        Class names (taken from the RetrievalMetrics when given one).
    ax, title
        As in :func:`plot_pr_curves`.
    """
    if hasattr(confusion, "confusion"):
        classes = confusion.classes if classes is None else classes
        confusion = confusion.confusion
    cm = np.asarray(confusion)
    if cm.ndim != 2 or cm.shape[0] != cm.shape[1]:
        raise ParameterError(f"a confusion matrix is square (k, k), got shape {cm.shape}")
    k = cm.shape[0]
    classes = [str(i) for i in range(k)] if classes is None else [str(c) for c in classes]
    if len(classes) != k:
        raise ParameterError(f"{len(classes)} class names for a {k}x{k} confusion matrix")
    fig, ax = _axes(ax, (4.2, 3.8))
    top = max(1, int(cm.sum(axis=1).max()))
    ax.imshow(cm, cmap="Blues", vmin=0, vmax=top, interpolation="nearest")
    for i, j in zip(*np.nonzero(cm), strict=True):
        colour = "white" if cm[i, j] > 0.5 * top else "black"
        ax.text(j, i, str(cm[i, j]), ha="center", va="center", fontsize=7, color=colour)
    _class_ticks(ax, classes)
    ax.set_xlabel("nearest neighbour's class")
    ax.set_ylabel("class")
    ax.spines[:].set_visible(True)
    if title:
        ax.set_title(title)
    return fig


@_styled
def plot_tier_image(
    tiers: ArrayLike,
    labels: ArrayLike | None = None,
    ax: Any = None,
    title: str | None = None,
) -> Any:
    """Tier image: black nearest neighbour, red first tier, blue second tier, white the rest.

    Parameters
    ----------
    tiers : (N, N) array
        Either a tier image (``edgelbp.retrieval.tier_image``: values 0..3, rows and columns
        sorted by class) or, when ``labels`` is given, the distance matrix it is computed from.
    labels : (N,), optional
        Classes of the models: then ``tiers`` is a distance matrix, and class boundaries are
        drawn as thin grey lines.
    ax, title
        As in :func:`plot_pr_curves`.
    """
    from matplotlib.colors import ListedColormap

    from ..retrieval import tier_image

    t = np.asarray(tiers)
    boundaries: np.ndarray = np.zeros(0)
    if labels is not None:
        t = tier_image(t, labels)
        lab = np.array([str(x) for x in np.asarray(labels).tolist()])
        ordered = lab[np.argsort(lab, kind="stable")]
        boundaries = np.flatnonzero(ordered[1:] != ordered[:-1]) + 0.5
    if t.ndim != 2 or t.shape[0] != t.shape[1]:
        raise ParameterError(f"a tier image is square (N, N), got shape {t.shape}")
    if t.size and (t.min() < 0 or t.max() > 3):
        raise ParameterError(
            "tier values must be 0..3 (none, NN, first tier, second tier): pass "
            "edgelbp.retrieval.tier_image(...) or the distances with labels=..."
        )
    fig, ax = _axes(ax, (3.8, 3.8))
    ax.imshow(t, cmap=ListedColormap(TIER_COLORS), vmin=0, vmax=3, interpolation="nearest")
    for e in boundaries:
        ax.axhline(e, color="0.6", lw=0.5)
        ax.axvline(e, color="0.6", lw=0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.spines[:].set_visible(True)
    ax.set_xlabel("retrieved model (sorted by class)")
    ax.set_ylabel("query")
    if title:
        ax.set_title(title)
    return fig


@_styled
def plot_robustness(
    levels: Sequence[str],
    distances: Mapping[str, ArrayLike],
    ax: Any = None,
    title: str | None = None,
    band: tuple[float, float] = (10.0, 90.0),
) -> Any:
    """Normalised distances of simplified meshes to their originals, per resolution.

    Parameters
    ----------
    levels : sequence of str
        The resolutions, e.g. ``['40K', '32K', '24K', '16K', '8K']``.
    distances : mapping of method name to (n_models, n_levels) array
        Each model's distance to each of its simplifications, already normalised (e.g. by the
        range of the distances among the originals); NaN where missing.
    ax, title
        As in :func:`plot_pr_curves`.
    band : (low, high) percentiles
        Shaded band around the mean line.
    """
    fig, ax = _axes(ax, (4.6, 3.4))
    x = np.arange(len(levels))
    for i, (name, d) in enumerate(distances.items()):
        a = np.asarray(d, dtype=np.float64)
        if a.ndim == 1:
            a = a[None]
        if a.shape[1] != len(levels):
            raise ParameterError(
                f"{name}: {a.shape[1]} distances per model for {len(levels)} levels"
            )
        colour = method_color(name, i)
        with np.errstate(all="ignore"):
            mean = np.nanmean(a, axis=0)
        ax.plot(x, mean, marker="o", color=colour, label=_label(name))
        if a.shape[0] > 1:
            lo, hi = np.nanpercentile(a, band, axis=0)
            ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
    ax.set_xticks(x, list(levels))
    ax.set_xlabel("vertices of the simplified mesh")
    ax.set_ylabel("normalised distance to the original")
    ax.set_ylim(bottom=0)
    ax.grid(True)
    if distances:
        ax.legend()
    if title:
        ax.set_title(title)
    return fig


@_styled
def plot_results(
    results: Mapping[str, Any],
    distances: Mapping[str, ArrayLike],
    labels: ArrayLike,
    title: str = "Retrieval",
    shown: Sequence[str] | None = None,
) -> Any:
    """The paper's results figure: PR curves above two methods' confusion and tier images.

    Parameters
    ----------
    results : mapping of method name to RetrievalMetrics
    distances : mapping of method name to (N, N) distances (for the tier images)
    labels : (N,) classes
    title : str
    shown : sequence of method names, optional
        The methods with a confusion matrix and tier image (default edgeLBP and meshLBP, or
        the first two).
    """
    if shown is None:
        shown = [m for m in ("edgelbp", "meshlbp") if m in results] or list(results)[:2]
    shown = list(shown)
    fig = new_figure(4.4 * max(2, len(shown)), 7.6, layout="constrained")
    grid = fig.add_gridspec(2, 2 * len(shown), height_ratios=[0.8, 1.0])
    plot_pr_curves(results, ax=fig.add_subplot(grid[0, :]), title=title)
    for i, name in enumerate(shown):
        plot_confusion(
            results[name], ax=fig.add_subplot(grid[1, 2 * i]), title=f"{_label(name)}: confusion"
        )
        plot_tier_image(
            distances[name],
            labels,
            ax=fig.add_subplot(grid[1, 2 * i + 1]),
            title=f"{_label(name)}: tier image",
        )
    return fig


def figure_png(fig: Any, dpi: int | None = None) -> bytes:
    """A figure encoded as PNG (tight bounding box)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi or STYLE["savefig.dpi"], bbox_inches="tight")
    return buffer.getvalue()


def save_figure(
    fig: Any, path: str | os.PathLike[str], *, force: bool = True, dpi: int | None = None
) -> Path:
    """Write a figure as PNG atomically (replacing an existing file unless ``force=False``).

    Figures made with pyplot are closed afterwards.
    """
    from .._files import atomic_write_bytes
    from ..io import check_output_path

    out = check_output_path(path, force=force, suffix=".png")
    try:
        return atomic_write_bytes(out, figure_png(fig, dpi))
    finally:
        import sys

        if "matplotlib.pyplot" in sys.modules:
            import matplotlib.pyplot as plt

            if plt.fignum_exists(getattr(fig, "number", -1)):
                plt.close(fig)

"""Retrieval reports: metrics tables (Markdown, JSON) and figures (PNG, matplotlib 'Agg').

:func:`write_report` writes, into one folder, what the paper's CPP results figure shows:

- ``metrics.md`` and ``metrics.json``: NN, FT, ST, E, mAP, nDCG for every method (the JSON also
  holds the precision-recall curves and confusion matrices);
- ``pr_curves.png``: the precision-recall curves of all methods;
- ``confusion_<method>.png`` and ``tiers_<method>.png``: the nearest-neighbour confusion matrix
  and the tier image (black NN, red first tier, blue second tier) of each method;
- ``results.png``: all of the above in one figure.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ._files import atomic_write_text
from .io import package_version
from .retrieval import MEASURES, RetrievalMetrics

__all__ = [
    "MEASURES",
    "PAPER_CPP",
    "PAPER_CPP_40K",
    "metrics_table",
    "write_report",
    "plot_pr_curves",
    "plot_confusion",
    "plot_tier_image",
    "save_figure",
]

#: The paper's CPP figures (200 models, Bhattacharyya distance), docs/method.md.
PAPER_CPP = {
    "edgeLBP (paper)": {
        "NN": 0.985,
        "FT": 0.801,
        "ST": 0.97,
        "E": 0.66,
        "mAP": 0.859,
        "nDCG": 0.94,
    },
    "meshLBP (paper)": {
        "NN": 0.94,
        "FT": 0.615,
        "ST": 0.805,
        "E": 0.54,
        "mAP": 0.691,
        "nDCG": 0.87,
    },
    "Hist1 (paper)": {"NN": 0.3, "FT": 0.301, "ST": 0.415, "E": 0.27, "mAP": 0.354, "nDCG": 0.58},
    "Hist2 (paper)": {"NN": 0.61, "FT": 0.522, "ST": 0.774, "E": 0.51, "mAP": 0.57, "nDCG": 0.76},
}
#: The paper's figures on the CPP set resampled to 40K vertices.
PAPER_CPP_40K = {
    "edgeLBP (paper, 40K)": {
        "NN": 0.95,
        "FT": 0.688,
        "ST": 0.857,
        "E": 0.59,
        "mAP": 0.761,
        "nDCG": 0.9,
    },
    "meshLBP (paper, 40K)": {
        "NN": 0.77,
        "FT": 0.517,
        "ST": 0.703,
        "E": 0.47,
        "mAP": 0.58,
        "nDCG": 0.79,
    },
}

#: Tier image colours, indexed by the categories of ``retrieval.tier_image``: none, NN, first
#: tier, second tier.
TIER_COLOURS = ("#ffffff", "#000000", "#d62728", "#1f4fd6")


def _label(name: str) -> str:
    from .methods import label_of

    return label_of(name)


def metrics_table(
    results: Mapping[str, RetrievalMetrics | Mapping[str, float]],
    reference: Mapping[str, Mapping[str, float]] | None = None,
    digits: int = 3,
) -> str:
    """Markdown table of the six measures, one row per method.

    Parameters
    ----------
    results : mapping of method name to RetrievalMetrics (or to a dict of the six measures)
    reference : mapping of row label to measures, optional
        Extra rows (for example the paper's figures), labelled as given.
    """
    lines = ["| method | " + " | ".join(MEASURES) + " |", "|---" * (len(MEASURES) + 1) + "|"]

    def row(label, values):
        cells = [f"{values[m]:.{digits}f}" if m in values else "" for m in MEASURES]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")

    for name, res in results.items():
        row(_label(name), res.summary() if isinstance(res, RetrievalMetrics) else res)
    for label, values in (reference or {}).items():
        row(label, values)
    return "\n".join(lines) + "\n"


def save_figure(fig, path: str | os.PathLike[str]) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    from .viz import plots

    return plots.save_figure(fig, path)


# The report's plots are the pictures' plots (edgelbp.viz.plots), so that every figure of the
# project has one style; these wrappers keep the report's argument forms.
def plot_pr_curves(results: Mapping[str, RetrievalMetrics], ax=None, title: str | None = None):
    """Precision-recall curves of several methods on one axes; returns the figure."""
    from .viz import plots

    return plots.plot_pr_curves(results, ax=ax, title=title)


def plot_confusion(res: RetrievalMetrics, ax=None, title: str | None = None):
    """Confusion matrix of nearest-neighbour classification (rows: true class)."""
    from .viz import plots

    return plots.plot_confusion(res.confusion, res.classes, ax=ax, title=title)


def plot_tier_image(distances, labels, ax=None, title: str | None = None):
    """Tier image: black NN, red first tier, blue second tier; models sorted by class."""
    from .viz import plots

    return plots.plot_tier_image(distances, labels, ax=ax, title=title)


def write_report(
    out_dir: str | os.PathLike[str],
    results: Mapping[str, RetrievalMetrics],
    distances: Mapping[str, np.ndarray],
    labels: Sequence | np.ndarray,
    names: Sequence[str] | None = None,
    reference: Mapping[str, Mapping[str, float]] | None = None,
    title: str = "Retrieval",
    extra: Mapping[str, object] | None = None,
) -> dict[str, Path]:
    """Write the metrics tables and figures of several methods into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if it does not exist.
    results : mapping of method name to RetrievalMetrics
    distances : mapping of method name to its (N, N) distance matrix (for the tier images)
    labels : (N,) class of each model
    names : (N,) model names, optional (stored in the JSON)
    reference : extra table rows (e.g. the paper's figures), optional
    title : str
        Heading of the Markdown file and of the combined figure.
    extra : mapping, optional
        More JSON-able fields for ``metrics.json`` (parameters, timings).

    Returns
    -------
    dict of str to Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    md = f"# {title}\n\n" + metrics_table(results)
    if reference:
        md += "\nFor comparison:\n\n" + metrics_table({}, reference=reference)
    written["metrics.md"] = atomic_write_text(out / "metrics.md", md)
    payload = {
        "title": title,
        "methods": {k: {"label": _label(k), **v.to_dict()} for k, v in results.items()},
        "names": list(names) if names is not None else None,
        "labels": [str(x) for x in np.asarray(labels).tolist()],
        "edgelbp_version": package_version(),
    }
    if reference:
        payload["reference"] = {k: dict(v) for k, v in reference.items()}
    if extra:
        payload.update(extra)
    written["metrics.json"] = atomic_write_text(
        out / "metrics.json", json.dumps(payload, indent=2) + "\n"
    )
    written["pr_curves.png"] = save_figure(
        plot_pr_curves(results, title=title), out / "pr_curves.png"
    )
    for name, res in results.items():
        p = out / f"confusion_{name}.png"
        written[p.name] = save_figure(plot_confusion(res, title=_label(name)), p)
        p = out / f"tiers_{name}.png"
        written[p.name] = save_figure(
            plot_tier_image(distances[name], labels, title=_label(name)), p
        )

    # The paper's figure: PR curves of every method above the confusion matrices and tier
    # images of edgeLBP and meshLBP (or of the first two methods).
    from .viz import plots

    fig = plots.plot_results(results, distances, labels, title=title)
    written["results.png"] = save_figure(fig, out / "results.png")
    return written

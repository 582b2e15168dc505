"""Evaluating a described collection: retrieval measures, a report, and ``edgelbp evaluate``.

The layer above :mod:`edgelbp.retrieval` (the measures, from a distance matrix) that joins it to
:mod:`edgelbp.methods` (each method's distance), :mod:`edgelbp.report` (tables and pictures) and
:mod:`edgelbp.archive` (the collection's provenance). :mod:`edgelbp.retrieval` imports none of
them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import methods as _methods
from . import report as _report
from .errors import ParameterError
from .retrieval import MEASURES, RetrievalMetrics, evaluate, load_collection, read_labels

__all__ = ["evaluate_collection", "cli_command"]


def evaluate_collection(
    descriptor_npz_path: str | os.PathLike[str],
    labels_csv_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    metric: str | None = None,
    *,
    title: str = "Retrieval",
    reference: dict[str, dict[str, float]] | None = None,
    extra: dict | None = None,
) -> dict[str, RetrievalMetrics]:
    """Evaluate every method of a descriptor collection and write the report.

    This is what ``edgelbp evaluate descriptors.npz --labels labels.csv -o report/`` runs.

    Parameters
    ----------
    descriptor_npz_path : path
        See :func:`load_collection`.
    labels_csv_path : path
        ``name,class`` CSV; every name of the collection must be listed.
    out_dir : path
        Created if needed; receives ``metrics.md``, ``metrics.json``, ``pr_curves.png`` and per
        method ``confusion_<method>.png`` and ``tiers_<method>.png`` (see :mod:`edgelbp.report`).
    metric : str, optional
        Distance for every method ('bhattacharyya', 'euclidean', 'emd'); default: each method's
        own (Bhattacharyya for the four methods of :mod:`edgelbp.methods`).
    title, reference, extra
        Passed to :func:`edgelbp.report.write_report` (heading, extra table rows such as the
        paper's figures, more JSON fields).

    Returns
    -------
    dict of str to RetrievalMetrics
        Keyed by method, in file order.
    """
    names, features = load_collection(descriptor_npz_path)
    labels = read_labels(labels_csv_path)
    missing = [n for n in names if n not in labels]
    if missing:
        raise ParameterError(
            f"{len(missing)} models have no class in {labels_csv_path} (first: {missing[0]!r}): "
            "add a 'name,class' line for each"
        )
    y = np.array([labels[n] for n in names])
    results: dict[str, RetrievalMetrics] = {}
    matrices: dict[str, np.ndarray] = {}
    for method, feats in features.items():
        chosen = metric or _methods.default_metric(method)
        matrices[method] = _methods.feature_distance_matrix(feats, metric=chosen)
        results[method] = evaluate(matrices[method], y)
    _report.write_report(
        out_dir, results, matrices, y, names=names, reference=reference, title=title, extra=extra
    )
    return results


def _cli_arguments(parser) -> None:
    parser.add_argument(
        "descriptors",
        help="descriptor collection (.npz): from `edgelbp describe`, or names + one (N, ...) "
        "array per method",
    )
    parser.add_argument("--labels", required=True, help="CSV of name,class lines")
    parser.add_argument("-o", "--output", required=True, help="folder for the report")
    parser.add_argument(
        "--metric",
        default=None,
        choices=("bhattacharyya", "euclidean", "emd"),
        help="distance for every method (default: each method's own, Bhattacharyya)",
    )
    parser.add_argument("--force", "-f", action="store_true", help="replace an existing report")


def _report_provenance(args) -> dict:
    """What ``metrics.json`` records of the run: the metric, the collection's parameters (for
    an ``edgelbp describe`` archive) and the input files with their SHA-256."""
    from .archive import load_descriptor_collection
    from .errors import EdgeLBPError
    from .io import file_sha256

    try:
        parameters = load_descriptor_collection(args.descriptors).parameters
    except EdgeLBPError:  # an experiment's multi-method archive, without edgelbp metadata
        parameters = None
    files = {"descriptors": args.descriptors, "labels": args.labels}
    inputs: dict[str, str | None] = {}
    for key, path in files.items():
        # A missing file is reported by evaluate_collection, before anything is written.
        inputs[key] = str(path)
        inputs[f"{key}_sha256"] = file_sha256(path) if Path(path).is_file() else None
    return {
        "metric": args.metric or "each method's own (bhattacharyya)",
        "parameters": parameters,
        "input": inputs,
    }


def _cli_run(args) -> int:
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"the output {out} is a file: give a folder for the report")
    existing = [f for f in ("metrics.md", "metrics.json") if (out / f).exists()]
    if existing and not args.force:
        raise ParameterError(
            f"{out} holds a report already ({', '.join(existing)}): pass --force to "
            "replace it, or choose another folder"
        )
    results = evaluate_collection(
        args.descriptors, args.labels, args.output, args.metric, extra=_report_provenance(args)
    )
    width = max(len(k) for k in results)
    print(f"{'method':<{width}}  " + "  ".join(f"{m:>6}" for m in MEASURES))
    for name, res in results.items():
        values = res.summary()
        print(f"{name:<{width}}  " + "  ".join(f"{values[m]:6.3f}" for m in MEASURES))
    print(f"report written to {args.output}")
    return 0


def cli_command():
    """The ``edgelbp evaluate`` subcommand (see :mod:`edgelbp.cli`)."""
    from .cli import Command

    return Command(
        "evaluate",
        "retrieval measures (NN, FT, ST, E, nDCG, mAP) of a collection, with PR curves, "
        "confusion matrices and tier images",
        "edgelbp evaluate descriptors.npz --labels labels.csv -o report/",
        _cli_arguments,
        _cli_run,
    )

#!/usr/bin/env python3
"""Describe every model of a pattern dataset with every method, then evaluate retrieval.

Reads a folder written by ``scripts/make_pattern_dataset.py`` (``models/*.ply``,
``labels.csv``, ``meta.json``), computes the edgeLBP, meshLBP, Hist1 and Hist2 features of
every model (:mod:`edgelbp.methods`), and writes into the output folder:

- ``descriptors.npz``: ``names`` and one ``(N, ...)`` array per method (what
  ``edgelbp evaluate`` reads), with ``descriptors.json`` (parameters and timings);
- the report of :func:`edgelbp.evaluation.evaluate_collection`: ``metrics.md`` (with the
  paper's figures beside), ``metrics.json``, ``pr_curves.png``, ``confusion_<method>.png``,
  ``tiers_<method>.png`` and ``results.png`` (the paper's CPP results figure).

edgeLBP's R_max defaults to 0.4 of the dataset's pattern period (``meta.json``): the paper scales
R_max to the size of the pattern and picked it by eye on a few models; ``select_radius.py`` picked
0.4 from 0.3, 0.4, 0.5 and 0.6 periods on half the shapes of the 20K-vertex dataset
(``docs/results``). Its other parameters are the paper's defaults (P = 15, N_r = 5, L*);
meshLBP uses the toolbox's (P = 12, N_r = 7).

Usage::

    python scripts/run_cpp_experiment.py data/cpp-small -o report/cpp-small
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from edgelbp._files import atomic_save_npz, atomic_write_text  # noqa: E402
from edgelbp.evaluation import evaluate_collection  # noqa: E402
from edgelbp.io import load_mesh  # noqa: E402
from edgelbp.methods import get_method, method_names  # noqa: E402
from edgelbp.report import PAPER_CPP  # noqa: E402
from edgelbp.retrieval import read_labels  # noqa: E402


def read_dataset(folder: Path) -> tuple[list[str], dict[str, str], dict]:
    """Model names (labels.csv order), their classes and the dataset's meta.json (or {})."""
    try:
        labels = read_labels(folder / "labels.csv")
    except ValueError as err:  # the library's message says what to pass
        raise SystemExit(str(err)) from None
    meta_path = folder / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    missing = [n for n in labels if not (folder / "models" / f"{n}.ply").is_file()]
    if missing:
        raise SystemExit(f"{len(missing)} models of labels.csv are missing (first: {missing[0]})")
    return list(labels), labels, meta


def default_radius(meta: dict) -> float:
    """edgeLBP's R_max for a dataset: 0.4 of its pattern period (0.1 when meta.json has none)."""
    return float(meta.get("period", 0.1)) / 2.5  # 0.4 period; / 2.5 keeps 0.1 -> 0.04 exact


def method_parameters(args: argparse.Namespace, meta: dict) -> dict[str, dict]:
    radius = args.radius if args.radius is not None else default_radius(meta)
    return {
        "edgelbp": {"radius": radius, "rings": args.rings, "samples": args.samples},
        "meshlbp": {"rings": args.meshlbp_rings, "samples": args.meshlbp_samples},
        "hist1": {"bins": 16},
        "hist2": {"bins": 16},
    }


def describe_all(
    folder: Path,
    names: list[str],
    methods: list[str],
    params: dict[str, dict],
    progress: bool = True,
) -> tuple[dict[str, np.ndarray], dict[str, float], list[int]]:
    """Features of every model for every method; also seconds per method and vertex counts."""
    from tqdm import tqdm

    features: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    seconds = dict.fromkeys(methods, 0.0)
    counts = []
    for name in tqdm(names, desc="describe", disable=not progress):
        mesh = load_mesh(folder / "models" / f"{name}.ply", name=name)
        counts.append(mesh.n_vertices)
        for m in methods:
            t0 = time.perf_counter()
            features[m].append(
                get_method(m).describe(mesh.vertices, mesh.faces, mesh.colors, params[m])
            )
            seconds[m] += time.perf_counter() - t0
    return {m: np.stack(v) for m, v in features.items()}, seconds, counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=Path, help="dataset folder (make_pattern_dataset.py)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="report folder")
    parser.add_argument("--methods", nargs="+", default=list(method_names()))
    parser.add_argument(
        "--radius", type=float, default=None, help="edgeLBP R_max (default: 0.4 period)"
    )
    parser.add_argument("--rings", type=int, default=5, help="edgeLBP N_r")
    parser.add_argument("--samples", type=int, default=15, help="edgeLBP P")
    parser.add_argument("--meshlbp-rings", type=int, default=7)
    parser.add_argument("--meshlbp-samples", type=int, default=12)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    names, labels, meta = read_dataset(args.data)
    params = method_parameters(args, meta)
    methods = [get_method(m).name for m in args.methods]
    started = time.perf_counter()
    features, seconds, counts = describe_all(
        args.data, names, methods, params, progress=not args.quiet
    )
    args.output.mkdir(parents=True, exist_ok=True)
    npz = args.output / "descriptors.npz"
    atomic_save_npz(npz, {"names": np.array(names), **features})
    info = {
        "data": str(args.data),
        "n_models": len(names),
        "vertices": {"min": min(counts), "max": max(counts), "mean": float(np.mean(counts))},
        "parameters": {m: params[m] for m in methods},
        "describe_seconds": {m: round(s, 2) for m, s in seconds.items()},
        "dataset": {k: v for k, v in meta.items() if k != "models"},
    }
    atomic_write_text(args.output / "descriptors.json", json.dumps(info, indent=2) + "\n")
    results = evaluate_collection(
        npz,
        args.data / "labels.csv",
        args.output,
        title=f"Pattern retrieval: {args.data.name} ({len(names)} models)",
        reference=PAPER_CPP,
        extra={"run": info},
    )
    total = time.perf_counter() - started
    if not args.quiet:
        print((args.output / "metrics.md").read_text())
        per = ", ".join(f"{m} {s:.0f} s" for m, s in seconds.items())
        print(f"described {len(names)} models in {total:.0f} s ({per}); report in {args.output}")
    return 0 if results else 1


if __name__ == "__main__":
    raise SystemExit(main())

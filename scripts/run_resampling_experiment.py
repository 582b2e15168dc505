#!/usr/bin/env python3
"""Robustness to resampling: edgeLBP against meshLBP on decimated copies of a pattern dataset.

Every model of a dataset written by ``scripts/make_pattern_dataset.py`` is simplified with
PyMeshLab's quadric edge collapse (vertex colours are kept: surviving vertices keep theirs) to
each of five resolutions. The paper's resolutions are 40K, 32K, 24K, 16K and 8K vertices of
~100K-vertex models; by default the same fractions of each model's own vertex count are used
(0.40, 0.32, 0.24, 0.16, 0.08), which are those counts on the full-size dataset; ``--levels``
gives absolute counts instead. Two outputs, as in the paper:

1. ``table/``: retrieval on the dataset resampled to the first level (40K), for edgeLBP (its
   defaults, P = 15, N_r = 5) and meshLBP (its defaults, P = 12, N_r = 7), with the same
   measures on the original models and the paper's figures beside (``metrics.md``), plus the
   PR curves, confusion matrices and tier images.
2. ``robustness.png`` / ``robustness.json`` / ``robustness.md``: for the two settings Run1
   (P = 12, N_r = 7) and Run2 (P = 15, N_r = 5), run with both methods, the distance between
   each original and each of its simplifications, normalised by the range (largest distance) of
   the distances among the original models for that method and setting, so that the two
   methods' scales compare; plotted per level as the mean over models with the 10-90% band.

Cost. The table needs every model at the first level only; the curves need the four
(method, setting) pairs at every level, so ``--subset K`` restricts them to K models spread
evenly over the dataset (the paper used 3 patches), and ``--originals`` reuses the original
models' features from ``run_cpp_experiment.py``. On the full-size dataset use both (see
``--help``): most of the time goes into edgeLBP on the 100K-vertex originals. The originals are
read once the models are described, so with ``--wait`` this script can run beside the
``run_cpp_experiment.py`` that writes them.

edgeLBP's R_max is the same in both settings (default: 0.4 of the pattern period, as in
``run_cpp_experiment.py``); the paper also kept R_max fixed across its two runs.

Usage::

    python scripts/run_resampling_experiment.py data/cpp-small -o report/resampling-small
    python scripts/run_resampling_experiment.py data/cpp-full -o report/resampling-full \
        --originals report/cpp-full/descriptors.npz --wait --subset 10
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from run_cpp_experiment import default_radius, read_dataset  # noqa: E402

from edgelbp._files import atomic_write_bytes, atomic_write_text  # noqa: E402
from edgelbp.errors import NoAdmissibleVertexError  # noqa: E402
from edgelbp.io import colored_ply_bytes, load_mesh, simplify_mesh  # noqa: E402
from edgelbp.methods import feature_distance_matrix, get_method  # noqa: E402
from edgelbp.report import PAPER_CPP_40K, save_figure, write_report  # noqa: E402
from edgelbp.retrieval import evaluate  # noqa: E402

FRACTIONS = (0.40, 0.32, 0.24, 0.16, 0.08)
SETTINGS = {"run1": {"samples": 12, "rings": 7}, "run2": {"samples": 15, "rings": 5}}
# The table compares each method at its own defaults: edgeLBP Run2, meshLBP Run1.
TABLE = {"edgelbp": "run2", "meshlbp": "run1"}


def _level_label(count: float) -> str:
    return f"{count / 1000:.0f}K" if count >= 10_000 else f"{count / 1000:.1f}K"


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=Path, help="dataset folder (make_pattern_dataset.py)")
    parser.add_argument("-o", "--output", type=Path, required=True)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--fractions", nargs="+", type=float, default=list(FRACTIONS))
    group.add_argument("--levels", nargs="+", type=int, default=None, help="vertex counts")
    parser.add_argument(
        "--radius", type=float, default=None, help="edgeLBP R_max (default: 0.4 period)"
    )
    parser.add_argument(
        "--subset",
        type=int,
        default=0,
        help="models used for the robustness curves (0: all; the paper used 3): an evenly "
        "spread, fixed choice; every model is still resampled for the table",
    )
    parser.add_argument(
        "--originals",
        type=Path,
        default=None,
        help="descriptors.npz of run_cpp_experiment.py on the same data, to reuse its "
        "edgeLBP and meshLBP features of the originals in the table",
    )
    parser.add_argument(
        "--wait",
        action="store_true",
        help="wait for --originals to appear (read after the models are described, so that a "
        "run_cpp_experiment.py still in progress can write it)",
    )
    parser.add_argument("--save-meshes", action="store_true", help="keep the decimated PLYs")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    names, labels, meta = read_dataset(args.data)
    n = len(names)
    y = np.array([labels[k] for k in names])
    radius = args.radius if args.radius is not None else default_radius(meta)
    n_levels = len(args.levels) if args.levels else len(args.fractions)
    args.output.mkdir(parents=True, exist_ok=True)
    if 0 < args.subset < n:
        subset = set(np.linspace(0, n - 1, args.subset).round().astype(int).tolist())
    else:
        subset = set(range(n))
    if args.originals is None and args.wait:
        parser.error("--wait needs --originals")
    if args.originals is not None and not args.wait and not args.originals.is_file():
        parser.error(f"--originals {args.originals} is not a file (or pass --wait)")

    # features[(method, setting)][level][model]; level 0 is the original. The table needs
    # (edgeLBP Run2, meshLBP Run1) at levels 0 and 1 for every model; the robustness curves
    # need both settings at every level for the subset.
    keys = [(m, s) for m in ("edgelbp", "meshlbp") for s in SETTINGS]
    features = {k: [[None] * n for _ in range(n_levels + 1)] for k in keys}
    counts = np.zeros((n, n_levels + 1), dtype=np.int64)
    seconds = {f"{m}/{s}": 0.0 for m, s in keys}
    seconds["decimation"] = 0.0
    started = time.perf_counter()
    for i, name in enumerate(tqdm(names, desc="models", disable=args.quiet)):
        mesh = load_mesh(args.data / "models" / f"{name}.ply", name=name)
        versions = [(mesh.vertices, mesh.faces, mesh.colors)]
        for j in range(n_levels if i in subset else 1):
            target = (
                args.levels[j] if args.levels else int(round(args.fractions[j] * mesh.n_vertices))
            )
            t0 = time.perf_counter()
            versions.append(simplify_mesh(mesh.vertices, mesh.faces, mesh.colors, target))
            seconds["decimation"] += time.perf_counter() - t0
            if args.save_meshes:
                folder = args.output / "meshes" / f"level{j + 1}"
                folder.mkdir(parents=True, exist_ok=True)
                v, f, c = versions[-1]
                rgb = np.round(np.clip(c[:, :3], 0, 1) * 255).astype(np.uint8)
                atomic_write_bytes(folder / f"{name}.ply", colored_ply_bytes(v, f, rgb))
        for lev, (v, f, c) in enumerate(versions):
            counts[i, lev] = len(v)
            for m, s in keys:
                if i not in subset and TABLE[m] != s:
                    continue
                if lev == 0 and args.originals is not None and TABLE[m] == s:
                    continue  # filled from --originals below
                params = dict(SETTINGS[s], **({"radius": radius} if m == "edgelbp" else {}))
                t0 = time.perf_counter()
                try:
                    features[(m, s)][lev][i] = get_method(m).describe(v, f, c, params)
                except NoAdmissibleVertexError:
                    features[(m, s)][lev][i] = None
                seconds[f"{m}/{s}"] += time.perf_counter() - t0

    if args.originals is not None:
        if not args.originals.is_file():
            print(f"waiting for {args.originals} ...", flush=True)
        while not args.originals.is_file():
            time.sleep(30)
        with np.load(args.originals) as data:
            if [str(x) for x in data["names"]] != names:
                raise SystemExit(f"{args.originals} does not describe the models of {args.data}")
            missing = [m for m in TABLE if m not in data]
            if missing:
                raise SystemExit(f"{args.originals} has no features for {missing}")
            for m, s in TABLE.items():
                features[(m, s)][0] = list(np.asarray(data[m]))
    # 1. Retrieval table at the first level, with the originals beside.
    results, matrices, originals = {}, {}, {}
    for m, s in TABLE.items():
        for lev, store in ((1, results), (0, originals)):
            feats = features[(m, s)][lev]
            if any(x is None for x in feats):
                raise SystemExit(f"{m}: some models have no admissible element at level {lev}")
            d = feature_distance_matrix(feats)
            store[m] = evaluate(d, y)
            if lev == 1:
                matrices[m] = d
    level1 = _level_label(float(np.median(counts[:, 1])))
    reference = {
        f"{get_method(m).label} (original, {_level_label(float(np.median(counts[:, 0])))})": (
            r.summary()
        )
        for m, r in originals.items()
    }
    reference.update(PAPER_CPP_40K)
    write_report(
        args.output / "table",
        results,
        matrices,
        y,
        names=names,
        reference=reference,
        title=f"Resampled to {level1} vertices: {args.data.name}",
    )

    # 2. Distances between originals and their simplifications.
    chosen = sorted(subset)
    sub_counts = counts[chosen]
    levels = [_level_label(float(np.median(sub_counts[:, j]))) for j in range(1, n_levels + 1)]
    robustness: dict = {"levels": levels, "settings": {}, "radius": radius}
    for m, s in keys:
        orig = [features[(m, s)][0][i] for i in chosen]
        d_orig = feature_distance_matrix(orig)
        # The range of the distances among the original models of the subset.
        off = d_orig[~np.eye(len(chosen), dtype=bool)]
        scale = float(off.max() - off.min()) if off.size else 1.0
        dist = np.full((len(chosen), n_levels), np.nan)
        for lev in range(1, n_levels + 1):
            for row, i in enumerate(chosen):
                x = features[(m, s)][lev][i]
                if x is not None:
                    dist[row, lev - 1] = get_method(m).distance(orig[row], x)
        robustness["settings"].setdefault(s, {})[m] = {
            "scale": scale,
            "distance": dist.tolist(),
            "normalised": (dist / scale).tolist(),
            "mean_normalised": np.nanmean(dist / scale, axis=0).tolist(),
        }
    robustness["names"] = [names[i] for i in chosen]
    robustness["vertices"] = sub_counts.tolist()
    robustness["seconds"] = {k: round(v, 1) for k, v in seconds.items()}
    robustness["total_seconds"] = round(time.perf_counter() - started, 1)
    atomic_write_text(args.output / "robustness.json", json.dumps(robustness, indent=2) + "\n")

    lines = [f"# Distance to the original, normalised: {args.data.name}\n"]
    lines.append("| setting | method | " + " | ".join(robustness["levels"]) + " |")
    lines.append("|---" * (n_levels + 2) + "|")
    for s, per in robustness["settings"].items():
        p, r = SETTINGS[s]["samples"], SETTINGS[s]["rings"]
        for m, res in per.items():
            cells = " | ".join(f"{x:.3f}" for x in res["mean_normalised"])
            lines.append(f"| {s} (P={p}, N_r={r}) | {get_method(m).label} | {cells} |")
    atomic_write_text(args.output / "robustness.md", "\n".join(lines) + "\n")

    from edgelbp.viz.plots import new_figure, plot_robustness

    fig = new_figure(10, 4, layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (s, per) in zip(axes, robustness["settings"].items(), strict=True):
        p, r = SETTINGS[s]["samples"], SETTINGS[s]["rings"]
        plot_robustness(
            robustness["levels"],
            {m: res["normalised"] for m, res in per.items()},
            ax=ax,
            title=f"{s.capitalize()}: P = {p}, N_r = {r}",
        )
    save_figure(fig, args.output / "robustness.png")
    if not args.quiet:
        print((args.output / "table" / "metrics.md").read_text())
        print((args.output / "robustness.md").read_text())
        print(f"done in {robustness['total_seconds']:.0f} s: {robustness['seconds']}")
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

#!/usr/bin/env python3
"""Pick edgeLBP's R_max on half of a pattern dataset's shapes and score it on the other half.

The paper chose R_max by eye on a few models. This script makes the choice a held-out one: the
dataset's base shapes (``meta.json``), sorted by name, are split alternately into a *pick* half
(shapes 0, 2, 4, ...) and a *test* half (1, 3, 5, ...); each model goes with its shape, so
every pattern class appears in both halves. Every model is described with edgeLBP (P = 15,
N_r = 5, L*) at each candidate R_max, given as fractions of the pattern period; retrieval is
evaluated within each half and on the whole set; the pick is the candidate with the best first
tier on the pick half (mAP breaks ties). Writes into the output folder:

- ``descriptors.npz``: ``names`` and one ``(N, 5, 16)`` array per candidate (``r0.4``, ...);
- ``selection.json`` and ``selection.md``: NN, FT and mAP of every candidate on each half and
  on the whole set, and the pick.

Usage::

    python scripts/select_radius.py data/cpp-20k-sized -o report/radius-20k
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from run_cpp_experiment import read_dataset  # noqa: E402

from edgelbp._files import atomic_save_npz, atomic_write_text  # noqa: E402
from edgelbp.io import load_mesh  # noqa: E402
from edgelbp.methods import feature_distance_matrix, get_method  # noqa: E402
from edgelbp.retrieval import evaluate  # noqa: E402

PERIODS = (0.3, 0.4, 0.5, 0.6)


def split_shapes(models: list[dict]) -> tuple[list[str], list[str]]:
    """The pick and test halves of the shapes: sorted names, taken alternately."""
    shapes = sorted({m["shape"] for m in models})
    return shapes[0::2], shapes[1::2]


def _scores(features: np.ndarray, classes: np.ndarray, idx: np.ndarray) -> dict[str, float]:
    m = evaluate(feature_distance_matrix(features[idx]), classes[idx])
    return {"nn": m.nn, "first_tier": m.first_tier, "map": m.map}


def pick_best(table: dict) -> str:
    """The candidate best on the pick half: first tier, then mAP (rows of ``_scores`` per half)."""
    return max(table, key=lambda k: (table[k]["pick"]["first_tier"], table[k]["pick"]["map"]))


def score_cells(row: dict, halves) -> list[str]:
    """NN, first tier and mAP of each half, as table cells."""
    return [f"{row[h][m]:.3f}" for h in halves for m in ("nn", "first_tier", "map")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, help="dataset folder (make_pattern_dataset.py)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--periods",
        nargs="+",
        type=float,
        default=list(PERIODS),
        help="candidate R_max as fractions of the pattern period",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    if any(p <= 0 for p in args.periods):
        raise SystemExit("--periods must be positive fractions of the pattern period")
    names, labels, meta = read_dataset(args.data)
    if "period" not in meta:
        raise SystemExit(
            f"{args.data / 'meta.json'} is missing or has no pattern period: pass a "
            "folder from make_pattern_dataset.py"
        )
    shape_of = {m["name"]: m.get("shape") for m in meta.get("models", [])}
    if any(shape_of.get(n) is None for n in names):
        raise SystemExit("meta.json does not give every model's shape: rebuild the dataset")
    pick, test = split_shapes(meta["models"])
    if not test:
        raise SystemExit("the dataset has one shape: a held-out choice needs at least two")
    period = float(meta["period"])
    # Rounded so that 0.4 x 0.1 is the 0.04 that run_cpp_experiment.py passes.
    radii = {f"r{p:g}": round(p * period, 12) for p in args.periods}

    from tqdm import tqdm

    method = get_method("edgelbp")
    features: dict[str, list[np.ndarray]] = {key: [] for key in radii}
    for name in tqdm(names, desc="describe", disable=args.quiet):
        mesh = load_mesh(args.data / "models" / f"{name}.ply", name=name)
        for key, r in radii.items():
            params = {"radius": r, "rings": 5, "samples": 15}
            features[key].append(method.describe(mesh.vertices, mesh.faces, mesh.colors, params))
    stacks = {key: np.stack(v) for key, v in features.items()}

    classes = np.array([labels[n] for n in names])
    shapes = np.array([shape_of[n] for n in names])
    halves = {
        "pick": np.flatnonzero(np.isin(shapes, pick)),
        "test": np.flatnonzero(np.isin(shapes, test)),
        "all": np.arange(len(names)),
    }
    table = {}
    for key, r in radii.items():
        table[key] = {
            "radius": r,
            **{h: _scores(stacks[key], classes, i) for h, i in halves.items()},
        }
    chosen = pick_best(table)
    result = {
        "data": str(args.data),
        "period": period,
        "pick_shapes": pick,
        "test_shapes": test,
        "candidates": table,
        "chosen": {"periods": float(chosen[1:]), "radius": radii[chosen]},
    }

    lines = [
        f"# R_max picked on half the shapes: {args.data.name} ({len(names)} models)",
        "",
        f"Pick half: {', '.join(pick)}.",
        f"Test half: {', '.join(test)}.",
        "",
        "| R_max (periods) | R_max | pick NN | pick FT | pick mAP "
        "| test NN | test FT | test mAP | all NN | all FT | all mAP |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, row in table.items():
        cells = score_cells(row, halves)
        mark = " (picked)" if key == chosen else ""
        lines.append(f"| {key[1:]}{mark} | {row['radius']:.4g} | " + " | ".join(cells) + " |")
    markdown = "\n".join(lines) + "\n"

    args.output.mkdir(parents=True, exist_ok=True)
    atomic_save_npz(args.output / "descriptors.npz", {"names": np.array(names), **stacks})
    atomic_write_text(args.output / "selection.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(args.output / "selection.md", markdown)
    if not args.quiet:
        print(markdown)
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

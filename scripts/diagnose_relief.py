#!/usr/bin/env python3
"""What separates the relief patterns and what confuses them (issue 17): a diagnosis.

On one half of a relief set (``make_pattern_dataset.py --relief``; the pick half by default, so
that the test half stays unseen) it describes every model with edgeLBP on:

- ``offset``: the model's true displacement, the signed offset of each vertex from the
  undisplaced shape along its normal (nearest vertex of the shape rebuilt as the set built it).
  No retrieval method can see it; it tells how far edgeLBP gets when the signal is the pattern;
- ``relief``: ``edgelbp.signals.relief`` at its defaults (quadric at 1.0 R_max, no low-pass);
- ``band-pass``: the pick half's choice of ``run_cpp_experiment.py --select`` (quadric at 0.7
  R_max, averaged over a ball of half that radius).

It writes ``diagnosis.md`` (and ``.json``): NN, FT, ST, mAP and how often the nearest neighbour
is a model of the same *shape* (the shape leaking into the signal) per signal; each signal's NN
confusion between patterns; and per shape the spread of each relief signal's two parts, in
edges: what the pattern adds (model minus shape) and the shape's own signal (the same signal on
the undisplaced shape).

Usage::

    python scripts/diagnose_relief.py data/relief -o report/relief-diagnosis
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import make_pattern_dataset as mpd  # noqa: E402
from run_cpp_experiment import read_dataset  # noqa: E402
from select_radius import split_shapes  # noqa: E402

from edgelbp._files import atomic_write_text  # noqa: E402
from edgelbp.descriptor import histogram_matrix, ring_codes  # noqa: E402
from edgelbp.io import load_mesh  # noqa: E402
from edgelbp.mesh import topology, vertex_normals  # noqa: E402
from edgelbp.methods import feature_distance_matrix  # noqa: E402
from edgelbp.retrieval import evaluate  # noqa: E402
from edgelbp.signals import RELIEF_SCALE, RELIEF_SMOOTHING, relief  # noqa: E402

#: The relief signals compared (name -> relief() arguments: scale in units of R_max).
SIGNALS = {
    "relief": {"scale": RELIEF_SCALE, "smoothing": RELIEF_SMOOTHING},
    "band-pass": {"scale": 0.7, "smoothing": 0.5},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, help="relief set (make_pattern_dataset.py --relief)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    parser.add_argument("--half", choices=("pick", "test", "all"), default="pick")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    from scipy.spatial import cKDTree
    from tqdm import tqdm

    names, labels, meta = read_dataset(args.data)
    if meta.get("kind") != "relief":
        raise SystemExit(f"{args.data} is not a relief set: make one with --relief")
    pick, test = split_shapes(meta["models"])
    shapes = {"pick": pick, "test": test, "all": pick + test}[args.half]
    models = [m for m in meta["models"] if m["shape"] in shapes]
    edge, radius = float(meta["edge"]), float(meta["radius"])
    base: dict[str, tuple] = {}
    feats: dict[str, list[np.ndarray]] = {}
    spread: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for m in tqdm(models, desc="models", disable=args.quiet):
        if m["shape"] not in base:
            v0, f0, _ = mpd.relief_shape(m["shape"], edge, meta["seed"], tuple(meta["area_range"]))
            own = {
                k: relief(v0, f0, scale=a["scale"] * radius, smoothing=a["smoothing"])
                for k, a in SIGNALS.items()
            }
            base[m["shape"]] = (v0, vertex_normals(v0, f0), cKDTree(v0), own)
        v0, n0, tree, own = base[m["shape"]]
        mesh = load_mesh(args.data / m["file"])
        v, f = mesh.vertices, mesh.faces
        near = tree.query(v)[1]
        signals = {"offset": np.einsum("ij,ij->i", v - v0[near], n0[near])}
        for k, a in SIGNALS.items():
            signals[k] = relief(v, f, scale=a["scale"] * radius, smoothing=a["smoothing"])
            # Heights in units of the scale -> in edges.
            to_edges = a["scale"] * radius / edge
            part = (signals[k] - own[k][near]) * to_edges
            spread.setdefault((m["shape"], k), []).append(
                (part.std(), own[k][near].std() * to_edges)
            )
        keys = list(signals)
        results = ring_codes(
            topology(v, f), np.stack([signals[k] for k in keys], 1), (radius,), 5, 15, 0.5
        )
        for k, r in zip(keys, results, strict=True):
            feats.setdefault(k, []).append(histogram_matrix(r.values, r.admissible, 15))

    classes = np.array([m["class"] for m in models])
    shape_of = np.array([m["shape"] for m in models])
    rows, confusion = {}, {}
    for k, stack in feats.items():
        d = feature_distance_matrix(np.stack(stack))
        r = evaluate(d, classes)
        np.fill_diagonal(d, np.inf)
        nn = d.argmin(axis=1)
        rows[k] = {
            "nn": r.nn, "first_tier": r.first_tier, "second_tier": r.second_tier, "map": r.map,
            "nn_same_shape": float(np.mean(shape_of[nn] == shape_of)),
        }  # fmt: skip
        patterns = sorted(set(classes))
        confusion[k] = {
            a: {b: int(np.sum((classes == a) & (classes[nn] == b))) for b in patterns}
            for a in patterns
        }
    lines = [
        f"# Relief diagnosis: {args.data.name}, {args.half} half "
        f"({', '.join(shapes)}; {len(models)} models)",
        "",
        f"edgeLBP at R_max = {radius:.4g} ({radius / edge:g} edges; 5 rings, 15 samples). "
        "`offset` is the true displacement (what the pattern moved each vertex by), the others are "
        "`edgelbp.signals.relief` (default: scale "
        f"{RELIEF_SCALE:g} R_max, low-pass {RELIEF_SMOOTHING:g} of it; band-pass: 0.7 R_max, "
        "low-pass 0.5 of it).",
        "",
        "| signal | NN | FT | ST | mAP | NN on the same shape |",
        "|---|---|---|---|---|---|",
    ]
    for k, r in rows.items():
        lines.append(f"| {k} | " + " | ".join(f"{r[c]:.3f}" for c in r) + " |")
    patterns = sorted(set(classes))
    lines += ["", "NN confusion (row: the query's pattern, column: its nearest neighbour's):"]
    for k in confusion:
        lines += ["", f"`{k}`:", "", "| | " + " | ".join(patterns) + " |"]
        lines.append("|---" * (len(patterns) + 1) + "|")
        for a in patterns:
            cells = " | ".join(str(confusion[k][a][b]) for b in patterns)
            lines.append(f"| {a} | {cells} |")
    lines += [
        "",
        "Spread (std, in edges) of each signal's two parts, mean over the shape's models: what "
        "the pattern adds / the shape's own signal (the same signal on the undisplaced shape).",
        "",
        "| shape | " + " | ".join(SIGNALS) + " |",
        "|---" * (len(SIGNALS) + 1) + "|",
    ]
    spreads = {}
    for s in shapes:
        cells = []
        for k in SIGNALS:
            part, own_std = np.mean(spread[(s, k)], axis=0)
            spreads[f"{s}/{k}"] = {"pattern": float(part), "shape": float(own_std)}
            cells.append(f"{part:.3f} / {own_std:.3f}")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    args.output.mkdir(parents=True, exist_ok=True)
    result = {
        "data": str(args.data),
        "half": args.half,
        "shapes": shapes,
        "retrieval": rows,
        "confusion": confusion,
        "spread": spreads,
    }
    atomic_write_text(args.output / "diagnosis.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(args.output / "diagnosis.md", "\n".join(lines) + "\n")
    if not args.quiet:
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

#!/usr/bin/env python3
"""Isoluminant patterns: lightness-only edgeLBP is at chance, ``signal='lab'`` is not (issue 17).

A generated set (:func:`edgelbp.synthetic.isoluminant_colours`): every pattern of
:data:`edgelbp.synthetic.ISOLUMINANT_PATTERNS` on every shape (icosphere, torus, UV sphere,
capsule-like surface of revolution), ``--copies`` times each with another rotation, offset, hue
pair and noise. The two colours of a model have the same L* (60) and differ in hue (half a turn)
and chroma (15-30); every vertex gets Gaussian noise of 1 L*/a*/b* unit. The class is the pattern.

Each model is described with the lightness (L*) and with lab (L*, a*, b*), at the same radius,
and scored with edgelbp.retrieval's measures (Bhattacharyya distance). The lab descriptor's
channels are also combined in other ways to choose how distances combine channels: the stacked
rows (the library's rule: every ring of every channel weighs the same), the mean of the
per-channel distances, and a* and b* alone.

Usage::

    python scripts/run_colour_experiment.py -o docs/results   # 80 models, 1-3 min on 2 cores
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import machine  # noqa: E402

from edgelbp import describe  # noqa: E402
from edgelbp._files import atomic_write_text  # noqa: E402
from edgelbp.distances import distance_matrix  # noqa: E402
from edgelbp.retrieval import evaluate  # noqa: E402
from edgelbp.synthetic import (  # noqa: E402
    ISOLUMINANT_PATTERNS,
    icosphere,
    isoluminant_colours,
    surface_of_revolution,
    torus,
    uv_sphere,
)

PERIOD = 0.8
RADIUS = 0.3  # 0.375 periods, about 4 mean edges of the icosphere


def shapes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Closed shapes of about 2.5K vertices and a similar size (unit-sphere scale)."""
    t = np.linspace(0, np.pi, 50)
    capsule = surface_of_revolution(0.8 * np.sin(t), 1.6 * np.cos(t), 60)
    return {
        "icosphere": icosphere(4),
        "torus": torus(1.0, 0.45, 80, 32),
        "uv_sphere": uv_sphere(64, 40),
        "capsule": capsule,
    }


def scores(d: np.ndarray, classes: np.ndarray) -> dict[str, float]:
    m = evaluate(d, classes)
    return {"nn": m.nn, "first_tier": m.first_tier, "map": m.map}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, required=True, help="folder for the tables")
    parser.add_argument("--copies", type=int, default=4, help="models per pattern and shape")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    classes, light, lab = [], [], []
    start = time.perf_counter()
    for shape, (v, f) in shapes().items():
        for pattern in ISOLUMINANT_PATTERNS:
            for copy in range(args.copies):
                colors = isoluminant_colours(v, pattern, period=PERIOD, rng=rng)
                name = f"{pattern}__{shape}__{copy}"
                light.append(describe(v, f, colors, radius=RADIUS, name=name))
                lab.append(describe(v, f, colors, radius=RADIUS, signal="lab", name=name))
                classes.append(pattern)
    seconds = time.perf_counter() - start
    classes = np.array(classes)
    n = len(classes)
    hist = np.stack([d.histograms[:, 0] for d in lab])  # (N, channels, rings, bins)

    def per_channel(c: int) -> np.ndarray:
        return distance_matrix(hist[:, c])

    rows = {
        "lightness (L* only)": distance_matrix(light),
        "lab, stacked rows (library)": distance_matrix(lab),
        "lab, mean of channel distances": np.mean([per_channel(c) for c in range(3)], axis=0),
        "a* and b* only": distance_matrix(hist[:, 1:].reshape(n, -1, hist.shape[-1])),
    }
    table = {k: scores(d, classes) for k, d in rows.items()}
    per_class = n // len(ISOLUMINANT_PATTERNS)
    chance_nn = (per_class - 1) / (n - 1)
    where = machine()
    lines = [
        f"# Isoluminant patterns: {n} models ({len(ISOLUMINANT_PATTERNS)} patterns x "
        f"{len(shapes())} shapes x {args.copies})",
        "",
        "Two colours per model at L* = 60, hues half a turn apart, chroma 15-30, noise 1; "
        f"period {PERIOD}, R_max {RADIUS}, 5 rings, 15 samples, Bhattacharyya. "
        f"Chance NN (the share of the other models in the query's class) is {chance_nn:.3f}.",
        "",
        "| descriptor | NN | FT | mAP |",
        "|---|---|---|---|",
    ]
    for key, row in table.items():
        lines.append(f"| {key} | {row['nn']:.3f} | {row['first_tier']:.3f} | {row['map']:.3f} |")
    lines += [
        "",
        f"Describing all models with both signals took {seconds:.1f} s [{where}].",
        "Made by `python scripts/run_colour_experiment.py -o docs/results`.",
    ]
    markdown = "\n".join(lines) + "\n"
    args.output.mkdir(parents=True, exist_ok=True)
    result = {"models": n, "chance_nn": chance_nn, "seconds": seconds, "machine": where}
    atomic_write_text(
        args.output / "isoluminant.json", json.dumps({**result, "scores": table}, indent=2) + "\n"
    )
    atomic_write_text(args.output / "isoluminant.md", markdown)
    print(markdown)
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

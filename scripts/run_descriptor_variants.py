#!/usr/bin/env python3
"""riu2 against sum codes, one radius against two, on texture photographs (issue 17, item 3).

Reads a dataset of ``make_pattern_dataset.py --variant photo`` (default: 8 photographs x 6
shapes at 5K vertices, made by the command below), computes the per-vertex codes once per model
and radius, and builds from them every candidate descriptor: codes 'sum' or 'riu2', the radius
R_max alone or with R_max / 2 (two radii, stacked). As ``select_radius.py`` does for R_max, the
candidate is chosen on half of the shapes (first tier, then mAP) and scored on the other half,
so that the choice is not fitted to the figures it is judged by.

Usage::

    python scripts/make_pattern_dataset.py --variant photo --size small \\
        --shapes cow bunny cup vase bowl mug \\
        --patterns brick grass gravel moon cell coins text hubble_deep_field -o data/photo48
    python scripts/make_pattern_dataset.py --variant photo --size small --seed 1 \\
        --shapes bone airplane pan pot jar bottle \\
        --patterns brick grass gravel moon cell coins text hubble_deep_field -o data/photo48b
    python scripts/run_descriptor_variants.py data/photo48 data/photo48b -o docs/results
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
from run_cpp_experiment import read_dataset  # noqa: E402
from select_radius import _scores, pick_best, score_cells, split_shapes  # noqa: E402

from edgelbp._files import atomic_write_text  # noqa: E402
from edgelbp.descriptor import ring_codes, stacked_matrix  # noqa: E402
from edgelbp.io import load_mesh  # noqa: E402
from edgelbp.mesh import topology  # noqa: E402
from edgelbp.signals import lightness  # noqa: E402

RINGS, SAMPLES = 5, 15


def candidates(r_maxes: list[float]) -> dict[str, tuple[str, tuple[float, ...]]]:
    out = {}
    for r in r_maxes:
        for scales in ((r,), (round(r / 2, 12), r)):
            for codes in ("sum", "riu2"):
                radii = " + ".join(f"{x:g}" for x in scales)
                out[f"{codes}, R {radii}"] = (codes, scales)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "data",
        type=Path,
        nargs="+",
        help="make_pattern_dataset.py --variant photo folders (their shapes are pooled)",
    )
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument(
        "--radius", type=float, nargs="+", default=[0.04, 0.06], help="candidate R_max values"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    from tqdm import tqdm

    names, labels, models, folder = [], {}, [], {}
    for data in args.data:
        n, lab, meta = read_dataset(data)
        names += n
        labels |= lab
        models += meta.get("models", [])
        folder |= dict.fromkeys(n, data)
    shape_of = {m["name"]: m.get("shape") for m in models}
    cands = candidates(args.radius)
    radii = sorted({r for _, scales in cands.values() for r in scales})
    features: dict[str, list[np.ndarray]] = {k: [] for k in cands}
    start = time.perf_counter()
    for name in tqdm(names, desc="codes", disable=args.quiet):
        mesh = load_mesh(folder[name] / "models" / f"{name}.ply", name=name)
        topo = topology(mesh.vertices, mesh.faces)
        h = lightness(mesh.colors)[:, None]
        codes_at = ring_codes(topo, h, tuple(radii), RINGS, SAMPLES, 0.5)
        results = dict(zip(radii, codes_at, strict=True))
        for key, (codes, scales) in cands.items():
            matrix, _ = stacked_matrix([results[r] for r in scales], SAMPLES, codes)
            features[key].append(matrix)
    seconds = time.perf_counter() - start

    classes = np.array([labels[n] for n in names])
    shapes = np.array([shape_of[n] for n in names])
    pick, test = split_shapes(models)
    halves = {
        "pick": np.flatnonzero(np.isin(shapes, pick)),
        "test": np.flatnonzero(np.isin(shapes, test)),
        "all": np.arange(len(names)),
    }
    table = {
        key: {half: _scores(np.stack(stack), classes, idx) for half, idx in halves.items()}
        for key, stack in features.items()
    }
    chosen = pick_best(table)
    where = machine()
    lines = [
        f"# riu2 / sum codes and one / two radii: {', '.join(d.name for d in args.data)} "
        f"({len(names)} models, "
        f"{len(set(classes))} photographs x {len(set(shapes))} shapes)",
        "",
        f"Signal lightness, {RINGS} rings, {SAMPLES} samples, Bhattacharyya. Chosen on the pick "
        f"half ({', '.join(pick)}) by first tier then mAP; test half: {', '.join(test)}.",
        "",
        "| descriptor | pick NN | pick FT | pick mAP | test NN | test FT | test mAP "
        "| all NN | all FT | all mAP |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, row in table.items():
        cells = score_cells(row, halves)
        mark = " (picked)" if key == chosen else ""
        lines.append(f"| {key}{mark} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Codes of all models at radii {', '.join(f'{r:g}' for r in radii)}: {seconds:.0f} s "
        f"[{where}].",
    ]
    markdown = "\n".join(lines) + "\n"
    args.output.mkdir(parents=True, exist_ok=True)
    result = {
        "data": [str(d) for d in args.data],
        "pick_shapes": pick,
        "test_shapes": test,
        "candidates": {
            k: {"codes": c, "radii": list(r), **table[k]} for k, (c, r) in cands.items()
        },
        "chosen": chosen,
        "seconds": seconds,
        "machine": where,
    }
    atomic_write_text(args.output / "descriptor-variants.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(args.output / "descriptor-variants.md", markdown)
    if not args.quiet:
        print(markdown)
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

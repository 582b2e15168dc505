#!/usr/bin/env python3
"""Score :func:`edgelbp.locate` on a two-pattern dataset (make_pattern_dataset.py --two-patterns).

For each model: its query (``queries/<model>.ply``, another model carrying the inner pattern,
whole or a hand-cut fragment) is described at the radius, :func:`edgelbp.locate` gives the
per-vertex distance, score and region, and they are scored against the PLY's ``truth``:

- ROC AUC of -score as a per-vertex score of being in the region (vertices with a NaN
  distance, too few admissible vertices in their window, are left out of the AUC and counted
  outside the region for the IoU);
- IoU of ``region`` with the truth.

Two rules of edgeLBP are scored from the one :func:`edgelbp.locate` call, the query described
at the radius and half of it (``--scales``, :data:`edgelbp.locate.QUERY_SCALES`): ``edgelbp``,
the two-model rule ``rule="background"`` (score = d(w, query) - d(w, background), averaged
over the window, with the tones learned on the mesh; region by Otsu's threshold of the score;
also the IoU of its best threshold, the ceiling of any cut of that score), and
``edgelbp_otsu``, the earlier rule (score = the distance to the query, region by Otsu's
threshold), which is ``rule="otsu"``. A second call scores ``edgelbp_cut``, ``rule="cut"``
(the library's default): from the background rule's region, each vertex's own codes and tones
(query against background) averaged over R / 2 and divided by their noise, plus a quarter of
the background rule's score, labelled by a minimum graph cut of a Potts energy over the mesh
edges; its score is minus the evidence plus 1.5 times the margin (a ranking: the window weighs
more without a Potts term).

The baseline is a colour-histogram localisation on the same windows (the same pooling kernel,
:func:`edgelbp.locate.pool_windows`): the 16-bin histogram of CIELab L* over each window, its
Bhattacharyya distance to the L* histogram of the query, the region by Otsu's threshold.

Writes ``<out>/<tag>-metrics.json`` and ``.md`` (a row per model, means overall, per query
kind and per half of the base shapes, the halves of scripts/select_radius.py: the window and
the rule were chosen on the pick half) and ``<out>/<tag>-*.png`` (mesh, score, region, truth
side by side) for ``--pictures`` models.

Usage::

    python scripts/make_pattern_dataset.py --two-patterns --variant photo -o data/two
    python scripts/run_localisation_experiment.py data/two -o docs/results --tag localisation
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model  # noqa: E402
from run_cpp_experiment import default_radius, read_dataset  # noqa: E402
from select_radius import split_shapes  # noqa: E402

import edgelbp  # noqa: E402
from edgelbp._files import atomic_write_text  # noqa: E402
from edgelbp.descriptor import MAPPINGS  # noqa: E402
from edgelbp.io import load_mesh  # noqa: E402
from edgelbp.locate import (  # noqa: E402
    CUT_BETA,
    CUT_SCORE_WINDOW_WEIGHT,
    pool_windows,
    threshold_region,
    window_distance,
)
from edgelbp.locate import QUERY_SCALES as SCALES  # noqa: E402
from edgelbp.signals import lightness  # noqa: E402

L_BINS = 16
WINDOW_RADII = 3.75  # default window, in radii: chosen on the pick half (docs/results)
DEFAULT_RULE = edgelbp.locate.__kwdefaults__["rule"]  # pictured
METHODS = ("edgelbp", "edgelbp_cut", "edgelbp_otsu", "baseline")
LABELS = {
    "edgelbp": "edgeLBP, background",
    "edgelbp_cut": "edgeLBP, cut",
    "edgelbp_otsu": "edgeLBP, Otsu",
    "baseline": "L* histogram",
}


def roc_auc(score: np.ndarray, truth: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for ``truth`` (ties count half); NaN if one class."""
    from scipy.stats import rankdata

    pos = int(truth.sum())
    neg = truth.size - pos
    if pos == 0 or neg == 0:
        return float("nan")
    ranks = rankdata(score)
    return float((ranks[truth].sum() - pos * (pos + 1) / 2) / (pos * neg))


def iou(region: np.ndarray, truth: np.ndarray) -> float:
    union = int((region | truth).sum())
    return float((region & truth).sum() / union) if union else float("nan")


def read_truth(path: Path) -> np.ndarray:
    import plyfile

    data = plyfile.PlyData.read(str(path))
    if "truth" not in data["vertex"].data.dtype.names:
        raise SystemExit(f"{path} has no vertex property 'truth': make it with --two-patterns")
    return np.asarray(data["vertex"]["truth"]) > 0


def l_labels(colors: np.ndarray) -> np.ndarray:
    return np.clip((lightness(colors) / 100.0 * L_BINS).astype(np.int64), 0, L_BINS - 1)


def score(truth: np.ndarray, value: np.ndarray, region: np.ndarray, best: bool = False) -> dict:
    """AUC of -value (low: in the region) over the finite values, IoU of region (and of the
    best cut of value, with ``best``)."""
    ok = np.isfinite(value)
    out = {
        "auc": roc_auc(-value[ok], truth[ok]),
        "iou": iou(region, truth),
        "finite": float(ok.mean()),
    }
    return out | ({"best_iou": best_iou(value, truth)} if best else {})


def best_iou(value: np.ndarray, truth: np.ndarray) -> float:
    """The IoU of the best cut ``value <= t`` over all t (NaN values outside)."""
    order = np.argsort(np.nan_to_num(value, nan=np.inf), kind="stable")
    inside = np.cumsum(truth[order])
    return float((inside / (truth.sum() + np.arange(1, truth.size + 1) - inside)).max())


def run_model(
    folder: Path, entry: dict, radii: list[float], window: float, metric: str, codes: str = "sum"
) -> dict:
    mesh = load_mesh(folder / entry["file"])
    truth = read_truth(folder / entry["file"])
    query_mesh = load_mesh(folder / entry["query"])
    query = edgelbp.describe(
        query_mesh.vertices, query_mesh.faces, colors=query_mesh.colors,
        radius=radii if len(radii) > 1 else radii[0], codes=codes,
    )  # fmt: skip
    radius = radii[-1]
    started = time.perf_counter()
    res = edgelbp.locate(
        mesh.vertices,
        mesh.faces,
        query,
        colors=mesh.colors,
        radius=radius,
        window=window,
        metric=metric,
        rule="background",
    )
    seconds = time.perf_counter() - started
    started = time.perf_counter()
    cut = edgelbp.locate(
        mesh.vertices, mesh.faces, query, colors=mesh.colors, radius=radius, window=window,
        metric=metric, rule="cut",
    )  # fmt: skip
    seconds_cut = time.perf_counter() - started
    started = time.perf_counter()  # the cost of locate against edge_lbp on the same mesh
    edgelbp.edge_lbp(mesh.vertices, mesh.faces, lightness(mesh.colors), radius)
    seconds_edge_lbp = time.perf_counter() - started
    # Baseline: L* histograms of the same windows, against the query's L* histogram.
    labels = l_labels(mesh.colors)[:, None]
    counts, n_in = pool_windows(
        mesh.vertices, mesh.faces, labels, np.ones(len(labels), bool), L_BINS, window
    )
    q_hist = (
        np.bincount(l_labels(query_mesh.colors), minlength=L_BINS)[None] / query_mesh.n_vertices
    )
    base_d = window_distance(counts, n_in, q_hist, "bhattacharyya", res.min_vertices)
    base_region, _ = threshold_region(base_d, "otsu")
    return {
        "name": entry["name"],
        "shape": entry["shape"],
        "inner": entry["class"],
        "outer": entry["outer"],
        "query_kind": entry["query_kind"],
        "region_fraction": entry["region_fraction"],
        "n_vertices": mesh.n_vertices,
        "edgelbp": score(truth, res.score, res.region, best=True),
        "edgelbp_cut": score(truth, cut.score, cut.region, best=True),
        "edgelbp_otsu": score(truth, res.distance, threshold_region(res.distance, "otsu")[0]),
        "baseline": score(truth, base_d, base_region),
        "threshold": res.threshold,
        "seconds": round(seconds, 3),
        "seconds_cut": round(seconds_cut, 3),
        "seconds_edge_lbp": round(seconds_edge_lbp, 3),
        "_arrays": (mesh, truth, res, cut),
    }


def _mean(rows: list[dict], method: str, key: str) -> float:
    return float(np.nanmean([r[method][key] for r in rows])) if rows else float("nan")


def _groups(rows: list[dict]) -> dict[str, list[dict]]:
    groups = {"all": rows}
    for kind in sorted({r["query_kind"] for r in rows}):
        groups[f"query: {kind}"] = [r for r in rows if r["query_kind"] == kind]
    pick, test = split_shapes(rows)
    if pick and test:
        groups["pick half"] = [r for r in rows if r["shape"] in pick]
        groups["test half"] = [r for r in rows if r["shape"] in test]
    return groups


def _means(groups: dict[str, list[dict]]) -> dict:
    keys = {m: [k for k in ("auc", "iou", "best_iou") if k in groups["all"][0][m]] for m in METHODS}
    return {
        name: {m: {k: _mean(g, m, k) for k in keys[m]} | {"n": len(g)} for m in METHODS}
        for name, g in groups.items()
        if g
    }


def summary(rows: list[dict]) -> dict:
    """Means overall, per query kind and per half of the base shapes."""
    return _means(_groups(rows))


def per_pattern(rows: list[dict]) -> dict:
    """Means over the models where each pattern is the inner or the outer one."""
    patterns = sorted({r["inner"] for r in rows} | {r["outer"] for r in rows})
    groups = {p: [r for r in rows if p in (r["inner"], r["outer"])] for p in patterns}
    return _means({"all": rows} | groups)


def _mean_table(means: dict, first: str) -> list[str]:
    lines = [
        f"| {first} | "
        + " | ".join(f"{LABELS[m]} AUC | {LABELS[m]} IoU" for m in METHODS)
        + " | edgeLBP best cut | edgeLBP, cut: best cut |",
        "|---|" + "---|---|" * len(METHODS) + "---|---|",
    ]
    for name, m in means.items():
        cells = " | ".join(f"{m[k]['auc']:.3f} | {m[k]['iou']:.3f}" for k in METHODS)
        best = f"{m['edgelbp']['best_iou']:.3f} | {m['edgelbp_cut']['best_iou']:.3f}"
        lines.append(f"| {name} ({m['edgelbp']['n']}) | {cells} | {best} |")
    return lines


def markdown(rows: list[dict], means: dict, params: dict, pictures: list[str]) -> str:
    lines = [
        "# Localisation on the two-pattern dataset",
        "",
        f"Dataset `{params['dataset']}` ({params['variant']} patterns, {len(rows)} models, "
        f"about {params['target_vertices']:,} vertices). edgeLBP radius {params['radius']:g}, "
        f"window {params['window']:g} (model units), {params['metric']} distance. edgeLBP: "
        "the background rule (`rule='background'`: score d(w, query) - d(w, background) "
        "averaged over the window, region by Otsu's threshold of it; best cut: the IoU of the "
        "best threshold of the same score, the region rule's ceiling); edgeLBP, "
        "Otsu: the distance to the query, region by Otsu's threshold (`rule='otsu'`); "
        "edgeLBP, cut: `rule='cut'` (the default), from the background rule's region each "
        "vertex's own codes and tones (query against background) averaged over R / 2 and "
        "divided by their noise (standard deviation within the region and the rest), plus a "
        "quarter of the background rule's score, labelled by a minimum graph cut of a Potts "
        f"energy on the mesh edges (beta {CUT_BETA:g}), its score minus the evidence plus "
        f"{CUT_SCORE_WINDOW_WEIGHT:g} times that score's margin; "
        f"codes of the radii {', '.join(f'{r:g}' for r in params['radii'])} pooled side by "
        f"side (the query described at them), the score averaged over each window, with the "
        "tones (the signal's histograms in and out of the region, learned on the mesh). "
        f"Baseline: {L_BINS}-bin L* histograms of the same windows, Bhattacharyya distance to "
        "the query's L* histogram, Otsu's threshold. "
        f"{params['seconds']:.0f} s in all ({params['seconds_default']:.0f} s in the "
        f"background rule's calls, {params['seconds_cut']:.0f} s in the cut rule's, "
        f"{params['seconds_edge_lbp']:.0f} s in one edge_lbp call at R_max per model) on "
        f"{params['cpu']} ({params['threads']} Numba threads, {params['numba_target']}; load "
        "average (1, 5, 15 min) at the start "
        f"{', '.join(map(str, params['load_average'][:3]))}, at the end "
        f"{', '.join(map(str, params['load_average'][3:]))}).",
        "",
    ]
    lines += _mean_table(means, "models")
    lines += ["", "Per pattern (the models where it is the inner or the outer pattern):", ""]
    lines += _mean_table(per_pattern(rows), "pattern")
    lines += [
        "",
        "Per model (region fraction: of the surface area; finite: vertices whose window has "
        "enough admissible vertices):",
        "",
        "| model | query | region | finite | "
        + " | ".join(f"{LABELS[m]} AUC | IoU" for m in METHODS)
        + " | best cut | cut: best cut |",
        "|---|---|---|---|" + "---|---|" * len(METHODS) + "---|---|",
    ]
    for r in rows:
        cells = " | ".join(f"{r[k]['auc']:.3f} | {r[k]['iou']:.3f}" for k in METHODS)
        cells += f" | {r['edgelbp']['best_iou']:.3f} | {r['edgelbp_cut']['best_iou']:.3f}"
        lines.append(
            f"| {r['name']} | {r['query_kind']} | {r['region_fraction']:.2f} | "
            f"{r['edgelbp']['finite']:.3f} | {cells} |"
        )
    if pictures:
        lines += ["", "Mesh, score (bright: in the region), region, ground truth:", ""]
        lines += [f"![{p}]({p})" for p in pictures]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import numba
    from tqdm import tqdm

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    parser.add_argument("--tag", default="localisation")
    parser.add_argument("--radius", type=float, default=None, help="default 0.4 period")
    parser.add_argument("--window", type=float, default=None, help="default 3.75 radius")
    parser.add_argument(
        "--scales",
        default=",".join(f"{x:g}" for x in SCALES),
        help="radii of the query and of the codes pooled, as fractions of the radius "
        "(default 0.5,1: the held-out choice; 1 for one radius)",
    )
    parser.add_argument("--metric", default="bhattacharyya", choices=edgelbp.METRICS)
    parser.add_argument(
        "--codes", default="sum", choices=MAPPINGS, help="the query's codes (default sum)"
    )
    parser.add_argument("--pictures", type=int, default=4, help="models pictured (default 4)")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    names, _, meta = read_dataset(args.dataset)
    if meta.get("kind") != "two-patterns":
        raise SystemExit(
            f"{args.dataset} is not a two-pattern dataset: make one with "
            "scripts/make_pattern_dataset.py --two-patterns"
        )
    entries = {m["name"]: m for m in meta["models"]}
    radius = args.radius if args.radius is not None else default_radius(meta)
    try:
        scales = sorted({float(x) for x in args.scales.split(",")})
    except ValueError:
        raise SystemExit(f"--scales must be comma-separated numbers, got {args.scales!r}") from None
    if not scales or scales[0] <= 0 or scales[-1] != 1.0:
        raise SystemExit(f"--scales must be positive fractions ending in 1, got {args.scales!r}")
    radii = [x * radius for x in scales]
    window = args.window if args.window is not None else WINDOW_RADII * radius
    args.output.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    load = os.getloadavg()
    rows = [
        run_model(args.dataset, entries[n], radii, window, args.metric, args.codes)
        for n in tqdm(names, disable=args.quiet, desc="models")
    ]
    pictures = []
    if args.pictures:
        from edgelbp.viz.locate import render_locate

        for r in rows[: args.pictures]:
            mesh, truth, res, cut = r["_arrays"]
            res = cut if DEFAULT_RULE == "cut" else res  # the library's default rule
            name = f"{args.tag}-{r['name']}.png"
            render_locate(
                mesh.vertices, mesh.faces, res.score, res.region, truth=truth,
                colors=mesh.colors, panel_size=(280, 280),
                captions=("mesh", "score (bright: in)", "region", "ground truth"),
            ).save(args.output / name, force=True)  # fmt: skip
            pictures.append(name)
    for r in rows:
        del r["_arrays"]
    params = {
        "dataset": args.dataset.name,
        "variant": meta.get("variant"),
        "target_vertices": meta.get("target_vertices", 0),
        "radius": radius,
        "radii": radii,
        "codes": args.codes,
        "window": window,
        "metric": args.metric,
        "seconds": time.perf_counter() - started,
        "seconds_default": sum(r["seconds"] for r in rows),
        "seconds_cut": sum(r["seconds_cut"] for r in rows),
        "seconds_edge_lbp": sum(r["seconds_edge_lbp"] for r in rows),
        "load_average": [round(x, 2) for x in (*load, *os.getloadavg())],
        "cpu": cpu_model(),
        "threads": numba.get_num_threads(),
        "numba_target": f"numba {numba.__version__}, {numba.threading_layer()} layer",
    }
    means = summary(rows)
    result = {"parameters": params, "means": means, "models": rows}
    atomic_write_text(args.output / f"{args.tag}-metrics.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(
        args.output / f"{args.tag}-metrics.md", markdown(rows, means, params, pictures)
    )
    cells = "; ".join(
        f"{LABELS[m]} AUC {means['all'][m]['auc']:.3f} IoU {means['all'][m]['iou']:.3f}"
        for m in METHODS
    )
    print(f"{len(rows)} models: {cells} ({params['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

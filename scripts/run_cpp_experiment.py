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

On a relief set (``make_pattern_dataset.py --relief``: no colour, ``meta.json`` kind
``relief``) the methods are edgeLBP on the relief signal (``edgelbp.signals.relief``, fit,
scale and low-pass ``--fit``/``--scale``/``--smoothing`` or, with ``--select``, chosen first on
half the shapes among ``--fits`` x ``--scales`` x ``--smoothings``), its codes counted at the
quiet vertices as ``describe`` counts them (``edgelbp.signals.quiet_vertices``, energy ball and
fraction kept ``--pool-scale``/``--pool-keep`` or, with ``--select``, chosen next on the same
half among ``--pool-scales`` x ``--pool-keeps``) and at every vertex, edgeLBP on the shape
index and on the mean curvature, meshLBP on the relief signal, and 16-bin histograms of the
relief signal and of the shape index; R_max is the set's (7 edges). Besides the report on all
models it writes one on the held-out half of the shapes (``test-half/``) and one per feature
width x amplitude (``level-*/``); ``--picture`` renders ``relief-meshes.png``.

Usage::

    python scripts/run_cpp_experiment.py data/cpp-small -o report/cpp-small
    python scripts/run_cpp_experiment.py data/relief -o report/relief --select --picture
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from edgelbp._files import atomic_save_npz, atomic_write_bytes, atomic_write_text  # noqa: E402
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


# --- relief sets (make_pattern_dataset.py --relief): no colour, signals of the geometry -------

#: Relief-signal candidates of the held-out choice: fits of edgelbp.signals.relief crossed with
#: scales (in units of R_max) and low-pass radii (in units of the scale; 0: unsmoothed).
RELIEF_CANDIDATE_FITS = ("quadric", "plane", "normal")
RELIEF_CANDIDATE_SCALES = (0.5, 1.0)
RELIEF_CANDIDATE_SMOOTHINGS = (0.0,)
#: Pool candidates of the held-out choice (edgelbp.signals.quiet_vertices): the energy's ball
#: in units of R_max crossed with the fraction kept (1: every vertex).
POOL_CANDIDATE_SCALES = (1.0, 1.5, 2.0, 3.0)
POOL_CANDIDATE_KEEPS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0)
#: ... with the radii (fractions of R_max) and the codes of the descriptor.
RELIEF_CANDIDATE_RADII = ((1.0,), (0.5, 1.0))
RELIEF_CANDIDATE_CODES = ("sum", "riu2")


def relief_key(fit: str, scale: float, smoothing: float) -> str:
    """Name of a candidate: ``'<fit>@<scale>'``, with ``'~<smoothing>'`` when smoothed."""
    return f"{fit}@{scale:g}" + (f"~{smoothing:g}" if smoothing else "")


def parse_relief_key(key: str) -> dict:
    """The fit, scale and smoothing of a candidate name (:func:`relief_key`)."""
    fit, rest = key.split("@")
    scale, _, smoothing = rest.partition("~")
    return {"fit": fit, "scale": float(scale), "smoothing": float(smoothing or 0.0)}


def relief_candidates(
    v: np.ndarray,
    f: np.ndarray,
    radius: float,
    scales,
    fits=RELIEF_CANDIDATE_FITS,
    smoothings=RELIEF_CANDIDATE_SMOOTHINGS,
) -> dict:
    """Every candidate relief signal of one mesh: :func:`relief_key` -> (n,) values, each
    what ``edgelbp.signals.relief`` gives for it (the fits computed once per scale)."""
    from edgelbp.signals import RELIEF_FITS, ball_mean, relief_fits

    out = {}
    for s in scales:
        columns = relief_fits(v, f, scale=s * radius)
        for fit in fits:
            h = columns[:, RELIEF_FITS[fit]].copy()
            for sm in smoothings:
                out[relief_key(fit, s, sm)] = ball_mean(v, f, h, sm * s * radius) if sm else h
    return out


def _edgelbp(v, f, h, radius, args, signal):
    params = {"radius": radius, "rings": args.rings, "samples": args.samples, "h": h}
    return get_method("edgelbp").describe(v, f, None, params, signal=signal)


def quiet_masks(v, f, h, radius, admissible, scales, keeps) -> dict:
    """(scale, keep) -> :func:`edgelbp.signals.quiet_vertices` of ``h`` among ``admissible``
    for every candidate, the energy computed once per scale (its own rule, ``quietest``)."""
    from edgelbp.signals import ball_mean, quietest

    out = {}
    for s in scales:
        energy = ball_mean(v, f, h * h, s * radius)
        for k in keeps:
            out[(s, k)] = quietest(energy, k, admissible)
    return out


def _pick_by_map(feats: dict, classes: np.ndarray) -> tuple[dict, object]:
    """NN, first tier and mAP of each candidate's features, and the candidate with the best
    mAP (NN breaks ties)."""
    from edgelbp.methods import feature_distance_matrix
    from edgelbp.retrieval import evaluate

    table = {}
    for key, rows in feats.items():
        m = evaluate(feature_distance_matrix(np.stack(rows)), classes)
        table[key] = {"nn": m.nn, "first_tier": m.first_tier, "map": m.map}
    return table, max(table, key=lambda k: (table[k]["map"], table[k]["nn"]))


def _write_selection(args, stem: str, result: dict, lines: list[str]) -> None:
    """``<stem>.json`` and ``<stem>.md`` of a held-out choice, in the report folder."""
    args.output.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.output / f"{stem}.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(args.output / f"{stem}.md", "\n".join(lines) + "\n")
    if not args.quiet:
        print("\n".join(lines))


def relief_radii_results(v, f, h, radius, fractions, args) -> dict:
    """edge_lbp of ``h`` at each fraction of R_max (1.0 included): fraction -> result."""
    from edgelbp import edge_lbp

    return {
        fr: edge_lbp(v, f, h, fr * radius, rings=args.rings, samples=args.samples)
        for fr in sorted({1.0, *fractions})
    }


def relief_descriptor(results: dict, mask, radii, codes: str, samples: int) -> np.ndarray:
    """The histograms of the radii (fractions of R_max, smallest first) stacked, each counting
    the vertices of ``mask`` admissible at its radius, as ``describe(radius=[...], pool=...)``
    does."""
    from edgelbp.descriptor import histogram_matrix

    return np.vstack(
        [
            histogram_matrix(r.values, r.admissible & mask, samples, codes, r.transitions)
            for r in (results[fr] for fr in sorted(radii))
        ]
    )


def select_pool(args, names, labels, meta, radius, signal: dict) -> dict:
    """Choose the relief descriptor on the pick half of the shapes by mAP (NN breaks ties),
    on the chosen relief ``signal``: where it pools (``quiet_vertices``' scale and keep),
    with its radii (fractions of R_max) and codes."""
    from tqdm import tqdm

    from edgelbp.signals import relief

    pick, test, shapes = _shape_halves(names, meta)
    chosen_names = [n for n, s in zip(names, shapes, strict=True) if s in pick]
    fractions = {fr for radii in RELIEF_CANDIDATE_RADII for fr in radii}
    feats: dict[tuple, list[np.ndarray]] = {}
    for name in tqdm(chosen_names, desc="pools", disable=args.quiet):
        mesh = load_mesh(args.data / "models" / f"{name}.ply", name=name)
        v, f = mesh.vertices, mesh.faces
        h = relief(v, f, scale=signal["scale"] * radius, fit=signal["fit"],
                   smoothing=signal["smoothing"])  # fmt: skip
        results = relief_radii_results(v, f, h, radius, fractions, args)
        admissible = results[1.0].admissible
        masks = quiet_masks(v, f, h, radius, admissible, args.pool_scales, args.pool_keeps)
        for (sc, k), mask in masks.items():
            for radii in RELIEF_CANDIDATE_RADII:
                for codes in RELIEF_CANDIDATE_CODES:
                    feats.setdefault((sc, k, radii, codes), []).append(
                        relief_descriptor(results, mask, radii, codes, args.samples)
                    )
    classes = np.array([labels[n] for n in chosen_names])
    table, chosen = _pick_by_map(feats, classes)
    lines = [
        f"# Relief descriptor picked on half the shapes: {args.data.name} ({len(names)} models)",
        "",
        f"edgeLBP with R_max = {radius:.4g} on the relief signal {relief_key(**signal)}, its "
        "codes counted at the vertices of `edgelbp.signals.quiet_vertices`: the `keep` "
        "fraction of the vertices admissible at R_max whose relief energy (ball mean of h^2) "
        "over a ball of `scale` x R_max is lowest (keep 1: every vertex), at the radii given "
        "as fractions of R_max (their histograms stacked), with the paper's or riu2 codes. "
        f"Pick half: {', '.join(pick)} ({len(chosen_names)} models); test half, not "
        f"described here: {', '.join(test)}. Picked by mAP on the pick half (NN breaks ties).",
        "",
        "| scale (R_max) | keep | radii (R_max) | codes | NN | FT | mAP |",
        "|---|---|---|---|---|---|---|",
    ]
    for (sc, k, radii, codes), row in table.items():
        cells = [f"{row[m]:.3f}" for m in ("nn", "first_tier", "map")]
        mark = " (picked)" if (sc, k, radii, codes) == chosen else ""
        radii_text = " + ".join(f"{fr:g}" for fr in radii)
        lines.append(
            f"| {sc:g} | {k:g} | {radii_text} | {codes}{mark} | " + " | ".join(cells) + " |"
        )
    result = {
        "candidates": [
            {"scale": sc, "keep": k, "radii": list(radii), "codes": codes, **row}
            for (sc, k, radii, codes), row in table.items()
        ],
        "chosen": {
            "scale": chosen[0], "keep": chosen[1], "radii": list(chosen[2]), "codes": chosen[3]
        },
    }  # fmt: skip
    _write_selection(args, "pool-selection", result, lines)
    return result["chosen"]


def _shape_halves(names: list[str], meta: dict) -> tuple[list[str], list[str], np.ndarray]:
    from select_radius import split_shapes

    pick, test = split_shapes(meta["models"])
    shape_of = {m["name"]: m["shape"] for m in meta["models"]}
    return pick, test, np.array([shape_of[n] for n in names])


def select_relief(args: argparse.Namespace, names, labels, meta, radius) -> dict:
    """Choose the relief signal (fit and scale) on the pick half of the shapes by mAP (NN
    breaks ties), as select_radius.py chose R_max; the test half is left for the table."""
    from tqdm import tqdm

    pick, test, shapes = _shape_halves(names, meta)
    if len(pick) < 2:
        raise SystemExit(
            "--select needs at least four shapes (two per half): each half must hold two "
            "models of a class"
        )
    # Only the pick half is described: the test half stays unseen until the final table.
    chosen_names = [n for n, s in zip(names, shapes, strict=True) if s in pick]
    feats: dict[str, list[np.ndarray]] = {}
    for name in tqdm(chosen_names, desc="candidates", disable=args.quiet):
        mesh = load_mesh(args.data / "models" / f"{name}.ply", name=name)
        signals = relief_candidates(
            mesh.vertices, mesh.faces, radius, args.scales, args.fits, args.smoothings
        )
        for key, h in signals.items():
            feats.setdefault(key, []).append(
                _edgelbp(mesh.vertices, mesh.faces, h, radius, args, key)
            )
    classes = np.array([labels[n] for n in chosen_names])
    table, chosen = _pick_by_map(feats, classes)
    lines = [
        f"# Relief signal picked on half the shapes: {args.data.name} ({len(names)} models)",
        "",
        f"edgeLBP at R_max = {radius:.4g} ({args.rings} rings, {args.samples} samples) on "
        "each candidate of `edgelbp.signals.relief` (fit @ scale in units of R_max ~ low-pass "
        "radius in units of the scale). Pick half: "
        f"{', '.join(pick)} ({len(chosen_names)} models); test half, not described here: "
        f"{', '.join(test)}. Picked by mAP on the pick half (NN breaks ties).",
        "",
        "| fit @ scale ~ smoothing | NN | FT | mAP |",
        "|---|---|---|---|",
    ]
    for key, row in table.items():
        cells = [f"{row[m]:.3f}" for m in ("nn", "first_tier", "map")]
        mark = " (picked)" if key == chosen else ""
        lines.append(f"| {key}{mark} | " + " | ".join(cells) + " |")
    result = {
        "data": str(args.data),
        "radius": radius,
        "pick_shapes": pick,
        "test_shapes": test,
        "candidates": table,
        "chosen": parse_relief_key(chosen),
    }
    _write_selection(args, "selection", result, lines)
    return result["chosen"]


def relief_picture(folder: Path, names: list[str], out: Path, signal: dict, radius: float):
    """A few relief meshes side by side, coloured by the relief signal (blue low, red high),
    rendered offscreen with edgelbp.viz (lit)."""
    from matplotlib import colormaps
    from PIL import Image

    from edgelbp.signals import relief
    from edgelbp.viz.render import render_scene
    from edgelbp.viz.scene import Scene, mesh_shape, view_direction

    tiles = []
    for name in names:
        mesh = load_mesh(folder / "models" / f"{name}.ply", name=name)
        v, f = mesh.vertices, mesh.faces
        h = relief(
            v, f, scale=signal["scale"] * radius, fit=signal["fit"], smoothing=signal["smoothing"]
        )
        lo, hi = np.percentile(h, [2, 98])
        rgb = colormaps["coolwarm"](np.clip((h - lo) / max(hi - lo, 1e-12), 0, 1))[:, :3]
        shape = mesh_shape(v, f, rgb)
        direction, up = view_direction(v, shape.normals)
        scene = Scene({"mesh": shape}, v, direction, up, title=name, info={"name": name})
        tiles.append(render_scene(scene, (360, 300), shading="lit").image)
    image = np.concatenate(tiles, axis=1)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", optimize=True)
    atomic_write_bytes(out, buffer.getvalue())


def run_relief(args: argparse.Namespace, names, labels, meta) -> int:
    """The relief table: edgeLBP on the relief signal (at its quiet vertices, as ``describe``
    pools it, and at every vertex), the shape index and the mean curvature, meshLBP and 16-bin
    histograms of the relief signal and of the shape index (meshLBP and the shape index's also
    at the quiet vertices)."""
    from dataclasses import replace

    from tqdm import tqdm

    from edgelbp.baselines.histograms import lightness_histogram
    from edgelbp.baselines.meshlbp import histogram as meshlbp_histogram
    from edgelbp.baselines.meshlbp import mesh_lbp
    from edgelbp.signals import (
        QUIET_KEEP,
        QUIET_SCALE,
        RELIEF_FIT,
        RELIEF_FITS,
        RELIEF_SCALE,
        RELIEF_SMOOTHING,
        mean_curvature,
        quiet_vertices,
        relief,
        shape_index,
    )

    radius = args.radius if args.radius is not None else float(meta["radius"])
    if args.select:
        chosen = select_relief(args, names, labels, meta, radius)
    else:
        chosen = {
            "fit": args.fit or RELIEF_FIT,
            "scale": args.scale if args.scale is not None else RELIEF_SCALE,
            "smoothing": args.smoothing if args.smoothing is not None else RELIEF_SMOOTHING,
        }
    fit, scale, smoothing = chosen["fit"], chosen["scale"], chosen["smoothing"]
    if fit not in RELIEF_FITS:
        raise SystemExit(f"--fit must be one of {', '.join(RELIEF_FITS)}")
    if args.select:
        pool = select_pool(args, names, labels, meta, radius, chosen)
    else:
        pool = {
            "scale": args.pool_scale if args.pool_scale is not None else QUIET_SCALE,
            "keep": args.pool_keep if args.pool_keep is not None else QUIET_KEEP,
            "radii": sorted(args.relief_radii),
            "codes": args.relief_codes,
        }
    mp = {"rings": args.meshlbp_rings, "samples": args.meshlbp_samples}
    feats: dict[str, list[np.ndarray]] = {}
    reliefs: list[np.ndarray] = []
    seconds: dict[str, float] = {}
    counts = []

    def timed(key, fn, *a, **kw):
        t0 = time.perf_counter()
        feats.setdefault(key, []).append(fn(*a, **kw))
        seconds[key] = seconds.get(key, 0.0) + time.perf_counter() - t0

    meshlbp = get_method("meshlbp")
    for name in tqdm(names, desc="describe", disable=args.quiet):
        mesh = load_mesh(args.data / "models" / f"{name}.ply", name=name)
        v, f = mesh.vertices, mesh.faces
        counts.append(len(v))
        t0 = time.perf_counter()
        h = relief(v, f, scale=scale * radius, fit=fit, smoothing=smoothing)
        seconds["relief signal"] = seconds.get("relief signal", 0.0) + time.perf_counter() - t0
        si = shape_index(v, f)
        reliefs.append(h)
        # describe(signal='relief') pools the quiet vertices (pool='quiet'); the pools and
        # radii here from one kernel run a radius, as describe counts them
        # (tests/test_pooling.py).
        t0 = time.perf_counter()
        results = relief_radii_results(v, f, h, radius, pool["radii"], args)
        res = results[1.0]
        quiet = quiet_vertices(
            v, f, h, radius, scale=pool["scale"], keep=pool["keep"], among=res.admissible
        )
        feats.setdefault("edgeLBP relief", []).append(
            relief_descriptor(results, quiet, pool["radii"], pool["codes"], args.samples)
        )
        feats.setdefault("edgeLBP relief, R_max alone", []).append(
            relief_descriptor(results, quiet, (1.0,), "sum", args.samples)
        )
        feats.setdefault("edgeLBP relief, every vertex", []).append(
            relief_descriptor(results, res.admissible, (1.0,), "sum", args.samples)
        )
        seconds["edgeLBP relief"] = seconds.get("edgeLBP relief", 0.0) + time.perf_counter() - t0
        timed("edgeLBP shape_index", _edgelbp, v, f, si, radius, args, "shape_index")
        mc = mean_curvature(v, f)
        timed("edgeLBP mean_curvature", _edgelbp, v, f, mc, radius, args, "mean_curvature")
        timed("meshLBP relief", meshlbp.describe, v, f, None, mp, h=h)
        timed("Hist shape_index", lightness_histogram, si, 16, (-1.0, 1.0))
        # The same pool for the baselines, to tell the pooling's gain from the rings': meshLBP
        # on its facets with at least two quiet corners, the histogram on the quiet vertices.
        facets = mesh_lbp(v, f, h, **mp)
        facets = replace(facets, admissible=facets.admissible & (quiet[f].sum(axis=1) >= 2))
        feats.setdefault("meshLBP relief, quiet facets", []).append(meshlbp_histogram(facets))
        feats.setdefault("Hist shape_index, quiet vertices", []).append(
            lightness_histogram(si[quiet], 16, (-1.0, 1.0))
        )
    # The relief histogram's bins span the collection's 1st-99th percentiles (one range for
    # every model, as Hist2's [0, 100]; the values beyond go to the end bins).
    lo, hi = np.percentile(np.concatenate(reliefs), [1, 99])
    feats["Hist relief"] = [lightness_histogram(h, 16, (lo, hi)) for h in reliefs]
    stacks = {k: np.stack(v) for k, v in feats.items()}
    order = [
        "edgeLBP relief", "edgeLBP relief, R_max alone", "edgeLBP relief, every vertex",
        "edgeLBP shape_index",
        "edgeLBP mean_curvature", "meshLBP relief", "meshLBP relief, quiet facets", "Hist relief",
        "Hist shape_index", "Hist shape_index, quiet vertices",
    ]  # fmt: skip
    stacks = {k: stacks[k] for k in order}
    info = {
        "data": str(args.data),
        "n_models": len(names),
        "vertices": {"min": min(counts), "max": max(counts), "mean": float(np.mean(counts))},
        "relief": {
            "fit": fit,
            "scale_rmax": scale,
            "scale": scale * radius,
            "smoothing": smoothing,
        },
        "pool": pool,
        "edgelbp": {"radius": radius, "rings": args.rings, "samples": args.samples},
        "meshlbp": mp,
        "histogram_range_relief": [float(lo), float(hi)],
        "describe_seconds": {k: round(s, 2) for k, s in seconds.items()},
        "dataset": {k: v for k, v in meta.items() if k != "models"},
    }
    args.output.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.output / "descriptors.json", json.dumps(info, indent=2) + "\n")
    title = f"Relief-pattern retrieval: {args.data.name} ({len(names)} models)"
    _, test, shapes = _shape_halves(names, meta)
    parts = {"": np.ones(len(names), bool), "test-half": np.isin(shapes, test)}
    # One report per level too (feature width x amplitude): how the methods fare as the
    # pattern gets finer or shallower.
    level_of = {
        m["name"]: f"w{m['width_edges']:g}a{m['amplitude_edges']:g}" for m in meta["models"]
    }
    levels = np.array([level_of[n] for n in names])
    parts.update({f"level-{lv}": levels == lv for lv in sorted(set(levels))})
    for part, mask in parts.items():
        sub = [n for n, keep in zip(names, mask, strict=True) if keep]
        if part and min(Counter(labels[n] for n in sub).values()) < 2:
            continue  # a class with one model there: no retrieval to score (tiny sets)
        out = args.output / part if part else args.output
        out.mkdir(parents=True, exist_ok=True)
        atomic_save_npz(
            out / "descriptors.npz",
            {"names": np.array(sub), **{k: s[mask] for k, s in stacks.items()}},
        )
        atomic_write_text(
            out / "labels.csv", "name,class\n" + "".join(f"{n},{labels[n]}\n" for n in sub)
        )
        evaluate_collection(
            out / "descriptors.npz",
            out / "labels.csv",
            out,
            title=title + (f", {part}" if part else ""),
            extra={"run": info},
        )
    if args.picture:
        # One model of each of the first four classes, each on another shape, finest level.
        shown = []
        for cls in list(dict.fromkeys(labels[n] for n in names))[:4]:
            shape = meta["shapes"][len(shown) % len(meta["shapes"])]
            shown += [n for n in names if labels[n] == cls and f"__{shape}__" in n][:1]
        relief_picture(args.data, shown, args.output / "relief-meshes.png", chosen, radius)
    if not args.quiet:
        print((args.output / "metrics.md").read_text())
        print(", ".join(f"{k} {s:.0f} s" for k, s in seconds.items()))
    return 0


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
    parser.add_argument(
        "--select",
        action="store_true",
        help="relief sets: choose the relief fit, scale and low-pass on half the shapes first",
    )
    parser.add_argument(
        "--fit", default=None, help="relief sets: the relief fit (default RELIEF_FIT)"
    )
    parser.add_argument(
        "--scale", type=float, default=None, help="relief sets: scale in units of R_max"
    )
    parser.add_argument(
        "--smoothing",
        type=float,
        default=None,
        help="relief sets: low-pass radius in units of the scale (default RELIEF_SMOOTHING)",
    )
    parser.add_argument(
        "--pool-scale",
        type=float,
        default=None,
        help="relief sets: the quiet pool's energy ball in units of R_max (default QUIET_SCALE)",
    )
    parser.add_argument(
        "--pool-keep",
        type=float,
        default=None,
        help="relief sets: the fraction the quiet pool keeps (default QUIET_KEEP)",
    )
    parser.add_argument(
        "--relief-radii",
        nargs="+",
        type=float,
        default=[0.5, 1.0],
        help="relief sets: the descriptor's radii as fractions of R_max (default 0.5 1, the "
        "held-out choice of --select on the 72-model set at the issue's resolution)",
    )
    parser.add_argument(
        "--relief-codes",
        default="sum",
        choices=("sum", "riu2"),
        help="relief sets: the descriptor's codes (default sum)",
    )
    for flag, kind, default, what in (
        ("--fits", str, RELIEF_CANDIDATE_FITS, "fits"),
        ("--scales", float, RELIEF_CANDIDATE_SCALES, "scales in units of R_max"),
        ("--smoothings", float, RELIEF_CANDIDATE_SMOOTHINGS, "low-pass radii (x the scale)"),
        ("--pool-scales", float, POOL_CANDIDATE_SCALES, "pool energy balls (x R_max)"),
        ("--pool-keeps", float, POOL_CANDIDATE_KEEPS, "pool fractions kept"),
    ):
        parser.add_argument(
            flag,
            nargs="+",
            type=kind,
            default=list(default),
            choices=RELIEF_CANDIDATE_FITS if flag == "--fits" else None,
            help=f"relief sets, --select: candidate {what}",
        )
    parser.add_argument(
        "--picture",
        action="store_true",
        help="relief sets: also render relief-meshes.png (a few models coloured by the signal)",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    names, labels, meta = read_dataset(args.data)
    if meta.get("kind") == "relief":
        if any(s <= 0 for s in args.scales) or (args.scale is not None and args.scale <= 0):
            parser.error("--scale and --scales must be positive (in units of R_max)")
        smoothings = [*args.smoothings, *([] if args.smoothing is None else [args.smoothing])]
        if any(not np.isfinite(s) or s < 0 for s in smoothings):
            parser.error("--smoothing and --smoothings must be finite and >= 0")
        scales = [*args.pool_scales, *([] if args.pool_scale is None else [args.pool_scale])]
        keeps = [*args.pool_keeps, *([] if args.pool_keep is None else [args.pool_keep])]
        if any(not s > 0 for s in scales) or any(not 0 < k <= 1 for k in keeps):
            parser.error("--pool-scale(s) must be > 0 and --pool-keep(s) in (0, 1]")
        if any(not 0 < fr <= 1 for fr in args.relief_radii) or 1.0 not in args.relief_radii:
            parser.error("--relief-radii are fractions of R_max in (0, 1], 1 among them")
        return run_relief(args, names, labels, meta)
    if (
        args.select
        or args.picture
        or args.fit
        or args.scale is not None
        or args.smoothing is not None
        or args.pool_scale is not None
        or args.pool_keep is not None
    ):
        parser.error(
            "--select, --picture, --fit, --scale, --smoothing, --pool-scale and --pool-keep "
            "apply to relief sets only"
        )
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
    from _script import run

    run(main)

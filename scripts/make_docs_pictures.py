#!/usr/bin/env python3
"""Render the README's example pictures into ``docs/`` (small PNGs, well under 200 KB each).

- ``docs/codes.png``: PyMeshLab's textured bunny with a black-and-white checker pattern,
  coloured by the edgeLBP code of its largest ring (grey: not admissible, near its holes);
- ``docs/rings.png``: the five rings of one vertex, the 15 samples of each coloured by their
  bit, the start points in red (the paper's figure of concentric rings);
- ``docs/field.png``: arrows from every admissible vertex toward its start point, on a detail of
  the bunny and of two simplified copies (40% and 20% of its vertices: the paper's 40K, 16K,
  8K), the paper's figure of ring stability;
- ``docs/retrieval.png``: the report's plots (precision-recall curves, confusion matrix, tier
  image) for a small collection of generated patterns on generated shapes: edgeLBP, meshLBP
  and Hist2;
- ``docs/robustness.png``: edgeLBP and meshLBP distances between some of those models and
  their simplified copies, normalised by the largest distance among the models, per
  resolution.

Usage::

    python scripts/make_docs_pictures.py            # writes docs/*.png (replacing them)
    python scripts/make_docs_pictures.py -o /tmp/pictures
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from edgelbp.errors import NoAdmissibleVertexError  # noqa: E402
from edgelbp.io import compute_codes, load_mesh  # noqa: E402
from edgelbp.mesh import mean_edge_length  # noqa: E402
from edgelbp.rings import edge_lbp, ring_geometry  # noqa: E402
from edgelbp.viz import plots, render  # noqa: E402
from edgelbp.viz.cli import default_vertex  # noqa: E402

SIZE = (480, 360)
FIELD_SIZE = (720, 300)
PERIOD = 3.0  # of the checker on the bunny (model units; the bunny is ~15 units across)


def checker(v: np.ndarray, period: float, phase: float = 0.3) -> np.ndarray:
    """A 3-D checkerboard: dark and light cells of side ``period / 2``."""
    waves = np.sin(2 * np.pi * (v + phase) / period)
    return waves.prod(axis=1) > 0


def grey_colors(light: np.ndarray) -> np.ndarray:
    g = np.where(light, 0.92, 0.08)
    return np.column_stack([g, g, g, np.ones(len(g))])


def bunny() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import pymeshlab

    path = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny10k_textured.obj"
    mesh = load_mesh(path)
    return mesh.vertices, mesh.faces, grey_colors(checker(mesh.vertices, PERIOD))


def pattern_collection() -> tuple[list, np.ndarray]:
    """3 patterns x 5 shapes of ~1-3K vertices, black and white, with their classes."""
    from edgelbp.synthetic import cylinder, icosphere, torus

    shapes = {
        "sphere": icosphere(4, 1.0),
        "torus": torus(1.0, 0.45, 70, 30),
        "tube": cylinder(0.6, 2.0, 60, 40, capped=True),
        "egg": (icosphere(4, 1.0)[0] * [1.0, 1.0, 1.4], icosphere(4, 1.0)[1]),
        "bean": (icosphere(4, 1.0)[0] * [1.3, 0.8, 1.0], icosphere(4, 1.0)[1]),
    }
    period = 0.6

    def stripes(v: np.ndarray) -> np.ndarray:
        return np.sin(2 * np.pi * v[:, 0] / period) > 0

    def dots(v: np.ndarray) -> np.ndarray:
        return np.cos(2 * np.pi * v / period).sum(axis=1) > 1.2

    patterns = {"stripes": stripes, "checker": lambda v: checker(v, period, 0.1), "dots": dots}
    models, labels = [], []
    for pattern, paint in patterns.items():
        for v, f in shapes.values():
            models.append((v, f, grey_colors(paint(v))))
            labels.append(pattern)
    return models, np.array(labels)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).parents[1] / "docs")
    args = parser.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    written = []

    v, f, colors = bunny()
    radius = 4 * mean_edge_length(v, f)
    from edgelbp.io import MeshData

    mesh = MeshData(v, f, colors=colors, name="bunny")
    result = compute_codes(mesh, radius=radius).result

    picture = render.render_codes(v, f, result, size=SIZE)
    written.append(picture.save(args.output / "codes.png", force=True))

    h = 100.0 * (colors[:, 0] > 0.5)
    vertex = default_vertex(result, v, f)
    geometry = ring_geometry(v, f, h, vertex, radius)
    picture = render.render_rings(v, f, geometry, colors, size=SIZE)
    written.append(picture.save(args.output / "rings.png", force=True))

    meshes, results = [(v, f, colors)], [result]
    for fraction in (0.4, 0.2):
        sv, sf, sc = render.simplify(v, f, colors, int(round(fraction * len(v))))
        meshes.append((sv, sf, sc))
        results.append(edge_lbp(sv, sf, 100.0 * (sc[:, 0] > 0.5), radius))
    picture = render.render_field(
        meshes, results, size=FIELD_SIZE, centre=v[vertex], detail=3 * radius
    )
    written.append(picture.save(args.output / "field.png", force=True))

    # The report's plots, on a small generated collection.
    from edgelbp.methods import get_method
    from edgelbp.retrieval import evaluate

    models, labels = pattern_collection()
    methods = {"edgelbp": {"radius": 0.15}, "meshlbp": {}, "hist2": {}}
    features = {
        name: [get_method(name).describe(mv, mf, mc, params) for mv, mf, mc in models]
        for name, params in methods.items()
    }
    distances = {name: get_method(name).distance_matrix(feats) for name, feats in features.items()}
    metrics = {name: evaluate(d, labels) for name, d in distances.items()}
    fig = plots.new_figure(9.6, 3.3, layout="constrained")
    grid = fig.add_gridspec(1, 3)
    plots.plot_pr_curves(metrics, ax=fig.add_subplot(grid[0]), title="precision-recall")
    plots.plot_confusion(metrics["edgelbp"], ax=fig.add_subplot(grid[1]), title="edgeLBP: NN")
    plots.plot_tier_image(
        distances["edgelbp"], labels, ax=fig.add_subplot(grid[2]), title="edgeLBP: tiers"
    )
    written.append(plots.save_figure(fig, args.output / "retrieval.png", dpi=80))

    levels = (0.6, 0.45, 0.3)
    normalised = {}
    for name, params in methods.items():
        if name == "hist2":
            continue
        method = get_method(name)
        d0 = distances[name]
        scale = float(d0[~np.eye(len(d0), dtype=bool)].max())
        rows = []
        for (mv, mf, mc), x0 in zip(models[::3], features[name][::3], strict=True):
            row = []
            for level in levels:
                sv, sf, sc = render.simplify(mv, mf, mc, int(round(level * len(mv))))
                try:
                    x = method.describe(sv, sf, sc, params)
                except NoAdmissibleVertexError:  # meshLBP's 7 rings on a coarse copy
                    row.append(np.nan)
                    continue
                row.append(method.distance(x0, x) / scale)
            rows.append(row)
        normalised[name] = np.array(rows)
    labels_levels = [f"{int(100 * x)}%" for x in levels]
    fig = plots.plot_robustness(labels_levels, normalised, title="robustness to resampling")
    written.append(plots.save_figure(fig, args.output / "robustness.png", dpi=80))

    for path in written:
        print(f"{path}  {path.stat().st_size / 1024:.0f} KB")
    print(f"done in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

#!/usr/bin/env python3
"""Cost of localisation's pooling (edgelbp.locate) against edge_lbp itself.

On a 100K-vertex torus (noisy stripes, R_max = 6 mean edge lengths), best of a few rounds with
the steps alternating in one process: ``edge_lbp``, then the window pooling
(:func:`edgelbp.locate.pool_windows`), the distances to a query
(:func:`edgelbp.locate.window_distance`) and the default rule's two-model score
(:func:`edgelbp.locate.background_score`, its reassignments included) at window = 2, 3 and
4 x R_max. The target is pooling + distances + score at most 3x ``edge_lbp`` at window =
2 R_max, i.e. the whole of ``locate`` at most 4x ``edge_lbp``. Prints the CPU model (lscpu)
and Numba's threading layer and thread count.

Usage::

    python scripts/bench_locate.py [--vertices 100000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def cpu_model() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown CPU"


def main() -> None:
    import numba

    import edgelbp
    from edgelbp.locate import background_score, pool_windows, window_distance
    from edgelbp.synthetic import torus

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    n_minor = 100
    v, f = torus(1.0, 0.35, max(8, args.vertices // n_minor), n_minor)
    rng = np.random.default_rng(0)
    h = 50 + 40 * np.sin(v[:, 0] * 40) + rng.normal(0, 5, len(v))
    topo = edgelbp.topology(v, f)
    radius = 6 * edgelbp.mean_edge_length(v, f)
    query = edgelbp.describe(v, f, h=h, radius=radius)
    codes = edgelbp.edge_lbp(topo, None, h, radius)  # compiles
    factors = (2.0, 3.0, 4.0)
    best = {"edge_lbp": np.inf} | {k: np.inf for k in factors}
    sizes = {}
    for _ in range(args.rounds):
        t = time.perf_counter()
        codes = edgelbp.edge_lbp(topo, None, h, radius)
        best["edge_lbp"] = min(best["edge_lbp"], time.perf_counter() - t)
        for k in factors:
            t = time.perf_counter()
            counts, n_in = pool_windows(topo, None, codes.values, codes.admissible, 16, k * radius)
            d = window_distance(counts, n_in, query, "bhattacharyya", 64)
            background_score(
                counts, n_in, codes.values, codes.admissible, query, "bhattacharyya", 64, d
            )
            best[k] = min(best[k], time.perf_counter() - t)
            sizes[k] = float(n_in.mean())
    layer = numba.threading_layer()
    print(f"CPU: {cpu_model()}; numba {numba.__version__}, {layer} layer, "
          f"{numba.get_num_threads()} threads")  # fmt: skip
    print(f"{len(v):,}-vertex torus, R_max = {radius:.4g} (6 mean edges), best of {args.rounds}")
    print(f"  edge_lbp                      : {best['edge_lbp']:.3f} s")
    for k in factors:
        ratio = best[k] / best["edge_lbp"]
        print(
            f"  pooling + distances + score, window {k:g} R: {best[k]:.3f} s = {ratio:.2f}x "
            "edge_lbp "
            f"(mean window {sizes[k]:,.0f} vertices)"
        )
    print("  target: pooling + distances + score <= 3x edge_lbp at window 2 R")


if __name__ == "__main__":
    main()

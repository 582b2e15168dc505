#!/usr/bin/env python3
"""Cost of localisation (edgelbp.locate) against edge_lbp itself.

On a 100K-vertex torus (noisy stripes, R_max = 6 mean edge lengths), best of a few rounds with
the steps alternating in one process: ``edge_lbp`` at R_max and at R_max / 2, then the whole
of :func:`edgelbp.locate` with its default query, described at R_max / 2 and R_max
(:func:`edgelbp.locate.query_radii`), and with a one-radius query, at window = 2, 3 and 4 x
R_max, for each region rule of ``--rules`` (default: the default 'cut' and 'background', the
rule it starts from, so that the difference between them is what the cut costs). What locate
adds to its ``edge_lbp`` calls (pooling both radii, the distances, the two-model score's
reassignments, the averaging over the windows and the tones, the cut) is compared with
``edge_lbp`` itself; the target is at most 3x at window = 2 R_max. Prints the CPU model
(lscpu), the load average and Numba's threading layer and thread count.

Usage::

    python scripts/bench_locate.py [--vertices 100000] [--rounds 3] [--rules cut background]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model  # noqa: E402


def main() -> None:
    import os

    import numba

    import edgelbp
    from edgelbp.locate import RULES, query_radii
    from edgelbp.synthetic import torus

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--rules", nargs="+", choices=RULES, default=["cut", "background"])
    args = parser.parse_args()
    n_minor = 100
    v, f = torus(1.0, 0.35, max(8, args.vertices // n_minor), n_minor)
    rng = np.random.default_rng(0)
    h = 50 + 40 * np.sin(v[:, 0] * 40) + rng.normal(0, 5, len(v))
    topo = edgelbp.topology(v, f)
    radius = 6 * edgelbp.mean_edge_length(v, f)
    queries = {
        "two radii": edgelbp.describe(v, f, h=h, radius=query_radii(radius)),
        "one radius": edgelbp.describe(v, f, h=h, radius=radius),
    }
    factors = (2.0, 3.0, 4.0)
    best = {"edge_lbp": np.inf, "edge_lbp half": np.inf}
    cases = [(q, k, rule) for rule in args.rules for q in queries for k in factors]
    best |= {case: np.inf for case in cases}
    sizes = {}
    for step in range(args.rounds + 1):  # the first round compiles and is not counted
        t = time.perf_counter()
        edgelbp.edge_lbp(topo, None, h, radius)
        lap = {"edge_lbp": time.perf_counter() - t}
        t = time.perf_counter()
        edgelbp.edge_lbp(topo, None, h, radius / 2)
        lap["edge_lbp half"] = time.perf_counter() - t
        for name, k, rule in cases:
            t = time.perf_counter()
            res = edgelbp.locate(
                v, f, queries[name], h=h, radius=radius, window=k * radius, rule=rule
            )
            lap[name, k, rule] = time.perf_counter() - t
            sizes[k] = float(res.window_count.mean())
        if step:
            best = {key: min(best[key], lap[key]) for key in best}
    layer = numba.threading_layer()
    print(f"CPU: {cpu_model()}; numba {numba.__version__}, {layer} layer, "
          f"{numba.get_num_threads()} threads; load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    print(f"{len(v):,}-vertex torus, R_max = {radius:.4g} (6 mean edges), best of {args.rounds}")
    print(f"  edge_lbp at R_max       : {best['edge_lbp']:.3f} s")
    print(f"  edge_lbp at R_max / 2   : {best['edge_lbp half']:.3f} s")
    for name, k, rule in cases:
        own = best["edge_lbp"] + (best["edge_lbp half"] if name == "two radii" else 0.0)
        total = best[name, k, rule]
        print(
            f"  locate, rule {rule}, {name}, window {k:g} R: {total:.3f} s "
            f"({total / best['edge_lbp']:.2f}x edge_lbp at R_max); beyond its edge_lbp calls "
            f"{total - own:.3f} s = {(total - own) / own:.2f}x them "
            f"(mean window {sizes[k]:,.0f} vertices)"
        )
    print("  target: what locate adds <= 3x edge_lbp at window 2 R")


if __name__ == "__main__":
    from _script import run

    run(main)

#!/usr/bin/env python3
"""Serial against Dask: time ``describe_collection`` on a pattern dataset, and appending.

Describes every model of a folder written by ``scripts/make_pattern_dataset.py`` (edgeLBP at
``run_cpp_experiment.py``'s parameters: R_max 0.4 of the pattern period, P = 15, N_r = 5, L*)
three ways, each timed from the call to the returned collection:

- serial, in this process (Numba on every core);
- a process pool of 2 (``describe --jobs 2``);
- a ``distributed.LocalCluster`` of 2 worker processes, one thread each, Numba on
  cores / 2 threads each (``describe --dask``); its start-up is timed apart.

``--chunks N`` splits the models into N chunks and runs each chunk the three ways in a
rotating order, so that a shared machine's changing load falls on all three alike. It checks
that the three give bit-identical descriptors, and prints the CPU model (``lscpu``),
Numba's target CPU and threading layer, and the load average before and after (the machine
may be shared). ``--append`` also times appending one model to archives of 10K (and 100K)
random 5 x 16 descriptors, with their file sizes: the cost of rewriting one ``.npz``.

Usage::

    python scripts/bench_describe.py data/cpp-full --chunks 10
    python scripts/bench_describe.py data/cpp-small --append
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model, numba_target  # noqa: E402

from edgelbp.archive import (  # noqa: E402
    DescriptorCollection,
    append_descriptor_collection,
    save_descriptor_collection,
)
from edgelbp.batch import dask_client, describe_collection  # noqa: E402
from edgelbp.descriptor import Descriptor  # noqa: E402


def machine() -> str:
    """CPU model, Numba target and threading layer, cores."""
    import numba

    try:
        layer = numba.threading_layer()  # the one in use, once a parallel kernel has run
    except ValueError:
        layer = f"{numba.config.THREADING_LAYER} (no kernel run yet)"
    return (
        f"{cpu_model()}; {os.cpu_count()} cores; Numba target {numba_target()}, "
        f"threading layer {layer}, {numba.config.NUMBA_NUM_THREADS} threads"
    )


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(label: str, run) -> tuple[float, DescriptorCollection]:
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run()
    seconds = time.perf_counter() - start
    print(f"  {label:<34} {seconds:8.1f} s   ({load()})", flush=True)
    return seconds, result


def same(a: DescriptorCollection, b: DescriptorCollection) -> bool:
    return a.files == b.files and all(
        x.matrix.tobytes() == y.matrix.tobytes() and x.parameters == y.parameters
        for x, y in zip(a.descriptors, b.descriptors, strict=True)
    )


def bench_describe(folder: Path, limit: int | None, chunks: int, pool: bool) -> None:
    meta_path = folder / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    radius = float(meta.get("period", 0.1)) / 2.5  # run_cpp_experiment.py's 0.4 period
    paths = sorted(str(p) for p in (folder / "models").glob("*.ply"))[:limit]
    stems = {Path(p).stem for p in paths}
    vertices = sum(m.get("n_vertices", 0) for m in meta.get("models", []) if m.get("name") in stems)
    print(f"{len(paths)} models of {folder}, {vertices:,} vertices, R_max {radius:g}")
    parameters = {"radius": radius, "rings": 5, "samples": 15, "signal": "lightness"}
    # Kernels compiled (or loaded from the cache) before any timing.
    describe_collection(paths[:1], jobs=1, progress=False, **parameters)
    print(machine())
    start = time.perf_counter()
    with dask_client(None, 2) as (client, threads):
        client.run(lambda: None)
        print(f"  {'LocalCluster start (2 workers)':<34} {time.perf_counter() - start:8.1f} s")
        ways = {
            "serial (this process)": lambda part: describe_collection(
                part, jobs=1, progress=False, **parameters),
            "process pool, --jobs 2": lambda part: describe_collection(
                part, jobs=2, progress=False, **parameters),
            "Dask LocalCluster, 2 workers": lambda part: describe_collection(
                part, client, threads=threads, progress=False, **parameters),
        }  # fmt: skip
        if not pool:
            del ways["process pool, --jobs 2"]
        # On a shared machine the load moves more than the method does: the models go in
        # chunks, each run every way in a rotating order, so the load falls on all of them.
        seconds = dict.fromkeys(ways, 0.0)
        parts: dict[str, list[DescriptorCollection]] = {way: [] for way in ways}
        for c, part in enumerate(np.array_split(np.array(paths), chunks)):
            order = list(ways)[c % len(ways) :] + list(ways)[: c % len(ways)]
            if chunks > 1:
                print(f" chunk {c + 1}/{chunks}: {len(part)} models")
            for way in order:
                t, collection = timed(way, lambda way=way, part=list(part): ways[way](part))
                seconds[way] += t
                parts[way].append(collection)
    serial = parts.pop("serial (this process)")
    t_serial = seconds.pop("serial (this process)")
    print(f"  total: serial {t_serial:.1f} s")
    for way, collections in parts.items():
        print(
            f"  total: {way} {seconds[way]:.1f} s, {seconds[way] / t_serial:.2f} x serial, "
            f"bit-identical to serial: {all(map(same, collections, serial))}"
        )


def random_descriptors(n: int, seed: int) -> list[Descriptor]:
    rng = np.random.default_rng(seed)
    return [
        Descriptor(m, 900, 1000, 0.1, 5, 15, "lightness", 0.5, name=f"r{seed}_{i}")
        for i, m in enumerate(rng.dirichlet(np.ones(16), size=(n, 5)))
    ]


def bench_append(sizes: list[int]) -> None:
    print("append one model to an archive of N random 5 x 16 descriptors (rewrites the .npz)")
    one = random_descriptors(1, seed=1)
    addition = DescriptorCollection(tuple(one), ("new.ply",), ("f" * 64,), {"radius": "0.1"})
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            path = Path(tmp) / f"a{n}.npz"
            save_descriptor_collection(
                path, random_descriptors(n, 0), hashes=[f"{i:064x}" for i in range(n)],
                parameters={"radius": "0.1"},
            )  # fmt: skip
            start = time.perf_counter()
            append_descriptor_collection(path, addition)
            seconds = time.perf_counter() - start
            sizes_mb = ", ".join(
                f"{p.suffix} {p.stat().st_size / 1e6:.1f} MB"
                for p in sorted(Path(tmp).glob(f"a{n}.*"))
            )
            print(f"  N = {n:>7,}: {seconds:6.2f} s ({sizes_mb}; {load()})", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "data", type=Path, nargs="?", help="dataset folder (make_pattern_dataset.py)"
    )
    parser.add_argument("--limit", type=int, default=None, help="the first N models only")
    parser.add_argument(
        "--chunks", type=int, default=1, help="run the ways in turn on N chunks of the models"
    )
    parser.add_argument("--no-pool", action="store_true", help="serial and Dask only")
    parser.add_argument("--append", action="store_true", help="time appending too")
    parser.add_argument("--append-sizes", type=int, nargs="+", default=[10_000, 100_000])
    args = parser.parse_args(argv)
    print(machine())
    print(f"before: {load()}")
    if args.data is not None:
        bench_describe(args.data, args.limit, args.chunks, not args.no_pool)
    if args.append:
        bench_append(args.append_sizes)
    print(f"after: {load()}")
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

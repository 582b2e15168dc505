#!/usr/bin/env python3
"""The nearest-neighbour index (edgelbp.index) against the distance matrix.

For each archive: random descriptors of 5 rings x 16 bins (each ring a Dirichlet(1) draw, i.e.
uniform on the simplex) at 10K, 100K and 1M descriptors, and the real descriptors of a
``describe`` collection (``--real``, e.g. the CPP-like set of make_pattern_dataset.py), it
prints, for the exact index and for HNSW:

- build time, memory (RSS after the build minus before, and the serialised index's size);
- queries per second over a batch of queries, faiss on ``--threads`` threads (default 2);
- recall@10 against the exact ranking; the exact index's own top 10 is checked against
  ``edgelbp.index.brute_force`` and against the stable ranking of ``distance_matrix`` on a
  sample of the queries (brute force in chunks), and then serves as the reference for all;
- the speed-up over the distance matrix (``distance_matrix`` rows of the same queries against the
  whole archive, plus the top-10 selection, at the same thread count).

HNSW is measured at several efSearch values (``--ef``) on one graph. Every figure is printed
with the CPU model (lscpu), the thread count and the machine's load average. The queries are
fresh draws (not archive members); for ``--real``, every model queries the others.

Usage::

    python scripts/bench_index.py                       # 10K, 100K, 1M (long: the 1M HNSW build)
    python scripts/bench_index.py --quick               # 10K only, a few efSearch values
    python scripts/bench_index.py --real report/cpp/archive.npz --sizes
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_locate import cpu_model  # noqa: E402  # scripts/ is on the path of a script

from edgelbp.distances import distance_matrix  # noqa: E402
from edgelbp.index import (  # noqa: E402
    HNSW_EF_CONSTRUCTION,
    HNSW_M,
    DescriptorIndex,
    brute_force,
    require_faiss,
)

K = 10


class Tag:
    """What every figure is printed beside: CPU, threads, load."""

    def __init__(self, threads: int) -> None:
        self.cpu, self.threads = cpu_model(), threads

    def __str__(self) -> str:
        load = os.getloadavg()[0]
        return f"[{self.cpu}, {self.threads} threads, load {load:.1f}]"


def rss() -> int:
    import psutil

    return psutil.Process().memory_info().rss


def recall(found: np.ndarray, truth: np.ndarray) -> float:
    hits = [len(set(a[a >= 0]) & set(b)) for a, b in zip(found, truth, strict=True)]
    return float(np.sum(hits) / truth.size)


def distance_matrix_rate(queries: np.ndarray, archive: np.ndarray, metric: str) -> float:
    """Queries per second of brute force through distance_matrix: the rows, then the top 10."""
    m = max(1, min(len(queries), 20_000_000 // len(archive)))  # at most 160 MB of distances
    start = time.perf_counter()
    d = distance_matrix(queries[:m], metric=metric, others=archive)
    top = np.argpartition(d, K, axis=1)[:, :K] if d.shape[1] > K else np.argsort(d, axis=1)
    np.take_along_axis(d, top, 1).argsort(axis=1)
    return m / (time.perf_counter() - start)


def check_exact(index, queries, archive, metric, sample: int, exclude=None) -> tuple[int, int]:
    """On ``sample`` queries: (agreeing with brute_force bit for bit, agreeing with the stable
    argsort of distance_matrix), each out of ``sample``."""
    res = index.search(queries[:sample], K, exclude=None if exclude is None else exclude[:sample])
    same_bf = same_dm = 0
    step = max(1, 10_000_000 // len(archive))
    for s in range(0, sample, step):
        rows = distance_matrix(queries[s : min(sample, s + step)], metric=metric, others=archive)
        for j, row in enumerate(rows):
            i = s + j
            skip = None if exclude is None else int(exclude[i])
            order, dist = brute_force(queries[i], archive, metric, K, skip)
            same_bf += bool(
                np.array_equal(order, res.indices[i]) and np.array_equal(dist, res.distances[i])
            )
            ranked = np.argsort(row, kind="stable")
            if skip is not None:
                ranked = ranked[ranked != skip]
            same_dm += bool(np.array_equal(ranked[:K], res.indices[i]))
    return same_bf, same_dm


def timed_search(index, queries, exclude=None, **kw) -> tuple[float, object]:
    start = time.perf_counter()
    res = index.search(queries, K, exclude=exclude, **kw)
    return len(queries) / (time.perf_counter() - start), res


def bench(name, archive, queries, metric, args, tag, exclude=None) -> None:
    faiss = require_faiss()
    n = len(archive)
    print(f"\n== {name}: {n:,} descriptors of {archive.shape[1]} x {archive.shape[2]}, {metric}, "
          f"{len(queries):,} queries {tag}", flush=True)  # fmt: skip
    dm_rate = distance_matrix_rate(queries, archive, metric)
    print(f"  distance_matrix brute force: {dm_rate:,.1f} queries/s {tag}", flush=True)

    before = rss()
    start = time.perf_counter()
    exact = DescriptorIndex.build(archive, metric, mode="exact", threads=args.threads)
    built = time.perf_counter() - start
    grown = rss() - before
    size = len(faiss.serialize_index(exact._faiss))
    rate, truth = timed_search(exact, queries, exclude, threads=args.threads)
    sample = min(len(queries), args.sample)
    same_bf, same_dm = check_exact(exact, queries, archive, metric, sample, exclude)
    print(f"  exact: build {built:.2f} s, RSS +{grown / 2**20:,.0f} MiB, index {size / 2**20:,.0f} "
          f"MiB; {rate:,.1f} queries/s = {rate / dm_rate:.1f}x distance_matrix; top {K} equal "
          f"to brute_force on {same_bf}/{sample} sampled queries, to distance_matrix's stable "
          f"ranking on {same_dm}/{sample} {tag}", flush=True)  # fmt: skip
    if args.no_hnsw:
        return
    before = rss()
    start = time.perf_counter()
    hnsw = DescriptorIndex.build(
        archive, metric, mode="hnsw", m=args.m, ef_construction=args.ef_construction,
        threads=args.threads,
    )  # fmt: skip
    built = time.perf_counter() - start
    grown = rss() - before
    size = len(faiss.serialize_index(hnsw._faiss))
    print(f"  hnsw M={args.m} efConstruction={args.ef_construction}: build {built:.1f} s, "
          f"RSS +{grown / 2**20:,.0f} MiB, index {size / 2**20:,.0f} MiB {tag}",
          flush=True)  # fmt: skip
    for ef in args.ef:
        rate, res = timed_search(hnsw, queries, exclude, ef_search=ef, threads=args.threads)
        print(f"    efSearch {ef:>4}: recall@{K} {recall(res.indices, truth.indices):.4f}, "
              f"{rate:,.1f} queries/s = {rate / dm_rate:.1f}x distance_matrix {tag}",
              flush=True)  # fmt: skip
    del hnsw


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--queries", type=int, default=1000, help="queries per batch")
    parser.add_argument("--sample", type=int, default=100, help="queries checked by brute force")
    parser.add_argument("--metric", default="bhattacharyya", choices=("bhattacharyya", "euclidean"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--m", type=int, default=HNSW_M)
    parser.add_argument("--ef-construction", type=int, default=HNSW_EF_CONSTRUCTION)
    parser.add_argument("--ef", type=int, nargs="+", default=[64, 128, 256, 512, 1024])
    parser.add_argument("--real", type=Path, default=None, help="a describe collection .npz")
    parser.add_argument("--no-hnsw", action="store_true", help="the exact index only")
    parser.add_argument("--quick", action="store_true", help="10K descriptors, efSearch 64/256")
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes, args.ef, args.queries, args.sample = [10_000], [64, 256], 300, 30
    tag = Tag(args.threads)
    faiss = require_faiss()
    # numpy's BLAS (distance_matrix) takes its threads from the environment; say what it has.
    print(f"CPU: {tag.cpu}; {os.cpu_count()} logical CPUs; faiss {faiss.__version__} "
          f"({faiss.get_compile_options().strip()}), {args.threads} threads; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; "
          f"load average {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    rng = np.random.default_rng(0)
    queries = rng.dirichlet(np.ones(16), size=(args.queries, 5))
    if args.real is not None:
        from edgelbp.archive import load_descriptor_collection

        real = load_descriptor_collection(args.real).matrices
        n = len(real)
        bench(f"real ({args.real.name})", real, real, args.metric, args, tag, np.arange(n))
    for n in args.sizes:
        archive = np.random.default_rng(n).dirichlet(np.ones(16), size=(n, 5))
        bench("Dirichlet(1)", archive, queries, args.metric, args, tag)
        del archive
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

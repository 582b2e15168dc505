#!/usr/bin/env python3
"""The nearest-neighbour index (edgelbp.index) against the distance matrix, on two kinds of data.

Archives of 5 rings x 16 bins:

- ``dirichlet``: each ring a Dirichlet(1) draw, uniform on the simplex. The hardest case for any
  index: nothing is clustered, and the 75 free dimensions are all used.
- ``fragments`` (``--dataset DIR``, a folder of make_pattern_dataset.py): what an archive of
  many fragments of few decorations looks like. The per-vertex edgeLBP codes of every model are
  computed once (``compute_codes``, ``--radius``; cached in ``DIR/codes-r<radius>.npz``); a
  fragment is a patch grown breadth-first on a model's mesh from a random vertex, of a size
  log-uniform in 500-20,000 vertices (capped by the mesh), and its descriptor the per-ring
  histogram of the codes of its admissible vertices, as ``describe`` pools them. Queries are
  fresh fragments. (Codes near a real cut would see the cut; here they are those of the whole
  model, as for a fragment of an unbroken surface.)
- ``--real PATH``: the descriptors of a ``describe`` collection, each model querying the others.

For each archive and index it prints build time, memory (RSS after the build minus before; the
serialised index's size), queries per second, recall@10 against the exact index (itself checked
against ``edgelbp.index.brute_force`` and the stable ranking of ``distance_matrix`` on a sample),
and the speed-up over ``distance_matrix`` (the rows of the same queries against the archive plus
the top-10 selection). Queries per second are measured two ways:

- batched: all ``--queries`` queries in one ``search`` call, faiss parallelising the batch over
  ``--threads`` OpenMP threads (numpy's BLAS as the environment sets it), as a user retrieving
  many fragments runs it;
- one at a time: ``--single`` queries, one ``search`` call each, on 1 thread (faiss splitting
  one query over threads is slower than 1 thread whenever other jobs hold the cores).

Beside each rate the CPU time it took is given as queries per CPU-second (process time: what
the rate would be on one idle core; other jobs' load does not enter it). Every figure is printed
with the CPU model (lscpu), the faiss version, the thread count and the load average.

Usage::

    python scripts/bench_index.py --quick                       # 10K Dirichlet, a few settings
    python scripts/bench_index.py --data dirichlet --sizes 100000 1000000
    python scripts/bench_index.py --data fragments --dataset data/cpp30k --sizes 1000000
    python scripts/bench_index.py --data fragments --dataset D --index pq:30,60 hnsw:32:100:128
    python scripts/bench_index.py --data fragments dirichlet --dataset D --index auto
    python scripts/bench_index.py --sizes 1000000 --bound --index   # what any index can reach

``--bound`` adds, per archive, what faiss can reach at all without edgelbp's wrapper: the
recall@10 of an inverted file (IVF-Flat, exact distances inside the cells) by share of cells
scanned, i.e. of the partition alone; and the rate of a scan of every 4-bit PQ code (10, 20 and
40 bytes a descriptor) with the recall@10 it reaches after an exact float32 re-rank of 40, 100
and 400 candidates per neighbour. On unclustered archives these bound every index: a partition
must scan most cells, a scan's rate falls as its codes grow fine enough to rank.

Each index spec is built once, calibrated as ``edgelbp index build`` does (its choice is
printed), then searched at each listed value of its knob (``auto``: at the calibrated one). The
README's fragments are those of ``make_pattern_dataset.py --size small --vertices 30000``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import cpu_model  # noqa: E402  # scripts/ is on the path of a script

from edgelbp.distances import _embedding, distance_matrix  # noqa: E402
from edgelbp.index import (  # noqa: E402
    CALIBRATION_QUERIES,
    DescriptorIndex,
    brute_force,
    recall_at,
    require_faiss,
)

K = 10
CALIBRATED = ("ef_search", "k_factor", "recall")
BINS = 16
# The indexes measured by default: what `edgelbp index build` makes (auto), the PQ scan at
# several candidate factors, the PQ scan behind an inverted file of 1,024 cells at several
# nprobe, and HNSW (the default M 32, efConstruction 100) at several efSearch.
DEFAULT_INDEXES = ("auto", "pq:30,60,100", "ivfpq:1024:16,64,256:60", "hnsw:32:100:128,256,512")


class Tag:
    """What every figure is printed beside: CPU, faiss, threads, load."""

    def __init__(self, threads: int) -> None:
        self.cpu, self.threads = cpu_model(), threads
        self.faiss = require_faiss().__version__

    def __str__(self) -> str:
        load = os.getloadavg()[0]
        return f"[{self.cpu}, faiss {self.faiss}, {self.threads} threads, load {load:.1f}]"


def rss() -> int:
    import psutil

    return psutil.Process().memory_info().rss


# --- data ------------------------------------------------------------------------------------


def dirichlet(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).dirichlet(np.ones(BINS), size=(n, 5))


def code_fields(dataset: Path, radius: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per model: edgeLBP values (n, rings), admissibility (n,), edges (e, 2); cached."""
    cache = dataset / f"codes-r{radius:g}.npz"
    if not cache.is_file():
        from edgelbp._files import atomic_save_npz
        from edgelbp.io import compute_codes, load_mesh

        paths = sorted((dataset / "models").glob("*.ply"))
        if not paths:
            raise SystemExit(
                f"{dataset}/models holds no .ply: make it with make_pattern_dataset.py"
            )
        arrays: dict[str, np.ndarray] = {"count": np.array(len(paths))}
        for i, path in enumerate(paths):
            mesh = load_mesh(path)
            result = compute_codes(mesh, radius=radius).result
            f = mesh.faces
            edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
            arrays[f"values{i}"] = result.values.astype(np.int8)
            arrays[f"admissible{i}"] = result.admissible
            arrays[f"edges{i}"] = np.unique(edges, axis=0).astype(np.int32)
            print(f"  codes of {path.name}: {len(mesh.vertices):,} vertices", flush=True)
        atomic_save_npz(cache, arrays)
    with np.load(cache) as z:
        return [
            (z[f"values{i}"], z[f"admissible{i}"], z[f"edges{i}"]) for i in range(int(z["count"]))
        ]


def fragments(
    fields: list, n: int, seed: int, low: int = 500, high: int = 20_000, per_seed: int = 50
) -> np.ndarray:
    """n fragment descriptors (n, rings, 16): patches grown breadth-first from random vertices,
    ``per_seed`` nested sizes per start vertex (one traversal), sizes log-uniform in [low, high]."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order

    rng = np.random.default_rng(seed)
    graphs = []
    for values, _, edges in fields:
        m = len(values)
        g = sp.coo_matrix((np.ones(len(edges), np.int8), (edges[:, 0], edges[:, 1])), (m, m))
        graphs.append((g + g.T).tocsr())
    rings = fields[0][0].shape[1]
    offsets = np.arange(rings) * BINS
    out = np.empty((n, rings, BINS))
    made = 0
    while made < n:
        i = int(rng.integers(len(fields)))
        values, admissible, _ = fields[i]
        start = int(rng.integers(len(values)))  # the graph is symmetric: directed saves a copy
        order = breadth_first_order(graphs[i], start, directed=True, return_predecessors=False)
        count = min(per_seed, n - made)
        top = min(high, len(order))
        sizes = np.sort(np.exp(rng.uniform(np.log(min(low, top)), np.log(top), count)))
        # admissible vertices among the first `size` of the traversal, then per-size histograms
        # as cumulative sums of the histograms of the segments between consecutive sizes
        kept = admissible[order]
        cuts = np.cumsum(kept)[sizes.astype(int) - 1]
        codes = values[order[kept]][: cuts[-1]].astype(np.int64) + offsets
        segment = np.searchsorted(cuts, np.arange(cuts[-1]), side="right")
        flat = (segment[:, None] * rings * BINS + codes).ravel()
        hist = np.bincount(flat, minlength=count * rings * BINS).reshape(count, rings, BINS)
        hist = np.cumsum(hist, axis=0)[cuts > 0]
        out[made : made + len(hist)] = hist / cuts[cuts > 0, None, None]
        made += len(hist)
    return out


# --- measurements ----------------------------------------------------------------------------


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


def rates(index, queries, exclude, single: int, threads: int, **kw) -> tuple[float, str, object]:
    """The batched rate, 'batched X q/s (Y/CPU-s), one at a time ...' and the batch's result."""
    wall, cpu = time.perf_counter(), time.process_time()
    res = index.search(queries, K, exclude=exclude, threads=threads, **kw)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    text = f"batched {len(queries) / wall:,.0f} q/s ({len(queries) / cpu:,.0f}/CPU-s)"
    if single:
        wall1, cpu1 = time.perf_counter(), time.process_time()
        for i in range(single):
            index.search(queries[i], K, exclude=None if exclude is None else exclude[i],
                         threads=1, **kw)  # fmt: skip
        wall1, cpu1 = time.perf_counter() - wall1, time.process_time() - cpu1
        text += f", one at a time {single / wall1:,.0f} q/s ({single / cpu1:,.0f}/CPU-s)"
    return len(queries) / wall, text, res


def built(make) -> tuple[object, str]:  # noqa: ANN001
    faiss = require_faiss()
    before, wall, cpu = rss(), time.perf_counter(), time.process_time()
    index = make()
    wall, cpu, grown = time.perf_counter() - wall, time.process_time() - cpu, rss() - before
    size = len(faiss.serialize_index(index._faiss))
    return index, (f"build {wall:,.1f} s ({cpu:,.1f} CPU-s), RSS +{grown / 2**20:,.0f} MiB, "
                   f"file {size / 2**20:,.0f} MiB")  # fmt: skip


def bench(name, archive, queries, metric, args, tag, exclude=None) -> None:
    n, t = len(archive), args.threads
    print(f"\n== {name}: {n:,} descriptors of {archive.shape[1]} x {archive.shape[2]}, {metric}, "
          f"{len(queries):,} queries {tag}", flush=True)  # fmt: skip
    dm_rate = distance_matrix_rate(queries, archive, metric)
    print(f"  distance_matrix brute force: {dm_rate:,.1f} queries/s {tag}", flush=True)

    exact, how = built(lambda: DescriptorIndex.build(archive, metric, mode="exact", threads=t))
    rate, text, truth = rates(exact, queries, exclude, args.single, t)
    sample = min(len(queries), args.sample)
    same_bf, same_dm = check_exact(exact, queries, archive, metric, sample, exclude)
    print(f"  exact: {how}; {text}, batched = {rate / dm_rate:,.1f}x distance_matrix; top {K} "
          f"equal to brute_force on {same_bf}/{sample} sampled queries, to distance_matrix's "
          f"stable ranking on {same_dm}/{sample} {tag}", flush=True)  # fmt: skip
    del exact
    for spec in args.index:
        kind, *fields = spec.split(":")
        lists = [[int(v) for v in f.split(",")] for f in fields]
        if kind == "pq":
            make = {"mode": "pq"}
            sweep = [("k_factor", v, {"k_factor": v}) for v in lists[0]]
        elif kind == "ivfpq":
            make = {"mode": "pq", "nlist": lists[0][0]}
            kf = lists[2][0] if len(lists) > 2 else 60
            sweep = [("nprobe", v, {"nprobe": v, "k_factor": kf}) for v in lists[1]]
            kind = f"ivfpq nlist {lists[0][0]} k_factor {kf}"
        elif kind == "hnsw":
            make = {"mode": "hnsw", "m": lists[0][0], "ef_construction": lists[1][0]}
            sweep = [("efSearch", v, {"ef_search": v}) for v in lists[2]]
            kind = f"hnsw M {lists[0][0]} efConstruction {lists[1][0]}"
        elif kind == "auto":  # what `edgelbp index build` does
            make, sweep = {}, [("as built", 0, {})]
        else:
            raise SystemExit(f"unknown index {spec!r}: auto pq:KF,.. ivfpq:NLIST:NPROBE,..[:KF] "
                             "hnsw:M:EFC:EF,..")  # fmt: skip
        if kind.startswith("ivfpq"):
            make["nprobe"] = sweep[0][1]
        index, how = built(lambda: DescriptorIndex.build(archive, metric, threads=t, **make))  # noqa: B023
        chosen = {k: v for k, v in (index.hnsw or index.pq).items() if k in CALIBRATED}
        kind = f"auto -> {index.mode}" if kind == "auto" else kind
        calibrated = (f", calibration included (what build does by default): {chosen} on "
                      f"{CALIBRATION_QUERIES} archive descriptors") if chosen else ""  # fmt: skip
        print(f"  {kind}: {how}{calibrated} {tag}", flush=True)
        for label, value, kw in sweep:
            rate, text, res = rates(index, queries, exclude, args.single, t, **kw)
            hit = recall_at(res.indices, truth.indices)
            print(f"    {label} {value:>4}: recall@{K} {hit:.4f}; {text}; batched = "
                  f"{rate / dm_rate:,.1f}x distance_matrix {tag}", flush=True)  # fmt: skip
        del index


def bound(name, archive, queries, metric, tag) -> None:  # noqa: ANN001
    """What an inverted file and a full scan of PQ codes reach on this archive (raw faiss)."""
    faiss = require_faiss()
    n = len(archive)
    x = _embedding(archive, metric).astype(np.float32)
    q = _embedding(queries, metric).astype(np.float32)
    exact = faiss.IndexFlatL2(x.shape[1])
    exact.add(x)
    truth = exact.search(q, K)[1]
    print(f"\n== bound: {name}, {n:,} descriptors, {len(q)} queries", flush=True)
    nlist = max(16, int(round(np.sqrt(n))) // 4 * 4)
    ivf = faiss.IndexIVFFlat(faiss.IndexFlatL2(x.shape[1]), x.shape[1], nlist)
    ivf.train(x[: min(n, 100 * nlist)])
    ivf.add(x)
    for share in (16, 8, 4, 2):
        ivf.nprobe = nlist // share
        found = ivf.search(q, K)[1]
        print(f"  IVF-Flat {nlist} cells, 1/{share} scanned: recall@10 "
              f"{recall_at(found, truth):.4f}  {tag}", flush=True)  # fmt: skip
    for m in (10, 20, 40):
        pq = faiss.index_factory(x.shape[1], f"PQ{m}x4fs")
        pq.train(x[: min(n, 100_000)])
        pq.add(x)
        for kf in (40, 100, 400):
            start, cpu = time.perf_counter(), time.process_time()
            found = pq.search(q, K * kf)[1]
            scan = len(q) / (time.perf_counter() - start)
            per_cpu = len(q) / (time.process_time() - cpu)
            d = np.stack([((x[f] - v) ** 2).sum(1) for f, v in zip(found, q, strict=True)])
            top = np.take_along_axis(found, np.argsort(d, axis=1)[:, :K], 1)
            print(f"  PQ{m}x4fs ({m // 2} bytes), scan of all codes for {K * kf} candidates: "
                  f"{scan:,.0f} q/s batched ({per_cpu:,.0f}/CPU-s; the scan alone), recall@10 "
                  f"after re-rank {recall_at(top, truth):.4f}  {tag}", flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", nargs="+", default=["dirichlet"],
                        choices=("dirichlet", "fragments"))  # fmt: skip
    parser.add_argument("--sizes", type=int, nargs="*", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--dataset", type=Path, help="a make_pattern_dataset.py folder")
    parser.add_argument("--radius", type=float, default=0.04, help="R_max of the fragments' codes")
    parser.add_argument("--queries", type=int, default=1000, help="queries per batch")
    parser.add_argument("--single", type=int, default=100, help="queries searched one at a time")
    parser.add_argument("--sample", type=int, default=50, help="queries checked by brute force")
    parser.add_argument("--metric", default="bhattacharyya", choices=("bhattacharyya", "euclidean"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--index", nargs="*", default=list(DEFAULT_INDEXES),
                        help="auto pq:KF,.. ivfpq:NLIST:NPROBE,..[:KF] hnsw:M:EFC:EF,..",
                        )  # fmt: skip
    parser.add_argument("--real", type=Path, default=None, help="a describe collection .npz")
    parser.add_argument("--quick", action="store_true", help="10K Dirichlet, few settings")
    parser.add_argument("--bound", action="store_true",
                        help="also what IVF and PQ scans reach (raw faiss)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes, args.queries, args.sample, args.single = [10_000], 300, 20, 30
        args.index = ["auto", "pq:10,60", "ivfpq:64:8,32", "hnsw:16:40:64,256"]
    if "fragments" in args.data and args.dataset is None:
        parser.error("--data fragments needs --dataset DIR (make_pattern_dataset.py's output)")
    tag = Tag(args.threads)
    faiss = require_faiss()
    print(f"CPU: {tag.cpu}; {os.cpu_count()} logical CPUs; faiss {faiss.__version__} "
          f"({faiss.get_compile_options().strip()}), {args.threads} threads; "
          f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; "
          f"load average {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    if args.real is not None:
        from edgelbp.archive import load_descriptor_collection

        real = load_descriptor_collection(args.real).matrices
        bench(f"real ({args.real.name})", real, real, args.metric, args, tag, np.arange(len(real)))
    fields = code_fields(args.dataset, args.radius) if "fragments" in args.data else None
    for data in args.data:
        if data == "dirichlet":
            queries = dirichlet(args.queries, 0)
        else:
            queries = fragments(fields, args.queries, seed=0)
        for n in args.sizes:
            start = time.perf_counter()
            if data == "dirichlet":
                archive, name = dirichlet(n, n), "Dirichlet(1)"
            else:
                archive = fragments(fields, n, seed=n)
                made = time.perf_counter() - start
                name = (f"fragments of {args.dataset.name} ({len(fields)} models, R_max "
                        f"{args.radius:g}, made in {made:.0f} s)")  # fmt: skip
            bench(name, archive, queries, args.metric, args, tag)
            if args.bound:
                bound(name, archive, queries, args.metric, tag)
            del archive
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

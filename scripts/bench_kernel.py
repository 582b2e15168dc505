"""Benchmark of the edgeLBP ring kernel. Prints its figures; asserts nothing.

    python scripts/bench_kernel.py                  # 100K and 1M vertices (several minutes)
    python scripts/bench_kernel.py --quick          # no 1M mesh, fewer rounds
    python scripts/bench_kernel.py --baseline REV   # compare against another commit

Figures (P = 15, N_r = 5, R_max = 6 mean edge lengths, on coloured tori):
- compile time: cold (empty Numba cache) and warm (from the cache), each in a fresh process;
- vertices per second with 1 thread and with all threads, and the speed-up, beside the speed-up
  the machine gives a loop with no memory traffic (what the vCPUs allow); also on black-and-
  white checks, where flat colour makes every point of a ring a start-point candidate;
- peak resident memory of a process that loads the mesh and computes its codes;
- scikit-image's ``local_binary_pattern`` over the same 5 radii on an image against edgeLBP on
  that image's grid mesh (one vertex per pixel), and the ratio of the two times;
- the public call ``edge_lbp(V, F, h, radius)`` end to end (topology included) on PyMeshLab's
  ``create_sphere(subdiv=7)`` (163,842 vertices) and on a shuffled 100K torus, against the
  same call of a baseline commit (default 3b3707a, extracted with ``git archive`` into a
  temporary package ``edgelbp_baseline`` imported beside the current one), alternating, best
  of rounds; also with ``reorder=False`` (the gain of the internal renumbering), the share of
  ``topology()``, and whether the codes equal the baseline's bit for bit.
Every figure is printed with the CPU model (lscpu), Numba's target CPU and the threads the ring
kernel runs on (Python threads; Numba's threading layer only for the baseline's kernel).
At the end, the issue's targets, each met or not met.
Every measure runs in its own subprocess so that compile time and memory do not mix. Speeds
and ratios are the best of a few rounds in one process, the things compared alternating, since
the machines these run on are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

from _machine import cpu_model  # noqa: E402

# One run on these VMs can take 1.5x another of the same work in the same process: best of 5.
ROUNDS = 5
_CPU = ""

# Runs inside a fresh interpreter; prints one JSON line.
_CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    t0 = time.perf_counter()
    import numba, numpy as np
    sys.path.insert(0, {root!r})
    from edgelbp import edge_lbp, lightness, mean_edge_length, topology
    from edgelbp.synthetic import torus
    task = {task!r}
    out = {{}}
    if task.get("baseline_dir"):
        sys.path.insert(0, task["baseline_dir"])
    if task["kind"] == "public":
        import edgelbp_baseline
        from edgelbp.mesh import topology as topo_new
        if task["mesh"] == "sphere":
            import pymeshlab
            ms = pymeshlab.MeshSet()
            ms.create_sphere(subdiv=7)
            V, F = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
        else:
            V, F = torus(3.0, 1.0, 500, 200)
            perm = np.random.default_rng(1).permutation(len(V))
            V, F = V[perm], np.argsort(perm)[F]
            F = F[np.random.default_rng(2).permutation(len(F))]
        x, y, z = V.T
        s = np.sin(18 * np.arctan2(y, x)) * np.sin(9 * z)
        h = s + 0.3 * np.random.default_rng(0).standard_normal(len(V))
        radius = 6 * mean_edge_length(V, F)
        calls = {{
            "current": lambda: edge_lbp(V, F, h, radius),
            "no_reorder": lambda: edge_lbp(V, F, h, radius, reorder=False),
            "baseline": lambda: edgelbp_baseline.edge_lbp(V, F, h, radius),
            "topology": lambda: topo_new(V, F),
            "baseline_topology": lambda: edgelbp_baseline.topology(V, F),
        }}
        res = {{k: calls[k]() for k in ("current", "baseline")}}
        out["identical"] = all(
            np.asarray(getattr(res["current"], k)).tobytes()
            == np.asarray(getattr(res["baseline"], k)).tobytes()
            for k in ("values", "transitions", "reason", "start")
        )
        calls["no_reorder"]()
        best = {{}}
        for _ in range(task["rounds"]):
            for k, call in calls.items():
                t1 = time.perf_counter()
                call()
                best[k] = min(best.get(k, np.inf), time.perf_counter() - t1)
        out.update(n=len(V), best=best, admissible=res["current"].n_admissible)
    elif task["kind"] == "mesh":
        nmaj, nmin = task["grid"]
        V, F = torus(3.0, 1.0, nmaj, nmin)
        # A coloured pattern: stripes and checks with noise, as vertex colours.
        rng = np.random.default_rng(0)
        x, y, z = V.T
        s = np.sin(18 * np.arctan2(y, x)) * np.sin(9 * z)
        if task.get("bw"):  # black-and-white checks: flat colour, every tie-break taken
            rgb = np.stack([(s > 0).astype(np.float64)] * 3, axis=1)
        else:
            s = s + 0.3 * rng.standard_normal(len(V))
            rgb = np.clip(np.stack([0.5 + 0.4 * np.tanh(3 * s)] * 3, axis=1), 0, 1)
        h = lightness(rgb)
        topo = topology(V, F)
        radius = 6 * mean_edge_length(V, F)
        numba.set_num_threads(task["threads"])
        t1 = time.perf_counter()
        res = edge_lbp(topo, None, h, radius, rings=5, samples=15)
        t2 = time.perf_counter()
        # CPU time too: on a shared machine the wall time of a compile says little.
        out.update(n=len(V), seconds=t2 - t1, first_call=t2 - t0,
                   first_call_cpu=time.process_time(),
                   admissible=res.n_admissible, threads=numba.get_num_threads())
        # Best of a few rounds, the thread counts alternating in one process: the VM is noisy.
        best, pairs = {{}}, []
        for _ in range(task.get("rounds", 0)):
            pair = {{}}
            for threads in task["compare"]:
                numba.set_num_threads(threads)
                t1 = time.perf_counter()
                edge_lbp(topo, None, h, radius, rings=5, samples=15)
                pair[threads] = time.perf_counter() - t1
                best[threads] = min(best.get(threads, np.inf), pair[threads])
            pairs.append(pair)
        out.update(best=best, pairs=pairs)
    elif task["kind"] == "ceiling":
        # What the machine gives two threads: a loop with no shared data and no memory traffic.
        @numba.njit(parallel=True)
        def spin(x, steps):
            out = np.empty_like(x)
            for i in numba.prange(x.shape[0]):
                y = x[i]
                for _ in range(steps):
                    y = 3.9 * y * (1.0 - y)
                out[i] = y
            return out
        x = np.random.default_rng(0).uniform(0.1, 0.9, 4096)
        spin(x, 10)
        for _ in range(task["rounds"]):
            for threads in (1, task["threads"]):
                numba.set_num_threads(threads)
                t1 = time.perf_counter()
                spin(x, 40000)
                key = f"seconds_{{threads}}"
                out[key] = min(out.get(key, np.inf), time.perf_counter() - t1)
    else:
        from skimage import data
        from skimage.feature import local_binary_pattern
        from edgelbp.synthetic import grid_mesh
        img = data.brick().astype(np.float64)[: task["size"], : task["size"]]
        img += 1e-6 * np.random.default_rng(0).random(img.shape)
        V, F = grid_mesh(*img.shape)
        topo = topology(V, F)
        radii = [1.5, 3.0, 4.5, 6.0, 7.5]
        edge_lbp(topo, None, img.ravel(), 7.5)
        local_binary_pattern(img, 15, 1.5)
        out.update(pixels=img.size, skimage=np.inf, edgelbp=np.inf,
                   threads=numba.get_num_threads())
        for _ in range(task["rounds"]):  # best of a few rounds, the two alternating
            t1 = time.perf_counter()
            for r in radii:
                local_binary_pattern(img, 15, r)
            t2 = time.perf_counter()
            edge_lbp(topo, None, img.ravel(), 7.5, rings=5, samples=15)
            t3 = time.perf_counter()
            out.update(skimage=min(out["skimage"], t2 - t1), edgelbp=min(out["edgelbp"], t3 - t2))
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    import llvmlite.binding as ll
    features = ll.get_host_cpu_features().flatten().split(",")
    out["target"] = (numba.config.CPU_NAME or ll.get_host_cpu_name()) + " (" + " ".join(
        f[1:] for f in features
        if f[0] == "+" and f[1:] in ("sse4.2", "avx", "avx2", "fma", "avx512f", "avx512bw")
    ) + ")"
    try:
        out["layer"] = "Python threads; Numba layer " + numba.threading_layer()
    except ValueError:  # no Numba parallel kernel ran: the ring kernel runs on Python threads
        out["layer"] = "Python threads"
    print(json.dumps(out))
    """
)


def _run(task: dict, cache_dir: str, threads: int | None = None) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONWARNINGS="ignore")
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    code = _CHILD.format(root=str(ROOT), task=task)
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        sys.exit(f"benchmark child failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _load() -> str:
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "unknown"


def _tag(out: dict) -> str:
    # Beside every figure: where it was measured, and how loaded the machine was just after.
    return f"[{_CPU}; Numba target {out['target']}; {out['layer']}; load {_load()}]"


def _baseline(rev: str, into: str) -> str:
    """Extract edgelbp at ``rev`` as a package ``edgelbp_baseline`` under ``into``."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "edgelbp"], capture_output=True, check=False
    )
    if archive.returncode != 0:
        sys.exit(f"--baseline {rev}: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", into], input=archive.stdout, check=True)
    os.rename(os.path.join(into, "edgelbp"), os.path.join(into, "edgelbp_baseline"))
    return into


def _bench_distance_matrix() -> None:
    import time

    import numpy as np

    sys.path.insert(0, str(ROOT))
    from edgelbp import distance_matrix

    rng = np.random.default_rng(0)
    d = rng.random((1000, 5, 16))
    d /= d.sum(axis=2, keepdims=True)
    print("\ndistance_matrix, 1,000 descriptors (5 x 16), 1,000 x 1,000:")
    for metric in ("bhattacharyya", "euclidean", "emd"):
        t = time.perf_counter()
        distance_matrix(d, metric=metric)
        print(f"  {metric:13s}: {time.perf_counter() - t:.3f} s")


def main() -> None:
    global _CPU
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="no 1M-vertex mesh, 2 rounds")
    parser.add_argument(
        "--baseline", default="3b3707a", metavar="REV", help="commit to compare against"
    )
    args = parser.parse_args()
    _CPU = cpu_model()
    rounds = 2 if args.quick else ROUNDS
    ncpu = os.cpu_count() or 1
    small = {"kind": "mesh", "grid": [500, 200]}  # 100,000 vertices
    large = {"kind": "mesh", "grid": [2000, 500]}  # 1,000,000 vertices
    met: list[tuple[str, bool, str]] = []

    with (
        tempfile.TemporaryDirectory(prefix="edgelbp-numba-cache-") as cache,
        tempfile.TemporaryDirectory(prefix="edgelbp-baseline-") as base_dir,
    ):
        _baseline(args.baseline, base_dir)
        tiny = {"kind": "mesh", "grid": [40, 20], "threads": ncpu}
        cold = _run(tiny, cache)
        warm = _run(tiny, cache)
        print("compile + first call, 800-vertex mesh, fresh process:")
        print(
            f"  cold cache : {cold['first_call']:7.2f} s wall, {cold['first_call_cpu']:.2f} s CPU"
            f"   (target < 20 s)  {_tag(cold)}"
        )
        print(
            f"  from cache : {warm['first_call']:7.2f} s wall, {warm['first_call_cpu']:.2f} s CPU"
            f"   (target < 3 s)  {_tag(warm)}"
        )
        print(f"  load average before: {_load()}")
        # Judged on CPU time (user + sys of the process): compiling is single-threaded, and
        # wall time on a shared machine measures the other users.
        met.append(
            (
                "cold compile < 20 s (CPU)",
                cold["first_call_cpu"] < 20,
                f"{cold['first_call_cpu']:.1f} s CPU, {cold['first_call']:.1f} s wall",
            )
        )

        print(
            f"\npublic edge_lbp(V, F, h, radius) end to end (topology included), R = 6 mean "
            f"edges, {ncpu} threads, best of {rounds} rounds, alternating with {args.baseline}:"
        )
        for mesh, label in (("sphere", "create_sphere(subdiv=7)"), ("torus", "shuffled torus")):
            task = {"kind": "public", "mesh": mesh, "rounds": rounds, "baseline_dir": base_dir}
            pub = _run(task, cache)
            b, n = pub["best"], pub["n"]
            print(f"  {label}, {n:,} vertices  {_tag(pub)}")
            print(
                f"    current            : {n / b['current']:9,.0f} vertices/s "
                f"({b['current']:.2f} s)"
            )
            print(
                f"    reorder=False      : {n / b['no_reorder']:9,.0f} vertices/s "
                f"(renumbering gains {b['no_reorder'] / b['current']:.2f}x)"
            )
            print(
                f"    baseline {args.baseline:9s} : {n / b['baseline']:9,.0f} vertices/s "
                f"({b['baseline']:.2f} s)"
            )
            ratio = b["baseline"] / b["current"]
            print(f"    speed ratio        : {ratio:.2f}x the baseline's vertices/s")
            print(
                f"    topology()         : {b['topology']:.3f} s = "
                f"{100 * b['topology'] / b['current']:.1f}% of the call "
                f"(baseline's {b['baseline_topology']:.3f} s)"
            )
            print(
                f"    codes bit-identical to the baseline's: {'yes' if pub['identical'] else 'NO'}"
            )
            if mesh == "sphere":
                met.append(("163K sphere >= 4x baseline vertices/s", ratio >= 4, f"{ratio:.2f}x"))

        print("\nthroughput, P=15, N_r=5, R_max = 6 mean edge lengths, 100K-vertex torus:")
        thr = _run(dict(small, threads=ncpu, rounds=rounds, compare=[1, ncpu]), cache)
        one, allt = thr["best"]["1"], thr["best"][str(ncpu)]
        print(
            f"  best of {rounds} rounds, 1 and all threads alternating in one process:  {_tag(thr)}"
        )
        for threads, seconds in ((1, one), (ncpu, allt)):
            print(
                f"  {threads} thread(s): {thr['n'] / seconds:10,.0f} vertices/s "
                f"({seconds:.2f} s, {thr['admissible']:,} admissible)"
            )
        print(
            f"  speed-up 1 -> {ncpu} threads: {one / allt:.2f}x best against best (target >= 1.8x)"
        )
        # Pair by pair (the two runs of a round are seconds apart, so they see the same load).
        ratios = sorted(p["1"] / p[str(ncpu)] for p in thr["pairs"])
        print(
            f"  pair by pair: median {ratios[len(ratios) // 2]:.2f}x, "
            f"range {ratios[0]:.2f}-{ratios[-1]:.2f}x over {len(ratios)} alternating pairs"
        )
        met.append((f"1 -> {ncpu} threads >= 1.8x", one / allt >= 1.8, f"{one / allt:.2f}x"))
        ceiling = _run({"kind": "ceiling", "threads": ncpu, "rounds": rounds}, cache)
        print(
            f"  machine ceiling: a loop with no memory traffic speeds up "
            f"{ceiling['seconds_1'] / ceiling[f'seconds_{ncpu}']:.2f}x on the same threads  "
            f"{_tag(ceiling)}"
        )
        bw = _run(dict(small, threads=ncpu, rounds=2, compare=[ncpu], bw=True), cache)
        print(
            f"  black-and-white checks (flat colour), {bw['threads']} thread(s): "
            f"{bw['n'] / bw['best'][str(ncpu)]:,.0f} vertices/s  {_tag(bw)}"
        )

        if not args.quick:
            big = _run(dict(large, threads=ncpu), cache)
            print("\n1M-vertex torus, all threads, one fresh process (includes import):")
            print(
                f"  {big['n'] / big['seconds']:10,.0f} vertices/s ({big['seconds']:.1f} s), "
                f"peak RSS {big['peak_rss_mib']:,.0f} MiB (target <= 1,126 MiB)  {_tag(big)}"
            )
            met.append(
                (
                    "peak memory at 1M <= 1.1 GiB",
                    big["peak_rss_mib"] <= 1.1 * 1024,
                    f"{big['peak_rss_mib']:,.0f} MiB",
                )
            )

        _bench_distance_matrix()

        img = _run({"kind": "image", "size": 512, "rounds": rounds}, cache)
        ratio = img["edgelbp"] / img["skimage"]
        print(f"\nimage LBP, brick 512x512, 5 radii 1.5..7.5, P=15 ({img['threads']} threads,")
        print(f"  best of {rounds} rounds, the two alternating):  {_tag(img)}")
        print(f"  skimage local_binary_pattern : {img['skimage']:.3f} s")
        print(f"  edgeLBP on the grid mesh     : {img['edgelbp']:.3f} s")
        print(f"  ratio edgeLBP / skimage      : {ratio:.1f}x (target <= 5x, aim 3x)")
        met.append(("image <= 5x scikit-image", ratio <= 5, f"{ratio:.1f}x"))

    print(f"\ntargets  [{_CPU}; Numba target {img['target']}; {img['layer']}]:")
    for name, ok, figure in met:
        print(f"  {'met    ' if ok else 'NOT met'}  {name}: {figure}")


if __name__ == "__main__":
    from _script import run

    run(main)

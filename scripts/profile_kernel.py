#!/usr/bin/env python3
"""Where the ring kernel's time goes, on PyMeshLab's subdiv-7 sphere (163,842 vertices).

Two measurements, each printed with the CPU model and Numba's target:

1. **How the cost grows.** ``edge_lbp`` on one thread at one ring of radius 1.2, 3 and 6 mean
   edge lengths and at the default five rings of 6, per vertex; a fit of the one-ring times to
   ``a + b R + c R^2`` separates what does not depend on the radius (the call's set-up per
   vertex), what grows with the ring's length (cutting, chaining, sampling: the cut points) and
   what grows with the region's area (growing the region face by face). The same on spheres of
   subdiv 4 to 7 shows whether the mesh's size (caches) matters.
2. **Which compiled function** (``--perf``; needs Linux ``perf``): ``perf record`` of the
   five-ring call with a perf map of Numba's functions written from their object code, so that
   the samples in JIT code are named. The stages inlined into ``edge_lbp_block`` (region growth,
   chaining, ordering, start point, sampling) count as that function; ``_cut_ring`` stays its
   own. The cache is set aside for that run (Numba keeps object code only for what it compiled).

Usage: ``python scripts/profile_kernel.py [--perf]``.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model, numba_target  # noqa: E402


def sphere(subdiv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    import pymeshlab

    from edgelbp import mean_edge_length

    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=subdiv)
    V, F = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    return V, F, np.random.default_rng(0).random(len(V)), mean_edge_length(V, F)


def best_time(V, F, h, radius: float, rings: int, rounds: int = 3) -> float:  # noqa: ANN001
    from edgelbp import edge_lbp

    best = np.inf
    for _ in range(rounds):
        start = time.perf_counter()
        edge_lbp(V, F, h, radius, rings=rings)
        best = min(best, time.perf_counter() - start)
    return best


def scaling() -> None:
    import numba

    numba.set_num_threads(1)
    tag = f"[{cpu_model()}, Numba target {numba_target()}, 1 thread, load {os.getloadavg()[0]:.1f}]"
    V, F, h, e = sphere(7)
    best_time(V, F, h, 6 * e, 5, rounds=1)  # compile or load the kernels
    us = {}
    for R, rings in ((1.2, 1), (3.0, 1), (6.0, 1), (6.0, 5)):
        us[R, rings] = 1e6 * best_time(V, F, h, R * e, rings) / len(V)
        print(f"  {rings} ring(s), R = {R:g} mean edges: {us[R, rings]:.1f} us a vertex {tag}")
    radii = np.array([1.2, 3.0, 6.0])
    a, b, c = np.linalg.solve(np.vander(radii, 3, increasing=True), [us[R, 1] for R in radii])
    print(
        f"  one ring: {a:.2f} us + {b:.2f} us x R + {c:.3f} us x R^2 (R in mean edges): at "
        f"R = 6, {a:.1f} fixed, {6 * b:.1f} along the ring, {36 * c:.1f} over the region"
    )
    five = a + b * (1.2 + 2.4 + 3.6 + 4.8 + 6.0) + c * 36
    print(f"  five rings of 6 predicted from it {five:.1f} us, measured {us[6.0, 5]:.1f} us")
    for subdiv in (4, 5, 6):
        Vs, Fs, hs, es = sphere(subdiv)
        t = 1e6 * best_time(Vs, Fs, hs, 6 * es, 5) / len(Vs)
        print(f"  subdiv {subdiv} ({len(Vs):,} vertices), five rings of 6: {t:.1f} us a vertex")


def perf_profile() -> None:
    """Run this script's --perf-child under perf record and print the share of each function."""
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"))
        cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-o", str(data)]
        subprocess.run([*cmd, sys.executable, __file__, "--perf-child", tmp], env=env, check=True)
        report = subprocess.run(
            ["perf", "report", "-i", str(data), "--no-children", "--sort", "sym", "--stdio"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        Path(f"/tmp/perf-{(Path(tmp) / 'pid').read_text()}.map").unlink(missing_ok=True)
    rows = [line.split(None, 2) for line in report.splitlines() if line.strip()[:1].isdigit()]
    # Numba's mangled names start with the function's name after its length: 9_cut_ringB3v...
    kernel = {m.group(1): float(share.rstrip("%")) for share, _, name in rows
              if (m := re.match(r"\d+(\w+?)B\d", name))}  # fmt: skip
    total = sum(kernel.values())
    print(
        f"  the compiled kernel took {total:.1f}% of the process's samples (the rest: compiling,"
        " Python); of the kernel's:"
    )
    for name, share in sorted(kernel.items(), key=lambda x: -x[1]):
        print(f"    {name:16s} {100 * share / total:5.1f}%")


def perf_child(tmp: str) -> None:
    """The profiled process: compile, write /tmp/perf-PID.map, then time the call."""
    import numba
    from elftools.elf.elffile import ELFFile

    from edgelbp._kernels import rings as K

    numba.set_num_threads(1)
    V, F, h, e = sphere(7)
    best_time(V, F, h, 6 * e, 5, rounds=1)
    lines = {}  # by address: a stage linked into another library is listed by both
    for dispatcher in (K.edge_lbp_block, K._cut_ring, K._grow_region, K._choose_loop):
        for cres in dispatcher.overloads.values():
            library = cres.library
            obj = library.serialize_using_object_code()[2][0]
            for s in ELFFile(io.BytesIO(obj)).get_section_by_name(".symtab").iter_symbols():
                if s["st_info"]["type"] != "STT_FUNC" or not s["st_size"]:
                    continue
                try:
                    address = library.get_pointer_to_function(s.name)
                except Exception:  # noqa: BLE001  # a symbol of another library
                    continue
                if address and address not in lines:
                    short = s.name.split("rings")[-1][:60]
                    lines[address] = f"{address:x} {s['st_size']:x} {short}\n"
    Path(f"/tmp/perf-{os.getpid()}.map").write_text("".join(lines.values()))
    Path(tmp, "pid").write_text(str(os.getpid()))
    best_time(V, F, h, 6 * e, 5, rounds=2)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--perf", action="store_true", help="also perf record (Linux perf)")
    parser.add_argument("--perf-child", metavar="DIR", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.perf_child:
        perf_child(args.perf_child)
        return 0
    print(f"CPU: {cpu_model()}; Numba target {numba_target()}")
    print("edge_lbp on PyMeshLab's sphere, P = 15, one thread, best of 3:")
    scaling()
    if args.perf:
        try:
            import elftools  # noqa: F401
        except ImportError:
            print("--perf needs pyelftools (pip install pyelftools) to name Numba's functions")
            return 1
        perf_profile()
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

"""Bit-for-bit check of the ring kernel against a reference run. Prints its findings.

    PYTHONPATH=<old tree> python scripts/check_kernel_bits.py --save ref.npz
    PYTHONPATH=<new tree> python scripts/check_kernel_bits.py --compare ref.npz

The cases are PyMeshLab's sample meshes (cow, airplane, textured bunny, bone; h is the
lightness of the colours, else the mean curvature; R = 3.5 mean edges), generated tori (smooth
random h and black-and-white h) and a 17 x 17 unit grid with random black-and-white h at
R = 5, where many vertices lie exactly on the spheres. For each case it compares values,
transitions, reason and start, lists the vertices that changed and says what changed at each
(reason, start point, or the code only), with the ring geometry of the new run for a few.
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def _cases():
    import pymeshlab

    from edgelbp import lightness, mean_curvature, mean_edge_length
    from edgelbp.io import load_mesh
    from edgelbp.synthetic import grid_mesh, torus

    folder = os.path.join(os.path.dirname(pymeshlab.__file__), "tests", "sample_meshes")
    for name in ("cow.obj", "colored_airplane.ply", "bunny10k_textured.obj", "bone.ply"):
        m = load_mesh(os.path.join(folder, name))
        v, f = m.vertices, m.faces
        h = lightness(m.colors) if m.colors is not None else mean_curvature(v, f)
        yield name, v, f, h, 3.5 * mean_edge_length(v, f), 0.5
    rng = np.random.default_rng(0)
    v, f = torus(3.0, 1.0, 240, 80)
    x, y, z = v.T
    s = np.sin(18 * np.arctan2(y, x)) * np.sin(9 * z)
    radius = 4 * mean_edge_length(v, f)
    yield "torus-smooth", v, f, s + 0.3 * rng.standard_normal(len(v)), radius, 0.5
    yield "torus-bw", v, f, (s > 0).astype(np.float64), radius, 0.5
    v, f = grid_mesh(17, 17)
    h = rng.integers(0, 2, len(v)).astype(np.float64)
    yield "grid17-bw", v, f, h, 5.0, 0.5
    yield "grid17-bw-tol0", v, f, h, 5.0, 0.0
    v, f = grid_mesh(41, 41)
    yield "grid41-bw", v, f, rng.integers(0, 2, len(v)).astype(np.float64), 5.0, 0.5


def _run():
    from edgelbp import edge_lbp

    out = {}
    for name, v, f, h, radius, tol in _cases():
        r = edge_lbp(v, f, h, radius, rings=5, samples=15, hole_tolerance=tol)
        for field in ("values", "transitions", "reason", "start"):
            out[f"{name}/{field}"] = getattr(r, field)
        out[f"{name}/radius"] = np.array(radius)
        print(f"{name}: {len(v)} vertices, {r.n_admissible} admissible", flush=True)
    return out


def _compare(ref: dict, new: dict) -> int:
    from edgelbp import ring_geometry

    cases = {name: (v, f, h, radius, tol) for name, v, f, h, radius, tol in _cases()}
    total = 0
    for name in sorted({k.split("/")[0] for k in ref}, key=list(cases).index):
        a = {k: ref[f"{name}/{k}"] for k in ("values", "transitions", "reason", "start")}
        b = {k: new[f"{name}/{k}"] for k in ("values", "transitions", "reason", "start")}
        reason = a["reason"] != b["reason"]
        # NaN == NaN here: inadmissible vertices have NaN starts.
        start = ~((a["start"] == b["start"]) | (np.isnan(a["start"]) & np.isnan(b["start"])))
        start = start.any(axis=1) & ~reason
        code = ((a["values"] != b["values"]) | (a["transitions"] != b["transitions"])).any(axis=1)
        code &= ~reason & ~start
        changed = np.flatnonzero(reason | start | code)
        total += len(changed)
        print(
            f"{name}: {len(changed)} of {len(a['reason'])} vertices changed "
            f"({int(reason.sum())} reason, {int(start.sum())} start point, "
            f"{int(code.sum())} code only)"
        )
        v, f, h, radius, tol = cases[name]
        if start.any():
            # A start point moves where the largest ring has coincident points (the sums are
            # over distinct points now) or where the sums tie within 1e-9 (lowest index now).
            coincident = 0
            for i in np.flatnonzero(start):
                ring = ring_geometry(v, f, h, int(i), radius, 5, 15, tol).polylines[-1]
                coincident += len(np.unique(ring, axis=0)) < len(ring)
            print(
                f"  start points moved: {coincident} on rings with coincident points, "
                f"{int(start.sum()) - coincident} on rings of distinct points (near-tied sums)"
            )
        for i in changed[:8]:
            what = "reason" if reason[i] else ("start" if start[i] else "code")
            line = f"  vertex {i}: {what}: reason {a['reason'][i]} -> {b['reason'][i]}"
            if b["reason"][i] == 0:
                g = ring_geometry(v, f, h, int(i), radius, 5, 15, tol)
                pts = g.polylines[-1]
                distinct = len(np.unique(pts, axis=0))
                line += f"; largest ring {len(pts)} points, {distinct} distinct"
            if not reason[i]:
                line += f"; values {a['values'][i].tolist()} -> {b['values'][i].tolist()}"
            print(line)
    return total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--save", help="write the reference outputs to this .npz")
    group.add_argument("--compare", help="compare with the reference outputs in this .npz")
    args = ap.parse_args()
    new = _run()
    if args.save:
        np.savez_compressed(args.save, **new)
        print(f"saved {args.save}")
        return 0
    ref = dict(np.load(args.compare))
    n = _compare(ref, new)
    print(f"{n} vertices changed in all")
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

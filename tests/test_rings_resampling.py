"""The descriptor describes the pattern, not the tessellation (the paper's resampling claim).

A colour pattern is a function of 3-D position (stripes, checks, dots), evaluated on the
vertices of a mesh and of an isotropic remesh of it (PyMeshLab). The two descriptors of the
same pattern must be much closer than the descriptors of different patterns.

Binary patterns on vertex colours are blurred over one edge by the linear interpolation along
edges, so the descriptor does depend a little on the resolution relative to the radius; at about
five edges per R_max, remeshing moves it by a Bhattacharyya distance of 0.04-0.09, against
0.34-0.55 between patterns.
"""

from __future__ import annotations

import numpy as np
import pymeshlab
import pytest

from edgelbp.descriptor import describe
from edgelbp.distances import distance
from edgelbp.mesh import mean_edge_length
from edgelbp.synthetic import icosphere

SCALE = 0.6  # pattern period on the unit sphere
RADIUS = 0.4  # R_max, about five mean edges
DARK, BRIGHT = 20.0, 80.0


def _stripes(p: np.ndarray) -> np.ndarray:
    return np.where(np.sin(2 * np.pi * p[:, 2] / SCALE) > 0, BRIGHT, DARK)


def _checks(p: np.ndarray) -> np.ndarray:
    cell = np.floor(p / (SCALE / 2)).astype(np.int64)
    return np.where(cell.sum(axis=1) % 2 == 0, BRIGHT, DARK)


def _dots(p: np.ndarray) -> np.ndarray:
    q = p / SCALE
    return np.where(np.linalg.norm(q - np.round(q), axis=1) < 0.25, BRIGHT, DARK)


PATTERNS = {"stripes": _stripes, "checks": _checks, "dots": _dots}


def _rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def _isotropic_remesh(v: np.ndarray, f: np.ndarray, target: float):
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f))
    ms.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PureValue(target), iterations=8)
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def _base_meshes():
    # Turned away from the patterns' axes: the icosphere's own symmetry planes would otherwise
    # line up with the stripe and check boundaries.
    v, f = icosphere(4)
    v = v @ _rotation(7).T
    rng = np.random.default_rng(7)
    jittered = v + 0.3 * 0.075 * rng.normal(size=v.shape)
    jittered /= np.linalg.norm(jittered, axis=1, keepdims=True)
    return {
        # A denser tessellation (x1.5 vertices) with new connectivity.
        "icosphere-denser-remesh": ((v, f), 0.06),
        # An irregular mesh remeshed at its own resolution.
        "jittered-same-density-remesh": ((jittered, f), 0.075),
    }


CASES = _base_meshes()


@pytest.mark.parametrize("case", list(CASES))
def test_same_pattern_after_remeshing_is_far_closer_than_another_pattern(case):
    (v, f), target = CASES[case]
    v2, f2 = _isotropic_remesh(v, f, target)
    # Really another tessellation: new vertices, a few thousand of them.
    assert 1500 < len(v2) < 5000
    old = {tuple(x) for x in np.round(v, 9)}
    kept = sum(tuple(x) in old for x in np.round(v2, 9))
    assert kept < 0.1 * len(v2)
    print(
        f"{case}: {len(v)} -> {len(v2)} vertices, mean edge "
        f"{mean_edge_length(v, f):.4f} -> {mean_edge_length(v2, f2):.4f}"
    )
    meshes = {"original": (v, f), "remeshed": (v2, f2)}
    d = {
        (m, p): describe(mv, mf, h=pattern(mv), radius=RADIUS, name=f"{m}-{p}")
        for m, (mv, mf) in meshes.items()
        for p, pattern in PATTERNS.items()
    }
    for p in PATTERNS:
        assert d["original", p].n_admissible == len(v)  # closed surface, small radius
        same = distance(d["original", p], d["remeshed", p])
        others = {
            (m, q): distance(d[a, p], d[m, q])
            for a in meshes
            for m in meshes
            for q in PATTERNS
            if q != p
        }
        nearest = min(others.values())
        print(
            f"  {p}: remeshed {same:.4f}, nearest other pattern {nearest:.4f} "
            f"(ratio {same / nearest:.2f})"
        )
        assert same < nearest / 3
        assert same < 0.1

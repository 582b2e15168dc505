"""SPEC points where mesh vertices lie exactly on the spheres, and the kernel's thread check."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from edgelbp.rings import Reason, edge_lbp, ring_geometry
from edgelbp.synthetic import grid_mesh, icosphere


def _h_on_grid(h: np.ndarray, width: int, p: np.ndarray, diagonal_of) -> float:
    """h at a point on an edge of the unit grid, interpolated along that edge."""
    x, y = p[0], p[1]
    i, j = np.floor(y + 1e-9), np.floor(x + 1e-9)
    fx, fy = x - j, y - i

    def at(r, c):
        return h[int(r) * width + int(c)]

    if fx < 1e-9 and fy < 1e-9:
        return at(i, j)
    if fy < 1e-9:  # horizontal edge
        return at(i, j) + fx * (at(i, j + 1) - at(i, j))
    if fx < 1e-9:  # vertical edge
        return at(i, j) + fy * (at(i + 1, j) - at(i, j))
    if abs(fx - fy) < 1e-9:  # diagonal (i, j) - (i + 1, j + 1)
        assert diagonal_of(i, j) == "main"
        return at(i, j) + fx * (at(i + 1, j + 1) - at(i, j))
    assert abs(fx + fy - 1) < 1e-9 and diagonal_of(i, j) == "anti"
    return at(i, j + 1) + fy * (at(i + 1, j) - at(i, j + 1))


def test_start_point_on_black_and_white_grid_is_the_farthest_distinct_point():
    # Integer radii on a unit grid put many vertices exactly on the spheres: each is the cut
    # point of several edges, at one place. The tie-break sums distances to distinct points.
    size, radius = 17, 5.0
    v, f = grid_mesh(size, size)
    cells = {}
    for tri in f:
        rows, cols = tri // size, tri % size
        i, j = rows.min(), cols.min()
        corners = {(r, c) for r, c in zip(rows, cols, strict=True)}
        if len(corners & {(i, j), (i + 1, j + 1)}) == 2:
            cells[(i, j)] = "main"
        elif len(corners & {(i, j + 1), (i + 1, j)}) == 2:
            cells[(i, j)] = "anti"

    def diagonal_of(i, j):
        return cells[(int(i), int(j))]

    checked = 0
    for seed in range(3):
        h = np.random.default_rng(seed).integers(0, 2, len(v)).astype(np.float64)
        res = edge_lbp(v, f, h, radius)
        for vertex in np.flatnonzero(res.admissible):
            g = ring_geometry(v, f, h, int(vertex), radius)
            ring = g.polylines[-1]
            hs = np.array([_h_on_grid(h, size, p, diagonal_of) for p in ring])
            candidates = np.flatnonzero(hs == hs.max())
            if len(candidates) < 2:
                continue
            distinct = np.unique(np.round(ring, 12), axis=0)
            sums = np.linalg.norm(ring[candidates, None] - distinct[None], axis=2).sum(axis=1)
            # The start point (ring point 0: polylines start there) is a candidate whose sum is
            # the largest, up to the 1e-9 tie.
            assert 0 in candidates, vertex
            assert sums[candidates.tolist().index(0)] >= sums.max() * (1 - 1e-9), vertex
            assert np.array_equal(g.start, ring[0])
            checked += 1
    assert checked > 50


def _spike(size: int = 15, radius: float = 5.0):
    # Vertex w = v + (3, 0, 4) lies exactly on the sphere |x - v| = 5 (no rounding: 9 + 16 = 25)
    # and all its neighbours (on the plane, at most sqrt(17) from v) are inside the ball.
    v, f = grid_mesh(size, size)
    centre = (size // 2) * size + size // 2
    w = centre + 3
    v = v.copy()
    v[w, 2] = 4.0
    assert ((v[w] - v[centre]) ** 2).sum() == radius * radius
    return v, f, centre


def test_vertex_on_the_sphere_with_its_neighbours_inside_makes_no_loop():
    v, f, centre = _spike()
    h = np.random.default_rng(0).random(len(v))
    strict = edge_lbp(v, f, h, 5.0, rings=1, hole_tolerance=0.0)
    usual = edge_lbp(v, f, h, 5.0, rings=1, hole_tolerance=0.5)
    assert usual.reason[centre] == Reason.ADMISSIBLE
    assert strict.reason[centre] == Reason.ADMISSIBLE
    assert np.array_equal(strict.values[centre], usual.values[centre])
    # The loop at the spike has zero length; the ring is the one loop on the plane.
    g = ring_geometry(v, f, h, centre, 5.0, rings=1, hole_tolerance=0.0)
    assert np.allclose(np.linalg.norm(g.polylines[0] - v[centre], axis=1), 5.0)


@pytest.mark.parametrize("values", list(itertools.permutations([0.41, 0.439, 0.945, 0.094])))
def test_a_sample_on_a_ring_point_takes_its_h_exactly(values):
    # A vertex of degree 4 on an 'alternate' grid, r = 1: its neighbours are on the sphere,
    # the ring is the square through them and P = 4 samples land on its corners.
    size = 5
    v, f = grid_mesh(size, size)
    centre = 2 * size + 2
    nbrs = [centre + 1, centre + size, centre - 1, centre - size]
    if (np.isin(f, centre).any(axis=1)).sum() != 4:
        centre = 2 * size + 1
        nbrs = [centre + 1, centre + size, centre - 1, centre - size]
    assert (np.isin(f, centre).any(axis=1)).sum() == 4
    h = np.zeros(len(v))
    h[nbrs] = values
    h[centre] = values[1]
    g = ring_geometry(v, f, h, centre, 1.0, rings=1, samples=4)
    assert g.admissible
    assert len(np.unique(g.polylines[0], axis=0)) == 4
    assert set(g.sample_h[0].tolist()) == set(values)
    assert g.values[0] == int((h[centre] < np.array(values)).sum())


@pytest.mark.parametrize("seed", [145, 183, 218])
def test_flipping_every_face_keeps_inner_ring_starts_at_mirror_ties(seed):
    # On the unjittered icosphere with h in {0, 1, 2}, an inner ring can have two points at the
    # same distance from p~ with the same h. Breaking that tie counter-clockwise turned with
    # the normal, so flipping the faces moved the start and changed the code (these seeds did,
    # e.g. [8, 9] -> [7, 9]); the first in the canonical traversal does not turn.
    v, f = icosphere(2)
    rng = np.random.default_rng(seed)
    h = rng.integers(0, 3, len(v)).astype(float)
    f = np.where((rng.uniform(size=len(f)) < 0.5)[:, None], f[:, ::-1], f)
    params = {"rings": 2, "samples": 9, "hole_tolerance": 0.0}
    a = edge_lbp(v, f, h, 1.16, **params)
    b = edge_lbp(v, np.ascontiguousarray(f[:, ::-1]), h, 1.16, **params)
    assert a.admissible.sum() > 100
    assert np.array_equal(a.values, b.values) and np.array_equal(a.transitions, b.transitions)
    assert np.array_equal(a.start, b.start, equal_nan=True)

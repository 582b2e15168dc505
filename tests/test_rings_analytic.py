"""Cases whose answer is known in closed form: constant and flat signals, linear ramps, and the
ring perimeters on spheres and cylinders."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp.rings import edge_lbp, ring_geometry
from edgelbp.synthetic import cylinder, grid_mesh, icosphere, torus


def _jittered_grid(n: int, amplitude: float, seed: int):
    """Unit grid with x, y jittered by up to ``amplitude``; 0.2 keeps every triangle CCW."""
    v, f = grid_mesh(n, n)
    rng = np.random.default_rng(seed)
    v = v.copy()
    v[:, :2] += amplitude * rng.uniform(-1.0, 1.0, size=(len(v), 2))
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)  # still a plane, unfolded
    return v, f


def _ramp_value(samples: int) -> int:
    """edgeLBP of h = x on a plane: sample j sits at angle 2 pi j / P from the brightest point."""
    return int(np.sum(np.cos(2 * np.pi * np.arange(samples) / samples) > 0))


def test_ramp_value_closed_form():
    assert _ramp_value(15) == 7 and _ramp_value(7) == 3 and _ramp_value(5) == 3


# --------------------------------------------------------------------------------------------
# constant and flat signals
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mesh",
    [
        grid_mesh(20, 20),
        _jittered_grid(20, 0.2, 0),
        icosphere(3),
        torus(3.0, 1.0, 48, 16),
    ],
    ids=["grid", "jittered-grid", "icosphere", "torus"],
)
@pytest.mark.parametrize("constant", [0.0, 0.3, -7.25, 1e9])
def test_constant_signal_gives_zero(mesh, constant):
    v, f = mesh
    edge = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    res = edge_lbp(v, f, np.full(len(v), constant), 3.0 * edge, rings=5, samples=15)
    assert res.n_admissible > 0
    assert np.all(res.values[res.admissible] == 0)
    assert np.all(res.transitions[res.admissible] == 0)


@pytest.mark.parametrize("pattern", ["checkerboard", "stripes"])
def test_flat_regions_of_black_and_white_patterns_give_zero(pattern):
    """Every vertex whose rings lie in one flat colour has value 0 on every ring.

    h takes two values; interpolating between equal values must give exactly that value, or
    the strict comparison h(v) < h(s) turns rounding into bits (SPEC.md, cut points).
    """
    v, f = _jittered_grid(50, 0.2, 3)
    ideal = np.round(v[:, :2])  # the pixel each vertex came from
    if pattern == "checkerboard":
        cell = np.floor(ideal / 15.0).astype(int)
        h = np.where((cell[:, 0] + cell[:, 1]) % 2 == 0, 0.0, 100.0)
    else:
        h = np.where(np.floor((ideal[:, 0] + 0.5 * ideal[:, 1]) / 18.0) % 2 == 0, 23.5, 87.25)
    radius = 2.0
    res = edge_lbp(v, f, h, radius, rings=5, samples=15)
    # A ring's cut points and samples lie on edges with an endpoint within radius + the
    # longest edge of v: if all those vertices share h(v), no bit can be set.
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    longest = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1).max()
    dist = np.linalg.norm(v[:, None, :2] - v[None, :, :2], axis=2)
    flat = np.array([np.all(h[dist[i] <= radius + longest] == h[i]) for i in range(len(v))])
    check = flat & res.admissible
    assert check.sum() > 400
    assert np.all(res.values[check] == 0) and np.all(res.transitions[check] == 0)
    # And the pattern's edges are seen: a dark vertex next to the bright side (a bright vertex
    # within 1.2) has a quarter or more of its largest ring bright, so some of its 15 samples.
    bright_near = np.array([np.any(h[dist[i] <= 1.2] > h[i]) for i in range(len(v))])
    edge = res.admissible & bright_near
    assert edge.sum() > 50 and np.all(res.values[edge, -1] > 0)


# --------------------------------------------------------------------------------------------
# linear ramps
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("diagonal", ["alternate", "same"])
@pytest.mark.parametrize(("samples", "radius"), [(15, 10.0), (15, 3.0), (7, 7.5), (21, 5.0)])
def test_ramp_on_regular_grid(diagonal, samples, radius):
    """On the regular grid every ring is symmetric about the x axis: exact for all rings."""
    v, f = grid_mesh(30, 30, diagonal=diagonal)
    expected = _ramp_value(samples)
    for h in (v[:, 0], -v[:, 1], 2.5 * v[:, 0] - 40.0):
        res = edge_lbp(v, f, h.copy(), radius, rings=5, samples=samples)
        assert res.n_admissible > 50
        ok = res.admissible
        assert np.all(res.values[ok] == expected)
        assert np.all(res.transitions[ok] == 2)  # one bright arc


@pytest.mark.parametrize(
    ("direction", "samples", "radius", "rings"),
    [
        (0.0, 15, 12.0, 3),
        (0.0, 7, 10.0, 5),
        (0.0, 5, 10.0, 5),
        (37.0, 7, 12.0, 3),
        (37.0, 9, 12.0, 2),
        (61.0, 9, 12.0, 2),
    ],
)
def test_ramp_on_irregular_plane(direction, samples, radius, rings):
    """Jittered grid, h = u . x: exact when the rings are resolved within P's angular margin.

    Sample j sits at 2 pi j / P from the ring's start point, which is off the ramp direction
    by up to half the largest gap between the ring's cut points (the brightest cut of the
    largest ring, and on inner rings the cut closest to it). The value is the closed form as
    long as that offset stays below the margin, 90 - 360 j / P degrees at the sample nearest a
    quarter turn: 6 degrees for P = 15, 12.9 for P = 7, 10 for P = 9. Along the grid's x axis the
    horizontal edges put a cut near angle 0 on every ring; in other directions rings of 4 to 6
    edge lengths and up keep the offset inside the margins chosen here.
    """
    v, f = _jittered_grid(60, 0.2, 11)
    expected = _ramp_value(samples)
    theta = np.deg2rad(direction)
    u = np.array([np.cos(theta), np.sin(theta), 0.0])
    res = edge_lbp(v, f, v @ u, radius, rings=rings, samples=samples)
    ok = res.admissible
    assert ok.sum() > 1000
    assert np.all(res.values[ok] == expected)
    assert np.all(res.transitions[ok] == 2)
    # The start point is the brightest point of the largest ring: nearly along the ramp.
    d = res.start[ok] - v[ok]
    assert np.allclose(np.linalg.norm(d, axis=1), radius)
    assert np.all(d @ u > 0.99 * radius)


# --------------------------------------------------------------------------------------------
# ring perimeters
# --------------------------------------------------------------------------------------------


def _sphere_cylinder_curve_length(a: float, r: float, n: int = 400_001) -> float:
    """Length of {x on the cylinder of radius a : |x - v| = r} for v on it (r < 2a).

    With v = (a, 0, 0) and x = (a cos phi, a sin phi, z), |x - v|^2 = 4 a^2 sin^2(phi / 2) + z^2,
    so phi = 2 asin(r cos t / (2a)), z = r sin t, t in [0, 2 pi) is a smooth parametrisation;
    a dense polyline over it measures the curve.
    """
    t = np.linspace(0.0, 2 * np.pi, n)
    phi = 2.0 * np.arcsin(r * np.cos(t) / (2.0 * a))
    curve = np.column_stack([a * np.cos(phi), a * np.sin(phi), r * np.sin(t)])
    assert np.allclose(np.linalg.norm(curve - [a, 0.0, 0.0], axis=1), r)
    return float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())


def test_sphere_cylinder_curve_length():
    # Small r: nearly the circle of radius r; large r: longer than the circle (it bends
    # around the cylinder). Cross-check with the other parametrisation, z(phi) on two branches.
    assert np.isclose(_sphere_cylinder_curve_length(1.0, 1e-3), 2 * np.pi * 1e-3, rtol=1e-6)
    for a, r in [(1.0, 0.9), (2.0, 3.1)]:
        phi_max = np.arccos(1.0 - r * r / (2.0 * a * a))
        phi = phi_max * np.sin(np.linspace(-np.pi / 2, np.pi / 2, 400_001))
        z = np.sqrt(np.maximum(r * r - 2.0 * a * a * (1.0 - np.cos(phi)), 0.0))
        upper = np.column_stack([a * np.cos(phi), a * np.sin(phi), z])
        branches = 2.0 * np.linalg.norm(np.diff(upper, axis=0), axis=1).sum()
        length = _sphere_cylinder_curve_length(a, r)
        assert np.isclose(length, branches, rtol=1e-7)
        assert length > 2 * np.pi * r


def test_ring_perimeters_on_sphere():
    rs = 1.0
    v, f = icosphere(4, rs)  # 2562 vertices, edges ~0.066
    rng = np.random.default_rng(0)
    h = rng.normal(size=len(v))
    worst = 0.0
    for vertex in rng.choice(len(v), 20, replace=False):
        geo = ring_geometry(v, f, h, vertex, 1.0, rings=5, samples=15)
        assert geo.admissible
        exact = 2 * np.pi * geo.radii * np.sqrt(1.0 - geo.radii**2 / (4.0 * rs**2))
        err = geo.perimeters() / exact - 1.0
        worst = max(worst, np.abs(err).max())
        assert np.all(np.abs(err) < 0.01), err
        for poly, r in zip(geo.polylines, geo.radii, strict=True):
            assert np.allclose(np.linalg.norm(poly - v[vertex], axis=1), r, atol=1e-12)
            # On the mesh, which is inscribed in the sphere.
            assert np.all(np.linalg.norm(poly, axis=1) <= rs + 1e-12)
            assert np.all(np.linalg.norm(poly, axis=1) > rs * 0.998)
    print(f"sphere ring perimeters: worst relative error {worst:.4%}")


def test_ring_perimeters_on_cylinder():
    a = 1.0
    v, f = cylinder(a, 4.0, 64, 40)  # 2624 vertices, edges ~0.1
    rng = np.random.default_rng(1)
    h = rng.normal(size=len(v))
    middle = np.flatnonzero(np.abs(v[:, 2]) < 0.5)
    exact = np.array([_sphere_cylinder_curve_length(a, r) for r in (0.3, 0.6, 0.9, 1.2, 1.5)])
    worst = 0.0
    for vertex in rng.choice(middle, 8, replace=False):
        geo = ring_geometry(v, f, h, vertex, 1.5, rings=5, samples=15)
        assert geo.admissible, geo.reason
        err = geo.perimeters() / exact - 1.0
        worst = max(worst, np.abs(err).max())
        assert np.all(np.abs(err) < 0.01), err
        for poly, r in zip(geo.polylines, geo.radii, strict=True):
            assert np.allclose(np.linalg.norm(poly - v[vertex], axis=1), r, atol=1e-12)
    print(f"cylinder ring perimeters: worst relative error {worst:.4%}")
    # Vertices whose largest ring reaches an end circle touch the boundary.
    res = edge_lbp(v, f, h, 1.5, rings=5, samples=15)
    assert not res.admissible[np.abs(v[:, 2]) > 0.5 + 1e-9].any()
    assert res.admissible[np.abs(v[:, 2]) < 0.5 - 1e-9].all()

"""edgeLBP on the grid mesh of an image is the circular image LBP (SPEC.md, last section).

One vertex per pixel (vertex ``row * width + col`` at ``x = col, y = row``), two triangles per
cell, h = the grey value plus a tiny jitter that breaks ties. Every ring is then a circle, and:

* the kernel's values equal, bit for bit, an independent planar reference written here from
  SPEC.md (circle-edge cuts sorted by angle, start at the brightest cut point of the largest
  ring, inner rings from their point closest to it, samples every L / P of arc length);
* they agree with the popcount of ``skimage.feature.local_binary_pattern`` up to the known
  differences: skimage samples at fixed angles from the x axis with bilinear interpolation and
  sets a bit on ``>=``, edgeLBP starts at the ring's brightest point, interpolates linearly
  along triangle edges and sets a bit on ``>``. The jitter removes the ``>=``/``>`` difference
  (the same jittered float array is fed to both); the sampling phase is what remains, and it is
  the main source of disagreement, growing with the radius (about 55% equal counts).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from skimage import data
from skimage.feature import local_binary_pattern

from edgelbp.rings import edge_lbp, ring_geometry
from edgelbp.synthetic import grid_mesh

P = 15


def _jittered(image: np.ndarray, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return image.astype(np.float64) + 1e-6 * rng.uniform(size=image.shape)


def _interior(shape: tuple[int, int], margin: float) -> np.ndarray:
    """Pixels farther than ``margin`` from the image border (flattened mask)."""
    rows, cols = np.divmod(np.arange(shape[0] * shape[1]), shape[1])
    dist = np.minimum.reduce([rows, cols, shape[0] - 1 - rows, shape[1] - 1 - cols])
    return dist > margin


def _popcount(codes: np.ndarray) -> np.ndarray:
    codes = codes.astype(np.int64).ravel()
    return np.array([int(c).bit_count() for c in codes])


def _skimage_counts(image: np.ndarray, radius: float) -> np.ndarray:
    with warnings.catch_warnings():
        # skimage warns on float images; floats are the point here (the jitter breaks ties).
        warnings.simplefilter("ignore", UserWarning)
        codes = local_binary_pattern(image, P, radius, method="default")
    return _popcount(codes)


def _bhattacharyya(p: np.ndarray, q: np.ndarray) -> float:
    return float(np.sqrt(max(0.0, 1.0 - np.sum(np.sqrt(p * q)))))


# --------------------------------------------------------------------------------------------
# Independent planar reference (pure numpy, SPEC.md read literally).
# --------------------------------------------------------------------------------------------


def _unique_edges(faces: np.ndarray) -> np.ndarray:
    half = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(half, axis=1), axis=0)


def _planar_ring(vertices, edges, h, v, r):
    """Cut points of the circle |x - v| = r with every edge, in counter-clockwise order.

    On a plane the ring is that circle, and consecutive cuts by angle share a triangle, so
    sorting by angle is the chaining. A vertex exactly on the circle is one cut (itself).
    """
    c = vertices[v]
    a, b = edges[:, 0], edges[:, 1]
    pa, pb = vertices[a] - c, vertices[b] - c
    d = pb - pa
    r2 = r * r
    ca, cb = np.einsum("ij,ij->i", pa, pa), np.einsum("ij,ij->i", pb, pb)
    qa, qb = np.einsum("ij,ij->i", d, d), np.einsum("ij,ij->i", pa, d)
    disc = np.sqrt(np.maximum(qb * qb - qa * (ca - r2), 0.0))
    # A vertex exactly on the circle is the cut itself (t = 0 or 1), and is counted once.
    t_lo = np.where(ca == r2, 0.0, (-qb - disc) / qa)
    t_hi = np.where(cb == r2, 1.0, (-qb + disc) / qa)
    ina, inb = ca < r2, cb < r2
    one = ina != inb
    two = ~ina & ~inb & (qb < 0) & (-qb < qa) & (ca - qb * qb / qa < r2)
    t = np.concatenate([np.where(ina, t_hi, t_lo)[one], t_lo[two], t_hi[two]])
    e = np.concatenate([np.flatnonzero(one), np.flatnonzero(two), np.flatnonzero(two)])
    on_vertex = np.where(t == 0.0, a[e], np.where(t == 1.0, b[e], -1))
    _, first = np.unique(on_vertex, return_index=True)
    keep = on_vertex < 0
    keep[first[on_vertex[first] >= 0]] = True
    t, e = t[keep], e[keep]
    points = pa[e] + t[:, None] * d[e]
    values = h[a[e]] + t * (h[b[e]] - h[a[e]])
    order = np.argsort(np.arctan2(points[:, 1], points[:, 0]))
    return points[order] + c, values[order]


def _sample(points, values, start, samples):
    points, values = np.roll(points, -start, axis=0), np.roll(values, -start)
    seg = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(samples) * cum[-1] / samples
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(points) - 1)
    u = (s - cum[i]) / seg[i]
    return values[i] + u * (np.roll(values, -1)[i] - values[i])


def _reference_values(vertices, edges, h, v, radius, rings, samples):
    near = np.linalg.norm(vertices[edges[:, 0]] - vertices[v], axis=1) < radius + 2.0
    local = edges[near]
    ring_list = [
        _planar_ring(vertices, local, h, v, radius * k / rings) for k in range(1, rings + 1)
    ]
    outer_points, outer_values = ring_list[-1]
    start = int(np.argmax(outer_values))  # jittered h: no ties
    p_tilde = outer_points[start]
    out = []
    for k, (points, values) in enumerate(ring_list):
        s = start if k == rings - 1 else int(np.argmin(np.linalg.norm(points - p_tilde, axis=1)))
        out.append(int(np.sum(h[v] < _sample(points, values, s, samples))))
    return np.array(out)


# --------------------------------------------------------------------------------------------

CASES = [
    # (image name, crop size, R_max, rings). Brick is the example: there the issue's
    # figures hold ring by ring; the crop is large enough (about 10,000 interior pixels) that
    # they measure the method, not the crop's sampling noise. R_max = 5 gives integer radii,
    # where grid vertices lie exactly on the spheres.
    ("brick", 120, 7.5, 5),
    ("brick", 120, 5.0, 5),
    # Beyond the example: a finer texture and a larger radius, where the sampling phase
    # (brightest point against angle 0) costs agreement on the outer rings.
    ("grass", 50, 7.5, 5),
    ("brick", 60, 10.0, 5),
]
STRICT = {("brick", 120, 7.5), ("brick", 120, 5.0)}


@pytest.fixture(scope="module")
def computed():
    out = {}
    for name, size, radius, rings in CASES:
        image = _jittered(getattr(data, name)()[:size, :size])
        v, f = grid_mesh(size, size)
        out[name, size, radius] = (image, v, f, edge_lbp(v, f, image.ravel(), radius, rings, P))
    return out


@pytest.mark.parametrize(("name", "size", "radius", "rings"), CASES)
def test_interior_pixels_are_admissible(computed, name, size, radius, rings):
    image, v, f, res = computed[name, size, radius]
    interior = _interior(image.shape, radius + 1.0)
    assert interior.sum() > 500
    assert res.admissible[interior].all(), res.reason_counts()
    assert np.array_equal(res.radii, radius * np.arange(1, rings + 1) / rings)
    ok = res.admissible
    assert np.all((res.values[ok] >= 0) & (res.values[ok] <= P))
    assert np.all(res.values[~ok] == -1)
    # Pixels within R_max of the border see the boundary inside their largest ring.
    near_border = ~_interior(image.shape, radius - 1e-9)
    assert not res.admissible[near_border].any()


@pytest.mark.parametrize(("name", "size", "radius", "rings"), CASES)
def test_matches_planar_reference_exactly(computed, name, size, radius, rings):
    image, v, f, res = computed[name, size, radius]
    h = image.ravel()
    edges = _unique_edges(f)
    rng = np.random.default_rng(1)
    pixels = rng.choice(np.flatnonzero(_interior(image.shape, radius + 1.0)), 60, replace=False)
    for p in pixels:
        expected = _reference_values(v, edges, h, p, radius, rings, P)
        assert np.array_equal(res.values[p], expected), (p, res.values[p], expected)


@pytest.mark.parametrize(("name", "size", "radius", "rings"), CASES)
def test_agrees_with_skimage_local_binary_pattern(computed, name, size, radius, rings):
    image, v, f, res = computed[name, size, radius]
    interior = _interior(image.shape, radius + 1.0)
    diffs, bhatt, bc = [], [], []
    for k, r in enumerate(res.radii):
        ours = res.values[interior, k].astype(np.int64)
        theirs = _skimage_counts(image, r)[interior]
        d = ours - theirs
        diffs.append(d)
        p_ours = np.bincount(ours, minlength=P + 1) / ours.size
        p_theirs = np.bincount(theirs, minlength=P + 1) / theirs.size
        bhatt.append(_bhattacharyya(p_ours, p_theirs))
        bc.append(np.sum(np.sqrt(p_ours * p_theirs)))
        print(
            f"{name} {size}x{size} r={r:.2f}: equal {np.mean(d == 0):.3f}, "
            f"within 1 {np.mean(np.abs(d) <= 1):.3f}, within 2 {np.mean(np.abs(d) <= 2):.3f}, "
            f"mean diff {d.mean():+.3f}, Bhattacharyya {bhatt[-1]:.3f}"
        )
        # No bias on any ring, and each ring's histogram close to the image LBP's.
        assert abs(d.mean()) <= 0.1
        if (name, size, radius) in STRICT:
            if r >= 1.5:  # the figures, ring by ring
                assert np.mean(np.abs(d) <= 1) >= 0.88
                assert np.mean(np.abs(d) <= 2) >= 0.97
                assert bhatt[-1] <= 0.1
        else:
            # The sampling phase costs agreement as the ring grows, never this much.
            assert bhatt[-1] <= 0.12
            assert np.mean(np.abs(d) <= 1) >= 0.80 and np.mean(np.abs(d) <= 2) >= 0.95
    d = np.concatenate(diffs)
    # The figures, over all rings of the vertex: within one >= 88%, within two >= 97%.
    assert np.mean(np.abs(d) <= 1) >= 0.88
    assert np.mean(np.abs(d) <= 2) >= 0.97
    assert abs(d.mean()) <= 0.1
    # Exact equality is not the expectation (about 55%), but it is far above chance.
    assert 0.40 <= np.mean(d == 0) <= 0.75
    # The two descriptors (per-ring histograms, SPEC.md's Bhattacharyya over D / N_r).
    descriptor_distance = np.sqrt(max(0.0, 1.0 - np.mean(bc)))
    print(f"{name} descriptor Bhattacharyya {descriptor_distance:.3f}")
    assert descriptor_distance <= 0.1


def test_ring_geometry_is_the_circle():
    """ring_geometry's polylines on the grid: points on the circle, CCW, closed, 2 pi r long."""
    image = _jittered(data.brick()[:30, :30])
    v, f = grid_mesh(30, 30)
    for radius in (7.5, 10.0):
        pixel = 15 * 30 + 14
        geo = ring_geometry(v, f, image.ravel(), pixel, radius, 5, P)
        assert geo.admissible
        res = edge_lbp(v, f, image.ravel(), radius, 5, P)
        assert np.array_equal(geo.values, res.values[pixel])
        assert np.array_equal(geo.start, res.start[pixel])
        assert np.allclose(geo.normal, [0.0, 0.0, 1.0])
        for k, (poly, r) in enumerate(zip(geo.polylines, geo.radii, strict=True)):
            rel = poly - v[pixel]
            assert np.allclose(np.linalg.norm(rel, axis=1), r, rtol=1e-12, atol=1e-12)
            # Counter-clockwise once around. A grid vertex exactly on the circle (integer radii)
            # may appear more than once in a row: zero-length segments, harmless.
            angle = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
            assert np.all(np.diff(angle) >= 0) and angle[-1] - angle[0] < 2 * np.pi
            assert len(np.unique(poly.round(12), axis=0)) > 8
            # Chords of the circle are a little shorter than the arc.
            perimeter = geo.perimeters()[k]
            assert 2 * np.pi * r * 0.99 < perimeter < 2 * np.pi * r
            # The bits are h(v) < h(sample), and the largest ring starts at its brightest cut.
            assert np.array_equal(geo.bits[k], image.ravel()[pixel] < geo.sample_h[k])
            assert geo.values[k] == geo.bits[k].sum()
        assert np.allclose(geo.start, geo.polylines[-1][0])
        assert np.allclose(geo.samples[-1, 0], geo.start)

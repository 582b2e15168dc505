"""Admissibility and robustness: boundaries, handles, non-manifold edges, unwelded seams, long
edges cut twice, holes, unreferenced vertices, degenerate faces, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp.errors import MeshError, ParameterError, SignalError
from edgelbp.rings import Reason, edge_lbp, ring_geometry
from edgelbp.synthetic import disc, grid_mesh, icosphere, torus, triangle_lattice

P = 15


def _smooth_signal(v: np.ndarray, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.sin(v[:, 0]) + np.cos(0.7 * v[:, 1]) + 0.3 * v[:, 2] + 0.1 * rng.normal(size=len(v))


# --------------------------------------------------------------------------------------------
# boundaries, handles, non-manifold edges, seams
# --------------------------------------------------------------------------------------------


def test_disc_boundary():
    v, f = disc(10.0, 10)  # unit spacing, boundary polygon inscribed in the circle of radius 10
    radius = 3.0
    res = edge_lbp(v, f, _smooth_signal(v), radius, rings=3, samples=P)
    rho = np.linalg.norm(v[:, :2], axis=1)
    # The boundary chords lie inside the circle, so at rho = 7 the ball already reaches them.
    near = rho > 10.0 - radius - 1e-9
    assert np.all(res.reason[near] == Reason.BOUNDARY)
    assert np.all(res.values[near] == -1) and np.all(res.transitions[near] == -1)
    assert np.all(np.isnan(res.start[near]))
    assert res.admissible[~near].all()
    assert (~near).sum() == 1 + 3 * 6 * 7  # circles 0..6
    assert res.reason_counts() == {"admissible": int((~near).sum()), "boundary": int(near.sum())}


def test_torus_small_rings_admissible_large_rings_multiply_connected():
    v, f = torus(3.0, 1.0, 96, 32)  # 3072 vertices
    h = _smooth_signal(v)
    small = edge_lbp(v, f, h, 0.6, rings=5, samples=P)
    assert small.admissible.all()
    # A ball of radius 2.5 swallows the whole cross-section of the tube around any vertex: the
    # region is a piece of tube, bounded by two loops of about the same length.
    large = edge_lbp(v, f, h, 2.5, rings=5, samples=P)
    assert np.all(large.reason == Reason.MULTIPLY_CONNECTED)
    assert large.reason_counts() == {"multiply_connected": len(v)}
    # Still multiply connected when any second loop shorter than the longest is tolerated.
    lenient = edge_lbp(v, f, h, 2.5, rings=5, samples=P, hole_tolerance=0.9)
    assert np.all(lenient.reason == Reason.MULTIPLY_CONNECTED)


def _three_sheets(width: int = 31, depth: int = 12):
    """Three half-planes sharing the x axis (a non-manifold 'book' with three pages)."""
    gv, gf = grid_mesh(depth + 1, width)  # x = col, y = row
    n = len(gv)
    x, d = gv[:, 0], gv[:, 1]
    pages = [
        np.column_stack([x, d, 0 * d]),  # y >= 0
        np.column_stack([x, -d, 0 * d]),  # y <= 0
        np.column_stack([x, 0 * d, d]),  # z >= 0
    ]
    spine = np.flatnonzero(d == 0)
    rest = np.flatnonzero(d != 0)
    vertices = [pages[0]]
    faces = [gf]
    for k in (1, 2):
        index = np.empty(n, dtype=np.int64)
        index[spine] = spine  # the first page's spine vertices, shared
        index[rest] = sum(len(x) for x in vertices) + np.arange(len(rest))
        vertices.append(pages[k][rest])
        # The mirrored page keeps its normal +z by flipping its faces.
        faces.append(index[gf][:, ::-1] if k == 1 else index[gf])
    v = np.concatenate(vertices)
    distance_to_spine = np.hypot(v[:, 1], v[:, 2])
    return v, np.concatenate(faces), distance_to_spine


def test_nonmanifold_edges():
    v, f, spine_distance = _three_sheets()
    radius = 3.0
    res = edge_lbp(v, f, _smooth_signal(v), radius, rings=3, samples=P)
    x = v[:, 0]
    far_from_rim = (x > radius + 1) & (x < 30 - radius - 1) & (spine_distance < 12 - radius - 1)
    # The ball holds a spine vertex: the region reaches the edges with three faces.
    near_spine = far_from_rim & (spine_distance <= 2.0)
    assert near_spine.sum() > 100
    assert np.all(res.reason[near_spine] == Reason.NON_MANIFOLD)
    # No spine point within the ball, nor any face of the spine: an ordinary interior vertex.
    clear = far_from_rim & (spine_distance >= 4.0)
    assert clear.sum() > 100 and res.admissible[clear].all()
    # Near the spine and the rim at once: not admissible, for one of the two reasons.
    both = (spine_distance <= 2.0) & ~far_from_rim
    assert np.all(np.isin(res.reason[both], [Reason.NON_MANIFOLD, Reason.BOUNDARY]))


def test_unwelded_seam_is_a_boundary():
    """Duplicate vertices along a column: the two sides no longer share edges."""
    size, seam = 30, 15
    v, f = grid_mesh(size, size)
    col = np.arange(len(v)) % size
    h = _smooth_signal(v)
    copies = np.flatnonzero(col == seam)
    new_index = np.arange(len(v))
    new_index[copies] = len(v) + np.arange(len(copies))
    right = (v[f][:, :, 0].min(axis=1) >= seam) & (v[f][:, :, 0].max(axis=1) > seam)
    f_split = f.copy()
    f_split[right] = new_index[f[right]]
    v_split = np.concatenate([v, v[copies]])
    h_split = np.concatenate([h, h[copies]])
    radius = 3.0
    split = edge_lbp(v_split, f_split, h_split, radius, rings=3, samples=P)
    welded = edge_lbp(v, f, h, radius, rings=3, samples=P)
    x = v_split[:, 0]
    assert np.all(split.reason[np.abs(x - seam) < radius] == Reason.BOUNDARY)
    # Away from the seam nothing changed.
    far = np.abs(v[:, 0] - seam) > radius + 1.5
    assert welded.admissible[far].sum() > 200
    assert np.array_equal(split.values[: len(v)][far], welded.values[far])
    assert np.array_equal(split.admissible[: len(v)][far], welded.admissible[far])


# --------------------------------------------------------------------------------------------
# long edges: rings smaller than the edges, cut twice
# --------------------------------------------------------------------------------------------


def _edges(f: np.ndarray) -> np.ndarray:
    half = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return np.unique(np.sort(half, axis=1), axis=0)


def _segment_cuts(pa, pb, r):
    """Sorted parameters t in (0, 1) where segment pa -> pb (relative to v) crosses |x| = r."""
    d = pb - pa
    a, b, c = d @ d, pa @ d, pa @ pa - r * r
    disc_ = b * b - a * c
    if disc_ <= 0:
        return []
    s = np.sqrt(disc_)
    return [t for t in ((-b - s) / a, (-b + s) / a) if 0.0 < t < 1.0]


def _reference_ring(v, f, vertex, r):
    """SPEC.md's discrete ring, face by face: walk each face's boundary; every stretch outside
    the ball, from an exit cut to the next entry cut, is closed by one chord. Returns the total
    chord length, the distinct cut points and how many edges are cut twice. (Only valid when
    every face that the sphere cuts belongs to the component of the vertex.)"""
    c = v[vertex]
    length = 0.0
    for face in f:
        walk = []  # (point, leaving) in boundary order
        for j in range(3):
            a, b = face[j], face[(j + 1) % 3]
            pa, pb = v[a] - c, v[b] - c
            for t in _segment_cuts(pa, pb, r):
                p = pa + t * (pb - pa)
                # Leaving the ball if moving along the walk increases |x|.
                walk.append((p, p @ (pb - pa) > 0))
        if not walk:
            continue
        start = next(i for i, (_, leaving) in enumerate(walk) if leaving)
        walk = walk[start:] + walk[:start]
        for i in range(0, len(walk), 2):
            (p, leaving), (q, entering) = walk[i], walk[(i + 1) % len(walk)]
            assert leaving and not entering
            length += np.linalg.norm(q - p)
    points, twice = [], 0
    for a, b in _edges(f):
        ts = _segment_cuts(v[a] - c, v[b] - c, r)
        twice += len(ts) == 2
        points += [v[a] + t * (v[b] - v[a]) for t in ts]
    return length, np.array(points), twice


def _on_common_face(v, f, p, q, tol=1e-9):
    """Do points p and q lie on one triangle of the mesh?"""
    for face in f:
        a, b, c = v[face]
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        ok = True
        for x in (p, q):
            if abs((x - a) @ n) > tol:
                ok = False
                break
            # Barycentric coordinates in the face's plane.
            m = np.column_stack([b - a, c - a])
            lam, *_ = np.linalg.lstsq(m, x - a, rcond=None)
            if lam.min() < -tol or lam.sum() > 1 + tol:
                ok = False
                break
        if ok:
            return True
    return False


def _check_rings_against_reference(v, f, vertex, radius, rings, expect_twice=True):
    h = _smooth_signal(v)
    geo = ring_geometry(v, f, h, vertex, radius, rings=rings, samples=P)
    assert geo.admissible, geo.reason
    near = np.flatnonzero(np.linalg.norm(v[f].mean(axis=1) - v[vertex], axis=1) < radius + 4.0)
    local = f[near]
    twice_total = 0
    results = []
    for poly, r in zip(geo.polylines, geo.radii, strict=True):
        length, points, twice = _reference_ring(v, local, vertex, r)
        twice_total += twice
        # Same points as the reference (as a set), each on the sphere, and the same length.
        distinct = np.unique(poly.round(9), axis=0)
        assert len(distinct) == len(points)
        gap = np.linalg.norm(distinct[:, None, :] - points[None, :, :], axis=2).min(axis=1)
        assert gap.max() < 1e-9
        assert np.allclose(np.linalg.norm(poly - v[vertex], axis=1), r, atol=1e-12)
        perimeter = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum()
        assert np.isclose(perimeter, length, rtol=1e-9)
        # Closed: every segment, the last one back to the start included, crosses one face.
        for i in range(len(poly)):
            assert _on_common_face(v, local, poly[i], poly[(i + 1) % len(poly)])
        results.append((r, len(points), perimeter, twice))
    if expect_twice:
        assert twice_total > 0, "no edge was cut twice: the case does not test what it should"
    return results


def test_equilateral_lattice_rings_cut_link_edges_twice():
    """Rings between sqrt(3)/2 and 1 edge cut each edge opposite the vertex twice."""
    v, f = triangle_lattice(14, 14)
    vertex = 7 * 14 + 7
    results = _check_rings_against_reference(v, f, vertex, 0.95, rings=5)
    for r, n_points, perimeter, twice in results:
        print(
            f"lattice r={r:.2f}: {n_points} points, {twice} edges cut twice, "
            f"perimeter / 2 pi r = {perimeter / (2 * np.pi * r):.4f}"
        )
        if r < np.sqrt(3) / 2:
            assert n_points == 6 and twice == 0
            assert np.isclose(perimeter, 6 * r)  # the inscribed hexagon
        else:
            assert n_points == 18 and twice == 6
        # The polygon inscribed in the circle: within a few % of 2 pi r.
        assert 0.95 * 2 * np.pi * r < perimeter < 2 * np.pi * r


def test_long_thin_triangles_in_general_position():
    """Triangles 3 long and 0.5 high, the plane turned into general position in space."""
    v, f = triangle_lattice(21, 13)
    v[:, 0] *= 3.0
    v[:, 1] *= 0.5 / (np.sqrt(3.0) / 2.0)
    rng = np.random.default_rng(5)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    v = v @ q.T + [1.0, -2.0, 3.0]
    vertex = 10 * 13 + 6  # at (3, 5) before the motion, the middle of the parallelogram
    results = _check_rings_against_reference(v, f, vertex, 0.95, rings=5)
    for r, n_points, perimeter, twice in results:
        print(
            f"thin triangles r={r:.2f}: {n_points} points, {twice} edges cut twice, "
            f"perimeter / 2 pi r = {perimeter / (2 * np.pi * r):.4f}"
        )
        assert perimeter < 2 * np.pi * r  # inscribed
        if r > 0.5:  # the long edges of the next rows (0.5 away) are cut twice
            assert twice >= 2 and n_points >= 10
            assert perimeter > 0.9 * 2 * np.pi * r  # a 10-gon inscribed in the circle
        else:  # only the six spokes, at uneven angles: a flat hexagon
            assert n_points == 6 and twice == 0


def test_coarse_icosphere_rings_smaller_than_edges():
    v, f = icosphere(1)  # edges ~0.55-0.62 on the unit sphere
    edge = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1)
    assert edge.min() > 0.5
    # Vertex 0 (degree 5) has its neighbours at 0.5465 and the edges between them at 0.4508:
    # the largest ring, 0.53, cuts those five edges twice.
    results = _check_rings_against_reference(v, f, 0, 0.53, rings=5)
    assert [n for _, n, _, _ in results] == [5, 5, 5, 5, 15]
    assert results[-1][3] == 5
    # Every vertex (degree 5 or 6) is admissible with rings under the edge length.
    res = edge_lbp(v, f, _smooth_signal(v), 0.53, rings=5, samples=P)
    assert res.admissible.all()


# --------------------------------------------------------------------------------------------
# holes (a vertex poking out of the sphere), unreferenced vertices, degenerate faces
# --------------------------------------------------------------------------------------------


def test_spike_makes_a_hole_that_only_the_strict_reading_rejects():
    v, f = grid_mesh(30, 30)
    v = v.copy()
    centre = 15 * 30 + 15
    spike = centre + 1  # a neighbour, lifted far out of the largest sphere
    v[spike, 2] = 6.0
    h = _smooth_signal(v)
    geo = ring_geometry(v, f, h, centre, 3.5, rings=5, samples=P)
    assert geo.admissible
    strict = edge_lbp(v, f, h, 3.5, rings=5, samples=P, hole_tolerance=0.0)
    lenient = edge_lbp(v, f, h, 3.5, rings=5, samples=P, hole_tolerance=0.5)
    assert strict.reason[centre] == Reason.MULTIPLY_CONNECTED
    assert lenient.admissible[centre]
    assert np.array_equal(lenient.values[centre], geo.values)
    # The ring ignores the hole: it is the longest loop, a circle of radius 3.5 on the plane.
    assert 0.98 * 2 * np.pi * 3.5 < geo.perimeters()[-1] < 2 * np.pi * 3.5


def test_unreferenced_vertices_are_never_admissible():
    v, f = grid_mesh(20, 20)
    h = _smooth_signal(v)
    extra = np.array([[5.0, 5.0, 0.0], [100.0, 0.0, 0.0], [9.5, 9.5, 0.0]])
    base = edge_lbp(v, f, h, 3.0, rings=3, samples=P)
    res = edge_lbp(np.concatenate([v, extra]), f, np.concatenate([h, [0.0, 1.0, 2.0]]), 3.0, 3, P)
    assert np.all(res.reason[len(v) :] == Reason.UNREFERENCED)
    assert np.all(res.values[len(v) :] == -1) and np.all(np.isnan(res.start[len(v) :]))
    for name in ("values", "transitions", "reason", "admissible"):
        assert np.array_equal(getattr(res, name)[: len(v)], getattr(base, name)), name
    geo = ring_geometry(np.concatenate([v, extra]), f, np.zeros(len(v) + 3), len(v), 3.0, 3, P)
    assert not geo.admissible and geo.reason == Reason.UNREFERENCED and geo.polylines == []


def test_duplicate_faces_are_ignored():
    v, f = grid_mesh(20, 20)
    h = _smooth_signal(v)
    base = edge_lbp(v, f, h, 3.0, rings=3, samples=P)
    rng = np.random.default_rng(0)
    dup = f[rng.choice(len(f), 40, replace=False)]
    noisy = np.concatenate([f, dup, dup[:10, ::-1], np.roll(dup[10:20], 1, axis=1)])
    res = edge_lbp(v, noisy[rng.permutation(len(noisy))], h, 3.0, rings=3, samples=P)
    for name in ("values", "transitions", "reason", "admissible"):
        assert np.array_equal(getattr(res, name), getattr(base, name)), name


def test_zero_area_faces_do_not_crash():
    v, f = grid_mesh(20, 20)
    v = np.concatenate([v, v[[210]]])  # vertex 400 coincides with vertex 210
    h = _smooth_signal(v)
    degenerate = np.array(
        [
            [205, 206, 207],  # three collinear vertices of one row
            [210, 400, 211],  # two coincident vertices
            [212, 212, 213],  # a repeated index
        ]
    )
    base = edge_lbp(v[:400], f, h[:400], 3.0, rings=3, samples=P)
    res = edge_lbp(v, np.concatenate([f, degenerate]), h, 3.0, rings=3, samples=P)
    ok = res.admissible
    assert np.all((res.values[ok] >= 0) & (res.values[ok] <= P))
    assert np.all(res.values[~ok] == -1)
    assert np.all(np.isin(res.reason, [r.value for r in Reason]))
    # Vertices whose balls stay clear of the defects are unaffected.
    clear = np.linalg.norm(v[:400] - v[[205, 210, 212]][:, None], axis=2).min(axis=0) > 3.0 + 1.5
    for name in ("values", "reason"):
        assert np.array_equal(getattr(res, name)[:400][clear], getattr(base, name)[clear])


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

GRID_V, GRID_F = grid_mesh(6, 6)
GRID_H = np.arange(36, dtype=float)


@pytest.mark.parametrize("radius", [0.0, -1.0, np.nan, np.inf, -np.inf, "big", None])
def test_bad_radius(radius):
    with pytest.raises(ParameterError, match="radius"):
        edge_lbp(GRID_V, GRID_F, GRID_H, radius)
    with pytest.raises(ParameterError, match="radius"):
        ring_geometry(GRID_V, GRID_F, GRID_H, 14, radius)


@pytest.mark.parametrize("samples", [2, 0, -5, 3.5, True])
def test_bad_samples(samples):
    with pytest.raises(ParameterError, match="samples"):
        edge_lbp(GRID_V, GRID_F, GRID_H, 1.0, samples=samples)


@pytest.mark.parametrize("rings", [0, -1, 2.5])
def test_bad_rings(rings):
    with pytest.raises(ParameterError, match="rings"):
        edge_lbp(GRID_V, GRID_F, GRID_H, 1.0, rings=rings)


@pytest.mark.parametrize("hole_tolerance", [-0.1, 1.5, np.nan])
def test_bad_hole_tolerance(hole_tolerance):
    with pytest.raises(ParameterError, match="hole_tolerance"):
        edge_lbp(GRID_V, GRID_F, GRID_H, 1.0, hole_tolerance=hole_tolerance)


def _with(array, index, value):
    out = np.array(array, dtype=float)
    out[index] = value
    return out


@pytest.mark.parametrize(
    ("vertices", "faces", "match"),
    [
        (_with(GRID_V, (3, 1), np.nan), GRID_F, "(?i)nan"),
        (_with(GRID_V, (7, 2), np.inf), GRID_F, "(?i)infinite"),
        (GRID_V, _with(GRID_F, (0, 0), 36).astype(int), "(?i)indic"),
        (GRID_V, _with(GRID_F, (4, 2), -1).astype(int), "(?i)indic"),
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), "(?i)vertices|empty"),
        (GRID_V, np.zeros((0, 3), dtype=int), "(?i)faces|empty"),
        (GRID_V[:, :2], GRID_F, "(?i)shape"),
    ],
)
def test_bad_mesh(vertices, faces, match):
    h = np.zeros(len(vertices))
    with pytest.raises(MeshError, match=match):
        edge_lbp(vertices, faces, h, 1.0)


@pytest.mark.parametrize(
    ("h", "match"),
    [
        (np.zeros(35), "(?i)one value per vertex"),
        (np.zeros((36, 2)), "(?i)one value per vertex"),
        (_with(GRID_H, 5, np.nan), "(?i)nan"),
        (_with(GRID_H, 6, -np.inf), "(?i)infinite"),
        (["a"] * 36, "(?i)numeric"),
    ],
)
def test_bad_signal(h, match):
    with pytest.raises(SignalError, match=match):
        edge_lbp(GRID_V, GRID_F, h, 1.0)


def test_bad_vertex_index_for_ring_geometry():
    for vertex in (-1, 36, 2.5):
        with pytest.raises(MeshError, match="vertex"):
            ring_geometry(GRID_V, GRID_F, GRID_H, vertex, 1.0)

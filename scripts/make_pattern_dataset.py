#!/usr/bin/env python3
"""Build a pattern-retrieval dataset in the spirit of the paper's CPP set (Cups, Pots and Pans).

Every model is a base shape carrying one pattern; the class of a model is its pattern.

Base shapes. The closed meshes that ship with PyMeshLab (cow, bunny, bone, airplane, cube) and
procedural solids of revolution (cups, mugs, bowls, pans, pots, vases, a goblet, a plate, a
jar, a bottle, an amphora, a flask, a bell, a lampshade, a torus): thin-walled vessels are one
closed surface (outer wall, rounded rim, inner wall). Each is centred, scaled to unit surface
area, remeshed isotropically with PyMeshLab to the target vertex count (edge length
sqrt(2 A / (sqrt(3) n)), corrected once from the count of a first pass; a base too coarse to
reach the count, the 12-triangle cube at 100K, is split at its edge midpoints first), then
scaled to its physical size (below).
All the models of one shape share its tessellation, as in the paper where the same base mesh
took every texture.

Patterns (black-and-white, ``--variant bw``). Ten functions of the position, at a physical
period ``T`` (default 0.1 model units on the unit-area shapes: about 6.5 edges at 5K vertices,
30 at 100K): stripes, checks, dots, waves, zigzag, rings, crosses, hexagons, grid, blobs. The
planar ones are laid with a triplanar projection (each vertex projects along the axis of a
randomly rotated frame closest to its normal, with a random offset), which keeps their scale
within a factor 1.7 on any surface; "blobs" is a solid band-limited noise thresholded at 0.
A pattern covers the part of the surface on one side of a plane of random direction, placed so
that a random fraction in [0.85, 1.0] of the area is covered; the rest is plain black or plain
white (random). Vertex colours are sRGB uint8, exactly 0 or 255. The paper says only "at least
30%"; its own table says more: Hist2 (the black fraction, here) finds the right class for 61% of
its models, which needs a black fraction that varies little within a class, so a coverage that
varies little. The plain part only adds to bin 0 of every ring, so the coverage spread is what
sets the difficulty: on 200 unit-area models at 5K vertices edgeLBP's first tier is 0.94 at full
cover, 0.70 at [0.85, 1.0] and 0.40 at [0.3, 0.7] (``--coverage 0.3 0.7``).

Photographs (``--variant photo``). The texture photographs that ship with scikit-image (brick,
grass, gravel, moon, cell, coins, text, immunohistochemistry, hubble_deep_field, retina), one
class each, projected the same way (a 512-pixel tile spans 0.5 model units, prefiltered to the
vertex spacing) and degraded like the paper's archaeological fragments: coloured with a random
earthy palette (reds, ochres, browns), faded by a low-frequency contrast field, worn away in
patches to the base colour, with noise; the rest of the surface is the plain base colour.

Physical sizes (``--areas LOW HIGH``, default 0.5 2). Each shape gets a surface area
log-uniform in the range (its physical size); the tessellation is scaled with it and the pattern
keeps its period in model units, so one vertex count gives each shape another edge length in
pattern units, as on the paper's CPP models (original meshes of various sizes, 95K-107K vertices
each). ``--areas 1 1`` puts every shape at unit area, so that every model has the same edge
length: the most favourable case for meshLBP, whose rings are counted in facets (at full size
its first tier goes from 0.53 to 0.87, edgeLBP's from 0.80 to 0.82; docs/results).

Sizes. ``tiny``: 2 patterns x 2 shapes at about 2K vertices (tests, seconds). ``small``: 10
patterns x 4 shapes (cow, bunny, cup, vase) at about 5K vertices (CI, minutes). ``full``: 10 x 20
= 200 models at about 100K vertices, like the paper (a script run, not CI).

Relief (``--relief``, issue 17). The pattern in the geometry instead of the colour, in the
spirit of the SHREC'17/'20 relief benchmarks: each solid shape (RELIEF_SHAPES; a thin wall is
thinner than the rings) is remeshed isotropically at one edge length (``--edge``), the
pattern's grey height (a photograph, its features scaled to ``--widths`` edges, or a synthetic
pattern of period twice that) is displaced along the vertex normals over ``--amplitudes``
edges, and the model is remeshed lightly (2 iterations) so that each has its own tessellation.
No colour. Models ``<pattern>__<shape>__w<width>a<amplitude>``, class = pattern; ``meta.json``
holds R_max = 7 edges as ``radius``. ``small`` (the default): 6 patterns x 6 shapes x 4 levels =
144 models of 3K-7K vertices in about 3 min.

Output: ``models/<pattern>__<shape>.ply`` (binary PLY, float32 positions, uchar RGB vertex
colours), ``labels.csv`` (``name,class``) and ``meta.json`` (parameters and, per model, the
vertex count, covered fraction and background). The same arguments give byte-identical files.

Usage::

    python scripts/make_pattern_dataset.py --size small -o data/cpp-small
    python scripts/make_pattern_dataset.py --size full -o data/cpp-full --variant bw
    python scripts/make_pattern_dataset.py --relief -o data/relief
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from edgelbp._files import atomic_write_bytes, atomic_write_text  # noqa: E402
from edgelbp.io import colored_ply_bytes  # noqa: E402
from edgelbp.mesh import vertex_normals  # noqa: E402
from edgelbp.synthetic import subdivide_midpoint, surface_of_revolution  # noqa: E402

SIZES = {
    "tiny": {"patterns": ("stripes", "dots"), "shapes": ("bone", "cup"), "vertices": 2000},
    "small": {"patterns": None, "shapes": ("cow", "bunny", "cup", "vase"), "vertices": 5000},
    "full": {"patterns": None, "shapes": None, "vertices": 100_000},
}
DEFAULT_PERIOD = 0.1
COVERAGE = (0.85, 1.0)
PHOTO_TILE = 0.5  # model units spanned by a 512-pixel photograph tile
MAX_BASE_SPLITS = 5  # midpoint splits of a base too coarse for the remesher
AREAS = (0.5, 2.0)  # surface areas of the shapes, log-uniform


# --- base shapes -----------------------------------------------------------------------------


def _sample_mesh(name: str) -> Path:
    import pymeshlab

    return Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / name


def _chaikin(points: np.ndarray, iterations: int = 4) -> np.ndarray:
    """Corner-cutting subdivision of an open polyline; keeps both end points."""
    p = np.asarray(points, dtype=np.float64)
    for _ in range(iterations):
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        inner = np.empty((2 * (len(p) - 1), 2))
        inner[0::2], inner[1::2] = q, r
        p = np.vstack([p[:1], inner[1:-1], p[-1:]])
    return p


def _resample(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points equally spaced along a polyline (by arc length)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def _vessel(outer: list[tuple[float, float]], thickness: float) -> np.ndarray:
    """Closed profile of a thin-walled open vessel.

    ``outer`` runs from the bottom centre ``(0, 0)`` to the rim; the inner wall is the outer
    wall offset inward by ``thickness``, joined to it by a half-circle rim, and ends on the axis.
    """
    o = _resample(_chaikin(np.array(outer, dtype=np.float64)), 400)
    d = np.gradient(o, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    inward = np.column_stack([-d[:, 1], d[:, 0]])  # left of the direction of travel
    inner = o + thickness * inward
    inner[0, 0] = 0.0
    centre = 0.5 * (o[-1] + inner[-1])
    a0 = np.arctan2(*(o[-1] - centre)[::-1])
    angles = a0 + np.linspace(0.0, np.pi, 24)[1:-1]
    rim = centre + 0.5 * thickness * np.column_stack([np.cos(angles), np.sin(angles)])
    # The inner wall may fold near the bottom centre where the outer wall curves sharply:
    # keep it off the axis except at its end.
    profile = np.vstack([o, rim, inner[::-1]])
    profile[1:-1, 0] = np.maximum(profile[1:-1, 0], 1e-3)
    profile[0, 0] = profile[-1, 0] = 0.0
    return profile


def _upside_down(profile: np.ndarray) -> np.ndarray:
    """Mirror a profile in z; reversed too, so that the normals still point outward."""
    return np.column_stack([profile[::-1, 0], -profile[::-1, 1]])


def _solid(outline: list[tuple[float, float]]) -> np.ndarray:
    """Closed profile of a solid of revolution, from ``(0, z0)`` round to ``(0, z1)``."""
    p = _resample(_chaikin(np.array(outline, dtype=np.float64)), 500)
    p[1:-1, 0] = np.maximum(p[1:-1, 0], 1e-3)
    p[0, 0] = p[-1, 0] = 0.0
    return p


def _revolve(
    profile: np.ndarray, n_target: int, closed: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a profile at a spacing about the edge length that ``n_target`` vertices give
    on the unit-area shape (so the base has roughly twice the target's vertices)."""
    seg = np.linalg.norm(np.diff(profile, axis=0), axis=1)
    area = float(np.sum(np.pi * (profile[1:, 0] + profile[:-1, 0]) * seg))  # lateral area
    edge = np.sqrt(2.0 / (np.sqrt(3.0) * n_target)) * np.sqrt(area)  # in profile units
    around = int(np.clip(np.ceil(2 * np.pi * profile[:, 0].max() / edge), 48, 2000))
    count = int(np.clip(np.ceil(seg.sum() / edge), 64, 8000))
    p = _resample(profile, count)
    if closed:
        p = p[:-1]
    return surface_of_revolution(p[:, 0], p[:, 1], around, closed_profile=closed)


#: Profiles of the solids of revolution (r, z), and whether the profile is a closed loop.
PROFILES: dict[str, Callable[[], np.ndarray]] = {
    "cup": lambda: _vessel([(0, 0), (0.7, 0), (0.8, 0.05), (0.95, 0.6), (1.05, 1.2)], 0.07),
    "mug": lambda: _vessel([(0, 0), (0.85, 0), (0.9, 0.05), (0.9, 1.4)], 0.08),
    "bowl": lambda: _vessel([(0, 0), (0.45, 0), (0.55, 0.05), (1.0, 0.35), (1.3, 0.8)], 0.06),
    "pan": lambda: _vessel([(0, 0), (1.3, 0), (1.4, 0.05), (1.45, 0.25), (1.55, 0.45)], 0.06),
    "pot": lambda: _vessel(
        [(0, 0), (0.9, 0), (1.0, 0.1), (1.05, 0.6), (1.0, 1.1), (1.1, 1.2)], 0.07
    ),
    "vase": lambda: _vessel(
        [(0, 0), (0.4, 0), (0.5, 0.1), (0.75, 0.5), (0.6, 1.0), (0.3, 1.4), (0.45, 1.8)],
        0.05,
    ),
    "goblet": lambda: _vessel(
        [(0, 0), (0.6, 0), (0.6, 0.06), (0.12, 0.12), (0.1, 0.7), (0.55, 0.9), (0.75, 1.5)],
        0.05,
    ),
    "plate": lambda: _vessel([(0, 0), (0.9, 0), (1.3, 0.1), (1.6, 0.22)], 0.05),
    "amphora": lambda: _vessel(
        [(0, 0), (0.25, 0), (0.35, 0.2), (0.8, 0.9), (0.7, 1.4), (0.3, 1.7), (0.35, 2.0)],
        0.05,
    ),
    "flask": lambda: _vessel(
        [(0, 0), (0.5, 0), (0.95, 0.3), (0.9, 0.8), (0.3, 1.2), (0.25, 1.7)], 0.05
    ),
    "bell": lambda: _upside_down(
        _vessel([(0, 0), (0.35, 0), (0.4, 0.05), (0.45, 0.6), (0.7, 1.0), (1.0, 1.1)], 0.06)
    ),
    "jar": lambda: _solid(
        [
            (0, 0),
            (0.8, 0),
            (0.9, 0.1),
            (0.95, 0.9),
            (0.7, 1.05),
            (0.7, 1.2),
            (0.3, 1.25),
            (0.15, 1.4),
            (0, 1.4),
        ]
    ),  # fmt: skip
    "bottle": lambda: _solid(
        [
            (0, 0),
            (0.5, 0),
            (0.55, 0.05),
            (0.55, 1.1),
            (0.2, 1.5),
            (0.18, 1.9),
            (0.22, 1.95),
            (0, 1.95),
        ]
    ),  # fmt: skip
    "lampshade": lambda: _lampshade(),
    "torus": lambda: _circle(1.0, 0.35),
}

REAL = {
    "cow": "cow.obj",
    "bunny": "bunny.obj",
    "bone": "bone.ply",
    "airplane": "airplane.obj",
    "box": "cube.obj",
}

#: Table order of the full set: 5 shipped meshes and 15 solids of revolution.
ALL_SHAPES = (
    "cow", "bunny", "bone", "airplane", "box", "cup", "mug", "bowl", "pan", "pot", "vase",
    "goblet", "plate", "jar", "bottle", "amphora", "flask", "bell", "lampshade", "torus",
)  # fmt: skip


CLOSED_PROFILES = ("lampshade", "torus")


def _circle(centre_r: float, radius: float) -> np.ndarray:
    """A circle in the (r, z) half plane, counter-clockwise (outward normals), first point
    repeated at the end."""
    t = np.linspace(0.0, 2 * np.pi, 721)
    return np.column_stack([centre_r + radius * np.cos(t), radius * np.sin(t)])


def _lampshade() -> np.ndarray:
    """A truncated-cone tube (open at both ends): a closed profile loop off the axis."""
    outer = _resample(np.array([(1.0, 0.0), (0.55, 1.0)]), 200)
    t = 0.05
    d = outer[-1] - outer[0]
    inward = np.array([-d[1], d[0]]) / np.linalg.norm(d) * t
    inner = outer[::-1] + inward
    arc = lambda a, b: a + (b - a) * np.linspace(0, 1, 12)[1:-1, None]  # noqa: E731
    return np.vstack([outer, arc(outer[-1], inner[0]), inner, arc(inner[-1], outer[0]), outer[:1]])


def base_mesh(name: str, n_target: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """The raw base shape ``name`` (before normalisation and remeshing)."""
    if name in REAL:
        import pymeshlab

        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(_sample_mesh(REAL[name])))
        m = ms.current_mesh()
        return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)
    if name in PROFILES:
        return _revolve(PROFILES[name](), n_target, closed=name in CLOSED_PROFILES)
    raise SystemExit(f"unknown shape {name!r}: choose among {', '.join(ALL_SHAPES)}")


def _area(v: np.ndarray, f: np.ndarray) -> tuple[float, np.ndarray]:
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    a = 0.5 * np.linalg.norm(cross, axis=1)
    return float(a.sum()), a


def equilateral_edge(area: float, n_vertices: int) -> float:
    """Edge length of an equilateral tessellation of ``area`` with ``n_vertices`` vertices."""
    return float(np.sqrt(2.0 * area / (np.sqrt(3.0) * n_vertices)))


def normalise(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Centre at the area centroid and scale to unit surface area."""
    total, a = _area(v, f)
    centroid = (a[:, None] * v[f].mean(axis=1)).sum(axis=0) / total
    return (v - centroid) / np.sqrt(total)


def isotropic(
    v: np.ndarray, f: np.ndarray, length: float, iterations: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """PyMeshLab's isotropic explicit remeshing at edge length ``length``."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)))
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_isotropic_explicit_remeshing(
        targetlen=pymeshlab.PureValue(length), iterations=iterations, featuredeg=40
    )
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def remesh(v: np.ndarray, f: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic remeshing (PyMeshLab) of a unit-area mesh to about ``n_vertices`` vertices.

    Each of the remesher's iterations splits an edge at most once, so a base too coarse for
    the target (the 12-triangle cube at 100K vertices stops at 22K) is split at its edge
    midpoints, which leaves the surface where it is, and remeshed again.
    """
    area, _ = _area(v, f)
    for splits in range(MAX_BASE_SPLITS + 1):
        length = equilateral_edge(area, n_vertices)
        v1, _ = isotropic(v, f, length)
        length *= float(np.sqrt(len(v1) / n_vertices))
        v1, f1 = isotropic(v, f, length)
        if len(v1) >= 0.9 * n_vertices or splits == MAX_BASE_SPLITS:
            return v1, f1
        v, f = subdivide_midpoint(v, f)


# --- patterns ----------------------------------------------------------------------------------


def _frac(x: np.ndarray) -> np.ndarray:
    return x - np.floor(x)


def _stripes(u, v):
    return _frac(u) < 0.5


def _checks(u, v):
    return (np.floor(2 * u) + np.floor(2 * v)) % 2 == 0


def _dots(u, v):
    return (_frac(u) - 0.5) ** 2 + (_frac(v) - 0.5) ** 2 < 0.3**2


def _waves(u, v):
    return _frac(v + 0.35 * np.sin(2 * np.pi * u)) < 0.5


def _zigzag(u, v):
    return _frac(v + 1.2 * np.abs(2 * _frac(0.5 * u) - 1)) < 0.5


def _rings(u, v):
    r = np.hypot(_frac(u) - 0.5, _frac(v) - 0.5)
    return (r > 0.2) & (r < 0.42)


def _crosses(u, v):
    du, dv = np.abs(_frac(u) - 0.5), np.abs(_frac(v) - 0.5)
    return ((du < 0.14) & (dv < 0.4)) | ((dv < 0.14) & (du < 0.4))


def _hexagons(u, v):
    # Honeycomb outlines. Cell centres form a triangular lattice of spacing 1, the union of two
    # rectangular lattices of periods (1, sqrt 3); the nearer centre gives the hexagonal cell,
    # and the hexagon metric (largest projection on the 3 neighbour directions) is 0.5 on the
    # cell's edges.
    s3 = np.sqrt(3.0)
    qa = (u - np.round(u), v - np.round(v / s3) * s3)
    ub, vb = u - 0.5, v - 0.5 * s3
    qb = (ub - np.round(ub), vb - np.round(vb / s3) * s3)
    near_a = np.hypot(*qa) <= np.hypot(*qb)
    qu = np.where(near_a, qa[0], qb[0])
    qv = np.where(near_a, qa[1], qb[1])
    hexd = np.maximum.reduce(
        [np.abs(qu), np.abs(0.5 * qu + 0.5 * s3 * qv), np.abs(-0.5 * qu + 0.5 * s3 * qv)]
    )
    return hexd > 0.5 - 0.13


def _grid(u, v):
    return (_frac(u) < 0.28) | (_frac(v) < 0.28)


PLANAR: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "stripes": _stripes,
    "checks": _checks,
    "dots": _dots,
    "waves": _waves,
    "zigzag": _zigzag,
    "rings": _rings,
    "crosses": _crosses,
    "hexagons": _hexagons,
    "grid": _grid,
}
PATTERNS = (*PLANAR, "blobs")

PHOTOS = (
    "brick", "grass", "gravel", "moon", "cell", "coins", "text", "immunohistochemistry",
    "hubble_deep_field", "retina",
)  # fmt: skip


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def triplanar(
    points: np.ndarray, normals: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Planar coordinates: project along the axis of a random frame closest to each normal."""
    rot = _rotation(rng)
    p = points @ rot + rng.uniform(0.0, 10.0, size=3)
    n = normals @ rot
    axis = np.argmax(np.abs(n), axis=1)
    others = np.array([[1, 2], [2, 0], [0, 1]])[axis]
    rows = np.arange(len(p))
    return p[rows, others[:, 0]], p[rows, others[:, 1]]


def _blobs(points: np.ndarray, period: float, rng: np.random.Generator) -> np.ndarray:
    # Sum of 24 plane waves with random directions, wavelength ~ period, thresholded at 0.
    k = rng.normal(size=(24, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    k *= (2 * np.pi / period) * rng.uniform(0.8, 1.25, size=(24, 1))
    phase = rng.uniform(0, 2 * np.pi, size=24)
    return np.cos(points @ k.T + phase).sum(axis=1) > 0


def pattern_ink(
    name: str,
    points: np.ndarray,
    normals: np.ndarray,
    period: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Boolean ink (black) of pattern ``name`` at each point."""
    if name == "blobs":
        return _blobs(points, period, rng)
    u, v = triplanar(points, normals, rng)
    return PLANAR[name](u / period, v / period)


def covered_region(
    points: np.ndarray, weights: np.ndarray, fraction: float, rng: np.random.Generator
) -> np.ndarray:
    """Points on one side of a plane of random direction holding ``fraction`` of the weight."""
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    s = points @ d
    order = np.argsort(s, kind="stable")[::-1]
    cum = np.cumsum(weights[order]) / weights.sum()
    keep = np.zeros(len(points), dtype=bool)
    keep[order[: int(np.searchsorted(cum, fraction)) + 1]] = True
    return keep


def vertex_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    _, a = _area(v, f)
    return np.bincount(f.ravel(), weights=np.repeat(a / 3.0, 3), minlength=len(v))


# --- photographs --------------------------------------------------------------------------------


def _photo(name: str) -> np.ndarray:
    """Grey-level texture in [0, 1] from a scikit-image photograph (512 x 512)."""
    from skimage import color, data, transform

    img = getattr(data, name)()
    if img.ndim == 3:
        img = color.rgb2gray(img[..., :3])
    img = img.astype(np.float64)
    if img.max() > 1.0:
        img /= 255.0
    if name == "retina":  # the vessels, not the black border
        img = img[350:1050, 350:1050]
    if name == "hubble_deep_field":
        img = img[:800, :800]
    img = transform.resize(img, (512, 512), anti_aliasing=True)
    lo, hi = np.percentile(img, [1, 99])
    return np.clip((img - lo) / max(hi - lo, 1e-6), 0.0, 1.0)


def _sample_image(img: np.ndarray, u: np.ndarray, v: np.ndarray, sigma_px: float) -> np.ndarray:
    """Bilinear sample of a mirror-tiled image at (u, v) in tile units, prefiltered."""
    from scipy.ndimage import gaussian_filter, map_coordinates

    smooth = gaussian_filter(img, sigma=max(sigma_px, 0.0), mode="mirror")
    n = img.shape[0]

    # Mirror tiling: period 2 tiles, reflected, so that there is no seam.
    def fold(x):
        x = np.mod(x, 2.0)
        return np.where(x > 1.0, 2.0 - x, x) * (n - 1)

    return map_coordinates(smooth, [fold(v), fold(u)], order=1, mode="nearest")


def _noise(points: np.ndarray, scale: float, rng: np.random.Generator, waves: int = 16):
    k = rng.normal(size=(waves, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    k *= 2 * np.pi / scale
    phase = rng.uniform(0, 2 * np.pi, size=waves)
    return np.cos(points @ k.T + phase).sum(axis=1) / np.sqrt(waves / 2)


EARTH = np.array(
    [
        [(0.35, 0.12, 0.07), (0.80, 0.45, 0.28)],  # terracotta
        [(0.30, 0.20, 0.10), (0.85, 0.70, 0.45)],  # ochre
        [(0.20, 0.12, 0.08), (0.65, 0.50, 0.35)],  # brown
        [(0.45, 0.15, 0.10), (0.90, 0.60, 0.40)],  # red
    ]
)


def random_palette(rng: np.random.Generator) -> np.ndarray:
    """An earthy (dark, light) pair of RGB colours, shape (2, 3)."""
    return EARTH[rng.integers(len(EARTH))] * rng.uniform(0.9, 1.1)


def photo_colours(
    name: str,
    points: np.ndarray,
    normals: np.ndarray,
    edge: float,
    rng: np.random.Generator,
    palette: np.ndarray | None = None,
) -> np.ndarray:
    """Degraded, earth-coloured photograph ``name`` at each point, floats in [0, 1] (n, 3).

    ``palette`` (dark, light), shape (2, 3), is drawn from :data:`EARTH` when not given.
    """
    img = _photo(name)
    u, v = triplanar(points, normals, rng)
    px = PHOTO_TILE / img.shape[0]
    g = _sample_image(img, u / PHOTO_TILE, v / PHOTO_TILE, 0.5 * edge / px)
    fade = 0.55 + 0.45 * np.clip(0.5 + 0.35 * _noise(points, 0.6, rng), 0.0, 1.0)
    g = 0.5 + (g - 0.5) * fade
    worn = _noise(points, 0.35, rng) > 1.1
    g = g + rng.normal(0.0, 0.04, size=g.shape)
    dark, light = random_palette(rng) if palette is None else palette
    rgb = dark + np.clip(g, 0, 1)[:, None] * (light - dark)
    base = 0.5 * (dark + light)
    rgb[worn] = base + rng.normal(0.0, 0.02, size=(int(worn.sum()), 3))
    return np.clip(rgb, 0.0, 1.0)


# --- models ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Model:
    name: str
    pattern: str
    shape: str
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray  # uint8 (n, 3)
    coverage: float
    background: str


def colour_model(
    shape: str,
    pattern: str,
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    seed: int,
    shape_index: int,
    pattern_index: int,
    variant: str = "bw",
    period: float = DEFAULT_PERIOD,
    coverage: tuple[float, float] = COVERAGE,
) -> Model:
    """Imprint ``pattern`` on a remeshed base shape (deterministic in the seed and indices)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, shape_index, pattern_index]))
    normals = vertex_normals(vertices, faces)
    areas = vertex_areas(vertices, faces)
    fraction = float(rng.uniform(*coverage))
    region = covered_region(vertices, areas, fraction, rng)
    if variant == "bw":
        background = "white" if rng.random() < 0.5 else "black"
        ink = pattern_ink(pattern, vertices, normals, period, rng)
        grey = np.where(ink, 0, 255).astype(np.uint8)
        grey[~region] = 255 if background == "white" else 0
        colors = np.repeat(grey[:, None], 3, axis=1)
    else:
        # The photo is prefiltered to the vertex spacing.
        edge = equilateral_edge(float(areas.sum()), len(vertices))
        rgb = photo_colours(pattern, vertices, normals, edge, rng)
        plain = np.median(rgb, axis=0)
        rgb[~region] = plain + rng.normal(0.0, 0.01, size=(int((~region).sum()), 3))
        colors = np.round(np.clip(rgb, 0, 1) * 255).astype(np.uint8)
        background = "plain"
    return Model(
        name=f"{pattern}__{shape}",
        pattern=pattern,
        shape=shape,
        vertices=vertices,
        faces=faces,
        colors=colors,
        coverage=float(areas[region].sum() / areas.sum()),
        background=background,
    )


def sized_shape(
    name: str, n_target: int, seed: int, areas: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, float]:
    """Shape ``name`` remeshed to ``n_target`` vertices at its physical size: (V, F, area).

    A physical size per shape (log-uniform surface area): the same vertex count then means
    another edge length, while the pattern keeps its period in model units.
    """
    v0, f0 = base_mesh(name, n_target)
    v, f = remesh(normalise(v0, f0), f0, n_target)
    size_rng = np.random.default_rng(np.random.SeedSequence([seed, ALL_SHAPES.index(name), 7]))
    area = float(np.exp(size_rng.uniform(np.log(areas[0]), np.log(areas[1]))))
    return normalise(v, f) * np.sqrt(area), f, area


def _finish(root: Path, rows: list[str], meta: dict, started: float, progress: bool) -> dict:
    """Write ``labels.csv`` and ``meta.json`` (last: a set with them is complete)."""
    atomic_write_text(root / "labels.csv", "\n".join(rows) + "\n")
    atomic_write_text(root / "meta.json", json.dumps(meta, indent=2) + "\n")
    if progress:
        print(f"{len(meta['models'])} models in {time.perf_counter() - started:.0f} s -> {root}")
    return meta


def make_dataset(
    out: str | os.PathLike[str],
    *,
    size: str = "small",
    seed: int = 0,
    variant: str = "bw",
    period: float = DEFAULT_PERIOD,
    shapes: tuple[str, ...] | None = None,
    patterns: tuple[str, ...] | None = None,
    vertices: int | None = None,
    coverage: tuple[float, float] = COVERAGE,
    areas: tuple[float, float] = AREAS,
    progress: bool = True,
) -> dict:
    """Build the dataset into ``out``; returns the metadata written to ``meta.json``."""
    from tqdm import tqdm

    spec = SIZES[size]
    shapes = tuple(shapes or spec["shapes"] or ALL_SHAPES)
    classes = PHOTOS if variant == "photo" else PATTERNS
    if not patterns:
        # The tiny size takes the first classes of the variant.
        patterns = classes if spec["patterns"] is None else classes[: len(spec["patterns"])]
        if variant == "bw" and spec["patterns"] is not None:
            patterns = spec["patterns"]
    patterns = tuple(patterns)
    unknown = [p for p in patterns if p not in classes]
    if unknown:
        raise SystemExit(f"unknown pattern(s) {unknown}: choose among {', '.join(classes)}")
    n_target = int(vertices or spec["vertices"])
    root = Path(out)
    (root / "models").mkdir(parents=True, exist_ok=True)
    meta: dict = {
        "size": size,
        "seed": seed,
        "variant": variant,
        "period": period,
        "coverage_range": list(coverage),
        "area_range": list(areas),
        "target_vertices": n_target,
        "normalisation": "centred at the area centroid, surface area drawn from area_range",
        "shapes": list(shapes),
        "patterns": list(patterns),
        "models": [],
    }
    rows = ["name,class"]
    started = time.perf_counter()
    bar = tqdm(total=len(shapes) * len(patterns), disable=not progress, desc="models")
    for s_name in shapes:
        s_index = ALL_SHAPES.index(s_name)
        v, f, area = sized_shape(s_name, n_target, seed, areas)
        for p_name in patterns:
            model = colour_model(
                s_name,
                p_name,
                v,
                f,
                seed=seed,
                shape_index=s_index,
                pattern_index=classes.index(p_name),
                variant=variant,
                period=period,
                coverage=coverage,
            )
            atomic_write_bytes(
                root / "models" / f"{model.name}.ply",
                colored_ply_bytes(model.vertices, f, model.colors, "edgelbp pattern dataset"),
            )
            rows.append(f"{model.name},{p_name}")
            meta["models"].append(
                {
                    "name": model.name,
                    "class": p_name,
                    "shape": s_name,
                    "file": f"models/{model.name}.ply",
                    "n_vertices": int(len(v)),
                    "n_faces": int(len(f)),
                    "area": round(area, 6),
                    "coverage": round(model.coverage, 6),
                    "background": model.background,
                }
            )
            bar.update(1)
    bar.close()
    return _finish(root, rows, meta, started, progress)


# --- two patterns: localisation ------------------------------------------------------------

#: Two-pattern sets (``--two-patterns``): base shapes, models per shape, vertex count.
TWO_SIZES = {
    "tiny": {"shapes": ("bone", "cup"), "per_shape": 2, "vertices": 5000},
    "small": {
        "shapes": ("cow", "bunny", "cup", "vase", "bowl", "jar"),
        "per_shape": 5,
        "vertices": 20_000,
    },
    "full": {"shapes": ALL_SHAPES, "per_shape": 5, "vertices": 20_000},
}
#: Other models the queries come from: a whole sample model, or a fragment cut from one.
QUERY_SHAPES = ("bottle", "pot", "amphora", "mug")
REGION_FRACTION = (0.15, 0.4)  # area fraction of the inner pattern's region
FRAGMENT_FRACTION = (0.2, 0.35)  # area fraction of a query model a fragment keeps
WOBBLE = 0.35  # relative radial amplitude of a region's outline (its shape)


def _edge_graph(v: np.ndarray, f: np.ndarray):
    from scipy.sparse import coo_matrix

    e = np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    n = len(v)
    return coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), (n, n))


def cut_region(
    v: np.ndarray, f: np.ndarray, fraction: float, rng: np.random.Generator
) -> np.ndarray:
    """A hand-cut-like region: a wobbly geodesic disc holding about ``fraction`` of the area.

    Centred on a random vertex (area-weighted); a vertex is in when its distance along the
    mesh edges, divided by 1 + WOBBLE tanh(noise) (a low-frequency noise of the position), is
    below the area-weighted ``fraction`` quantile. Only the piece containing the centre is kept.
    """
    from scipy.sparse.csgraph import connected_components, dijkstra

    areas = vertex_areas(v, f)
    centre = int(rng.choice(len(v), p=areas / areas.sum()))
    graph = _edge_graph(v, f).tocsr()
    d = dijkstra(graph, indices=centre)
    score = d / (1.0 + WOBBLE * np.tanh(_noise(v, 0.5, rng, waves=8)))
    order = np.argsort(score, kind="stable")
    cum = np.cumsum(areas[order]) / areas.sum()
    inside = np.zeros(len(v), dtype=bool)
    inside[order[: int(np.searchsorted(cum, fraction)) + 1]] = True
    sub = graph[inside][:, inside]
    _, label = connected_components(sub, directed=False)
    keep = np.flatnonzero(inside)
    inside[:] = False
    inside[keep[label == label[np.searchsorted(keep, centre)]]] = True
    return inside


def full_colours(
    variant: str,
    pattern: str,
    v: np.ndarray,
    f: np.ndarray,
    period: float,
    rng: np.random.Generator,
    palette: np.ndarray | None,
) -> np.ndarray:
    """Pattern ``pattern`` over the whole surface, RGB floats in [0, 1] (n, 3)."""
    normals = vertex_normals(v, f)
    if variant == "bw":
        ink = pattern_ink(pattern, v, normals, period, rng)
        return np.repeat(np.where(ink, 0.0, 1.0)[:, None], 3, axis=1)
    edge = equilateral_edge(float(vertex_areas(v, f).sum()), len(v))
    return photo_colours(pattern, v, normals, edge, rng, palette=palette)


def _ply_with_truth(v: np.ndarray, f: np.ndarray, rgb: np.ndarray, truth: np.ndarray) -> bytes:
    # colored_ply_bytes' layout plus a uchar vertex property 'truth' (1 inside the region).
    n, m = len(v), len(f)
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment edgelbp two-pattern dataset\n"
        f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar truth\n"
        f"element face {m}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    vert = np.zeros(n, dtype=[("p", "<f4", 3), ("c", "u1", 3), ("t", "u1")])
    vert["p"], vert["c"], vert["t"] = v, _uint8(rgb), truth
    face = np.zeros(m, dtype=[("k", "u1"), ("i", "<i4", 3)])
    face["k"], face["i"] = 3, f
    return header + vert.tobytes() + face.tobytes()


def _uint8(rgb: np.ndarray) -> np.ndarray:
    return np.round(np.clip(rgb, 0, 1) * 255).astype(np.uint8).reshape(-1, 3)


def _submesh(v: np.ndarray, f: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces with every vertex in ``keep``, reindexed; returns (used vertex ids, faces)."""
    faces = f[keep[f].all(axis=1)]
    used = np.unique(faces)
    index = np.full(len(v), -1, dtype=np.int64)
    index[used] = np.arange(len(used))
    return used, index[faces]


def make_two_pattern_dataset(
    out: str | os.PathLike[str],
    *,
    size: str = "small",
    seed: int = 0,
    variant: str = "photo",
    period: float = DEFAULT_PERIOD,
    vertices: int | None = None,
    areas: tuple[float, float] = AREAS,
    progress: bool = True,
) -> dict:
    """Meshes carrying two patterns, a region of one inside the other (``--two-patterns``).

    Model ``<inner>_in_<outer>__<shape>_<j>``: the whole surface carries pattern ``outer``
    except a region (:func:`cut_region`: a wobbly geodesic disc, area fraction drawn from
    REGION_FRACTION, so area and outline vary) carrying ``inner``; both share one earthy palette
    (photo variant), as two decorations of one vessel do, so the patterns differ in texture,
    not in colour. The PLY has a vertex property ``truth`` (1 in the region).
    Its query, ``queries/<model>.ply``, is another model (QUERY_SHAPES) carrying ``inner`` with
    a palette of its own: the whole model for even j, a hand-cut fragment of it (a wobbly disc
    of FRAGMENT_FRACTION of its area, an open mesh) for odd j. ``labels.csv`` gives each model
    its inner pattern; ``meta.json`` has the outer pattern, region fraction and query kind.
    """
    from tqdm import tqdm

    spec = TWO_SIZES[size]
    classes = PHOTOS if variant == "photo" else PATTERNS
    n_target = int(vertices or spec["vertices"])
    root = Path(out)
    for sub in ("models", "queries"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    meta: dict = {
        "kind": "two-patterns",
        "size": size,
        "seed": seed,
        "variant": variant,
        "period": period,
        "area_range": list(areas),
        "region_fraction_range": list(REGION_FRACTION),
        "target_vertices": n_target,
        "shapes": list(spec["shapes"]),
        "models": [],
    }
    rows = ["name,class"]
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def shape_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
        if name not in meshes:
            meshes[name] = sized_shape(name, n_target, seed, areas)[:2]
        return meshes[name]

    started = time.perf_counter()
    bar = tqdm(total=len(spec["shapes"]) * spec["per_shape"], disable=not progress, desc="models")
    for s_name in spec["shapes"]:
        s_index = ALL_SHAPES.index(s_name)
        v, f = shape_mesh(s_name)
        for j in range(spec["per_shape"]):
            rng = np.random.default_rng(np.random.SeedSequence([seed, s_index, j, 2]))
            outer, inner = (str(p) for p in rng.choice(classes, size=2, replace=False))
            palette = random_palette(rng)
            fraction = float(rng.uniform(*REGION_FRACTION))
            truth = cut_region(v, f, fraction, rng)
            rgb = np.where(
                truth[:, None],
                full_colours(variant, inner, v, f, period, rng, palette),
                full_colours(variant, outer, v, f, period, rng, palette),
            )
            name = f"{inner}_in_{outer}__{s_name}_{j}"
            atomic_write_bytes(root / "models" / f"{name}.ply", _ply_with_truth(v, f, rgb, truth))
            q_shape = QUERY_SHAPES[(s_index + j) % len(QUERY_SHAPES)]
            qv, qf = shape_mesh(q_shape)
            q_rgb = full_colours(variant, inner, qv, qf, period, rng, random_palette(rng))
            kind = "fragment" if j % 2 else "model"
            if kind == "fragment":
                keep = cut_region(qv, qf, float(rng.uniform(*FRAGMENT_FRACTION)), rng)
                used, qf = _submesh(qv, qf, keep)
                qv, q_rgb = qv[used], q_rgb[used]
            atomic_write_bytes(
                root / "queries" / f"{name}.ply",
                colored_ply_bytes(qv, qf, _uint8(q_rgb), f"query for {name} ({kind})"),
            )
            areas_v = vertex_areas(v, f)
            rows.append(f"{name},{inner}")
            meta["models"].append(
                {
                    "name": name,
                    "class": inner,
                    "outer": outer,
                    "shape": s_name,
                    "file": f"models/{name}.ply",
                    "query": f"queries/{name}.ply",
                    "query_kind": kind,
                    "query_shape": q_shape,
                    "n_vertices": int(len(v)),
                    "region_fraction": round(float(areas_v[truth].sum() / areas_v.sum()), 6),
                }
            )
            bar.update(1)
    bar.close()
    return _finish(root, rows, meta, started, progress)


# --- relief: patterns displaced into the geometry ------------------------------------------

#: Solid shapes only: a thin wall (cup, vase, ...) is thinner than R_max = 7 edges, so every
#: ring there would cut both of its sides and no vertex would be admissible.
RELIEF_SHAPES = ("cow", "bunny", "bone", "airplane", "box", "jar", "bottle", "torus")
#: Relief sets (``--relief``): pattern classes, base shapes, feature widths and amplitudes (in
#: edge lengths; every width is crossed with every amplitude), edge length in model units.
RELIEF_SIZES = {
    "tiny": {
        "patterns": ("brick", "dots"),
        "shapes": ("bone", "jar"),
        "widths": (3.0,),
        "amplitudes": (0.5,),
        "edge": 0.03,
    },
    "small": {
        "patterns": ("brick", "gravel", "grass", "coins", "dots", "waves"),
        "shapes": ("cow", "bunny", "bone", "jar", "bottle", "torus"),
        "widths": (3.0, 6.0),
        "amplitudes": (0.5, 1.0),
        "edge": 0.015,
    },
    "full": {
        "patterns": (*PHOTOS, *PATTERNS),
        "shapes": RELIEF_SHAPES,
        "widths": (2.0, 3.0, 4.0, 6.0),
        "amplitudes": (0.5, 1.0),
        "edge": 0.006,
    },
}
RELIEF_RADIUS_EDGES = 7.0  # edgeLBP's R_max on the relief sets, in edges (issue 17: R ~ 7 edges)
RELIEF_SMOOTHING = 2  # one-ring averages of a black-and-white height (its steps become slopes)


def relief_height(
    pattern: str,
    v: np.ndarray,
    normals: np.ndarray,
    adjacency,
    width: float,
    edge: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Grey height in [0, 1] of ``pattern`` at each vertex, features about ``width`` wide.

    A synthetic pattern of period 2 ``width`` (its ink is the raised part; its steps are
    smoothed by RELIEF_SMOOTHING one-ring averages), or a photograph (:data:`PHOTOS`, grey level
    as height) whose tile is scaled so that its features (:func:`photo_feature_pixels`) are
    ``width`` wide, prefiltered to half an edge.
    """
    if pattern in PHOTOS:
        img = _photo(pattern)
        tile = width * img.shape[0] / photo_feature_pixels(pattern)
        u, w = triplanar(v, normals, rng)
        h = _sample_image(img, u / tile, w / tile, 0.5 * edge / (tile / img.shape[0]))
    else:
        h = pattern_ink(pattern, v, normals, 2.0 * width, rng).astype(np.float64)
        degree = np.asarray(adjacency.sum(axis=1)).ravel()
        for _ in range(RELIEF_SMOOTHING):
            h = 0.5 * h + 0.5 * (adjacency @ h) / np.maximum(degree, 1)
    # Stretched to [0, 1] between the 1st and 99th percentiles, so that the amplitude is the
    # height range whatever the photograph's contrast.
    lo, hi = np.percentile(h, [1, 99])
    return np.clip((h - lo) / max(hi - lo, 1e-12), 0.0, 1.0)


@functools.cache
def photo_feature_pixels(name: str) -> float:
    """Feature width of photograph ``name`` in pixels: 2.83 std / mean |gradient|.

    The ratio a sinusoid of period T gives T / 2 (its half period, one bump) for; on a texture
    it is the width of a typical feature, so that a tile scaled by it makes the features
    ``width`` wide whatever the photograph.
    """
    from scipy.ndimage import gaussian_filter

    img = gaussian_filter(_photo(name), 1.0, mode="mirror")
    gy, gx = np.gradient(img)
    return float(2.83 * img.std() / np.mean(np.hypot(gx, gy)))


def relief_shape(
    name: str, edge: float, seed: int, areas: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, float]:
    """Shape ``name`` at its physical size (as :func:`sized_shape`), remeshed at ``edge``."""
    v0, f0 = base_mesh(name, 5000)
    size_rng = np.random.default_rng(np.random.SeedSequence([seed, ALL_SHAPES.index(name), 7]))
    area = float(np.exp(size_rng.uniform(np.log(areas[0]), np.log(areas[1]))))
    v, f = normalise(v0, f0) * np.sqrt(area), f0
    n = 2.0 * area / (np.sqrt(3.0) * edge**2)  # the vertex count of an equilateral mesh
    # At the edge length itself (remesh()'s count correction can overshoot into its midpoint
    # splits here); a base too coarse to reach it is split at its edge midpoints first.
    for _ in range(MAX_BASE_SPLITS):
        v1, f1 = isotropic(v, f, edge)
        if len(v1) >= 0.7 * n:
            break
        v, f = subdivide_midpoint(v, f)
    return v1, f1, area


def relief_model(
    pattern: str,
    v: np.ndarray,
    f: np.ndarray,
    *,
    width: float,
    amplitude: float,
    edge: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Displace the pattern's height along the vertex normals, then remesh lightly.

    The height is centred on its mean, so the shape keeps its size; a displacement of
    ``amplitude`` edges spans the full grey range. Two remeshing iterations at ``edge`` after
    the displacement give each model its own tessellation and even out the stretched faces.
    """
    normals = vertex_normals(v, f)
    adjacency = _edge_graph(v, f).tocsr()
    adjacency.data[:] = 1.0
    h = relief_height(pattern, v, normals, adjacency, width * edge, edge, rng)
    moved = v + (amplitude * edge * (h - h.mean()))[:, None] * normals
    return isotropic(moved, f, edge, iterations=2)


def plain_ply_bytes(v: np.ndarray, f: np.ndarray, comment: str) -> bytes:
    """A binary PLY of positions and triangles only (no colour)."""
    header = (
        f"ply\nformat binary_little_endian 1.0\ncomment {comment}\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    face = np.zeros(len(f), dtype=[("k", "u1"), ("i", "<i4", 3)])
    face["k"], face["i"] = 3, f
    return header + np.asarray(v, "<f4").tobytes() + face.tobytes()


def level_name(width: float, amplitude: float) -> str:
    """Tag of a (feature width, amplitude) level in model names: ``w3a0.5``."""
    return f"w{width:g}a{amplitude:g}"


def make_relief_dataset(
    out: str | os.PathLike[str],
    *,
    size: str = "small",
    seed: int = 0,
    shapes: tuple[str, ...] | None = None,
    patterns: tuple[str, ...] | None = None,
    widths: tuple[float, ...] | None = None,
    amplitudes: tuple[float, ...] | None = None,
    edge: float | None = None,
    areas: tuple[float, float] = AREAS,
    progress: bool = True,
) -> dict:
    """Relief patterns (``--relief``): each pattern displaced into the geometry, no colour.

    Model ``<pattern>__<shape>__w<width>a<amplitude>``: shape ``shape`` at its physical size,
    remeshed isotropically at ``edge``, displaced along its vertex normals by the height map of
    ``pattern`` (:func:`relief_height`) with features ``width`` edges wide and a height range of
    ``amplitude`` edges, then remeshed lightly (:func:`relief_model`). Its class is the pattern.
    ``meta.json`` records ``radius``, edgeLBP's R_max for the set (RELIEF_RADIUS_EDGES edges).
    """
    from tqdm import tqdm

    spec = RELIEF_SIZES[size]
    shapes = tuple(shapes or spec["shapes"])
    patterns = tuple(patterns or spec["patterns"])
    widths = tuple(widths or spec["widths"])
    amplitudes = tuple(amplitudes or spec["amplitudes"])
    edge = float(edge or spec["edge"])
    classes = (*PHOTOS, *PATTERNS)
    unknown = [p for p in patterns if p not in classes]
    if unknown:
        raise SystemExit(f"unknown pattern(s) {unknown}: choose among {', '.join(classes)}")
    root = Path(out)
    (root / "models").mkdir(parents=True, exist_ok=True)
    levels = [(w, a) for w in widths for a in amplitudes]
    meta: dict = {
        "kind": "relief",
        "size": size,
        "seed": seed,
        "edge": edge,
        "radius": RELIEF_RADIUS_EDGES * edge,
        "widths_edges": list(widths),
        "amplitudes_edges": list(amplitudes),
        "area_range": list(areas),
        "shapes": list(shapes),
        "patterns": list(patterns),
        "models": [],
    }
    rows = ["name,class"]
    started = time.perf_counter()
    bar = tqdm(total=len(shapes) * len(patterns) * len(levels), disable=not progress, desc="models")
    for s_name in shapes:
        s_index = ALL_SHAPES.index(s_name)
        v, f, area = relief_shape(s_name, edge, seed, areas)
        for p_name in patterns:
            for k, (width, amplitude) in enumerate(levels):
                rng = np.random.default_rng(
                    np.random.SeedSequence([seed, s_index, classes.index(p_name), k, 3])
                )
                vm, fm = relief_model(
                    p_name, v, f, width=width, amplitude=amplitude, edge=edge, rng=rng
                )
                name = f"{p_name}__{s_name}__{level_name(width, amplitude)}"
                atomic_write_bytes(
                    root / "models" / f"{name}.ply", plain_ply_bytes(vm, fm, "edgelbp relief set")
                )
                rows.append(f"{name},{p_name}")
                meta["models"].append(
                    {
                        "name": name,
                        "class": p_name,
                        "shape": s_name,
                        "width_edges": width,
                        "amplitude_edges": amplitude,
                        "file": f"models/{name}.ply",
                        "n_vertices": int(len(vm)),
                        "n_faces": int(len(fm)),
                        "area": round(area, 6),
                    }
                )
                bar.update(1)
    bar.close()
    return _finish(root, rows, meta, started, progress)


def _range_option(parser: argparse.ArgumentParser, flag: str, default: tuple, text: str) -> None:
    parser.add_argument(
        flag,
        nargs=2,
        type=float,
        default=default,
        metavar=("LOW", "HIGH"),
        help=f"{text} (default {default[0]} {default[1]})",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", required=True, help="output folder")
    parser.add_argument("--size", choices=tuple(SIZES), default="small")
    parser.add_argument("--variant", choices=("bw", "photo"), default="bw")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--period", type=float, default=DEFAULT_PERIOD, help="pattern period")
    parser.add_argument("--vertices", type=int, default=None, help="override the vertex count")
    parser.add_argument("--shapes", nargs="+", default=None, help="override the base shapes")
    parser.add_argument("--patterns", nargs="+", default=None, help="override the patterns")
    _range_option(parser, "--coverage", COVERAGE, "range of the covered area fraction")
    _range_option(parser, "--areas", AREAS, "surface area of each shape, log-uniform (1 1: unit)")
    parser.add_argument(
        "--two-patterns",
        action="store_true",
        help="meshes carrying two patterns, a region of one inside the other, with a query "
        "each (localisation; --variant photo recommended, --size sets TWO_SIZES)",
    )
    parser.add_argument(
        "--relief",
        action="store_true",
        help="relief patterns: each pattern's grey height displaced along the normals, no "
        "colour (--size sets RELIEF_SIZES; --widths, --amplitudes, --edge override it)",
    )
    parser.add_argument("--widths", nargs="+", type=float, help="relief feature widths, edges")
    parser.add_argument("--amplitudes", nargs="+", type=float, help="relief amplitudes, edges")
    parser.add_argument("--edge", type=float, help="relief edge length in model units")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.relief:
        if any(x <= 0 for x in (*(args.widths or ()), *(args.amplitudes or ()), args.edge or 1)):
            parser.error("--widths, --amplitudes and --edge must be positive")
        make_relief_dataset(
            args.output,
            size=args.size,
            seed=args.seed,
            shapes=tuple(args.shapes) if args.shapes else None,
            patterns=tuple(args.patterns) if args.patterns else None,
            widths=tuple(args.widths) if args.widths else None,
            amplitudes=tuple(args.amplitudes) if args.amplitudes else None,
            edge=args.edge,
            areas=tuple(args.areas),
            progress=not args.quiet,
        )
        return 0
    if args.two_patterns:
        make_two_pattern_dataset(
            args.output,
            size=args.size,
            seed=args.seed,
            variant=args.variant,
            period=args.period,
            vertices=args.vertices,
            areas=tuple(args.areas),
            progress=not args.quiet,
        )
        return 0
    lo, hi = args.coverage
    if not 0.0 < lo <= hi <= 1.0:
        parser.error("--coverage needs 0 < LOW <= HIGH <= 1")
    if not 0.0 < args.areas[0] <= args.areas[1]:
        parser.error("--areas needs 0 < LOW <= HIGH")
    make_dataset(
        args.output,
        size=args.size,
        seed=args.seed,
        variant=args.variant,
        period=args.period,
        shapes=tuple(args.shapes) if args.shapes else None,
        patterns=tuple(args.patterns) if args.patterns else None,
        vertices=args.vertices,
        coverage=(lo, hi),
        areas=tuple(args.areas),
        progress=not args.quiet,
    )
    return 0


if __name__ == "__main__":
    from _script import run

    run(main)

"""What the pictures are made of: coloured meshes, tubes, spheres and arrows, then Open3D.

Every builder returns plain numpy parts (:class:`Shape`: triangles with a colour per vertex),
so that a picture's content can be counted and checked without a renderer; :func:`to_open3d`
turns a shape into an ``open3d.geometry.TriangleMesh`` (Open3D is imported there only). The
three pictures of the paper are assembled by :func:`codes_scene`, :func:`rings_scene` and
:func:`field_scene` into a :class:`Scene`: named shapes plus where the camera looks from.

Overlays (rings, samples, arrows) are lifted off the surface along the normal by a fraction of
their own size, so that the depth test does not hide them in the surface they lie on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import MeshError, ParameterError
from . import colors as _colors

__all__ = [
    "Shape",
    "Scene",
    "ArrowField",
    "mesh_shape",
    "merge",
    "tubes",
    "spheres",
    "arrows",
    "arrow_field",
    "codes_scene",
    "rings_scene",
    "field_scene",
    "view_direction",
    "to_open3d",
]


@dataclass(frozen=True, eq=False)
class Shape:
    """Triangles with one RGB colour and one unit normal per vertex.

    Attributes
    ----------
    vertices : ndarray of float64, shape (n, 3)
    faces : ndarray of int32, shape (m, 3)
    colors : ndarray of float64, shape (n, 3)
        sRGB in [0, 1].
    normals : ndarray of float64, shape (n, 3)
        For lit shading (zero where undefined).
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    normals: np.ndarray

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def with_colors(self, colors: ArrayLike) -> Shape:
        """The same triangles with other vertex colours (shape (n, 3) or one RGB)."""
        c = np.asarray(colors, dtype=np.float64)
        c = np.broadcast_to(c[..., :3], self.vertices.shape).copy()
        return Shape(self.vertices, self.faces, c, self.normals)

    def translated(self, offset: ArrayLike) -> Shape:
        """The shape moved by ``offset`` (3,)."""
        return Shape(
            self.vertices + np.asarray(offset, float), self.faces, self.colors, self.normals
        )


@dataclass(frozen=True, eq=False)
class Scene:
    """Named shapes and the camera's viewpoint.

    Attributes
    ----------
    shapes : dict of str to Shape
        Drawn in insertion order.
    fit : ndarray, shape (k, 3)
        Points the camera frames.
    direction : ndarray, shape (3,)
        Unit viewing direction, from the eye towards the scene.
    up : ndarray, shape (3,)
        Unit up vector of the picture (orthogonal to ``direction``).
    title : str
    info : dict
        What the scene shows, for captions and checks (counts, parameters).
    """

    shapes: dict[str, Shape]
    fit: np.ndarray
    direction: np.ndarray
    up: np.ndarray
    title: str = ""
    info: dict[str, Any] = field(default_factory=dict)


def _as_points(points: ArrayLike, what: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise MeshError(f"{what} must be an (n, 3) array of points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise MeshError(f"{what} has NaN or infinite coordinates: remove or repair them")
    return p


def _rgb_per_vertex(colors: ArrayLike | None, n: int, what: str = "colors") -> np.ndarray:
    if colors is None:
        return np.full((n, 3), 0.8)
    c = np.asarray(colors)
    if c.ndim == 1:
        return np.tile(_colors.as_rgb(c), (n, 1))
    if c.ndim != 2 or c.shape[0] != n or c.shape[1] not in (3, 4):
        raise ParameterError(
            f"{what} must be one RGB colour or (n, 3|4) colours with n = {n}, got shape {c.shape}"
        )
    if np.issubdtype(c.dtype, np.integer):
        return c[:, :3].astype(np.float64) / 255.0
    return np.clip(c[:, :3].astype(np.float64), 0.0, 1.0)


def mesh_shape(
    vertices: ArrayLike,
    faces: ArrayLike,
    colors: ArrayLike | None = None,
    normals: ArrayLike | None = None,
) -> Shape:
    """A triangle mesh with vertex colours (light grey when ``colors`` is None).

    Normals default to the area-weighted vertex normals of :func:`edgelbp.mesh.vertex_normals`
    (computed here with numpy: Open3D's OpenMP normal estimation before a renderer exists
    slows software rendering down on busy machines).
    """
    from ..mesh import validate_mesh, vertex_normals

    v, f = validate_mesh(vertices, faces)
    n = vertex_normals(v, f) if normals is None else _as_points(normals, "normals").reshape(v.shape)
    return Shape(v, f.astype(np.int32), _rgb_per_vertex(colors, len(v)), n)


def merge(shapes: Sequence[Shape]) -> Shape:
    """One shape holding all of ``shapes`` (vertex indices renumbered)."""
    shapes = list(shapes)
    if not shapes:
        empty = np.zeros((0, 3))
        return Shape(empty, np.zeros((0, 3), np.int32), empty, empty)
    offsets = np.cumsum([0] + [s.n_vertices for s in shapes[:-1]])
    return Shape(
        np.concatenate([s.vertices for s in shapes]),
        np.concatenate([s.faces + o for s, o in zip(shapes, offsets, strict=True)]).astype(
            np.int32
        ),
        np.concatenate([s.colors for s in shapes]),
        np.concatenate([s.normals for s in shapes]),
    )


def _perpendicular(d: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each row of ``d`` (unit rows)."""
    axis = np.zeros_like(d)
    axis[np.arange(len(d)), np.argmin(np.abs(d), axis=1)] = 1.0
    p = np.cross(d, axis)
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def tubes(
    starts: ArrayLike, ends: ArrayLike, radius: float, color: ArrayLike, sides: int = 8
) -> Shape:
    """Open prisms of ``sides`` faces around segments: thin cylinders for polylines.

    Parameters
    ----------
    starts, ends : array_like, shape (k, 3)
        Segment end points; zero-length segments are skipped.
    radius : float
        Tube radius in model units.
    color : RGB, or (k, 3) colours (one per segment)
    sides : int
        Faces around each tube.
    """
    a = _as_points(starts, "starts")
    b = _as_points(ends, "ends")
    if a.shape != b.shape:
        raise ParameterError(f"starts {a.shape} and ends {b.shape} must have the same shape")
    c = np.asarray(color, dtype=np.float64)
    seg_colors = np.tile(_colors.as_rgb(c), (len(a), 1)) if c.ndim == 1 else c[:, :3]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    keep = length > 1e-12 * max(1.0, float(np.abs(a).max(initial=0.0)))
    a, b, d, seg_colors = a[keep], b[keep], d[keep] / length[keep, None], seg_colors[keep]
    k = len(a)
    if k == 0:
        return merge([])
    u = _perpendicular(d)
    w = np.cross(d, u)
    theta = 2 * np.pi * np.arange(sides) / sides
    ring = np.cos(theta)[None, :, None] * u[:, None] + np.sin(theta)[None, :, None] * w[:, None]
    verts = np.concatenate([a[:, None] + radius * ring, b[:, None] + radius * ring], axis=1)
    normals = np.concatenate([ring, ring], axis=1)
    j = np.arange(sides)
    jn = (j + 1) % sides
    # Quads (a_j, a_j+1, b_j+1, b_j), counter-clockwise seen from outside.
    local = np.concatenate(
        [np.stack([j, jn, sides + jn], 1), np.stack([j, sides + jn, sides + j], 1)]
    )
    faces = local[None] + (2 * sides * np.arange(k))[:, None, None]
    return Shape(
        verts.reshape(-1, 3),
        faces.reshape(-1, 3).astype(np.int32),
        np.repeat(seg_colors, 2 * sides, axis=0),
        normals.reshape(-1, 3),
    )


def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    from ..synthetic import icosphere

    v, f = icosphere(subdivisions, 1.0)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def spheres(
    centres: ArrayLike, radius: float | ArrayLike, colors: ArrayLike, subdivisions: int = 1
) -> Shape:
    """Small spheres (icospheres) at ``centres``, one colour each (or one for all)."""
    p = _as_points(centres, "centres")
    k = len(p)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (k,))
    c = np.asarray(colors, dtype=np.float64)
    per = np.tile(_colors.as_rgb(c), (k, 1)) if c.ndim == 1 else c[:, :3]
    if k == 0:
        return merge([])
    uv, uf = _unit_sphere(subdivisions)
    verts = p[:, None] + r[:, None, None] * uv[None]
    faces = uf[None] + (len(uv) * np.arange(k))[:, None, None]
    return Shape(
        verts.reshape(-1, 3),
        faces.reshape(-1, 3).astype(np.int32),
        np.repeat(per, len(uv), axis=0),
        np.tile(uv, (k, 1)),
    )


def arrows(
    origins: ArrayLike,
    directions: ArrayLike,
    normals: ArrayLike,
    length: float | ArrayLike,
    color: ArrayLike = _colors.ARROW_COLOR,
    width: float = 0.18,
) -> Shape:
    """Flat arrow glyphs lying in the tangent planes: 7 vertices and 3 triangles per arrow.

    Parameters
    ----------
    origins : (k, 3)
        Tails.
    directions : (k, 3)
        Where each arrow points (projected on the tangent plane of its normal, then
        normalised; kept as it is when it is along the normal).
    normals : (k, 3)
        Unit surface normals: the glyph faces this way.
    length : float or (k,)
        Arrow lengths.
    color : RGB
    width : float
        Shaft width as a fraction of the length; the head is twice as wide and 40% long.
    """
    o = _as_points(origins, "origins")
    d = _as_points(directions, "directions")
    n = _as_points(normals, "normals")
    k = len(o)
    if k == 0:
        return merge([])
    tangent = d - np.sum(d * n, axis=1, keepdims=True) * n
    tlen = np.linalg.norm(tangent, axis=1)
    dlen = np.linalg.norm(d, axis=1)
    use = tlen > 1e-6 * np.maximum(dlen, 1e-300)
    d = np.where(use[:, None], tangent / np.maximum(tlen, 1e-300)[:, None], d / dlen[:, None])
    w = np.cross(n, d)
    wlen = np.linalg.norm(w, axis=1)
    bad = wlen < 1e-9
    if bad.any():  # no normal: any perpendicular will do
        w[bad] = _perpendicular(d[bad])
        wlen[bad] = 1.0
    w /= wlen[:, None]
    nn = np.cross(d, w)  # the glyph's own normal (= n on a tangent plane)
    L = np.broadcast_to(np.asarray(length, dtype=np.float64), (k,))[:, None]
    shaft, head, neck = 0.5 * width * L, width * L, 0.6 * L
    pts = np.stack(
        [
            o - w * shaft,
            o + w * shaft,
            o + d * neck + w * shaft,
            o + d * neck - w * shaft,
            o + d * neck - w * head,
            o + d * neck + w * head,
            o + d * L,
        ],
        axis=1,
    )
    # (A, D, B), (B, D, C), (E, G, F): counter-clockwise about nn (see the cross products).
    local = np.array([[0, 3, 1], [1, 3, 2], [4, 6, 5]])
    faces = local[None] + (7 * np.arange(k))[:, None, None]
    return Shape(
        pts.reshape(-1, 3),
        faces.reshape(-1, 3).astype(np.int32),
        np.tile(_colors.as_rgb(color), (7 * k, 1)),
        np.repeat(nn, 7, axis=0),
    )


# --- where to look from ------------------------------------------------------------------


def view_direction(vertices: ArrayLike, normals: ArrayLike | None = None) -> tuple:
    """A viewing direction and up vector that show a mesh broadly.

    The camera looks along the mesh's axis of least extent (principal axes of the vertices),
    from the side most normals face, so a patch or a relief fragment is seen from the front;
    up is the axis of largest extent's component along world +y/+z where possible.

    Returns
    -------
    direction, up : ndarray (3,), ndarray (3,)
        Unit vectors, orthogonal; ``direction`` points from the eye into the scene.
    """
    v = np.asarray(vertices, dtype=np.float64)
    centred = v - v.mean(axis=0)
    _, _, axes = np.linalg.svd(centred[:: max(1, len(v) // 20000)], full_matrices=False)
    least = axes[2]
    if normals is not None:
        facing = float(np.sum(np.asarray(normals, float) @ least))
        if facing > 0:  # most normals point along +least: look along -least
            least = -least
    else:
        least = -least if least[np.argmax(np.abs(least))] > 0 else least
    direction = least / np.linalg.norm(least)
    # Prefer the world's +y (then +z) as up, as most scanned and modelled meshes stand.
    for world in (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), axes[0]):
        up = world - np.dot(world, direction) * direction
        if np.linalg.norm(up) > 0.3:
            break
    return direction, up / np.linalg.norm(up)


def _look_along(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Look at a point against its normal (from outside); up: world +y or +z projected."""
    n = np.asarray(normal, float)
    direction = -n / np.linalg.norm(n)
    for world in (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        up = world - np.dot(world, direction) * direction
        if np.linalg.norm(up) > 0.3:
            return direction, up / np.linalg.norm(up)
    raise AssertionError("unreachable: one of y, z is far from any unit direction")


# --- the three pictures --------------------------------------------------------------------


def _check_codes(values: ArrayLike, n: int) -> np.ndarray:
    v = np.asarray(values)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[0] != n:
        raise ParameterError(
            f"codes must be (n, rings) with n = {n} vertices, got shape {v.shape}: pass "
            "EdgeLBPResult.values of this mesh"
        )
    return v


def codes_scene(
    vertices: ArrayLike,
    faces: ArrayLike,
    values: ArrayLike,
    samples: int,
    ring: int | None = None,
    colormap: str = _colors.DEFAULT_COLORMAP,
    direction: ArrayLike | None = None,
    up: ArrayLike | None = None,
    title: str = "",
) -> Scene:
    """The mesh coloured by the edgeLBP code of one ring (grey where not admissible).

    Parameters
    ----------
    vertices, faces
        The mesh.
    values : array_like, shape (n, rings) or (n,)
        ``EdgeLBPResult.values``.
    samples : int
        P (codes 0..P).
    ring : int, optional
        1..rings; default the largest.
    colormap : str
        See :func:`edgelbp.viz.colors.code_table`.
    direction, up : (3,), optional
        Viewing direction and up vector (default :func:`view_direction`).
    """
    base = mesh_shape(vertices, faces)
    codes = _check_codes(values, base.n_vertices)
    rings = codes.shape[1]
    k = rings if ring is None else ring
    if isinstance(k, bool) or int(k) != k or not 1 <= k <= rings:
        raise ParameterError(f"ring must be an integer in 1..{rings}, got {ring!r}")
    k = int(k)
    shape = base.with_colors(_colors.code_colors(codes[:, k - 1], samples, colormap))
    d, u = _camera_axes(base, direction, up)
    return Scene(
        {"mesh": shape},
        base.vertices,
        d,
        u,
        title=title,
        info={
            "ring": k,
            "rings": rings,
            "samples": int(samples),
            "n_admissible": int(np.sum(codes[:, k - 1] >= 0)),
        },
    )


def _camera_axes(base: Shape, direction, up) -> tuple[np.ndarray, np.ndarray]:
    if direction is None:
        d, u = view_direction(base.vertices, base.normals)
    else:
        d = np.asarray(direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ParameterError(
                f"the view direction must be 3 finite numbers, not all zero, got {direction!r}"
            )
        d = d / np.linalg.norm(d)
        u = None
    if up is not None:
        u = np.asarray(up, float)
    if u is None or abs(float(np.dot(u, d))) > 0.99 * np.linalg.norm(u):
        for world in (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])):
            if abs(np.dot(world, d)) < 0.95:
                u = world
                break
    u = u - np.dot(u, d) * d
    return d, u / np.linalg.norm(u)


def rings_scene(
    vertices: ArrayLike,
    faces: ArrayLike,
    geometry: Any,
    colors: ArrayLike | None = None,
    tint: float = 0.45,
    extent: float = 1.5,
    wireframe: bool = True,
    title: str = "",
) -> Scene:
    """The paper's figure of concentric rings, for one vertex.

    The mesh (its colours lightened by ``tint`` towards white, so the overlays stand out), the
    N_r rings as thin tubes, the P samples of each ring as spheres coloured by their bit
    (:data:`~edgelbp.viz.colors.BIT_COLORS`), the start point of each ring as a larger red
    sphere, and the vertex as a small black one. The camera looks at the vertex against its
    normal and frames ``extent`` times the largest ring.

    Parameters
    ----------
    vertices, faces
        The mesh.
    geometry : edgelbp.rings.RingGeometry
        From :func:`edgelbp.rings.ring_geometry` on this mesh.
    colors : (n, 3|4), optional
        Vertex colours of the mesh (default light grey).
    tint : float
        How much the mesh colours are lightened towards white (0..1).
    extent : float
        Half-width of the picture in units of the largest ring's radius.
    wireframe : bool
        Draw the mesh edges around the vertex, thin and grey.

    Raises
    ------
    ParameterError
        When the vertex is not admissible (it has no rings to draw).
    """
    from ..rings import Reason

    if not geometry.admissible:
        raise ParameterError(
            f"vertex {geometry.vertex} is not admissible "
            f"({Reason(geometry.reason).name.lower().replace('_', ' ')}), so it has no rings "
            "to draw: choose another vertex or a smaller radius"
        )
    base = mesh_shape(vertices, faces)
    mesh = base.with_colors(_colors.lighten(_rgb_per_vertex(colors, base.n_vertices), tint))
    centre = base.vertices[geometry.vertex]
    normal = np.asarray(geometry.normal, float)
    r_max = float(geometry.radii[-1])
    tube = r_max / 90.0
    dot = r_max / 30.0
    lift = normal * tube * 1.2
    shapes: dict[str, Shape] = {"mesh": mesh}
    for k, line in enumerate(geometry.polylines):
        p = np.asarray(line, float) + lift
        shapes[f"ring{k + 1}"] = tubes(p, np.roll(p, -1, axis=0), tube, _colors.RING_COLOR)
    for k in range(len(geometry.polylines)):
        pts = np.asarray(geometry.samples[k], float) + lift
        shapes[f"samples{k + 1}"] = spheres(pts, dot, _colors.bit_colors(geometry.bits[k]))
    starts = np.array([np.asarray(line, float)[0] for line in geometry.polylines]) + lift
    shapes["start"] = spheres(starts, 1.7 * dot, _colors.START_COLOR)
    shapes["vertex"] = spheres((centre + lift)[None], dot, _colors.RING_COLOR)
    if wireframe:
        # The triangles under the rings: rings cross them freely (the point of edgeLBP).
        near = np.linalg.norm(base.vertices - centre, axis=1) <= 1.2 * extent * r_max
        f = base.faces[near[base.faces].any(axis=1)]
        e = np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
        vn = base.normals * tube * 0.6
        shapes["edges"] = tubes(
            base.vertices[e[:, 0]] + vn[e[:, 0]],
            base.vertices[e[:, 1]] + vn[e[:, 1]],
            0.4 * tube,
            _colors.EDGE_COLOR,
            sides=4,
        )
    d, u = _look_along(normal)
    # Frame the disc of radius extent * R_max around the vertex, in its tangent plane.
    t2 = np.cross(d, u)
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    disc = centre + extent * r_max * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * t2)
    return Scene(
        shapes,
        disc,
        d,
        u,
        title=title,
        info={
            "vertex": int(geometry.vertex),
            "rings": len(geometry.polylines),
            "samples": int(geometry.samples.shape[1]),
            "values": [int(x) for x in geometry.values],
            "bits": np.asarray(geometry.bits, bool).copy(),
        },
    )


@dataclass(frozen=True, eq=False)
class ArrowField:
    """The start-point field of one mesh: one arrow per admissible vertex.

    Attributes
    ----------
    shape : Shape
        The glyphs (7 vertices, 3 triangles per arrow).
    n_arrows : int
        Number of arrows (the admissible vertices drawn).
    vertices : ndarray of int64
        The vertex of each arrow.
    directions : ndarray, shape (n_arrows, 3)
        Unit directions v -> start point, in the tangent plane.
    length : float
        Length of every arrow (model units).
    """

    shape: Shape
    n_arrows: int
    vertices: np.ndarray
    directions: np.ndarray
    length: float


def arrow_field(
    vertices: ArrayLike,
    faces: ArrayLike,
    start: ArrayLike,
    admissible: ArrayLike,
    length: float | None = None,
    color: ArrayLike = _colors.ARROW_COLOR,
    region: ArrayLike | None = None,
) -> ArrowField:
    """Arrows from each admissible vertex toward its start point (the paper's ring stability).

    Parameters
    ----------
    vertices, faces
        The mesh.
    start : (n, 3)
        ``EdgeLBPResult.start`` (NaN where not admissible).
    admissible : (n,) bool
        ``EdgeLBPResult.admissible``.
    length : float, optional
        Arrow length; default 0.8 mean edge lengths of this mesh, so arrows do not overlap.
    color : RGB
    region : (n,) bool, optional
        Only these vertices get an arrow (a detail of the mesh).
    """
    from ..mesh import mean_edge_length, validate_mesh, vertex_normals

    v, f = validate_mesh(vertices, faces)
    n = len(v)
    s = np.asarray(start, dtype=np.float64)
    adm = np.asarray(admissible, dtype=bool)
    if s.shape != (n, 3) or adm.shape != (n,):
        raise ParameterError(
            f"start {s.shape} and admissible {adm.shape} must be ({n}, 3) and ({n},): pass the "
            "EdgeLBPResult of this mesh"
        )
    keep = adm & np.all(np.isfinite(s), axis=1)
    if region is not None:
        reg = np.asarray(region, dtype=bool)
        if reg.shape != (n,):
            raise ParameterError(f"region must be ({n},) booleans, got shape {reg.shape}")
        keep &= reg
    idx = np.flatnonzero(keep)
    L = 0.8 * mean_edge_length(v, f) if length is None else float(length)
    if not np.isfinite(L) or L <= 0:
        raise ParameterError(f"arrow length must be a positive length, got {length!r}")
    normals = vertex_normals(v, f)[idx]
    d = s[idx] - v[idx]
    glyphs = arrows(v[idx] + normals * 0.05 * L, d, normals, L, color)
    tangent = d - np.sum(d * normals, axis=1, keepdims=True) * normals
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
    return ArrowField(glyphs, len(idx), idx, tangent, L)


def field_scene(
    meshes: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike | None]],
    results: Sequence[Any],
    labels: Sequence[str] | None = None,
    tint: float = 0.2,
    length: float | Sequence[float] | None = None,
    centre: ArrayLike | None = None,
    detail: float | None = None,
    direction: ArrayLike | None = None,
    up: ArrayLike | None = None,
) -> list[Scene]:
    """The start-point field of several resolutions of one surface: one scene each.

    Parameters
    ----------
    meshes : sequence of (vertices, faces, colors or None)
        The same surface at several resolutions (e.g. 40K, 16K and 8K vertices).
    results : sequence of EdgeLBPResult
        One per mesh.
    labels : sequence of str, optional
        Titles (default: the vertex counts, e.g. '40K vertices').
    tint : float
        Lightening of the mesh colours towards white.
    length : float or sequence, optional
        Arrow length per mesh (default 0.8 of each mesh's mean edge length).
    centre : (3,), optional
        Centre of the detail shown (default: the first mesh's centre of bounding box).
    detail : float, optional
        Radius of the detail around ``centre``: only vertices that close get arrows and the
        camera frames that ball; default the whole mesh.
    direction, up : (3,), optional
        Shared viewpoint (default: :func:`view_direction` of the first mesh).

    Returns
    -------
    list of Scene
        Each with shapes 'mesh' and 'arrows' and ``info['n_arrows']``, sharing one viewpoint.
    """
    if len(meshes) != len(results) or not meshes:
        raise ParameterError(
            f"pass one EdgeLBPResult per mesh: {len(meshes)} meshes, {len(results)} results"
        )
    lengths = list(length) if isinstance(length, Sequence) else [length] * len(meshes)
    if len(lengths) != len(meshes):
        raise ParameterError(f"pass one arrow length per mesh ({len(meshes)}), got {len(lengths)}")
    first = mesh_shape(meshes[0][0], meshes[0][1])
    d, u = _camera_axes(first, direction, up)
    if centre is None:
        c = 0.5 * (first.vertices.min(axis=0) + first.vertices.max(axis=0))
    else:
        c = np.asarray(centre, float)
    scenes = []
    for i, ((v, f, col), res) in enumerate(zip(meshes, results, strict=True)):
        base = mesh_shape(v, f)
        region = None
        fit = base.vertices
        if detail is not None:
            region = np.linalg.norm(base.vertices - c, axis=1) <= float(detail)
            if not region.any():
                raise ParameterError(
                    f"no vertex of mesh {i + 1} lies within {detail:g} of the detail centre: "
                    "give a larger detail radius"
                )
            fit = base.vertices[region]
        field_ = arrow_field(
            base.vertices, base.faces, res.start, res.admissible, lengths[i], region=region
        )
        mesh = base.with_colors(_colors.lighten(_rgb_per_vertex(col, base.n_vertices), tint))
        label = labels[i] if labels is not None else _count_label(base.n_vertices)
        scenes.append(
            Scene(
                {"mesh": mesh, "arrows": field_.shape},
                fit,
                d,
                u,
                title=label,
                info={
                    "n_arrows": field_.n_arrows,
                    "n_vertices": base.n_vertices,
                    "n_admissible": int(np.sum(res.admissible)),
                    "arrow_length": field_.length,
                    "field": field_,
                },
            )
        )
    return scenes


def _count_label(n: int) -> str:
    if n >= 10_000:
        return f"{n / 1000:.0f}K vertices"
    if n >= 1000:
        return f"{n / 1000:.1f}K vertices"
    return f"{n} vertices"


# --- Open3D --------------------------------------------------------------------------------


def to_open3d(shape: Shape) -> Any:
    """An ``open3d.geometry.TriangleMesh`` with the shape's vertex colours and normals."""
    from . import require_open3d

    o3d = require_open3d()
    mesh = o3d.geometry.TriangleMesh()
    mesh.vertices = o3d.utility.Vector3dVector(np.ascontiguousarray(shape.vertices, np.float64))
    mesh.triangles = o3d.utility.Vector3iVector(np.ascontiguousarray(shape.faces, np.int32))
    mesh.vertex_colors = o3d.utility.Vector3dVector(
        np.ascontiguousarray(np.clip(shape.colors, 0, 1), np.float64)
    )
    mesh.vertex_normals = o3d.utility.Vector3dVector(
        np.ascontiguousarray(shape.normals, np.float64)
    )
    return mesh


def shapes_of(scene: Scene | Mapping[str, Shape]) -> dict[str, Shape]:
    """The named shapes of a scene (or of a mapping of shapes)."""
    return dict(scene.shapes if isinstance(scene, Scene) else scene)

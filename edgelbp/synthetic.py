"""Procedural triangle meshes for tests, examples and synthetic datasets.

Every generator returns ``(vertices, faces)``: ``vertices`` a float64 ``(n, 3)`` array and
``faces`` an int64 ``(m, 3)`` array of vertex indices. Faces are consistently oriented: counter-
clockwise seen from the side the normal points to, which is outward on closed surfaces and
``+z`` on flat ones. Only numpy is used, so these meshes can be built anywhere.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

__all__ = [
    "ISOLUMINANT_PATTERNS",
    "cylinder",
    "disc",
    "grid_mesh",
    "icosphere",
    "isoluminant_colours",
    "lab_to_srgb",
    "subdivide_midpoint",
    "surface_of_revolution",
    "torus",
    "triangle_lattice",
    "uv_sphere",
]


def _check_count(name: str, value: int, minimum: int) -> int:
    if int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_length(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite length, got {value!r}")
    return value


def grid_mesh(
    height: int,
    width: int,
    spacing: float = 1.0,
    diagonal: Literal["alternate", "same"] = "alternate",
) -> tuple[np.ndarray, np.ndarray]:
    """Flat regular grid with one vertex per pixel of a ``height x width`` image.

    Vertex ``row * width + col`` is at ``(col * spacing, row * spacing, 0)``, so an image's
    ``image.ravel()`` is a signal on the mesh. Each cell is split into two triangles.

    Parameters
    ----------
    height, width : int
        Number of rows and columns of vertices (at least 2 each).
    spacing : float, optional
        Distance between neighbouring vertices.
    diagonal : {'alternate', 'same'}, optional
        ``'same'`` splits every cell along the diagonal from ``(row, col)`` to
        ``(row + 1, col + 1)``; ``'alternate'`` flips the diagonal in a checkerboard fashion, so
        that the triangulation has the symmetries of the pixel grid (every interior vertex has
        either 4 or 8 neighbours).

    Returns
    -------
    vertices : (height * width, 3) float64
    faces : (2 * (height - 1) * (width - 1), 3) int64
        Counter-clockwise seen from ``+z`` (normals ``(0, 0, 1)``).

    Raises
    ------
    ValueError
        On sizes below 2, a non-positive spacing or an unknown ``diagonal``.
    """
    height = _check_count("height", height, 2)
    width = _check_count("width", width, 2)
    spacing = _check_length("spacing", spacing)
    if diagonal not in ("alternate", "same"):
        raise ValueError(f"diagonal must be 'alternate' or 'same', got {diagonal!r}")
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    vertices = np.column_stack(
        [cols.ravel() * spacing, rows.ravel() * spacing, np.zeros(height * width)]
    ).astype(np.float64)

    r, c = np.meshgrid(np.arange(height - 1), np.arange(width - 1), indexing="ij")
    r, c = r.ravel(), c.ravel()
    a = r * width + c  # (row, col)
    b = a + 1  # (row, col + 1)
    d = a + width  # (row + 1, col)
    e = d + 1  # (row + 1, col + 1)
    main = np.ones(r.size, dtype=bool) if diagonal == "same" else (r + c) % 2 == 0
    # Diagonal a-e: (a, b, e), (a, e, d); diagonal b-d: (a, b, d), (b, e, d). Both CCW from +z.
    t1 = np.where(main[:, None], np.column_stack([a, b, e]), np.column_stack([a, b, d]))
    t2 = np.where(main[:, None], np.column_stack([a, e, d]), np.column_stack([b, e, d]))
    faces = np.empty((2 * r.size, 3), dtype=np.int64)
    faces[0::2] = t1
    faces[1::2] = t2
    return vertices, faces


def triangle_lattice(
    height: int, width: int, spacing: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Flat mesh of equilateral triangles (every interior vertex has six neighbours).

    Row ``r`` of vertices is at ``y = r * spacing * sqrt(3) / 2`` and each row is shifted by
    half an edge to the left of the previous one: vertex ``r * width + c`` is at
    ``x = (c - r / 2) * spacing``. The domain is a parallelogram.

    Parameters
    ----------
    height, width : int
        Rows and columns of vertices (at least 2 each).
    spacing : float, optional
        Edge length.

    Returns
    -------
    vertices : (height * width, 3) float64
    faces : (2 * (height - 1) * (width - 1), 3) int64
        Counter-clockwise seen from ``+z``.
    """
    vertices, faces = grid_mesh(height, width, spacing, diagonal="same")
    vertices[:, 0] -= 0.5 * vertices[:, 1]
    vertices[:, 1] *= np.sqrt(3.0) / 2.0
    return vertices, faces


def icosphere(subdivisions: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic sphere: an icosahedron whose faces are split in four ``subdivisions`` times.

    Parameters
    ----------
    subdivisions : int
        Number of 1-to-4 splits (0 is the icosahedron). The mesh has ``10 * 4**s + 2`` vertices
        and ``20 * 4**s`` faces.
    radius : float, optional
        Every vertex lies on the sphere of this radius about the origin.

    Returns
    -------
    vertices : (10 * 4**s + 2, 3) float64
    faces : (20 * 4**s, 3) int64
        Oriented outward.
    """
    subdivisions = _check_count("subdivisions", subdivisions, 0)
    radius = _check_length("radius", radius)
    t = (1.0 + np.sqrt(5.0)) / 2.0
    vertices = np.array(
        [
            [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
            [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
            [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
        ],
        dtype=np.float64,
    )  # fmt: skip
    faces = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ],
        dtype=np.int64,
    )  # fmt: skip
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    for _ in range(subdivisions):
        n = len(vertices)
        vertices, faces = subdivide_midpoint(vertices, faces)
        vertices[n:] /= np.linalg.norm(vertices[n:], axis=1, keepdims=True)
    return vertices * radius, faces.astype(np.int64)


def subdivide_midpoint(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle in four at its edge midpoints (the surface does not move).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int

    Returns
    -------
    vertices : (n + e, 3) float64
        The input vertices, then one midpoint per undirected edge (``e`` edges).
    faces : (4 m, 3) int64
        Same orientation as the input faces.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    mid = vertices[unique[:, 0]] + vertices[unique[:, 1]]
    m = len(faces)
    ab, bc, ca = (inverse[k * m : (k + 1) * m] + len(vertices) for k in range(3))
    a, b, c = faces.T
    faces = np.concatenate(
        [
            np.column_stack([a, ab, ca]),
            np.column_stack([b, bc, ab]),
            np.column_stack([c, ca, bc]),
            np.column_stack([ab, bc, ca]),
        ]
    )
    return np.concatenate([vertices, 0.5 * mid]), faces


def surface_of_revolution(
    profile_r: np.ndarray,
    profile_z: np.ndarray,
    n_around: int,
    closed_profile: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate a profile curve ``(r, z)`` about the z axis.

    Profile point ``i`` at angle ``2 pi j / n_around`` becomes the vertex
    ``(r_i cos, r_i sin, z_i)``. End points with ``r = 0`` become single pole vertices closed
    by a fan, so a profile from ``(0, z0)`` to ``(0, z1)`` gives a closed surface (a pot with a
    bottom and a lid); an interior point with ``r = 0`` is not allowed.

    Parameters
    ----------
    profile_r, profile_z : (k,) array_like
        The profile, ``r >= 0``. Consecutive points must differ.
    n_around : int
        Number of vertices on each circle (at least 3).
    closed_profile : bool, optional
        Join the last profile point back to the first (a torus-like surface); then no point
        may have ``r = 0``.

    Returns
    -------
    vertices : (n, 3) float64
        Circle ``i`` (profile point ``i``) holds vertices ``i * n_around ... + n_around - 1``,
        except poles, which hold one vertex each.
    faces : (m, 3) int64
        The normal points to the right of the profile's direction in the ``(r, z)`` half
        plane: outward for a profile going up the outside of a shape (and, for a cup whose
        profile then comes down the inside wall, into the cavity, away from the material).

    Raises
    ------
    ValueError
        On mismatched or too short profiles, negative or non-finite values, or misplaced poles.
    """
    r = np.asarray(profile_r, dtype=np.float64).reshape(-1)
    z = np.asarray(profile_z, dtype=np.float64).reshape(-1)
    n_around = _check_count("n_around", n_around, 3)
    if r.shape != z.shape or r.size < 2:
        raise ValueError(
            f"profile_r and profile_z must have the same length >= 2, got {r.size} and {z.size}"
        )
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z))) or np.any(r < 0):
        raise ValueError("profile values must be finite with profile_r >= 0")
    pole = r == 0
    if closed_profile and pole.any():
        raise ValueError("a closed profile cannot touch the axis (profile_r == 0)")
    if pole[1:-1].any():
        raise ValueError("only the first and last profile points may lie on the axis")
    k = r.size
    theta = 2.0 * np.pi * np.arange(n_around) / n_around
    cos, sin = np.cos(theta), np.sin(theta)

    # Index of vertex (i, j); poles collapse a whole circle onto one vertex.
    index = np.empty((k, n_around), dtype=np.int64)
    blocks = []
    count = 0
    for i in range(k):
        if pole[i]:
            index[i] = count
            blocks.append([[0.0, 0.0, z[i]]])
            count += 1
        else:
            index[i] = count + np.arange(n_around)
            blocks.append(np.column_stack([r[i] * cos, r[i] * sin, np.full(n_around, z[i])]))
            count += n_around
    vertices = np.concatenate([np.asarray(b, dtype=np.float64) for b in blocks])

    rows = np.arange(k if closed_profile else k - 1)
    i0 = index[rows]
    i1 = index[(rows + 1) % k]
    j1 = np.roll(np.arange(n_around), -1)
    # Quad (i,j) (i,j+1) (i+1,j+1) (i+1,j): normal = d_theta x d_profile.
    t1 = np.stack([i0, i0[:, j1], i1[:, j1]], axis=-1).reshape(-1, 3)
    t2 = np.stack([i0, i1[:, j1], i1], axis=-1).reshape(-1, 3)
    faces = np.concatenate([t1, t2])
    keep = (
        (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    )
    return vertices, faces[keep]


def uv_sphere(n_around: int, n_along: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Latitude-longitude sphere with two poles.

    Parameters
    ----------
    n_around : int
        Vertices per parallel (at least 3).
    n_along : int
        Number of latitude bands from pole to pole (at least 2).
    radius : float, optional
        Sphere radius.

    Returns
    -------
    vertices : (n_around * (n_along - 1) + 2, 3) float64
    faces : (2 * n_around * (n_along - 1), 3) int64
        Oriented outward.
    """
    n_along = _check_count("n_along", n_along, 2)
    radius = _check_length("radius", radius)
    phi = np.linspace(-np.pi / 2, np.pi / 2, n_along + 1)
    r = radius * np.cos(phi)
    r[[0, -1]] = 0.0
    return surface_of_revolution(r, radius * np.sin(phi), n_around)


def cylinder(
    radius: float, height: float, n_around: int, n_along: int, capped: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Cylinder about the z axis, from ``z = -height / 2`` to ``z = height / 2``.

    Parameters
    ----------
    radius, height : float
        Radius and length of the cylinder.
    n_around : int
        Vertices on each circle (at least 3).
    n_along : int
        Number of segments along the axis (``n_along + 1`` circles of vertices).
    capped : bool, optional
        Close both ends with a fan around a centre vertex (a closed surface). Uncapped, the
        two end circles are mesh boundaries.

    Returns
    -------
    vertices : (n, 3) float64
        Uncapped: circle ``i`` (at ``z = -height/2 + i * height / n_along``) holds vertices
        ``i * n_around ... i * n_around + n_around - 1``; capped, the bottom centre comes first.
    faces : (m, 3) int64
        Oriented outward.
    """
    radius = _check_length("radius", radius)
    height = _check_length("height", height)
    n_along = _check_count("n_along", n_along, 1)
    z = np.linspace(-height / 2, height / 2, n_along + 1)
    r = np.full(n_along + 1, radius)
    if capped:
        r = np.concatenate([[0.0], r, [0.0]])
        z = np.concatenate([[z[0]], z, [z[-1]]])
    return surface_of_revolution(r, z, n_around)


def torus(major: float, minor: float, n_major: int, n_minor: int) -> tuple[np.ndarray, np.ndarray]:
    """Ring torus about the z axis.

    Parameters
    ----------
    major : float
        Distance from the axis to the centre of the tube.
    minor : float
        Radius of the tube, smaller than ``major``.
    n_major : int
        Vertices around the z axis (at least 3).
    n_minor : int
        Vertices around the tube (at least 3).

    Returns
    -------
    vertices : (n_major * n_minor, 3) float64
        Vertex ``i * n_major + j`` is at tube angle ``2 pi i / n_minor`` (0 on the outer
        equator) and axial angle ``2 pi j / n_major``.
    faces : (2 * n_major * n_minor, 3) int64
        Oriented outward.
    """
    major = _check_length("major", major)
    minor = _check_length("minor", minor)
    if minor >= major:
        raise ValueError(f"minor ({minor}) must be smaller than major ({major}) for a ring torus")
    n_minor = _check_count("n_minor", n_minor, 3)
    phi = 2.0 * np.pi * np.arange(n_minor) / n_minor
    return surface_of_revolution(
        major + minor * np.cos(phi), minor * np.sin(phi), n_major, closed_profile=True
    )


def disc(radius: float, n_rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat triangulated disc in the plane ``z = 0``, with a boundary.

    A centre vertex and ``n_rings`` concentric circles; circle ``i`` has radius
    ``i * radius / n_rings`` and ``6 i`` vertices, so edges are about ``radius / n_rings``
    long along the circles and up to 1.7 times that across them.

    Parameters
    ----------
    radius : float
        Radius of the outer circle (the boundary; its vertices lie on it).
    n_rings : int
        Number of circles around the centre (at least 1).

    Returns
    -------
    vertices : (1 + 3 n (n + 1), 3) float64
        The centre is vertex 0; circle ``i`` follows circle ``i - 1``.
    faces : (6 n^2, 3) int64
        Counter-clockwise seen from ``+z``.
    """
    radius = _check_length("radius", radius)
    n_rings = _check_count("n_rings", n_rings, 1)
    points = [np.zeros((1, 3))]
    angles = [np.zeros(1)]
    starts = [0]
    count = 1
    for i in range(1, n_rings + 1):
        # A half-step twist on odd circles keeps the strips between circles well shaped.
        a = 2.0 * np.pi * (np.arange(6 * i) + 0.5 * (i % 2)) / (6 * i)
        rho = i * radius / n_rings
        points.append(np.column_stack([rho * np.cos(a), rho * np.sin(a), np.zeros(a.size)]))
        angles.append(a)
        starts.append(count)
        count += a.size
    vertices = np.concatenate(points)

    faces: list[tuple[int, int, int]] = [(0, 1 + j, 1 + (j + 1) % 6) for j in range(6)]
    for i in range(2, n_rings + 1):
        # Zip the inner and outer circles by angle: advance whichever side's next vertex comes
        # first, so each step adds one triangle and the strip covers the annulus exactly once.
        inner, outer = angles[i - 1], angles[i]
        ni, no = inner.size, outer.size
        si, so = starts[i - 1], starts[i]
        # Unwrap angles so both sequences increase from a common start.
        base = min(inner[0], outer[0])
        ai = np.concatenate([inner, inner[:1] + 2 * np.pi])
        ao = np.concatenate([outer, outer[:1] + 2 * np.pi])
        ai = np.where(ai < base, ai + 2 * np.pi, ai)
        ao = np.where(ao < base, ao + 2 * np.pi, ao)
        p = q = 0
        while p < ni or q < no:
            take_outer = q < no and (p >= ni or ao[q + 1] <= ai[p + 1])
            vi, vo = si + p % ni, so + q % no
            if take_outer:
                faces.append((vi, vo, so + (q + 1) % no))
                q += 1
            else:
                faces.append((vi, vo, si + (p + 1) % ni))
                p += 1
    faces_arr = np.asarray(faces, dtype=np.int64)
    # The zipper above follows angle order, which is CCW; fix any triangle it left clockwise.
    e1 = vertices[faces_arr[:, 1]] - vertices[faces_arr[:, 0]]
    e2 = vertices[faces_arr[:, 2]] - vertices[faces_arr[:, 0]]
    cw = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 0
    faces_arr[cw] = faces_arr[cw][:, ::-1]
    return vertices, faces_arr


# --- isoluminant colour patterns ----------------------------------------------------------------

#: Solid (3-D) two-colour patterns of :func:`isoluminant_colours`: each maps positions in units
#: of the period to a boolean ink.
ISOLUMINANT_PATTERNS = ("stripes", "checks", "dots", "shells", "waves")

# sRGB (linear) -> XYZ for the D65 white (the matrix of edgelbp.signals), and the white.
_SRGB_TO_XYZ = np.array(
    [[0.412453, 0.357580, 0.180423], [0.212671, 0.715160, 0.072169], [0.019334, 0.119193, 0.950227]]
)
_D65 = np.array([0.95047, 1.0, 1.08883])


def lab_to_srgb(lab: np.ndarray) -> np.ndarray:
    """Gamma-encoded sRGB (floats, not clipped) of CIE L*a*b* colours (D65), shape (n, 3).

    The inverse of :func:`edgelbp.signals.lab` for colours inside the sRGB gamut (every channel
    in [0, 1]); outside it some channel leaves [0, 1], which is how a caller detects it.
    """
    lab = np.asarray(lab, dtype=np.float64)
    fy = (lab[:, 0] + 16.0) / 116.0
    f = np.column_stack([fy + lab[:, 1] / 500.0, fy, fy - lab[:, 2] / 200.0])
    delta = 6.0 / 29.0
    xyz = np.where(f > delta, f**3, 3.0 * delta**2 * (f - 4.0 / 29.0)) * _D65
    linear = xyz @ np.linalg.inv(_SRGB_TO_XYZ).T
    mag = np.abs(linear)
    encoded = np.where(mag <= 0.0031308, 12.92 * mag, 1.055 * mag ** (1.0 / 2.4) - 0.055)
    return np.sign(linear) * encoded


def _ink(pattern: str, q: np.ndarray) -> np.ndarray:
    """Boolean ink of ``pattern`` at positions ``q`` (in units of the period)."""
    frac = q - np.floor(q)
    if pattern == "stripes":
        return frac[:, 0] < 0.5
    if pattern == "checks":
        return np.floor(q).sum(axis=1).astype(np.int64) % 2 == 0
    if pattern == "dots":
        return np.linalg.norm(frac - 0.5, axis=1) < 0.3
    if pattern == "shells":
        return np.linalg.norm(q, axis=1) % 1.0 < 0.5
    if pattern == "waves":
        return np.sin(2 * np.pi * q[:, 0] + 1.5 * np.sin(2 * np.pi * q[:, 1])) > 0
    raise ValueError(
        f"unknown isoluminant pattern {pattern!r}: use one of {', '.join(ISOLUMINANT_PATTERNS)}"
    )


def isoluminant_colours(
    points: np.ndarray,
    pattern: str,
    *,
    period: float,
    rng: np.random.Generator,
    lightness: float = 60.0,
    chroma: tuple[float, float] = (15.0, 30.0),
    noise: float = 1.0,
) -> np.ndarray:
    """Vertex colours of a two-colour pattern whose colours differ in hue and chroma, not in L*.

    The pattern (one of :data:`ISOLUMINANT_PATTERNS`) is solid: a function of the 3-D position,
    in a random rotation and offset, so that it needs no parametrisation of the surface. Its two
    colours have L* = ``lightness``, chromas drawn in ``chroma`` and hues half a turn apart from a
    random start, so that only the spatial arrangement of the hues tells the classes apart.
    Every vertex then gets independent Gaussian noise of standard deviation ``noise`` on L*, a*
    and b*: without it L* would be constant up to rounding, and the rounding of two colours'
    L* is a perfectly regular pattern of its own.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
    pattern : str
    period : float
        Period of the pattern, in model units.
    rng : numpy.random.Generator
        Rotation, offset, hues, chromas and noise.
    lightness : float
        The constant L*.
    chroma : (float, float)
        Range of the two colours' chromas.
    noise : float
        Standard deviation of the per-vertex noise on each of L*, a*, b*.

    Returns
    -------
    ndarray, shape (n, 3), float64
        sRGB in [0, 1] (no channel clipped for the default lightness and chroma).
    """
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    local = np.asarray(points, dtype=np.float64) @ q / period + rng.uniform(0, 1, size=3)
    ink = _ink(pattern, local)
    hue = rng.uniform(0, 2 * np.pi) + np.where(ink, 0.0, np.pi)
    c = np.where(ink, *rng.uniform(*chroma, size=2))
    lab = np.column_stack([np.full(len(local), lightness), c * np.cos(hue), c * np.sin(hue)])
    lab += rng.normal(0.0, noise, size=lab.shape)
    return np.clip(lab_to_srgb(lab), 0.0, 1.0)

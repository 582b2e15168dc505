"""Messy scan files for tests/test_messy_scans.py: real files, made from pymeshlab's samples.

Each maker takes a folder and writes one damaged (or merely unusual) mesh file into it, the way
scanners, exporters and hand-edits produce them, and returns its path.
"""

from __future__ import annotations

import gzip
from collections.abc import Callable
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"


def bone() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bone sample (1,872 vertices), painted: vertices, faces, RGB uint8.

    The sample's own colour is one grey, so it is painted with bands and a smooth shading
    (as a decorated fragment would be), which gives every vertex a code worth comparing.
    """
    data = plyfile.PlyData.read(str(SAMPLES / "bone.ply"))
    v = data["vertex"].data
    vertices = np.column_stack([v["x"], v["y"], v["z"]]).astype(np.float64)
    faces = np.stack(data["face"].data["vertex_indices"]).astype(np.int64)
    x, y, z = (vertices - vertices.min(0)).T / np.ptp(vertices, axis=0).max()
    band = np.where(np.sin(40 * x + 10 * y) > 0, 200, 60)
    shade = 40 * np.sin(25 * y) * np.cos(17 * z)
    grey = np.clip(band + shade, 0, 255)
    colors = np.column_stack([grey, 0.8 * grey + 30, 255 - grey]).astype(np.uint8)
    return vertices, faces, colors


def write_ply(
    path: Path,
    vertices: np.ndarray,
    faces: np.ndarray | None,
    colors: np.ndarray | None = None,
    *,
    color_type: str = "u1",
    text: bool = False,
    byte_order: str = "<",
    extra: dict[str, np.ndarray] | None = None,
    polygons: list[list[int]] | None = None,
) -> Path:
    """Write a PLY with plyfile: double positions, optional colours of ``color_type``."""
    fields = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    channels = ("red", "green", "blue", "alpha")[: 0 if colors is None else colors.shape[1]]
    fields += [(c, color_type) for c in channels]
    fields += [(name, column.dtype.str) for name, column in (extra or {}).items()]
    vertex = np.empty(len(vertices), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = np.asarray(vertices, dtype=np.float64).T
    for j, c in enumerate(channels):
        vertex[c] = colors[:, j]
    for name, column in (extra or {}).items():
        vertex[name] = column
    elements = [plyfile.PlyElement.describe(vertex, "vertex")]
    if polygons is not None:
        face = np.empty(len(polygons), dtype=[("vertex_indices", object)])
        face["vertex_indices"] = [np.asarray(p, dtype=np.int32) for p in polygons]
        elements.append(plyfile.PlyElement.describe(face, "face"))
    elif faces is not None and len(faces):
        face = np.empty(len(faces), dtype=[("vertex_indices", "i4", (3,))])
        face["vertex_indices"] = faces
        elements.append(plyfile.PlyElement.describe(face, "face"))
    plyfile.PlyData(elements, text=text, byte_order=byte_order).write(str(path))
    return path


def write_obj(path: Path, vertices: np.ndarray, faces: list[list[int]] | np.ndarray) -> Path:
    """A plain OBJ (1-based indices), polygons allowed."""
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(int(i) + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _bone_ply(
    name: str, edit: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple], **kwargs
) -> Callable[[Path], Path]:
    """A maker: the bone, changed by ``edit(V, F, C) -> (V, F, C)``, written as PLY ``name``."""

    def make(folder: Path) -> Path:
        v, f, c = edit(*bone())
        return write_ply(folder / name, v, f, c, **kwargs)

    return make


# --- edits of the bone (arrays in, arrays out) ---------------------------------------------


def holes(v, f, c):
    """Faces within 8% of the diagonal of two vertices removed: two holes in the surface."""
    diag = np.linalg.norm(np.ptp(v, axis=0))
    centre = v[f].mean(axis=1)
    keep = np.ones(len(f), bool)
    for i in (100, 1200):
        keep &= np.linalg.norm(centre - v[i], axis=1) > 0.08 * diag
    return v, f[keep], c


def fin(v, f, c):
    """A fin: a third face on 10 edges (non-manifold edges), each on a new vertex."""
    new_v, new_f = [], []
    for k, (a, b, d) in enumerate(f[::300][:10]):
        normal = np.cross(v[b] - v[a], v[d] - v[a])
        tip = (v[a] + v[b]) / 2 + normal / (np.linalg.norm(normal) + 1e-30) * 0.01
        new_v.append(tip)
        new_f.append([a, b, len(v) + k])
    v2 = np.vstack([v, new_v])
    c2 = np.vstack([c, np.repeat(c[:1], len(new_v), axis=0)])
    return v2, np.vstack([f, new_f]), c2


def soup(v, f, c):
    """A triangle soup (as STL-like exporters write): three vertices of its own per face."""
    return v[f.ravel()], np.arange(3 * len(f)).reshape(-1, 3), c[f.ravel()]


def duplicate_vertices(v, f, c):
    """A scan exported in two pieces: the faces on one side of a plane get their own copies of
    the vertices, so the surface is cut along the plane (the vertices coincide, unmerged)."""
    side = v[f].mean(axis=1)[:, 0] < np.median(v[:, 0])
    f2 = f.copy()
    f2[side] += len(v)
    return np.vstack([v, v]), f2, np.vstack([c, c])


def duplicate_faces(v, f, c):
    """200 faces repeated, 100 of them with another winding order."""
    again = f[::10][:200].copy()
    again[::2] = again[::2, ::-1]
    return v, np.vstack([f, again]), c


def zero_area(v, f, c):
    """T-junctions as scanners leave them: 20 edges split on one side only, a sliver (zero-area
    face) closing the other side."""
    faces = [list(x) for x in f]
    new_v, new_c = [], []
    used = set()
    for k in range(0, len(f), 97):
        a, b, d = f[k]
        if {a, b, d} & used:
            continue
        used |= {a, b, d}
        m = len(v) + len(new_v)
        new_v.append((v[a] + v[b]) / 2)
        new_c.append(c[a])
        faces[k] = [a, m, d]
        faces.append([m, b, d])
        faces.append([b, m, a])  # zero area: m lies on the segment ab
        if len(new_v) == 20:
            break
    return np.vstack([v, new_v]), np.array(faces), np.vstack([c, new_c])


def coincident(v, f, c):
    """20 faces squashed to zero area: one corner moved onto another (distinct indices)."""
    v = v.copy()
    for a, b, _ in f[::150][:20]:
        v[b] = v[a]
    return v, f, c


def unreferenced(v, f, c):
    """50 vertices that no face uses, inside the bounding box (stray scan points)."""
    rng = np.random.default_rng(1)
    extra = v.min(0) + rng.random((50, 3)) * np.ptp(v, axis=0)
    return np.vstack([v, extra]), f, np.vstack([c, np.full((50, 3), 128, np.uint8)])


def components(v, f, c):
    """The bone and a copy of it beside it: two connected components."""
    shift = np.array([1.5 * np.ptp(v[:, 0]), 0, 0])
    return np.vstack([v, v + shift]), np.vstack([f, f + len(v)]), np.vstack([c, c])


def tiny_component(v, f, c):
    """The bone and one stray triangle beside it."""
    tri = v[:3] + np.array([0.3 * np.ptp(v[:, 0]), 0, 0])
    return (
        np.vstack([v, tri]),
        np.vstack([f, [[len(v), len(v) + 1, len(v) + 2]]]),
        np.vstack([c, c[:3]]),
    )


def offset(v, f, c):
    """Georeferenced: 1e6 added to every coordinate."""
    return v + 1e6, f, c


def millimetres(v, f, c):
    """In millimetres of a model made in metres: coordinates times 1000."""
    return v * 1000.0, f, c


def micro(v, f, c):
    """Tiny coordinates: times 1e-6."""
    return v * 1e-6, f, c


def one_face(v, f, c):
    return v[f[0]], np.array([[0, 1, 2]]), c[f[0]]


def points(v, f, c):
    return v, None, c


def with_alpha(v, f, c):
    """RGBA colours, alpha varying (a scanner's confidence put in alpha)."""
    alpha = np.linspace(0, 255, len(v)).astype(np.uint8)
    return v, f, np.column_stack([c, alpha])


def colours16(v, f, c):
    """16-bit colours (ushort red/green/blue, 0..65535)."""
    return v, f, c.astype(np.uint16) * 257


def float_colours(v, f, c):
    """Float colours in [0, 1] (property float red ...)."""
    return v, f, c.astype(np.float32) / 255


def nan_colours(v, f, c):
    """Float colours, 10 of them NaN."""
    c = c.astype(np.float32) / 255
    c[::200] = np.nan
    return v, f, c


def _with_extra(v, f, c):
    return v, f, c


def extra_properties() -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        v, f, c = bone()
        n = len(v)
        extra = {
            "nx": np.zeros(n, np.float32),
            "ny": np.zeros(n, np.float32),
            "nz": np.ones(n, np.float32),
            "confidence": np.linspace(0, 1, n).astype(np.float32),
            "intensity": np.arange(n, dtype=np.int32),
        }
        return write_ply(folder / "extra.ply", v, f, c, extra=extra)

    return make


def quads_obj(folder: Path) -> Path:
    """A 20 x 20 grid of quads with a hole of 4 missing quads, and one pentagon, as OBJ."""
    return write_obj(folder / "quads.obj", *_quad_grid())


def quads_ply(folder: Path) -> Path:
    v, polys = _quad_grid()
    return write_ply(folder / "quads.ply", v, None, polygons=polys)


def _quad_grid() -> tuple[np.ndarray, list[list[int]]]:
    k = 21
    x, y = np.meshgrid(np.linspace(0, 1, k), np.linspace(0, 1, k), indexing="ij")
    z = 0.05 * np.sin(6 * x) * np.cos(5 * y)
    v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    polys = []
    for i in range(k - 1):
        for j in range(k - 1):
            if 9 <= i <= 10 and 9 <= j <= 10:
                continue
            polys.append([i * k + j, (i + 1) * k + j, (i + 1) * k + j + 1, i * k + j + 1])
    return v, polys


def wrong_case(folder: Path) -> Path:
    return _bone_ply("BONE.PLY", lambda *a: a)(folder)


def big_endian(folder: Path) -> Path:
    return _bone_ply("bigendian.ply", lambda *a: a, byte_order=">")(folder)


def ascii_ply(folder: Path) -> Path:
    return _bone_ply("ascii.ply", lambda *a: a, text=True)(folder)


def gzipped(folder: Path) -> Path:
    plain = _bone_ply("bone.ply", lambda *a: a)(folder)
    path = folder / "bone.ply.gz"
    path.write_bytes(gzip.compress(plain.read_bytes()))
    plain.unlink()
    return path


def empty_file(ext: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        path = folder / f"empty.{ext}"
        path.write_bytes(b"")
        return path

    return make


def directory(folder: Path) -> Path:
    path = folder / "scan.ply"
    path.mkdir()
    return path


def missing_texture(folder: Path) -> Path:
    for name in ("bunny10k_textured.obj", "bunny10k_textured.mtl"):
        (folder / name).write_bytes((SAMPLES / name).read_bytes())
    return folder / "bunny10k_textured.obj"


def obj_negative_indices(folder: Path) -> Path:
    """An OBJ with relative (negative) face indices, valid OBJ."""
    v, f, _ = bone()
    lines = []
    for face in f:
        for i in face:
            lines.append(f"v {v[i][0]:.17g} {v[i][1]:.17g} {v[i][2]:.17g}")
        lines.append("f -3 -2 -1")
    path = folder / "relative.obj"
    path.write_text("\n".join(lines) + "\n")
    return path


def obj_crlf(folder: Path) -> Path:
    v, f, _ = bone()
    path = write_obj(folder / "crlf.obj", v, f)
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    return path


def bad_index_ply(folder: Path) -> Path:
    v, f, c = bone()
    f = f.copy()
    f[5, 1] = len(v) + 10
    return write_ply(folder / "badindex.ply", v, f, c)


def bad_index_obj(folder: Path) -> Path:
    v, f, _ = bone()
    f = f.copy()
    f[5, 1] = len(v) + 10
    return write_obj(folder / "badindex.obj", v, f)


def nan_obj(folder: Path) -> Path:
    v, f, _ = bone()
    v = v.copy()
    v[7] = np.nan
    return write_obj(folder / "nan.obj", v, f)


MESSES: dict[str, Callable[[Path], Path]] = {
    "holes": _bone_ply("holes.ply", holes),
    "non-manifold fin": _bone_ply("fin.ply", fin),
    "triangle soup": _bone_ply("soup.ply", soup),
    "duplicated vertices": _bone_ply("dupv.ply", duplicate_vertices),
    "duplicated faces": _bone_ply("dupf.ply", duplicate_faces),
    "zero-area slivers": _bone_ply("sliver.ply", zero_area),
    "coincident corners": _bone_ply("coincident.ply", coincident),
    "unreferenced vertices": _bone_ply("unref.ply", unreferenced),
    "two components": _bone_ply("two.ply", components),
    "tiny component": _bone_ply("tiny.ply", tiny_component),
    "1e6 offset": _bone_ply("offset.ply", offset),
    "millimetres": _bone_ply("mm.ply", millimetres),
    "1e-6 scale": _bone_ply("micro.ply", micro),
    "one face": _bone_ply("oneface.ply", one_face),
    "point cloud PLY": _bone_ply("points.ply", points),
    "RGBA colours": _bone_ply("rgba.ply", with_alpha),
    "16-bit colours": _bone_ply("c16.ply", colours16, color_type="u2"),
    "float colours": _bone_ply("cfloat.ply", float_colours, color_type="f4"),
    "NaN colours": _bone_ply("cnan.ply", nan_colours, color_type="f4"),
    "extra properties": extra_properties(),
    "quads OBJ": quads_obj,
    "polygons PLY": quads_ply,
    "upper-case extension": wrong_case,
    "big-endian PLY": big_endian,
    "ASCII PLY": ascii_ply,
    "gzipped PLY": gzipped,
    "empty PLY file": empty_file("ply"),
    "empty OBJ file": empty_file("obj"),
    "directory": directory,
    "missing texture": missing_texture,
    "OBJ relative indices": obj_negative_indices,
    "OBJ CRLF": obj_crlf,
    "PLY index out of range": bad_index_ply,
    "OBJ index out of range": bad_index_obj,
    "OBJ NaN vertex": nan_obj,
}

"""Messy scans: every entry point on real damaged or unusual mesh files.

The makers below (:data:`MESSES`) each write one file, the way scanners, exporters and
hand-edits produce them, from pymeshlab's sample bone (painted, so that the colour codes say
something): holes, non-manifold fins, triangle soups, cracks of unmerged vertices, duplicated and
zero-area faces, stray vertices, several components, georeferenced or rescaled coordinates,
16-bit, float, NaN or RGBA colours, big-endian, ASCII and gzipped PLYs, polygons, broken OBJ
face lists, empty files. The tests run the command line, the Python loaders and the PyMeshLab
filters on them: what the method can handle gives codes (non-admissible vertices -1 with their
reason, and a warning naming the defect); what it cannot is refused in one line that says what
to do, with nothing written and the input untouched.
"""

from __future__ import annotations

import gzip
import hashlib
import os
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest

import edgelbp
import edgelbp.archive
import edgelbp.plugin as plugin
from edgelbp import describe
from edgelbp.cli import main
from edgelbp.errors import MeshError, NoAdmissibleVertexError
from edgelbp.io import CodesWarning, compute_codes, load_codes, load_mesh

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


_RGB = ("red", "green", "blue")


def float32_offset(folder: Path) -> Path:
    """Georeferenced and stored as 32-bit floats: 1e6 + x rounds to steps of 0.0625."""
    v, f, c = bone()
    vertex = np.empty(len(v), dtype=[(a, "f4") for a in "xyz"] + [(a, "u1") for a in _RGB])
    vertex["x"], vertex["y"], vertex["z"] = (v + 1e6).T
    for j, a in enumerate(_RGB):
        vertex[a] = c[:, j]
    face = np.empty(len(f), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = f
    elements = [plyfile.PlyElement.describe(x, n) for x, n in ((vertex, "vertex"), (face, "face"))]
    path = folder / "georef32.ply"
    plyfile.PlyData(elements).write(str(path))
    return path


def nan_quality(folder: Path) -> Path:
    """A per-vertex quality (a scanner's confidence) with NaN where the scanner had none."""
    v, f, c = bone()
    quality = np.linspace(0, 1, len(v))
    quality[::100] = np.nan
    return write_ply(folder / "qnan.ply", v, f, c, extra={"quality": quality})


MESSES: dict[str, Callable[[Path], Path]] = {
    "float32 1e6 offset": float32_offset,
    "NaN quality": nan_quality,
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


# === the tests ==============================================================================

REPO = Path(__file__).resolve().parent.parent


def digest(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()
    }


def run_cli(capsys, *args: object) -> tuple[int, list[str], str]:
    """``edgelbp ARGS`` in this process: exit code, its ``edgelbp:`` stderr lines, stdout."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    lines = [x for x in captured.err.splitlines() if "compiling the kernels once" not in x]
    return code, lines, captured.out


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    """The painted bone as a plain little-endian PLY with 8-bit colours: the reference."""
    return _bone_ply("bone.ply", lambda *a: a)(tmp_path_factory.mktemp("plain"))


@pytest.fixture(scope="module")
def plain_codes(plain, tmp_path_factory):
    out = tmp_path_factory.mktemp("plain_codes") / "codes.ply"
    assert main(["codes", str(plain), "-o", str(out)]) == 0
    return load_codes(out)


# The same surface and colours, in files PyMeshLab alone misreads or drops colours of: the
# codes must be those of the plain file, vertex for vertex.
SAME_CODES = {
    "big-endian PLY": big_endian,  # was: "vertices all coincide" (PyMeshLab read ~1e-312)
    "16-bit colours": MESSES["16-bit colours"],  # was: "needs per-vertex colours"
    "gzipped PLY": gzipped,  # was: "unsupported mesh format '.gz'"
    "upper-case extension": wrong_case,
    "ASCII PLY": ascii_ply,
    "extra properties": extra_properties(),
    "RGBA colours": MESSES["RGBA colours"],
}


@pytest.mark.parametrize("kind", sorted(SAME_CODES))
def test_codes_of_a_file_pymeshlab_misreads_equal_the_plain_files(
    kind, tmp_path, capsys, plain_codes
):
    source = SAME_CODES[kind](tmp_path)
    before = digest(tmp_path)
    out = tmp_path.parent / f"{tmp_path.name}-codes.ply"
    code, lines, stdout = run_cli(capsys, "codes", source, "-o", out)
    assert code == 0, lines
    assert lines == []  # nothing to warn about: these are the plain bone's data
    got = load_codes(out)
    assert np.array_equal(got.values, plain_codes.values)
    assert np.array_equal(got.reason, plain_codes.reason)
    assert digest(tmp_path) == before


def test_float_colours_are_read_and_give_nearly_the_plain_codes(tmp_path, capsys, plain_codes):
    # float32 colours c / 255 round L* by ~1e-6: codes may differ only where a sample ties.
    out = tmp_path / "codes.ply"
    code, lines, _ = run_cli(capsys, "codes", MESSES["float colours"](tmp_path), "-o", out)
    assert code == 0, lines
    got = load_codes(out)
    assert np.array_equal(got.admissible, plain_codes.admissible)
    assert (got.values == plain_codes.values).mean() > 0.99


def _codes_of(path: Path) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return compute_codes(load_mesh(path), radius="4%").result.values


@pytest.mark.parametrize("kind", ["1e6 offset", "millimetres", "1e-6 scale"])
def test_georeferenced_and_rescaled_scans_keep_their_codes(kind, tmp_path, plain):
    # The radius is a share of the diagonal, so a translated or uniformly scaled scan has
    # the same rings: the codes are equal (measured: not one differs on the painted bone,
    # whose flat bands are full of SPEC's exact ties).
    assert np.array_equal(_codes_of(MESSES[kind](tmp_path)), _codes_of(plain))


def test_translation_invariance_of_the_array_api():
    v, f, c = bone()
    h = edgelbp.lightness(c)
    base = edgelbp.edge_lbp(v, f, h, radius=0.04)
    for shift in (1e6, np.array([6.5e5, -4.2e6, 312.25])):
        moved = edgelbp.edge_lbp(v + shift, f, h, radius=0.04)
        assert np.array_equal(moved.values, base.values)
        assert np.array_equal(moved.reason, base.reason)


# Meshes the method handles: codes for every vertex, non-admissible ones -1 with their reason,
# and a warning line where the defect is what made vertices not admissible.
HANDLED = {
    # kind: (warning expected on stderr, or None)
    "holes": None,
    "duplicated faces": None,
    "zero-area slivers": None,
    "coincident corners": None,
    "unreferenced vertices": None,
    "non-manifold fin": "10 non-manifold edges",
    "two components": "2 connected components",
    "tiny component": "2 connected components",
    # was: no warning; the cut's vertices were only "boundary"
    "duplicated vertices": "lie exactly on another vertex",
    # was: no word, 26% of the codes those of the double-precision file
    "float32 1e6 offset": "stores its coordinates as 32-bit floats",
}


@pytest.mark.parametrize("kind", sorted(HANDLED))
def test_handled_defects_give_codes_and_reasons(kind, tmp_path, capsys):
    source = MESSES[kind](tmp_path)
    before = digest(tmp_path)
    out = tmp_path.parent / f"{tmp_path.name}-codes.ply"
    code, lines, stdout = run_cli(capsys, "codes", source, "-o", out)
    assert code == 0, lines
    expected = HANDLED[kind]
    if expected is None:
        assert lines == []
    else:
        assert any(expected in x for x in lines), lines
        assert all(x.startswith("edgelbp: warning: ") for x in lines)
    got = load_codes(out)
    n = len(got.values)
    assert n == load_mesh(source).n_vertices
    assert ((got.values >= 0) == got.admissible[:, None]).all()  # -1 exactly where not admissible
    assert ((got.values >= -1) & (got.values <= 15)).all()
    assert 0 < got.admissible.sum() < n
    assert digest(tmp_path) == before


def test_unreferenced_and_isolated_vertices_are_reported_as_such(tmp_path):
    mesh = load_mesh(MESSES["unreferenced vertices"](tmp_path))
    res = compute_codes(mesh, radius="4%").result
    assert (res.reason[-50:] == edgelbp.Reason.UNREFERENCED).all()
    assert (res.values[-50:] == -1).all()


def test_a_cut_scan_names_the_cut_in_python_too(tmp_path):
    mesh = load_mesh(MESSES["duplicated vertices"](tmp_path))
    # was: "use a smaller radius", which does not close a cut
    with pytest.warns(CodesWarning, match="admissible .* merge its duplicate vertices"):
        codes = compute_codes(mesh, radius="4%")
    assert any("meshing_remove_duplicate_vertices" in w for w in codes.warnings)


@pytest.mark.parametrize(
    ("mess", "message"),
    [(soup, "merge them first"), (lambda v, f, c: (v[:3], f[:1] * 0 + [0, 1, 2], c[:3]),
                                   "lies on the mesh boundary")],
    ids=["triangle soup", "one face"],
)  # fmt: skip
def test_python_describe_gives_the_advice_of_the_cause(mess, message):
    v, f, c = mess(*bone())
    # was: "use a smaller radius", whatever the cause
    with pytest.raises(NoAdmissibleVertexError, match=message):
        describe(v, f, c, radius=0.05)


# Inputs refused with one line that says what is wrong and what to do; nothing written.
REFUSED = {
    # kind: (extra arguments, what the line says); "was:" what it said before
    "triangle soup": ((), "merge them first"),  # was: "use a smaller radius"
    "OBJ relative indices": (("--signal", "shape_index"), "merge them first"),  # a soup too
    "one face": ((), "lies on the mesh boundary"),  # was: "smaller radius, e.g." a larger one
    "NaN colours": ((), "NaN or infinite colours"),  # was: "does not have" colours
    "empty PLY file": ((), "empty file (0 bytes)"),  # was: "Eof in header"
    "empty OBJ file": ((), "empty file (0 bytes)"),  # was: "Error while loading OBJ mask"
    # was: codes of the mesh without that face (MeshLab dropped it)
    "OBJ index out of range": (("--signal", "shape_index"), "is a face on vertex 1883"),
    "PLY index out of range": ((), "Bad vertex index in face"),
    "OBJ NaN vertex": (("--signal", "shape_index"), "NaN or infinite coordinates"),
    "point cloud PLY": ((), "is a point cloud"),
    "NaN quality": (("--signal", "quality"), "quality of qnan.ply has NaN"),
    "directory": ((), "is not a file"),
    "missing texture": ((), "texture image"),
}


@pytest.mark.parametrize("kind", sorted(REFUSED))
def test_refused_inputs_fail_in_one_line_and_write_nothing(kind, tmp_path, capsys, plain):
    inputs, outputs = tmp_path / "in", tmp_path / "out"
    inputs.mkdir()
    outputs.mkdir()
    source = MESSES[kind](inputs)
    before = digest(inputs)
    extra, message = REFUSED[kind]
    for command in (
        ["codes", source, "-o", outputs / "c.ply"],
        ["describe", source, "-o", outputs / "d.npz", "--strict"],
        # was (soup, one face): exit 0 and a PLY with no distance anywhere
        ["locate", source, "--query", plain, "-o", outputs / "l.ply", "-w", "15%"],
    ):
        code, lines, stdout = run_cli(capsys, *command, *extra)
        errors = [x for x in lines if x.startswith("edgelbp: error: ")]
        assert code == 2 and len(errors) == 1 and message in errors[0], (command, lines)
        assert stdout == ""
        assert list(outputs.iterdir()) == []
    assert digest(inputs) == before


def test_describe_of_a_folder_of_messy_scans_skips_what_it_cannot_use(tmp_path, capsys):
    inputs = tmp_path / "scans"
    inputs.mkdir()
    kinds = ["holes", "triangle soup", "big-endian PLY", "gzipped PLY", "empty PLY file"]
    paths = [MESSES[k](inputs) for k in kinds]
    out = tmp_path / "d.npz"
    code, lines, stdout = run_cli(capsys, "describe", *paths, "-o", out)
    assert code == 0, lines
    collection = edgelbp.archive.load_descriptor_collection(out)
    assert list(collection.names) == ["holes", "bigendian", "bone"]
    skipped = [x for x in lines if "skip" in x.lower() or "error" in x.lower()]
    assert any("soup" in x and "merge them first" in x for x in skipped), lines
    assert any("empty.ply" in x and "empty file" in x for x in skipped), lines


@pytest.fixture
def unwritable(tmp_path):
    """A folder no process can create files in, root included (chattr +i), removed after."""
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() == 0:
        subprocess.run(["chattr", "+i", str(folder)], check=True)
    else:
        folder.chmod(0o555)
    yield folder
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    folder.chmod(0o755)


@pytest.mark.parametrize("command", ["codes", "describe", "locate"])
def test_unwritable_output_folder_is_refused_before_any_work(command, plain, unwritable, capsys):
    target = unwritable / ("o.npz" if command == "describe" else "o.ply")
    args = {
        "codes": ["codes", plain, "-o", target],
        "describe": ["describe", plain, "-o", target],
        "locate": ["locate", plain, "--query", plain, "-o", target, "-w", "15%"],
    }[command]
    code, lines, stdout = run_cli(capsys, *args)
    # was: exit 1 after all the work, naming a temporary file (".o.ply.<hex>.tmp")
    assert code == 2 and len(lines) == 1, lines
    assert "cannot write in the output folder" in lines[0] and ".tmp" not in lines[0]
    assert stdout == "" and list(unwritable.iterdir()) == []


@pytest.mark.parametrize("command", ["demo", "evaluate"])
def test_an_output_folder_that_cannot_be_created_is_bad_input(command, unwritable, capsys, plain):
    if command == "demo":
        args = ["demo", "-o", unwritable / "demo"]
    else:
        archive = unwritable.parent / "a.npz"
        other = SAMPLES / "colored_airplane.ply"  # two meshes: one listed twice is one model
        assert main(["describe", str(plain), str(other), "-o", str(archive)]) == 0
        labels = unwritable.parent / "labels.csv"
        labels.write_text("name,label\nbone,a\ncolored_airplane,a\n")
        args = ["evaluate", archive, "--labels", labels, "-o", unwritable / "report"]
    capsys.readouterr()
    code, lines, _ = run_cli(capsys, *args)
    # was: exit 1, the bug-report code, with "Operation not permitted" and nothing to do
    assert code == 2 and len(lines) == 1 and "make it writable" in lines[0], lines
    assert list(unwritable.iterdir()) == []


# --- the PyMeshLab filters on MeshSets loaded from messy files -------------------------------


def _meshset(path: Path) -> pymeshlab.MeshSet:
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    return ms


@pytest.mark.parametrize(
    "kind, expected",
    [
        ("holes", None),
        ("two components", "2 connected components"),
        ("non-manifold fin", "non-manifold edges"),
        ("duplicated vertices", "meshing_remove_duplicate_vertices"),
    ],
)
def test_filter_handles_defects_and_says_which(kind, expected, tmp_path):
    ms = _meshset(MESSES[kind](tmp_path))
    with warnings.catch_warnings():  # the cut scan's few admissible vertices: tested above
        warnings.simplefilter("ignore", CodesWarning)
        out = ms.compute_scalar_by_edgelbp_per_vertex()
    # was: no "warnings" in the filter's result, the defect unsaid
    assert [w for w in out["warnings"] if expected in w] if expected else out["warnings"] == []
    assert 0 < out["n_admissible"] < out["n_vertices"]
    saved = plugin.save(ms, tmp_path / "o.ply")
    assert load_codes(saved).values.shape == (out["n_vertices"], 5)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


@pytest.mark.parametrize(
    "kind, message",
    [("triangle soup", "merge them first"), ("one face", "lies on the mesh boundary")],
)
def test_filter_refuses_a_surface_without_interior_and_says_why(kind, message, tmp_path):
    ms = _meshset(MESSES[kind](tmp_path))
    with pytest.raises(pymeshlab.PyMeshLabException, match=message):
        ms.compute_scalar_by_edgelbp_per_vertex()


def test_filter_on_a_texture_whose_image_is_missing_says_so(tmp_path):
    ms = _meshset(missing_texture(tmp_path))
    # was: "run compute_color_from_texture_per_vertex() first", which then fails
    with pytest.raises(plugin.FilterError, match="texture image was not found"):
        ms.compute_scalar_by_edgelbp_per_vertex()


def test_filter_on_a_meshset_with_nan_coordinates_names_them():
    v, f, _ = bone()
    v = v.copy()
    v[3] = np.nan
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "scan")
    # was: "a radius of 4% of the bounding-box diagonal is 0 for a mesh whose vertices all
    # coincide" (the NaN diagonal)
    with pytest.raises(plugin.FilterError, match="NaN or infinite coordinates"):
        ms.compute_scalar_by_edgelbp_per_vertex(signal="shape_index")


def test_plugin_save_into_an_unwritable_folder_fails_cleanly(plain, unwritable):
    ms = _meshset(plain)
    ms.compute_scalar_by_edgelbp_per_vertex()
    # was: PyMeshLab's "Can't open file"; now the filter error, before PyMeshLab writes
    with pytest.raises(plugin.FilterError, match="cannot write in"):
        plugin.save(ms, unwritable / "o.ply")


def test_plugin_save_replaces_a_file_atomically(plain, tmp_path):
    ms = _meshset(plain)
    ms.compute_scalar_by_edgelbp_per_vertex()
    target = tmp_path / "o.ply"
    target.write_bytes(b"old")
    plugin.save(ms, target)
    assert load_codes(target).values.shape[1] == 5
    assert [p.name for p in tmp_path.iterdir()] == ["o.ply"]  # no temporary file left


# --- the Python loaders --------------------------------------------------------------------


def test_load_mesh_reports_colours_it_cannot_use(tmp_path):
    mesh = load_mesh(MESSES["NaN colours"](tmp_path))
    assert mesh.colors is None and "NaN or infinite colours" in " ".join(mesh.notes)
    # the geometry is fine: a relief signal still works
    assert compute_codes(mesh, radius="4%", signal="shape_index").descriptor.n_admissible > 0


def test_load_mesh_of_a_gzip_that_is_not_one(tmp_path):
    path = tmp_path / "scan.ply.gz"
    path.write_bytes(b"ply\nformat ascii 1.0\n")
    with pytest.raises(MeshError, match="cannot decompress"):
        load_mesh(path)


def test_a_gzipped_obj_keeps_its_texture(tmp_path):
    # The OBJ names its MTL, the MTL its PNG, by paths relative to the OBJ's folder (as MeshLab
    # reads them): read from a decompressed temporary copy they are linked beside it, so the
    # colours are the texture's, as from the uncompressed file.
    plain = SAMPLES / "bunny10k_textured.obj"
    for folder in ("materials", "textures"):
        (tmp_path / folder).mkdir()
    mtl = (SAMPLES / "bunny10k_textured.mtl").read_text()
    (tmp_path / "materials" / "bunny.mtl").write_text(
        mtl.replace("map_Kd TextureDouble_A.png", "map_Kd textures/TextureDouble_A.png")
    )
    (tmp_path / "textures" / "TextureDouble_A.png").write_bytes(
        (SAMPLES / "TextureDouble_A.png").read_bytes()
    )
    text = plain.read_bytes().replace(b"./bunny10k_textured.mtl", b"materials/bunny.mtl")
    assert b"mtllib materials/bunny.mtl" in text
    text += b"mtllib materials/bunny.mtl\n"  # named twice: linked once
    (tmp_path / "bunny.obj.gz").write_bytes(gzip.compress(text))
    expected = load_mesh(plain)
    mesh = load_mesh(tmp_path / "bunny.obj.gz")
    assert mesh.name == "bunny" and mesh.color_source == "texture"
    assert len(np.unique(expected.colors, axis=0)) > 10  # not one grey
    np.testing.assert_array_equal(mesh.vertices, expected.vertices)
    np.testing.assert_array_equal(mesh.colors, expected.colors)
    (tmp_path / "textures" / "TextureDouble_A.png").unlink()  # the texture is really read
    assert load_mesh(tmp_path / "bunny.obj.gz").color_source != "texture"
    assert sorted(p.name for p in tmp_path.rglob("*")) == [
        "bunny.mtl", "bunny.obj.gz", "materials", "textures"
    ]  # nothing written beside the input  # fmt: skip


def test_the_command_line_speaks_one_line_in_a_real_process(tmp_path):
    source = MESSES["triangle soup"](tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "plugin")])}
    proc = subprocess.run(
        [sys.executable, "-m", "edgelbp", "codes", str(source), "-o", str(tmp_path / "o.ply")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    lines = [x for x in proc.stderr.splitlines() if "compiling the kernels once" not in x]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "o.ply").exists()

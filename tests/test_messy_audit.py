"""An adversarial user's audit of the public surface: each test is a case that went wrong.

Every case here once ended in an "unexpected ... (this is a bug)" line, a raw Python exception
from a public call, or a message that named the wrong thing. Real files (pymeshlab's sample
bone, painted, via :mod:`test_messy_scans`), real archives and MeshSets; what each test asserts
is what the user now sees.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymeshlab
import pytest
from test_messy_scans import bone, digest, run_cli, write_obj, write_ply

import edgelbp.plugin as plugin
from edgelbp import describe, edge_lbp, ring_radii
from edgelbp.cli import main
from edgelbp.errors import MeshError, NoAdmissibleVertexError, ParameterError, SignalError
from edgelbp.io import load_codes
from edgelbp.retrieval import read_labels
from edgelbp.synthetic import icosphere


@pytest.fixture(scope="module")
def painted(tmp_path_factory) -> Path:
    """The painted bone as a plain PLY."""
    return write_ply(tmp_path_factory.mktemp("plain") / "bone.ply", *bone())


# --- non-ASCII file names ------------------------------------------------------------------


def test_codes_of_a_file_with_a_non_ascii_name_are_written(tmp_path, capsys, painted):
    # was: "unexpected ValueError: non-ASCII character in comment" (plyfile's header is ASCII)
    folder = tmp_path / "fouilles é 2024"
    folder.mkdir()
    source = folder / "tesson à décor.ply"
    source.write_bytes(painted.read_bytes())
    out = folder / "tesson codes.ply"
    code, lines, _ = run_cli(capsys, "codes", source, "-o", out)
    assert code == 0, lines
    reference = tmp_path / "ref.ply"
    assert run_cli(capsys, "codes", painted, "-o", reference)[0] == 0
    got, want = load_codes(out), load_codes(reference)
    assert np.array_equal(got.values, want.values)
    assert got.parameters == want.parameters  # the header comment still parses
    assert any("tesson" in c for c in got.comments)


def test_locate_with_a_non_ascii_query_name_is_written(tmp_path, capsys, painted):
    query = tmp_path / "échantillon.ply"
    query.write_bytes(painted.read_bytes())
    out = tmp_path / "où.ply"
    args = ("locate", painted, "--query", query, "-o", out, "--window", "15%")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 0, lines
    assert out.is_file()


# --- archives that are not archives --------------------------------------------------------


@pytest.fixture(scope="module")
def archive(tmp_path_factory, painted) -> Path:
    """A real one-model collection written by ``edgelbp describe``."""
    out = tmp_path_factory.mktemp("archive") / "arch.npz"
    assert main(["describe", str(painted), "-o", str(out)]) == 0
    return out


def _npy(folder: Path, archive: Path) -> Path:
    path = folder / "descriptors.npz"  # np.save's array under the collection's name
    with open(path, "wb") as fh:
        np.save(fh, np.load(archive)["edgelbp"])
    return path


def _truncated(folder: Path, archive: Path) -> Path:
    path = folder / "cut.npz"  # a copy interrupted half-way
    data = archive.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def _empty(folder: Path, archive: Path) -> Path:
    path = folder / "empty.npz"
    path.write_bytes(b"")
    return path


def _mesh(folder: Path, archive: Path) -> Path:
    path = folder / "scan.npz"  # a mesh renamed by mistake
    path.write_bytes(write_ply(folder / "scan.ply", *bone()).read_bytes())
    return path


BAD_ARCHIVES = {
    "single .npy": (_npy, "holds a single .npy array"),
    "truncated": (_truncated, "File is not a zip file"),
    "empty": (_empty, "an empty file"),
    "a mesh": (_mesh, "not an .npz archive"),
}

COMMANDS = {
    "retrieve": lambda bad, out: ["retrieve", bad, "--query", "bone"],
    "evaluate": lambda bad, out: ["evaluate", bad, "--labels", out / "l.csv", "-o", out / "r"],
    "index build": lambda bad, out: ["index", "build", bad, "-o", out / "a.index"],
    "describe --append": lambda bad, out: ["describe", out.parent / "bone.ply", "--append", bad],
    "distance": lambda bad, out: ["distance", bad, out.parent / "bone.ply"],
}


@pytest.mark.parametrize("kind", BAD_ARCHIVES)
@pytest.mark.parametrize("command", COMMANDS)
def test_a_damaged_or_foreign_archive_is_named_in_one_line(
    command, kind, tmp_path, capsys, archive, painted
):
    # was: "unexpected TypeError: 'numpy.ndarray' object does not support the context manager
    # protocol", "unexpected BadZipFile", "unexpected EOFError" (exit 1) and an "unclosed
    # file" warning, or "has no parameters inside (written by an older edgelbp)" for a mesh
    make, message = BAD_ARCHIVES[kind]
    (tmp_path / "bone.ply").write_bytes(painted.read_bytes())
    out = tmp_path / "out"
    out.mkdir()
    (out / "l.csv").write_text("bone,a\n")
    bad = make(tmp_path, archive)
    before = digest(tmp_path)
    code, lines, _ = run_cli(capsys, *COMMANDS[command](bad, out))
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("edgelbp: error: "), lines
    assert str(bad) in lines[0] and message in lines[0], lines
    assert "unexpected" not in lines[0]
    assert digest(tmp_path) == before  # nothing written, nothing replaced


@pytest.mark.parametrize("kind", BAD_ARCHIVES)
def test_retrieve_with_a_damaged_index_file_says_it_is_not_an_index(
    kind, tmp_path, capsys, archive
):
    bad = BAD_ARCHIVES[kind][0](tmp_path, archive)
    code, lines, _ = run_cli(capsys, "retrieve", archive, "--query", "bone", "--index", bad)
    assert code == 2
    assert lines == [
        f"edgelbp: error: {bad} is not an edgelbp index: build one with `edgelbp index build`"
    ]


# --- labels files from spreadsheets ----------------------------------------------------------


def test_labels_saved_by_a_spreadsheet_as_csv_utf8_are_read(tmp_path):
    # Excel's "CSV UTF-8" starts with a byte-order mark, which was read into the first name
    path = tmp_path / "labels.csv"
    path.write_bytes("name,class\r\ntesson à,amphore\r\nbone,os\r\n".encode("utf-8-sig"))
    assert read_labels(path) == {"tesson à": "amphore", "bone": "os"}
    path.write_bytes("bone,os\r\n".encode("utf-8-sig"))  # no header: the mark hid the name
    assert read_labels(path) == {"bone": "os"}


def test_evaluate_with_labels_that_are_not_utf8_says_so(tmp_path, capsys, archive):
    # was: "unexpected UnicodeDecodeError: 'utf-8' codec can't decode byte 0xe9" (exit 1)
    labels = tmp_path / "labels.csv"
    labels.write_bytes("tesson à,amphore\nbone,os\n".encode("cp1252"))
    out = tmp_path / "report"
    code, lines, _ = run_cli(capsys, "evaluate", archive, "--labels", labels, "-o", out)
    assert code == 2
    assert len(lines) == 1 and "is not UTF-8 text" in lines[0] and str(labels) in lines[0]
    assert "save it as CSV UTF-8" in lines[0]
    assert not out.exists()


def test_evaluate_with_a_folder_as_labels_says_it_is_not_a_file(tmp_path, capsys, archive):
    args = ("evaluate", archive, "--labels", tmp_path, "-o", tmp_path / "r")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 2
    assert lines == [
        f"edgelbp: error: labels file {tmp_path} is not a file: pass a CSV of name,class rows"
    ]


# --- arrays the core must refuse, not silently change ----------------------------------------


def _sphere():
    v, f = icosphere(2)
    return np.asarray(v, float), np.asarray(f), np.asarray(v, float)[:, 0].copy()


def test_complex_vertices_are_refused_not_silently_made_real():
    # was: accepted, the imaginary parts dropped with only a ComplexWarning
    v, f, h = _sphere()
    with pytest.raises(MeshError, match="vertices must be real numbers, got dtype complex128"):
        edge_lbp(v + 0.5j, f, h, radius=0.4)
    with pytest.raises(MeshError, match="real numbers"):
        describe(v.astype(np.complex64), f, h=h, radius=0.4)


def test_a_complex_signal_is_refused_not_silently_made_real():
    v, f, h = _sphere()
    with pytest.raises(SignalError, match="h must be real, got complex values"):
        edge_lbp(v, f, h + 1j, radius=0.4)


def test_every_reasonable_real_array_still_gives_the_same_codes():
    # the refusals above must not touch any accepted layout or dtype
    v, f, h = _sphere()
    want = edge_lbp(v, f, h, radius=0.4).values
    wide = np.zeros((len(v), 6))
    wide[:, ::2] = v
    layouts = [
        (v.astype(np.float32), f, h.astype(np.float32)),
        (np.asfortranarray(v), np.asfortranarray(f), h),
        (wide[:, ::2], f.astype(np.uint32), np.repeat(h, 2)[::2]),
        (v.astype(">f8"), f.astype(">i4").astype(float), h.tolist()),
    ]
    for vertices, faces, signal in layouts:
        assert np.array_equal(edge_lbp(vertices, faces, signal, radius=0.4).values, want)


# --- the window is not the radius ------------------------------------------------------------


@pytest.mark.parametrize(
    "window, message",
    [
        ("0", "window must be positive and finite, got '0': pass the window as a length"),
        ("-1", "window must be positive and finite, got '-1'"),
        ("abc", "cannot read the window 'abc': pass the window as a length"),
        ("200%", "a percentage window must lie in (0, 100], got '200%'"),
    ],
)
def test_locate_names_a_bad_window_as_the_window(window, message, tmp_path, capsys, painted):
    # was: "radius must be positive and finite, got '0': pass the radius of the largest ring"
    out = tmp_path / "o.ply"
    args = ("locate", painted, "--query", painted, "-o", out, f"--window={window}")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 2
    assert len(lines) == 1 and message in lines[0], lines
    assert "radius" not in lines[0]
    assert not out.exists()


def test_a_bad_radius_is_still_named_the_radius(tmp_path, capsys, painted):
    args = ("locate", painted, "--query", painted, "-o", tmp_path / "o.ply", "--window", "15%")
    code, lines, _ = run_cli(capsys, *args, "--radius", "0")
    assert code == 2 and "radius must be positive and finite, got '0'" in lines[0]


# --- the PyMeshLab filters ------------------------------------------------------------------


def _meshset(copies: int = 2) -> pymeshlab.MeshSet:
    v, f, c = bone()
    rgba = np.column_stack([c / 255.0, np.ones(len(c))])
    ms = pymeshlab.MeshSet()
    for _ in range(copies):
        ms.add_mesh(pymeshlab.Mesh(v, f, v_color_matrix=rgba))
    return ms


@pytest.mark.parametrize("missing", ["nope.npz", "folder"])
def test_pattern_filter_with_a_query_file_that_is_not_there_is_a_filter_error(missing, tmp_path):
    # was: a bare FileNotFoundError ("no descriptor file at nope.npz"), not PyMeshLab's kind
    query = tmp_path / missing
    if missing == "folder":
        query.mkdir()
    ms = _meshset()
    quality = np.array(ms.current_mesh().vertex_scalar_array())
    with pytest.raises(plugin.FilterError, match="Failed to apply filter") as err:
        ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=str(query))
    assert isinstance(err.value, pymeshlab.PyMeshLabException)
    problem = "is not a file" if missing == "folder" else "does not exist"
    assert f"query {query} {problem}: pass a descriptor .npz" in str(err.value)
    assert np.array_equal(ms.current_mesh().vertex_scalar_array(), quality)  # left as it was


@pytest.mark.parametrize("steps", ["compute_scalar_by_edgelbp_per_vertex", [("x",)], [("x", None)]])
def test_save_filter_script_of_a_malformed_step_list_says_what_a_step_is(steps, tmp_path):
    # was: "ValueError: not enough values to unpack" / "AttributeError: 'NoneType' object has
    # no attribute 'items'"
    out = tmp_path / "p.mlx"
    with pytest.raises(plugin.ScriptError, match=r"step 1: expected a Step or a \(filter name"):
        plugin.save_filter_script(steps, out)
    assert not out.exists()


def test_pattern_filter_names_a_bad_window_as_the_window():
    ms = _meshset()
    with pytest.raises(pymeshlab.PyMeshLabException, match="window must be positive and finite"):
        ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=1, window=0)


def test_view_names_a_bad_detail_as_the_detail(tmp_path, capsys, painted):
    # was: "radius must be positive and finite, got '0': pass the radius of the largest ring"
    out = tmp_path / "field.png"
    args = ("view", painted, "--picture", "field", "--png", out, "--detail", "0")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 2
    assert lines == [
        "edgelbp: error: --detail must be positive and finite, got '0': pass the --detail as a "
        "length in model units or as a percentage of the bounding-box diagonal (e.g. 15%)"
    ]
    assert not out.exists()


# --- a text mesh cut short -------------------------------------------------------------------


@pytest.fixture(scope="module")
def obj_bytes(tmp_path_factory) -> bytes:
    v, f, _ = bone()
    return write_obj(tmp_path_factory.mktemp("obj") / "bone.obj", v, f).read_bytes()


def test_an_obj_cut_inside_its_faces_is_said_to_be_cut(tmp_path, capsys, obj_bytes):
    # was: codes written from the faces left, without a word (a copy interrupted at 99.9%)
    cut = tmp_path / "cut.obj"
    cut.write_bytes(obj_bytes[: int(len(obj_bytes) * 0.999)])
    out = tmp_path / "cut_lbp.ply"
    code, lines, _ = run_cli(capsys, "codes", cut, "-o", out, "--signal", "shape_index")
    assert code == 0
    warning = [x for x in lines if "cut short" in x]
    assert len(warning) == 1 and warning[0].startswith("edgelbp: warning: cut.obj does not end")
    whole = tmp_path / "whole.obj"
    whole.write_bytes(obj_bytes)
    code, lines, _ = run_cli(capsys, "codes", whole, "-o", tmp_path / "w.ply", "--signal", "relief")
    assert not any("cut short" in x for x in lines)  # a complete file says nothing of it


def test_an_obj_cut_inside_its_vertices_is_not_called_just_a_point_cloud(
    tmp_path, capsys, obj_bytes
):
    # was: "is a point cloud ...: reconstruct a surface first", advice for another problem
    cut = tmp_path / "cut.obj"
    cut.write_bytes(obj_bytes[: len(obj_bytes) // 3])
    out = tmp_path / "o.ply"
    code, lines, _ = run_cli(capsys, "codes", cut, "-o", out, "--signal", "shape_index")
    assert code == 2 and len(lines) == 1
    assert "is a point cloud" in lines[0] and "may have been cut short" in lines[0]
    assert "export it again" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "radius, rings, message",
    [
        (0.0, 5, "radius must be a positive finite length, got 0.0"),
        (np.nan, 5, "radius must be a positive finite length, got nan"),
        (-1.0, 5, "radius must be a positive finite length, got -1.0"),
        (1.0, 0, "rings must be an integer >= 1, got 0"),
        (1.0, 2.5, "rings must be an integer >= 1, got 2.5"),
    ],
)
def test_ring_radii_refuses_what_edge_lbp_refuses(radius, rings, message):
    # was: zeros, NaNs, negative radii or an empty array, without a word
    with pytest.raises(ParameterError, match=re.escape(message)):
        ring_radii(radius, rings)


def test_ring_radii_of_valid_parameters_are_the_papers():
    assert np.array_equal(ring_radii(0.5, 5), 0.5 * np.arange(1, 6) / 5)
    assert np.array_equal(ring_radii(np.float32(0.5), np.int64(2)), [0.25, 0.5])


# --- scales double precision cannot hold -----------------------------------------------------


@pytest.mark.parametrize("scale", [1e-100, 1e100])
def test_a_mesh_at_a_scale_float64_cannot_hold_is_told_to_rescale(scale):
    # was: "the radius is too large for the mesh or the mesh has no interior" (every face is
    # degenerate once fourth powers of the coordinates leave float64's range)
    v, f, c = bone()
    with pytest.raises(NoAdmissibleVertexError, match="rescale the mesh") as err:
        describe(v * scale, f, colors=c, radius=0.05 * scale)
    assert "degenerate 1,513" in str(err.value) and "radius is too large" not in str(err.value)


def test_a_mesh_whose_bounding_box_overflows_is_told_to_rescale(tmp_path, capsys):
    # was: "warning: overflow encountered in dot" then "radius must be a positive finite
    # length, got inf: pass the radius of the largest ring", though no radius was given
    v, f, c = bone()
    source = write_ply(tmp_path / "huge.ply", v * 1e300, f, c)
    code, lines, _ = run_cli(capsys, "codes", source, "-o", tmp_path / "o.ply")
    assert code == 2
    assert lines == [
        "edgelbp: error: huge: a radius of 4% of the bounding-box diagonal is infinite: the "
        "mesh's coordinates are too large for double precision; rescale the mesh (e.g. to "
        "metres or millimetres)"
    ]


@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_retrieve_with_a_query_path_that_is_not_a_file_says_so(kind, tmp_path, capsys, archive):
    # was: "no model called '/data/sherd.ply' in the collection", for a mistyped path
    query = tmp_path / ("sherd.ply" if kind == "missing" else "scans")
    if kind == "folder":
        query.mkdir()
    code, lines, _ = run_cli(capsys, "retrieve", archive, "--query", query)
    problem = "does not exist" if kind == "missing" else "is not a file"
    assert code == 2
    assert lines == [
        f"edgelbp: error: the query {query} {problem}, and no model of the collection has "
        "that name: pass a mesh file, a descriptor .npz or one of the collection's names"
    ]


def test_retrieve_with_an_unknown_model_name_still_lists_the_names(capsys, archive):
    code, lines, _ = run_cli(capsys, "retrieve", archive, "--query", "femur")
    assert code == 2 and "no model called 'femur' in the collection (bone)" in lines[0]


# --- the signal asked for is the one named ----------------------------------------------------


def test_lab_on_a_mesh_without_colour_names_lab(tmp_path, capsys):
    # was: "signal 'lightness' needs per-vertex colours", for --signal lab
    v, f, _ = bone()
    source = write_obj(tmp_path / "plain.obj", v, f)  # an OBJ without colour
    code, lines, _ = run_cli(capsys, "codes", source, "-o", tmp_path / "o.ply", "--signal", "lab")
    assert code == 2 and len(lines) == 1
    assert "signal 'lab' needs per-vertex colours" in lines[0] and "lightness" not in lines[0]
    with pytest.raises(SignalError, match="signal 'lab' needs per-vertex colours"):
        describe(v, f, radius=0.05, signal="lab")


def _comma_obj(folder: Path) -> tuple[Path, int]:
    v, f, _ = bone()
    text = write_obj(folder / "plain.obj", v, f).read_text()
    lines = [x.replace(".", ",") if x.startswith("v ") else x for x in text.splitlines()]
    (folder / "fouille.obj").write_text("# exported\n" + "\n".join(lines) + "\n")
    return folder / "fouille.obj", 2


def _comma_off(folder: Path) -> tuple[Path, int]:
    v, f, _ = bone()
    lines = ["OFF", f"{len(v)} {len(f)} 0"]
    lines += [" ".join(f"{x:.9f}".replace(".", ",") for x in row) for row in v]
    lines += [f"3 {a} {b} {c}" for a, b, c in f]
    (folder / "fouille.off").write_text("\n".join(lines) + "\n")
    return folder / "fouille.off", 3


def _comma_ply(folder: Path) -> tuple[Path, int]:
    data = write_ply(folder / "plain.ply", *bone(), text=True).read_bytes()
    head, body = data.split(b"end_header\n", 1)
    rows = body.split(b"\n")
    rows[:1872] = [r.replace(b".", b",") for r in rows[:1872]]
    (folder / "fouille.ply").write_bytes(head + b"end_header\n" + b"\n".join(rows))
    return folder / "fouille.ply", head.count(b"\n") + 2


@pytest.mark.parametrize("make", [_comma_obj, _comma_off, _comma_ply], ids=["OBJ", "OFF", "PLY"])
def test_a_text_mesh_written_with_decimal_commas_is_refused_naming_them(make, tmp_path, capsys):
    # a European-locale export: OBJ and OFF were "a radius of 4% of the bounding-box diagonal
    # is 0 for a mesh whose vertices all coincide: give an absolute radius" (MeshLab read
    # 0,125 as 0), an ASCII PLY "cannot read (Unexpected EOF): the file is damaged"
    source, line = make(tmp_path)
    out = tmp_path / "o.ply"
    code, err, _ = run_cli(capsys, "codes", source, "-o", out, "--signal", "shape_index")
    assert code == 2
    assert err == [
        f"edgelbp: error: {source}: line {line} writes its coordinates with decimal commas (an "
        "exporter set to a locale that does), which MeshLab reads as other numbers: export it "
        "again with decimal points"
    ]
    assert not out.exists()


def test_locate_with_a_window_too_small_for_any_distance_writes_nothing(tmp_path, capsys, painted):
    # was: exit 0 and a PLY whose every distance was NaN ("1,872 vertices with too few
    # admissible neighbours have no distance"), the region empty
    out = tmp_path / "o.ply"
    args = ("locate", painted, "--query", painted, "-o", out, "--window", "2%")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 2 and len(lines) == 1
    assert "no window of radius 0.02123 holds the 64 admissible vertices" in lines[0]
    assert "use a larger --window" in lines[0]
    assert not out.exists()


# --- work too large for the machine ----------------------------------------------------------


def test_an_absurd_ring_count_is_a_parameter_error(tmp_path, capsys, painted):
    # was: "unexpected MemoryError: Unable to allocate 728. TiB" (--rings 100000000000000)
    out = tmp_path / "o.ply"
    code, lines, _ = run_cli(capsys, "codes", painted, "-o", out, "--rings", "100000000000000")
    assert code == 2
    assert lines == [
        "edgelbp: error: bone: rings must be at most 32767, got 100000000000000: the paper uses 5"
    ]
    with pytest.raises(ParameterError, match="rings must be at most 32767"):
        edge_lbp(*_sphere(), radius=0.4, rings=10**20)  # was: "Maximum allowed size exceeded"


def _codes_with_memory_limit(painted: Path, out: Path, rings: int) -> subprocess.CompletedProcess:
    """``edgelbp codes`` in a real process whose address space is capped at 4 GiB."""

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    args = ["codes", str(painted), "-o", str(out), "--rings", str(rings)]
    return subprocess.run(
        [sys.executable, "-m", "edgelbp", *args],
        preexec_fn=cap,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )


def test_running_out_of_memory_says_what_makes_the_work_smaller(tmp_path, painted):
    # was: "unexpected MemoryError: ... (this is a bug: please report it)"
    control = _codes_with_memory_limit(painted, tmp_path / "five.ply", 5)
    assert control.returncode == 0, control.stderr  # the cap leaves room for ordinary work
    out = tmp_path / "many.ply"
    run = _codes_with_memory_limit(painted, out, 30000)  # (n, rings) arrays of GiB
    lines = [x for x in run.stderr.splitlines() if "compiling the kernels" not in x]
    assert run.returncode == 1
    assert len(lines) == 1 and lines[0].startswith("edgelbp: error: out of memory (")
    assert "use fewer --rings or --samples, or a simplified mesh" in lines[0]
    assert "bug" not in lines[0] and not out.exists()


# --- a PLY header that declares fewer faces than the file holds -----------------------------


def _declare_fewer_faces(source: Path, target: Path, fewer: int) -> int:
    """Copy ``source`` with its header's face count lowered by ``fewer``; the true count."""
    data = source.read_bytes()
    head, body = data.split(b"end_header", 1)
    count = int(re.search(rb"element face (\d+)", head).group(1))
    head = head.replace(b"element face %d" % count, b"element face %d" % (count - fewer))
    target.write_bytes(head + b"end_header" + body)
    return count


@pytest.mark.parametrize("kind", ["binary", "text", "big-endian", "quads and triangles", "gzipped"])
def test_a_ply_holding_more_faces_than_its_header_declares_is_told(kind, tmp_path, capsys):
    # was: MeshLab read the declared faces and dropped the rest without a word (holes, codes
    # changed around them); now the codes are computed and the note names the missing faces.
    from edgelbp.io import load_mesh

    v, f, rgb = bone()
    polygons = None
    if kind == "quads and triangles":  # mixed list lengths: walked face by face
        polygons = [list(t) for t in f[:-2]] + [[*f[-2], f[-1][2]]]
    full = write_ply(
        tmp_path / "full.ply", v, f, rgb, text=kind == "text",
        byte_order=">" if kind == "big-endian" else "<", polygons=polygons,
    )  # fmt: skip
    assert load_mesh(full).notes == ()
    damaged = tmp_path / "damaged.ply"
    count = _declare_fewer_faces(full, damaged, 5)
    if kind == "gzipped":
        import gzip

        damaged = tmp_path / "damaged.ply.gz"
        damaged.write_bytes(gzip.compress((tmp_path / "damaged.ply").read_bytes()))
    mesh = load_mesh(damaged)
    assert len(mesh.faces) < len(load_mesh(full).faces)  # MeshLab did drop them
    (note,) = mesh.notes
    assert f"holds 5 more face records than the {count - 5:,} its header declares" in note
    assert f"correct the count in the header ({count:,} faces)" in note
    code, lines, _ = run_cli(capsys, "codes", damaged, "-o", tmp_path / "codes.ply")
    assert code == 0
    assert any("5 more face records" in line for line in lines)


def test_bytes_after_the_declared_faces_that_are_not_faces_are_not_called_faces(tmp_path):
    from edgelbp.io import load_mesh

    full = write_ply(tmp_path / "full.ply", *bone())
    padded = tmp_path / "padded.ply"
    padded.write_bytes(full.read_bytes() + bytes(64))  # zero padding: no face has 0 corners
    assert load_mesh(padded).notes == ()
    one = tmp_path / "one.ply"
    _declare_fewer_faces(full, one, 1)
    assert "holds 1 more face record than" in load_mesh(one).notes[0]


def test_meshlabs_textured_ply_holding_undeclared_faces_is_told(tmp_path):
    # was: a face element with two lists (MeshLab's export of a textured scan writes each
    # face's vertex indices, its texture coordinates and its colour) was not checked, so a
    # lowered count lost faces without a word.
    from edgelbp.io import load_mesh

    ms = pymeshlab.MeshSet()
    samples = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
    ms.load_new_mesh(str(samples / "bunny10k_textured.obj"))
    full = tmp_path / "full.ply"
    ms.save_current_mesh(str(full), save_wedge_texcoord=True, save_face_color=True)
    head = full.read_bytes().split(b"end_header")[0]
    assert b"property list uchar float texcoord" in head and b"property uchar red" in head
    assert load_mesh(full).notes == ()
    damaged = tmp_path / "damaged.ply"
    count = _declare_fewer_faces(full, damaged, 7)
    (note,) = load_mesh(damaged).notes
    assert f"holds 7 more face records than the {count - 7:,} its header declares" in note
    padded = tmp_path / "padded.ply"  # bytes that are not faces are not counted as faces
    padded.write_bytes(full.read_bytes() + bytes(64))
    assert load_mesh(padded).notes == ()


def test_every_sample_ply_declares_all_its_faces():
    from edgelbp._mesh_files import ply_header, ply_undeclared_records

    samples = sorted((Path(pymeshlab.__file__).parent / "tests" / "sample_meshes").glob("*.ply"))
    assert samples
    for path in samples:
        header = ply_header(path)
        assert header.elements[-1][0] == "face"
        assert ply_undeclared_records(path, header) is None, path.name


def test_an_off_holding_more_faces_than_its_header_declares_is_told(tmp_path):
    from edgelbp.io import load_mesh

    v, f, _ = bone()
    body = [f"{x!r} {y!r} {z!r}" for x, y, z in v] + [f"3 {a} {b} {c}" for a, b, c in f]
    full = tmp_path / "full.off"
    full.write_text("OFF\n# exported\n" + f"{len(v)} {len(f)} 0\n" + "\n".join(body) + "\n\n")
    assert load_mesh(full).notes == ()
    damaged = tmp_path / "damaged.off"
    damaged.write_text(full.read_text().replace(f"{len(v)} {len(f)} 0", f"{len(v)} {len(f) - 3} 0"))
    mesh = load_mesh(damaged)
    assert len(mesh.faces) == len(f) - 3  # MeshLab did drop them
    assert f"holds 3 more face records than the {len(f) - 3:,} its header" in mesh.notes[0]

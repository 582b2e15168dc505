"""Issue 15: what a PyMeshLab user trips over, each defect on real files and real MeshSets."""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest
from test_cli import SAMPLES, edgelbp

from edgelbp import plugin as _plugin  # noqa: F401  (registers the filters on MeshSet)
from edgelbp.cli import COMMANDS, main
from edgelbp.errors import MeshError

AIRPLANE = SAMPLES / "colored_airplane.ply"  # 7,017 vertices with vertex colours
BONE = SAMPLES / "bone.ply"  # 1,872 vertices, every one white
BUNNY = SAMPLES / "bunny10k_textured.obj"  # colour from TextureDouble_A.png beside it
COW = SAMPLES / "cow.obj"


def _truncated(path: Path, source: Path = AIRPLANE) -> Path:
    """A real PLY cut inside its header: PyMeshLab fails on it ('Syntax error on header')."""
    path.write_bytes(source.read_bytes()[:200])
    return path


@pytest.fixture()
def folder(tmp_path, monkeypatch) -> Path:
    """``tmp/meshes/`` with a good PLY, a truncated one and another good one; cwd = ``tmp``."""
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    shutil.copy(BONE, meshes / "a.ply")
    _truncated(meshes / "b_broken.ply")
    shutil.copy(AIRPLANE, meshes / "c.ply")
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --- 1. a failed load leaves the working directory where it was ------------------------------


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_describe_survives_a_broken_file_and_writes_where_asked(folder, jobs):
    files = ["meshes/a.ply", "meshes/b_broken.ply", "meshes/c.ply"]
    proc = edgelbp("describe", *files, "-o", "all.npz", "-r", "4%", "-j", jobs, cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert "2 descriptors, 1 skipped" in proc.stdout
    assert "does not exist" not in proc.stderr and "b_broken.ply" in proc.stderr
    for name in ("all.npz", "all.json", "all.csv"):
        assert (folder / name).is_file() and not (folder / "meshes" / name).exists()


def test_broken_file_first_does_not_lose_the_rest(folder):
    files = ["meshes/b_broken.ply", "meshes/a.ply", "meshes/c.ply"]
    proc = edgelbp("describe", *files, "-o", "all.npz", "-r", "4%", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert "2 descriptors, 1 skipped" in proc.stdout


def test_all_failed_describe_exits_non_zero(folder):
    proc = edgelbp("describe", "meshes/b_broken.ply", "-o", "all.npz", "-r", "4%", cwd=folder)
    assert proc.returncode != 0
    assert "none of the 1 meshes" in proc.stderr and not (folder / "all.npz").exists()


READERS = ["codes", "describe", "locate"]


@pytest.mark.parametrize("command", READERS)
def test_reader_commands_keep_the_working_directory(folder, command, capsys):
    if command not in COMMANDS:
        pytest.skip(f"no '{command}' subcommand on this branch")
    args = {
        "codes": ["codes", "meshes/b_broken.ply", "-o", "out.ply", "-r", "4%"],
        "describe": ["describe", "meshes/b_broken.ply", "-o", "out.npz", "-r", "4%"],
        "locate": ["locate", "meshes/b_broken.ply", "meshes/a.ply", "-r", "4%"],
    }[command]
    assert main(args) != 0
    assert Path.cwd() == folder
    # and the next relative path still means what it says
    assert main(["codes", "meshes/a.ply", "-o", "out.ply", "-r", "4%", "--signal", "gray"]) == 0
    assert (folder / "out.ply").is_file()


def test_plugin_readers_keep_the_working_directory(folder):
    import edgelbp.plugin as plugin
    from edgelbp.io import load_codes

    with pytest.raises(MeshError, match="b_broken.ply"):
        load_codes("meshes/b_broken.ply", pymeshlab.MeshSet())
    assert Path.cwd() == folder
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(BONE))
    ms.compute_scalar_by_edgelbp_per_vertex(signal="shape_index")
    plugin.save(ms, "bone_codes.ply")
    assert Path.cwd() == folder and (folder / "bone_codes.ply").is_file()


# --- 5. a missing texture is looked up beside the mesh, not in the working directory ---------


def test_missing_texture_is_not_found_in_the_working_directory(tmp_path, monkeypatch):
    notex = tmp_path / "notex"
    notex.mkdir()
    shutil.copy(BUNNY, notex / BUNNY.name)
    shutil.copy(SAMPLES / "bunny10k_textured.mtl", notex)
    shutil.copy(SAMPLES / "TextureDouble_A.png", tmp_path)  # in the cwd, not beside the mesh
    monkeypatch.chdir(tmp_path)
    proc = edgelbp(
        "codes", "notex/bunny10k_textured.obj", "-o", "out.ply", "-r", "4%", cwd=tmp_path
    )
    assert "this is a bug" not in proc.stderr
    assert proc.returncode == 2 and "texture image" in proc.stderr


# --- 2. the colour filter reads the last computation; re-running replaces ------------------


def _bone_meshset() -> pymeshlab.MeshSet:
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(BONE))
    return ms


def test_colour_filter_follows_the_last_rings_and_samples():
    from edgelbp.io import compute_codes, load_mesh
    from edgelbp.viz.colors import code_colors

    ms = _bone_meshset()
    ms.compute_scalar_by_edgelbp_per_vertex(rings=5, signal="shape_index")
    ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(3.0), rings=3, samples=8, signal="shape_index"
    )
    out = ms.compute_color_by_edgelbp_per_vertex()
    reference = compute_codes(
        load_mesh(BONE), radius="3%", rings=3, samples=8, signal="shape_index"
    ).result.values[:, 2]
    assert out == {"ring": 3, "samples": 8, "colored": int((reference >= 0).sum())}
    rgb = ms.current_mesh().vertex_color_matrix()[:, :3]
    np.testing.assert_allclose(rgb, code_colors(reference, 8), atol=1.5 / 255)
    with pytest.raises(pymeshlab.PyMeshLabException, match="samples=8"):
        ms.compute_color_by_edgelbp_per_vertex(samples=15)
    with pytest.raises(pymeshlab.PyMeshLabException, match=r"1\.\.3"):
        ms.compute_color_by_edgelbp_per_vertex(ring=5)


def test_rerunning_the_codes_filter_replaces_its_attributes():
    from pymeshlab_edgelbp.filters import _has_attribute, edgelbp_attribute_names

    ms = _bone_meshset()
    ms.compute_scalar_by_edgelbp_per_vertex(signal="shape_index")
    first = edgelbp_attribute_names(ms.current_mesh())
    for radius in (2.0, 3.0, 5.0):
        ms.compute_scalar_by_edgelbp_per_vertex(
            radius=pymeshlab.PercentageValue(radius), signal="shape_index"
        )
        ms.compute_color_by_edgelbp_per_vertex()
    mesh = ms.current_mesh()
    assert edgelbp_attribute_names(mesh) == first and len(first) == 10
    for name in [*first, "edgelbp_red", "edgelbp_green", "edgelbp_blue"]:
        assert not _has_attribute(mesh, f"{name}_previous1"), name
    assert ms.mesh_number() == 1 and ms.current_mesh_id() == 0


def test_colour_filter_on_an_empty_meshset_raises_the_plugins_error():
    from edgelbp.plugin import FilterError

    with pytest.raises(FilterError, match="empty"):
        pymeshlab.MeshSet().compute_color_by_edgelbp_per_vertex()


# --- 3. the per-ring attributes come back ----------------------------------------------------


def _codes_of(ms: pymeshlab.MeshSet) -> np.ndarray:
    mesh = ms.current_mesh()
    return np.column_stack(
        [mesh.vertex_custom_scalar_attribute_array(f"edgelbp_ring{k}") for k in (1, 2, 3, 4, 5)]
    )


def test_plugin_save_round_trips_through_pymeshlab_plyfile_and_open3d(tmp_path):
    import edgelbp.plugin as plugin
    from edgelbp.io import load_codes

    ms = _bone_meshset()
    out = ms.compute_scalar_by_edgelbp_per_vertex(signal="shape_index", ring=3)
    expected = _codes_of(ms)
    assert len(np.unique(expected[:, 2])) > 5
    path = plugin.save(ms, tmp_path / "bone_codes.ply")

    # plyfile: every property
    vertex = plyfile.PlyData.read(str(path))["vertex"]
    for k in range(5):
        np.testing.assert_array_equal(vertex[f"edgelbp_ring{k + 1}"], expected[:, k])
    np.testing.assert_array_equal(vertex["quality"], expected[:, 2])
    assert vertex["edgelbp_radius"][0] == pytest.approx(out["radius"])

    # load_codes: arrays, and a MeshSet with the attributes again
    again = pymeshlab.MeshSet()
    codes = load_codes(path, again)
    np.testing.assert_array_equal(codes.values, expected)
    assert codes.parameters == {"rings": 5, "samples": 15, "radius": out["radius"]}
    np.testing.assert_array_equal(_codes_of(again), expected)
    assert again.compute_color_by_edgelbp_per_vertex()["ring"] == 5

    # Open3D's tensor point-cloud reader keeps every property
    import open3d as o3d

    pcd = o3d.t.io.read_point_cloud(str(path))
    np.testing.assert_array_equal(pcd.point["edgelbp_ring3"].numpy().ravel(), expected[:, 2])


def test_load_codes_reads_the_codes_commands_ply(tmp_path):
    from edgelbp.io import compute_codes, load_codes, load_mesh

    out = tmp_path / "airplane_codes.ply"
    assert main(["codes", str(AIRPLANE), "-o", str(out), "-r", "3%", "--rings", "4"]) == 0
    reference = compute_codes(load_mesh(AIRPLANE), radius="3%", rings=4)
    ms = pymeshlab.MeshSet()
    codes = load_codes(out, ms)
    np.testing.assert_array_equal(codes.values, reference.result.values)
    np.testing.assert_array_equal(codes.admissible, reference.result.admissible)
    assert codes.parameters == {"rings": 4, "samples": 15, "radius": reference.radius}
    assert ms.compute_color_by_edgelbp_per_vertex()["ring"] == 4


def test_demo_report_says_which_tool_sees_what(tmp_path):
    from edgelbp.cli import run_demo

    report = run_demo(tmp_path / "demo", progress=lambda x, **k: x)[-1].read_text()
    assert "load_codes" in report and "read_point_cloud" in report
    assert "the properties edgelbp_ring1..5 every ring" not in report


# --- 4. constant signals and few admissible vertices are warned about ----------------------


def test_constant_signal_warns_in_python_and_on_the_command_line(tmp_path):
    from edgelbp.io import CodesWarning, compute_codes, load_mesh

    bone = load_mesh(BONE)
    with pytest.warns(CodesWarning, match="one value on every vertex"):
        codes = compute_codes(bone, radius="4%")
    assert (codes.result.values[codes.result.admissible] == 0).all()  # why it is worth a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", CodesWarning)
        compute_codes(bone, radius="4%", signal="shape_index")  # a relief varies: no warning
    proc = edgelbp("codes", BONE, "-o", tmp_path / "bone.ply", "-r", "4%")
    assert proc.returncode == 0
    assert "edgelbp: warning: bone: signal 'lightness' has one value on every vertex" in (
        proc.stderr
    )


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_few_admissible_vertices_warn_in_describe(tmp_path, jobs):
    # The README's example radius, 0.5, leaves 283 of bone's 1,872 vertices admissible.
    out = tmp_path / "d.npz"
    proc = edgelbp(
        "describe", BONE, AIRPLANE, "-o", out, "-r", "0.5", "--signal", "shape_index", "-j", jobs
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "are admissible at radius 0.5" in line]
    assert len(lines) == 2  # the airplane too: 1,123 of 7,017
    assert lines[0].startswith("edgelbp: warning: bone: only 283 of its 1,872 vertices (15%)")


def test_demo_meshes_carry_a_pattern(tmp_path):
    from edgelbp.cli import run_demo
    from edgelbp.io import CodesWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", CodesWarning)
        report = run_demo(tmp_path / "demo", progress=lambda x, **k: x)[-1].read_text()
    assert "| bone | all white: relief pattern (shape index) |" in report


# --- 8. one default radius: 4% of the bounding-box diagonal, everywhere, and said so --------


def test_one_default_radius_everywhere(tmp_path):
    from edgelbp.cli import build_parser, run_demo
    from edgelbp.io import compute_codes, load_mesh
    from edgelbp.radius import DEFAULT_RADIUS

    assert str(DEFAULT_RADIUS) == "4%"
    expected = compute_codes(load_mesh(BONE), radius="4%", signal="shape_index")

    ply = tmp_path / "bone.ply"
    assert main(["codes", str(BONE), "-o", str(ply), "--signal", "shape_index"]) == 0
    comments = " ".join(plyfile.PlyData.read(str(ply)).comments)
    assert f"radius {expected.radius!r} (4%)" in comments

    npz = tmp_path / "d.npz"
    assert main(["describe", str(BONE), "-o", str(npz), "--signal", "shape_index"]) == 0
    assert json.loads(npz.with_suffix(".json").read_text())["parameters"]["radius"] == "4%"

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(BONE))
    out = ms.compute_scalar_by_edgelbp_per_vertex(signal="shape_index")
    assert out["radius_given"] == "4%" and out["radius"] == pytest.approx(expected.radius)
    distances = ms.get_edgelbp_distance_matrix(signal="shape_index")
    assert distances["radius"] == [pytest.approx(expected.radius)]

    args = build_parser(["view", str(BONE)]).parse_args(["view", str(BONE)])
    from edgelbp.viz.cli import _radius

    assert _radius(args, load_mesh(BONE)) == pytest.approx(expected.radius)

    report = run_demo(tmp_path / "demo", progress=lambda x, **k: x)[-1].read_text()
    assert f"| {expected.radius:.4g} (4%) |" in report
    assert "| 0.2 (0.2) |" in report  # the generated patterns: 0.4 of their period, 0.5


def test_distance_of_two_meshes_needs_no_radius(tmp_path, capsys):
    assert main(["distance", str(BONE), str(COW), "--signal", "shape_index"]) == 0
    assert float(capsys.readouterr().out) > 0


# --- 6. outputs that describe themselves ---------------------------------------------------


@pytest.fixture()
def described(tmp_path) -> Path:
    out = tmp_path / "all.npz"
    files = [str(BONE), str(COW), str(AIRPLANE)]
    assert main(["describe", *files, "-o", str(out), "--signal", "shape_index"]) == 0
    return out


def test_collection_npz_is_complete_without_its_json(described, capsys):
    from edgelbp.archive import load_descriptor_collection
    from edgelbp.io import package_version

    with_json = load_descriptor_collection(described)
    described.with_suffix(".json").unlink()
    alone = load_descriptor_collection(described)
    assert alone.parameters == with_json.parameters and alone.parameters["radius"] == "4%"
    assert alone.edgelbp_version == package_version() and alone.hashes == with_json.hashes
    np.testing.assert_array_equal(alone.matrices, with_json.matrices)
    capsys.readouterr()
    assert main(["retrieve", str(described), "--query", "bone", "-k", "2"]) == 0
    assert "cow" in capsys.readouterr().out


def test_old_archives_with_only_the_json_still_read(described):
    from edgelbp.archive import load_descriptor_collection

    expected = load_descriptor_collection(described)
    with np.load(described) as archive:  # as edgelbp wrote it before: the arrays only
        np.savez(described, **{k: archive[k] for k in archive.files})
    old = load_descriptor_collection(described)
    assert old.names == expected.names and old.parameters == expected.parameters


def test_csv_and_metrics_name_their_parameters(described, tmp_path):
    from edgelbp.archive import read_descriptor_csv
    from edgelbp.io import package_version

    first = described.with_suffix(".csv").read_text().splitlines()[0]
    assert first == (
        f"# edgelbp {package_version()}; rings 5; samples 15; signal shape_index; radius 4%; "
        "hole_tolerance 0.5; mapping sum"
    )
    assert read_descriptor_csv(described.with_suffix(".csv"))[0] == [
        "bone",
        "cow",
        "colored_airplane",
    ]
    labels = tmp_path / "labels.csv"
    labels.write_text("bone,a\ncow,a\ncolored_airplane,b\n")
    report = tmp_path / "report"
    assert main(["evaluate", str(described), "--labels", str(labels), "-o", str(report)]) == 0
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics["edgelbp_version"] == package_version()
    assert metrics["parameters"]["radius"] == "4%" and metrics["parameters"]["rings"] == 5
    assert metrics["input"]["descriptors"] == str(described) and metrics["metric"]
    assert len(metrics["input"]["labels_sha256"]) == 64


def test_demo_plys_carry_the_provenance_comment(tmp_path):
    from edgelbp.cli import run_demo

    written = run_demo(tmp_path / "demo", progress=lambda x, **k: x)
    comments = plyfile.PlyData.read(str(written[0])).comments
    assert any(
        c.startswith("source bunny10k_textured.obj radius ") and "(4%)" in c for c in comments
    )


def test_one_mesh_npz_from_describe_works_in_distance_and_retrieve(described, tmp_path, capsys):
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    assert main(["describe", str(BONE), "-o", str(one), "--signal", "shape_index"]) == 0
    assert main(["describe", str(COW), "-o", str(two), "--signal", "shape_index"]) == 0
    capsys.readouterr()
    assert main(["distance", str(one), str(two)]) == 0
    by_file = float(capsys.readouterr().out)
    assert main(["distance", str(BONE), str(COW), "--signal", "shape_index"]) == 0
    assert by_file == float(capsys.readouterr().out) > 0
    assert main(["retrieve", str(described), "--query", str(one), "-k", "1"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[2].split()[1] == "bone"  # itself, at distance 0
    assert main(["distance", str(described), str(one)]) == 2
    assert "collection of 3 descriptors" in capsys.readouterr().err


# --- 7. Unix conventions ---------------------------------------------------------------------


def test_evaluate_refuses_to_overwrite_without_force(described, tmp_path, capsys):
    labels = tmp_path / "labels.csv"
    labels.write_text("bone,a\ncow,a\ncolored_airplane,b\n")
    args = ["evaluate", str(described), "--labels", str(labels), "-o", str(tmp_path / "r")]
    assert main(args) == 0
    before = (tmp_path / "r" / "metrics.md").read_bytes()
    capsys.readouterr()
    assert main([*args, "--metric", "euclidean"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert (tmp_path / "r" / "metrics.md").read_bytes() == before
    assert main([*args, "--metric", "euclidean", "--force"]) == 0


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_describe_strict_stops_at_the_first_unreadable_file(folder, jobs):
    files = ["meshes/a.ply", "meshes/b_broken.ply", "meshes/c.ply"]
    proc = edgelbp("describe", *files, "-o", "all.npz", "--strict", "-j", jobs, cwd=folder)
    assert proc.returncode == 2
    assert "b_broken.ply" in proc.stderr and "--strict: nothing was written" in proc.stderr
    assert not (folder / "all.npz").exists()


@pytest.mark.parametrize("form", ["json", "csv"])
def test_retrieve_formats(described, form, capsys):
    import csv
    import io

    assert main(["retrieve", str(described), "--query", "bone", "-k", "2", "--format", form]) == 0
    text = capsys.readouterr().out
    if form == "json":
        rows = json.loads(text)["results"]
    else:
        rows = list(csv.DictReader(io.StringIO(text)))
    assert [int(r["rank"]) for r in rows] == [1, 2]
    assert {r["name"] for r in rows} == {"cow", "colored_airplane"}
    assert float(rows[0]["distance"]) <= float(rows[1]["distance"])


def test_python_dash_m_edgelbp(tmp_path):
    import subprocess
    import sys

    from edgelbp.io import package_version

    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            [str(Path(__file__).parent.parent), os.environ.get("PYTHONPATH", "")]
        ),
    }
    proc = subprocess.run(
        [sys.executable, "-m", "edgelbp", "--version"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == f"edgelbp {package_version()}"


def test_messages_speak_cli_to_the_cli_and_python_to_python(tmp_path, capsys):
    from edgelbp.errors import ParameterError, SignalError
    from edgelbp.io import check_output_path, compute_codes, load_mesh

    out = tmp_path / "cow.ply"
    out.write_bytes(b"")
    assert main(["codes", str(COW), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pass --force" in err and "force=True" not in err
    out.unlink()
    assert main(["codes", str(COW), "-o", str(out)]) == 2  # cow has neither colour nor quality
    err = capsys.readouterr().err
    assert "--signal shape_index" in err and "quality" not in err.split("needs")[1]
    assert "signal='" not in err

    with pytest.raises(SignalError) as info:
        compute_codes(load_mesh(COW), radius="4%")
    assert "signal='shape_index'" in str(info.value) and "--signal" not in str(info.value)
    out.write_bytes(b"")
    with pytest.raises(ParameterError, match="force=True") as info:
        check_output_path(out)
    assert "--force" not in str(info.value)


def test_percentage_value_is_shown_by_its_value():
    from edgelbp.plugin import FilterError

    ms = _bone_meshset()
    with pytest.raises(FilterError) as info:
        ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(0))
    assert "PercentageValue(0)" in str(info.value) and "object at" not in str(info.value)


# --- 9. the method's decisions live in the repository ---------------------------------------

REPO = Path(__file__).resolve().parent.parent


def test_method_page_exists_and_is_what_the_docs_cite():
    method = REPO / "docs" / "method.md"
    text = method.read_text(encoding="utf-8")
    for heading in (
        "## Rings (§",
        "## Admissibility (§",
        "## Orientation, start point and sampling (§",
        "## Codes (§",
        "## Descriptor and distances (§",
        "## Retrieval evaluation (§",
        "## The default radius",
        "## Fidelity to the release",
    ):
        assert heading in text, heading
    assert text.count("**The release**") >= 3  # what the MATLAB release does differently
    for path in ("README.md", "edgelbp/rings.py", "edgelbp/distances.py", "edgelbp/retrieval.py"):
        source = (REPO / path).read_text(encoding="utf-8")
        assert "SPEC.md" not in source and "docs/method.md" in source, path

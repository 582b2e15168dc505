"""The ``edgelbp`` command end to end, through subprocess, on real files."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest

from edgelbp.archive import load_descriptor_collection
from edgelbp.cli import COMMANDS, EXTERNAL_COMMANDS, main
from edgelbp.distances import distance, distance_matrix
from edgelbp.io import compute_codes, load_mesh
from edgelbp.synthetic import icosphere, torus

REPO = Path(__file__).resolve().parent.parent
SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
BUNNY = SAMPLES / "bunny10k_textured.obj"


def edgelbp(*args: object, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-m", "edgelbp.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> Path:
    vertex = np.empty(
        len(vertices),
        dtype=[
            ("x", "f8"),
            ("y", "f8"),
            ("z", "f8"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
        ],
    )
    vertex["x"], vertex["y"], vertex["z"] = vertices.T
    rgb = np.rint(colors[:, :3] * 255).astype(np.uint8)
    vertex["red"], vertex["green"], vertex["blue"] = rgb.T
    face = np.empty(len(faces), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = faces
    plyfile.PlyData(
        [plyfile.PlyElement.describe(vertex, "vertex"), plyfile.PlyElement.describe(face, "face")]
    ).write(str(path))
    return path


def striped(vertices: np.ndarray, frequency: float) -> np.ndarray:
    grey = 0.15 + 0.7 * (np.sin(frequency * vertices[:, 0]) > 0)
    return np.column_stack([grey, grey, grey])


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> list[Path]:
    """Three small coloured meshes: stripes on a sphere and a torus, checks on a sphere."""
    folder = tmp_path_factory.mktemp("meshes")
    sv, sf = icosphere(3, 1.0)
    tv, tf = torus(1.0, 0.4, 48, 20)
    checks = np.sin(9 * sv[:, 0]) * np.sin(9 * sv[:, 1]) * np.sin(9 * sv[:, 2]) > 0
    grey = 0.15 + 0.7 * checks
    return [
        write_ply(folder / "sphere_stripes.ply", sv, sf, striped(sv, 9)),
        write_ply(folder / "torus_stripes.ply", tv, tf, striped(tv, 9)),
        write_ply(folder / "sphere_checks.ply", sv, sf, np.column_stack([grey, grey, grey])),
    ]


# --- codes ---------------------------------------------------------------------------------


def test_codes_writes_the_ply_the_library_computes(tmp_path):
    out = tmp_path / "bunny_codes.ply"
    proc = edgelbp("codes", BUNNY, "-o", out, "--radius", "3%", "--rings", "4", "--ring", "3")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}:") and "quality = ring 3" in proc.stdout
    expected = compute_codes(load_mesh(BUNNY), radius="3%", rings=4).result
    vertex = plyfile.PlyData.read(str(out))["vertex"]
    for k in range(4):
        np.testing.assert_array_equal(vertex[f"edgelbp_ring{k + 1}"], expected.values[:, k])
    np.testing.assert_array_equal(vertex["edgelbp_admissible"], expected.admissible)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(out))
    np.testing.assert_array_equal(ms.current_mesh().vertex_scalar_array(), expected.values[:, 2])

    first = out.read_bytes()
    again = edgelbp(
        "codes", BUNNY, "-o", out, "--radius", "3%", "--rings", "4", "--ring", "3", "--force"
    )
    assert again.returncode == 0 and out.read_bytes() == first  # reproducible, byte for byte


def test_codes_absolute_and_percentage_radius_agree(tmp_path):
    diagonal = np.linalg.norm(np.ptp(load_mesh(SAMPLES / "bone.ply").vertices, axis=0))
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    args = ("--signal", "shape_index", "--color-by", "codes")
    assert edgelbp("codes", SAMPLES / "bone.ply", "-o", a, "--radius", "4%", *args).returncode == 0
    absolute = repr(float(0.04 * diagonal))
    assert edgelbp("codes", SAMPLES / "bone.ply", "-o", b, "-r", absolute, *args).returncode == 0
    qa = plyfile.PlyData.read(str(a))["vertex"]["quality"]
    qb = plyfile.PlyData.read(str(b))["vertex"]["quality"]
    np.testing.assert_array_equal(qa, qb)
    assert len(np.unique(qa)) > 5


# --- describe, retrieve, distance ----------------------------------------------------------


@pytest.fixture(scope="module")
def collection(meshes, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("collection")
    garbage = folder / "garbage.ply"
    garbage.write_bytes(np.random.default_rng(0).bytes(3000))
    out = folder / "d.npz"
    proc = edgelbp(
        "describe", meshes[0], garbage, meshes[1], meshes[2], "-o", out, "-r", "10%", "-j", "2"
    )
    assert proc.returncode == 0, proc.stderr
    warnings = proc.stderr.strip().splitlines()
    assert len(warnings) == 1 and warnings[0].startswith("edgelbp: warning: skipped ")
    assert "garbage.ply" in warnings[0]
    assert "3 descriptors, 1 skipped" in proc.stdout
    return out


def test_describe_keeps_input_order_and_skips_failures(collection, meshes):
    loaded = load_descriptor_collection(collection)
    assert loaded.names == ["sphere_stripes", "torus_stripes", "sphere_checks"]
    assert loaded.files == tuple(str(m) for m in meshes)
    assert loaded.parameters["radius"] == "10%"
    assert [f["file"] for f in loaded.failed] == [str(collection.parent / "garbage.ply")]
    for descriptor, mesh in zip(loaded.descriptors, meshes, strict=True):
        assert descriptor == compute_codes(load_mesh(mesh), radius="10%").descriptor
    meta = json.loads(collection.with_suffix(".json").read_text())
    assert {"parameters", "items", "failed", "edgelbp_version"} <= set(meta)
    first, header = collection.with_suffix(".csv").read_text().splitlines()[:2]
    assert first.startswith("# edgelbp ") and "radius 10%" in first
    assert header.startswith("name,file,n_vertices")


def test_describe_one_process_gives_the_same_files(collection, meshes, tmp_path):
    garbage = collection.parent / "garbage.ply"
    out = tmp_path / "d.npz"
    proc = edgelbp("describe", meshes[0], garbage, meshes[1], meshes[2], "-o", out, "-r", "10%")
    assert proc.returncode == 0, proc.stderr
    for suffix in (".npz", ".json", ".csv"):
        assert out.with_suffix(suffix).read_bytes() == collection.with_suffix(suffix).read_bytes()


def test_retrieve_prints_a_ranked_table(collection):
    proc = edgelbp("retrieve", collection, "--query", "sphere_stripes", "-k", "2")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("query: sphere_stripes")
    assert lines[1].split() == ["rank", "name", "distance", "file"]
    rows = [line.split() for line in lines[2:]]
    assert [r[0] for r in rows] == ["1", "2"]
    loaded = load_descriptor_collection(collection)
    d = distance_matrix(loaded.descriptors)[0]
    assert [r[1] for r in rows] == ["torus_stripes", "sphere_checks"]  # the pattern wins
    assert [float(r[2]) for r in rows] == pytest.approx([d[1], d[2]], abs=1e-6)
    assert d[1] < d[2]


def test_retrieve_with_a_mesh_that_is_not_in_the_collection(collection, tmp_path):
    v, f = icosphere(3, 1.2)
    query = write_ply(tmp_path / "new_stripes.ply", v, f, striped(v, 9))
    proc = edgelbp("retrieve", collection, "-q", query, "-k", "10", "--metric", "emd")
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.strip().splitlines()[2:]]
    assert len(rows) == 3  # every model; fewer than k
    assert rows[0][1].endswith("stripes")


def test_distance_between_meshes_and_descriptor_files(meshes, tmp_path):
    proc = edgelbp("distance", meshes[0], meshes[2], "--radius", "10%")
    assert proc.returncode == 0, proc.stderr
    a = compute_codes(load_mesh(meshes[0]), radius="10%").descriptor
    b = compute_codes(load_mesh(meshes[2]), radius="10%").descriptor
    assert float(proc.stdout) == pytest.approx(distance(a, b), abs=1e-6)
    a.save(tmp_path / "a.npz")
    b.save(tmp_path / "b.npz")
    proc = edgelbp("distance", tmp_path / "a.npz", tmp_path / "b.npz", "--metric", "euclidean")
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == pytest.approx(distance(a, b, "euclidean"), abs=1e-6)
    same = edgelbp("distance", tmp_path / "a.npz", meshes[0], "--radius", "10%")
    assert float(same.stdout) == 0.0


# --- demo ----------------------------------------------------------------------------------


def test_demo_writes_plys_and_a_report(tmp_path):
    proc = edgelbp("demo", "-o", tmp_path / "demo")
    assert proc.returncode == 0, proc.stderr
    listed = [Path(line.strip()) for line in proc.stdout.splitlines() if line.startswith("  ")]
    assert listed and all(p.is_file() for p in listed)
    assert listed[-1].name == "report.md"
    plys = [p for p in listed if p.suffix == ".ply"]
    assert {p.name for p in plys} >= {"bunny10k_textured_codes.ply", "cow_codes.ply"}
    report = listed[-1].read_text()
    assert "- sphere_stripes -> torus_stripes" in report
    assert "- sphere_checker -> torus_checker" in report
    cloud = plyfile.PlyData.read(str(tmp_path / "demo" / "cow_codes.ply"))["vertex"]
    assert len(np.unique(cloud["quality"])) > 10
    again = edgelbp("demo", "-o", tmp_path / "demo")
    assert again.returncode == 2 and "exists already" in again.stderr


# --- the parser ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_help_with_an_example(name, capsys):
    assert main([name, "--help"]) == 0
    text = capsys.readouterr().out
    assert f"usage: edgelbp {name}" in text
    assert "example:\n  edgelbp " + name in text


def test_top_level_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in [*COMMANDS, *EXTERNAL_COMMANDS]:
        assert f"    {name} " in text


def test_external_commands_have_their_place(capsys):
    assert set(EXTERNAL_COMMANDS) == {"evaluate", "view"}
    # until their modules provide cli_command(), they fail cleanly
    for name, (module_name, _) in EXTERNAL_COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            module = None
        if hasattr(module, "cli_command"):
            continue
        assert main([name]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"edgelbp: error: the '{name}' command")


def test_argparse_errors_return_two(capsys):
    assert main(["codes"]) == 2
    assert "required" in capsys.readouterr().err
    assert main(["nonsense"]) == 2


def test_entry_point_is_declared():
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["scripts"]["edgelbp"] == "edgelbp.cli:main"


def test_in_process_main_writes_the_same_file(tmp_path, capsys):
    v, f = icosphere(2, 1.0)
    source = write_ply(tmp_path / "s.ply", v, f, striped(v, 5))
    assert main(["codes", str(source), "-o", str(tmp_path / "o.ply"), "-r", "20%"]) == 0
    assert "wrote" in capsys.readouterr().out
    codes = compute_codes(load_mesh(source), radius="20%")
    got = plyfile.PlyData.read(str(tmp_path / "o.ply"))["vertex"]["quality"]
    np.testing.assert_array_equal(got, codes.result.values[:, -1])

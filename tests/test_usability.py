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

"""Descriptor archives and appending to them (issue 14, item 2), on real files.

Appending: new models are added without recomputing the others, models described with other
parameters are refused (the message names the parameter), files already in the archive (same
SHA-256) are skipped, and a process killed while it rewrites the archive leaves the old one.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_cli import SAMPLES, edgelbp

from edgelbp.archive import (
    DescriptorCollection,
    append_descriptor_collection,
    load_descriptor_collection,
    read_descriptor_csv,
    save_descriptor_collection,
)
from edgelbp.descriptor import Descriptor
from edgelbp.errors import ParameterError

REPO = Path(__file__).resolve().parent.parent
MESHES = ["bone.ply", "colored_airplane.ply", "cow.obj", "airplane.obj"]
ARGS = ["-r", "10%", "--rings", "3", "--samples", "8", "--signal", "shape_index"]


@pytest.fixture()
def folder(tmp_path, monkeypatch) -> Path:
    """``old/`` with two sample meshes, ``new/`` with two others; cwd = tmp_path."""
    for sub, names in (("old", MESHES[:2]), ("new", MESHES[2:])):
        (tmp_path / sub).mkdir()
        for name in names:
            shutil.copy(SAMPLES / name, tmp_path / sub / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _describe(*args, cwd) -> subprocess.CompletedProcess:
    proc = edgelbp("describe", *args, *ARGS, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_append_adds_without_recomputing_the_others(folder):
    old = ["old/bone.ply", "old/colored_airplane.ply"]
    new = ["new/cow.obj", "new/airplane.obj"]
    _describe(*old, "-o", "a.npz", cwd=folder)
    before = load_descriptor_collection(folder / "a.npz")
    shutil.rmtree(folder / "old")  # appending must not need (or read) the old meshes again
    proc = _describe(*new, "--append", "a.npz", cwd=folder)
    assert "appended 2 descriptors to a.npz: 4 in all" in proc.stdout
    after = load_descriptor_collection(folder / "a.npz")
    assert after.files == (*old, *new)
    assert after.descriptors[:2] == before.descriptors  # copied bit for bit
    # The same as describing the four at once, in that order (sidecars included).
    (folder / "one").mkdir()
    (folder / "old").mkdir()
    for name in MESHES[:2]:
        shutil.copy(SAMPLES / name, folder / "old" / name)
    _describe(*old, *new, "-o", "one/a.npz", cwd=folder)
    at_once = load_descriptor_collection(folder / "one" / "a.npz")
    assert after.descriptors == at_once.descriptors and after.hashes == at_once.hashes
    assert after.parameters == at_once.parameters
    assert read_descriptor_csv(folder / "a.csv")[1].tobytes() == at_once.matrices.tobytes()


def test_append_skips_duplicates_by_hash(folder):
    _describe("old/bone.ply", "-o", "a.npz", cwd=folder)
    shutil.copy(folder / "old" / "bone.ply", folder / "new" / "bone_copy.ply")
    proc = _describe("new/bone_copy.ply", "new/cow.obj", "--append", "a.npz", cwd=folder)
    assert "skipped new/bone_copy.ply: already in the archive (same SHA-256)" in proc.stderr
    collection = load_descriptor_collection(folder / "a.npz")
    assert collection.files == ("old/bone.ply", "new/cow.obj")
    assert len(set(collection.hashes)) == 2
    # Nothing new at all: the archive is not rewritten.
    blob = (folder / "a.npz").read_bytes()
    proc = _describe("new/bone_copy.ply", "new/cow.obj", "--append", "a.npz", cwd=folder)
    assert "nothing to add" in proc.stdout and (folder / "a.npz").read_bytes() == blob


def test_describe_describes_each_content_once(folder):
    # A file listed twice (a glob and a name) or a copy of one: one model, not two models of
    # one mesh that are each other's nearest neighbour.
    shutil.copy(folder / "old" / "bone.ply", folder / "new" / "bone_copy.ply")
    listed = ["old/bone.ply", "new/cow.obj", "old/bone.ply", "new/bone_copy.ply"]
    proc = _describe(*listed, "-o", "a.npz", cwd=folder)
    assert "skipped old/bone.ply: already in old/bone.ply (same SHA-256)" in proc.stderr
    assert "skipped new/bone_copy.ply: already in old/bone.ply (same SHA-256)" in proc.stderr
    assert "2 descriptors" in proc.stdout
    collection = load_descriptor_collection(folder / "a.npz")
    assert collection.files == ("old/bone.ply", "new/cow.obj")


@pytest.mark.parametrize(
    ("option", "value", "named"),
    [("--rings", "4", "rings 3 in the archive, 4 here"), ("-r", "5%", "radius 10% in the archive")],
)
def test_append_refuses_other_parameters(folder, option, value, named):
    _describe("old/bone.ply", "-o", "a.npz", cwd=folder)
    blob = (folder / "a.npz").read_bytes()
    args = [*ARGS]
    args[args.index(option) + 1] = value
    proc = edgelbp("describe", "new/cow.obj", "--append", "a.npz", *args, cwd=folder)
    assert proc.returncode == 2
    assert named in proc.stderr and "cannot append to a.npz" in proc.stderr
    assert (folder / "a.npz").read_bytes() == blob


def test_append_with_several_radii(folder):
    # Absolute radii differ per mesh (each is a share of its diagonal): they are per model, and
    # the radius list as given ('5%,10%') is what must match.
    args = [*ARGS]
    args[args.index("-r") + 1] = "5%,10%"
    for paths, out in (
        (["old/bone.ply"], ["-o", "a.npz"]),
        (["new/cow.obj"], ["--append", "a.npz"]),
    ):
        proc = edgelbp("describe", *paths, *out, *args, cwd=folder)
        assert proc.returncode == 0, proc.stderr
    collection = load_descriptor_collection(folder / "a.npz")
    assert collection.parameters["radius"] == "5%,10%"
    assert collection.matrices.shape == (2, 6, 9)  # 2 radii x 3 rings, 8 samples
    blob = (folder / "a.npz").read_bytes()
    proc = edgelbp("describe", "new/airplane.obj", "--append", "a.npz", *ARGS, cwd=folder)
    assert proc.returncode == 2 and "radius 5%,10% in the archive, 10% here" in proc.stderr
    assert (folder / "a.npz").read_bytes() == blob


def _descriptors(n: int, seed: int = 0, **fields) -> list[Descriptor]:
    rng = np.random.default_rng(seed)
    matrices = rng.dirichlet(np.ones(16), size=(n, 5))
    base = {"n_admissible": 900, "n_vertices": 1000, "radius": 0.1, "rings": 5, "samples": 15,
            "signal": "lightness", "hole_tolerance": 0.5}  # fmt: skip
    return [Descriptor(m, **(base | fields), name=f"m{seed}_{i}") for i, m in enumerate(matrices)]


def _collection(descriptors: list[Descriptor], tag: str) -> DescriptorCollection:
    return DescriptorCollection(
        descriptors=tuple(descriptors),
        files=tuple(f"{tag}{i}.ply" for i in range(len(descriptors))),
        hashes=tuple(f"{tag}{i:060d}" for i in range(len(descriptors))),
        parameters={"radius": "0.1"},
    )


def test_append_refuses_any_other_descriptor_parameter(tmp_path):
    # Not only the command line's: any Descriptor parameter shared by an archive's models.
    path, *_ = save_descriptor_collection(
        tmp_path / "a.npz", _descriptors(3), files=["a.ply", "b.ply", "c.ply"],
        hashes=["1", "2", "3"], parameters={"radius": "0.1"},
    )  # fmt: skip
    other = _collection(_descriptors(2, seed=1, hole_tolerance=0.25), "new")
    with pytest.raises(ParameterError, match=r"hole_tolerance 0\.5 in the archive, 0\.25 here"):
        append_descriptor_collection(path, other)
    same = _collection(_descriptors(2, seed=1), "new")
    result = append_descriptor_collection(path, same)
    assert len(load_descriptor_collection(path)) == 5 and result.added == ("new0.ply", "new1.ply")


def test_matrices_of_any_shape_round_trip(tmp_path):
    # Nothing in the archive assumes (rings, samples + 1) matrices in two dimensions.
    descriptors = _descriptors(4)
    path, _, table = save_descriptor_collection(tmp_path / "a.npz", descriptors)
    with np.load(path) as data:
        assert data["edgelbp"].shape == (4, 5, 16)
    names, matrices = read_descriptor_csv(table)
    assert matrices.tobytes() == np.stack([d.matrix for d in descriptors]).tobytes()


_APPEND = """
import sys
from edgelbp.archive import append_descriptor_collection, load_descriptor_collection
append_descriptor_collection(sys.argv[1], load_descriptor_collection(sys.argv[2]))
"""


def test_a_process_killed_mid_append_leaves_the_old_archive(tmp_path):
    big, *_ = save_descriptor_collection(
        tmp_path / "big.npz", _descriptors(10_000), hashes=[f"{i}" for i in range(10_000)]
    )
    (tmp_path / "add").mkdir()
    small, *_ = save_descriptor_collection(
        tmp_path / "add" / "small.npz", _descriptors(3, seed=1), hashes=["x", "y", "z"]
    )
    before = {p.name: p.read_bytes() for p in tmp_path.glob("big.*")}
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.Popen([sys.executable, "-c", _APPEND, str(big), str(small)], env=env)
    caught = None
    try:
        # Stop the process as soon as a temporary file of the rewrite exists; if it is still
        # there once stopped, the rename has not happened: kill it there. Otherwise go on to
        # the next file (.csv, .json, then the .npz itself).
        while caught is None and proc.poll() is None:
            temporary = [p for p in tmp_path.iterdir() if p.name.startswith(".big.")]
            if temporary:
                os.kill(proc.pid, signal.SIGSTOP)
                if any(p.exists() for p in temporary):
                    caught = [p.name for p in temporary if p.exists()]
                    os.kill(proc.pid, signal.SIGKILL)
                else:
                    os.kill(proc.pid, signal.SIGCONT)
            time.sleep(0.0005)
    finally:
        proc.kill()
        proc.wait()
    assert caught, "the append finished before a temporary file was seen"
    assert proc.returncode == -signal.SIGKILL
    assert (tmp_path / "big.npz").read_bytes() == before["big.npz"]  # byte for byte
    assert len(load_descriptor_collection(tmp_path / "big.npz")) == 10_000
    assert any(p.name.startswith(".big.") for p in tmp_path.iterdir())  # died mid-write

"""Bad input to the ``edgelbp`` command: one line, a non-zero exit, nothing written, input intact.

Every case runs the real command in a subprocess on a real file.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest

from edgelbp.synthetic import icosphere

REPO = Path(__file__).resolve().parent.parent
SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"


def edgelbp(*args: object) -> subprocess.CompletedProcess:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-m", "edgelbp.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray, colored: bool = True) -> Path:
    fields = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    if colored:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertex = np.empty(len(vertices), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = vertices.T
    if colored:
        grey = np.where(np.sin(8 * vertices[:, 0]) > 0, 220, 30).astype(np.uint8)
        vertex["red"] = vertex["green"] = vertex["blue"] = grey
    face = np.empty(len(faces), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = faces
    elements = [plyfile.PlyElement.describe(vertex, "vertex")]
    if len(faces):
        elements.append(plyfile.PlyElement.describe(face, "face"))
    plyfile.PlyData(elements, text=True).write(str(path))
    return path


# --- the inputs ----------------------------------------------------------------------------


def _copy(name: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        target = folder / name
        target.write_bytes((SAMPLES / name).read_bytes())
        return target

    return make


def _truncated(folder: Path) -> Path:
    data = (SAMPLES / "bone.ply").read_bytes()
    (folder / "truncated.ply").write_bytes(data[: len(data) // 2])
    return folder / "truncated.ply"


def _garbage(ext: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        path = folder / f"garbage.{ext}"
        path.write_bytes(np.random.default_rng(7).bytes(5000))
        return path

    return make


def _text(name: str, text: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        (folder / name).write_text(text)
        return folder / name

    return make


_HEADER = (
    "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
    "property float z\nelement face {m}\nproperty list uchar int vertex_indices\nend_header\n"
)

CASES = {
    # name: (make the input, extra arguments, what the message says)
    "missing file": (lambda folder: folder / "missing.ply", (), "does not exist"),
    "truncated PLY": (_truncated, (), "Unexpected EOF"),
    "garbage PLY": (_garbage("ply"), (), "cannot read"),
    "garbage OBJ": (_garbage("obj"), (), "cannot read"),
    "garbage STL": (_garbage("stl"), (), "cannot read"),
    "unsupported extension": (_text("mesh.xyz123", "v 0 0 0\n"), (), "unsupported mesh format"),
    "no extension": (_text("mesh", "v 0 0 0\n"), (), "has no extension"),
    "empty mesh": (_text("empty.ply", _HEADER.format(n=0, m=0)), (), "empty mesh"),
    "point cloud": (_copy("chameleon.pts"), (), "point cloud"),
    "mesh without colours": (_copy("cow.obj"), (), "needs per-vertex colours"),
    "NaN coordinates": (
        _text("nan.ply", _HEADER.format(n=3, m=1) + "0 0 0\nnan 0 0\n1 1 0\n3 0 1 2\n"),
        (),
        "NaN or infinite coordinates",
    ),
    "radius too large": (_copy("bone.ply"), ("--radius", "100%"), "no vertex of the"),
    "radius not a number": (_copy("bone.ply"), ("--radius", "big"), "cannot read the radius"),
    "negative radius": (_copy("bone.ply"), ("--radius=-0.1",), "positive and finite"),
    "percentage over 100": (_copy("bone.ply"), ("--radius", "150%"), "(0, 100]"),
    "ring out of range": (_copy("bone.ply"), ("--ring", "9"), "--ring must lie in 1..5"),
    "bad samples": (_copy("bone.ply"), ("--samples", "2"), "--samples must be at least 3"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_fails_cleanly(case, tmp_path):
    make, extra, message = CASES[case]
    inputs, outputs = tmp_path / "in", tmp_path / "out"
    inputs.mkdir()
    outputs.mkdir()
    source = make(inputs)
    before = digest(inputs)
    args = ["codes", source, "-o", outputs / "codes.ply", *extra]
    if not any(str(a).startswith("--radius") for a in extra):
        args += ["--radius", "3%"]
    proc = edgelbp(*args)
    assert proc.returncode == 2
    # On a cold Numba cache the first run also says, once, that it compiles the kernels.
    lines = [x for x in proc.stderr.splitlines() if "compiling the kernels once" not in x]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("edgelbp: error: ") and message in lines[0]
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert list(outputs.iterdir()) == []  # no partial output, no temporary file
    assert digest(inputs) == before


def test_output_in_a_missing_folder(tmp_path):
    source = _copy("bone.ply")(tmp_path)
    proc = edgelbp("codes", source, "-o", tmp_path / "no" / "such" / "o.ply", "-r", "3%")
    assert proc.returncode == 2
    assert (
        proc.stderr.startswith("edgelbp: error: the output folder") and "create it" in proc.stderr
    )
    assert len(proc.stderr.splitlines()) == 1
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("force", [False, True])
def test_output_equal_to_input_is_refused_even_with_force(tmp_path, force):
    source = _copy("bone.ply")(tmp_path)
    before = digest(tmp_path)
    proc = edgelbp("codes", source, "-o", source, "-r", "3%", *(["--force"] if force else []))
    assert proc.returncode == 2 and "is the input file" in proc.stderr
    assert len(proc.stderr.splitlines()) == 1
    assert digest(tmp_path) == before
    # the same file under another spelling
    other = tmp_path / ".." / tmp_path.name / "bone.ply"
    proc = edgelbp("codes", source, "-o", other, "-r", "3%", "--force")
    assert proc.returncode == 2 and digest(tmp_path) == before


def test_existing_output_needs_force(tmp_path):
    source = _copy("bone.ply")(tmp_path)
    out = tmp_path / "out.ply"
    out.write_text("keep me")
    proc = edgelbp("codes", source, "-o", out, "-r", "3%", "--signal", "shape_index")
    assert proc.returncode == 2 and "exists already" in proc.stderr and "--force" in proc.stderr
    assert out.read_text() == "keep me"
    proc = edgelbp("codes", source, "-o", out, "-r", "3%", "--signal", "shape_index", "--force")
    assert proc.returncode == 0, proc.stderr
    assert plyfile.PlyData.read(str(out))["vertex"].count == 1872


def test_describe_with_no_describable_mesh_writes_nothing(tmp_path):
    (tmp_path / "in").mkdir()
    bad = [_garbage("ply")(tmp_path / "in"), _copy("cow.obj")(tmp_path / "in")]
    out = tmp_path / "d.npz"
    proc = edgelbp("describe", *bad, "-o", out, "-r", "3%")
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert [line.split(":")[1].strip() for line in lines] == ["warning", "warning", "error"]
    assert "none of the 2 meshes" in lines[-1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def _two_spheres(folder: Path) -> Path:
    v, f = icosphere(3, 1.0)
    return write_ply(folder / "two.ply", np.vstack([v, v + 3.0]), np.vstack([f, f + len(v)]))


def _fin(folder: Path) -> Path:
    # one more triangle on an edge of a sphere: that edge has three faces
    v, f = icosphere(3, 1.0)
    a, b = f[0, 0], f[0, 1]
    tip = (v[a] + v[b]) * 1.5
    return write_ply(folder / "fin.ply", np.vstack([v, tip]), np.vstack([f, [[b, a, len(v)]]]))


@pytest.mark.parametrize(
    ("make", "problem"), [(_two_spheres, "2 connected components"), (_fin, "1 non-manifold edge:")]
)
def test_multi_component_and_non_manifold_meshes_are_processed_with_a_warning(
    tmp_path, make, problem
):
    source = make(tmp_path)
    out = tmp_path / "codes.ply"
    proc = edgelbp("codes", source, "-o", out, "-r", "0.3")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("edgelbp: warning: ") and problem in lines[0]
    vertex = plyfile.PlyData.read(str(out))["vertex"]
    n, n_adm = vertex.count, int(vertex["edgelbp_admissible"].sum())
    assert 0 < n_adm
    if n_adm < n:
        assert f"{n - n_adm:,} of its {n:,} vertices are not admissible" in lines[0]
        assert "non manifold" in lines[0]
    else:
        assert "all" in lines[0]

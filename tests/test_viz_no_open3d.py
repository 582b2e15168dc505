"""Without Open3D: the package, the plugin and every non-view command work; a view says what to
install. Each check runs in a fresh interpreter where ``import open3d`` fails
(``sys.modules['open3d'] = None``), as on a machine without Open3D or its system libraries.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

PRELUDE = """
import sys
sys.modules["open3d"] = None  # import open3d now raises ImportError
sys.path.insert(0, {root!r})
"""


def _run(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    script = PRELUDE.format(root=str(ROOT)) + textwrap.dedent(code)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=240,
    )


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory) -> Path:
    import plyfile

    from edgelbp.synthetic import grid_mesh

    v, f = grid_mesh(20, 20)
    grey = (np.sin(v[:, 0]) > 0) * 200 + 30
    vertex = np.empty(len(v), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("red", "u1"),
                                     ("green", "u1"), ("blue", "u1")])  # fmt: skip
    vertex["x"], vertex["y"], vertex["z"] = v.T
    vertex["red"] = vertex["green"] = vertex["blue"] = grey
    face = np.empty(len(f), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = f
    path = tmp_path_factory.mktemp("no_open3d") / "grid.ply"
    plyfile.PlyData(
        [plyfile.PlyElement.describe(vertex, "vertex"), plyfile.PlyElement.describe(face, "face")]
    ).write(str(path))
    return path


def test_imports_and_non_view_commands_work_without_open3d(tmp_path, mesh_file):
    out = tmp_path / "codes.ply"
    done = _run(
        f"""
        import json
        import edgelbp, edgelbp.cli, edgelbp.plugin, edgelbp.viz
        import edgelbp.viz.colors, edgelbp.viz.scene, edgelbp.viz.plots, edgelbp.viz.cli
        import pymeshlab
        from edgelbp.cli import main
        code = main(["codes", {str(mesh_file)!r}, "-o", {str(out)!r}, "--radius", "2.5",
                     "--color-by", "codes"])
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh({str(mesh_file)!r})
        info = ms.compute_scalar_by_edgelbp_per_vertex(radius=2.5)
        table = edgelbp.viz.code_table(15).tolist()
        print(json.dumps({{"code": code, "n_admissible": info["n_admissible"],
                          "table": len(table)}}))
        """,
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result == {"code": 0, "n_admissible": result["n_admissible"], "table": 16}
    assert result["n_admissible"] > 0
    assert out.is_file()


@pytest.mark.parametrize("picture", ["codes", "field"])
def test_view_says_exactly_what_to_install(tmp_path, mesh_file, picture):
    from edgelbp.viz import SYSTEM_PACKAGES

    png = tmp_path / "out.png"
    done = _run(
        f"""
        from edgelbp.cli import main
        sys.exit(main(["view", {str(mesh_file)!r}, "--picture", {picture!r},
                       "--png", {str(png)!r}]))
        """,
        tmp_path,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    line = lines[0]
    assert line.startswith("edgelbp: error: ")
    assert "pip install 'open3d>=0.18'" in line
    assert "apt-get install " + " ".join(SYSTEM_PACKAGES) in line
    assert not png.exists()


def test_python_api_raises_the_install_error(tmp_path):
    done = _run(
        """
        import numpy as np
        from edgelbp.synthetic import grid_mesh
        from edgelbp.rings import edge_lbp
        from edgelbp.viz import Open3DUnavailableError, render_codes
        v, f = grid_mesh(8, 8)
        result = edge_lbp(v, f, v[:, 0], 1.5)
        try:
            render_codes(v, f, result)
        except Open3DUnavailableError as exc:
            assert isinstance(exc, ImportError) and isinstance(exc, ValueError)
            print("raised:", exc)
        """,
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("raised: pictures need Open3D")
    assert "pip install" in done.stdout


def test_import_edgelbp_does_not_load_open3d(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import sys; sys.path.insert(0, {str(ROOT)!r}); import edgelbp, edgelbp.viz, "
            "edgelbp.viz.cli, edgelbp.viz.scene, edgelbp.viz.plots, edgelbp.cli; "
            "print('open3d' in sys.modules)",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"

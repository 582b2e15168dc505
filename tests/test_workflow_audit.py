"""What a MeshLab/PyMeshLab user does day to day: filter help, filter scripts, progress."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

import numpy as np
import pymeshlab
import pytest
from tqdm import tqdm

import edgelbp.plugin as plugin
from edgelbp.io import compute_codes, load_mesh
from edgelbp.rings import edge_lbp
from edgelbp.synthetic import icosphere

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
AIRPLANE = SAMPLES / "colored_airplane.ply"  # 7,017 vertices with colours


def test_pymeshlab_print_filter_parameter_list_knows_the_edgelbp_filters(capfd):
    # PyMeshLab prints from C++, hence capfd.
    # MeshLab users ask PyMeshLab itself; it said "filter not found" for the plugin's filters.
    pymeshlab.print_filter_parameter_list("compute_scalar_by_edgelbp_per_vertex")
    text = capfd.readouterr().out
    assert "compute_scalar_by_edgelbp_per_vertex filter - list of parameter names" in text
    for name in ("radius", "rings", "samples", "signal", "holetolerance"):
        assert f"\t{name} :" in text
    pymeshlab.print_filter_parameter_list("compute_color_from_scalar_per_vertex")
    assert "\tcolormap :" in capfd.readouterr().out  # MeshLab's own filters still print
    plugin.register()  # registering again does not wrap the wrapper
    pymeshlab.print_filter_parameter_list("compute_color_from_scalar_per_vertex")
    assert capfd.readouterr().out.count("list of parameter names") == 1
    with pytest.raises(pymeshlab.PyMeshLabException, match="not found"):
        pymeshlab.print_filter_parameter_list("no_such_filter")


def test_save_filter_script_given_a_meshset_says_what_it_takes(tmp_path):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(AIRPLANE))
    out = tmp_path / "pipeline.mlx"
    with pytest.raises(plugin.ScriptError, match="takes the steps to write, not a MeshSet"):
        plugin.save_filter_script(ms, out)
    assert not out.exists()


def test_edge_lbp_reports_progress_without_changing_the_codes():
    V, F = icosphere(3)
    h = V[:, 0] * V[:, 1]
    done = []
    with_bar = edge_lbp(V, F, h, 0.3, update=done.append)
    assert sum(done) == len(V) and all(n > 0 for n in done)
    plain = edge_lbp(V, F, h, 0.3)
    assert np.array_equal(with_bar.values, plain.values)
    assert np.array_equal(with_bar.reason, plain.reason)


def test_compute_codes_shows_a_bar_over_the_vertices():
    # `edgelbp codes` on a 655K-vertex sphere ran 6 minutes with its 3-step bar at 1/3.
    mesh = load_mesh(AIRPLANE)
    buffer, bars = io.StringIO(), []

    def bar(**kwargs):
        bars.append(tqdm(file=buffer, mininterval=0, disable=False, **kwargs))
        return bars[-1]

    codes = compute_codes(mesh, radius="3%", signal="lab", progress=bar)
    runs = 3  # L*, a*, b*
    assert [(b.n, b.total) for b in bars] == [(runs * mesh.n_vertices,) * 2]
    assert f"| 256/{runs * mesh.n_vertices}" in buffer.getvalue()  # shown block by block
    plain = compute_codes(mesh, radius="3%", signal="lab")
    assert np.array_equal(codes.result.values, plain.result.values)


def _run_on_terminal(args: list[str], cwd: Path) -> str:
    """Run ``python -m edgelbp ARGS`` with stderr on a 100-column pseudo-terminal."""
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 100, 0, 0))
    process = subprocess.Popen(
        [sys.executable, "-m", "edgelbp", *args],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=follower,
        env=os.environ,
    )
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the terminal closed: the command has ended
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(leader)
    assert process.wait(timeout=600) == 0
    return b"".join(chunks).decode("utf-8", "replace")


def test_describe_shows_a_bar_per_collection_and_per_mesh(tmp_path):
    shown = _run_on_terminal(
        [
            "describe",
            str(AIRPLANE),
            str(SAMPLES / "bone.ply"),
            "-o",
            "d.npz",
            "--signal",
            "shape_index",
        ],
        tmp_path,
    )
    assert "describe: 100%" in shown and "2/2" in shown
    assert "rings:" in shown and "vertex/s" in shown  # each mesh's vertices


def test_view_shows_the_codes_bar_before_the_picture(tmp_path):
    shown = _run_on_terminal(["view", str(AIRPLANE), "--png", "a.png", "--size", "64x48"], tmp_path)
    assert "rings:" in shown and "vertex/s" in shown
    assert (tmp_path / "a.png").stat().st_size > 0


def test_filters_refuse_a_bad_ring_or_metric_before_computing():
    # Both were checked only after every code was computed (minutes on a large mesh): here
    # the codes themselves would fail (no vertex admissible at 100% of the diagonal), so the
    # message shows which check came first.
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(AIRPLANE))
    everything = pymeshlab.PercentageValue(100.0)
    with pytest.raises(plugin.FilterError, match=r"ring must lie in 1\.\.5 .* got 7"):
        ms.compute_scalar_by_edgelbp_per_vertex(radius=everything, ring=7)
    with pytest.raises(plugin.FilterError, match="unknown metric 'cosine'"):
        ms.get_edgelbp_distance_matrix(radius=everything, metric="cosine")
    with pytest.raises(plugin.FilterError, match="no vertex .* is admissible"):
        ms.compute_scalar_by_edgelbp_per_vertex(radius=everything, ring=5)


PIPELINE = """<!DOCTYPE FilterScript>
<FilterScript>
 <filter name="Remeshing: Isotropic Explicit Remeshing">
  <Param description="Iterations" tooltip="Number of iterations." name="Iterations" value="2"
   type="RichInt" isxmlparam="0"/>
  <Param description="Adaptive" tooltip="x" name="Adaptive" value="false" type="RichBool"/>
  <Param description="Target Length" tooltip="x" name="TargetLen" max="2.26494" min="0"
   value="3.39741e-02" type="RichAbsPerc"/>
 </filter>
 <filter name="compute_scalar_by_edgelbp_per_vertex">
  <Param name="radius" type="RichAbsPerc" value="0.0905976" min="0" max="2.26494"/>
  <Param name="{name}" type="{type}" value="{value}"/>
 </filter>
 <filter name="Colorize by vertex Quality">
  <Param description="Max" name="maxVal" value="15" type="RichFloat"/>
  <Param description="Percentile" name="perc" value="0" min="0" max="100" type="RichDynamicFloat"/>
  <Param description="Color" name="colorMap" value="1" type="RichEnum" enum_val0="RGB"
   enum_val1="Red-White-Blue" enum_cardinality="2"/>
 </filter>
</FilterScript>
"""


@pytest.mark.parametrize(
    ("name", "kind", "value", "problem"),
    [
        ("rings", "RichInt", "0", "rings must be an integer >= 1"),
        ("samples", "RichInt", "2", "samples must be an integer >= 3"),
        ("holetolerance", "RichFloat", "1.5", r"hole_tolerance must be a fraction in \[0, 1\]"),
        ("signal", "RichString", "colour", "unknown signal 'colour'"),
        ("codes", "RichString", "uniform", "unknown codes 'uniform'"),
        ("ring", "RichInt", "9", r"ring must lie in 1\.\.5"),
    ],
)
def test_script_refuses_a_bad_edgelbp_value_before_the_remeshing_runs(
    tmp_path, name, kind, value, problem
):
    script = tmp_path / "pipeline.mlx"
    script.write_text(PIPELINE.format(name=name, type=kind, value=value))
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(AIRPLANE))
    with pytest.raises(
        plugin.ScriptError,
        match=rf"pipeline.mlx:10: filter 'compute_scalar_by_edgelbp_per_vertex': {problem}",
    ):
        plugin.apply_filter_script(ms, script)
    assert ms.current_mesh().vertex_number() == 7017  # the remeshing did not run


def test_script_pipeline_remeshes_codes_colours_and_saves(tmp_path):
    script = tmp_path / "pipeline.mlx"
    script.write_text(PIPELINE.format(name="rings", type="RichInt", value="5"))
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(AIRPLANE))
    _, codes, _ = plugin.apply_filter_script(ms, script)
    mesh = ms.current_mesh()
    assert mesh.vertex_number() != 7017 and codes["n_vertices"] == mesh.vertex_number()
    assert codes["radius_given"] == "4%"  # RichAbsPerc 0.0905976 of 0..2.26494: of each mesh
    out = plugin.save(ms, tmp_path / "out.ply")
    back = load_mesh(out)
    assert back.n_vertices == mesh.vertex_number() and back.colors is not None
    assert np.array_equal(back.quality, mesh.vertex_scalar_array())

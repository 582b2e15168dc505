"""What a MeshLab/PyMeshLab user does day to day: filter help, filter scripts, progress."""

from __future__ import annotations

from pathlib import Path

import pymeshlab
import pytest

import edgelbp.plugin as plugin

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


"""MeshLab filter scripts with edgeLBP filters in them, on real MeshSets and real .mlx files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymeshlab
import pytest

import edgelbp.plugin as plugin
from edgelbp.errors import EdgeLBPError

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
BONE = SAMPLES / "bone.ply"  # 1,872 vertices, all white: for the relief signals
BONE_DIAGONAL = 1.0616111694547898

# The pipeline of the tests: remesh, edgeLBP codes of the relief, MeshLab's colour from quality.
TARGET_LENGTH = 0.025
CODES = {"radius": pymeshlab.PercentageValue(6.0), "rings": 3, "samples": 8}
CODES_SIGNAL = "mean_curvature"

# The same pipeline as MeshLab writes a script: display names, MeshLab's parameter names, and
# only some parameters (the others keep their defaults, as in MeshLab).
MESHLAB_SCRIPT = f"""<!DOCTYPE FilterScript>
<FilterScript>
 <filter name="Remeshing: Isotropic Explicit Remeshing">
  <Param name="Iterations" type="RichInt" value="2" description="Iterations"/>
  <Param name="TargetLen" type="RichAbsPerc" value="{TARGET_LENGTH}" min="0" max="1.06161"/>
 </filter>
 <filter name="compute_scalar_by_edgelbp_per_vertex">
  <Param name="radius" type="RichPercentage" value="6" min="0" max="100"/>
  <Param name="rings" type="RichInt" value="3"/>
  <Param name="samples" type="RichInt" value="8"/>
  <Param name="signal" type="RichString" value="{CODES_SIGNAL}"/>
 </filter>
 <filter name="Colorize by vertex Quality">
  <Param name="minVal" type="RichFloat" value="-1"/>
  <Param name="maxVal" type="RichFloat" value="8"/>
  <Param name="colorMap" type="RichEnum" value="1" enum_cardinality="6" enum_val1="Viridis"/>
 </filter>
</FilterScript>
"""


def _bone() -> pymeshlab.MeshSet:
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(BONE))
    return ms


def _by_hand(ms: pymeshlab.MeshSet) -> dict:
    ms.meshing_isotropic_explicit_remeshing(
        iterations=2, targetlen=pymeshlab.PureValue(TARGET_LENGTH)
    )
    out = ms.compute_scalar_by_edgelbp_per_vertex(signal=CODES_SIGNAL, **CODES)
    ms.compute_color_from_scalar_per_vertex(minval=-1, maxval=8, colormap=1)
    return out


def _state(ms: pymeshlab.MeshSet) -> dict[str, np.ndarray]:
    mesh = ms.current_mesh()
    state = {"vertices": mesh.vertex_matrix(), "faces": mesh.face_matrix()}
    if mesh.has_vertex_scalar():
        state["quality"] = mesh.vertex_scalar_array()
    if mesh.has_vertex_color():
        state["colors"] = mesh.vertex_color_matrix()
    return state


def _assert_same(a: pymeshlab.MeshSet, b: pymeshlab.MeshSet) -> None:
    sa, sb = _state(a), _state(b)
    assert sa.keys() == sb.keys()
    for key in sa:
        assert np.array_equal(sa[key], sb[key]), key


@pytest.fixture(scope="module")
def by_hand(tmp_path_factory) -> tuple[pymeshlab.MeshSet, dict, bytes]:
    ms = _bone()
    out = _by_hand(ms)
    saved = plugin.save(ms, tmp_path_factory.mktemp("hand") / "bone_lbp.ply")
    assert out["n_admissible"] > 1000  # a real run: most of the remeshed bone is admissible
    assert len(np.unique(ms.current_mesh().vertex_color_matrix(), axis=0)) > 3
    return ms, out, saved.read_bytes()


def test_meshlab_script_with_edgelbp_step_equals_the_steps_by_hand(tmp_path, by_hand):
    hand, hand_out, hand_file = by_hand
    script = tmp_path / "pipeline.mlx"
    script.write_text(MESHLAB_SCRIPT)
    ms = _bone()
    results = plugin.apply_filter_script(ms, script)
    assert [sorted(r) for r in results[1:2]] == [sorted(hand_out)]
    assert np.array_equal(results[1]["descriptor"], hand_out["descriptor"])
    _assert_same(ms, hand)
    # ... and saved (a script holds filters only): the very same file, byte for byte
    assert plugin.save(ms, tmp_path / "bone_lbp.ply").read_bytes() == hand_file


def test_script_from_pymeshlab_save_filter_script_plus_an_edgelbp_step(tmp_path, by_hand):
    recorded = _bone()
    recorded.meshing_isotropic_explicit_remeshing(
        iterations=2, targetlen=pymeshlab.PureValue(TARGET_LENGTH)
    )
    recorded.compute_color_from_scalar_per_vertex(minval=-1, maxval=8, colormap=1)
    pymeshlab_script = tmp_path / "pymeshlab.mlx"
    recorded.save_filter_script(str(pymeshlab_script))
    text = pymeshlab_script.read_text()
    assert '<filter name="Remeshing: Isotropic Explicit Remeshing">' in text  # display names

    # MeshLab's filters alone: what PyMeshLab's own apply_filter_script makes of the file
    ours, theirs = _bone(), _bone()
    plugin.apply_filter_script(ours, pymeshlab_script)
    theirs.load_filter_script(str(pymeshlab_script))
    theirs.apply_filter_script()
    _assert_same(ours, theirs)

    # with the edgeLBP step put between PyMeshLab's two filters
    colorize = text.index(' <filter name="Colorize by vertex Quality">')
    step = (
        ' <filter name="compute_scalar_by_edgelbp_per_vertex">\n'
        '  <Param name="radius" type="RichPercentage" value="6" min="0" max="100"/>\n'
        '  <Param name="rings" type="RichInt" value="3"/>\n'
        '  <Param name="samples" type="RichInt" value="8"/>\n'
        f'  <Param name="signal" type="RichString" value="{CODES_SIGNAL}"/>\n'
        " </filter>\n"
    )
    script = tmp_path / "pipeline.mlx"
    script.write_text(text[:colorize] + step + text[colorize:])
    steps = plugin.load_filter_script(script)
    assert [s.name for s in steps] == [
        "meshing_isotropic_explicit_remeshing",
        "compute_scalar_by_edgelbp_per_vertex",
        "compute_color_from_scalar_per_vertex",
    ]
    ms = _bone()
    plugin.apply_filter_script(ms, steps)
    _assert_same(ms, by_hand[0])


def test_old_xmlfilter_form_is_read(tmp_path):
    script = tmp_path / "old.mlx"
    script.write_text(
        "<!DOCTYPE FilterScript>\n<FilterScript>\n"
        ' <xmlfilter name="Per Vertex Quality Function">\n'
        '  <xmlparam name="q" value="x*2+y"/>\n'
        '  <xmlparam name="normalize" value="false"/>\n'
        " </xmlfilter>\n</FilterScript>\n"
    )
    (step,) = plugin.load_filter_script(script)
    assert (step.name, step.params, step.line) == (
        "compute_scalar_by_function_per_vertex",
        {"q": "x*2+y", "normalize": False},
        3,
    )
    ms = _bone()
    plugin.apply_filter_script(ms, script)
    v = ms.current_mesh().vertex_matrix()
    assert np.allclose(ms.current_mesh().vertex_scalar_array(), v[:, 0] * 2 + v[:, 1])


def _line_of(text: str, needle: str) -> int:
    return text[: text.index(needle)].count("\n") + 1


BAD_SCRIPTS = {
    # case: (what replaces what in MESHLAB_SCRIPT, the filter named, the line's needle, words)
    "unknown filter": (
        ('"Colorize by vertex Quality"', '"Colorise by vertex Quality"'),
        "Colorise by vertex Quality",
        "Colorise",
        "no such filter",
    ),
    "unknown MeshLab parameter": (
        ('name="TargetLen"', 'name="TargetLength"'),
        "Remeshing: Isotropic Explicit Remeshing",
        "TargetLength",
        "unknown parameter 'TargetLength'",
    ),
    "int that does not parse": (
        (
            'name="Iterations" type="RichInt" value="2"',
            'name="Iterations" type="RichInt" value="2.5"',
        ),
        "Remeshing: Isotropic Explicit Remeshing",
        'value="2.5"',
        "is not an integer",
    ),
    "wrong type": (
        ('name="minVal" type="RichFloat"', 'name="minVal" type="RichBool"'),
        "Colorize by vertex Quality",
        'type="RichBool"',
        "has type RichBool, it takes RichFloat",
    ),
    "enum out of range (PyMeshLab's own check)": (
        ('value="1" enum_cardinality="6"', 'value="9"'),
        "Colorize by vertex Quality",
        '<filter name="Colorize',
        "Enum 9 not valid",
    ),
    "unknown edgeLBP parameter": (
        ('name="rings"', 'name="ring_count"'),
        "compute_scalar_by_edgelbp_per_vertex",
        "ring_count",
        "unknown parameter 'ring_count'",
    ),
    "edgeLBP value of the wrong type": (
        ('name="samples" type="RichInt" value="8"', 'name="samples" type="RichString" value="8"'),
        "compute_scalar_by_edgelbp_per_vertex",
        'name="samples"',
        "has type RichString, it takes RichInt",
    ),
    "edgeLBP pool unknown": (
        (
            f'name="signal" type="RichString" value="{CODES_SIGNAL}"/>',
            f'name="signal" type="RichString" value="{CODES_SIGNAL}"/>\n'
            '  <Param name="pool" type="RichString" value="loud"/>',
        ),
        "compute_scalar_by_edgelbp_per_vertex",
        '<filter name="compute_scalar_by_edgelbp_per_vertex"',  # values: the filter's line
        "unknown pool 'loud'",
    ),
    "malformed XML": (
        ('<Param name="samples" type="RichInt" value="8"/>', '<Param name="samples" value="8">'),
        None,
        ' </filter>\n <filter name="Colorize',
        "not a well-formed filter script",
    ),
}


@pytest.mark.parametrize("case", list(BAD_SCRIPTS))
def test_bad_script_fails_before_any_filter_runs_naming_filter_and_line(tmp_path, case):
    (old, new), filter_name, needle, words = BAD_SCRIPTS[case]
    assert old in MESHLAB_SCRIPT
    text = MESHLAB_SCRIPT.replace(old, new)
    script = tmp_path / "bad.mlx"
    script.write_text(text)
    line = _line_of(text, needle)  # for the malformed XML: the closing tag that mismatches
    ms = _bone()
    before = _state(ms)
    with pytest.raises(plugin.ScriptError) as info:
        plugin.apply_filter_script(ms, script)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{script}:{line}: "), message
    assert words in message
    if filter_name is not None:
        assert f"filter '{filter_name}" in message
    assert isinstance(info.value, pymeshlab.PyMeshLabException)
    assert isinstance(info.value, EdgeLBPError)
    # nothing ran: the first filter (remeshing) would have changed the vertices
    assert ms.mesh_number() == 1
    after = _state(ms)
    assert after.keys() == before.keys()
    assert all(np.array_equal(after[k], before[k]) for k in before)


def test_a_filter_failing_while_running_names_its_line(tmp_path):
    # rings=0 is a value edgeLBP refuses when it runs (the type is right)
    text = MESHLAB_SCRIPT.replace(
        'name="rings" type="RichInt" value="3"', 'name="rings" type="RichInt" value="0"'
    )
    script = tmp_path / "runtime.mlx"
    script.write_text(text)
    with pytest.raises(plugin.ScriptError) as info:
        plugin.apply_filter_script(_bone(), script)
    line = _line_of(text, '<filter name="compute_scalar_by_edgelbp_per_vertex"')
    assert str(info.value).startswith(f"{script}:{line}: filter ")
    assert "rings" in str(info.value) and "\n" not in str(info.value)


def test_not_a_filter_script(tmp_path):
    script = tmp_path / "project.mlx"
    script.write_text('<?xml version="1.0"?>\n<MeshLabProject>\n</MeshLabProject>\n')
    with pytest.raises(plugin.ScriptError, match=r"project.mlx:2: not a filter script"):
        plugin.load_filter_script(script)
    with pytest.raises(plugin.ScriptError, match="cannot read the filter script"):
        plugin.load_filter_script(tmp_path / "missing.mlx")


def test_apply_filter_dispatches_edgelbp_names_to_the_plugin():
    direct, through = _bone(), _bone()
    out_direct = direct.compute_scalar_by_edgelbp_per_vertex(signal=CODES_SIGNAL, **CODES)
    out = through.apply_filter("compute_scalar_by_edgelbp_per_vertex", signal=CODES_SIGNAL, **CODES)
    assert out.keys() == out_direct.keys()
    for key, value in out_direct.items():
        assert (
            np.array_equal(out[key], value) if isinstance(value, np.ndarray) else out[key] == value
        )
    _assert_same(through, direct)
    # MeshLab's filters still go to PyMeshLab, and return its dict
    measures = through.apply_filter("get_geometric_measures")
    assert measures["bbox"].diagonal() == pytest.approx(BONE_DIAGONAL, rel=1e-6)
    # an unknown parameter is refused as PyMeshLab refuses one, before running
    before = _state(through)
    with pytest.raises(pymeshlab.PyMeshLabException, match="Parameter radus not found"):
        through.apply_filter("compute_scalar_by_edgelbp_per_vertex", radus=0.05)
    assert np.array_equal(_state(through)["quality"], before["quality"])
    with pytest.raises(pymeshlab.PyMeshLabException, match="Parameter foo not found"):
        through.apply_filter("meshing_isotropic_explicit_remeshing", foo=1)


def test_save_filter_script_round_trip(tmp_path, by_hand):
    steps = [
        (
            "meshing_isotropic_explicit_remeshing",
            {"iterations": 2, "targetlen": pymeshlab.PureValue(TARGET_LENGTH)},
        ),
        ("compute_scalar_by_edgelbp_per_vertex", {"signal": CODES_SIGNAL, **CODES}),
        (
            "compute_color_from_scalar_per_vertex",
            {"minval": -1, "maxval": 8, "colormap": "Viridis"},
        ),
    ]
    path = tmp_path / "pipeline.mlx"
    path.write_text("an older script")
    assert plugin.save_filter_script(steps, path) == path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipeline.mlx"]  # no temporary left
    read = plugin.load_filter_script(path)
    assert [s.name for s in read] == [name for name, _ in steps]
    assert read[1].params["radius"].value() == 6.0
    assert isinstance(read[1].params["radius"], pymeshlab.PercentageValue)
    assert read[0].params["targetlen"].value() == np.float32(TARGET_LENGTH)  # PyMeshLab's float
    assert f'value="{TARGET_LENGTH}"' in path.read_text()
    assert read[2].params == {"minval": -1.0, "maxval": 8.0, "colormap": 1}  # Viridis' index
    ms = _bone()
    plugin.apply_filter_script(ms, path)
    _assert_same(ms, by_hand[0])
    # Step objects read from the file write the same file again
    again = tmp_path / "again.mlx"
    plugin.save_filter_script(read, again)
    assert again.read_text() == path.read_text()


def test_save_filter_script_types_round_trip(tmp_path):
    steps = [
        ("set_color_per_vertex", {"color1": pymeshlab.Color(10, 20, 30, 40)}),
        ("set_matrix", {"transformmatrix": np.arange(16.0).reshape(4, 4) / 7}),
        (
            "compute_scalar_by_geodesic_distance_from_given_point_per_vertex",
            {"startpoint": np.array([0.1, 0.2, 1 / 3]), "maxdistance": pymeshlab.PureValue(0.3)},
        ),
        ("compute_scalar_by_edgelbp_per_vertex", {"radius": 0.05, "ring": 2}),
        ("compute_scalar_by_edgelbp_pattern_distance_per_vertex", {"query": 1, "window": "x"}),
    ]
    path = tmp_path / "types.mlx"
    with pytest.raises(plugin.ScriptError, match=r"step 5: filter .*parameter 'window'"):
        plugin.save_filter_script(steps, path)
    assert not path.exists()  # nothing written
    steps[-1] = ("compute_scalar_by_edgelbp_pattern_distance_per_vertex", {"query": "a.npz"})
    read = plugin.load_filter_script(plugin.save_filter_script(steps, path))
    assert read[0].params["color1"].to_array4().tolist() == [10, 20, 30, 40]
    assert np.array_equal(read[1].params["transformmatrix"], steps[1][1]["transformmatrix"])
    assert np.array_equal(read[2].params["startpoint"], steps[2][1]["startpoint"])
    assert read[2].params["maxdistance"].value() == np.float32(0.3)
    assert read[3].params == {"radius": 0.05, "ring": 2}  # an absolute radius stays a length
    assert read[4].params == {"query": "a.npz"}
    with pytest.raises(plugin.ScriptError, match="pass pymeshlab.PureValue"):
        plugin.save_filter_script(
            [("meshing_isotropic_explicit_remeshing", {"targetlen": pymeshlab.PercentageValue(1)})],
            path,
        )
    with pytest.raises(plugin.ScriptError, match="Enum 'Viridian' not found"):
        plugin.save_filter_script(
            [("compute_color_from_scalar_per_vertex", {"colormap": "Viridian"})], path
        )
    with pytest.raises(plugin.ScriptError, match="unknown parameter 'rings'"):
        plugin.save_filter_script([("compute_color_by_edgelbp_per_vertex", {"rings": 3})], path)
    with pytest.raises(plugin.ScriptError, match="does not exist"):
        plugin.save_filter_script(steps, tmp_path / "no" / "such.mlx")
    assert len(plugin.load_filter_script(path)) == 5  # the good file is still there, whole


def test_pymeshlab_sample_script_runs_as_pymeshlab_runs_it():
    # the script PyMeshLab ships: a cube made from nothing, subdivided twice
    script = SAMPLES / "sample_filter_script.mlx"
    assert [s.name for s in plugin.load_filter_script(script)] == [
        "create_cube",
        "meshing_surface_subdivision_catmull_clark",
        "meshing_surface_subdivision_butterfly",
    ]
    ours, theirs = pymeshlab.MeshSet(), pymeshlab.MeshSet()
    plugin.apply_filter_script(ours, script)
    theirs.load_filter_script(str(script))
    theirs.apply_filter_script()
    assert ours.current_mesh().vertex_number() > 8 * 4  # it ran: subdivided
    _assert_same(ours, theirs)

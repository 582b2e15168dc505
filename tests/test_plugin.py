"""The PyMeshLab filters, on real MeshSets with meshes that ship with PyMeshLab."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymeshlab
import pytest

import edgelbp.plugin as plugin
from edgelbp.distances import distance_matrix
from edgelbp.errors import EdgeLBPError
from edgelbp.io import MeshData, compute_codes, load_mesh
from edgelbp.synthetic import icosphere

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
BONE = SAMPLES / "bone.ply"  # 1,872 vertices, all white: for the relief signals
BUNNY = SAMPLES / "bunny10k_textured.obj"  # 5,051 vertices, colour from a texture


def _meshset(*files: Path) -> pymeshlab.MeshSet:
    ms = pymeshlab.MeshSet()
    for f in files:
        ms.load_new_mesh(str(f))
    return ms


def _bunny_meshset() -> pymeshlab.MeshSet:
    ms = _meshset(BUNNY)
    ms.compute_color_from_texture_per_vertex()
    return ms


@pytest.fixture(scope="module")
def bunny_reference():
    """What the library computes from the file, for the filter to agree with."""
    codes = compute_codes(load_mesh(BUNNY), radius="3%")
    assert len(np.unique(codes.result.values[:, -1])) == 17  # -1 and every value 0..15
    return codes


def test_import_registers_the_filters():
    for name in ("compute_scalar_by_edgelbp_per_vertex", "get_edgelbp_distance_matrix"):
        assert callable(getattr(pymeshlab.MeshSet, name))
        assert name in plugin.filter_list()
    import pymeshlab_edgelbp

    assert pymeshlab_edgelbp.compute_scalar_by_edgelbp_per_vertex is (
        pymeshlab.MeshSet.compute_scalar_by_edgelbp_per_vertex
    )


def test_per_vertex_filter_writes_quality_and_attributes(bunny_reference):
    ms = _bunny_meshset()
    before = ms.current_mesh()
    colors, label, mesh_id = before.vertex_color_matrix(), before.label(), ms.current_mesh_id()
    assert before.texture_number() == 1
    out = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(3.0), rings=5, samples=15, signal="lightness", ring=5
    )
    expected = bunny_reference.result
    m = ms.current_mesh()
    # the same mesh, changed in place
    assert (ms.mesh_number(), ms.current_mesh_id(), m.label()) == (1, mesh_id, label)
    np.testing.assert_array_equal(m.vertex_color_matrix(), colors)
    assert m.texture_number() == 1 and m.has_wedge_tex_coord()
    np.testing.assert_array_equal(m.vertex_scalar_array(), expected.values[:, 4])
    for k in range(5):
        got = m.vertex_custom_scalar_attribute_array(f"edgelbp_ring{k + 1}")
        np.testing.assert_array_equal(got, expected.values[:, k])
    np.testing.assert_array_equal(
        m.vertex_custom_scalar_attribute_array("edgelbp_admissible"), expected.admissible
    )
    np.testing.assert_array_equal(
        m.vertex_custom_scalar_attribute_array("edgelbp_reason"), expected.reason
    )
    np.testing.assert_array_equal(out["descriptor"], bunny_reference.descriptor.matrix)
    assert out["n_admissible"] == bunny_reference.descriptor.n_admissible
    assert out["n_vertices"] == 5051
    assert out["radius"] == pytest.approx(bunny_reference.radius)
    assert out["radius_given"] == "3%"
    assert (out["rings"], out["samples"], out["signal"], out["ring"]) == (5, 15, "lightness", 5)
    assert out["not_admissible"] == {
        k: v for k, v in expected.reason_counts().items() if k != "admissible"
    }
    assert sum(out["not_admissible"].values()) == 5051 - out["n_admissible"] > 0


def test_save_with_quality_and_reload(tmp_path, bunny_reference):
    ms = _bunny_meshset()
    ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(3.0))
    ms.compute_color_from_scalar_per_vertex()
    coloured = ms.current_mesh().vertex_color_matrix()
    assert len(np.unique(coloured, axis=0)) > 5  # MeshLab coloured the codes
    ms.save_current_mesh(str(tmp_path / "bunny_lbp.ply"), save_vertex_quality=True)
    reloaded = _meshset(tmp_path / "bunny_lbp.ply")  # a Mesh does not keep its MeshSet alive
    again = reloaded.current_mesh()
    np.testing.assert_array_equal(again.vertex_scalar_array(), bunny_reference.result.values[:, 4])
    np.testing.assert_allclose(again.vertex_color_matrix(), coloured, atol=0.5 / 255)


def test_radius_forms_agree():
    ms = _meshset(BONE)
    diagonal = ms.current_mesh().bounding_box().diagonal()
    a = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(3.0), signal="shape_index"
    )
    b = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PureValue(0.03 * diagonal), signal="shape_index"
    )
    c = ms.compute_scalar_by_edgelbp_per_vertex(radius=0.03 * diagonal, signal="shape_index")
    assert a["radius"] == pytest.approx(b["radius"]) == pytest.approx(c["radius"])
    np.testing.assert_allclose(a["descriptor"], b["descriptor"])
    np.testing.assert_allclose(a["descriptor"], c["descriptor"])


def test_rerun_overwrites_and_clears_stale_rings():
    ms = _meshset(BONE)
    ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(3.0), rings=5, signal="shape_index"
    )
    out = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(1.5), rings=3, samples=8, ring=2, signal="shape_index"
    )
    m = ms.current_mesh()
    reference = compute_codes(
        load_mesh(BONE), radius="1.5%", rings=3, samples=8, signal="shape_index"
    ).result
    assert len(np.unique(reference.values[:, 1])) > 5
    for k in range(3):
        got = m.vertex_custom_scalar_attribute_array(f"edgelbp_ring{k + 1}")
        np.testing.assert_array_equal(got, reference.values[:, k])
    np.testing.assert_array_equal(m.vertex_scalar_array(), reference.values[:, 1])
    for k in (4, 5):
        assert (m.vertex_custom_scalar_attribute_array(f"edgelbp_ring{k}") == -1).all()
    assert out["descriptor"].shape == (3, 9) and out["ring"] == 2


def test_textured_mesh_needs_vertex_colours_first():
    ms = _meshset(BUNNY)
    with pytest.raises(pymeshlab.PyMeshLabException, match="compute_color_from_texture"):
        ms.compute_scalar_by_edgelbp_per_vertex()
    with pytest.raises(EdgeLBPError):  # the same error is an EdgeLBPError too
        ms.compute_scalar_by_edgelbp_per_vertex()
    ms.compute_color_from_texture_per_vertex()
    out = ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(2.0))
    assert 0 < out["n_admissible"] < 5051 and "boundary" in out["not_admissible"]
    # geometric signals need no colour
    plain = _meshset(SAMPLES / "cow.obj")
    out = plain.compute_scalar_by_edgelbp_per_vertex(signal="shape_index", rings=2)
    assert out["signal"] == "shape_index" and out["descriptor"].shape == (2, 16)


def test_filter_errors_leave_the_mesh_alone():
    ms = _meshset(BONE)
    for bad in (
        dict(ring=6),
        dict(ring=True),
        dict(rings=0),
        dict(radius=-1.0),
        dict(signal="hue"),
        dict(radius=pymeshlab.PercentageValue(100.0)),
    ):
        with pytest.raises(pymeshlab.PyMeshLabException, match="Failed to apply filter"):
            ms.compute_scalar_by_edgelbp_per_vertex(**bad)
    m = ms.current_mesh()
    assert not m.has_vertex_scalar()
    with pytest.raises(pymeshlab.PyMeshLabException):
        m.vertex_custom_scalar_attribute_array("edgelbp_ring1")
    with pytest.raises(pymeshlab.PyMeshLabException, match="empty"):
        pymeshlab.MeshSet().compute_scalar_by_edgelbp_per_vertex()
    cloud = _meshset(SAMPLES / "chameleon.pts")
    with pytest.raises(pymeshlab.PyMeshLabException, match="point cloud"):
        cloud.compute_scalar_by_edgelbp_per_vertex()


def test_distance_matrix_of_the_visible_meshes():
    ms = _bunny_meshset()
    ms.load_new_mesh(str(BONE))
    v, f = icosphere(3, 1.0)
    grey = 0.2 + 0.6 * (np.sin(6 * v[:, 2]) > 0)
    colors = np.column_stack([grey, grey, grey, np.ones(len(v))])
    ms.add_mesh(
        pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32), v_color_matrix=colors),
        "stripes",
    )
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "hidden")
    ms.set_mesh_visibility(3, False)
    out = ms.get_edgelbp_distance_matrix(radius=pymeshlab.PercentageValue(4.0))
    assert out["mesh_ids"] == [0, 1, 2]
    assert out["mesh_names"] == ["bunny10k_textured.obj", "bone.ply", "stripes"]
    d = out["distance_matrix"]
    assert d.shape == (3, 3) and np.allclose(d, d.T) and np.all(np.diag(d) == 0)
    assert (d[~np.eye(3, dtype=bool)] > 0).all()
    expected = [
        compute_codes(load_mesh(BUNNY), radius="4%").descriptor,
        compute_codes(load_mesh(BONE), radius="4%").descriptor,
        compute_codes(MeshData(v, f, colors), radius="4%").descriptor,
    ]
    np.testing.assert_allclose(d, distance_matrix(expected), atol=1e-12)
    np.testing.assert_array_equal(out["descriptors"][2], expected[2].matrix)
    assert ms.current_mesh_id() == 3
    for mesh in ms:  # a get_ filter changes no mesh
        with pytest.raises(pymeshlab.PyMeshLabException):
            mesh.vertex_custom_scalar_attribute_array("edgelbp_ring1")
    emd = ms.get_edgelbp_distance_matrix(radius=pymeshlab.PercentageValue(4.0), metric="emd")
    np.testing.assert_allclose(emd["distance_matrix"], distance_matrix(expected, metric="emd"))
    for visible in (0, 1, 2):
        ms.set_mesh_visibility(visible, False)
    with pytest.raises(pymeshlab.PyMeshLabException, match="no visible mesh"):
        ms.get_edgelbp_distance_matrix()


def test_parameter_listing_like_pymeshlab(capsys):
    plugin.print_filter_parameter_list("compute_scalar_by_edgelbp_per_vertex")
    text = capsys.readouterr().out
    assert "compute_scalar_by_edgelbp_per_vertex filter - list of parameter names:" in text
    for line in (
        "\tradius : PercentageValue or PureValue or float = 4%",
        "\trings : int = 5",
        "\tsamples : int = 15",
        "\tsignal : str = 'lightness'",
        "\tring : int = -1",
        "\tholetolerance : float = 0.5",
    ):
        assert line in text.splitlines()
    plugin.print_filter_list()
    listing = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in listing] == plugin.filter_list()
    with pytest.raises(pymeshlab.PyMeshLabException, match="not found"):
        plugin.print_filter_parameter_list("compute_nothing")


def test_filters_are_documented_in_every_parameter():
    import inspect

    for name in plugin.filter_list():
        function = getattr(pymeshlab.MeshSet, name)
        doc = inspect.getdoc(function)
        for parameter in list(inspect.signature(function).parameters)[1:]:
            assert f"\n{parameter} : " in doc, (name, parameter)
        assert "Returns" in doc


def test_color_filter_paints_the_codes_with_the_pictures_colormap(bunny_reference):
    from edgelbp.viz.colors import code_colors

    ms = _bunny_meshset()
    with pytest.raises(EdgeLBPError, match="run compute_scalar_by_edgelbp_per_vertex"):
        ms.compute_color_by_edgelbp_per_vertex()
    ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(3.0), ring=5)
    out = ms.compute_color_by_edgelbp_per_vertex(ring=-1, samples=15)
    values = bunny_reference.result.values[:, -1]
    assert out == {"ring": 5, "samples": 15, "colored": int((values >= 0).sum())}
    rgba = ms.current_mesh().vertex_color_matrix()
    expected = np.rint(255 * code_colors(values, 15)) / 255
    np.testing.assert_allclose(rgba[:, :3], expected, atol=1.5 / 255)
    assert len(np.unique(np.round(rgba[:, :3], 3), axis=0)) == 17  # grey and 16 codes
    with pytest.raises(EdgeLBPError, match="ring must be"):
        ms.compute_color_by_edgelbp_per_vertex(ring=9)

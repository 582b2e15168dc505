"""Mesh input, PLY export of the codes, descriptor collections, radius parsing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest

from edgelbp.archive import (
    load_descriptor_collection,
    read_descriptor_csv,
    save_descriptor_collection,
)
from edgelbp.cli import main
from edgelbp.descriptor import Descriptor
from edgelbp.errors import (
    IncompatibleDescriptorsError,
    MeshError,
    ParameterError,
    SignalError,
)
from edgelbp.io import (
    MeshData,
    check_output_path,
    code_colors,
    compute_codes,
    file_sha256,
    load_mesh,
    save_codes_ply,
)
from edgelbp.radius import Radius, parse_radius
from edgelbp.synthetic import icosphere

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"


def _colored_sphere(subdivisions: int = 3, shift: float = 0.0) -> MeshData:
    v, f = icosphere(subdivisions, 1.0)
    grey = 0.2 + 0.6 * (np.sin(7 * v[:, 0] + shift) > 0)
    return MeshData(v, f, colors=np.column_stack([grey, grey, grey, np.ones(len(v))]), name="s")


@pytest.fixture(scope="module")
def bunny() -> MeshData:
    """5,051 vertices coloured from a texture, five holes: every kind of code and reason."""
    return load_mesh(SAMPLES / "bunny10k_textured.obj")


@pytest.fixture(scope="module")
def bunny_codes(bunny):
    codes = compute_codes(bunny, radius="3%")
    assert len(np.unique(codes.result.values[:, -1])) == 17  # -1 and 0..15 all occur
    return codes


# --- radius --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ("2%", Radius(2.0, True)),
        (" 2.5 % ", Radius(2.5, True)),
        ("0.05", Radius(0.05, False)),
        (0.05, Radius(0.05, False)),
        (3, Radius(3.0, False)),
        (np.float32(0.5), Radius(0.5, False)),
        (pymeshlab.PercentageValue(2.0), Radius(2.0, True)),
        (pymeshlab.PureValue(0.25), Radius(0.25, False)),
        (Radius(1.0, True), Radius(1.0, True)),
    ],
)
def test_parse_radius_forms(given, expected):
    assert parse_radius(given) == expected


@pytest.mark.parametrize("bad", ["0", "-1", "0%", "nan", "inf", "150%", "abc", "", True, None, [1]])
def test_parse_radius_rejects(bad):
    with pytest.raises(ParameterError, match="radius"):
        parse_radius(bad)


def test_percentage_is_of_the_bounding_box_diagonal():
    v = np.array([[0, 0, 0], [3, 0, 0], [0, 4, 0], [1, 1, 0]], float)  # diagonal 5
    assert parse_radius("10%").resolve(v) == pytest.approx(0.5)
    assert parse_radius("0.7").resolve(v) == 0.7
    with pytest.raises(ParameterError, match="coincide"):
        parse_radius("1%").resolve(np.zeros((3, 3)))


def test_radius_matches_meshlab_bounding_box():
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / "bone.ply"))
    diagonal = ms.current_mesh().bounding_box().diagonal()
    mesh = load_mesh(SAMPLES / "bone.ply")
    assert parse_radius("100%").resolve(mesh.vertices) == pytest.approx(diagonal, rel=1e-12)


# --- load ----------------------------------------------------------------------------------


def test_load_plain_obj(tmp_path):
    mesh = load_mesh(SAMPLES / "cow.obj")
    assert (mesh.n_vertices, mesh.n_faces) == (2904, 5804)
    assert mesh.colors is None and mesh.quality is None and mesh.color_source == "none"
    assert mesh.name == "cow" and mesh.path == SAMPLES / "cow.obj"
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices


def test_load_colours_and_quality_as_pymeshlab_reads_them():
    mesh = load_mesh(SAMPLES / "colored_airplane.ply")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / "colored_airplane.ply"))
    m = ms.current_mesh()
    assert mesh.color_source == "vertex"
    np.testing.assert_array_equal(mesh.colors, m.vertex_color_matrix())
    np.testing.assert_array_equal(mesh.quality, m.vertex_scalar_array())
    np.testing.assert_array_equal(mesh.vertices, m.vertex_matrix())
    np.testing.assert_array_equal(mesh.faces, m.face_matrix())


def test_textured_obj_gets_colour_from_its_texture(bunny):
    mesh = bunny
    assert mesh.color_source == "texture" and mesh.notes == ()
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / "bunny10k_textured.obj"))
    ms.compute_color_from_texture_per_vertex()
    np.testing.assert_array_equal(mesh.colors, ms.current_mesh().vertex_color_matrix())
    assert mesh.colors.shape == (5051, 4)
    assert len(np.unique(mesh.colors, axis=0)) > 10  # a pattern, not one colour


def test_textured_obj_without_its_image_has_no_colour(tmp_path):
    for name in ("bunny10k_textured.obj", "bunny10k_textured.mtl"):
        (tmp_path / name).write_bytes((SAMPLES / name).read_bytes())
    mesh = load_mesh(tmp_path / "bunny10k_textured.obj")
    assert mesh.colors is None
    assert "texture image" in mesh.notes[0]
    with pytest.raises(SignalError, match="texture image"):
        compute_codes(mesh, radius="3%")
    # the geometric signals still work
    assert compute_codes(mesh, radius="3%", signal="shape_index").descriptor.n_admissible > 0
    # ... and are not told about the colours they do not read
    assert mesh.colour_notes == mesh.notes[:1]
    assert mesh.notes_for("shape_index") == mesh.notes[1:]
    assert mesh.notes_for("lab") == mesh.notes_for("lightness") == mesh.notes


def test_the_command_line_tells_of_a_missing_texture_only_to_colour_signals(tmp_path, capsys):
    for name in ("bunny10k_textured.obj", "bunny10k_textured.mtl"):
        (tmp_path / name).write_bytes((SAMPLES / name).read_bytes())
    obj = str(tmp_path / "bunny10k_textured.obj")
    args = ["codes", obj, "-r", "3%", "--rings", "2", "--samples", "8"]
    assert main([*args, "--signal", "shape_index", "-o", str(tmp_path / "si.ply")]) == 0
    assert "texture" not in capsys.readouterr().err
    assert main([*args, "-o", str(tmp_path / "l.ply")]) == 2  # lightness: no colour, said why
    assert "texture image of bunny10k_textured.obj was not found" in capsys.readouterr().err


def test_polygons_are_triangulated(tmp_path):
    path = tmp_path / "quads.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6 3\n")
    mesh = load_mesh(path)
    assert mesh.faces.shape == (4, 3)
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    assert np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2 == pytest.approx(2.0)


@pytest.mark.parametrize("ext", ["off", "stl", "obj", "ply"])
def test_formats_pymeshlab_writes_load_back(tmp_path, ext):
    v, f = icosphere(2, 1.0)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "sphere")
    ms.save_current_mesh(str(tmp_path / f"sphere.{ext}"))
    mesh = load_mesh(tmp_path / f"sphere.{ext}")
    assert mesh.n_faces == len(f)
    # STL stores triangle corners in single precision and the reader merges them again
    np.testing.assert_allclose(
        np.sort(mesh.vertices, axis=0), np.sort(v, axis=0), atol=1e-6 if ext == "stl" else 1e-12
    )


def test_face_colours_become_vertex_colours(tmp_path):
    v, f = icosphere(2, 1.0)
    face_colors = np.tile([1.0, 0.0, 0.0, 1.0], (len(f), 1))
    ms = pymeshlab.MeshSet()
    ms.add_mesh(
        pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32), f_color_matrix=face_colors)
    )
    ms.save_current_mesh(str(tmp_path / "red.ply"), save_face_color=True, save_vertex_color=False)
    mesh = load_mesh(tmp_path / "red.ply")
    assert mesh.color_source == "face"
    np.testing.assert_allclose(mesh.colors, np.tile([1.0, 0.0, 0.0, 1.0], (len(v), 1)))


# --- codes ---------------------------------------------------------------------------------


def test_compute_codes_matches_describe(bunny, bunny_codes):
    from edgelbp.descriptor import describe

    expected = describe(
        bunny.vertices,
        bunny.faces,
        bunny.colors,
        radius=bunny_codes.radius,
        name="bunny10k_textured",
    )
    assert bunny_codes.descriptor == expected
    assert bunny_codes.radius_given == "3%"
    assert bunny_codes.warnings == ()


def test_two_components_and_a_fin_are_reported():
    v, f = icosphere(2, 1.0)
    two = MeshData(np.vstack([v, v + 5.0]), np.vstack([f, f + len(v)]), name="two", colors=None)
    codes = compute_codes(two, radius=0.4, signal="shape_index")
    assert codes.warnings and "2 connected components" in codes.warnings[0]
    # a fin: one more triangle on an existing edge makes that edge non-manifold
    e0, e1 = f[0, 0], f[0, 1]
    fin_v = np.vstack([v, [[3.0, 3.0, 3.0]]])
    fin_f = np.vstack([f, [[e0, e1, len(v)]]])
    codes = compute_codes(MeshData(fin_v, fin_f, name="fin"), radius=0.4, signal="shape_index")
    counts = codes.result.reason_counts()
    assert counts.get("non_manifold", 0) > 0
    message = codes.warnings[0]
    assert "has 1 non-manifold edge:" in message
    assert f"{len(fin_v) - codes.result.n_admissible:,} of its {len(fin_v):,}" in message
    assert "non manifold" in message


# --- PLY export ----------------------------------------------------------------------------


def test_codes_ply_round_trip_plyfile(tmp_path, bunny, bunny_codes):
    out = save_codes_ply(tmp_path / "bunny_codes.ply", bunny, bunny_codes.result, comments=["x y"])
    data = plyfile.PlyData.read(str(out))
    vertex = data["vertex"]
    result = bunny_codes.result
    np.testing.assert_array_equal(
        np.column_stack([vertex["x"], vertex["y"], vertex["z"]]), bunny.vertices
    )
    np.testing.assert_array_equal(vertex["quality"], result.values[:, -1])
    for k in range(5):
        np.testing.assert_array_equal(vertex[f"edgelbp_ring{k + 1}"], result.values[:, k])
    np.testing.assert_array_equal(vertex["edgelbp_admissible"], result.admissible)
    np.testing.assert_array_equal(vertex["edgelbp_reason"], result.reason)
    np.testing.assert_array_equal(vertex["red"], np.rint(bunny.colors[:, 0] * 255))
    np.testing.assert_array_equal(np.vstack(data["face"]["vertex_indices"]), bunny.faces)
    assert "quality = edgelbp_ring5" in data.comments and "x y" in data.comments
    assert (result.values[~result.admissible] == -1).all()


def test_codes_ply_reads_back_in_pymeshlab(tmp_path, bunny, bunny_codes):
    out = save_codes_ply(tmp_path / "bunny_codes.ply", bunny, bunny_codes.result, ring=2)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(out))
    m = ms.current_mesh()
    np.testing.assert_array_equal(m.vertex_scalar_array(), bunny_codes.result.values[:, 1])
    np.testing.assert_array_equal(m.vertex_matrix(), bunny.vertices)
    np.testing.assert_array_equal(m.face_matrix(), bunny.faces)
    np.testing.assert_allclose(m.vertex_color_matrix(), bunny.colors, atol=0.5 / 255)


def test_codes_ply_reads_back_in_open3d_tensor_api(tmp_path, bunny, bunny_codes):
    import open3d as o3d

    out = save_codes_ply(tmp_path / "bunny_codes.ply", bunny, bunny_codes.result, color_by="codes")
    cloud = o3d.t.io.read_point_cloud(str(out))
    result = bunny_codes.result
    np.testing.assert_array_equal(cloud.point.positions.numpy(), bunny.vertices)
    np.testing.assert_array_equal(cloud.point.quality.numpy()[:, 0], result.values[:, -1])
    for k in range(5):
        got = cloud.point[f"edgelbp_ring{k + 1}"].numpy()[:, 0]
        np.testing.assert_array_equal(got, result.values[:, k])
    np.testing.assert_array_equal(cloud.point.edgelbp_admissible.numpy()[:, 0], result.admissible)
    np.testing.assert_array_equal(cloud.point.edgelbp_reason.numpy()[:, 0], result.reason)
    expected = np.rint(code_colors(result.values[:, -1], 15)[:, :3] * 255)
    np.testing.assert_array_equal(cloud.point.colors.numpy(), expected)
    mesh = o3d.t.io.read_triangle_mesh(str(out))
    np.testing.assert_array_equal(mesh.triangle.indices.numpy(), bunny.faces)


def test_code_colors_ramp():
    colors = code_colors(np.array([-1, 0, 15, 7]), 15)
    np.testing.assert_allclose(colors[0, :3], 0.55)
    assert colors[1, 2] > colors[1, 0] and colors[2, 0] > colors[2, 2]  # violet .. yellow
    assert colors[1:, :3].sum(1)[0] < colors[1:, :3].sum(1)[1]  # dark to light
    np.testing.assert_array_equal(colors[:, 3], 1.0)


def test_codes_ply_refuses_bad_outputs(tmp_path, bunny, bunny_codes):
    target = tmp_path / "out.ply"
    save_codes_ply(target, bunny, bunny_codes.result)
    before = target.read_bytes()
    with pytest.raises(ParameterError, match="exists already"):
        save_codes_ply(target, bunny, bunny_codes.result, color_by="none")
    assert target.read_bytes() == before
    save_codes_ply(target, bunny, bunny_codes.result, color_by="none", force=True)
    assert target.read_bytes() != before
    with pytest.raises(ParameterError, match="does not exist"):
        save_codes_ply(tmp_path / "missing" / "out.ply", bunny, bunny_codes.result)
    with pytest.raises(ParameterError, match="must end in .ply"):
        save_codes_ply(tmp_path / "out.obj", bunny, bunny_codes.result)
    with pytest.raises(ParameterError, match="ring must be"):
        save_codes_ply(tmp_path / "r.ply", bunny, bunny_codes.result, ring=6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.ply"]  # no temporary files


def test_codes_ply_never_replaces_its_input(tmp_path):
    source = tmp_path / "bone.ply"
    source.write_bytes((SAMPLES / "bone.ply").read_bytes())
    mesh = load_mesh(source)
    codes = compute_codes(mesh, radius="3%", signal="shape_index")
    with pytest.raises(ParameterError, match="is the input"):
        save_codes_ply(source, mesh, codes.result, force=True)
    assert file_sha256(source) == file_sha256(SAMPLES / "bone.ply")


def test_check_output_path_other_cases(tmp_path):
    with pytest.raises(ParameterError, match="is a folder"):
        check_output_path(tmp_path, force=True)
    assert check_output_path(tmp_path / "new.ply", suffix=".ply") == tmp_path / "new.ply"


# --- collections ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    folder = tmp_path_factory.mktemp("collection")
    descriptors, files = [], []
    for i in range(3):
        mesh = _colored_sphere(3, shift=float(i))
        path = folder / f"sphere{i}.ply"
        path.write_bytes(f"mesh {i}".encode())  # stand-in input files, for the hashes
        codes = compute_codes(
            MeshData(mesh.vertices, mesh.faces, mesh.colors, name=path.stem), radius="8%"
        )
        descriptors.append(codes.descriptor)
        files.append(path)
    return folder, descriptors, files


def test_collection_round_trip(collection):
    folder, descriptors, files = collection
    npz, sidecar, table = save_descriptor_collection(
        folder / "d.npz",
        descriptors,
        files=files,
        parameters={"radius": "8%"},
        failed=[{"file": "bad.ply", "error": "cannot read"}],
    )
    assert (sidecar.name, table.name) == ("d.json", "d.csv")
    loaded = load_descriptor_collection(npz)
    assert list(loaded.descriptors) == descriptors  # Descriptor equality: fields and matrices
    assert loaded.files == tuple(str(f) for f in files)
    assert loaded.hashes == tuple(file_sha256(f) for f in files)
    assert loaded.parameters["radius"] == "8%" and loaded.parameters["rings"] == 5
    assert loaded.failed == ({"file": "bad.ply", "error": "cannot read"},)
    assert loaded.names == ["sphere0", "sphere1", "sphere2"]
    assert loaded.index("sphere1") == 1 and loaded.index("sphere2.ply") == 2
    with pytest.raises(ParameterError, match="no model called"):
        loaded.index("cow")
    meta = json.loads(sidecar.read_text())
    assert meta["edgelbp_version"] and meta["count"] == 3
    names, matrices = read_descriptor_csv(table)
    assert names == loaded.names
    np.testing.assert_array_equal(matrices, loaded.matrices)  # bit-exact through text


def test_collection_npz_is_what_evaluation_reads(collection):
    from edgelbp.retrieval import load_collection

    folder, descriptors, files = collection
    npz, _, _ = save_descriptor_collection(folder / "e.npz", descriptors, files=files)
    names, features = load_collection(npz)
    assert names == [d.name for d in descriptors]
    assert list(features) == ["edgelbp"]
    np.testing.assert_array_equal(features["edgelbp"], np.stack([d.matrix for d in descriptors]))


def test_collection_files_are_reproducible(collection):
    folder, descriptors, files = collection
    first = save_descriptor_collection(folder / "r.npz", descriptors, files=files)
    contents = [p.read_bytes() for p in first]
    again = save_descriptor_collection(folder / "r.npz", descriptors, files=files, force=True)
    assert [p.read_bytes() for p in again] == contents


def test_collection_errors(collection, tmp_path):
    folder, descriptors, files = collection
    with pytest.raises(ParameterError, match="no descriptor"):
        save_descriptor_collection(tmp_path / "x.npz", [])
    with pytest.raises(ParameterError, match=r"\.npz"):
        save_descriptor_collection(tmp_path / "x.zip", descriptors)
    other = Descriptor(
        matrix=np.full((2, 4), 0.25),
        n_admissible=1,
        n_vertices=1,
        radius=1.0,
        rings=2,
        samples=3,
        signal="gray",
        hole_tolerance=0.5,
    )
    with pytest.raises(IncompatibleDescriptorsError):
        save_descriptor_collection(tmp_path / "x.npz", [descriptors[0], other])
    assert list(tmp_path.iterdir()) == []
    npz, sidecar, _ = save_descriptor_collection(tmp_path / "y.npz", descriptors)
    sidecar.unlink()
    assert load_descriptor_collection(npz).names == [d.name for d in descriptors]  # complete
    with np.load(npz) as archive:  # an older archive: the arrays only, no metadata inside
        np.savez(npz, **{k: archive[k] for k in archive.files if k != "metadata"})
    with pytest.raises(ParameterError, match="sidecar"):
        load_descriptor_collection(npz)
    with pytest.raises(ParameterError, match="does not exist"):
        load_descriptor_collection(tmp_path / "none.npz")


def test_load_mesh_reports_the_file_in_errors(tmp_path):
    path = tmp_path / "nan.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\nnan 0 0\n1 1 0\n3 0 1 2\n"
    )
    with pytest.raises(MeshError, match=r"nan\.ply: 1 of its 3 vertices have NaN"):
        load_mesh(path)

"""Localisation at the edges: the ``edgelbp locate`` command, the PyMeshLab filter, pictures."""

from __future__ import annotations

import numpy as np
import plyfile
import pymeshlab
import pytest

import edgelbp
import edgelbp.plugin  # noqa: F401  # binds the filters to MeshSet
from edgelbp.cli import main
from edgelbp.io import colored_ply_bytes, load_mesh
from edgelbp.locate import query_radii
from edgelbp.radius import DEFAULT_RADIUS
from edgelbp.synthetic import icosphere

RADIUS, WINDOW = 0.1, 0.25


def _colours(v: np.ndarray, inside: np.ndarray) -> np.ndarray:
    stripes = np.sin(2 * np.pi * v[:, 0] / 0.25) > 0
    checks = stripes ^ (np.sin(2 * np.pi * v[:, 1] / 0.25) > 0)
    grey = np.where(np.where(inside, checks, stripes), 40, 220).astype(np.uint8)
    return np.repeat(grey[:, None], 3, axis=1)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A sphere with a checked cap on stripes, and a checked sample sphere, as PLY files."""
    folder = tmp_path_factory.mktemp("locate")
    v, f = icosphere(5)
    cap = v[:, 2] > 0.3
    mesh = folder / "vase.ply"
    mesh.write_bytes(colored_ply_bytes(v, f, _colours(v, cap)))
    sample = folder / "sherd.ply"
    sample.write_bytes(colored_ply_bytes(v * 0.9, f, _colours(v * 0.9, np.ones(len(v), bool))))
    return folder, mesh, sample, cap


def _library(mesh_path, sample_path, radii=None, **kwargs):
    # A mesh query is described at the radius and half of it, as the CLI and plugin do.
    mesh, sample = load_mesh(mesh_path), load_mesh(sample_path)
    radii = query_radii(RADIUS) if radii is None else radii
    q = edgelbp.describe(sample.vertices, sample.faces, colors=sample.colors, radius=radii)
    assert q.radii == ((RADIUS / 2, RADIUS) if len(radii) == 2 else ())
    return edgelbp.locate(
        mesh.vertices, mesh.faces, q, colors=mesh.colors, radius=RADIUS, window=WINDOW, **kwargs
    )


def test_cli_writes_distance_and_region(files, capsys):
    folder, mesh, sample, cap = files
    out = folder / "located.ply"
    args = ["locate", str(mesh), "--query", str(sample), "-o", str(out)]
    assert main([*args, "--radius", str(RADIUS), "--window", str(WINDOW)]) == 0
    assert "vertices in the region (minimum cut, beta 3, cut)" in capsys.readouterr().out
    vertex = plyfile.PlyData.read(str(out))["vertex"]
    expected = _library(mesh, sample)
    np.testing.assert_allclose(vertex["edgelbp_distance"], expected.distance, rtol=1e-6)
    np.testing.assert_array_equal(vertex["edgelbp_region"] == 1, expected.region)
    np.testing.assert_allclose(vertex["edgelbp_score"], expected.score, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(vertex["quality"], vertex["edgelbp_distance"])
    iou = (expected.region & cap).sum() / (expected.region | cap).sum()
    assert iou > 0.7
    # No overwrite without --force; the file is untouched.
    before = out.read_bytes()
    assert main([*args, "--radius", str(RADIUS), "--window", "0.3"]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main([*args, "--radius", str(RADIUS), "--window", "0.3", "--force"]) == 0
    assert out.read_bytes() != before


def test_cli_rules_and_fixed_threshold(files, capsys):
    folder, mesh, sample, cap = files
    base = ["locate", str(mesh), "--query", str(sample), "--radius", str(RADIUS), "-w", str(WINDOW)]
    for extra, kwargs, rule in (
        (["--rule", "otsu"], {"rule": "otsu"}, "otsu"),
        (["--threshold", "0.3"], {"threshold": 0.3}, "fixed"),
        (["--rule", "background"], {"rule": "background"}, "background"),
        (["--rule", "cut"], {"rule": "cut"}, "cut"),
    ):
        out = folder / f"{rule}.ply"
        assert main([*base, "-o", str(out), *extra]) == 0
        assert f", {rule})" in capsys.readouterr().out
        data = plyfile.PlyData.read(str(out))
        expected = _library(mesh, sample, **kwargs)
        assert expected.threshold_rule == rule
        np.testing.assert_array_equal(data["vertex"]["edgelbp_region"] == 1, expected.region)
        assert f"({rule})" in " ".join(data.comments)
    # The fixed threshold is a distance cut, the default (cut) region is not.
    fixed = _library(mesh, sample, threshold=0.3)
    np.testing.assert_array_equal(fixed.region, fixed.distance <= 0.3)
    assert not np.array_equal(fixed.region, _library(mesh, sample).region)
    assert main([*base, "-o", str(folder / "never.ply"), "--rule", "kmeans"]) == 2
    assert "--rule" in capsys.readouterr().err and not (folder / "never.ply").exists()


def test_cli_descriptor_query_and_bad_queries(files, capsys):
    folder, mesh, sample, _ = files
    s = load_mesh(sample)
    npz = folder / "q.npz"
    edgelbp.describe(s.vertices, s.faces, colors=s.colors, radius=RADIUS).save(npz)
    out = folder / "from_npz.ply"
    # --radius defaults to the descriptor's
    assert main(["locate", str(mesh), "-q", str(npz), "-o", str(out), "-w", str(WINDOW)]) == 0
    capsys.readouterr()
    vertex = plyfile.PlyData.read(str(out))["vertex"]
    one = _library(mesh, sample, radii=[RADIUS])  # the descriptor's one radius
    np.testing.assert_array_equal(vertex["edgelbp_region"] == 1, one.region)
    bad = folder / "bad.npz"
    bad.write_bytes(b"not an archive")
    cases = [
        (["-q", str(npz), "--rings", "4"], "rings=5"),
        (["-q", str(npz), "--codes", "riu2"], "codes='sum' but --codes riu2"),
        (["-q", str(npz), "--radius", "0.2"], "radius"),
        (["-q", str(bad)], "not a descriptor"),
        (["-q", str(folder / "missing.ply"), "--radius", "0.1"], "does not exist"),
    ]
    for extra, message in cases:
        target = folder / "never.ply"
        code = main(["locate", str(mesh), "-o", str(target), "-w", str(WINDOW), *extra])
        err = capsys.readouterr().err
        assert code == 2, extra
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert not target.exists()
    # A mesh query without --radius is described at the one default radius (4% of the
    # searched mesh's diagonal), as the library does.
    out = folder / "default_radius.ply"
    assert main(["locate", str(mesh), "-q", str(sample), "-o", str(out), "-w", str(WINDOW)]) == 0
    capsys.readouterr()
    expected = DEFAULT_RADIUS.resolve(load_mesh(mesh).vertices)
    comments = " ".join(plyfile.PlyData.read(str(out)).comments)
    assert f"radius {expected:.6g} window" in comments, comments


def test_plugin_filter_on_a_real_meshset(files):
    _, mesh, sample, _ = files
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(sample))
    ms.load_new_mesh(str(mesh))
    out = ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(
        query=0, window=pymeshlab.PureValue(WINDOW), radius=pymeshlab.PureValue(RADIUS)
    )
    expected = _library(mesh, sample)
    m = ms.current_mesh()
    assert m.id() == 1
    np.testing.assert_allclose(m.vertex_scalar_array(), expected.distance, rtol=1e-6)
    region = m.vertex_custom_scalar_attribute_array("edgelbp_pattern_region") == 1
    np.testing.assert_array_equal(region, expected.region)
    assert out["n_region"] == int(expected.region.sum())
    assert out["threshold"] == pytest.approx(expected.threshold, rel=1e-6)
    assert out["threshold_rule"] == "cut" and out["n_undefined"] == 0
    old = ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(
        query=0, window=pymeshlab.PureValue(WINDOW), radius=pymeshlab.PureValue(RADIUS),
        rule="otsu",
    )  # fmt: skip
    assert old["threshold_rule"] == "otsu"
    assert old["threshold"] == pytest.approx(_library(mesh, sample, rule="otsu").threshold)
    two = ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(
        query=0, window=pymeshlab.PureValue(WINDOW), radius=pymeshlab.PureValue(RADIUS),
        rule="background",
    )  # fmt: skip
    expected = _library(mesh, sample, rule="background")
    region = ms.current_mesh().vertex_custom_scalar_attribute_array("edgelbp_pattern_region")
    assert two["threshold_rule"] == "background"
    assert two["n_region"] == int(expected.region.sum())
    np.testing.assert_array_equal(region == 1, expected.region)
    assert not np.array_equal(expected.region, _library(mesh, sample).region)
    with pytest.raises(pymeshlab.PyMeshLabException, match="query mesh id 5"):
        ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=5)
    other = edgelbp.describe(*icosphere(3), h=np.arange(642.0), radius=RADIUS, rings=4)
    with pytest.raises(pymeshlab.PyMeshLabException, match="rings=4"):
        ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(
            query=other, radius=pymeshlab.PureValue(RADIUS)
        )


def test_picture_shows_the_region_where_it_is(files, tmp_path):
    from edgelbp.viz.locate import REGION_COLOR, render_locate

    _, mesh, sample, cap = files
    res = _library(mesh, sample)
    m = load_mesh(mesh)
    top = {"direction": (0.0, 0.0, -1.0), "up": (0.0, 1.0, 0.0)}  # looking down at the cap
    picture = render_locate(
        m.vertices, m.faces, res.distance, res.region, truth=cap, panel_size=(200, 200),
        shading="unlit", **top,
    )  # fmt: skip
    assert picture.size == (600, 224)
    orange = np.all(
        np.abs(picture.image.astype(int) - np.rint(np.array(REGION_COLOR) * 255)) <= 2, axis=2
    )
    region_panel, truth_panel = orange[:, 200:400], orange[:, 400:]
    assert truth_panel.sum() > 0.3 * 200 * 200  # the cap fills the view from above
    assert region_panel.sum() > 0.6 * truth_panel.sum()
    assert orange[:, :200].sum() == 0  # the distance panel has no region colour
    path = picture.save(tmp_path / "where.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_view_command_renders_the_locate_picture(files, tmp_path, capsys):
    _, mesh, sample, _ = files
    out = tmp_path / "view.png"
    argv = ["view", str(mesh), "--picture", "locate", "--query", str(sample)]
    argv += ["--radius", str(RADIUS), "--window", str(WINDOW), "--png", str(out)]
    argv += ["--size", "600x224"]
    assert main(argv) == 0, capsys.readouterr().err
    from PIL import Image

    assert Image.open(out).size == (600, 224)
    assert main(["view", str(mesh), "--picture", "locate", "--png", str(tmp_path / "x.png")]) == 2
    assert "--query" in capsys.readouterr().err


def test_cli_riu2_codes_for_a_sample_mesh_and_a_descriptor(files, capsys):
    folder, mesh, sample, _ = files
    s, m = load_mesh(sample), load_mesh(mesh)
    q = edgelbp.describe(
        s.vertices, s.faces, colors=s.colors, radius=query_radii(RADIUS), codes="riu2"
    )
    expected = edgelbp.locate(m.vertices, m.faces, q, colors=m.colors, radius=RADIUS, window=WINDOW)
    npz = folder / "riu2.npz"
    q.save(npz)
    base = ["locate", str(mesh), "-w", str(WINDOW), "--codes", "riu2"]
    for query in (str(sample), str(npz)):
        out = folder / "riu2.ply"
        assert main([*base, "-q", query, "-o", str(out), "--radius", str(RADIUS), "--force"]) == 0
        capsys.readouterr()
        vertex = plyfile.PlyData.read(str(out))["vertex"]
        np.testing.assert_allclose(vertex["edgelbp_distance"], expected.distance, rtol=1e-6)
        np.testing.assert_array_equal(vertex["edgelbp_region"] == 1, expected.region)
    assert not np.array_equal(expected.distance, _library(mesh, sample).distance)
    target = folder / "never.ply"
    assert main(["locate", str(mesh), "-q", str(npz), "-o", str(target), "-w", str(WINDOW)]) == 2
    assert "pass --codes riu2" in capsys.readouterr().err and not target.exists()

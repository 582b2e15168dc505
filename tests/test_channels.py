"""Three-channel (CIE L*a*b*) descriptors and several radii, on real meshes.

The vertex-coloured airplane that ships with PyMeshLab, generated isoluminant patterns, and the
files the library, the CLI and the plugin write.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import plyfile
import pymeshlab
import pytest
from skimage.color import rgb2lab
from test_cli import edgelbp as run_cli

import edgelbp.plugin  # noqa: F401  (registers the filters)
from edgelbp import describe
from edgelbp.descriptor import Descriptor
from edgelbp.distances import distance, distance_matrix
from edgelbp.errors import IncompatibleDescriptorsError, ParameterError, SignalError
from edgelbp.io import compute_codes, load_codes, load_mesh, save_codes_ply
from edgelbp.signals import compute_channels, compute_signal, lab, lightness
from edgelbp.synthetic import icosphere, isoluminant_colours, lab_to_srgb

AIRPLANE = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "colored_airplane.ply"


@pytest.fixture(scope="module")
def airplane():
    mesh = load_mesh(AIRPLANE)
    assert mesh.colors is not None and len(np.unique(mesh.colors, axis=0)) > 10
    return mesh


@pytest.fixture(scope="module")
def radius(airplane):
    return 0.04 * float(np.linalg.norm(np.ptp(airplane.vertices, axis=0)))


@pytest.fixture(scope="module")
def lab_descriptor(airplane, radius):
    return describe(airplane.vertices, airplane.faces, airplane.colors, radius=radius, signal="lab")


def test_lab_matches_scikit_image_and_keeps_lightness():
    rng = np.random.default_rng(0)
    colors = rng.uniform(0.0, 1.0, (2000, 3))
    ours = lab(colors)
    assert ours.shape == (2000, 3)
    np.testing.assert_array_equal(ours[:, 0], lightness(colors))  # the same conversion path
    bright = colors.min(axis=1) > 0.1  # scikit-image rounds the CIE constants near black
    np.testing.assert_allclose(ours[bright], rgb2lab(colors[None])[0][bright], atol=1e-9)
    np.testing.assert_allclose(ours, rgb2lab(colors[None])[0], atol=5e-4)
    np.testing.assert_allclose(lab_to_srgb(ours), colors, atol=1e-9)  # the generator's inverse


def test_lab_signal_needs_colours_and_is_not_one_scalar():
    v, f = icosphere(2)
    with pytest.raises(SignalError, match="needs per-vertex colours"):
        compute_channels("lab", v, f)
    with pytest.raises(SignalError, match="3 channels"):
        compute_signal("lab", v, f, colors=np.full((len(v), 3), 0.5))
    assert compute_channels("lightness", v, f, colors=np.full((len(v), 3), 0.5)).shape == (
        len(v),
        1,
    )


def test_lab_descriptor_shape_and_channels(airplane, radius, lab_descriptor):
    d = lab_descriptor
    assert d.channels == ("L", "a", "b") and d.signal == "lab" and d.radii == ()
    assert d.matrix.shape == (15, 16) and d.histograms.shape == (3, 1, 5, 16)
    np.testing.assert_allclose(d.matrix.sum(axis=1), 1.0)
    assert d.row_labels[:2] == ["L_ring1", "L_ring2"] and d.row_labels[-1] == "b_ring5"
    # Channel L is the lightness descriptor exactly.
    light = describe(airplane.vertices, airplane.faces, airplane.colors, radius=radius)
    np.testing.assert_array_equal(d.histograms[0, 0], light.matrix)
    assert d.n_admissible == light.n_admissible
    # a* and b* see something else than L*.
    assert not np.array_equal(d.histograms[1, 0], light.matrix)
    with pytest.raises(ValueError):
        d.histograms[0, 0, 0, 0] = 1.0  # read-only like the matrix


def test_lab_save_load_and_old_version_files(tmp_path, lab_descriptor):
    path = lab_descriptor.save(tmp_path / "air.npz")
    back = Descriptor.load(path)
    assert back == lab_descriptor and back.channels == ("L", "a", "b")
    header = json.loads(np.load(path)["parameters"][()])
    assert header["version"] == 2 and header["channels"] == ["L", "a", "b"]
    # A one-channel descriptor is still written as version 1, without the new keys.
    one = Descriptor(
        matrix=lab_descriptor.histograms[0, 0],
        n_admissible=lab_descriptor.n_admissible,
        n_vertices=lab_descriptor.n_vertices,
        radius=lab_descriptor.radius,
        rings=5,
        samples=15,
        signal="lightness",
        hole_tolerance=0.5,
    )
    one_header = json.loads(np.load(one.save(tmp_path / "one.npz"))["parameters"][()])
    assert one_header["version"] == 1
    assert not {"channels", "radii"} & one_header.keys()
    assert Descriptor.from_dict(json.loads(json.dumps(lab_descriptor.to_dict()))) == back


def test_lab_distances_compare_channels_and_refuse_mismatches(airplane, radius, lab_descriptor):
    rng = np.random.default_rng(3)
    hue_shifted = np.clip(airplane.colors[:, [1, 2, 0]] + rng.normal(0, 0.02, (1, 3)), 0, 1)
    other = describe(airplane.vertices, airplane.faces, hue_shifted, radius=radius, signal="lab")
    d = distance(lab_descriptor, other)
    # The rows are one distribution: the Hellinger distance over all 15 rows.
    bc = np.sqrt(lab_descriptor.matrix * other.matrix).sum() / 15
    assert d == pytest.approx(np.sqrt(1 - bc), abs=1e-12) and d > 0
    per_channel = [
        distance(lab_descriptor.histograms[c, 0], other.histograms[c, 0]) for c in range(3)
    ]
    assert d == pytest.approx(np.sqrt(np.mean(np.square(per_channel))), abs=1e-12)
    m = distance_matrix([lab_descriptor, other], "emd")
    assert m[0, 1] == pytest.approx(distance(lab_descriptor, other, "emd"))
    light = describe(airplane.vertices, airplane.faces, airplane.colors, radius=radius)
    with pytest.raises(IncompatibleDescriptorsError, match="differ in channels"):
        distance(lab_descriptor, relabel(lab_descriptor, channels=("X", "Y", "Z")))
    with pytest.raises(IncompatibleDescriptorsError, match="differ in channels"):
        distance(lab_descriptor, light)
    with pytest.raises(IncompatibleDescriptorsError, match=r"descriptors\[1\].*channels"):
        distance_matrix([lab_descriptor, relabel(lab_descriptor, channels=("X", "Y", "Z"))])


def relabel(d: Descriptor, **changes) -> Descriptor:
    return Descriptor(**{"matrix": d.matrix, **d.parameters, **changes})


def test_isoluminant_patterns_are_invisible_to_lightness_only():
    v, f = icosphere(4)
    rng = np.random.default_rng(1)
    colors = isoluminant_colours(v, "stripes", period=0.8, rng=rng, noise=0.0)
    assert np.ptp(lightness(colors)) < 1e-9  # constant L* up to rounding
    ab = lab(colors)[:, 1:]
    assert np.hypot(*ab.T).min() > 14 and len(np.unique(np.round(ab, 6), axis=0)) == 2
    stripes, stripes_too, dots = (
        describe(v, f, isoluminant_colours(v, p, period=0.8, rng=rng), radius=0.3, signal="lab")
        for p in ("stripes", "stripes", "dots")
    )

    def d_ab(x, y):
        return distance(x.histograms[1:, 0].reshape(10, 16), y.histograms[1:, 0].reshape(10, 16))

    def d_l(x, y):
        return distance(x.histograms[0, 0], y.histograms[0, 0])

    # a* and b* tell stripes from dots; L* (noise) does not.
    assert d_ab(stripes, stripes_too) < 0.5 * min(d_ab(stripes, dots), d_ab(stripes_too, dots))
    assert d_l(stripes, dots) < 1.5 * d_l(stripes, stripes_too)


def test_multi_radius_is_the_stack_of_single_radius_descriptors(airplane, radius):
    radii = [radius / 2, radius]
    multi = describe(airplane.vertices, airplane.faces, airplane.colors, radius=radii[::-1])
    singles = [
        describe(airplane.vertices, airplane.faces, airplane.colors, radius=r) for r in radii
    ]
    assert multi.radii == tuple(radii) and multi.radius == radius
    assert multi.matrix.shape == (10, 16) and multi.histograms.shape == (1, 2, 5, 16)
    np.testing.assert_array_equal(multi.matrix, np.vstack([s.matrix for s in singles]))
    assert multi.n_admissible == min(s.n_admissible for s in singles)
    assert multi.row_labels[5] == "r2_ring1"
    # Round trip, and a mismatch of radii (their proportions) names the parameter.
    assert Descriptor.from_dict(multi.to_dict()) == multi
    other = describe(
        airplane.vertices, airplane.faces, airplane.colors, radius=[radius / 4, radius]
    )
    with pytest.raises(IncompatibleDescriptorsError, match="differ in radii"):
        distance(multi, other)
    # The same proportions on a scaled copy are comparable (a '2%,4%' collection).
    scaled = describe(
        2 * airplane.vertices, airplane.faces, airplane.colors, radius=[radius, 2 * radius]
    )
    assert distance(multi, scaled) < 0.05
    lab_multi = describe(
        airplane.vertices, airplane.faces, airplane.colors, radius=radii, signal="lab"
    )
    assert lab_multi.histograms.shape == (3, 2, 5, 16)
    assert lab_multi.row_labels[5] == "L_r2_ring1" and lab_multi.row_labels[-1] == "b_r2_ring5"
    for bad in ([radius, radius], [], [radius, -1.0]):
        with pytest.raises(ParameterError, match="radius"):
            describe(airplane.vertices, airplane.faces, airplane.colors, radius=bad)
    with pytest.raises(ParameterError, match="largest of the radii"):
        Descriptor(**{**multi.parameters, "matrix": multi.matrix, "radius": radius / 2})


def test_codes_ply_has_a_property_per_channel_and_ring(tmp_path, airplane, radius):
    codes = compute_codes(airplane, radius=[radius / 2, radius], signal="lab", codes="riu2")
    d = codes.descriptor
    assert d.mapping == "riu2" and d.channels == ("L", "a", "b") and len(d.radii) == 2
    assert codes.result.values.shape == (airplane.n_vertices, 30)
    out = save_codes_ply(tmp_path / "air.ply", airplane, codes.result, labels=d.row_labels)
    names = plyfile.PlyData.read(str(out))["vertex"].data.dtype.names
    expected = [f"edgelbp_{label}" for label in d.row_labels]
    assert [n for n in names if n.startswith("edgelbp_") and "ring" in n] == expected
    back = load_codes(out)
    assert back.labels == tuple(d.row_labels)
    np.testing.assert_array_equal(back.values, codes.result.values)
    np.testing.assert_array_equal(back.admissible, codes.result.admissible)
    # Admissible in the stacked result = admissible at both radii.
    single = compute_codes(airplane, radius=radius)
    assert not (codes.result.admissible & ~single.result.admissible).any()
    # The one-channel export keeps its names.
    plain = save_codes_ply(tmp_path / "plain.ply", airplane, single.result)
    plain_names = plyfile.PlyData.read(str(plain))["vertex"].data.dtype.names
    assert [n for n in plain_names if "ring" in n] == [f"edgelbp_ring{k}" for k in range(1, 6)]
    assert load_codes(plain).labels == tuple(f"ring{k}" for k in range(1, 6))
    with pytest.raises(ParameterError, match="labels must be 30 distinct names"):
        save_codes_ply(tmp_path / "bad.ply", airplane, codes.result, labels=["x"])
    # A MeshSet gets the attributes back under the same names.
    ms = pymeshlab.MeshSet()
    load_codes(out, ms)
    got = ms.current_mesh().vertex_custom_scalar_attribute_array("edgelbp_b_r2_ring5")
    np.testing.assert_array_equal(got, codes.result.values[:, -1])


def test_cli_codes_and_describe_with_lab_riu2_and_two_radii(tmp_path, airplane):
    out = tmp_path / "air_codes.ply"
    proc = run_cli(
        "codes", AIRPLANE, "-o", out, "--signal", "lab", "--codes", "riu2", "--radius", "2%,4%"
    )
    assert proc.returncode == 0, proc.stderr
    assert "quality = L r2 ring 5" in proc.stdout
    back = load_codes(out)
    expected = compute_codes(airplane, radius="2%,4%", signal="lab", codes="riu2")
    np.testing.assert_array_equal(back.values, expected.result.values)
    assert back.labels == tuple(expected.descriptor.row_labels)
    assert back.quality is not None
    np.testing.assert_array_equal(back.quality, expected.result.values[:, 9])
    npz = tmp_path / "air.npz"
    proc = run_cli(
        "describe", AIRPLANE, "-o", npz, "--signal", "lab", "--codes", "riu2", "--radius", "2%,4%"
    )
    assert proc.returncode == 0, proc.stderr
    stored = np.load(npz)["edgelbp"]
    np.testing.assert_array_equal(stored[0], expected.descriptor.matrix)
    bad = run_cli("codes", AIRPLANE, "-o", tmp_path / "x.ply", "--radius", "2%,-4%")
    assert bad.returncode != 0 and "Traceback" not in bad.stderr and "radius" in bad.stderr
    assert not (tmp_path / "x.ply").exists()
    wrong = run_cli("codes", AIRPLANE, "-o", tmp_path / "y.ply", "--codes", "ordered")
    assert wrong.returncode == 2 and "invalid choice" in wrong.stderr


def test_plugin_filters_take_lab_codes_and_scales(airplane):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(AIRPLANE))
    out = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(4.0), signal="lab", codes="riu2"
    )
    ref = compute_codes(airplane, radius="4%", signal="lab", codes="riu2")
    np.testing.assert_array_equal(out["descriptor"], ref.descriptor.matrix)
    assert out["codes"] == "riu2" and out["descriptor"].shape == (15, 17)
    mesh = ms.current_mesh()
    for k, label in enumerate(ref.descriptor.row_labels):
        got = mesh.vertex_custom_scalar_attribute_array(f"edgelbp_{label}")
        np.testing.assert_array_equal(got, ref.result.values[:, k])
    np.testing.assert_array_equal(mesh.vertex_scalar_array(), ref.result.values[:, 4])  # L ring 5
    painted = ms.compute_color_by_edgelbp_per_vertex()  # shows L*'s codes
    assert painted["colored"] == int((ref.result.values[:, 4] >= 0).sum()) > 0
    # A one-channel run afterwards marks the channel attributes stale (-1).
    ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(4.0))
    assert (ms.current_mesh().vertex_custom_scalar_attribute_array("edgelbp_a_ring1") == -1).all()
    ms.load_new_mesh(str(AIRPLANE))
    dm = ms.get_edgelbp_distance_matrix(
        radius=pymeshlab.PercentageValue(4.0), signal="lab", codes="riu2", scales=2
    )
    two = compute_codes(airplane, radius=["2%", "4%"], signal="lab", codes="riu2").descriptor
    np.testing.assert_array_equal(dm["descriptors"][1], two.matrix)
    # Mesh 0 now carries the codes' colours, mesh 1 the airplane's own.
    assert dm["scales"] == 2 and dm["distance_matrix"][0, 1] > 0.1
    with pytest.raises(pymeshlab.PyMeshLabException, match="scales must be an integer"):
        ms.get_edgelbp_distance_matrix(scales=0)

"""Tests of edgelbp.signals: colour signals, curvature signals, dispatch and its errors."""

import numpy as np
import pytest

from edgelbp.errors import MeshError, SignalError
from edgelbp.signals import (
    SIGNALS,
    compute_signal,
    gaussian_curvature,
    gray,
    lightness,
    mean_curvature,
    shape_index,
)
from edgelbp.synthetic import cylinder, grid_mesh, icosphere

# Reference L* values (CIE 15, sRGB D65), e.g. from Bruce Lindbloom's calculator.
KNOWN_LSTAR = [
    ((1.0, 1.0, 1.0), 100.0),
    ((0.0, 0.0, 0.0), 0.0),
    ((0.5, 0.5, 0.5), 53.389),
    ((1.0, 0.0, 0.0), 53.241),
    ((0.0, 1.0, 0.0), 87.735),
    ((0.0, 0.0, 1.0), 32.297),
]


@pytest.mark.parametrize(("rgb", "expected"), KNOWN_LSTAR)
def test_lightness_of_known_colours(rgb, expected):
    assert lightness(np.array([rgb]))[0] == pytest.approx(expected, abs=2e-3)


def test_lightness_near_black_uses_the_linear_segment():
    # 1/255 is below the sRGB knee (0.04045) and Y below (6/29)^3: L* = 903.3 * (c / 12.92)
    c = 1.0 / 255.0
    expected = (29.0 / 3.0) ** 3 * (c / 12.92)
    assert lightness(np.array([[c, c, c]]))[0] == pytest.approx(expected, rel=1e-5)


def test_lightness_matches_scikit_image():
    from skimage.color import rgb2lab

    rgb = np.random.default_rng(1).random((500, 3))
    np.testing.assert_allclose(lightness(rgb), rgb2lab(rgb[None])[0, :, 0], atol=1e-3)


def test_uint8_and_float_colours_agree_and_alpha_is_ignored():
    rng = np.random.default_rng(2)
    c8 = rng.integers(0, 256, size=(200, 4), dtype=np.uint8)
    cf = c8[:, :3] / 255.0
    np.testing.assert_allclose(lightness(c8), lightness(cf), rtol=0, atol=1e-12)
    np.testing.assert_allclose(gray(c8), gray(cf), rtol=0, atol=1e-12)
    other_alpha = c8.copy()
    other_alpha[:, 3] = 0
    np.testing.assert_array_equal(lightness(other_alpha), lightness(c8))


def test_gray_weights():
    eye = np.eye(3)
    np.testing.assert_allclose(gray(eye), [0.21, 0.72, 0.07], atol=1e-15)
    c = np.array([[0.2, 0.4, 0.9]])
    assert gray(c)[0] == pytest.approx(0.21 * 0.2 + 0.72 * 0.4 + 0.07 * 0.9)
    assert gray(np.array([[255, 255, 255]], dtype=np.uint8))[0] == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("colors", "match"),
    [
        (np.array([[0.2, 1.5, 0.0]]), r"must lie in \[0, 1\].*clip"),
        (np.array([[200.0, 10.0, 0.0]]), r"8-bit values: divide by 255"),
        (np.array([[0.2, np.nan, 0.0]]), r"NaN or infinite.*vertex 0"),
        (np.array([[0.2, 0.3]]), r"\(n, 3\) RGB or \(n, 4\) RGBA"),
        (np.array([[300, 0, 0]]), r"8-bit values in \[0, 255\]"),
        (np.array([["a", "b", "c"]]), r"floats in \[0, 1\] or 8-bit"),
    ],
)
def test_bad_colours_raise_signal_error(colors, match):
    with pytest.raises(SignalError, match=match):
        lightness(colors)


@pytest.mark.parametrize("radius", [0.5, 2.0])
def test_mean_curvature_of_an_icosphere_is_one_over_r(radius):
    v, f = icosphere(3, radius)
    h = mean_curvature(v, f)
    np.testing.assert_allclose(h, 1.0 / radius, rtol=0.01)  # every vertex
    np.testing.assert_allclose(gaussian_curvature(v, f), 1.0 / radius**2, rtol=0.02)


def test_mean_curvature_changes_sign_with_orientation():
    v, f = icosphere(2, 1.0)
    np.testing.assert_allclose(mean_curvature(v, f[:, ::-1]), -mean_curvature(v, f))


def test_mean_curvature_of_a_plane_is_zero():
    v, f = grid_mesh(8, 9, spacing=0.3)
    np.testing.assert_allclose(mean_curvature(v, f), 0.0, atol=1e-12)


def test_shape_index_of_a_sphere_is_plus_one_outward_minus_one_inward():
    v, f = icosphere(3, 1.5)
    np.testing.assert_allclose(shape_index(v, f), 1.0, atol=0.02)
    np.testing.assert_allclose(shape_index(v, f[:, ::-1]), -1.0, atol=0.02)


def test_cylinder_curvatures():
    n_around, n_along, radius = 40, 30, 1.5
    v, f = cylinder(radius, 6.0, n_around, n_along)
    circle = np.arange(len(v)) // n_around
    interior = (circle > 0) & (circle < n_along)  # the end circles are mesh boundaries
    np.testing.assert_allclose(mean_curvature(v, f)[interior], 0.5 / radius, rtol=0.01)
    np.testing.assert_allclose(gaussian_curvature(v, f)[interior], 0.0, atol=1e-9)
    np.testing.assert_allclose(shape_index(v, f)[interior], 0.5, atol=0.01)


def test_unreferenced_vertex_gets_zero_curvature():
    v, f = icosphere(1, 1.0)
    v = np.vstack([v, [[5.0, 5.0, 5.0]]])
    assert mean_curvature(v, f)[-1] == 0.0
    assert shape_index(v, f)[-1] == 0.0


def test_compute_signal_dispatches_by_name():
    v, f = icosphere(1, 1.0)
    rng = np.random.default_rng(3)
    colors = rng.random((len(v), 3))
    quality = rng.random(len(v))
    np.testing.assert_array_equal(compute_signal("lightness", v, f, colors), lightness(colors))
    np.testing.assert_array_equal(compute_signal("gray", v, f, colors=colors), gray(colors))
    np.testing.assert_array_equal(compute_signal("quality", v, f, quality=quality), quality)
    np.testing.assert_array_equal(compute_signal("mean_curvature", v, f), mean_curvature(v, f))
    np.testing.assert_array_equal(compute_signal("shape_index", v, f), shape_index(v, f))
    h = compute_signal(np.arange(len(v)), v, f)
    assert h.dtype == np.float64
    np.testing.assert_array_equal(h, np.arange(len(v)))
    assert set(SIGNALS) == {
        "lightness",
        "gray",
        "quality",
        "mean_curvature",
        "shape_index",
        "relief",
    }


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"signal": "lightness"}, SignalError, r"needs per-vertex colours.*signal='quality'"),
        ({"signal": "gray"}, SignalError, r"'gray' needs per-vertex colours"),
        ({"signal": "quality"}, SignalError, r"needs a per-vertex quality.*quality="),
        ({"signal": "curvature"}, SignalError, r"unknown signal 'curvature': use one of"),
        ({"signal": np.zeros(5)}, SignalError, r"has 5 values but the mesh has 12 vertices"),
        ({"signal": np.zeros((12, 3))}, SignalError, r"1-D array.*colors="),
        ({"signal": np.full(12, np.inf)}, SignalError, r"12 NaN or infinite.*vertex 0"),
        (
            {"signal": "lightness", "colors": np.zeros((11, 3))},
            SignalError,
            r"11 colours but the mesh has 12 vertices",
        ),
        (
            {"signal": "quality", "quality": np.r_[np.zeros(11), np.nan]},
            SignalError,
            r"quality contains 1 NaN.*vertex 11",
        ),
    ],
)
def test_compute_signal_errors(kwargs, error, match):
    v, f = icosphere(0, 1.0)
    signal = kwargs.pop("signal")
    with pytest.raises(error, match=match):
        compute_signal(signal, v, f, **kwargs)


def test_compute_signal_rejects_a_bad_mesh():
    with pytest.raises(MeshError, match=r"\(n, 3\)"):
        compute_signal("gray", np.zeros((4, 2)), np.zeros((0, 3), int), colors=np.zeros((4, 3)))
    v, f = icosphere(0, 1.0)
    with pytest.raises(MeshError, match="face indices must lie"):
        mean_curvature(v, f + 1)

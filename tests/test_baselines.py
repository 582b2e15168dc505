"""Hist1, Hist2 and the common describe-then-compare interface of every method."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp.baselines.histograms import hist1, hist2, lightness_histogram
from edgelbp.distances import distance
from edgelbp.errors import ParameterError, SignalError
from edgelbp.methods import METHODS, feature_distance_matrix, get_method, method_names
from edgelbp.synthetic import icosphere


def _grey(levels) -> np.ndarray:
    g = np.asarray(levels, dtype=np.uint8)
    return np.repeat(g[:, None], 3, axis=1)


def test_hist2_fixed_range_by_hand():
    # L* of sRGB black, mid-grey 119 (L* ~ 50.0) and white: bins 0, 8 and 15 of [0, 100] / 16.
    colors = _grey([0, 0, 119, 255])
    h = hist2(colors)
    assert h.shape == (1, 16)
    expected = np.zeros(16)
    expected[[0, 8, 15]] = [0.5, 0.25, 0.25]
    assert h[0] == pytest.approx(expected)


def test_hist1_uses_the_mesh_range():
    # Two grey levels only: Hist1 puts them in its first and last bins whatever they are;
    # Hist2 keeps them where their L* falls.
    colors = _grey([60, 60, 60, 180])
    h1, h2 = hist1(colors)[0], hist2(colors)[0]
    assert h1[0] == pytest.approx(0.75) and h1[15] == pytest.approx(0.25)
    assert h2[0] == 0.0 and h2[15] == 0.0
    assert h2.sum() == pytest.approx(1.0)
    # Scaling the grey levels moves Hist2 but not Hist1.
    assert np.array_equal(hist1(_grey([100, 100, 100, 200])), hist1(colors))
    assert not np.array_equal(hist2(_grey([100, 100, 100, 200])), hist2(colors))
    # A single lightness: everything in bin 0.
    assert hist1(_grey([90, 90, 90]))[0, 0] == 1.0


def test_black_and_white_histograms_coincide():
    colors = _grey([0, 255, 255, 0, 0])
    assert np.array_equal(hist1(colors), hist2(colors))


def test_lightness_histogram_errors():
    with pytest.raises(ParameterError, match="bins"):
        lightness_histogram([1.0, 2.0], bins=1)
    with pytest.raises(SignalError, match="NaN"):
        lightness_histogram([1.0, np.nan])
    with pytest.raises(SignalError):
        hist1(np.full((3, 3), 2.0))  # floats outside [0, 1]


@pytest.fixture(scope="module")
def coloured_spheres():
    v, f = icosphere(3)
    stripes = np.where(np.sin(v[:, 2] * 12) > 0, 255, 0).astype(np.uint8)
    dots = np.where(np.cos(v[:, 0] * 9) * np.cos(v[:, 1] * 9) > 0.5, 0, 255).astype(np.uint8)
    stripes2 = np.where(np.sin(v[:, 0] * 12 + 0.3) > 0, 255, 0).astype(np.uint8)
    return v, f, [np.repeat(c[:, None], 3, axis=1) for c in (stripes, dots, stripes2)]


def test_registry():
    assert method_names() == ("edgelbp", "meshlbp", "hist1", "hist2")
    assert get_method("MeshLBP") is METHODS["meshlbp"]
    assert METHODS["meshlbp"].defaults == {"rings": 7, "samples": 12}
    with pytest.raises(ParameterError, match="unknown method"):
        get_method("sift")


@pytest.mark.parametrize("name", ["edgelbp", "meshlbp", "hist1", "hist2"])
def test_every_method_describes_and_compares(coloured_spheres, name):
    v, f, colours = coloured_spheres
    method = get_method(name)
    params = {"radius": 0.25} if name == "edgelbp" else {}
    feats = [method.describe(v, f, c, params) for c in colours]
    shapes = {"edgelbp": (5, 16), "meshlbp": (7, 13), "hist1": (1, 16), "hist2": (1, 16)}
    assert feats[0].shape == shapes[name]
    assert np.allclose(feats[0].sum(axis=1), 1.0)
    d = method.distance_matrix(feats)
    assert d.shape == (3, 3)
    assert np.allclose(np.diag(d), 0.0) and np.allclose(d, d.T)
    assert d[0, 1] > 0
    assert method.distance(feats[0], feats[1]) == pytest.approx(d[0, 1])
    assert feature_distance_matrix(np.stack(feats)) == pytest.approx(d)
    # Same colours on the same mesh: identical features.
    assert np.array_equal(method.describe(v, f, colours[0], params), feats[0])


def test_edgelbp_method_wraps_describe(coloured_spheres):
    from edgelbp.descriptor import describe

    v, f, colours = coloured_spheres
    got = get_method("edgelbp").describe(v, f, colours[0], {"radius": 0.25, "samples": 12})
    assert np.array_equal(got, describe(v, f, colours[0], radius=0.25, samples=12).matrix)
    with pytest.raises(ParameterError, match="radius"):
        get_method("edgelbp").describe(v, f, colours[0])


def test_local_methods_separate_patterns_histograms_do_not(coloured_spheres):
    # Stripes along z and along x (same proportions, other orientation) against dots: the
    # LBP methods find the two stripes closer than stripes and dots.
    v, f, colours = coloured_spheres
    for name, params in (("edgelbp", {"radius": 0.25}), ("meshlbp", {})):
        m = get_method(name)
        a, b, c = (m.describe(v, f, x, params) for x in (colours[0], colours[2], colours[1]))
        assert distance(a, b) < distance(a, c), name


def test_methods_need_colours(coloured_spheres):
    v, f, _ = coloured_spheres
    for name in ("meshlbp", "hist1", "hist2"):
        with pytest.raises(SignalError, match="colours"):
            get_method(name).describe(v, f, None)

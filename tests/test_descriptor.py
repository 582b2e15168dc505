"""Tests of edgelbp.descriptor (histograms, Descriptor, describe) and edgelbp._files."""

import dataclasses
import json
import os

import numpy as np
import pytest

from edgelbp._files import atomic_save_npz, atomic_write_bytes, atomic_writer
from edgelbp.descriptor import Descriptor, describe, histogram_matrix
from edgelbp.errors import (
    EdgeLBPError,
    MeshError,
    NoAdmissibleVertexError,
    ParameterError,
    SignalError,
)
from edgelbp.signals import lightness
from edgelbp.synthetic import grid_mesh


def make_descriptor(seed=0, shape=(3, 4), **overrides):
    """A valid descriptor with ``shape = (rings, samples)``; ``overrides`` replace fields."""
    rings, samples = shape
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 9, size=(rings, samples + 1)) + 1
    fields = {
        "matrix": counts / counts.sum(axis=1, keepdims=True),
        "n_admissible": 90,
        "n_vertices": 100,
        "radius": 0.1 + seed / 7.0,
        "rings": rings,
        "samples": samples,
        "signal": "lightness",
        "hole_tolerance": 0.5,
        "name": f"mesh{seed}",
    }
    fields.update(overrides)
    return Descriptor(**fields)


# ---------------------------------------------------------------------------------------------
# histogram_matrix
# ---------------------------------------------------------------------------------------------


def test_histogram_matrix_matches_a_hand_count():
    values = np.array([[0, 3], [1, 3], [1, 2], [-1, -1], [3, 0]], dtype=np.int16)
    admissible = np.array([True, True, True, False, True])
    d = histogram_matrix(values, admissible, samples=3)
    expected = np.array([[1, 2, 0, 1], [1, 0, 1, 2]]) / 4.0
    np.testing.assert_array_equal(d, expected)
    np.testing.assert_allclose(d.sum(axis=1), 1.0)


def test_histogram_matrix_rows_sum_to_one_on_random_values():
    rng = np.random.default_rng(4)
    values = rng.integers(0, 16, size=(1000, 5))
    admissible = rng.random(1000) < 0.7
    d = histogram_matrix(values, admissible, 15)
    assert d.shape == (5, 16)
    np.testing.assert_allclose(d.sum(axis=1), 1.0, atol=1e-12)
    k, m = 2, 7
    assert d[k, m] == np.count_nonzero(values[admissible, k] == m) / admissible.sum()


def test_histogram_matrix_errors():
    values = np.zeros((3, 2), dtype=np.int16)
    with pytest.raises(NoAdmissibleVertexError, match="radius is too large.*smaller radius"):
        histogram_matrix(values, np.zeros(3, bool), 15)
    with pytest.raises(ParameterError, match=r"must lie in 0\.\.3"):
        histogram_matrix(values + 4, np.ones(3, bool), 3)
    with pytest.raises(ParameterError, match=r"boolean array of shape \(3,\)"):
        histogram_matrix(values, np.ones(4, bool), 3)
    with pytest.raises(ParameterError, match="samples must be an integer >= 3"):
        histogram_matrix(values, np.ones(3, bool), 2)


# ---------------------------------------------------------------------------------------------
# Descriptor
# ---------------------------------------------------------------------------------------------


def test_descriptor_is_immutable_and_compares_by_value():
    d = make_descriptor()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.radius = 2.0
    with pytest.raises(ValueError, match="read-only"):
        d.matrix[0, 0] = 1.0
    assert d == make_descriptor()
    assert d != make_descriptor(name="other")
    assert d != make_descriptor(seed=1)


def test_descriptor_copies_its_matrix():
    m = np.full((2, 4), 0.25)
    d = make_descriptor(shape=(2, 3), matrix=m)
    m[0, 0] = 0.0
    assert d.matrix[0, 0] == 0.25


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"matrix": np.full((3, 4), 0.25)}, r"shape \(rings, samples \+ 1\) = \(3, 5\)"),
        ({"matrix": np.full((3, 5), 0.3)}, "must sum to 1"),
        ({"matrix": np.array([[2.0, -1, 0, 0, 0]] * 3)}, "non-negative"),
        ({"radius": -1.0}, "radius must be a positive finite length"),
        ({"radius": float("nan")}, "radius must be a positive finite length"),
        ({"rings": 0}, "rings must be an integer >= 1"),
        ({"samples": 2.5}, "samples must be an integer >= 3"),
        ({"n_admissible": 101}, r"cannot exceed n_vertices \(100\)"),
        ({"hole_tolerance": 1.5}, r"hole_tolerance must be a fraction in \[0, 1\]"),
        ({"mapping": "ordered"}, "unknown mapping 'ordered'"),
    ],
)
def test_descriptor_validation(overrides, match):
    with pytest.raises(ParameterError, match=match):
        make_descriptor(**overrides)


def test_to_dict_is_json_and_round_trips():
    d = make_descriptor(seed=3)
    data = json.loads(json.dumps(d.to_dict()))
    assert data["rings"] == 3 and data["signal"] == "lightness" and data["mapping"] == "sum"
    assert Descriptor.from_dict(data) == d
    with pytest.raises(EdgeLBPError, match=r"missing keys \['radius'\]"):
        Descriptor.from_dict({k: v for k, v in data.items() if k != "radius"})


def test_save_load_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(5)
    matrix = rng.random((5, 16))
    matrix /= matrix.sum(axis=1, keepdims=True)
    d = Descriptor(
        matrix=matrix,
        n_admissible=4186,
        n_vertices=5051,
        radius=0.1 + 1e-17 + 1 / 3,  # a float whose repr needs all 17 digits
        rings=5,
        samples=15,
        signal="shape_index",
        hole_tolerance=0.25,
        name="bunny ünïcode",
    )
    path = tmp_path / "bunny.npz"
    assert d.save(path) == path
    assert sorted(os.listdir(tmp_path)) == ["bunny.npz"]  # no temporary file left behind
    back = Descriptor.load(path)
    assert back == d
    assert back.matrix.tobytes() == d.matrix.tobytes()
    assert back.parameters == d.parameters
    assert back.radius == d.radius
    # exactly the path given, no suffix added
    d.save(tmp_path / "plain")
    assert Descriptor.load(tmp_path / "plain") == d


def test_load_rejects_files_that_are_not_descriptors(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    with pytest.raises(EdgeLBPError, match="not a descriptor file.*Descriptor.save"):
        Descriptor.load(text)
    single = tmp_path / "array.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(EdgeLBPError, match="single .npy array"):
        Descriptor.load(single)
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.zeros(3))
    with pytest.raises(EdgeLBPError, match=r"without the members.*\['weights'\]"):
        Descriptor.load(other)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, matrix=np.zeros((2, 2)), parameters=np.array('{"format": "x"}'))
    with pytest.raises(EdgeLBPError, match="not an edgelbp descriptor"):
        Descriptor.load(foreign)
    broken = tmp_path / "broken.npz"
    header = {"format": "edgelbp.Descriptor", "version": 1, **make_descriptor().parameters}
    header["rings"] = 4  # inconsistent with the 3-row matrix
    np.savez(broken, matrix=make_descriptor().matrix, parameters=np.array(json.dumps(header)))
    with pytest.raises(EdgeLBPError, match=r"invalid descriptor.*shape"):
        Descriptor.load(broken)
    with pytest.raises(FileNotFoundError):
        Descriptor.load(tmp_path / "missing.npz")


# ---------------------------------------------------------------------------------------------
# describe (needs edgelbp.rings)
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def textured_grid():
    v, f = grid_mesh(24, 24, spacing=1.0)
    rng = np.random.default_rng(6)
    colors = rng.integers(0, 256, size=(len(v), 3), dtype=np.uint8)
    return v, f, colors


def test_describe_counts_the_edge_lbp_values(textured_grid):
    from edgelbp.rings import edge_lbp

    v, f, colors = textured_grid
    d = describe(v, f, colors, radius=3.0, rings=3, samples=8, name="grid")
    result = edge_lbp(v, f, lightness(colors), 3.0, rings=3, samples=8)
    assert d.matrix.shape == (3, 9)
    np.testing.assert_allclose(d.matrix.sum(axis=1), 1.0)
    np.testing.assert_array_equal(d.matrix, histogram_matrix(result.values, result.admissible, 8))
    assert d.n_admissible == result.admissible.sum() > 0
    assert d.n_admissible < d.n_vertices == len(v)  # border vertices are not admissible
    assert (d.radius, d.rings, d.samples, d.signal, d.name) == (3.0, 3, 8, "lightness", "grid")
    assert d.hole_tolerance == 0.5 and d.mapping == "sum"


def test_describe_of_a_constant_signal_puts_everything_in_bin_zero(textured_grid):
    v, f, _ = textured_grid
    d = describe(v, f, h=np.full(len(v), 7.0), radius=2.5, rings=2, samples=5)
    np.testing.assert_array_equal(d.matrix, [[1, 0, 0, 0, 0, 0]] * 2)
    assert d.signal == "custom"
    named = describe(v, f, h=np.full(len(v), 7.0), radius=2.5, rings=2, samples=5, signal="z")
    assert named.signal == "z"


def test_describe_errors(textured_grid):
    v, f, colors = textured_grid
    with pytest.raises(NoAdmissibleVertexError, match=r"too large.*is 3 mean edges"):
        describe(v, f, colors, radius=30.0)
    with pytest.raises(SignalError, match="needs per-vertex colours.*signal='quality'"):
        describe(v, f, radius=3.0)
    with pytest.raises(SignalError, match="the vertex quality has 3 values"):
        describe(v, f, radius=3.0, signal="quality", quality=np.zeros(3))
    with pytest.raises(ParameterError, match="radius must be a positive finite length"):
        describe(v, f, colors, radius=0.0)
    with pytest.raises(ParameterError, match="samples must be an integer >= 3"):
        describe(v, f, colors, radius=3.0, samples=2)
    with pytest.raises(ParameterError, match="both h and an array signal"):
        describe(v, f, h=np.zeros(len(v)), signal=np.zeros(len(v)), radius=3.0)
    with pytest.raises(MeshError):
        describe(v[:, :2], f, colors, radius=3.0)


# ---------------------------------------------------------------------------------------------
# atomic output (edgelbp._files)
# ---------------------------------------------------------------------------------------------


def test_atomic_writer_replaces_only_on_success(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_writer(target, "w") as fh:
            fh.write("partial")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.txt"]  # the temporary file was removed
    with atomic_writer(target, "w") as fh:
        fh.write("néw")
    assert target.read_text(encoding="utf-8") == "néw"
    assert os.listdir(tmp_path) == ["out.txt"]


def test_atomic_write_bytes_and_npz(tmp_path):
    target = tmp_path / "blob.bin"
    os.chmod(atomic_write_bytes(target, b"\x00\x01"), 0o640)
    atomic_write_bytes(target, b"\x02")
    assert target.read_bytes() == b"\x02"
    assert target.stat().st_mode & 0o777 == 0o640  # permissions of the replaced file kept
    npz = tmp_path / "a.npz"
    atomic_save_npz(npz, {"x": np.arange(3)})
    with np.load(npz) as archive:
        np.testing.assert_array_equal(archive["x"], [0, 1, 2])
    with pytest.raises(ValueError, match="mode must be one of"):
        with atomic_writer(target, "a"):
            pass
    with pytest.raises(ValueError, match="dtype object"):
        atomic_save_npz(npz, {"o": np.array([None])})

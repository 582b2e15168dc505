"""Rotation-invariant uniform codes (riu2), checked against an independent count of the bits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymeshlab
import pytest

from edgelbp import describe, edge_lbp, ring_geometry
from edgelbp.descriptor import Descriptor, histogram_matrix, n_bins
from edgelbp.distances import distance
from edgelbp.errors import IncompatibleDescriptorsError, ParameterError
from edgelbp.io import load_mesh

COW = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "cow.obj"


@pytest.fixture(scope="module")
def cow():
    mesh = load_mesh(COW)
    v = mesh.vertices
    # A smooth scalar with structure at the ring's scale.
    h = np.sin(9 * v[:, 0]) * np.cos(7 * v[:, 1]) + 0.3 * np.sin(13 * v[:, 2])
    radius = 3 * float(np.mean(np.linalg.norm(v[mesh.faces[:, 0]] - v[mesh.faces[:, 1]], axis=1)))
    return mesh, h, radius


def test_riu2_bins_from_an_independent_count_of_the_bits(cow):
    mesh, h, radius = cow
    result = edge_lbp(mesh.vertices, mesh.faces, h, radius)
    adm = np.flatnonzero(result.admissible)
    rng = np.random.default_rng(0)
    chosen = rng.choice(adm, size=40, replace=False)
    codes = np.empty((len(chosen), 5), dtype=np.int64)
    for i, vertex in enumerate(chosen):
        g = ring_geometry(mesh.vertices, mesh.faces, h, int(vertex), radius)
        bits = g.bits.astype(np.int64)
        ones = bits.sum(axis=1)
        changes = (bits != np.roll(bits, 1, axis=1)).sum(axis=1)  # circular
        codes[i] = np.where(changes <= 2, ones, 16)
    mask = np.zeros(len(h), dtype=bool)
    mask[chosen] = True
    got = histogram_matrix(result.values, mask, 15, "riu2", result.transitions)
    expected = np.stack([np.bincount(codes[:, k], minlength=17) for k in range(5)]) / len(chosen)
    np.testing.assert_array_equal(got, expected)
    assert expected[:, 16].sum() > 0 and expected[:, :16].sum() > 0  # both kinds occur


def test_riu2_descriptor_merges_exactly_the_non_uniform_rings(cow):
    mesh, h, radius = cow
    s = describe(mesh.vertices, mesh.faces, h=h, radius=radius)
    r = describe(mesh.vertices, mesh.faces, h=h, radius=radius, codes="riu2")
    assert r.mapping == "riu2" and r.matrix.shape == (5, n_bins(15, "riu2")) == (5, 17)
    np.testing.assert_allclose(r.matrix.sum(axis=1), 1.0)
    # Uniform rings keep their bin, so every riu2 bin 0..P is at most the sum bin.
    assert (r.matrix[:, :16] <= s.matrix + 1e-15).all()
    np.testing.assert_allclose(r.matrix[:, 16], (s.matrix - r.matrix[:, :16]).sum(axis=1))
    # Counts 0 and P are always uniform (no transition).
    np.testing.assert_array_equal(r.matrix[:, [0, 15]], s.matrix[:, [0, 15]])
    with pytest.raises(IncompatibleDescriptorsError, match=r"differ in mapping \(codes\)"):
        distance(s, r)
    back = Descriptor.from_dict(r.to_dict())
    assert back == r


def test_riu2_parameter_errors(cow, tmp_path):
    mesh, h, radius = cow
    result = edge_lbp(mesh.vertices, mesh.faces, h, radius)
    with pytest.raises(ParameterError, match="needs the transitions"):
        histogram_matrix(result.values, result.admissible, 15, "riu2")
    with pytest.raises(ParameterError, match="unknown codes 'ordered'"):
        describe(mesh.vertices, mesh.faces, h=h, radius=radius, codes="ordered")
    with pytest.raises(ParameterError, match="transitions must be an integer array"):
        histogram_matrix(result.values, result.admissible, 15, "riu2", result.transitions[:, :2])
    r = describe(mesh.vertices, mesh.faces, h=h, radius=radius, codes="riu2")
    assert Descriptor.load(r.save(tmp_path / "r.npz")) == r
    # A raw matrix of the riu2 shape is compared by its shape; one of another shape is not.
    assert distance(r.matrix, r) == 0.0
    with pytest.raises(IncompatibleDescriptorsError, match="differ in matrix shape"):
        distance(r.matrix[:, :16] / r.matrix[:, :16].sum(axis=1, keepdims=True), r)

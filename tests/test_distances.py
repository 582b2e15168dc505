"""Tests of edgelbp.distances."""

import numpy as np
import pytest
from scipy.stats import wasserstein_distance

from edgelbp.descriptor import Descriptor
from edgelbp.distances import METRICS, distance, distance_matrix
from edgelbp.errors import IncompatibleDescriptorsError, ParameterError


def random_matrices(count, rings=5, samples=15, seed=0, sparsity=0.5):
    """Row-stochastic matrices with many empty bins (like real descriptors)."""
    rng = np.random.default_rng(seed)
    m = rng.random((count, rings, samples + 1)) * (
        rng.random((count, rings, samples + 1)) > sparsity
    )
    m[..., 0] += 1e-3  # no empty row
    return m / m.sum(axis=2, keepdims=True)


def as_descriptor(matrix, mapping="sum"):
    rings, bins = matrix.shape
    return Descriptor(
        matrix=matrix,
        n_admissible=10,
        n_vertices=10,
        radius=1.0,
        rings=rings,
        samples=bins - 1,
        signal="lightness",
        hole_tolerance=0.5,
        mapping=mapping,
    )


@pytest.mark.parametrize("metric", METRICS)
def test_identity_and_symmetry(metric):
    a, b = random_matrices(2, seed=1)
    assert distance(a, a, metric) == 0.0
    assert distance(a, b, metric) > 0.0
    assert distance(a, b, metric) == pytest.approx(distance(b, a, metric), rel=1e-15)


def test_bhattacharyya_equals_the_paper_formula_and_its_embedding():
    mats = random_matrices(6, seed=2)
    rings = mats.shape[1]
    for a in mats:
        for b in mats:
            paper = np.sqrt(max(0.0, 1.0 - np.sum(np.sqrt(a * b)) / rings))
            embedding = np.linalg.norm(np.sqrt(a / rings) - np.sqrt(b / rings)) / np.sqrt(2)
            d = distance(a, b)
            assert d == pytest.approx(embedding, rel=1e-12, abs=1e-15)
            assert d == pytest.approx(paper, abs=1e-7)


def test_bhattacharyya_of_disjoint_supports_is_one():
    a = np.zeros((2, 4))
    b = np.zeros((2, 4))
    a[:, :2] = 0.5
    b[:, 2:] = [0.25, 0.75]
    assert distance(a, b) == pytest.approx(1.0, abs=1e-15)


def test_euclidean_is_the_frobenius_norm():
    a, b = random_matrices(2, seed=3)
    assert distance(a, b, "euclidean") == pytest.approx(np.sqrt(((a - b) ** 2).sum()))


def test_emd_by_hand():
    # Ring 0: all mass moves from bin 0 to bin 2 -> cost 2. Ring 1: half the mass moves one
    # bin -> cost 0.5. Total 2.5.
    a = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]])
    b = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    assert distance(a, b, "emd") == pytest.approx(2.5)


def test_emd_matches_scipy_per_ring():
    a, b = random_matrices(2, rings=4, samples=9, seed=4)
    bins = np.arange(a.shape[1])
    expected = sum(
        wasserstein_distance(bins, bins, u_weights=a[k], v_weights=b[k]) for k in range(len(a))
    )
    assert distance(a, b, "emd") == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("metric", METRICS)
def test_distance_matrix_equals_the_loop(metric):
    mats = random_matrices(50, seed=5)
    mats[7] = mats[3]  # a duplicate pair, off the diagonal
    mats[9] = mats[3] * (1 - 1e-9)  # a nearly identical one: move 1e-9 of mass to bin 0
    mats[9, :, 0] += 1e-9
    descriptors = [as_descriptor(m) for m in mats]
    dm = distance_matrix(descriptors, metric)
    loop = np.array([[distance(a, b, metric) for b in descriptors] for a in descriptors])
    assert dm.shape == (50, 50)
    np.testing.assert_allclose(dm, loop, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(dm, dm.T)
    np.testing.assert_array_equal(np.diag(dm), 0.0)
    assert dm[3, 7] == 0.0
    assert dm[3, 9] > 0.0
    assert (dm >= 0).all()
    # stacked arrays and raw lists give the same matrix
    np.testing.assert_array_equal(distance_matrix(mats, metric), dm)
    np.testing.assert_array_equal(distance_matrix(list(mats), metric), dm)


@pytest.mark.parametrize("metric", METRICS)
def test_distance_matrix_against_others(metric):
    queries = random_matrices(7, seed=6)
    base = random_matrices(11, seed=7)
    base[4] = queries[2]
    dm = distance_matrix(queries, metric, others=base)
    assert dm.shape == (7, 11)
    loop = np.array([[distance(q, b, metric) for b in base] for q in queries])
    np.testing.assert_allclose(dm, loop, rtol=1e-9, atol=1e-15)
    assert dm[2, 4] == 0.0


def test_distance_matrix_of_empty_collections():
    assert distance_matrix([]).shape == (0, 0)
    assert distance_matrix([], others=random_matrices(3)).shape == (0, 3)


def test_unknown_metric_lists_the_metrics():
    a = random_matrices(1)[0]
    with pytest.raises(ParameterError, match="unknown metric 'cosine'.*bhattacharyya, euclidean"):
        distance(a, a, "cosine")
    with pytest.raises(ParameterError, match="unknown metric 'l1'.*emd"):
        distance_matrix([a], "l1")


def test_incompatible_descriptors():
    five = random_matrices(1, rings=5)[0]
    four = random_matrices(1, rings=4)[0]
    with pytest.raises(IncompatibleDescriptorsError, match="rings=5.*rings=4.*same rings"):
        distance(five, four)
    with pytest.raises(IncompatibleDescriptorsError, match=r"descriptors\[1\] has rings=4"):
        distance_matrix([five, four])
    with pytest.raises(IncompatibleDescriptorsError, match="others has rings=4, samples=15"):
        distance_matrix([five], others=[four])
    other_p = random_matrices(1, samples=11)[0]
    with pytest.raises(IncompatibleDescriptorsError, match="samples=11"):
        distance(as_descriptor(five), as_descriptor(other_p))


def test_malformed_inputs():
    a = random_matrices(1)[0]
    with pytest.raises(ParameterError, match="must sum to 1.*divide each row"):
        distance(a, a * 2)
    with pytest.raises(ParameterError, match="non-negative"):
        distance(a, -a)
    with pytest.raises(ParameterError, match="wrap it in a list"):
        distance_matrix(a)
    with pytest.raises(ParameterError, match=r"a Descriptor or a \(rings, samples \+ 1\)"):
        distance(a.ravel(), a)

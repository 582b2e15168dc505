"""Retrieval measures: hand-worked rankings, perfect retrieval, cross-checks with scikit-learn."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.metrics import average_precision_score, precision_recall_curve
from sklearn.metrics import confusion_matrix as sk_confusion

from edgelbp.errors import ParameterError
from edgelbp.evaluation import evaluate_collection
from edgelbp.retrieval import (
    TIER_FIRST,
    TIER_NN,
    TIER_NONE,
    TIER_SECOND,
    average_precision,
    confusion_matrix,
    evaluate,
    rankings,
    read_labels,
    tier_image,
)


def _matrix_from_rankings(order_of: dict[int, list[int]], n: int) -> np.ndarray:
    """Distance matrix whose row i ranks the other models as order_of[i] (distances 1, 2, ...)."""
    d = np.zeros((n, n))
    for i, order in order_of.items():
        assert sorted(order) == [j for j in range(n) if j != i]
        for rank, j in enumerate(order, start=1):
            d[i, j] = rank
    return d


# Six models, classes A = {0, 1, 2}, B = {3, 4, 5}. Query 0 ranks 3, 1, 4, 2, 5:
# relevance 0 1 0 1 0, |C| - 1 = 2. By hand:
#   NN = 0; FT = 1/2 (one relevant in the top 2); ST = 2/2 (both in the top 4);
#   E (32 results, only 5 exist): P = 2/5, R = 1, E = 2 / (5/2 + 1) = 4/7;
#   DCG = 0 + 1/log2(2) + 0 + 1/log2(4) = 1.5, ideal = 1 + 1/log2(2) = 2, nDCG = 0.75;
#   AP = mean(1/2, 2/4) = 0.5.
# Every other query ranks its own class first (perfect): all 1, E = 4/7.
LABELS6 = np.array(["A", "A", "A", "B", "B", "B"])
ORDERS6 = {
    0: [3, 1, 4, 2, 5],
    1: [0, 2, 3, 4, 5],
    2: [1, 0, 5, 3, 4],
    3: [4, 5, 0, 1, 2],
    4: [5, 3, 2, 0, 1],
    5: [3, 4, 1, 2, 0],
}


def test_hand_worked_ranking():
    d = _matrix_from_rankings(ORDERS6, 6)
    m = evaluate(d, LABELS6)
    q = m.per_query
    assert q["NN"][0] == 0.0
    assert q["FT"][0] == pytest.approx(0.5)
    assert q["ST"][0] == pytest.approx(1.0)
    assert q["E"][0] == pytest.approx(4 / 7)
    assert q["nDCG"][0] == pytest.approx(0.75)
    assert q["mAP"][0] == pytest.approx(0.5)
    for key in ("NN", "FT", "ST", "nDCG", "mAP"):
        assert np.all(q[key][1:] == pytest.approx(1.0)), key
    assert m.nn == pytest.approx(5 / 6)
    assert m.first_tier == pytest.approx((0.5 + 5) / 6)
    assert m.second_tier == pytest.approx(1.0)
    assert m.e_measure == pytest.approx(4 / 7)
    assert m.ndcg == pytest.approx((0.75 + 5) / 6)
    assert m.map == pytest.approx((0.5 + 5) / 6)
    # Query 0's nearest neighbour is of class B.
    assert m.confusion.tolist() == [[2, 1], [0, 3]]
    assert m.classes == ("A", "B")
    assert m.summary()["FT"] == m.first_tier


def test_second_query_by_hand():
    # Query 0 of a 3+3 split ranks 3, 4, 1, 5, 2: hits at ranks 3 and 5.
    # AP = mean(1/3, 2/5) = 11/30; FT = 0; ST = 1/2 (rank 3 within top 4);
    # DCG = 1/log2(3) + 1/log2(5), ideal 2; interpolated precision: 2/5 at recall 1,
    # max(1/3, 2/5) = 2/5 at recall <= 1/2 too.
    orders = dict(ORDERS6)
    orders[0] = [3, 4, 1, 5, 2]
    m = evaluate(_matrix_from_rankings(orders, 6), LABELS6, recall_levels=[0.0, 0.5, 1.0])
    q = m.per_query
    assert q["mAP"][0] == pytest.approx(11 / 30)
    assert q["FT"][0] == 0.0
    assert q["ST"][0] == pytest.approx(0.5)
    assert q["nDCG"][0] == pytest.approx((1 / np.log2(3) + 1 / np.log2(5)) / 2)
    # Mean over queries of the interpolated precision: query 0 gives 0.4 everywhere.
    assert m.precision == pytest.approx([(0.4 + 5) / 6] * 3)


def test_perfect_retrieval_is_one_everywhere():
    rng = np.random.default_rng(1)
    labels = np.repeat(np.arange(5), 8)
    x = labels[:, None] * 10.0 + rng.random((labels.size, 1))
    d = np.abs(x - x.T)
    m = evaluate(d, labels)
    for value in (m.nn, m.first_tier, m.second_tier, m.ndcg, m.map):
        assert value == pytest.approx(1.0)
    assert np.allclose(m.precision, 1.0)
    # E-measure over 32 results: 7 relevant of 32 retrieved, recall 1.
    assert m.e_measure == pytest.approx(2 / (32 / 7 + 1))
    assert np.array_equal(m.confusion, np.diag(np.full(5, 8)))


def test_worst_retrieval():
    # Every model nearest to the other class, own class last.
    labels = np.array([0, 0, 1, 1])
    d = np.array([[0, 9, 1, 1], [9, 0, 1, 1], [1, 1, 0, 9], [1, 1, 9, 0]], float)
    m = evaluate(d, labels)
    assert m.nn == 0.0 and m.first_tier == 0.0 and m.second_tier == 0.0
    assert m.map == pytest.approx(1 / 3)
    assert m.ndcg == pytest.approx(1 / np.log2(3))


def test_average_precision_matches_sklearn():
    rng = np.random.default_rng(7)
    labels = rng.integers(0, 4, size=30)
    d = rng.random((30, 30))
    m = evaluate(d, labels)
    ranks = rankings(d)
    for i in range(30):
        others = np.array([j for j in range(30) if j != i])
        y = labels[others] == labels[i]
        if not y.any():
            continue
        expected = average_precision_score(y, -d[i, others])
        assert m.per_query["mAP"][i] == pytest.approx(expected)
        assert average_precision(labels[ranks[i]] == labels[i]) == pytest.approx(expected)


def test_precision_recall_matches_sklearn():
    rng = np.random.default_rng(3)
    labels = np.repeat(np.arange(3), 6)
    d = rng.random((18, 18))
    levels = np.linspace(0, 1, 11)
    m = evaluate(d, labels, recall_levels=levels)
    curves = []
    for i in range(18):
        others = np.array([j for j in range(18) if j != i])
        prec, rec, _ = precision_recall_curve(labels[others] == labels[i], -d[i, others])
        # Drop sklearn's artificial (recall 0, precision 1) end point.
        prec, rec = prec[:-1], rec[:-1]
        curves.append([prec[rec >= r - 1e-12].max() for r in levels])
    assert m.precision == pytest.approx(np.mean(curves, axis=0))


def test_confusion_matrix_matches_sklearn():
    rng = np.random.default_rng(5)
    labels = np.array(list("aabbbccccd"))
    d = rng.random((10, 10))
    cm, classes = confusion_matrix(d, labels)
    nn = rankings(d)[:, 0]
    assert classes == ("a", "b", "c", "d")
    assert np.array_equal(cm, sk_confusion(labels, labels[nn], labels=list(classes)))


def test_tier_image_by_hand():
    d = _matrix_from_rankings(ORDERS6, 6)
    image = tier_image(d, LABELS6)
    # Query 0: NN 3 (black), first tier (2 results) adds 1 (red), second tier (4) adds 4, 2.
    assert image[0].tolist() == [TIER_NONE, TIER_FIRST, TIER_SECOND, TIER_NN, TIER_SECOND, 0]
    assert image[1].tolist() == [TIER_NN, TIER_NONE, TIER_FIRST, TIER_SECOND, TIER_SECOND, 0]
    assert np.all(np.diag(image) == TIER_NONE)
    assert image.dtype == np.int8
    # The tier of j for query i does not depend on where the models are stored; sorting by
    # class permutes rows and columns together.
    perm = np.array([3, 0, 4, 1, 5, 2])
    d2, lab2 = d[np.ix_(perm, perm)], LABELS6[perm]
    raw = tier_image(d2, lab2, sort_by_class=False)
    assert np.array_equal(raw, image[np.ix_(perm, perm)])
    order = np.argsort(lab2, kind="stable")
    assert np.array_equal(tier_image(d2, lab2), raw[np.ix_(order, order)])


def test_ties_do_not_favour_class_order():
    # All distances equal: breaking ties by index would make every NN a classmate.
    labels = np.repeat(np.arange(4), 10)
    m = evaluate(np.zeros((40, 40)), labels)
    assert m.nn < 0.6
    assert evaluate(np.zeros((40, 40)), labels).nn == m.nn  # deterministic


def test_singleton_classes_are_skipped_and_errors():
    d = _matrix_from_rankings(ORDERS6, 6)
    labels = np.array(["A", "A", "A", "B", "B", "C"])
    m = evaluate(d, labels)
    assert m.n_queries == 6 and m.n_evaluated == 5
    assert np.isnan(m.per_query["NN"][5])
    with pytest.raises(ParameterError, match="square"):
        evaluate(np.zeros((3, 4)), [0, 0, 1])
    with pytest.raises(ParameterError, match="one entry per model"):
        evaluate(np.zeros((3, 3)), [0, 0])
    with pytest.raises(ParameterError, match="at least two models per class"):
        evaluate(np.zeros((3, 3)), [0, 1, 2])
    with pytest.raises(ParameterError, match="NaN"):
        evaluate(np.full((2, 2), np.nan), [0, 0])


def test_evaluate_collection_writes_report(tmp_path):
    rng = np.random.default_rng(0)
    names = [f"m{i}" for i in range(12)]
    labels = np.repeat(["stripes", "dots", "checks"], 4)
    base = rng.dirichlet(np.ones(6), size=(3, 2))  # one (2 rings, 6 bins) pattern per class
    good = np.stack([base[i // 4] * 0.9 + 0.1 / 6 for i in range(12)])
    good += rng.random(good.shape) * 0.01
    good /= good.sum(axis=-1, keepdims=True)
    noise = rng.dirichlet(np.ones(16), size=12)
    np.savez(tmp_path / "d.npz", names=np.array(names), edgelbp=good, hist2=noise)
    (tmp_path / "labels.csv").write_text(
        "name,class\n" + "".join(f"{n},{c}\n" for n, c in zip(names, labels, strict=True))
    )
    out = tmp_path / "report"
    results = evaluate_collection(tmp_path / "d.npz", tmp_path / "labels.csv", out)
    assert list(results) == ["edgelbp", "hist2"]
    assert results["edgelbp"].nn == 1.0 and results["edgelbp"].first_tier == 1.0
    for f in ("metrics.md", "metrics.json", "pr_curves.png", "results.png"):
        assert (out / f).stat().st_size > 0
    for method in ("edgelbp", "hist2"):
        assert (out / f"confusion_{method}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / f"tiers_{method}.png").read_bytes()[:4] == b"\x89PNG"
    data = json.loads((out / "metrics.json").read_text())
    assert data["methods"]["edgelbp"]["NN"] == 1.0
    assert "| edgeLBP | 1.000 | 1.000 |" in (out / "metrics.md").read_text()
    assert read_labels(tmp_path / "labels.csv")["m5"] == "dots"
    (tmp_path / "bad.csv").write_text("m0,stripes\n")
    with pytest.raises(ParameterError, match="no class"):
        evaluate_collection(tmp_path / "d.npz", tmp_path / "bad.csv", out)


def test_cli_evaluate(tmp_path, capsys):
    from edgelbp.cli import main

    rng = np.random.default_rng(2)
    names = [f"m{i}" for i in range(6)]
    feats = rng.dirichlet(np.ones(8), size=(6, 3))
    np.savez(tmp_path / "d.npz", names=np.array(names), edgelbp=feats)
    (tmp_path / "l.csv").write_text("".join(f"m{i},{'ab'[i % 2]}\n" for i in range(6)))
    out = tmp_path / "rep"
    code = main(["evaluate", str(tmp_path / "d.npz"), "--labels", str(tmp_path / "l.csv"),
                 "-o", str(out), "--metric", "emd"])  # fmt: skip
    assert code == 0
    assert "edgelbp" in capsys.readouterr().out
    assert json.loads((out / "metrics.json").read_text())["methods"]["edgelbp"]["FT"] >= 0
    assert main(["evaluate", str(tmp_path / "missing.npz"), "--labels", "x", "-o", "y"]) == 2

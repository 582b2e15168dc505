"""Retrieval and classification measures from a distance matrix (Princeton Shape Benchmark).

Every model queries all the others, itself excluded, and the ranking is by increasing distance.
For a query of class ``C`` (``|C|`` members, the query included) the relevant models are the
other ``|C| - 1`` members of ``C``. The measures are those of ``docs/method.md`` ("Retrieval
evaluation") and of the SHREC tracks:

- NN: the nearest neighbour is relevant;
- first tier (FT): relevant models among the top ``|C| - 1``, divided by ``|C| - 1``;
- second tier (ST): relevant among the top ``2 (|C| - 1)``, divided by ``|C| - 1``;
- E-measure: ``2 / (1/P + 1/R)`` with precision ``P`` and recall ``R`` of the first 32 results;
- nDCG: ``DCG_1 = G_1``, ``DCG_i = DCG_{i-1} + G_i / log2(i)`` over the whole ranking, divided by
  the DCG of the ideal ranking;
- mean average precision (mAP): the mean over queries of the mean of the precision at the rank
  of each relevant model (non-interpolated, as ``sklearn.metrics.average_precision_score``);
- precision-recall curve at standard recall levels (interpolated precision, ``max`` over recall
  ``>= r``, averaged over queries);
- confusion matrix of nearest-neighbour classification, tier image.

Ties in distance (frequent with histograms of black-and-white models) are broken by a fixed
pseudo-random permutation of the models rather than by their index: datasets are usually stored
class by class, and breaking ties by index would then favour the method that produces ties.

Queries whose class has a single member have no relevant model; they are left out of every
average (and counted in ``RetrievalMetrics.n_queries``).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._files import open_npz
from .errors import ParameterError

__all__ = [
    "RetrievalMetrics",
    "TIER_NONE",
    "TIER_NN",
    "TIER_FIRST",
    "TIER_SECOND",
    "rankings",
    "evaluate",
    "average_precision",
    "precision_recall",
    "confusion_matrix",
    "tier_image",
    "read_labels",
    "load_collection",
    "STANDARD_RECALL",
    "MEASURES",
]

#: Tier image categories.
TIER_NONE, TIER_NN, TIER_FIRST, TIER_SECOND = 0, 1, 2, 3

#: The measures of :meth:`RetrievalMetrics.summary`, in the column order of the paper's tables.
MEASURES = ("NN", "FT", "ST", "E", "mAP", "nDCG")

#: Recall levels of the precision-recall curve: 0, 0.05, ..., 1.
STANDARD_RECALL = np.round(np.linspace(0.0, 1.0, 21), 10)

#: Number of results the E-measure looks at (Princeton Shape Benchmark).
E_MEASURE_DEPTH = 32


@dataclass(frozen=True)
class RetrievalMetrics:
    """Retrieval measures of one method on one collection.

    Attributes
    ----------
    nn, first_tier, second_tier, e_measure, ndcg, map : float
        Means over the queries that have at least one relevant model.
    recall, precision : ndarray
        Precision-recall curve: interpolated precision at the recall levels ``recall``.
    confusion : ndarray of int64, shape (k, k)
        ``confusion[a, b]``: models of class ``classes[a]`` whose nearest neighbour is of class
        ``classes[b]``.
    classes : tuple of str
        Class names, sorted.
    per_query : dict of str to ndarray
        The per-query values of each measure (NaN for queries without a relevant model).
    n_queries : int
        Number of models; ``n_evaluated`` of them have a relevant model.
    """

    nn: float
    first_tier: float
    second_tier: float
    e_measure: float
    ndcg: float
    map: float
    recall: np.ndarray
    precision: np.ndarray
    confusion: np.ndarray
    classes: tuple[str, ...]
    per_query: dict[str, np.ndarray] = field(repr=False)
    n_queries: int
    n_evaluated: int

    def summary(self) -> dict[str, float]:
        """The six scalar measures, keyed as in the paper's tables (NN, FT, ST, E, mAP, nDCG)."""
        return {
            "NN": self.nn,
            "FT": self.first_tier,
            "ST": self.second_tier,
            "E": self.e_measure,
            "mAP": self.map,
            "nDCG": self.ndcg,
        }

    def to_dict(self) -> dict:
        """JSON-able dictionary (summary, PR curve, confusion matrix, classes)."""
        return {
            **self.summary(),
            "recall": [float(x) for x in self.recall],
            "precision": [float(x) for x in self.precision],
            "confusion": self.confusion.tolist(),
            "classes": list(self.classes),
            "n_queries": self.n_queries,
            "n_evaluated": self.n_evaluated,
        }


def _check(distances, labels) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]:
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise ParameterError(
            f"the distance matrix must be square (N, N), got shape {d.shape}: pass the distances "
            "of every model to every model of one collection"
        )
    n = d.shape[0]
    if n < 2:
        raise ParameterError(f"retrieval needs at least 2 models, got {n}")
    if not np.all(np.isfinite(d)):
        raise ParameterError(
            "the distance matrix holds NaN or infinite values: check the descriptors "
            "(an empty or non-normalised histogram?)"
        )
    lab = np.asarray(labels)
    if lab.ndim != 1 or lab.shape[0] != n:
        raise ParameterError(
            f"labels must have one entry per model ({n}), got shape {lab.shape}: pass the class "
            "of every row of the distance matrix, in the same order"
        )
    names = [str(x) for x in lab.tolist()]
    classes = tuple(sorted(set(names)))
    codes = np.array([classes.index(x) for x in names], dtype=np.int64)
    return d, lab, codes, classes


def rankings(distances, *, seed: int = 0) -> np.ndarray:
    """For each query, the other models sorted by increasing distance.

    Parameters
    ----------
    distances : array_like, shape (N, N)
    seed : int, optional
        Seed of the permutation that breaks ties (see the module docstring).

    Returns
    -------
    ndarray of int64, shape (N, N - 1)
        ``rankings(d)[i]`` lists every model but ``i``, nearest first.
    """
    d = np.asarray(distances, dtype=np.float64)
    n = d.shape[0]
    tie = np.random.default_rng(seed).permutation(n)
    out = np.empty((n, n - 1), dtype=np.int64)
    for i in range(n):
        row = d[i].copy()
        row[i] = np.inf
        order = np.lexsort((tie, row))
        out[i] = order[order != i][: n - 1]
    return out


def _relevance(ranks: np.ndarray, codes: np.ndarray) -> np.ndarray:
    return codes[ranks] == codes[:, None]


def average_precision(relevant: np.ndarray) -> float:
    """Average precision of one ranked list of relevance flags (mean precision at each hit).

    Parameters
    ----------
    relevant : array_like of bool, shape (n,)
        ``relevant[k]``: the ``k``-th result (rank ``k + 1``) is relevant.

    Returns
    -------
    float
        NaN when nothing is relevant.
    """
    rel = np.asarray(relevant, dtype=bool)
    hits = np.flatnonzero(rel)
    if hits.size == 0:
        return float("nan")
    precision = np.arange(1, hits.size + 1) / (hits + 1)
    return float(precision.mean())


def precision_recall(
    distances, labels, recall_levels: Sequence[float] | None = None, *, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Mean interpolated precision-recall curve.

    The interpolated precision of a query at recall ``r`` is the largest precision reached at a
    recall of at least ``r`` (Baeza-Yates and Ribeiro-Neto); at ``r = 0`` it is the largest
    precision of the ranking.

    Parameters
    ----------
    distances : array_like, shape (N, N)
    labels : array_like, shape (N,)
    recall_levels : sequence of float in [0, 1], optional
        Default ``STANDARD_RECALL`` (0, 0.05, ..., 1).

    Returns
    -------
    recall, precision : ndarray of float64
    """
    m = evaluate(distances, labels, recall_levels=recall_levels, seed=seed)
    return m.recall, m.precision


def confusion_matrix(distances, labels, *, seed: int = 0) -> tuple[np.ndarray, tuple[str, ...]]:
    """Confusion matrix of nearest-neighbour classification.

    Returns
    -------
    confusion : ndarray of int64, shape (k, k)
        Rows: true class; columns: class of the nearest neighbour.
    classes : tuple of str
        Sorted class names (the order of rows and columns).
    """
    d, _, codes, classes = _check(distances, labels)
    nn = rankings(d, seed=seed)[:, 0]
    k = len(classes)
    cm = np.zeros((k, k), dtype=np.int64)
    np.add.at(cm, (codes, codes[nn]), 1)
    return cm, classes


def tier_image(distances, labels, *, sort_by_class: bool = True, seed: int = 0) -> np.ndarray:
    """Tier image: which tier each model falls in, for each query.

    Parameters
    ----------
    distances : array_like, shape (N, N)
    labels : array_like, shape (N,)
    sort_by_class : bool, optional
        Order rows and columns by class (stable, so models keep their order within a class), as
        the image is drawn; ``False`` keeps the input order.

    Returns
    -------
    ndarray of int8, shape (N, N)
        ``TIER_NN`` (1, drawn black) where column ``j`` is the nearest neighbour of row ``i``,
        ``TIER_FIRST`` (2, red) within the first ``|C| - 1`` results, ``TIER_SECOND`` (3, blue)
        within the first ``2 (|C| - 1)``, else ``TIER_NONE`` (0). The diagonal is 0.
    """
    d, _, codes, _ = _check(distances, labels)
    n = d.shape[0]
    ranks = rankings(d, seed=seed)
    size = np.bincount(codes)[codes]
    image = np.zeros((n, n), dtype=np.int8)
    for i in range(n):
        c = int(size[i]) - 1
        image[i, ranks[i, : min(2 * c, n - 1)]] = TIER_SECOND
        image[i, ranks[i, : min(c, n - 1)]] = TIER_FIRST
        image[i, ranks[i, 0]] = TIER_NN
    if sort_by_class:
        order = np.argsort(codes, kind="stable")
        image = image[np.ix_(order, order)]
    return image


def evaluate(
    distances, labels, *, recall_levels: Sequence[float] | None = None, seed: int = 0
) -> RetrievalMetrics:
    """All retrieval measures of one distance matrix.

    Parameters
    ----------
    distances : array_like, shape (N, N)
        ``distances[i, j]``: distance of model ``j`` to query ``i`` (the diagonal is ignored; the
        matrix need not be symmetric).
    labels : array_like, shape (N,)
        Class of each model (any values; compared as strings).
    recall_levels : sequence of float, optional
        Recall levels of the precision-recall curve (default 0, 0.05, ..., 1).
    seed : int, optional
        Seed of the tie-breaking permutation.

    Returns
    -------
    RetrievalMetrics

    Raises
    ------
    ParameterError
        Non-square or non-finite matrix, labels of the wrong length, no class with two models.

    References
    ----------
    P. Shilane, P. Min, M. Kazhdan, T. Funkhouser, "The Princeton Shape Benchmark", SMI 2004.
    K. Jarvelin, J. Kekalainen, "Cumulated gain-based evaluation of IR techniques", ACM TOIS 2002.
    """
    d, _, codes, classes = _check(distances, labels)
    levels = STANDARD_RECALL if recall_levels is None else np.asarray(recall_levels, float)
    if levels.ndim != 1 or levels.size == 0 or np.any((levels < 0) | (levels > 1)):
        raise ParameterError(
            "recall_levels must be a non-empty list of numbers in [0, 1], e.g. "
            "numpy.linspace(0, 1, 11)"
        )
    n = d.shape[0]
    ranks = rankings(d, seed=seed)
    rel = _relevance(ranks, codes)
    n_rel = np.bincount(codes)[codes] - 1
    measures = {k: np.full(n, np.nan) for k in ("NN", "FT", "ST", "E", "nDCG", "mAP")}
    curves = []
    positions = np.arange(1, n)
    # Discount of the i-th result (1-based): 1 for i = 1, 1 / log2(i) after.
    discount = np.ones(n - 1)
    discount[1:] = 1.0 / np.log2(positions[1:])
    depth = min(E_MEASURE_DEPTH, n - 1)
    for i in range(n):
        c = int(n_rel[i])
        if c == 0:
            continue
        r = rel[i]
        measures["NN"][i] = float(r[0])
        measures["FT"][i] = r[:c].sum() / c
        measures["ST"][i] = r[: 2 * c].sum() / c
        hits = int(r[:depth].sum())
        p, q = hits / depth, hits / c
        measures["E"][i] = 0.0 if hits == 0 else 2.0 / (1.0 / p + 1.0 / q)
        measures["nDCG"][i] = (r * discount).sum() / discount[:c].sum()
        measures["mAP"][i] = average_precision(r)
        cum = np.cumsum(r)
        prec = cum / positions
        rec = cum / c
        # Interpolated precision: best precision at any recall >= level.
        best = np.maximum.accumulate(prec[::-1])[::-1]
        idx = np.searchsorted(rec, levels - 1e-12, side="left")
        curves.append(np.where(idx < n - 1, best[np.minimum(idx, n - 2)], 0.0))
    evaluated = ~np.isnan(measures["NN"])
    if not evaluated.any():
        raise ParameterError(
            "every class has a single model, so no query has a relevant answer: retrieval "
            "needs at least two models per class"
        )
    k = len(classes)
    cm = np.zeros((k, k), dtype=np.int64)
    np.add.at(cm, (codes, codes[ranks[:, 0]]), 1)
    mean = {key: float(np.mean(v[evaluated])) for key, v in measures.items()}
    return RetrievalMetrics(
        nn=mean["NN"],
        first_tier=mean["FT"],
        second_tier=mean["ST"],
        e_measure=mean["E"],
        ndcg=mean["nDCG"],
        map=mean["mAP"],
        recall=levels.copy(),
        precision=np.mean(curves, axis=0),
        confusion=cm,
        classes=classes,
        per_query=measures,
        n_queries=n,
        n_evaluated=int(evaluated.sum()),
    )


# --- collections on disk -------------------------------------------------------------------


def read_labels(path: str | os.PathLike[str]) -> dict[str, str]:
    """Read a ``name,class`` CSV (a header row ``name,class`` is allowed) into a dict.

    The file is UTF-8, with or without the byte-order mark spreadsheets write ("CSV UTF-8").

    Raises
    ------
    ParameterError
        Missing file, text that is not UTF-8, a row without two fields, or a name listed twice.
    """
    path = Path(path)
    if not path.is_file():
        problem = "is not a file" if path.exists() else "does not exist"
        raise ParameterError(f"labels file {path} {problem}: pass a CSV of name,class rows")
    out: dict[str, str] = {}
    with open(path, newline="", encoding="utf-8-sig") as fh:
        try:
            rows = list(csv.reader(fh))
        except UnicodeDecodeError as exc:
            raise ParameterError(
                f"labels file {path} is not UTF-8 text (byte {exc.start} of a line): save it "
                "as CSV UTF-8, so that its names match the models' exactly"
            ) from None
    for lineno, row in enumerate(rows, start=1):
        if not row or (len(row) == 1 and not row[0].strip()):
            continue
        if len(row) < 2:
            raise ParameterError(
                f"{path}:{lineno}: expected 'name,class', got {row!r}: one model per line"
            )
        name, cls = row[0].strip(), row[1].strip()
        if lineno == 1 and name.lower() == "name" and cls.lower() in ("class", "label"):
            continue
        if name in out:
            raise ParameterError(f"{path}:{lineno}: model {name!r} is listed twice")
        out[name] = cls
    if not out:
        raise ParameterError(f"{path} lists no model: write one 'name,class' line per model")
    return out


# Members of a collection .npz that are not a method's descriptors (``metadata``: the JSON that
# ``edgelbp describe`` stores with its parameters).
_NOT_METHODS = ("names", "metadata")


def load_collection(path: str | os.PathLike[str]) -> tuple[list[str], dict[str, np.ndarray]]:
    """Read the descriptors of a collection from one ``.npz`` file.

    Two layouts are accepted:

    - ``names`` (N,) strings plus one array ``(N, ...)`` per method, keyed by the method name
      (what ``scripts/run_cpp_experiment.py`` writes: ``edgelbp``, ``meshlbp``, ``hist1``, ...);
    - one array per model, keyed by the model name, each a descriptor matrix of one method
      (the method is then called ``descriptor``).

    Returns
    -------
    names : list of str
    features : dict of str to ndarray (N, ...)
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"descriptor file {path} does not exist: run `edgelbp describe` first")
    with open_npz(path, "a descriptor collection", "run `edgelbp describe` first") as data:
        keys = list(data.keys())
        if "names" in keys:
            names = [str(x) for x in data["names"].tolist()]
            features = {
                k: np.asarray(data[k], dtype=np.float64) for k in keys if k not in _NOT_METHODS
            }
            bad = [k for k, v in features.items() if v.shape[:1] != (len(names),)]
            if bad:
                raise ParameterError(
                    f"{path}: arrays {bad} do not have one row per name ({len(names)}): "
                    "store one (N, ...) array per method"
                )
        else:
            names = [k for k in keys if k != "metadata"]
            mats = [np.asarray(data[k], dtype=np.float64) for k in names]
            if len({m.shape for m in mats}) != 1:
                raise ParameterError(
                    f"{path}: the per-model descriptors have different shapes: compute them all "
                    "with the same rings and samples"
                )
            features = {"descriptor": np.stack(mats)}
    if not features:
        raise ParameterError(f"{path} holds no descriptor array")
    return names, features

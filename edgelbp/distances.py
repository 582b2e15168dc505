"""Distances between edgeLBP descriptors (docs/method.md, "Descriptor and distances").

- ``'bhattacharyya'`` (the paper's default): D / N_r is one distribution over (ring, value) and
  d = sqrt(max(0, 1 - sum sqrt(D_A D_B) / N_r)), the Hellinger distance, in [0, 1].
- ``'euclidean'``: Frobenius norm of D_A - D_B.
- ``'emd'``: per ring, the 1-D earth mover's distance over the bins 0..P with ground distance
  |m - m'|, which is sum_m |CDF_A(m) - CDF_B(m)|; summed over the rings.

Descriptors are comparable only with the same rings, samples, mapping (codes), channels and
radii (their number and their ratios to the largest: '2%,4%' on meshes of different sizes gives
comparable descriptors); a mismatch names the parameter.

Several channels and radii. Every row of ``Descriptor.matrix`` (one ring of one channel at one
radius) is one ring histogram, and the distances treat all rows alike, unweighted: Bhattacharyya
takes D / rows as one distribution (the mean over rows of the Bhattacharyya coefficients, so each
channel weighs as much as each other; for one channel and one radius, rows = N_r, the paper's
formula), Euclidean the Frobenius norm over all rows, EMD the sum over all rows. The Hellinger
embedding sqrt(D / rows) therefore still holds, so collections stay searchable with an ordinary
nearest-neighbour index. docs/results/isoluminant.md compares this with per-channel weights.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from .descriptor import Descriptor
from .errors import IncompatibleDescriptorsError, ParameterError

__all__ = ["METRICS", "check_metric", "distance", "distance_matrix"]

METRICS = ("bhattacharyya", "euclidean", "emd")

DescriptorLike = Descriptor | ArrayLike

_ROW_SUM_TOLERANCE = 1e-6
# Squared distances below this fraction of |x|^2 + |y|^2 are recomputed from the difference:
# the Gram-matrix form loses them to cancellation (an error of ~1e-16 in d^2 is 1e-8 in d).
_REFINE_BELOW = 1e-4
# Elements per temporary array in the chunked computations (~16 MB of float64).
_CHUNK_ELEMENTS = 1 << 21

# (rows, bins, parameters): parameters (rings, samples, mapping, channels, radius ratios) of a
# Descriptor, None for raw arrays, which match any descriptor of their shape.
_Key = tuple[int, int, tuple | None]
_KEY_NAMES = ("rings", "samples", "mapping (codes)", "channels", "radii (relative to the largest)")


def check_metric(metric: str) -> str:
    """``metric`` as its name in :data:`METRICS` (any case), or a ParameterError naming them.

    Called by every function that takes a metric before any work, so that a misspelt metric
    is refused before a collection is described or a mesh is located.
    """
    name = metric.lower() if isinstance(metric, str) else metric
    if name not in METRICS:
        raise ParameterError(f"unknown metric {metric!r}: use one of {', '.join(METRICS)}")
    return name


def _key(d: Descriptor) -> _Key:
    ratios = tuple(round(r / d.radius, 6) for r in d.radii)
    return (*d.matrix.shape, (d.rings, d.samples, d.mapping, d.channels, ratios))


def _describe_key(key: _Key) -> str:
    if key[2] is None:  # a raw matrix: its rows are read as rings
        return f"rings={key[0]}, samples={key[1] - 1}, mapping=any"
    rings, samples, mapping, channels, ratios = key[2]
    text = f"rings={rings}, samples={samples}, mapping={mapping!r}"
    if channels:
        text += f", channels={list(channels)}"
    if ratios:
        text += f", radii={list(ratios)} x R_max"
    return text


def _mismatch(a: _Key, b: _Key) -> str | None:
    """None when compatible, else the name of the first parameter that differs."""
    if a[2] is not None and b[2] is not None:
        for name, x, y in zip(_KEY_NAMES, a[2], b[2], strict=True):
            if x != y:
                return name
    return None if a[:2] == b[:2] else "matrix shape"


def _compatible(a: _Key, b: _Key) -> bool:
    return _mismatch(a, b) is None


def _check_raw(matrices: np.ndarray, what: str) -> None:
    """Raw arrays must be descriptor matrices: finite, non-negative, rows summing to 1."""
    if matrices.shape[-1] < 2 or matrices.shape[-2] < 1:
        raise ParameterError(
            f"{what} must have shape (rings, samples + 1) with at least 1 ring and 2 bins, got "
            f"{matrices.shape[-2:]}: pass Descriptor.matrix"
        )
    if not np.isfinite(matrices).all() or (matrices < 0).any():
        raise ParameterError(
            f"{what} must hold finite non-negative frequencies: pass Descriptor.matrix"
        )
    sums = matrices.sum(axis=-1)
    if sums.size and np.abs(sums - 1.0).max() > _ROW_SUM_TOLERANCE:
        raise ParameterError(
            f"every row of {what} must sum to 1 (one distribution per ring), found a row "
            f"summing to {sums.ravel()[np.abs(sums - 1.0).argmax()]:.6g}: divide each row by "
            "its sum, or pass Descriptor.matrix"
        )


def _one(item: DescriptorLike, what: str) -> tuple[np.ndarray, _Key]:
    if isinstance(item, Descriptor):
        return item.matrix, _key(item)
    m = np.asarray(item)
    if m.ndim != 2 or not (
        np.issubdtype(m.dtype, np.floating) or np.issubdtype(m.dtype, np.integer)
    ):
        raise ParameterError(
            f"{what} must be a Descriptor or a (rings, samples + 1) numeric array, got "
            f"{type(item).__name__} of shape {m.shape}: pass Descriptor objects"
        )
    m = m.astype(np.float64)
    _check_raw(m, what)
    return m, (*m.shape, None)


def _stack(items: Iterable[DescriptorLike] | np.ndarray, what: str) -> tuple[np.ndarray, _Key]:
    """Descriptors (or raw matrices, or an (N, rings, bins) stack) as one float64 stack."""
    if isinstance(items, Descriptor) or (isinstance(items, np.ndarray) and items.ndim != 3):
        raise ParameterError(
            f"{what} must be a sequence of descriptors or an (N, rings, samples + 1) array, got "
            f"a single {'Descriptor' if isinstance(items, Descriptor) else 'array'}: wrap it "
            "in a list, or use distance() for one pair"
        )
    if isinstance(items, np.ndarray):
        if not (np.issubdtype(items.dtype, np.floating) or np.issubdtype(items.dtype, np.integer)):
            raise ParameterError(f"{what} must be numeric, got dtype {items.dtype}")
        stack = items.astype(np.float64)
        _check_raw(stack, what)
        return stack, (*stack.shape[1:], None)
    matrices, key = [], None
    for i, item in enumerate(items):
        m, k = _one(item, f"{what}[{i}]")
        if key is None:
            key = k
        elif not _compatible(key, k):
            raise IncompatibleDescriptorsError(
                f"{what}[{i}] has {_describe_key(k)} but {what}[0] has {_describe_key(key)} "
                f"(they differ in {_mismatch(key, k)}): compute all descriptors with the same "
                "rings, samples, codes, channels and radii"
            )
        elif key[2] is None:
            key = k
        matrices.append(m)
    if key is None:
        return np.zeros((0, 0, 0)), (0, 0, None)
    return np.stack(matrices), key


def _check_pair(key_a: _Key, key_b: _Key, name_a: str, name_b: str) -> None:
    if not _compatible(key_a, key_b):
        raise IncompatibleDescriptorsError(
            f"{name_a} has {_describe_key(key_a)} but {name_b} has {_describe_key(key_b)} "
            f"(they differ in {_mismatch(key_a, key_b)}): descriptors are comparable only "
            "when computed with the same rings, samples, codes, channels and radii; recompute "
            "one of them"
        )


def _embedding(stack: np.ndarray, metric: str) -> np.ndarray:
    """Flat per-descriptor vectors in which the metric is Euclidean (or L1 for EMD)."""
    n, rows = stack.shape[0], stack.shape[1]
    if metric == "bhattacharyya":
        # Hellinger: d = |sqrt(D_A / rows) - sqrt(D_B / rows)| / sqrt(2) (rows = N_r for one
        # channel and one radius); the 1/sqrt(2) is folded into the embedding.
        return np.sqrt(stack / (2.0 * rows)).reshape(n, -1)
    if metric == "euclidean":
        return stack.reshape(n, -1)
    return np.cumsum(stack, axis=2).reshape(n, -1)  # emd: L1 between per-ring CDFs


def distance(a: DescriptorLike, b: DescriptorLike, metric: str = "bhattacharyya") -> float:
    """Distance between two edgeLBP descriptors.

    Parameters
    ----------
    a, b : Descriptor or array_like, shape (rings, samples + 1)
        Raw matrices must be finite, non-negative, with rows summing to 1; they match a
        Descriptor of any mapping with the same shape.
    metric : {'bhattacharyya', 'euclidean', 'emd'}

    Returns
    -------
    float
        Non-negative; exactly 0 for identical descriptors. Bhattacharyya lies in [0, 1]; it is
        computed as |sqrt(D_A / rows) - sqrt(D_B / rows)| / sqrt(2) (rows = N_r for one
        channel and one radius), which equals
        sqrt(1 - sum sqrt(D_A D_B) / rows) when the rows sum to 1 and keeps its accuracy for
        nearly identical descriptors.

    Raises
    ------
    ParameterError
        Unknown metric, or a malformed matrix.
    IncompatibleDescriptorsError
        Different rings, samples, mapping, channels or radii (the message names which).
    """
    metric = check_metric(metric)
    ma, key_a = _one(a, "a")
    mb, key_b = _one(b, "b")
    _check_pair(key_a, key_b, "a", "b")
    xa = _embedding(ma[None], metric)[0]
    xb = _embedding(mb[None], metric)[0]
    diff = xa - xb
    if metric == "emd":
        return float(np.abs(diff).sum())
    return float(np.sqrt(diff @ diff))


def _squared_euclidean(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """All squared Euclidean distances between the rows of x and y, accurate near zero."""
    nx = np.einsum("ij,ij->i", x, x)
    ny = np.einsum("ij,ij->i", y, y)
    scale = nx[:, None] + ny[None, :]
    d2 = scale - 2.0 * (x @ y.T)
    np.maximum(d2, 0.0, out=d2)
    # Redo the entries that cancellation may have spoiled from the differences themselves.
    rows, cols = np.nonzero(d2 <= _REFINE_BELOW * scale)
    step = max(1, _CHUNK_ELEMENTS // max(1, x.shape[1]))
    for s in range(0, len(rows), step):
        r, c = rows[s : s + step], cols[s : s + step]
        diff = x[r] - y[c]
        d2[r, c] = np.einsum("ij,ij->i", diff, diff)
    return d2


def _l1(x: np.ndarray, y: np.ndarray, upper_only: bool) -> np.ndarray:
    """All L1 distances between the rows of x and y, by chunked broadcasting.

    With ``upper_only`` (x is y) a row block is compared only with the rows from its own first
    row on; the caller mirrors the upper triangle.
    """
    n, m, k = x.shape[0], y.shape[0], x.shape[1]
    out = np.zeros((n, m))
    rows_per_chunk = max(1, _CHUNK_ELEMENTS // max(1, m * k))
    buffer = np.empty((rows_per_chunk, m, k))
    for start in range(0, n, rows_per_chunk):
        stop = min(n, start + rows_per_chunk)
        first = start if upper_only else 0
        buf = buffer[: stop - start, : m - first]
        np.subtract(x[start:stop, None, :], y[None, first:, :], out=buf)
        np.abs(buf, out=buf)
        out[start:stop, first:] = buf.sum(axis=2)
    return out


def distance_matrix(
    descriptors: Iterable[DescriptorLike] | np.ndarray,
    metric: str = "bhattacharyya",
    others: Iterable[DescriptorLike] | np.ndarray | None = None,
) -> np.ndarray:
    """All pairwise distances, vectorised.

    Parameters
    ----------
    descriptors : sequence of Descriptor or of (rings, samples + 1) arrays, or an array of shape
        (N, rings, samples + 1)
    metric : {'bhattacharyya', 'euclidean', 'emd'}
        As in :func:`distance`.
    others : same kinds as ``descriptors``, optional
        When given, distances from each of ``descriptors`` to each of ``others``; otherwise
        among ``descriptors`` themselves.

    Returns
    -------
    numpy.ndarray of float64, shape (N, N) or (N, M)
        ``out[i, j] == distance(descriptors[i], others[j])`` up to rounding (about 1e-12
        relative). Without ``others`` the matrix is exactly symmetric with an exactly zero
        diagonal.

    Raises
    ------
    ParameterError
        Unknown metric; malformed input.
    IncompatibleDescriptorsError
        Descriptors with different rings, samples, mapping, channels or radii.

    Notes
    -----
    Bhattacharyya and Euclidean use the Gram-matrix form |x|^2 + |y|^2 - 2 x.y (for
    Bhattacharyya in the embedding x = sqrt(D / (2 rows))), with near-zero entries recomputed
    from the differences; EMD broadcasts the L1 distance between the per-ring CDFs in chunks of
    a few MB. A 1,000 x 1,000 matrix with rings=5, samples=15 takes well under a second.
    """
    metric = check_metric(metric)
    stack_a, key_a = _stack(descriptors, "descriptors")
    if others is None:
        stack_b, key_b = stack_a, key_a
    else:
        stack_b, key_b = _stack(others, "others")
        if len(stack_a) and len(stack_b):
            _check_pair(key_a, key_b, "descriptors", "others")
    n, m = len(stack_a), len(stack_b)
    if n == 0 or m == 0:
        return np.zeros((n, m))
    x = _embedding(stack_a, metric)
    y = x if others is None else _embedding(stack_b, metric)
    if metric == "emd":
        out = _l1(x, y, upper_only=others is None)
    else:
        out = np.sqrt(_squared_euclidean(x, y))
    if others is None:
        out = np.triu(out, 1)
        out = out + out.T
    return out

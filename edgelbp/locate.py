"""Where on a mesh a pattern is: the distance of each vertex's neighbourhood to a query.

:func:`locate` computes the edgeLBP codes of the mesh once (one :func:`~edgelbp.edge_lbp`
call), pools each vertex's codes over a surface window about it into a descriptor matrix (as
:func:`~edgelbp.describe` does for a whole mesh), measures its distance to the query
descriptor, and thresholds the distances into a region.

Windows. The window of v holds the vertices reached from v over mesh edges without leaving
the open ball of radius ``window`` about v (:mod:`edgelbp._kernels.windows`). It is the
Euclidean ball restricted to the connected piece of surface about v, as the rings are: two
sheets closer than ``window`` never share a window. Each window is walked once, breadth first,
so the cost per vertex is proportional to the window's vertex count; no window is compared
with another, so the whole is linear in the mesh size for a given window.

Too few vertices. A window's histogram is trusted only when it counts at least
``min_vertices`` admissible vertices (default 4 (samples + 1), 64 for P = 15): an average of 4
counts per bin, the usual floor for comparing a histogram with a distribution. Below it, the
sampling noise alone dominates: a histogram of B bins estimated from n samples lies at an
expected squared Hellinger (Bhattacharyya) distance of about (B - 1) / (8 n) from its own
distribution, so a distance of about 0.17 at n = 4 B, and about 0.06 at n = 600 (the windows of
2.5 R_max on the 20K-vertex pattern datasets), where the distances between windows of two
photographs lie around 0.05-0.15. So the minimum only rules out meaningless windows; choose
``window`` so that windows hold a few hundred vertices. Vertices below the minimum get
distance NaN and are never in the region.

The region. Three rules (``rule=``); 'background' and 'otsu' cut a per-vertex score by
Otsu's threshold (the split of the scores' histogram into two classes of least within-class
variance), 'cut' labels the vertices by a minimum graph cut, starting from 'background':

- ``'cut'`` (the default): the windows' score blurs the region's border by about a window
  (3.75 R_max), so, once 'background' has found the region and the background model b, each
  vertex is judged on its own evidence: the log-likelihood ratio of its own codes, query q
  against b, summed over the rings of both radii (:func:`code_evidence`), plus
  ``signal_weight`` times that of its own tones, region against rest (:func:`signal_ratio`),
  averaged over ``cut_smooth`` (default R_max / 2) and divided by its noise (its standard
  deviation within the region and within the rest, pooled), plus ``cut_window_weight``
  (default 0.25) times the 'background' score's margin below its threshold (in standard
  deviations: the window's steadier verdict). One vertex's evidence is weak, so the labelling
  is spatially regularised: the region is the exact minimum of a Potts energy over the mesh
  edges, that unary plus ``beta`` (default 3) per edge cut by the border (:func:`cut_region`,
  one min s-t cut [BJ01]_, [BVZ01]_). In units of its noise, the evidence weighs against
  ``beta`` and the margin alike whether it is strong (photographs, whose tones differ) or weak
  and noisy (black and white, where only the codes differ: its noise is about 2.4 times the
  photographs' in the median). The score, for ranking vertices (an AUC, a threshold of one's own),
  is minus the same evidence plus 1.5 times the margin (:data:`CUT_SCORE_WINDOW_WEIGHT`): it has
  no Potts term to steady it, so the window's smooth verdict weighs more there (chosen on the same
  pick halves: mean AUC 0.962 against 0.935 with the unary's 0.25). Where 'background' finds no
  region (or all of the mesh), the cut has no start and keeps it. Windows and the cut both follow
  mesh edges only: no region crosses a gap between two sheets. The parameters were chosen on the
  pick halves of the photograph and black-and-white two-pattern sets (beta and cut_smooth per mesh
  edge and vertex on their ~20K-vertex models, whose mean edge is about R_max / 6: on a much finer
  or coarser mesh the same beta weighs the border differently).
- ``'background'``: score(v) = d(w_v, q) - d(w_v, b), the distance of v's
  window to the query q minus its distance to a background model b of the same mesh, the code
  histogram of the admissible vertices currently judged outside the region; b starts as the
  whole mesh's histogram and is re-estimated until the region settles
  (:func:`background_score`). A window's distance to q also carries what q does not share
  with this mesh (its own sampling, palette and fragment) and the noise of the window's small
  sample; both terms carry the small-sample part, and only b shares the mesh, so the
  difference ranks windows by pattern rather than by those.
  Then two steps refine it (both chosen on half of the photograph two-pattern set):
  ``smooth``, the score is averaged over each vertex's window of that radius (default the
  window) and cut again by Otsu, which steadies it where the window's sample is noisy; and
  ``signal_weight`` (default 1), the tones: the histograms of the signal itself (16 bins over
  its range on the mesh) inside and outside that region, learned on this mesh, give each
  vertex a log-likelihood ratio, averaged over its window (:func:`signal_score`); the final
  score is the averaged score minus its threshold over its standard deviation, minus w times
  the tones over theirs, cut by Otsu, with w = ``signal_weight`` x min(1, 2 d'(tones) /
  d'(score)), d' Fisher's separation of the region (|mean in - mean out| / pooled standard
  deviation): the tones weigh as much as the codes at most, and next to nothing where both
  patterns share their tones. The codes find the region from the query; the tones, which the
  query cannot give (another mesh has other colours), come from the mesh once the region is
  roughly known.
- ``'otsu'``: score = distance, the region its Otsu cut (the rule before the two-model score).

Several radii. A query described at several radii (``describe(..., radius=[r1, r2])``) has
the codes of each radius pooled side by side, each counted over the vertices admissible at
its radius, as :func:`~edgelbp.describe` stacks them. The CLI, the plugin and the viewer
describe a sample mesh at R_max / 2 and R_max (:data:`QUERY_SCALES`): the finer codes tell
some photographs apart that R_max alone confuses.

On the photograph two-pattern set (``docs/results/localisation-metrics.md``, window 3.75
R_max, each step chosen on half of its base shapes) 'background' lifts the mean ROC AUC from
0.861 (the two-model score alone, one radius) to 0.903 and the IoU from 0.546 to 0.622 (0.825
to 0.866 and 0.530 to 0.606 on the held-out half), and 'cut' to 0.921 and 0.729 (0.883 and
0.718 held out), short of the targets (0.95, 0.8): docs/method.md says why. On the
black-and-white set 'cut' has the best region (IoU 0.741 against 0.664 for 'background') and
ranks as well (AUC 0.937 against 0.935). The rules assume
the mesh carries the pattern *and* something else; on a mesh covered by one pattern they
still split it in two, so pass a fixed ``threshold`` there (a distance, e.g. one measured
between two samples of the pattern).

References
----------
.. [BJ01] Y. Boykov and M.-P. Jolly, "Interactive graph cuts for optimal boundary & region
   segmentation of objects in N-D images", ICCV 2001.
.. [BVZ01] Y. Boykov, O. Veksler and R. Zabih, "Fast approximate energy minimization via
   graph cuts", IEEE TPAMI 23(11), 2001.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike

from ._kernels import windows as _kernels
from ._parameters import check_int
from ._parameters import check_radius as _check_radius
from ._progress import bar_factory
from .admissibility import no_admissible_error
from .descriptor import Descriptor, n_bins, ring_bins
from .distances import check_metric, distance_matrix
from .errors import ParameterError
from .mesh import Topology, topology
from .rings import EdgeLBPResult, edge_lbp
from .signals import CHANNEL_SIGNALS, compute_signal

__all__ = [
    "QUERY_SCALES",
    "RULES",
    "LocateResult",
    "background_score",
    "code_evidence",
    "check_signal",
    "code_histogram",
    "cut_region",
    "locate",
    "otsu_threshold",
    "pool_windows",
    "query_radii",
    "signal_ratio",
    "threshold_region",
    "window_distance",
    "window_mean",
]

_CHUNK = 1 << 16  # windows per distance call: bounds the (chunk, rings, bins) histograms
# Windows pooled per kernel call: Ctrl-C and the bar act between calls (0.5-1 s a call on a
# 100K torus at window 2 R_max, 2 threads; the same time in all as 1 << 16 a call).
_POOL_CHUNK = 1 << 14
_OTSU_BINS = 256
_RADIUS_TOLERANCE = 1e-6  # relative: a radius read back from a file or a percentage
#: The region rules of :func:`locate` (module docstring).
RULES = ("cut", "background", "otsu")
#: The radii, as fractions of R_max, a sample mesh is described at to be a query (the CLI, the
#: plugin, the viewer, the experiment): R_max / 2 and R_max (module docstring).
QUERY_SCALES = (0.5, 1.0)
_ITERATIONS = 10  # most two-class reassignments (one distance pass each)
_SIGNAL_BINS = 16  # bins of the signal's histograms in and out of the region (signal_score)
#: Rule 'cut' defaults (chosen on the pick halves of the photograph and black-and-white
#: two-pattern sets, module docstring): the Potts weight per mesh edge, the evidence's
#: smoothing radius in radii, the weight of the window score in the unary and in the score.
CUT_BETA = 3.0
CUT_SMOOTH_RADII = 0.5
CUT_WINDOW_WEIGHT = 0.25
CUT_SCORE_WINDOW_WEIGHT = 1.5
_QUERY_FLOOR = 1e-3  # added to each bin of the query's histograms before the log (no log 0)
_CUT_SCALE = 2**30  # the cut's capacities are integers summing to at most about this


@dataclass(frozen=True, eq=False)
class LocateResult:
    """Per-vertex localisation of a query pattern on a mesh, as :func:`locate` returns it.

    Attributes
    ----------
    distance : ndarray of float64, shape (n,)
        Distance, under ``metric``, between the query descriptor and the descriptor matrix
        pooled over the window of each vertex; NaN where the window has fewer than
        ``min_vertices`` admissible vertices.
    score : ndarray of float64, shape (n,)
        The per-vertex score the region thresholds (lower: more likely in the region; NaN
        where the distance is). Rule 'background': ``distance - d(w_v, background)``,
        averaged over each window of radius ``smooth`` and, with ``signal_weight`` > 0,
        standardised with the signal's tones subtracted (module docstring); rules 'otsu' and
        'fixed': ``distance`` itself; rule 'cut': minus the per-vertex evidence (averaged over
        ``cut_smooth``, in units of its noise) plus 1.5 times the 'background' score's margin
        below its threshold (module docstring). Rank vertices by it (e.g. for a ROC AUC).
    region : ndarray of bool, shape (n,)
        ``score <= threshold``, except for rule 'cut': the minimum cut of the Potts energy
        whose unary is the same evidence plus ``cut_window_weight`` times that margin
        (:func:`cut_region`); False where the distance is NaN.
    threshold : float
        The cut on ``score``: Otsu's threshold of the scores for 'background' and of the
        distances for 'otsu', the given distance for 'fixed'; 0 for 'cut' (the unary's
        sign, the region at ``beta`` = 0).
    background : ndarray of float64, shape (rings x radii, samples + 1; + 2 for riu2), or None
        Rule 'background': the background model b, the per-ring code histogram of the
        admissible vertices outside the region; None for the other rules.
    window_count : ndarray of int32, shape (n,)
        Admissible vertices in each window (the fewest of any radius, for several).
    codes : EdgeLBPResult
        The per-vertex codes that were pooled (of the largest radius, for a query of several).
    radius, window : float
        R_max (the largest radius) and the window radius (model units).
    radii : tuple of float
        Every radius whose codes were pooled, increasing (the query's; ``(radius,)`` for one).
    smooth : float
        Radius of the windows the 'background' score was averaged over before the cut (0: not
        averaged; module docstring).
    signal_weight : float
        Weight of the signal's tones, learned on the mesh, in the 'background' score (0: codes
        only; module docstring).
    rings, samples : int
    signal, metric : str
    min_vertices : int
    threshold_rule : str
        'background', 'otsu', 'cut' or 'fixed' (module docstring).
    query : str
        The query descriptor's name.
    beta, cut_smooth, cut_window_weight : float
        Rule 'cut': the Potts weight per mesh edge, the radius the per-vertex evidence was
        averaged over (0: none) and the weight of the window score in the unary (0 for the
        other rules).
    """

    distance: np.ndarray
    score: np.ndarray
    region: np.ndarray
    threshold: float
    background: np.ndarray | None
    window_count: np.ndarray
    codes: EdgeLBPResult
    radius: float
    window: float
    radii: tuple[float, ...]
    smooth: float
    signal_weight: float
    rings: int
    samples: int
    signal: str
    metric: str
    min_vertices: int
    threshold_rule: str
    query: str
    beta: float = 0.0
    cut_smooth: float = 0.0
    cut_window_weight: float = 0.0

    @property
    def parameters(self) -> dict[str, Any]:
        """The parameters as plain Python values (for files and reports)."""
        names = ("radius", "window", "rings", "samples", "signal", "metric", "min_vertices")
        names += ("radii", "smooth", "signal_weight", "beta", "cut_smooth", "cut_window_weight")
        out = {name: getattr(self, name) for name in names}
        out.update(threshold=self.threshold, threshold_rule=self.threshold_rule, query=self.query)
        return out


def otsu_threshold(values: ArrayLike) -> float:
    """Otsu's threshold of the finite entries of ``values`` (256-bin histogram).

    Returns an edge between two bins, so ``values <= t`` is the lower class (the middle edge
    when several splits tie, as across an empty stretch of the histogram);
    the largest value when fewer than two distinct values are finite, or when they differ by
    rounding only (too few representable steps between them for 256 bins: the scores of a
    uniformly coloured mesh); NaN when none is.

    References
    ----------
    .. [1] N. Otsu, "A threshold selection method from gray-level histograms", IEEE Trans.
       Systems, Man and Cybernetics 9(1), 1979.
    """
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    lo, hi = float(x.min()), float(x.max())
    if not hi - lo > _OTSU_BINS * np.spacing(max(abs(lo), abs(hi))):
        return hi
    counts, edges = np.histogram(x, bins=_OTSU_BINS, range=(lo, hi))
    centres = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(counts)[:-1].astype(np.float64)
    w1 = x.size - w0
    s0 = np.cumsum(counts * centres)[:-1]
    m0 = s0 / np.maximum(w0, 1)
    m1 = (float((counts * centres).sum()) - s0) / np.maximum(w1, 1)
    between = w0 * w1 * (m0 - m1) ** 2
    # Thresholds in an empty stretch of the histogram split alike: take the middle of the
    # first run of (near-)maximal ones, not its lower end.
    best = np.flatnonzero(between >= between.max() * (1.0 - 1e-12))
    breaks = np.flatnonzero(np.diff(best) > 1)
    last = best[breaks[0]] if breaks.size else best[-1]
    return float(0.5 * (edges[1 + best[0]] + edges[1 + last]))


def _vertex_adjacency(topo: Topology) -> tuple[np.ndarray, np.ndarray]:
    # The other end of each edge of each vertex, in the CSR order of vertex_edge_idx.
    ends = topo.edges[topo.vertex_edge_idx]
    owner = np.repeat(np.arange(topo.n_vertices), np.diff(topo.vertex_edge_ptr))
    other = np.where(ends[:, 0] == owner, ends[:, 1], ends[:, 0])
    return np.ascontiguousarray(topo.vertex_edge_ptr, np.int64), other.astype(np.int32)


def query_radii(radius: float) -> list[float]:
    """The radii to describe a sample mesh at for a query of R_max ``radius`` (QUERY_SCALES)."""
    return [scale * radius for scale in QUERY_SCALES]


def _check_window(window: Any) -> float:
    try:
        return _check_radius(window)
    except ParameterError:
        raise ParameterError(
            f"window must be a positive finite length in model units, got {window!r}: a few "
            "times the radius is a good start"
        ) from None


def pool_windows(
    vertices: ArrayLike | Topology,
    faces: ArrayLike | None,
    labels: ArrayLike,
    admissible: ArrayLike,
    nbins: int,
    window: float,
    *,
    progress: bool | Callable[..., Any] = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Histograms of per-vertex labels pooled over the surface window of every vertex.

    Parameters
    ----------
    vertices : array_like (n, 3) or Topology
        The mesh (``faces`` is ignored for a Topology).
    faces : array_like (m, 3) or None
    labels : array_like of int, shape (n, k)
        k labels per vertex in 0..nbins - 1 where admissible, e.g. ``EdgeLBPResult.values``
        (one per ring), or a quantised colour (k = 1).
    admissible : array_like of bool, shape (n,) or (n, k)
        The vertices that count (e.g. ``EdgeLBPResult.admissible``), for all labels or per
        label (codes of several radii, each radius with its own admissible vertices).
    nbins : int
        Bins per label (samples + 1 for codes).
    window : float
        Radius of the window's ball (model units).
    progress : bool or tqdm-like class
        True: a tqdm bar over chunks of vertices, on stderr when it is a terminal; a tqdm-like
        class (``tqdm.notebook.tqdm``): that bar.

    Returns
    -------
    counts : ndarray of int32, shape (n, k, nbins)
        ``counts[v, j, c]``: vertices of v's window admissible for label j whose label j is c.
    window_count : ndarray of int32, shape (n,)
        Admissible vertices of each window (every ``counts[v, j]`` sums to it); with
        per-label admissibility, the fewest of any label.

    Notes
    -----
    The window is defined in the module docstring. Integer counts: bit-identical for any
    thread count.
    """
    window = _check_window(window)
    topo = vertices if isinstance(vertices, Topology) else topology(vertices, faces)
    n = topo.n_vertices
    values = np.asarray(labels)
    adm = np.asarray(admissible, dtype=np.bool_)
    if values.ndim != 2 or values.shape[0] != n or adm.shape not in ((n,), values.shape):
        raise ParameterError(
            f"labels must have shape ({n}, k) and admissible ({n},) or ({n}, k) for this "
            f"{n}-vertex mesh, got {values.shape} and {adm.shape}: pass the edge_lbp result "
            "of this mesh"
        )
    adm = np.ascontiguousarray(np.broadcast_to(adm.reshape(n, -1), values.shape))
    nbins = int(nbins)
    if adm.any() and not (0 <= values[adm].min() and values[adm].max() < nbins <= 32767):
        raise ParameterError(f"admissible labels must lie in 0..{nbins - 1}")
    values = np.ascontiguousarray(values, dtype=np.int16)
    ptr, adj = _vertex_adjacency(topo)
    counts = np.empty((n, values.shape[1] * nbins), np.int32)
    window_count = np.empty(n, np.int32)
    blocks = 4 * numba.get_num_threads()
    starts = bar_factory(progress)(range(0, n, _POOL_CHUNK), desc="windows", unit="chunk")
    for s in starts:
        chunk = np.arange(s, min(n, s + _POOL_CHUNK), dtype=np.int64)
        c, k = _kernels.pool_counts(
            topo.vertices, ptr, adj, values, adm, window, nbins, chunk, blocks
        )
        counts[chunk] = c
        window_count[chunk] = k
    return counts.reshape(n, values.shape[1], nbins), window_count


def window_mean(
    vertices: ArrayLike | Topology,
    faces: ArrayLike | None,
    values: ArrayLike,
    window: float,
) -> np.ndarray:
    """Mean of the finite per-vertex ``values`` over the surface window of every vertex.

    Parameters
    ----------
    vertices : array_like (n, 3) or Topology
        The mesh (``faces`` is ignored for a Topology).
    faces : array_like (m, 3) or None
    values : array_like of float, shape (n,)
        NaN entries are left out of every mean.
    window : float
        Radius of the window's ball (model units), the windows of :func:`pool_windows`.

    Returns
    -------
    ndarray of float64, shape (n,)
        NaN where a window holds no finite value. Each window is summed in the order of its
        walk, which depends on the mesh alone: the same bits for any thread count.
    """
    window = _check_window(window)
    topo = vertices if isinstance(vertices, Topology) else topology(vertices, faces)
    x = np.ascontiguousarray(values, dtype=np.float64)
    if x.shape != (topo.n_vertices,):
        raise ParameterError(f"values must have shape ({topo.n_vertices},), got {x.shape}")
    ptr, adj = _vertex_adjacency(topo)
    # One call for all vertices: unlike pooled counts, the means take one float each.
    every = np.arange(topo.n_vertices, dtype=np.int64)
    blocks = 4 * numba.get_num_threads()
    return _kernels.mean_over_windows(topo.vertices, ptr, adj, x, window, every, blocks, False)


def window_distance(
    counts: np.ndarray,
    window_count: np.ndarray,
    query: Descriptor | ArrayLike,
    metric: str,
    min_vertices: int,
) -> np.ndarray:
    """Distance of each pooled histogram (normalised per row) to ``query``; NaN below the min."""
    distance = np.full(len(window_count), np.nan)
    ok = np.flatnonzero(window_count >= min_vertices)
    for s in range(0, ok.size, _CHUNK):
        idx = ok[s : s + _CHUNK]
        pooled = counts[idx].astype(np.float64)
        pooled /= pooled.sum(axis=2, keepdims=True)  # each row its own admissible count
        distance[idx] = distance_matrix(pooled, metric, others=[query])[:, 0]
    return distance


def threshold_region(distance: np.ndarray, threshold: float | str) -> tuple[np.ndarray, float]:
    """The region ``distance <= t`` and t (Otsu's for 'otsu'); NaN distances are outside."""
    t = otsu_threshold(distance) if isinstance(threshold, str) else float(threshold)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(distance, nan=np.inf) <= t, t


def code_histogram(labels: np.ndarray, mask: np.ndarray, nbins: int) -> np.ndarray | None:
    """Per-ring histogram (rows summing to 1) of ``labels[mask]``; None when mask is empty.

    ``mask`` is (n,) for all columns of ``labels`` (n, k) or (n, k) for each its own (codes
    of several radii); None when any column has no vertex.
    """
    counts = _code_counts(labels, mask, nbins)
    totals = counts.sum(axis=1, keepdims=True)
    return None if (totals == 0).any() else counts / totals


def _code_counts(labels: np.ndarray, mask: np.ndarray, nbins: int) -> np.ndarray:
    """(k, nbins) int64 counts of each column of ``labels`` over ``mask`` ((n,) or (n, k))."""
    labels = np.asarray(labels)
    mask = np.broadcast_to(np.asarray(mask).reshape(len(labels), -1), labels.shape)
    return np.stack(
        [
            np.bincount(labels[mask[:, k], k].astype(np.int64), minlength=nbins)
            for k in range(labels.shape[1])
        ]
    )


def background_score(
    counts: np.ndarray,
    window_count: np.ndarray,
    labels: np.ndarray,
    admissible: np.ndarray,
    query: Descriptor | ArrayLike,
    metric: str,
    min_vertices: int,
    distance: np.ndarray | None = None,
    iterations: int = _ITERATIONS,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray | None]:
    """The two-model score d(w_v, q) - d(w_v, b) and its region, by Otsu's threshold.

    Parameters
    ----------
    counts, window_count : ndarray
        As :func:`pool_windows` returns them.
    labels, admissible : ndarray
        The per-vertex labels that were pooled (``EdgeLBPResult.values``, or those of several
        radii side by side) and which count ((n,), or (n, k) per label).
    query : Descriptor or (rings, bins) array
    metric : str
    min_vertices : int
        Windows with fewer admissible vertices get a NaN score and stay outside.
    distance : ndarray, optional
        :func:`window_distance` to ``query``, if already computed.
    iterations : int
        Most reassignments (it stops earlier when the region no longer changes).

    Returns
    -------
    score : ndarray of float64, shape (n,)
        Negative where the window is nearer the query than the background.
    region : ndarray of bool, shape (n,)
        ``score <= threshold``.
    threshold : float
        Otsu's threshold of the finite scores.
    background : ndarray of float64, shape (rings, bins), or None
        The background model b that gave the score: the per-ring histogram of the labels of
        the admissible vertices outside the region of the step before (the same region at a
        fixed point); None when no vertex is admissible.

    Notes
    -----
    b starts as the histogram of the whole mesh; each step splits the scores by Otsu's
    threshold and recomputes b from the vertices left outside, until the region no longer
    changes or flips back (a two-class assignment, k-means-like, with one centre fixed to the
    query). Both models are compared with the same window, so what the window's small sample
    adds to a distance is common to both terms and cancels from the score; and b shares the
    mesh's own sampling and palette, which the query (another model) does not. The cut is
    Otsu's rather than 0: the query's distance to its own pattern on another mesh is not 0,
    so ``score < 0`` shrinks the region as the window grows (IoU 0.46, 0.36, 0.23 at window
    2.5, 3.75, 5 R_max on the photograph two-pattern set, against 0.53, 0.55, 0.51 with
    Otsu's cut).
    """
    if distance is None:
        distance = window_distance(counts, window_count, query, metric, min_vertices)
    nbins = counts.shape[2]
    adm = np.asarray(admissible, dtype=bool)
    background = code_histogram(labels, adm, nbins)
    if background is None:  # no admissible vertex: no window has a distance either
        return distance.copy(), np.zeros(len(distance), dtype=bool), math.nan, None
    region = before = None
    for step in range(max(1, iterations)):
        score = distance - window_distance(counts, window_count, background, metric, min_vertices)
        new, t = threshold_region(score, "otsu")
        # A fixed point, or a 2-cycle (Otsu's cut is a bin edge: it can flip a few vertices).
        if any(r is not None and np.array_equal(new, r) for r in (region, before)):
            region = new
            break
        before, region = region, new
        outside = code_histogram(
            labels, adm & ~(region if adm.ndim == 1 else region[:, None]), nbins
        )
        if outside is None or step == iterations - 1:  # keep the b that gave the score
            break
        background = outside
    return score, region, t, background


def signal_ratio(values: ArrayLike, region: np.ndarray, bins: int = _SIGNAL_BINS) -> np.ndarray:
    """Per-vertex log-likelihood ratio of the signal, region against rest (0 where not finite).

    The signal's values are cut into ``bins`` equal bins over their range on the mesh; the
    histograms of the bins inside ``region`` and outside (plus one per bin, so no bin is
    empty) give each vertex log p_in(bin) - log p_out(bin). High: the vertex has the tones of
    the region.
    """
    x = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(x)
    lo, hi = float(x[finite].min()), float(x[finite].max())
    label = np.clip(((x - lo) / max(hi - lo, 1e-300) * bins).astype(np.int64), 0, bins - 1)
    label[~finite] = 0
    p_in = np.bincount(label[finite & region], minlength=bins) + 1.0
    p_out = np.bincount(label[finite & ~region], minlength=bins) + 1.0
    ratio = np.log(p_in / p_in.sum()) - np.log(p_out / p_out.sum())
    return np.where(finite, ratio[label], 0.0)


def signal_score(
    topo: Topology,
    values: np.ndarray,
    region: np.ndarray,
    window: float,
    bins: int = _SIGNAL_BINS,
) -> np.ndarray:
    """Window mean of :func:`signal_ratio` (the tones; NaN signal values left out)."""
    ratio = signal_ratio(values, region, bins)
    return window_mean(topo, None, np.where(np.isfinite(values), ratio, np.nan), window)


def code_evidence(
    labels: np.ndarray,
    admissible: np.ndarray,
    query: Descriptor | ArrayLike,
    background_mask: np.ndarray,
    nbins: int,
) -> np.ndarray:
    """Per-vertex log-likelihood ratio of its own codes, query against background.

    sum over the code columns k admissible at v of log q_k(c_k(v)) - log b_k(c_k(v)): q the
    query's per-ring histograms (plus 1e-3 per bin, renormalised: no log 0), b the code
    histogram of the admissible vertices of ``background_mask`` (plus one count per bin),
    naive Bayes over the rings (and radii) as if the codes were independent.

    Parameters
    ----------
    labels : ndarray of int (n, k)
        The pooled codes (as :func:`background_score`).
    admissible : ndarray of bool (n,) or (n, k)
        Which count, for all columns or each its own.
    query : Descriptor or (k, nbins) array
    background_mask : ndarray of bool, shape (n,)
        The vertices judged outside the region.
    nbins : int

    Returns
    -------
    ndarray of float64, shape (n,)
        Positive where a vertex's codes are likelier under the query than the background.
    """
    q = np.asarray(query.matrix if isinstance(query, Descriptor) else query, np.float64)
    if q.shape != (labels.shape[1], nbins):
        raise ParameterError(
            f"the query has {q.shape} histograms but the codes {labels.shape[1]} columns of "
            f"{nbins} bins: pass the query the codes were computed for"
        )
    q = (q + _QUERY_FLOOR) / (q + _QUERY_FLOOR).sum(axis=1, keepdims=True)
    admissible = np.broadcast_to(np.reshape(admissible, (len(labels), -1)), labels.shape)
    b = _code_counts(labels, admissible & background_mask[:, None], nbins) + 1.0
    b /= b.sum(axis=1, keepdims=True)
    ratio = np.log(q) - np.log(b)
    column = np.arange(labels.shape[1])
    return np.where(admissible, ratio[column, labels], 0.0).sum(axis=1)


def cut_region(
    vertices: ArrayLike | Topology,
    faces: ArrayLike | None,
    unary: ArrayLike,
    beta: float,
) -> np.ndarray:
    """The labelling of least Potts energy over the mesh's edges, by one minimum s-t cut.

    Minimises E(x) = sum_v [x_v = 0] max(u_v, 0) + [x_v = 1] max(-u_v, 0) + beta * (number of
    mesh edges whose ends are labelled differently), x_v = 1 in the region, exactly: a
    two-label Potts energy is a graph cut [1]_, [2]_ (source to v of capacity max(u_v, 0),
    v to sink max(-u_v, 0), each mesh edge beta both ways). Only mesh edges join vertices, so
    two sheets that share no edge are labelled independently, however close.

    Parameters
    ----------
    vertices, faces
        The mesh, as for :func:`window_mean`.
    unary : array_like of float, shape (n,)
        Evidence for the region (positive: in); NaN counts as 0 (no evidence).
    beta : float
        Cost of each mesh edge cut by the region's border, in the unary's units (>= 0; 0:
        ``unary > 0``).

    Returns
    -------
    ndarray of bool, shape (n,)
        The source side of the cut: the smallest labelling of least energy (unique).

    Notes
    -----
    scipy's Dinic maximum flow takes integer capacities: they are the energies scaled so that
    all capacities sum to about 2^30 and rounded, so E is minimised to about 1e-9 of its
    scale. The source side of a minimum cut, the vertices reached from the source in the
    residual graph of a maximum flow, is the same for every maximum flow: the result does
    not depend on the solver's order, nor on any thread count.

    References
    ----------
    .. [1] Y. Boykov and M.-P. Jolly, "Interactive graph cuts for optimal boundary & region
       segmentation of objects in N-D images", ICCV 2001.
    .. [2] Y. Boykov, O. Veksler and R. Zabih, "Fast approximate energy minimization via graph
       cuts", IEEE TPAMI 23(11), 2001.
    """
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order, maximum_flow

    beta = _check_beta(beta)
    topo = vertices if isinstance(vertices, Topology) else topology(vertices, faces)
    n = topo.n_vertices
    u = np.nan_to_num(np.asarray(unary, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    if u.shape != (n,):
        raise ParameterError(f"unary must have shape ({n},), got {u.shape}")
    edges = topo.edges
    scale = _CUT_SCALE / max(float(np.abs(u).sum()) + 2.0 * beta * len(edges), 1e-300)
    source, sink = n, n + 1
    every = np.arange(n)
    rows = np.concatenate([edges[:, 0], edges[:, 1], np.full(n, source), every])
    cols = np.concatenate([edges[:, 1], edges[:, 0], every, np.full(n, sink)])
    caps = np.concatenate(
        [
            np.full(2 * len(edges), round(beta * scale), np.int64),
            np.rint(np.maximum(u, 0.0) * scale).astype(np.int64),
            np.rint(np.maximum(-u, 0.0) * scale).astype(np.int64),
        ]
    )
    keep = caps > 0
    graph = csr_array((caps[keep].astype(np.int32), (rows[keep], cols[keep])), shape=(n + 2, n + 2))
    flow = maximum_flow(graph, source, sink).flow
    residual = (graph - flow).tocsr()  # >= 0 everywhere; a reverse edge's is its flow
    residual.eliminate_zeros()  # the saturated edges
    reached = breadth_first_order(residual, source, directed=True, return_predecessors=False)
    side = np.zeros(n + 2, dtype=bool)
    side[reached] = True
    return side[:n]


def _check_length(name: str, default: float, value: Any) -> float:
    """A length >= 0 (0: none), ``default`` for None."""
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value >= 0:
        raise ParameterError(
            f"{name} must be a length >= 0 in model units (0: no averaging), got {value!r}"
        )
    return _check_window(value) if value > 0 else 0.0


def _check_weight(name: str, value: Any, hint: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0 <= value < math.inf:
        raise ParameterError(f"{name} must be a finite number >= 0 ({hint}), got {value!r}")
    return float(value)


def _check_beta(beta: Any) -> float:
    return _check_weight(
        "beta", beta, f"the cost of each mesh edge on the region's border, {CUT_BETA:g} by default"
    )


def _within_spread(x: np.ndarray, region: np.ndarray, where: np.ndarray) -> float:
    """The pooled standard deviation of x in and out of the region, over ``where`` (0: < 2 each)."""
    a, b = x[where & region], x[where & ~region]
    if a.size < 2 or b.size < 2:
        return 0.0
    return math.sqrt(0.5 * (float(a.var()) + float(b.var())))


def _separation(x: np.ndarray, region: np.ndarray) -> float:
    """|mean in - mean out| of the finite x over their pooled standard deviation (Fisher's d')."""
    ok = np.isfinite(x)
    pooled = _within_spread(x, region, ok)
    if pooled == 0:
        return 0.0
    return abs(float(x[ok & region].mean()) - float(x[ok & ~region].mean())) / pooled


def check_signal(signal: Any) -> None:
    """Refuse a signal of several channels (``'lab'``): locate pools one channel's codes."""
    if isinstance(signal, str) and signal in CHANNEL_SIGNALS:
        channels = ", ".join(CHANNEL_SIGNALS[signal])
        raise ParameterError(
            f"signal {signal!r} has {len(CHANNEL_SIGNALS[signal])} channels ({channels}) and "
            "locating a pattern pools one channel's codes: use 'lightness' (the L* of 'lab') "
            "or another one-channel signal"
        )


def _check_query(query: Any, radius: Any, rings: int, samples: int) -> tuple[float, ...]:
    """The query's radii (increasing, one or several), checked against ``radius``."""
    if not isinstance(query, Descriptor):
        raise ParameterError(
            f"query must be an edgelbp Descriptor, got {type(query).__name__}: describe a "
            "sample mesh with edgelbp.describe, or load one with Descriptor.load"
        )
    if query.channels:
        raise ParameterError(
            "locate pools one channel's codes, but the query has "
            f"channels={list(query.channels)}: describe the query with a one-channel signal "
            "(e.g. 'lightness')"
        )
    if (query.rings, query.samples) != (rings, samples):
        raise ParameterError(
            f"the query was described with rings={query.rings}, samples={query.samples} but "
            f"rings={rings}, samples={samples} were asked: describe the query with the same "
            "rings and samples"
        )
    radii = tuple(query.radii) or (query.radius,)
    if radius is None:
        return radii
    radius = _check_radius(radius)
    if abs(radius - query.radius) > _RADIUS_TOLERANCE * query.radius:
        raise ParameterError(
            f"the query was described at radius {query.radius:.6g} but radius {radius:.6g} was "
            f"asked: describe the query at the same radius, or pass radius={query.radius:.6g}"
        )
    return (*radii[:-1], radius)


def locate(
    vertices: ArrayLike,
    faces: ArrayLike,
    query: Descriptor,
    colors: ArrayLike | None = None,
    h: ArrayLike | None = None,
    *,
    radius: float | None,
    window: float,
    signal: str = "lightness",
    rings: int = 5,
    samples: int = 15,
    metric: str = "bhattacharyya",
    min_vertices: int | None = None,
    rule: str = "cut",
    threshold: float | None = None,
    quality: ArrayLike | None = None,
    progress: bool | Callable[..., Any] = False,
    smooth: float | None = None,
    signal_weight: float = 1.0,
    beta: float = CUT_BETA,
    cut_smooth: float | None = None,
    cut_window_weight: float = CUT_WINDOW_WEIGHT,
) -> LocateResult:
    """Where on a mesh the pattern of ``query`` is.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
    query : Descriptor
        The pattern sought, e.g. ``describe`` of a sample mesh or of a hand-cut fragment, at
        one radius or several (``radius=query_radii(R)``: R / 2 and R, the CLI's choice).
    colors : array_like, shape (n, 3) or (n, 4), optional
        Vertex colours, for a colour ``signal``.
    h : array_like, shape (n,), optional
        A ready-made scalar (then ``signal`` is not computed and not checked against the
        query's).
    radius : float or None
        R_max (model units); must be the query's (``None`` takes the query's).
    window : float
        Radius of each vertex's window (model units); 2.5-4 x radius is a good start (3.75 x
        was chosen on half of the photograph two-pattern set, docs/results). A larger
        window gives steadier distances and blurs the 'background' region's border by about
        ``window`` (rule 'cut' redraws it from each vertex's own evidence).
    signal : str
        As in :func:`~edgelbp.describe`; must be the query's.
    rings, samples : int
        Must be the query's. The hole tolerance is the query's too.
    metric : {'bhattacharyya', 'euclidean', 'emd'}
        The distance between the query and each window's matrix (see :mod:`edgelbp.distances`).
    min_vertices : int, optional
        Fewest admissible vertices a window needs for a distance; default 4 (samples + 1)
        (module docstring).
    rule : {'cut', 'background', 'otsu'}
        The region's rule (module docstring): 'cut' (the default), from the 'background'
        region, each vertex's own evidence (its codes and tones, query against background)
        labelled by a minimum graph cut of a Potts energy over the mesh edges
        (:func:`cut_region`), so that the border is not blurred by the window;
        'background', Otsu's cut of the two-model score (distance to the query minus
        distance to a background model of the same mesh); 'otsu', Otsu's cut of the
        distances (the rule before the two-model score).
    threshold : float, optional
        A fixed distance instead of the rule: the region is ``distance <= threshold``.
    quality : array_like, shape (n,), optional
        Per-vertex quality, for ``signal='quality'``.
    progress : bool or tqdm-like class
        True: tqdm bars on stderr when it is a terminal, while the rings are computed and
        while pooling; a tqdm-like class (``tqdm.notebook.tqdm``): those bars, made with it.
    smooth : float, optional
        Rules 'background' and 'cut': radius of the windows the window score is averaged
        over before its Otsu cut (model units); default ``window``, 0 for none.
    signal_weight : float
        Rules 'background' and 'cut': weight of the tones learned on the mesh (module
        docstring), at most that of the codes; 0 for the codes alone.
    beta : float
        Rule 'cut': the Potts cost of each mesh edge on the region's border, in units of the
        per-vertex evidence's noise (its standard deviation within the region and within the
        rest; >= 0; 0 keeps the vertices of positive unary); default 3.
    cut_smooth : float, optional
        Rule 'cut': radius of the windows the per-vertex evidence is averaged over before the
        cut (model units; default half the radius, 0 for none).
    cut_window_weight : float
        Rule 'cut': weight of the 'background' rule's final score (its margin below its
        threshold, in standard deviations) in the cut's unary (>= 0; default 0.25): the
        window's steadier verdict on which pattern a vertex's surroundings carry.

    Returns
    -------
    LocateResult

    Raises
    ------
    ParameterError
        A query of other rings / samples / radius / signal, a bad window, metric, rule,
        threshold, min_vertices, smooth, signal_weight, beta, cut_smooth,
        cut_window_weight or progress.
    SignalError, MeshError
        As :func:`~edgelbp.edge_lbp`.
    NoAdmissibleVertexError
        No vertex is admissible at R_max (the message says why and what to do).

    Notes
    -----
    Cost: one :func:`~edgelbp.edge_lbp` call per radius, one walk per window for the pooling
    (all radii at once), one for the averaging and one for the tones, one distance pass per
    reassignment (``scripts/bench_locate.py``, 50K-vertex torus, window = 2 radius, 2
    threads on a loaded machine: 2.1x its ``edge_lbp`` calls for a two-radius query, 2.6x
    for one radius; a profile of one call: pooling 0.71x, averaging 0.39x, distances 0.13x
    ``edge_lbp``). Rule 'cut' adds one short walk per vertex (the evidence's mean over
    ``cut_smooth``) and one minimum cut: 0.28x ``edge_lbp`` at R_max on a 100K-vertex torus
    at window 2 R_max (``scripts/bench_locate.py``, idle: locate in all 3.74x, 1.59x added to
    its two ``edge_lbp`` calls; docs/results). Each window's
    histogram is normalised per ring by its admissible count, as :class:`~edgelbp.Descriptor`
    is.
    """
    check_signal(signal)
    radii = _check_query(query, radius, rings, samples)
    radius = radii[-1]
    window = _check_window(window)
    smooth = _check_length("smooth", window, smooth)
    signal_weight = _check_weight("signal_weight", signal_weight, "0: codes only")
    beta = _check_beta(beta)
    cut_smooth = _check_length("cut_smooth", CUT_SMOOTH_RADII * radius, cut_smooth)
    cut_window_weight = _check_weight(
        "cut_window_weight", cut_window_weight, "0: the per-vertex evidence alone"
    )
    metric = check_metric(metric)
    make_bar = bar_factory(progress)
    if min_vertices is None:
        min_vertices = 4 * (samples + 1)
    min_vertices = check_int(
        "min_vertices", min_vertices, 1, "a few hundred admissible vertices make a steady histogram"
    )
    if rule not in RULES:
        raise ParameterError(f"rule must be one of {', '.join(map(repr, RULES))}, got {rule!r}")
    if threshold is not None and (
        isinstance(threshold, bool)
        or not isinstance(threshold, numbers.Real)
        or not math.isfinite(threshold)
    ):
        raise ParameterError(
            f"threshold must be a finite distance (or None for the rule), got {threshold!r}"
        )
    topo = topology(vertices, faces)
    if h is not None:
        values = compute_signal(h, topo.vertices, topo.faces)
    else:
        if query.signal != signal:
            raise ParameterError(
                f"the query was described on signal {query.signal!r} but {signal!r} was asked: "
                "use the query's signal"
            )
        values = compute_signal(
            signal, topo.vertices, topo.faces, colors=colors, quality=quality, radius=radius
        )
    total = topo.n_vertices * len(radii)
    with make_bar(total=total, desc="rings", unit="vertex") as bar:
        every = [
            edge_lbp(
                topo, None, values, r, rings=rings, samples=samples,
                hole_tolerance=query.hole_tolerance, update=bar.update,
            )
            for r in radii
        ]  # fmt: skip
    codes = every[-1]
    if codes.n_admissible == 0:  # nothing to pool: say why, not a map of NaN
        raise no_admissible_error("", topo, codes.reason_counts(), radii[-1])
    # The codes of all radii side by side (smallest first, as the query's rows), each column
    # counted over the vertices admissible at its radius.
    labels = np.hstack([ring_bins(c.values, c.transitions, samples, query.mapping) for c in every])
    nbins = n_bins(samples, query.mapping)
    admissible = np.repeat(np.stack([c.admissible for c in every], axis=1), rings, axis=1)
    counts, window_count = pool_windows(
        topo, None, labels, admissible, nbins, window, progress=make_bar
    )
    distance = window_distance(counts, window_count, query, metric, min_vertices)
    background = None
    background_rule = threshold is None and rule in ("background", "cut")
    if not background_rule:
        score = distance
        region, t = threshold_region(distance, "otsu" if threshold is None else threshold)
    else:
        score, region, t, background = background_score(
            counts, window_count, labels, admissible, query, metric, min_vertices,
            distance=distance,
        )  # fmt: skip
        if smooth > 0:
            score = window_mean(topo, None, score, smooth)
            score[np.isnan(distance)] = np.nan  # too few vertices: no score either
            region, t = threshold_region(score, "otsu")
        if signal_weight > 0 and _splits(region, score):
            # Both patterns' tones, learned on this mesh from the region found so far.
            tones = signal_score(topo, values, region, window)
            spread = float(np.nanstd(score)), float(np.nanstd(tones))
            # As much as the codes at most; less where the tones separate the region less
            # than half as well as the codes (none where both patterns share their tones).
            ratio = _separation(tones, region) / max(_separation(score, region), 1e-300)
            weight = signal_weight * min(1.0, 2.0 * ratio)
            if spread[0] > 0 and spread[1] > 0:
                score = (score - t) / spread[0] - weight * tones / spread[1]
                score[np.isnan(distance)] = np.nan
                region, t = threshold_region(score, "otsu")
        if rule == "cut" and _splits(region, score):
            score, region = _cut_score(
                topo, labels, admissible, query, values, score, region, t, nbins,
                signal_weight, beta, cut_smooth, cut_window_weight,
            )  # fmt: skip
            score[np.isnan(distance)] = np.nan
            region &= np.isfinite(distance)
            t = 0.0
    cut_rule = background_rule and rule == "cut"
    return LocateResult(
        distance=distance,
        score=score,
        region=region,
        threshold=t,
        background=background,
        window_count=window_count,
        codes=codes,
        radius=radius,
        window=window,
        radii=radii,
        smooth=smooth if background_rule else 0.0,
        signal_weight=signal_weight if background_rule else 0.0,
        rings=rings,
        samples=samples,
        signal=query.signal if h is None else "custom",
        metric=metric,
        min_vertices=min_vertices,
        threshold_rule=rule if threshold is None else "fixed",
        query=query.name,
        beta=beta if cut_rule else 0.0,
        cut_smooth=cut_smooth if cut_rule else 0.0,
        cut_window_weight=cut_window_weight if cut_rule else 0.0,
    )


def _splits(region: np.ndarray, score: np.ndarray) -> bool:
    """Whether the region is neither empty nor every scored vertex: two sides to learn from."""
    return bool(region.any()) and not region[np.isfinite(score)].all()


def _cut_score(
    topo: Topology,
    labels: np.ndarray,
    admissible: np.ndarray,
    query: Descriptor,
    values: np.ndarray,
    score: np.ndarray,
    region: np.ndarray,
    threshold: float,
    nbins: int,
    signal_weight: float,
    beta: float,
    smooth: float,
    window_weight: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Rule 'cut' from the 'background' rule's score, region and threshold: (score, region)."""
    evidence = code_evidence(labels, admissible, query, ~region, nbins)
    if signal_weight > 0:
        evidence += signal_weight * signal_ratio(values, region)
    if smooth > 0:
        evidence = window_mean(topo, None, evidence, smooth)
    # In units of its own noise, so that beta and the margin weigh the same against strong
    # evidence (photographs: tones) and against weak, noisy evidence (black and white: codes).
    noise = _within_spread(evidence, region, np.isfinite(score))
    evidence = evidence / noise if noise > 0 else np.zeros_like(evidence)
    margin = np.nan_to_num(threshold - score, nan=0.0)
    # The score has no Potts term to steady it, so the window's verdict weighs more there.
    region = cut_region(topo, None, evidence + window_weight * margin, beta)
    return -(evidence + CUT_SCORE_WINDOW_WEIGHT * margin), region

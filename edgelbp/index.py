"""A nearest-neighbour index over edgeLBP descriptors, for archives too large for a distance matrix.

The Bhattacharyya distance of edgeLBP (SPEC.md, "Descriptor and distances") treats D / N_r as one
distribution over every (ring, value) pair, so it is the Hellinger distance of that distribution:
exactly the Euclidean distance between the concatenated vectors sqrt(D / (2 N_r)) (the embedding
of :func:`edgelbp.distances._embedding`). There is no per-ring sum of distances that would break
this: d_A,B = |x_A - x_B| with x the whole flattened embedding, so the k nearest neighbours in
that space are the k nearest descriptors, in the same order. The Euclidean metric is the
Frobenius norm, the Euclidean distance of the flattened matrices themselves. EMD (an L1 distance
between per-ring CDFs) has no index here: :func:`nearest` computes it by brute force.

Three modes, all from faiss (``pip install 'edgelbp[index]'``):

- ``'exact'`` (``IndexFlatL2``, the default up to :data:`EXACT_UP_TO` descriptors): faiss proposes
  candidates in float32; they are re-ranked in float64 (:func:`exact_distances`, the form of
  :func:`edgelbp.distance`), ties by archive position, and the candidate list is lengthened until
  a bound on faiss's float32 error proves that no descriptor outside it can be nearer than the
  k-th. The result is :func:`brute_force`'s ranking exactly, which is that of
  ``argsort(distance_matrix(...), kind='stable')`` except where distance_matrix's own rounding
  (1e-16, varying with the batch) splits equal descriptors: here they tie, by position.
- ``'hnsw'`` (``IndexHNSWFlat``): a graph walk proposes ``efSearch`` candidates.
- ``'pq'`` (``IndexPQFastScan``, 2 dimensions per 4-bit sub-quantiser; optionally behind an
  inverted file): every code is scanned with SIMD look-ups, and the ``k x k_factor`` nearest by
  the codes are the candidates.

In both approximate modes the candidates are re-ranked the same way, so the distances reported
are exact, but a true neighbour may be missed. Their search knob (efSearch, k_factor) is
calibrated at build: the smallest value of a ladder whose recall@10 reaches
:data:`TARGET_RECALL` on :data:`CALIBRATION_QUERIES` archive descriptors against the exact
ranking (for HNSW held out of the graph until then, for PQ members each leaving itself out); the
recall reached is recorded with the index. Above
:data:`EXACT_UP_TO`, ``'auto'`` builds HNSW and keeps it when that needs efSearch <=
:data:`AUTO_HNSW_EF`; otherwise it builds the PQ scan too and keeps whichever reached the recall
at less CPU a query. An HNSW over :data:`AUTO_PROBE` of the descriptors, calibrated first, spares
an unclustered archive the full HNSW build when even that sample needs a longer list.

The two suit opposite data (scripts/bench_index.py, the README's table). On archives of
fragments, whose near neighbours are near-duplicates, HNSW reaches 0.99 with a short list while
4-bit codes are too coarse to order them; on unclustered (Dirichlet) descriptors HNSW needs
lists of thousands and the PQ scan gets there with k_factor 60-80.

An index is saved as one ``.npz`` (written atomically) holding the faiss index and, as JSON, the
metric, the mode, the descriptor parameters and a SHA-256 fingerprint of the archive's names,
parameters and descriptors. :meth:`DescriptorIndex.load` takes the archive as well (the float64
descriptors are re-ranked from it, not stored twice) and refuses an index built from anything else.

Reproducibility: exact and PQ modes give the same bits whatever the thread count (PQ's k-means
trains on a fixed sample; tests/test_index.py compares the files). faiss builds an HNSW graph
with several threads in a scheduling-dependent order, so HNSW results are reproducible for one
index file, and from one build to the next only with ``threads=1``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._files import NPZ_ERRORS, atomic_save_npz, open_npz
from .descriptor import Descriptor
from .distances import (
    _check_pair,
    _check_raw,
    _embedding,
    _key,
    _one,
    _stack,
    check_metric,
    distance_matrix,
)
from .errors import EdgeLBPError, ParameterError

__all__ = [
    "EXACT_UP_TO",
    "HNSW_EF_CONSTRUCTION",
    "HNSW_M",
    "AUTO_HNSW_EF",
    "AUTO_PROBE",
    "CALIBRATION_QUERIES",
    "HNSW_EF_LADDER",
    "PQ_K_FACTOR_LADDER",
    "TARGET_RECALL",
    "INSTALL_HINT",
    "DescriptorIndex",
    "IndexUnavailableError",
    "Neighbours",
    "StaleIndexError",
    "brute_force",
    "default_index_path",
    "exact_distances",
    "nearest",
    "recall_at",
    "require_faiss",
]

INDEX_FORMAT = "edgelbp.DescriptorIndex"
INDEX_VERSION = 1
#: What to install for the index, as printed when faiss cannot be imported.
INSTALL_HINT = "pip install 'edgelbp[index]'"
#: Archives of up to this many descriptors get an exact index; larger ones an approximate one
#: (HNSW, or the PQ scan where HNSW cannot reach :data:`TARGET_RECALL`). scripts/bench_index.py
#: and the README's table: at 100K an exact batch costs 2 ms of CPU a query and is the brute
#: force ranking bit for bit; at 1M it is 10x that, while HNSW on fragment archives is 13x
#: faster already at 100K.
EXACT_UP_TO = 100_000
#: HNSW parameters: neighbours per node and the build's candidate list. On 1M fragment
#: descriptors M 32 / 100 built in 296 s (120 CPU-s) on 2 loaded cores and reach recall@10 0.994
#: at efSearch 256; M 16 / 40 built in 164 s but reach only 0.988 at efSearch 1024. efSearch is
#: calibrated at build (below) unless given.
HNSW_M = 32
HNSW_EF_CONSTRUCTION = 100
#: efSearch values tried by the calibration, smallest first.
HNSW_EF_LADDER = (16, 32, 64, 128, 256, 512, 1024, 2048)
#: The recall@10 that an approximate index is calibrated to reach on held-out archive members:
#: above the 0.99 aimed at by more than the sampling error of 300 queries (about 0.002).
TARGET_RECALL = 0.995
#: Archive descriptors that the calibration queries (at most half the archive for HNSW).
CALIBRATION_QUERIES = 300
#: 'auto' keeps an HNSW index calibrated to at most this efSearch; beyond, it also builds the PQ
#: scan and keeps the one that reaches the recall at less CPU a query (on 100K fragments HNSW at
#: efSearch 256 is 6x faster than the PQ scan, at 1024 level with it).
AUTO_HNSW_EF = 256
#: Before building HNSW over a large archive, 'auto' calibrates one over this many of its
#: descriptors (a fixed random choice): when that already needs efSearch > AUTO_HNSW_EF or
#: falls short, the archive is unclustered and gets the PQ scan without the HNSW build (which
#: took 34 min at 1M unclustered descriptors, against 5 min for fragments).
AUTO_PROBE = 50_000
#: Metrics with an index (EMD is an L1 distance: brute force).
INDEXED_METRICS = ("bhattacharyya", "euclidean")
MODES = ("auto", "exact", "pq", "hnsw")
#: PQ mode: candidates re-ranked in float64 per neighbour asked for (k x k_factor), the values
#: the calibration tries (80 reaches recall@10 0.996 on 1M Dirichlet descriptors).
PQ_K_FACTOR_LADDER = (5, 10, 20, 40, 80, 160, 320)
# PQ training sample: at most this many descriptors (a fixed random choice), at least
# _PQ_MIN_TRAIN rows (a smaller archive is repeated: faiss's k-means wants 39 points a centroid).
_PQ_TRAIN = 65_536
_PQ_MIN_TRAIN = 1024
# float64 values gathered per re-rank block (1 MB, to stay in cache: a PQ candidate list is
# k x 60 long, and blocks of 32 MB made the re-rank 2x slower).
_RERANK_VALUES = 1 << 17
# Rows per faiss add call: bounds the float32 copy made at build and paces the progress bar.
_ADD_CHUNK = 50_000
# Queries searched at once (bounds the gathered candidates: 2,048 x 27 x 80 float64, 35 MB).
_QUERY_CHUNK = 2048
# Candidates asked of faiss beyond k before the exactness check (grown x4 when it fails).
_EXTRA_CANDIDATES = 16


class IndexUnavailableError(EdgeLBPError, ImportError):
    """faiss is not installed; the message names the extra to install."""


class StaleIndexError(EdgeLBPError):
    """An index file that was built from another archive, other parameters or another metric."""


def require_faiss() -> Any:
    """Import and return ``faiss``.

    Raises
    ------
    IndexUnavailableError
        When faiss (the ``index`` extra) is not installed.
    """
    try:
        import faiss
    except ImportError:
        raise IndexUnavailableError(
            f"the nearest-neighbour index needs faiss, which is not installed: {INSTALL_HINT}"
        ) from None
    return faiss


def default_index_path(archive: str | os.PathLike[str]) -> Path:
    """Where ``edgelbp index build`` writes, and ``edgelbp retrieve`` looks for, an index."""
    return Path(archive).with_suffix(".index")


@dataclass(frozen=True)
class _Archive:
    """What an index is built over: float64 descriptors and what identifies them."""

    stack: np.ndarray  # (N, rings, samples + 1) float64
    key: tuple  # distances' compatibility key: (rows, bins, parameters or None)
    names: list[str] | None
    parameters: dict[str, Any]

    @property
    def fingerprint(self) -> str:
        digest = hashlib.sha256()
        digest.update(json.dumps(self.parameters, sort_keys=True).encode())
        digest.update(json.dumps(self.names).encode())
        digest.update(np.ascontiguousarray(self.stack, dtype="<f8").tobytes())
        return digest.hexdigest()


def _archive(source: Any) -> _Archive:
    """A DescriptorCollection, a sequence of Descriptors or an (N, rings, samples + 1) stack."""
    from .archive import DescriptorCollection

    if isinstance(source, DescriptorCollection):
        if len(source) == 0:
            raise ParameterError("the collection holds no descriptor: nothing to index")
        # One check of the whole stack, without _stack's float64 copy (matrices is a fresh
        # array, 640 MB at 1M descriptors): a collection's descriptors share their parameters.
        stack = source.matrices
        _check_raw(stack, "the collection")
        first = source.descriptors[0]
        key = _key(first)
        parameters = json.loads(json.dumps(source.parameters, sort_keys=True, default=str))
        return _Archive(stack, key, source.names, parameters)
    stack, key = _stack(source, "descriptors")
    if len(stack) == 0:
        raise ParameterError("no descriptor to index: pass at least one")
    names = None
    if not isinstance(source, np.ndarray):
        named = [d.name if isinstance(d, Descriptor) else "" for d in source]
        names = named if any(named) else None
    parameters = {"rows": key[0], "bins": key[1]}
    if key[2] is not None:
        parameters["key"] = json.loads(json.dumps(key[2]))
    return _Archive(stack, key, names, parameters)


def _float32_error(dim: int) -> float:
    """Bound on faiss's error in a squared distance, per unit of |q|^2 + |y|^2.

    Rounding the embedding to float32 moves d^2 by at most 4 u (|q|^2 + |y|^2), and the float32
    form |q|^2 + |y|^2 - 2 q.y adds at most about (2 dim + 3) u of the same (u = 2^-24, the
    standard bound of a dot product of length dim); twice their sum is used.
    """
    return 2.0 * (2 * dim + 8) * 2.0**-24


@dataclass(frozen=True)
class Neighbours:
    """Nearest neighbours of a batch of queries, nearest first.

    Attributes
    ----------
    indices : ndarray of int64, shape (q, k)
        Positions in the archive; -1 where HNSW found fewer than k.
    distances : ndarray of float64, shape (q, k)
        The metric's distances in float64, by :func:`exact_distances` (NaN where -1).
    """

    indices: np.ndarray
    distances: np.ndarray


@dataclass(eq=False)
class DescriptorIndex:
    """A faiss index over the descriptors of one archive, for one metric.

    Build it with :meth:`build`, query it with :meth:`search`, keep it with :meth:`save` and
    :meth:`load`. Attributes are read-only in spirit.

    Attributes
    ----------
    metric : {'bhattacharyya', 'euclidean'}
    mode : {'exact', 'pq', 'hnsw'}
    parameters : dict
        The archive's descriptor parameters (rings, samples, mapping and, for a collection,
        signal, radius, hole_tolerance).
    fingerprint : str
        SHA-256 of the archive's parameters, names and descriptors.
    hnsw : dict
        ``M``, ``ef_construction``, ``ef_search`` (empty in the other modes).
    pq : dict
        ``m`` (sub-quantisers of 2 dimensions, 4 bits each), ``k_factor``, ``nlist``, ``nprobe``
        (empty in the other modes).
    """

    metric: str
    mode: str
    parameters: dict[str, Any]
    fingerprint: str
    hnsw: dict[str, Any]
    pq: dict[str, Any]
    _archive: _Archive = field(repr=False)
    _faiss: Any = field(repr=False)
    _norm2: float | None = field(default=None, init=False, repr=False)
    # what the last calibration measured: recall@10 reached, CPU seconds a query
    _reached: float = field(default=1.0, init=False, repr=False)
    _cost: float = field(default=0.0, init=False, repr=False)

    def __len__(self) -> int:
        return len(self._archive.stack)

    @property
    def names(self) -> list[str] | None:
        return self._archive.names

    # --- building ---------------------------------------------------------------------------

    @classmethod
    def build(
        cls,
        source: Any,
        metric: str = "bhattacharyya",
        *,
        mode: str = "auto",
        m: int = HNSW_M,
        ef_construction: int = HNSW_EF_CONSTRUCTION,
        ef_search: int | None = None,
        k_factor: int | None = None,
        nlist: int = 0,
        nprobe: int = 1,
        recall: float = TARGET_RECALL,
        threads: int | None = None,
        progress: Callable[..., Any] | None = None,
    ) -> DescriptorIndex:
        """Build the index of an archive.

        Parameters
        ----------
        source : DescriptorCollection, sequence of Descriptor, or array (N, rings, samples + 1)
            Raw arrays must be descriptor matrices (finite, non-negative, rows summing to 1).
        metric : {'bhattacharyya', 'euclidean'}
            'emd' is refused: it has no Euclidean embedding, and retrieval uses brute force.
        mode : {'auto', 'exact', 'pq', 'hnsw'}
            'auto': exact up to :data:`EXACT_UP_TO` descriptors; above, HNSW, or the PQ scan
            when HNSW needs efSearch > :data:`AUTO_HNSW_EF` (on :data:`AUTO_PROBE` of the
            descriptors, then on all) and the scan is cheaper (see the module's text).
        m, ef_construction, ef_search : int
            HNSW's neighbours per node and candidate list lengths (HNSW mode only). Without
            ``ef_search``, the smallest of :data:`HNSW_EF_LADDER` that reaches ``recall``.
        k_factor : int
            PQ mode: ``k x k_factor`` candidates of the PQ scan are re-ranked in float64.
            Without it, the smallest of :data:`PQ_K_FACTOR_LADDER` that reaches ``recall``.
        nlist, nprobe : int
            PQ mode: an inverted file of ``nlist`` k-means cells of which ``nprobe`` are
            scanned per query (0, the default: no inverted file, every code is scanned).
        recall : float
            The recall@10 the calibration aims at: measured on :data:`CALIBRATION_QUERIES`
            archive descriptors (a fixed random choice; for HNSW held out of the graph until
            then) against the exact ranking; recorded in ``hnsw`` / ``pq`` as ``recall``.
        threads : int, optional
            faiss's OpenMP threads (default: all). ``1`` makes an HNSW graph reproducible.
        progress : callable, optional
            A tqdm-like wrapper, called as ``progress(total=N, desc=..., unit=...)``.

        Returns
        -------
        DescriptorIndex

        Raises
        ------
        IndexUnavailableError
            faiss is not installed.
        ParameterError
            EMD, an unknown metric or mode, bad HNSW parameters, malformed descriptors.
        """
        metric = check_metric(metric)
        if metric not in INDEXED_METRICS:
            raise ParameterError(
                f"no index for the {metric} distance: it is an L1 distance between per-ring "
                "CDFs, with no Euclidean embedding; retrieve computes it by brute force"
            )
        if mode not in MODES:
            raise ParameterError(f"unknown index mode {mode!r}: use one of {', '.join(MODES)}")
        for name, value, low in (
            ("m", m, 2), ("ef_construction", ef_construction, 1), ("ef_search", ef_search, 1),
            ("k_factor", k_factor, 1), ("nlist", nlist, 0), ("nprobe", nprobe, 1),
        ):  # fmt: skip
            if value is not None or name not in ("ef_search", "k_factor"):
                _check_count(name, value, low)
        if not isinstance(recall, float | int) or not 0 < recall <= 1:
            raise ParameterError(f"recall must lie in (0, 1], got {recall!r}")
        faiss = require_faiss()
        archive = _archive(source)
        n = len(archive.stack)
        if nlist > n:
            raise ParameterError(f"nlist must be at most the archive's size {n}, got {nlist}")
        auto = mode == "auto"
        if auto:
            mode = "exact" if n <= EXACT_UP_TO else "hnsw"
        if auto and mode == "hnsw" and n > AUTO_PROBE and ef_search is None:
            rows = np.sort(np.random.default_rng(2).choice(n, AUTO_PROBE, replace=False))
            probe = cls.build(
                archive.stack[rows], metric, mode="hnsw", m=m, ef_construction=ef_construction,
                recall=recall, threads=threads,
            )  # fmt: skip
            if probe._reached < recall or probe.hnsw["ef_search"] > AUTO_HNSW_EF:
                mode = "pq"
            del probe
        dim = archive.stack.shape[1] * archive.stack.shape[2]
        hnsw: dict[str, Any] = {}
        pq: dict[str, Any] = {}
        if mode == "exact":
            index = faiss.IndexFlatL2(dim)
        elif mode == "pq":
            index = _train_pq(faiss, archive.stack, metric, int(nlist), threads)
            k_factor_ = k_factor or PQ_K_FACTOR_LADDER[-1]  # until calibrated
            pq = {"m": index.d // 2, "k_factor": k_factor_, "nlist": int(nlist)}
            pq["nprobe"] = min(int(nprobe), int(nlist)) if nlist else 0
        else:
            index = faiss.IndexHNSWFlat(dim, int(m))
            index.hnsw.efConstruction = int(ef_construction)
            ef = ef_search or HNSW_EF_LADDER[-1]  # until calibrated
            hnsw = {"M": int(m), "ef_construction": int(ef_construction), "ef_search": ef}
        calibrating = mode != "exact" and (ef_search if mode == "hnsw" else k_factor) is None
        held = _held_out(n) if calibrating and mode == "hnsw" else None
        if held is not None:
            # The calibration queries must be new to the graph: a member's own node lists its
            # neighbours, which made recall on members 0.997 where new queries got 0.976. They
            # are added after it, so the graph maps its ids to archive positions.
            index = faiss.IndexIDMap2(index)
            rows = np.setdiff1d(np.arange(n), held)
        else:
            rows = np.arange(n)
        bar = progress(total=n, desc=f"index ({mode})", unit="descriptor") if progress else None
        try:
            cls._fill(faiss, index, archive, metric, rows, threads, bar)
            built = cls(
                metric, mode, archive.parameters, archive.fingerprint, hnsw, pq, archive, index
            )
            if calibrating:
                built._calibrate(recall, threads, held)
            if held is not None:
                cls._fill(faiss, index, archive, metric, held, threads, bar)
        finally:
            if bar is not None:
                bar.close()
        if (
            not auto
            or not calibrating
            or mode == "pq"
            or (built._reached >= recall and built.hnsw["ef_search"] <= AUTO_HNSW_EF)
        ):
            return built
        # HNSW needs a long search list (unclustered descriptors) or falls short: the PQ scan,
        # which reaches any recall, may be faster. Keep whichever reaches it at less CPU.
        other = cls.build(
            source, metric, mode="pq", nlist=nlist, nprobe=nprobe, recall=recall,
            threads=threads, progress=progress,
        )  # fmt: skip
        return min((built, other), key=lambda i: (i._reached < recall, i._cost))

    @staticmethod
    def _fill(faiss, index, archive, metric, rows, threads, bar) -> None:  # noqa: ANN001
        """Add the archive's embedded descriptors at ``rows`` to a faiss index, in chunks (with
        their positions as ids when it maps ids)."""
        ids = hasattr(index, "id_map")
        with _threads(faiss, threads):
            for start in range(0, len(rows), _ADD_CHUNK):
                part = rows[start : start + _ADD_CHUNK]
                chunk = _float32(_embedding(archive.stack[part], metric), index.d)
                if ids:
                    index.add_with_ids(chunk, part.astype(np.int64))
                else:
                    index.add(chunk)
                if bar is not None:
                    bar.update(len(part))

    def _calibrate(self, target: float, threads: int | None, held: np.ndarray | None) -> None:
        """Set efSearch (HNSW) or k_factor (PQ) to the smallest value of its ladder whose
        recall@10 reaches ``target`` (else the largest); record the recall reached, and the CPU
        time a query took. The queries are the ``held`` rows, not in the index yet, or (None)
        archive members each leaving itself out."""
        faiss = require_faiss()
        n = len(self)
        if held is None:
            held = _held_out(n, members=True)
            indexed, exclude = np.arange(n), held
        else:
            indexed, exclude = np.setdiff1d(np.arange(n), held), None
        k = min(10, len(indexed) - (exclude is not None))
        self._reached, self._cost = 1.0, 0.0
        if k < 1 or not len(held):
            return
        # the exact ranking among the indexed rows, from a temporary flat index of them
        flat = faiss.IndexIDMap2(faiss.IndexFlatL2(self._faiss.d))
        self._fill(faiss, flat, self._archive, self.metric, indexed, threads, None)
        exact = DescriptorIndex(self.metric, "exact", {}, "", {}, {}, self._archive, flat)
        queries = self._archive.stack[held]
        best = exact.search(queries, k, exclude=exclude, threads=threads).indices
        del exact, flat
        knob, ladder, settings = (
            ("ef_search", HNSW_EF_LADDER, self.hnsw) if self.mode == "hnsw"
            else ("k_factor", PQ_K_FACTOR_LADDER, self.pq)
        )  # fmt: skip
        for value in ladder:
            cpu = time.process_time()
            found = self.search(queries, k, exclude=exclude, threads=threads, **{knob: value})
            self._cost = (time.process_time() - cpu) / len(held)
            self._reached = recall_at(found.indices, best)
            if self._reached >= target:
                break
        settings.update({knob: value, "recall": round(self._reached, 4), "recall_target": target})

    # --- files -------------------------------------------------------------------------------

    def _metadata(self) -> dict[str, Any]:
        from .io import package_version

        faiss = require_faiss()
        return {
            "format": INDEX_FORMAT,
            "version": INDEX_VERSION,
            "edgelbp_version": package_version(),
            "faiss_version": faiss.__version__,
            "metric": self.metric,
            "mode": self.mode,
            "hnsw": self.hnsw,
            "pq": self.pq,
            "count": len(self),
            "parameters": self.parameters,
            "names_sha256": hashlib.sha256(json.dumps(self.names).encode()).hexdigest(),
            "fingerprint": self.fingerprint,
        }

    def save(self, path: str | os.PathLike[str], *, force: bool = False) -> Path:
        """Write the index to ``path`` (a ``.npz`` archive under any name), atomically.

        Raises
        ------
        ParameterError
            ``path`` exists (without ``force``), or its folder does not.
        """
        from .io import check_output_path

        out = check_output_path(path, force=force)
        faiss = require_faiss()
        return atomic_save_npz(
            out,
            {
                "faiss": faiss.serialize_index(self._faiss),
                "metadata": np.array(json.dumps(self._metadata(), sort_keys=True)),
            },
        )

    @staticmethod
    def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
        """The JSON metadata of an index file (metric, mode, count, parameters, fingerprint).

        Raises
        ------
        StaleIndexError
            A file that is not an edgelbp index, or of another format version.
        """
        path = Path(path)
        if not path.is_file():
            raise ParameterError(
                f"index file {path} does not exist: build it with `edgelbp index build`"
            )
        try:
            with open_npz(path, "an edgelbp index", "build one") as data:
                meta = json.loads(str(data["metadata"]))
        except (EdgeLBPError, *NPZ_ERRORS):  # said below, as for a foreign .npz
            meta = None
        if not isinstance(meta, dict) or meta.get("format") != INDEX_FORMAT:
            raise StaleIndexError(
                f"{path} is not an edgelbp index: build one with `edgelbp index build`"
            )
        if meta.get("version") != INDEX_VERSION:
            raise StaleIndexError(
                f"{path} has index format version {meta.get('version')!r}, this edgelbp reads "
                f"{INDEX_VERSION}: build it again with `edgelbp index build`"
            )
        return meta

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], source: Any, *, metric: str | None = None
    ) -> DescriptorIndex:
        """Read an index and attach it to the archive it was built from.

        Parameters
        ----------
        path : path
        source : DescriptorCollection, sequence of Descriptor or array
            The archive (its float64 descriptors re-rank the candidates).
        metric : str, optional
            Refuse an index of another metric.

        Raises
        ------
        StaleIndexError
            The file is not an index, or was built for another metric or from another archive
            (other models, parameters or descriptors): build it again.
        IndexUnavailableError
            faiss is not installed.
        """
        path = Path(path)
        meta = cls.read_metadata(path)
        archive = _archive(source)
        problem = _mismatch(meta, archive, metric)
        if problem:
            raise StaleIndexError(f"{path} {problem}: build it again with `edgelbp index build`")
        faiss = require_faiss()
        with open_npz(path, "an edgelbp index", "build it again") as data:
            index = faiss.deserialize_index(np.asarray(data["faiss"]))
        if index.ntotal != len(archive.stack):  # pragma: no cover  # the fingerprint agreed
            raise StaleIndexError(f"{path} is damaged: build it again with `edgelbp index build`")
        return cls(
            meta["metric"], meta["mode"], archive.parameters, meta["fingerprint"],
            dict(meta.get("hnsw", {})), dict(meta.get("pq", {})), archive, index,
        )  # fmt: skip

    # --- queries -----------------------------------------------------------------------------

    def search(
        self,
        queries: Any,
        k: int = 10,
        *,
        exclude: Iterable[int] | int | None = None,
        ef_search: int | None = None,
        k_factor: int | None = None,
        nprobe: int | None = None,
        threads: int | None = None,
    ) -> Neighbours:
        """The k nearest descriptors of each query, nearest first, ties by archive position.

        Parameters
        ----------
        queries : Descriptor, (rings, samples + 1) array, or a sequence / (q, rings, bins) stack
        k : int
            At most the archive's size (less one with ``exclude``).
        exclude : int or sequence of int, optional
            Per query, an archive position to leave out (the query itself; -1: none).
        ef_search : int, optional
            HNSW's search list (default: the index's own); at least k.
        k_factor, nprobe : int, optional
            PQ mode: candidates re-ranked per neighbour, inverted-file cells scanned (default:
            the index's own).
        threads : int, optional
            faiss's threads for this call (default: all).

        Returns
        -------
        Neighbours

        Raises
        ------
        ParameterError
            Malformed queries, k out of range.
        IncompatibleDescriptorsError
            Queries of other rings, samples or mapping than the archive.
        """
        if isinstance(queries, Descriptor) or (
            isinstance(queries, np.ndarray) and queries.ndim == 2
        ):
            matrix, key = _one(queries, "query")
            stack = matrix[None]
        else:
            stack, key = _stack(queries, "queries")
        q = len(stack)
        if q and key[0]:
            _check_pair(key, self._archive.key, "the query", "the index")
        skip = np.full(q, -1, dtype=np.int64)
        if exclude is not None:
            skip[:] = np.broadcast_to(np.asarray(exclude, dtype=np.int64), (q,))
        n = len(self)
        room = n - int(np.any(skip >= 0))
        if not isinstance(k, int | np.integer) or not 1 <= k <= room:
            raise ParameterError(f"k must lie in 1..{room} (the archive's size), got {k!r}")
        ef = (self.hnsw.get("ef_search") or 0) if ef_search is None else _check_ef(ef_search)
        pq = dict(self.pq)
        for name, value in (("k_factor", k_factor), ("nprobe", nprobe)):
            if value is not None and pq:
                pq[name] = _check_count(name, value, 1)
        indices = np.full((q, k), -1, dtype=np.int64)
        distances = np.full((q, k), np.nan)
        if q == 0:
            return Neighbours(indices, distances)
        faiss = require_faiss()
        with _threads(faiss, threads):
            for start in range(0, q, _QUERY_CHUNK):
                rows = np.arange(start, min(q, start + _QUERY_CHUNK))
                self._search_rows(
                    faiss, stack[rows], skip[rows], k, ef, pq, indices, distances, rows
                )
        return Neighbours(indices, distances)

    def _search_rows(self, faiss, stack, skip, k, ef, pq, indices, distances, rows) -> None:  # noqa: ANN001
        """Search a chunk of queries into the given output rows."""
        n = len(self)
        xq = _embedding(stack, self.metric)
        x32 = _float32(xq, self._faiss.d)
        width = {
            "exact": k + 1 + _EXTRA_CANDIDATES,
            "pq": k * pq.get("k_factor", 1) + 1,
        }.get(self.mode, k + 1)
        width = min(n, width)
        todo = np.arange(len(stack))
        while todo.size:
            params = None
            if self.mode == "hnsw":
                params = faiss.SearchParametersHNSW(efSearch=max(ef, width))
            elif pq.get("nlist"):
                params = faiss.SearchParametersIVF(nprobe=pq["nprobe"])
            approx, found = self._faiss.search(x32[todo], width, params=params)
            top_i, top_d = self._rerank(xq[todo], found, skip[todo], k)
            indices[rows[todo]], distances[rows[todo]] = top_i, top_d
            if self.mode != "exact" or width == n:
                return
            # Every descriptor at distance <= t has a faiss value <= t^2 + delta, and faiss
            # returned every value below its last one: a last value above t^2 + delta leaves
            # nothing nearer than t outside the candidates.
            t = top_d[:, -1]
            q2 = np.einsum("ij,ij->i", xq[todo], xq[todo])
            delta = _float32_error(xq.shape[1]) * (q2 + self._max_norm2()) + 1e-12
            todo = todo[~(approx[:, -1].astype(np.float64) > t * t + delta)]
            width = min(n, width * 4)

    def _rerank(
        self, xq: np.ndarray, found: np.ndarray, skip: np.ndarray, k: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """faiss's candidates in float64 (as :func:`exact_distances`), nearest first, ties by
        position; the k first of each row (-1 and NaN where there are fewer)."""
        q, w = found.shape
        step = max(1, _RERANK_VALUES // (w * xq.shape[1]))
        if q > step:  # blocks of rows: the gathered candidates stay small
            parts = [
                self._rerank(xq[s : s + step], found[s : s + step], skip[s : s + step], k)
                for s in range(0, q, step)
            ]
            return np.concatenate([a for a, _ in parts]), np.concatenate([b for _, b in parts])
        valid = (found >= 0) & (found != skip[:, None])
        picked = np.take(self._archive.stack, np.where(found >= 0, found, 0).ravel(), axis=0)
        diff = _embedding(picked, self.metric).reshape(q, w, -1) - xq[:, None, :]
        diff = diff.reshape(q * w, -1)  # |x - y| as _difference_norms forms it, bit for bit
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff)).reshape(q, w)
        d[~valid] = np.inf
        if w > 2 * k:
            # Only the candidates up to each row's k-th distance can be among its k first (all
            # of them, when that distance is tied): sorting those alone is 5x faster at w = 600.
            near = d <= np.partition(d, k - 1, axis=1)[:, k - 1 : k]
            keep = np.argsort(~near, axis=1, kind="stable")[:, : int(near.sum(1).max())]
            d, found = np.take_along_axis(d, keep, 1), np.take_along_axis(found, keep, 1)
        order = np.lexsort((found, d), axis=-1)[:, :k]
        top_d = np.take_along_axis(d, order, 1)
        top_i = np.take_along_axis(found, order, 1).astype(np.int64)
        missing = ~np.isfinite(top_d)
        top_i[missing], top_d[missing] = -1, np.nan
        return top_i, top_d

    def _max_norm2(self) -> float:
        """Largest squared norm of an embedded archive descriptor (computed once, in chunks)."""
        if self._norm2 is None:
            stack = self._archive.stack
            self._norm2 = max(
                float(np.square(_embedding(stack[s : s + _ADD_CHUNK], self.metric)).sum(1).max())
                for s in range(0, len(stack), _ADD_CHUNK)
            )
        return self._norm2


def recall_at(found: np.ndarray, truth: np.ndarray) -> float:
    """The fraction of the true neighbours (rows of ``truth``) that ``found`` holds."""
    hits = sum(
        len(set(a[a >= 0].tolist()) & set(b.tolist())) for a, b in zip(found, truth, strict=True)
    )
    return hits / truth.size


def exact_distances(query: np.ndarray, others: np.ndarray, metric: str) -> np.ndarray:
    """Distances of one descriptor matrix to a stack, in float64, each from its own difference.

    This is :func:`edgelbp.distance`'s form (the Euclidean norm of the difference of the
    embeddings), vectorised. Unlike :func:`edgelbp.distance_matrix`, whose Gram-matrix form
    rounds an entry differently with the shape of the batch and the entry's position in it (by
    one unit in the last place: two copies of one descriptor can come out 1e-16 apart), each
    value here depends only on the two descriptors, so equal descriptors tie exactly and a
    ranking is the same whether computed over the whole archive or over candidates.

    Parameters
    ----------
    query : ndarray, shape (rings, samples + 1)
    others : ndarray, shape (n, rings, samples + 1)
    metric : {'bhattacharyya', 'euclidean'}

    Returns
    -------
    ndarray of float64, shape (n,)
    """
    q = _embedding(query[None], metric)
    out = np.empty(len(others))
    for start in range(0, len(others), _ADD_CHUNK):
        chunk = _embedding(others[start : start + _ADD_CHUNK], metric)
        out[start : start + len(chunk)] = _difference_norms(chunk, q)
    return out


def _difference_norms(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """|x_i - y_i| row by row (y may be one row): each value from its two rows alone."""
    diff = x - y
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


def brute_force(
    query: np.ndarray, stack: np.ndarray, metric: str, k: int, exclude: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The k nearest of a stack to one query by computing every distance: the ranking an exact
    index returns (increasing :func:`exact_distances`, ties by position; EMD by
    :func:`edgelbp.distance_matrix`).

    Returns
    -------
    indices : ndarray of int64, distances : ndarray of float64
        Nearest first, ``exclude`` left out.
    """
    metric = check_metric(metric)
    if metric in INDEXED_METRICS:
        d = exact_distances(query, stack, metric)
    else:
        d = distance_matrix(query[None], metric=metric, others=stack)[0]
    order = np.argsort(d, kind="stable")
    if exclude is not None:
        order = order[order != exclude]
    return order[:k], d[order[:k]]


def _held_out(n: int, members: bool = False) -> np.ndarray:
    """The calibration's query rows: a fixed random choice of CALIBRATION_QUERIES (of at most
    half the archive when they are held out of it)."""
    size = min(CALIBRATION_QUERIES, n if members else n // 2)
    return np.sort(np.random.default_rng(1).choice(n, size, replace=False))


def _check_ef(value: Any) -> int:
    return _check_count("ef_search", value, 1)


def _check_count(name: str, value: Any, low: int) -> int:
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < low:
        raise ParameterError(f"{name} must be an integer of at least {low}, got {value!r}")
    return int(value)


def _float32(x: np.ndarray, width: int) -> np.ndarray:
    """Embedded rows as faiss takes them: float32, zero-padded to the index's dimension (a PQ
    index has an even one; zeros change no distance)."""
    out = np.zeros((len(x), width), dtype=np.float32)
    out[:, : x.shape[1]] = x
    return out


def _train_pq(faiss: Any, stack: np.ndarray, metric: str, nlist: int, threads: int | None) -> Any:
    """An empty, trained 4-bit fast-scan PQ index (inverted file of ``nlist`` cells when > 0)
    over the embedding, 2 dimensions per sub-quantiser, trained on a fixed random sample."""
    n, dim = len(stack), stack.shape[1] * stack.shape[2]
    width = dim + dim % 2
    if nlist:
        index = faiss.IndexIVFPQFastScan(faiss.IndexFlatL2(width), width, nlist, width // 2, 4)
    else:
        index = faiss.IndexPQFastScan(width, width // 2, 4)
    size = min(n, max(_PQ_TRAIN, 64 * nlist))
    rows = np.sort(np.random.default_rng(0).choice(n, size=size, replace=False))
    sample = _float32(_embedding(stack[rows], metric), width)
    if len(sample) < _PQ_MIN_TRAIN:
        sample = np.resize(sample, (_PQ_MIN_TRAIN, width))
    with _threads(faiss, threads):
        index.train(sample)
    return index


class _threads:
    """Set faiss's OpenMP thread count for a block (None: leave it)."""

    def __init__(self, faiss: Any, threads: int | None) -> None:
        self.faiss, self.threads = faiss, threads

    def __enter__(self) -> None:
        if self.threads is not None:
            if not isinstance(self.threads, int | np.integer) or self.threads < 1:
                raise ParameterError(f"threads must be a positive integer, got {self.threads!r}")
            self.previous = self.faiss.omp_get_max_threads()
            self.faiss.omp_set_num_threads(int(self.threads))

    def __exit__(self, *exc: object) -> None:
        if self.threads is not None:
            self.faiss.omp_set_num_threads(self.previous)


def _mismatch(meta: dict[str, Any], archive: _Archive, metric: str | None) -> str | None:
    """Why an index's metadata does not fit an archive (None when it does)."""
    if metric is not None and meta.get("metric") != metric:
        return f"is a {meta.get('metric')} index, not {metric}"
    if meta.get("count") != len(archive.stack):
        return f"indexes {meta.get('count')} descriptors, the archive holds {len(archive.stack)}"
    theirs = meta.get("parameters", {})
    differ = sorted(
        key
        for key in set(theirs) | set(archive.parameters)
        if theirs.get(key) != archive.parameters.get(key)
    )
    if differ:
        key = differ[0]
        return (
            f"was built with {key}={theirs.get(key)!r}, the archive has "
            f"{key}={archive.parameters.get(key)!r}"
        )
    names = hashlib.sha256(json.dumps(archive.names).encode()).hexdigest()
    if meta.get("names_sha256") != names:
        return "was built from other models (their names differ)"
    if meta.get("fingerprint") != archive.fingerprint:
        return "was built from other descriptors (the archive changed since)"
    return None


def nearest(
    collection: Any,
    query: Any,
    k: int,
    metric: str = "bhattacharyya",
    *,
    exclude: int | None = None,
    index_path: str | os.PathLike[str] | None = None,
    required: bool = False,
) -> tuple[list[int], list[float], str]:
    """The k nearest models of a collection to one query: through its index when one fits.

    This is what ``edgelbp retrieve`` runs. Through an exact index or by brute force the result
    is the same, bit for bit: increasing :func:`exact_distances`, ties by position.

    Parameters
    ----------
    collection : DescriptorCollection
    query : Descriptor
    k : int
        At most the number of candidates (fewer are returned when the collection is smaller).
    metric : str
    exclude : int, optional
        A position to leave out (the query's own, when it is a model of the collection).
    index_path : path, optional
        The index file; used when it exists and fits the collection and metric.
    required : bool
        Raise (rather than fall back to brute force) when ``index_path`` is missing or does
        not fit.

    Returns
    -------
    indices, distances : list
        Nearest first.
    how : str
        One line saying which path was taken and why, for the user.
    """
    metric = check_metric(metric)
    n = len(collection)
    k = min(k, n - (exclude is not None))
    why = None
    if metric not in INDEXED_METRICS:
        why = f"{metric} has no index"
    elif index_path is None or not Path(index_path).is_file():
        if required:
            raise ParameterError(
                f"index file {index_path} does not exist: build it with `edgelbp index build`"
            )
        why = f"no index {index_path}" if index_path else "no index"
    else:
        try:
            index = DescriptorIndex.load(index_path, collection, metric=metric)
        except EdgeLBPError as exc:
            if required:
                raise
            why = str(exc)
        else:
            if k < 1:
                return [], [], f"{index.mode} index {index_path}"
            res = index.search(query, k, exclude=-1 if exclude is None else exclude)
            keep = res.indices[0] >= 0
            how = f"{index.mode} index {index_path} ({len(index):,} descriptors)"
            return res.indices[0][keep].tolist(), res.distances[0][keep].tolist(), how
    matrix, key = _one(query, "the query")
    archive = _archive(collection)
    _check_pair(key, archive.key, "the query", "the collection")
    order, d = brute_force(matrix, archive.stack, metric, max(k, 0), exclude)
    return order.tolist(), d.tolist(), f"brute force over {n:,} models ({why})"

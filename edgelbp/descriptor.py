"""The edgeLBP descriptor of a mesh: per ring, the distribution of the edgeLBP values.

D(k, m) = #{admissible v : LBP_k(v) = m} / n_adm, an (N_r, P + 1) matrix whose rows each sum
to 1 (SPEC.md, "Descriptor and distances"). :func:`describe` goes from a mesh to a
:class:`Descriptor`; :func:`histogram_matrix` is the counting step on its own.

Extensions (issue 17), all off by default so that a default descriptor is the paper's:

- several channels (``signal='lab'``: L*, a*, b*) and several radii (``radius=[r1, r2]``) stack
  more ring histograms: ``Descriptor.matrix`` stays the 2-D (rows, bins) stack, rows ordered
  channel, then radius, then ring; ``Descriptor.histograms`` is the same numbers as a
  (channels, radii, rings, bins) view;
- ``codes='riu2'`` bins a ring's value as ``'sum'`` does when its pattern is uniform (at most 2
  circular transitions) and every other pattern in one extra bin P + 1 (Ojala et al. 2002).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._files import NPZ_ERRORS, atomic_save_npz, open_npz
from ._parameters import check_hole_tolerance as _check_hole_tolerance
from ._parameters import check_int as _check_int
from ._parameters import check_radius as _check_radius
from ._parameters import check_ring_parameters
from .admissibility import no_admissible_error
from .errors import EdgeLBPError, NoAdmissibleVertexError, ParameterError
from .signals import compute_signal

__all__ = ["MAPPINGS", "Descriptor", "describe", "histogram_matrix", "n_bins"]

#: How a ring's bits become a histogram bin: 'sum' (the paper's count of ones, P + 1 bins) or
#: 'riu2' (the count when the pattern is uniform, else bin P + 1: P + 2 bins).
MAPPINGS = ("sum", "riu2")
#: Which vertices the histograms count: 'all' (every admissible vertex, the paper's), 'quiet'
#: (those of :func:`edgelbp.signals.quiet_vertices`, the default for relief signals) or
#: 'custom' (a mask of the caller's).
POOLS = ("all", "quiet", "custom")
_FORMAT = "edgelbp.Descriptor"
# Version 1: one channel, one radius, 'sum' codes. Version 2 adds the optional header keys
# 'channels' and 'radii' and the 'riu2' mapping; a descriptor that uses none of them is still
# written as version 1 (the same bytes as before), and both versions are read. The optional
# key 'pool' (absent: 'all') is written only when not 'all'.
_FORMAT_VERSIONS = (1, 2)
# Uniform patterns have at most this many circular 0/1 transitions (the "u2" of riu2).
_UNIFORM_TRANSITIONS = 2
_ROW_SUM_TOLERANCE = 1e-6


def n_bins(samples: int, codes: str = "sum") -> int:
    """Histogram bins per ring: P + 1 for 'sum' codes, P + 2 for 'riu2' (the non-uniform bin)."""
    return samples + (2 if codes == "riu2" else 1)


def check_codes(codes: Any) -> str:
    if not isinstance(codes, str) or codes not in MAPPINGS:
        raise ParameterError(f"unknown codes {codes!r}: use one of {', '.join(MAPPINGS)}")
    return codes


def ring_bins(values: np.ndarray, transitions: np.ndarray, samples: int, codes: str) -> np.ndarray:
    """Each ring's histogram bin: its value, or for 'riu2' bin P + 1 where its pattern is not
    uniform (more than 2 transitions). Rows of non-admissible vertices (-1 in both arrays of
    an EdgeLBPResult) stay -1."""
    if codes != "riu2":
        return values
    return np.where(transitions > _UNIFORM_TRANSITIONS, samples + 1, values)


def histogram_matrix(
    values: ArrayLike,
    admissible: ArrayLike,
    samples: int,
    codes: str = "sum",
    transitions: ArrayLike | None = None,
) -> np.ndarray:
    """Per-ring normalised histograms of the edgeLBP values of the admissible vertices.

    Parameters
    ----------
    values : array_like of int, shape (n, rings)
        ``values[v, k]`` is LBP_k(v); rows of non-admissible vertices are ignored (they hold -1
        in :class:`edgelbp.rings.EdgeLBPResult`).
    admissible : array_like of bool, shape (n,)
    samples : int
        P, the number of samples per ring; values range over 0..P.
    codes : {'sum', 'riu2'}
        'sum' (default): bin m counts the rings whose value is m. 'riu2': the same for rings
        whose pattern is uniform (at most 2 circular transitions), and bin P + 1 counts every
        non-uniform ring.
    transitions : array_like of int, shape (n, rings), optional
        ``EdgeLBPResult.transitions``; needed for 'riu2' only.

    Returns
    -------
    numpy.ndarray, shape (rings, n_bins(samples, codes)), float64
        ``D[k, m]`` = fraction of admissible vertices whose ring-k code is m; rows sum to 1.

    Raises
    ------
    NoAdmissibleVertexError
        When no vertex is admissible.
    ParameterError
        On mismatched shapes or admissible values outside 0..samples, unknown codes, or
        'riu2' without transitions.
    """
    samples = _check_int("samples", samples, 3, "use the P the values were computed with")
    codes = check_codes(codes)
    vals = np.asarray(values)
    adm = np.asarray(admissible)
    if vals.ndim != 2 or vals.shape[1] < 1:
        raise ParameterError(
            f"values must be an (n, rings) array of edgeLBP values, got shape {vals.shape}: "
            "pass EdgeLBPResult.values"
        )
    if adm.shape != (vals.shape[0],) or adm.dtype != np.bool_:
        raise ParameterError(
            f"admissible must be a boolean array of shape ({vals.shape[0]},), got shape "
            f"{adm.shape} and dtype {adm.dtype}: pass EdgeLBPResult.admissible"
        )
    if not np.issubdtype(vals.dtype, np.integer):
        raise ParameterError(
            f"values must be integers, got dtype {vals.dtype}: pass EdgeLBPResult.values"
        )
    rings = vals.shape[1]
    chosen = vals[adm].astype(np.int64)
    n_adm = chosen.shape[0]
    if n_adm == 0:
        raise NoAdmissibleVertexError(
            "no vertex is admissible, so there is nothing to count: the radius is too large "
            "for the mesh, or the mesh has no interior; use a smaller radius"
        )
    if chosen.min() < 0 or chosen.max() > samples:
        raise ParameterError(
            f"admissible values must lie in 0..{samples}, found range [{chosen.min()}, "
            f"{chosen.max()}]: pass the samples the values were computed with"
        )
    if codes == "riu2":
        if transitions is None:
            raise ParameterError(
                "codes='riu2' needs the transitions of each ring: pass "
                "transitions=EdgeLBPResult.transitions"
            )
        trans = np.asarray(transitions)
        if trans.shape != vals.shape or not np.issubdtype(trans.dtype, np.integer):
            raise ParameterError(
                f"transitions must be an integer array of the values' shape {vals.shape}, got "
                f"shape {trans.shape} and dtype {trans.dtype}: pass EdgeLBPResult.transitions"
            )
        chosen = ring_bins(chosen, trans[adm], samples, codes)
    bins = n_bins(samples, codes)
    # One bincount over all rings: ring k's bins are shifted by k * bins.
    offsets = np.arange(rings, dtype=np.int64) * bins
    counts = np.bincount((chosen + offsets).ravel(), minlength=rings * bins)
    return counts.reshape(rings, bins) / n_adm


def row_labels(channels: tuple[str, ...], n_radii: int, rings: int) -> list[str]:
    """Row names of a descriptor matrix (see :attr:`Descriptor.row_labels`)."""
    chans = [f"{c}_" for c in channels] if channels else [""]
    scales = [f"r{s + 1}_" for s in range(n_radii)] if n_radii > 1 else [""]
    return [f"{c}{s}ring{k + 1}" for c in chans for s in scales for k in range(rings)]


def _check_channels(channels: Any) -> tuple[str, ...]:
    if isinstance(channels, str) or not isinstance(channels, tuple | list):
        raise ParameterError(
            f"channels must be a tuple of channel names, got {channels!r}: e.g. ('L', 'a', 'b')"
        )
    names = tuple(channels)
    named = all(isinstance(c, str) and c.isidentifier() for c in names)
    if not named or len(set(names)) != len(names):
        raise ParameterError(
            f"channels must be distinct names made of letters, digits and '_', got {names!r}"
        )
    return names if len(names) > 1 else ()


def _check_radii(radii: Any) -> tuple[float, ...]:
    if isinstance(radii, str) or not isinstance(radii, tuple | list):
        raise ParameterError(f"radii must be a tuple of lengths, got {radii!r}")
    out = tuple(_check_radius(r) for r in radii)
    if any(b <= a for a, b in zip(out, out[1:], strict=False)):
        raise ParameterError(
            f"radii must be distinct and increasing, got {list(out)}: e.g. radius=[0.03, 0.06]"
        )
    return out if len(out) > 1 else ()


@dataclass(frozen=True, eq=False)
class Descriptor:
    """The edgeLBP descriptor of one mesh, with the parameters it was computed with.

    Attributes
    ----------
    matrix : numpy.ndarray, shape (rows, bins), float64, read-only
        D(k, m); every row sums to 1. For one channel and one radius (the paper's descriptor)
        rows = rings and bins = samples + 1. In general rows = n_channels * n_radii * rings,
        ordered channel, then radius (smallest first), then ring, and bins =
        :func:`n_bins` (samples, mapping). :attr:`histograms` is the same array with those axes.
    n_admissible : int
        Number of admissible vertices the histograms count (1..n_vertices; of the pool only,
        see ``pool``). With several radii each radius's rows count the vertices admissible at
        that radius, and this is the smallest of those counts.
    n_vertices : int
        Number of vertices of the mesh.
    radius : float
        R_max, radius of the largest ring (model units); with several radii, the largest.
    rings : int
        N_r >= 1.
    samples : int
        P >= 3.
    signal : str
        Name of the scalar h (one of :data:`edgelbp.signals.SIGNALS`, or 'custom' / a label of
        the user's choosing for a user array).
    hole_tolerance : float
        The fraction in [0, 1] used to decide when several loops still make one ring.
    mapping : str
        How a ring's bits become a bin (the ``codes`` of :func:`describe`): 'sum' (the paper's
        alpha = 1) or 'riu2' (:data:`MAPPINGS`).
    name : str
        Free label, e.g. the mesh file's stem.
    channels : tuple of str
        Names of the channels, e.g. ('L', 'a', 'b') for ``signal='lab'``; () for one channel
        (the signal itself).
    radii : tuple of float
        The radii R_max of a multi-scale descriptor, increasing, ending with ``radius``; () for
        one radius.
    pool : str
        Which vertices the histograms count (:data:`POOLS`): 'all' admissible vertices, the
        'quiet' ones of :func:`edgelbp.signals.quiet_vertices`, or a 'custom' mask.

    Notes
    -----
    Two descriptors are equal when all fields are equal and the matrices are identical.
    ``channels`` and ``radii`` are left out of :attr:`parameters` (and of the saved file) when
    empty, and ``pool`` when 'all', so that a one-channel, one-radius descriptor of every
    vertex is saved exactly as before.
    """

    matrix: np.ndarray = field(repr=False)
    n_admissible: int
    n_vertices: int
    radius: float
    rings: int
    samples: int
    signal: str
    hole_tolerance: float
    mapping: str = "sum"
    name: str = ""
    channels: tuple[str, ...] = ()
    radii: tuple[float, ...] = ()
    pool: str = "all"

    def __post_init__(self) -> None:
        def put(attr: str, value: Any) -> None:
            object.__setattr__(self, attr, value)

        rings = _check_int("rings", self.rings, 1, "use at least one ring")
        samples = _check_int("samples", self.samples, 3, "use at least 3 samples per ring")
        put("rings", rings)
        put("samples", samples)
        put("radius", _check_radius(self.radius))
        put("hole_tolerance", _check_hole_tolerance(self.hole_tolerance))
        n_vertices = _check_int("n_vertices", self.n_vertices, 1, "count the mesh's vertices")
        n_adm = _check_int(
            "n_admissible", self.n_admissible, 1, "a descriptor needs an admissible vertex"
        )
        if n_adm > n_vertices:
            raise ParameterError(
                f"n_admissible ({n_adm}) cannot exceed n_vertices ({n_vertices}): pass the "
                "counts of the same mesh"
            )
        put("n_vertices", n_vertices)
        put("n_admissible", n_adm)
        for attr in ("signal", "mapping", "name", "pool"):
            if not isinstance(getattr(self, attr), str):
                raise ParameterError(
                    f"{attr} must be a string, got {getattr(self, attr)!r}: pass its name"
                )
        if self.mapping not in MAPPINGS:
            raise ParameterError(
                f"unknown mapping {self.mapping!r}: use one of {', '.join(MAPPINGS)}"
            )
        if self.pool not in POOLS:
            raise ParameterError(f"unknown pool {self.pool!r}: use one of {', '.join(POOLS)}")
        put("channels", _check_channels(self.channels))
        radii = _check_radii(self.radii)
        if radii and radii[-1] != self.radius:
            raise ParameterError(
                f"radius ({self.radius!r}) must be the largest of the radii {list(radii)}: "
                "pass radius=max(radii)"
            )
        put("radii", radii)
        try:
            matrix = np.array(self.matrix, dtype=np.float64)  # a private copy
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                f"matrix must be a numeric (rings, samples + 1) array ({exc}): pass the output "
                "of histogram_matrix"
            ) from None
        shape = (self.n_channels * self.n_radii * rings, n_bins(samples, self.mapping))
        if matrix.shape != shape:
            paper = shape[0] == rings and self.mapping == "sum"
            what = "(rings, samples + 1)" if paper else "(channels x radii x rings, bins)"
            raise ParameterError(
                f"matrix must have shape {what} = {shape}, got {matrix.shape}: pass the matrix "
                "computed with these rings, samples, codes, channels and radii"
            )
        if not np.isfinite(matrix).all() or (matrix < 0).any():
            raise ParameterError(
                "matrix must hold finite non-negative frequencies: pass the output of "
                "histogram_matrix"
            )
        row_sums = matrix.sum(axis=1)
        if np.abs(row_sums - 1.0).max() > _ROW_SUM_TOLERANCE:
            raise ParameterError(
                f"every row of the matrix must sum to 1, got sums {np.round(row_sums, 6)}: "
                "normalise each ring's histogram by the number of admissible vertices"
            )
        matrix.setflags(write=False)
        put("matrix", matrix)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Descriptor):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name))
            if f.name == "matrix"
            else getattr(self, f.name) == getattr(other, f.name)
            for f in fields(self)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking array inside

    @property
    def parameters(self) -> dict[str, Any]:
        """Every field except the matrix, as plain Python values (``channels`` and ``radii`` as
        lists, and only when not empty; ``pool`` only when not 'all')."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "matrix"}
        for key in ("channels", "radii"):
            out[key] = list(out[key])
            if not out[key]:
                del out[key]
        if out["pool"] == "all":
            del out["pool"]
        return out

    @property
    def n_channels(self) -> int:
        """Number of channels (1 unless e.g. ``signal='lab'``)."""
        return max(1, len(self.channels))

    @property
    def n_radii(self) -> int:
        """Number of radii (1 unless the descriptor is multi-scale)."""
        return max(1, len(self.radii))

    @property
    def histograms(self) -> np.ndarray:
        """:attr:`matrix` as a read-only (channels, radii, rings, bins) view."""
        return self.matrix.reshape(self.n_channels, self.n_radii, self.rings, -1)

    @property
    def row_labels(self) -> list[str]:
        """A name per row of :attr:`matrix`: ``ring<k>``, prefixed by the channel (``L_``) when
        there are several channels and by the radius number (``r2_``) when there are several
        radii, e.g. ``L_r2_ring5``. The names of the PLY properties of the codes."""
        return row_labels(self.channels, len(self.radii), self.rings)

    @property
    def _version(self) -> int:
        paper = (self.mapping, self.channels, self.radii, self.pool) == ("sum", (), (), "all")
        return _FORMAT_VERSIONS[0] if paper else _FORMAT_VERSIONS[1]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict: the parameters plus ``matrix`` as nested lists."""
        out = self.parameters
        out["matrix"] = self.matrix.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Descriptor:
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        EdgeLBPError
            When keys are missing or unknown, or values are invalid.
        """
        names = {f.name for f in fields(cls)}
        optional = ("mapping", "name", "channels", "radii", "pool")
        required = {f.name for f in fields(cls) if f.name not in optional}
        if not isinstance(data, dict):
            raise EdgeLBPError(f"a descriptor dict is needed, got {type(data).__name__}")
        missing = required - data.keys()
        unknown = data.keys() - names
        if missing or unknown:
            raise EdgeLBPError(
                f"not a descriptor: missing keys {sorted(missing)}, unknown keys "
                f"{sorted(unknown)}: pass the output of Descriptor.to_dict()"
            )
        return cls(**data)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the descriptor to a ``.npz`` file, atomically.

        The archive holds ``matrix`` (float64, bit-exact) and ``parameters`` (a JSON string with
        every other field plus a format tag). The file is written at exactly ``path`` (no
        suffix is added); use a ``.npz`` name.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        header = {"format": _FORMAT, "version": self._version, **self.parameters}
        return atomic_save_npz(
            path,
            {"matrix": self.matrix, "parameters": np.array(json.dumps(header, sort_keys=True))},
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Descriptor:
        """Read a descriptor written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            When ``path`` does not exist.
        EdgeLBPError
            When the file is not a descriptor file (not an ``.npz``, missing members, a
            different format tag, invalid parameters).
        """
        path = Path(path)
        fix = "pass a file written by Descriptor.save"
        if not path.is_file():
            raise FileNotFoundError(f"no descriptor file at {path}")
        with open_npz(path, "a descriptor file", fix) as archive:
            members = set(archive.files)
            if not {"matrix", "parameters"} <= members:
                raise EdgeLBPError(
                    f"{path} is an .npz archive without the members 'matrix' and 'parameters' "
                    f"(it has {sorted(members)}), so not a descriptor: {fix}"
                )
            try:
                matrix = archive["matrix"]
                header_array = archive["parameters"]
            except NPZ_ERRORS as exc:
                raise EdgeLBPError(f"{path} has unreadable members ({exc}): {fix}") from exc
        if header_array.ndim != 0 or header_array.dtype.kind != "U":
            raise EdgeLBPError(f"{path} has no JSON parameter string, so not a descriptor: {fix}")
        header_text = str(header_array[()])
        try:
            header = json.loads(header_text)
        except json.JSONDecodeError as exc:
            raise EdgeLBPError(f"{path} has unreadable parameters ({exc}): {fix}") from exc
        if not isinstance(header, dict) or header.get("format") != _FORMAT:
            raise EdgeLBPError(f"{path} is an .npz archive but not an edgelbp descriptor: {fix}")
        if header.get("version") not in _FORMAT_VERSIONS:
            raise EdgeLBPError(
                f"{path} is a descriptor of format version {header.get('version')!r}, this "
                f"edgelbp reads versions {', '.join(map(str, _FORMAT_VERSIONS))}: recompute "
                "the descriptor"
            )
        params = {k: v for k, v in header.items() if k not in ("format", "version")}
        try:
            return cls.from_dict({**params, "matrix": matrix})
        except (TypeError, ValueError) as exc:  # EdgeLBPError is a ValueError
            raise EdgeLBPError(f"{path} holds an invalid descriptor: {exc}") from exc


def as_radii(radius: Any) -> tuple[float, ...]:
    """One radius or several, as an increasing tuple of positive floats (ParameterError)."""
    if isinstance(radius, list | tuple | np.ndarray):
        values = sorted(_check_radius(r) for r in radius)
        if not values or len(set(values)) != len(values):
            raise ParameterError(
                f"radius must be a length or a list of distinct lengths, got {radius!r}: "
                "e.g. radius=[0.03, 0.06]"
            )
        return tuple(values)
    return (_check_radius(radius),)


def ring_codes(
    topo: Any,
    channels_h: np.ndarray,
    radii: tuple[float, ...],
    rings: int,
    samples: int,
    hole_tolerance: float,
    update: Any = None,
) -> list[Any]:
    """:func:`edgelbp.rings.edge_lbp` once per channel and radius, in the descriptor's row order.

    ``topo`` is a :class:`edgelbp.mesh.Topology` (built once: the rings' geometry does not
    depend on the channel), ``channels_h`` an (n, channels) array, ``update`` a progress bar's
    ``update`` (called with each block's vertex count, n x channels x radii in all). Returns the
    :class:`~edgelbp.rings.EdgeLBPResult` of (channel 0, radius 0), (channel 0, radius 1), ...
    """
    from .rings import edge_lbp  # imported here: the descriptor module must not need the kernels

    return [
        edge_lbp(topo, None, channels_h[:, c], r, rings, samples, hole_tolerance, update=update)
        for c in range(channels_h.shape[1])
        for r in radii
    ]


def stacked_matrix(results: list[Any], samples: int, codes: str) -> tuple[np.ndarray, int]:
    """The descriptor matrix of :func:`ring_codes`' results and its ``n_admissible``.

    Each result's rows are normalised by the vertices admissible at its own radius (so that a
    multi-scale descriptor is exactly the stack of its one-radius descriptors); the count
    returned is the smallest of those.
    """
    matrix = np.concatenate(
        [histogram_matrix(r.values, r.admissible, samples, codes, r.transitions) for r in results]
    )
    return matrix, min(r.n_admissible for r in results)


def stack_results(results: list[Any]) -> Any:
    """:func:`ring_codes`' results as one :class:`~edgelbp.rings.EdgeLBPResult` (for export).

    ``values`` and ``transitions`` get one column per row of the descriptor (in its row order,
    see :attr:`Descriptor.row_labels`) and ``radii`` the ring radius of each column. A vertex is
    admissible when it is at every radius; ``reason`` is the reason at the largest radius at
    which it is not (that is, the last result in which it is not admissible), ``start`` the
    start points at the largest radius. One result is returned as it is.
    """
    if len(results) == 1:
        return results[0]
    last = results[-1]
    reason = np.array(last.reason)
    for r in reversed(results):
        reason = np.where(reason == 0, r.reason, reason).astype(last.reason.dtype)
    return type(last)(
        values=np.hstack([r.values for r in results]),
        transitions=np.hstack([r.transitions for r in results]),
        admissible=reason == 0,
        reason=reason,
        start=last.start,
        radii=np.concatenate([r.radii for r in results]),
        samples=last.samples,
        hole_tolerance=last.hole_tolerance,
    )


def auto_pool(signal: str) -> str:
    """What ``pool='auto'`` means for a descriptor of ``signal``: 'quiet' for relief, else
    'all'."""
    return "quiet" if signal == "relief" else "all"


def check_pool(pool: str | ArrayLike, signal: str, n: int, channels: int) -> str | np.ndarray:
    """:func:`describe`'s ``pool``, checked before any work: 'all', 'quiet' ('auto' resolved
    by the descriptor's ``signal`` name) or a bool mask of the ``n`` vertices."""
    if isinstance(pool, str):
        if pool == "auto":
            return auto_pool(signal)
        if pool == "quiet" and channels != 1:
            raise ParameterError(
                f"pool 'quiet' ranks the vertices by one signal, and {signal!r} has {channels} "
                "channels: pool 'all' of them (--pool all) or pass a mask of your own"
            )
        if pool in ("all", "quiet"):
            return pool
        raise ParameterError(
            f"unknown pool {pool!r}: use 'auto', 'all', 'quiet' or a bool array of one value "
            "per vertex"
        )
    mask = np.asarray(pool)
    if mask.dtype != np.bool_ or mask.shape != (n,):
        raise ParameterError(
            f"pool must be 'auto', 'all', 'quiet' or a bool array of one value per vertex "
            f"({n}), got {mask.dtype} of shape {mask.shape}"
        )
    if not mask.any():
        raise ParameterError("pool selects no vertex: pass pool='all' to count them all")
    return mask


def pooled(
    results: list[Any],
    pool: str | np.ndarray,
    values: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
) -> tuple[list[Any], str]:
    """:func:`ring_codes`' results with only the vertices of the pool (:func:`check_pool`)
    admissible, for the histograms, and the pool's name (:attr:`Descriptor.pool`).

    'quiet' ranks the vertices admissible at the largest radius (``results[-1]``) by the
    energy of ``values`` (n, 1) about them (:func:`edgelbp.signals.quiet_vertices`).
    """
    if isinstance(pool, str) and pool == "all":
        return results, "all"
    if isinstance(pool, str):
        from .signals import quiet_vertices

        last = results[-1]
        mask = quiet_vertices(
            vertices, faces, values[:, 0], float(last.radii[-1]), among=last.admissible
        )
    else:
        mask = pool
    out = [replace(r, admissible=r.admissible & mask) for r in results]
    if not min(r.n_admissible for r in out):
        raise NoAdmissibleVertexError(
            f"none of the {int(mask.sum()):,} vertices of the pool is admissible: pool "
            "admissible vertices, or pass pool='all'"
        )
    return out, "quiet" if isinstance(pool, str) else "custom"


def describe(
    vertices: ArrayLike,
    faces: ArrayLike,
    colors: ArrayLike | None = None,
    h: ArrayLike | None = None,
    *,
    radius: float | Sequence[float],
    rings: int = 5,
    samples: int = 15,
    signal: str | ArrayLike = "lightness",
    hole_tolerance: float = 0.5,
    quality: ArrayLike | None = None,
    name: str = "",
    codes: str = "sum",
    pool: str | ArrayLike = "auto",
) -> Descriptor:
    """Compute the edgeLBP descriptor of a triangle mesh.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
        Consistently oriented triangles.
    colors : array_like, shape (n, 3) or (n, 4), optional
        Vertex colours (floats in [0, 1] or uint8), for ``signal='lightness'`` or ``'gray'``.
    h : array_like, shape (n,), optional
        A ready-made scalar on the vertices. When given it is used instead of ``signal``,
        and ``signal`` only names it in the descriptor: the default ``'lightness'`` is
        recorded as ``'custom'``, any other string as it is.
    radius : float or sequence of float
        R_max, radius of the largest ring, in model units (keyword only). Several radii give a
        multi-scale descriptor: the rings of each radius are computed separately and their
        histograms stacked (smallest radius first); at each radius a vertex is counted when it
        is admissible at that radius, so the descriptor equals the stack of the one-radius
        descriptors.
    rings : int
        N_r >= 1; ring k has radius k * radius / rings.
    samples : int
        P >= 3 samples per ring.
    signal : str or array_like
        See :func:`edgelbp.signals.compute_signal`; an array is recorded as ``'custom'``.
        ``'lab'`` (needs ``colors``) computes codes on CIE L*, a* and b* separately: a
        three-channel descriptor (channels 'L', 'a', 'b').
    hole_tolerance : float
        In [0, 1]: a vertex whose ring has a second loop at least this fraction as long as the
        longest is not admissible (SPEC.md, "Several loops").
    quality : array_like, shape (n,), optional
        Per-vertex quality, for ``signal='quality'``.
    name : str
        Label stored in the descriptor.
    codes : {'sum', 'riu2'}
        'sum' (the paper's count of ones, P + 1 bins) or 'riu2' (the count when the ring's
        pattern is uniform, at most 2 circular transitions, else bin P + 1: P + 2 bins).
        Stored as :attr:`Descriptor.mapping`.
    pool : {'auto', 'all', 'quiet'} or array_like of bool, shape (n,)
        Which vertices the histograms count, of those admissible (:attr:`Descriptor.pool`):
        'all'; 'quiet', where the signal is quietest at twice R_max
        (:func:`edgelbp.signals.quiet_vertices`; one channel only), which keeps the base
        shape's own detail out of a relief descriptor; or a mask of the caller's ('custom': as
        describing the part of the mesh it covers). 'auto' (default): 'quiet' for
        ``signal='relief'`` (the held-out choice, docs/results "Pooling where the relief is
        quiet"), 'all' otherwise.

    Returns
    -------
    Descriptor

    Raises
    ------
    ParameterError
        Bad radius, rings, samples or hole_tolerance, or both ``h`` and an array ``signal``.
    SignalError
        Missing colours or quality, unknown signal name, h of the wrong length or non-finite.
    MeshError
        Malformed mesh.
    NoAdmissibleVertexError
        When no vertex is admissible (the message gives the reasons).
    """
    from .mesh import topology, validate_mesh
    from .signals import CHANNEL_SIGNALS, compute_channels

    radii = as_radii(radius)
    _, rings, samples, hole_tolerance = check_ring_parameters(
        radii[-1], rings, samples, hole_tolerance
    )
    codes = check_codes(codes)
    if not isinstance(name, str):
        raise ParameterError(f"name must be a string, got {name!r}: pass a label such as 'cow'")
    v, f = validate_mesh(vertices, faces)

    if h is not None:
        if not isinstance(signal, str):
            raise ParameterError(
                "both h and an array signal were given: pass the scalar once, as h=..."
            )
        values = compute_signal(h, v, f)[:, None]
        label = "custom" if signal == "lightness" else signal
    else:
        values = compute_channels(
            signal, v, f, colors=colors, quality=quality, radius=float(radii[-1])
        )
        label = signal if isinstance(signal, str) else "custom"
    channels = CHANNEL_SIGNALS.get(label, ()) if h is None else ()

    pool = check_pool(pool, label, len(v), values.shape[1])
    topo = topology(v, f)
    results = ring_codes(topo, values, radii, rings, samples, hole_tolerance)
    # Admissibility depends on the radius, not on the channel: the first channel's results say.
    for radius, result in zip(radii, results, strict=False):
        if not result.n_admissible:
            raise no_admissible_error("", topo, result.reason_counts(), radius)
    results, pool_name = pooled(results, pool, values, v, f)
    matrix, n_adm = stacked_matrix(results, samples, codes)
    return Descriptor(
        matrix=matrix,
        n_admissible=n_adm,
        n_vertices=len(v),
        radius=radii[-1],
        rings=rings,
        samples=samples,
        signal=label,
        hole_tolerance=hole_tolerance,
        mapping=codes,
        name=name,
        channels=channels,
        radii=radii,
        pool=pool_name,
    )

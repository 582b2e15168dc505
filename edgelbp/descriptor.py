"""The edgeLBP descriptor of a mesh: per ring, the distribution of the edgeLBP values.

D(k, m) = #{admissible v : LBP_k(v) = m} / n_adm, an (N_r, P + 1) matrix whose rows each sum
to 1 (SPEC.md, "Descriptor and distances"). :func:`describe` goes from a mesh to a
:class:`Descriptor`; :func:`histogram_matrix` is the counting step on its own.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._files import atomic_save_npz
from ._parameters import check_hole_tolerance as _check_hole_tolerance
from ._parameters import check_int as _check_int
from ._parameters import check_radius as _check_radius
from ._parameters import check_ring_parameters
from .errors import EdgeLBPError, NoAdmissibleVertexError, ParameterError
from .signals import compute_signal

__all__ = ["MAPPINGS", "Descriptor", "describe", "histogram_matrix"]

MAPPINGS = ("sum",)
_FORMAT = "edgelbp.Descriptor"
_FORMAT_VERSION = 1
_ROW_SUM_TOLERANCE = 1e-6


def histogram_matrix(values: ArrayLike, admissible: ArrayLike, samples: int) -> np.ndarray:
    """Per-ring normalised histograms of the edgeLBP values of the admissible vertices.

    Parameters
    ----------
    values : array_like of int, shape (n, rings)
        ``values[v, k]`` is LBP_k(v); rows of non-admissible vertices are ignored (they hold -1
        in :class:`edgelbp.rings.EdgeLBPResult`).
    admissible : array_like of bool, shape (n,)
    samples : int
        P, the number of samples per ring; values range over 0..P.

    Returns
    -------
    numpy.ndarray, shape (rings, samples + 1), float64
        ``D[k, m]`` = fraction of admissible vertices whose ring-k value is m; rows sum to 1.

    Raises
    ------
    NoAdmissibleVertexError
        When no vertex is admissible.
    ParameterError
        On mismatched shapes or admissible values outside 0..samples.
    """
    samples = _check_int("samples", samples, 3, "use the P the values were computed with")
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
    # One bincount over all rings: ring k's bins are shifted by k * (samples + 1).
    offsets = np.arange(rings, dtype=np.int64) * (samples + 1)
    counts = np.bincount((chosen + offsets).ravel(), minlength=rings * (samples + 1))
    return counts.reshape(rings, samples + 1) / n_adm


@dataclass(frozen=True, eq=False)
class Descriptor:
    """The edgeLBP descriptor of one mesh, with the parameters it was computed with.

    Attributes
    ----------
    matrix : numpy.ndarray, shape (rings, samples + 1), float64, read-only
        D(k, m); every row sums to 1.
    n_admissible : int
        Number of admissible vertices the histograms count (1..n_vertices).
    n_vertices : int
        Number of vertices of the mesh.
    radius : float
        R_max, radius of the largest ring (model units).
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
        How a ring's bits become a value; 'sum' (the paper's alpha = 1) is the only one.
    name : str
        Free label, e.g. the mesh file's stem.

    Notes
    -----
    Two descriptors are equal when all fields are equal and the matrices are identical.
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
        for attr in ("signal", "mapping", "name"):
            if not isinstance(getattr(self, attr), str):
                raise ParameterError(
                    f"{attr} must be a string, got {getattr(self, attr)!r}: pass its name"
                )
        if self.mapping not in MAPPINGS:
            raise ParameterError(
                f"unknown mapping {self.mapping!r}: use one of {', '.join(MAPPINGS)}"
            )
        try:
            matrix = np.array(self.matrix, dtype=np.float64)  # a private copy
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                f"matrix must be a numeric (rings, samples + 1) array ({exc}): pass the output "
                "of histogram_matrix"
            ) from None
        if matrix.shape != (rings, samples + 1):
            raise ParameterError(
                f"matrix must have shape (rings, samples + 1) = ({rings}, {samples + 1}), got "
                f"{matrix.shape}: pass the matrix computed with these rings and samples"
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
        """Every field except the matrix, as plain Python values."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "matrix"}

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
        required = {f.name for f in fields(cls) if f.name not in ("mapping", "name")}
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
        header = {"format": _FORMAT, "version": _FORMAT_VERSION, **self.parameters}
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
        unreadable = (OSError, ValueError, EOFError, zipfile.BadZipFile)
        try:
            archive = np.load(path, allow_pickle=False)
        except unreadable as exc:
            raise EdgeLBPError(f"{path} is not a descriptor file ({exc}): {fix}") from exc
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise EdgeLBPError(f"{path} holds a single .npy array, not a descriptor: {fix}")
        with archive:
            members = set(archive.files)
            if not {"matrix", "parameters"} <= members:
                raise EdgeLBPError(
                    f"{path} is an .npz archive without the members 'matrix' and 'parameters' "
                    f"(it has {sorted(members)}), so not a descriptor: {fix}"
                )
            try:
                matrix = archive["matrix"]
                header_array = archive["parameters"]
            except unreadable as exc:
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
        if header.get("version") != _FORMAT_VERSION:
            raise EdgeLBPError(
                f"{path} is a descriptor of format version {header.get('version')!r}, this "
                f"edgelbp reads version {_FORMAT_VERSION}: recompute the descriptor"
            )
        params = {k: v for k, v in header.items() if k not in ("format", "version")}
        try:
            return cls.from_dict({**params, "matrix": matrix})
        except (TypeError, ValueError) as exc:  # EdgeLBPError is a ValueError
            raise EdgeLBPError(f"{path} holds an invalid descriptor: {exc}") from exc


def describe(
    vertices: ArrayLike,
    faces: ArrayLike,
    colors: ArrayLike | None = None,
    h: ArrayLike | None = None,
    *,
    radius: float,
    rings: int = 5,
    samples: int = 15,
    signal: str | ArrayLike = "lightness",
    hole_tolerance: float = 0.5,
    quality: ArrayLike | None = None,
    name: str = "",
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
    radius : float
        R_max, radius of the largest ring, in model units (keyword only).
    rings : int
        N_r >= 1; ring k has radius k * radius / rings.
    samples : int
        P >= 3 samples per ring.
    signal : str or array_like
        See :func:`edgelbp.signals.compute_signal`; an array is recorded as ``'custom'``.
    hole_tolerance : float
        In [0, 1]: a vertex whose ring has a second loop at least this fraction as long as the
        longest is not admissible (SPEC.md, "Several loops").
    quality : array_like, shape (n,), optional
        Per-vertex quality, for ``signal='quality'``.
    name : str
        Label stored in the descriptor.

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
    from .mesh import mean_edge_length, validate_mesh
    from .rings import edge_lbp  # imported here: the descriptor module must not need the kernels

    radius, rings, samples, hole_tolerance = check_ring_parameters(
        radius, rings, samples, hole_tolerance
    )
    if not isinstance(name, str):
        raise ParameterError(f"name must be a string, got {name!r}: pass a label such as 'cow'")
    v, f = validate_mesh(vertices, faces)

    if h is not None:
        if not isinstance(signal, str):
            raise ParameterError(
                "both h and an array signal were given: pass the scalar once, as h=..."
            )
        values = compute_signal(h, v, f)
        label = "custom" if signal == "lightness" else signal
    else:
        values = compute_signal(signal, v, f, colors=colors, quality=quality)
        label = signal if isinstance(signal, str) else "custom"

    result = edge_lbp(
        v, f, values, radius, rings=rings, samples=samples, hole_tolerance=hole_tolerance
    )
    admissible = np.asarray(result.admissible, dtype=bool)
    n_adm = int(admissible.sum())
    if n_adm == 0:
        reasons = ", ".join(f"{k} {c}" for k, c in result.reason_counts().items())
        raise NoAdmissibleVertexError(
            f"no vertex of the {len(v)}-vertex mesh is admissible at radius {radius:g} "
            f"(not admissible: {reasons}): the radius is too large for the mesh, or the mesh "
            f"has no interior (an open patch narrower than 2 x radius); use a smaller radius, "
            f"e.g. a few mean edge lengths (the mean edge length is "
            f"{mean_edge_length(v, f):.4g})"
        )
    matrix = histogram_matrix(result.values, admissible, samples)
    return Descriptor(
        matrix=matrix,
        n_admissible=n_adm,
        n_vertices=len(v),
        radius=radius,
        rings=rings,
        samples=samples,
        signal=label,
        hole_tolerance=hole_tolerance,
        mapping="sum",
        name=name,
    )

"""Descriptor archives: the descriptors of a collection of meshes on disk, and appending to them.

An archive is one ``.npz`` (what ``edgelbp describe`` writes) with two sidecars beside it:

- the ``.npz`` holds ``names`` (N,), ``edgelbp`` (N, \\*matrix shape) -- the layout
  :func:`edgelbp.retrieval.load_collection` reads as the method 'edgelbp' -- and a ``metadata``
  member: JSON with the shared parameters, every model's input file, its SHA-256 and its
  descriptor parameters, the failures and the package version. It is complete on its own;
- ``.json``: a readable copy of that metadata;
- ``.csv``: one row per model, after a ``#`` line naming the version and parameters.

:func:`append_descriptor_collection` adds models to an archive without touching the others: it
refuses models described with other parameters (every :attr:`Descriptor.parameters` entry that is
not the model's own, plus the radius as given), skips files whose SHA-256 is in the archive
already, and rewrites the archive atomically (temporary file + ``os.replace``), so a crash
mid-append leaves the old archive as it was. One ``.npz`` rather than a directory store: every
reader (``retrieve``, ``evaluate``, ``numpy.load``) keeps reading one file, at the price of a
rewrite that grows with the archive (``scripts/bench_describe.py --append`` measures it: seconds
at 10K models, minutes at 100K, where the CSV sidecar is most of it).

Nothing here assumes 2-D matrices: they are stored as (N, \\*matrix.shape).
"""

from __future__ import annotations

import csv
import io as _stdio
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ._files import NPZ_ERRORS, atomic_save_npz, atomic_write_text, open_npz
from .descriptor import Descriptor
from .errors import EdgeLBPError, IncompatibleDescriptorsError, ParameterError
from .io import check_output_path, file_sha256, package_version

__all__ = [
    "AppendResult",
    "DescriptorCollection",
    "PER_MODEL",
    "append_descriptor_collection",
    "check_appendable",
    "collection_parameters",
    "load_descriptor_collection",
    "parameter_mismatches",
    "read_descriptor_csv",
    "save_descriptor_collection",
]

COLLECTION_FORMAT = "edgelbp.DescriptorCollection"
COLLECTION_VERSION = 1
#: Key of the descriptor matrices in a collection ``.npz`` (the method name for evaluation).
METHOD_KEY = "edgelbp"
#: The collection .npz member holding its metadata (the JSON sidecar's content) as a JSON string.
METADATA_KEY = "metadata"
#: Descriptor parameters that belong to one model, not to the collection: every other entry of
#: :attr:`Descriptor.parameters` must agree for models to share an archive. ``radius`` is the
#: absolute radius (2% of each model's own diagonal differs per model); the radius *as given*
#: is compared instead.
PER_MODEL = ("name", "n_vertices", "n_admissible", "radius", "radii")
_MIXED = "mixed"


@dataclass(frozen=True, eq=False)
class DescriptorCollection:
    """The descriptors of a collection of meshes, in input order, with their provenance.

    Attributes
    ----------
    descriptors : tuple of Descriptor
    files : tuple of str
        The input file of each descriptor, as given ('' when unknown).
    hashes : tuple of str
        SHA-256 of each input file ('' when unknown).
    parameters : dict
        Shared parameters (see :func:`collection_parameters`): rings, samples, mapping, signal,
        hole_tolerance, ... and radius as given (e.g. '2%').
    failed : tuple of dict
        Inputs that could not be described: ``{'file': ..., 'error': ...}``.
    edgelbp_version : str
    """

    descriptors: tuple[Descriptor, ...]
    files: tuple[str, ...]
    hashes: tuple[str, ...]
    parameters: dict[str, Any]
    failed: tuple[dict[str, str], ...] = ()
    edgelbp_version: str = ""

    def __len__(self) -> int:
        return len(self.descriptors)

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.descriptors]

    @property
    def matrices(self) -> np.ndarray:
        """All descriptor matrices, shape (N, \\*matrix shape)."""
        return np.stack([d.matrix for d in self.descriptors])

    def index(self, key: str) -> int:
        """Position of the model called ``key`` (its name, file name or path).

        Raises
        ------
        ParameterError
            When no model or several models match.
        """
        hits = [i for i, d in enumerate(self.descriptors) if d.name == key]
        if not hits:
            hits = [
                i
                for i, f in enumerate(self.files)
                if f and (f == key or Path(f).name == key or Path(f) == Path(key))
            ]
        if len(hits) == 1:
            return hits[0]
        if not hits:
            some = ", ".join(self.names[:5]) + (", ..." if len(self) > 5 else "")
            raise ParameterError(
                f"no model called {key!r} in the collection ({some}): pass one of its names, "
                "or a mesh file to describe as the query"
            )
        raise ParameterError(
            f"{len(hits)} models are called {key!r}: pass the file path to tell them apart"
        )


def collection_parameters(
    descriptors: Sequence[Descriptor], given: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The parameters the descriptors share: every :attr:`Descriptor.parameters` entry not in
    :data:`PER_MODEL` ('mixed' where they differ), updated with ``given`` (e.g. the radius as
    the user gave it, ``{'radius': '2%'}``).

    Without a given radius, ``radius`` is the common absolute radius (its ``repr``), or 'mixed'.
    """
    shared: dict[str, Any] = {}
    for d in descriptors:
        for key, value in d.parameters.items():
            if key in PER_MODEL:
                continue
            shared[key] = value if shared.get(key, value) == value else _MIXED
    radii = {repr(float(d.radius)) for d in descriptors}
    shared["radius"] = radii.pop() if len(radii) == 1 else _MIXED
    shared.update(given or {})
    return shared


def parameter_mismatches(archive: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The parameters in both mappings whose values differ, as 'NAME A (archive) vs B (new)'.

    ``pool`` is absent where it is 'all' (:attr:`Descriptor.parameters`), so it is compared
    as 'all' when one side lacks it.
    """
    archive = {"pool": "all", **archive}
    new = {"pool": "all", **new}
    return [
        f"{key} {archive[key]} in the archive, {new[key]} here"
        for key in archive
        if key in new and not _same_value(archive[key], new[key])
    ]


def _same_value(a: Any, b: Any) -> bool:
    """Equal as JSON sees them: a tuple read back from the archive is a list."""
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def _bin_labels(shape: tuple[int, ...]) -> list[str]:
    """CSV column names of a matrix's cells: ``ring<k>_bin<m>`` for (rings, bins) matrices,
    ``bin<i>_<j>_...`` (0-based indices) for any other shape."""
    if len(shape) == 2:
        return [f"ring{k}_bin{m}" for k in range(1, shape[0] + 1) for m in range(shape[1])]
    return ["bin" + "_".join(map(str, idx)) for idx in np.ndindex(*shape)]


def _shape_of(labels: Sequence[str], path: Any) -> tuple[int, ...]:
    if labels and all(b.startswith("ring") and "_bin" in b for b in labels):
        rings = len({b.split("_")[0] for b in labels})
        if rings == 0 or len(labels) % rings:
            raise EdgeLBPError(f"{path}: cannot tell the rings from the header")
        return rings, len(labels) // rings
    try:
        idx = np.array([[int(x) for x in b[3:].split("_")] for b in labels])
    except ValueError:
        raise EdgeLBPError(f"{path}: unexpected bin column names in the header") from None
    return tuple(int(n) for n in idx.max(axis=0) + 1)


def _provenance_line(parameters: dict[str, Any]) -> str:
    """One line naming the version and the shared parameters (CSV header comment)."""
    shown = [k for k in ("rings", "samples", "signal", "radius") if k in parameters]
    shown += sorted(k for k in parameters if k not in shown)
    return f"edgelbp {package_version()}; " + "; ".join(f"{k} {parameters[k]}" for k in shown)


def _csv_head(descriptors: Sequence[Descriptor], parameters: dict[str, Any]) -> str:
    """The provenance line and the header row of the CSV sidecar."""
    columns = ["name", "file", "n_vertices", "n_admissible", "radius"]
    return _csv_rows([columns + _bin_labels(descriptors[0].matrix.shape)], parameters)


def _csv_rows(rows: Sequence[Sequence[Any]], parameters: dict[str, Any] | None = None) -> str:
    buffer = _stdio.StringIO()
    if parameters is not None:
        buffer.write(f"# {_provenance_line(parameters)}\n")
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return buffer.getvalue()


def _csv_body(descriptors: Sequence[Descriptor], files: Sequence[str]) -> str:
    # repr() of a float round-trips exactly.
    return _csv_rows(
        [
            d.name,
            f,
            d.n_vertices,
            d.n_admissible,
            repr(d.radius),
            *map(repr, d.matrix.ravel().tolist()),
        ]
        for d, f in zip(descriptors, files, strict=True)
    )


def save_descriptor_collection(
    path: str | os.PathLike[str],
    descriptors: Sequence[Descriptor],
    *,
    files: Sequence[str | os.PathLike[str] | None] | None = None,
    hashes: Sequence[str] | None = None,
    parameters: dict[str, Any] | None = None,
    failed: Sequence[dict[str, str]] = (),
    force: bool = False,
    _csv_kept: str = "",
) -> tuple[Path, Path, Path]:
    """Write the descriptors of a collection: ``.npz``, ``.json`` sidecar and ``.csv``.

    Parameters
    ----------
    path : str or path-like
        The ``.npz`` file; the sidecars take the same name with ``.json`` and ``.csv``.
    descriptors : sequence of Descriptor
        In the order they should be listed; all with the same rings, samples, mapping and
        matrix shape.
    files : sequence of path-like, optional
        The input mesh of each descriptor (recorded, and hashed when ``hashes`` is None).
    hashes : sequence of str, optional
        SHA-256 of each input.
    parameters : dict, optional
        Extra shared parameters to record (e.g. ``{'radius': '2%'}``: the radius as given).
    failed : sequence of dict
        Inputs that could not be described, recorded in the metadata.
    force : bool
        Replace existing outputs.

    Returns
    -------
    (npz, json, csv) : tuple of pathlib.Path

    Raises
    ------
    ParameterError
        No descriptor, mismatched lengths, an output path that cannot be used.
    IncompatibleDescriptorsError
        Descriptors with different rings, samples, mapping or matrix shape.

    Notes
    -----
    The ``.npz`` holds ``names`` (N,) and ``edgelbp`` (N, \\*matrix shape), so that
    ``edgelbp evaluate`` reads it as the method 'edgelbp', and carries everything else (every
    model's descriptor parameters, file and SHA-256, the shared parameters, version,
    failures) as JSON in its ``metadata`` member (which ``edgelbp evaluate`` does not take for
    a method), so that it is complete on its own; the JSON sidecar is a readable copy and the
    CSV starts with a ``#`` line naming the version and parameters. The sidecars are written
    first and the ``.npz`` last, each atomically: the ``.npz`` is the archive. No timestamp is
    written: the same inputs give byte-identical files.
    """
    descriptors = list(descriptors)
    if not descriptors:
        raise ParameterError("no descriptor to save: describe at least one mesh")
    for d in descriptors:
        if not isinstance(d, Descriptor):
            raise ParameterError(f"expected Descriptor objects, got {type(d).__name__}")
    first = descriptors[0]
    key = (first.rings, first.samples, first.mapping, first.matrix.shape)
    for d in descriptors[1:]:
        if (d.rings, d.samples, d.mapping, d.matrix.shape) != key:
            raise IncompatibleDescriptorsError(
                f"descriptor {d.name!r} has (rings, samples, mapping, shape) = "
                f"{(d.rings, d.samples, d.mapping, d.matrix.shape)}, the first has {key}: "
                "describe the whole collection with the same parameters"
            )
    n = len(descriptors)
    file_list = [("" if f is None else str(f)) for f in (files or [None] * n)]
    if len(file_list) != n:
        raise ParameterError(f"{len(file_list)} files for {n} descriptors: pass one per descriptor")
    if hashes is None:
        hash_list = [file_sha256(f) if f and Path(f).is_file() else "" for f in file_list]
    else:
        hash_list = [str(h) for h in hashes]
        if len(hash_list) != n:
            raise ParameterError(f"{len(hash_list)} hashes for {n} descriptors")

    npz_path = Path(path)
    if npz_path.suffix.lower() != ".npz":
        raise ParameterError(
            f"the descriptor file {npz_path} must end in .npz: name it e.g. "
            f"{npz_path.with_suffix('.npz').name}"
        )
    json_path, csv_path = npz_path.with_suffix(".json"), npz_path.with_suffix(".csv")
    for out in (npz_path, json_path, csv_path):
        check_output_path(out, inputs=file_list, force=force)

    shared = collection_parameters(descriptors, parameters)
    metadata = {
        "format": COLLECTION_FORMAT,
        "version": COLLECTION_VERSION,
        "edgelbp_version": package_version(),
        "npz": npz_path.name,
        "method": METHOD_KEY,
        "parameters": shared,
        "count": n,
        # Every Descriptor parameter of every model, so that a field Descriptor gains later is
        # stored (and read back) without a change here.
        "items": [
            {"name": d.name, "file": f, "sha256": h, **d.parameters}
            for d, f, h in zip(descriptors, file_list, hash_list, strict=True)
        ],
        "failed": [dict(item) for item in failed],
    }
    head = _csv_head(descriptors, shared)
    # _csv_kept (appending): the old CSV's text, whose rows are the first models' as they are.
    kept = _csv_kept.count("\n") - head.count("\n") if _csv_kept.startswith(head) else -1
    if 0 < kept < n:
        table = _csv_kept + _csv_body(descriptors[kept:], file_list[kept:])
    else:
        table = head + _csv_body(descriptors, file_list)
    atomic_write_text(csv_path, table)
    atomic_write_text(json_path, _readable_json(metadata))
    atomic_save_npz(
        npz_path,
        {
            "names": np.array([d.name for d in descriptors], dtype=str),
            METHOD_KEY: np.stack([d.matrix for d in descriptors]),
            # UTF-8 bytes: a str array would be UTF-32, 4 bytes a character (40% of the file).
            METADATA_KEY: np.array(json.dumps(metadata, sort_keys=True).encode()),
        },
    )
    return npz_path, json_path, csv_path


def _readable_json(metadata: dict[str, Any]) -> str:
    """The metadata indented, one model per line (json's C encoder: 10K models in 0.1 s)."""
    rest = {k: v for k, v in metadata.items() if k not in ("items", "failed")}
    text = json.dumps(rest, indent=2)[:-2]  # without the closing "\n}"
    for key in ("items", "failed"):
        lines = ",\n".join(f"    {json.dumps(item)}" for item in metadata[key])
        text += f',\n  "{key}": [\n{lines}\n  ]' if lines else f',\n  "{key}": []'
    return text + "\n}\n"


#: What to do with a file that is not a collection.
_COLLECTION_FIX = "pass the .npz written by `edgelbp describe`"


def _read_embedded_metadata(npz_path: Path) -> dict[str, Any] | None:
    """The archive's own metadata; None when it has none (an older archive). A file that is
    not an ``.npz`` archive at all is an EdgeLBPError."""
    with open_npz(npz_path, "a descriptor collection", _COLLECTION_FIX) as data:
        if METADATA_KEY not in data.files:
            return None
        try:
            member = data[METADATA_KEY][()]
            meta = json.loads(member.decode() if isinstance(member, bytes) else str(member))
        except NPZ_ERRORS:
            return None
    return meta if isinstance(meta, dict) else None


#: The Descriptor fields an archive item may set (every field but the matrix).
_FIELDS = tuple(f.name for f in fields(Descriptor) if f.name != "matrix")


def _descriptor(item: dict[str, Any], shared: dict[str, Any], matrix: np.ndarray) -> Descriptor:
    """A model's Descriptor from its metadata item; a field the item lacks (archives written
    before it stored every field) comes from the shared parameters, else its default."""
    kwargs = {
        name: item[name] if name in item else shared[name]
        for name in _FIELDS
        if name in item or (name in shared and name not in PER_MODEL and shared[name] != _MIXED)
    }
    return Descriptor(matrix=matrix, **kwargs)


def load_descriptor_collection(path: str | os.PathLike[str]) -> DescriptorCollection:
    """Read a collection written by :func:`save_descriptor_collection`.

    Parameters
    ----------
    path : str or path-like
        The ``.npz`` (its metadata is inside; archives of older versions need the ``.json``
        sidecar beside it).

    Returns
    -------
    DescriptorCollection

    Raises
    ------
    ParameterError
        A missing file or sidecar.
    EdgeLBPError
        Files that are not a descriptor collection, or that disagree with each other.
    """
    npz_path = Path(path)
    json_path = npz_path.with_suffix(".json")
    fix = _COLLECTION_FIX
    if not npz_path.is_file():
        raise ParameterError(f"descriptor file {npz_path} does not exist: {fix}")
    meta = _read_embedded_metadata(npz_path)
    if meta is not None:
        json_path = npz_path  # the metadata is the archive's own; messages name it
    elif not json_path.is_file():
        raise ParameterError(
            f"{npz_path} has no parameters inside (written by an older edgelbp) and no sidecar "
            f"{json_path.name} beside it: keep the .json next to the .npz, or run `edgelbp "
            "describe` again"
        )
    else:
        try:
            meta = json.loads(json_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise EdgeLBPError(f"{json_path} is not readable JSON ({exc}): {fix}") from None
    if not isinstance(meta, dict) or meta.get("format") != COLLECTION_FORMAT:
        raise EdgeLBPError(f"{json_path} is not an edgelbp collection sidecar: {fix}")
    if meta.get("version") != COLLECTION_VERSION:
        raise EdgeLBPError(
            f"{json_path} has collection format version {meta.get('version')!r}; this edgelbp "
            f"reads version {COLLECTION_VERSION}: run `edgelbp describe` again"
        )
    with open_npz(npz_path, "a descriptor collection", fix) as archive:
        try:
            names = [str(x) for x in archive["names"].tolist()]
            matrices = np.asarray(archive[METHOD_KEY], dtype=np.float64)
        except NPZ_ERRORS as exc:
            message = f"{npz_path} is not a descriptor collection ({exc}): {fix}"
            raise EdgeLBPError(message) from None
    items = meta.get("items", [])
    params = meta.get("parameters", {})
    if len(items) != len(names) or [it.get("name") for it in items] != names:
        raise EdgeLBPError(
            f"{npz_path} and {json_path.name} list different models: they were not written "
            "together; run `edgelbp describe` again"
        )
    try:
        descriptors = tuple(
            _descriptor(it, params, matrix) for it, matrix in zip(items, matrices, strict=True)
        )
    except TypeError as exc:
        raise EdgeLBPError(f"{json_path} lacks a descriptor field ({exc}): {fix}") from None
    except EdgeLBPError as exc:
        raise EdgeLBPError(f"{npz_path} holds an invalid descriptor: {exc}") from None
    return DescriptorCollection(
        descriptors=descriptors,
        files=tuple(str(it.get("file", "")) for it in items),
        hashes=tuple(str(it.get("sha256", "")) for it in items),
        parameters=dict(params),
        failed=tuple(meta.get("failed", [])),
        edgelbp_version=str(meta.get("edgelbp_version", "")),
    )


def read_descriptor_csv(path: str | os.PathLike[str]) -> tuple[list[str], np.ndarray]:
    """Read the CSV sidecar back: names and matrices (N, \\*matrix shape).

    Raises
    ------
    EdgeLBPError
        A file that is not an edgelbp descriptor CSV.
    """
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    rows = [r for r in rows if not (r and r[0].startswith("#"))]  # the provenance line
    if not rows or rows[0][:5] != ["name", "file", "n_vertices", "n_admissible", "radius"]:
        raise EdgeLBPError(f"{path} is not an edgelbp descriptor CSV (unexpected header)")
    shape = _shape_of(rows[0][5:], path)
    names = [r[0] for r in rows[1:]]
    matrices = np.array([[float(x) for x in r[5:]] for r in rows[1:]], dtype=np.float64)
    return names, matrices.reshape(len(names), *shape)


# --- appending -----------------------------------------------------------------------------


@dataclass(frozen=True)
class AppendResult:
    """What :func:`append_descriptor_collection` did.

    Attributes
    ----------
    collection : DescriptorCollection
        The archive as written (the old models first, in their order, then the added ones).
    added : tuple of str
        Files of the models added.
    duplicates : tuple of str
        Files skipped because a file with the same SHA-256 is in the archive (or earlier in
        the addition).
    """

    collection: DescriptorCollection
    added: tuple[str, ...]
    duplicates: tuple[str, ...]


def check_appendable(
    archive: DescriptorCollection, parameters: Mapping[str, Any], path: Any
) -> None:
    """Refuse ``parameters`` (a mapping of parameter names to values) that differ from the
    archive's shared parameters.

    Raises
    ------
    ParameterError
        Naming each parameter that differs.
    """
    mismatches = parameter_mismatches(archive.parameters, parameters)
    if mismatches:
        raise ParameterError(
            f"cannot append to {path}: its models were described with other parameters "
            f"({'; '.join(mismatches)}): describe the new models with the archive's parameters, "
            "or write a new archive"
        )


def append_descriptor_collection(
    path: str | os.PathLike[str], addition: DescriptorCollection
) -> AppendResult:
    """Add the models of ``addition`` to the archive at ``path`` and rewrite it atomically.

    Parameters
    ----------
    path : str or path-like
        An archive written by :func:`save_descriptor_collection` (or ``edgelbp describe``).
    addition : DescriptorCollection
        New models, e.g. from :func:`edgelbp.describe_collection`. Its ``failed`` entries are
        recorded (replacing older failures of the same file).

    Returns
    -------
    AppendResult

    Raises
    ------
    ParameterError
        The models were described with other parameters than the archive's (the message names
        each one: rings, samples, signal, radius as given, or any other Descriptor parameter);
        the archive is missing.
    EdgeLBPError
        ``path`` is not a descriptor archive.

    Notes
    -----
    The old models are not recomputed: their matrices and metadata are copied. The sidecars are
    written first and the ``.npz`` last, each through a temporary file and ``os.replace``: a
    crash leaves the old ``.npz`` byte for byte (at worst with newer sidecars beside it, which
    the next append rewrites).
    """
    archive = load_descriptor_collection(path)
    if addition.descriptors:
        given = {"radius": addition.parameters["radius"]} if "radius" in addition.parameters else {}
        check_appendable(archive, collection_parameters(addition.descriptors, given), path)
    seen = {h for h in archive.hashes if h}
    keep, duplicates = [], []
    for i, h in enumerate(addition.hashes):
        if h and h in seen:
            duplicates.append(addition.files[i])
        else:
            keep.append(i)
            seen.add(h)
    added = tuple(addition.files[i] for i in keep)
    failed = [f for f in archive.failed if f.get("file") not in set(added)]
    failed += [f for f in addition.failed if f not in failed]
    descriptors = archive.descriptors + tuple(addition.descriptors[i] for i in keep)
    files = archive.files + added
    hashes = archive.hashes + tuple(addition.hashes[i] for i in keep)
    given = {"radius": archive.parameters["radius"]} if "radius" in archive.parameters else {}
    try:  # the old models' rows are copied, not formatted again
        old_csv = Path(path).with_suffix(".csv").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        old_csv = ""
    save_descriptor_collection(
        path,
        descriptors,
        files=files,
        hashes=hashes,
        parameters=given,
        failed=failed,
        force=True,
        _csv_kept=old_csv if old_csv.count("\n") - 2 == len(archive) else "",
    )
    # The parameters are the archive's: the new models' had to match them.
    collection = DescriptorCollection(
        descriptors, files, hashes, dict(archive.parameters), tuple(failed), package_version()
    )
    return AppendResult(collection, added, tuple(duplicates))

"""The ``edgelbp`` command.

Subcommands (``edgelbp SUBCOMMAND --help`` shows each one's options and an example):

- ``codes``: per-vertex codes of one mesh, written as a PLY (quality + one property per ring);
- ``describe``: descriptors of a collection of meshes, as ``.npz`` + ``.json`` + ``.csv``;
- ``distance``: the distance between two meshes (or descriptor files);
- ``retrieve``: the models of a collection nearest to a query, as a ranked table;
- ``index``: ``index build``, a nearest-neighbour index of a collection that ``retrieve`` uses;
- ``locate``: where on a mesh a query pattern is (distance as quality, region as a property);
- ``demo``: runs on meshes that ship with PyMeshLab and on generated patterns, and writes
  coloured PLYs and a short report.

Every subcommand is a :class:`Command` in :data:`COMMANDS`: one function that adds its
arguments and one that runs it. Subcommands of other modules (``evaluate``, ``view``) are
listed in :data:`EXTERNAL_COMMANDS` and imported only when used.

Errors are printed as one line, ``edgelbp: error: ...``, with exit code 2 for bad input and 1
for anything unexpected; warnings as ``edgelbp: warning: ...``. No traceback, no partial
output, inputs untouched.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._progress import bar as _progress  # on stderr, drawn only on a terminal
from .errors import EdgeLBPError, NoAdmissibleVertexError, ParameterError

__all__ = ["Command", "COMMANDS", "EXTERNAL_COMMANDS", "build_parser", "main", "run_demo"]

PROG = "edgelbp"


@dataclass(frozen=True)
class Command:
    """A subcommand: its help line, an example, and the functions that set it up and run it.

    ``run(args)`` returns the exit code; it raises :class:`~edgelbp.errors.EdgeLBPError` for
    bad input, which :func:`main` prints as one line.
    """

    name: str
    help: str
    example: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: Subcommands that live in other modules, imported only when invoked: name -> (module, help).
#: The module provides ``cli_command() -> Command``; until it does, the subcommand says so.
EXTERNAL_COMMANDS: dict[str, tuple[str, str]] = {
    # issue 4: retrieval measures of a described collection
    "evaluate": (
        "edgelbp.evaluation",
        "retrieval measures (NN, FT, ST, E, nDCG, mAP) of a collection",
    ),
    # issue 5: pictures of the codes
    "view": ("edgelbp.viz", "show the codes of a mesh in a window, or render them to an image"),
}


#: The library's messages speak Python (``force=True``); on the command line they are told in
#: its words (``--force``).
_CLI_WORDS = (
    (re.compile(r"\bforce=True\b"), "--force"),
    (re.compile(r"\bsignal='(\w+)'"), r"--signal \1"),
    (re.compile(r"\bhole_tolerance=(?=\S)"), "--hole-tolerance "),
    (re.compile(r"\bradius=(?=\S)"), "--radius "),
    (re.compile(r"\b(?:jobs|n_workers)=(?=\d)"), "--jobs "),  # describe's workers
)


def _cli_words(message: str) -> str:
    for pattern, replacement in _CLI_WORDS:
        message = pattern.sub(replacement, message)
    return message


def _say(message: str, kind: str = "warning") -> None:
    text = _cli_words(" ".join(str(message).split()))
    print(f"{PROG}: {kind}: {text}", file=sys.stderr)


# --- shared arguments ----------------------------------------------------------------------

_RADIUS_HELP = (
    "radius of the largest ring: a length in model units (0.05) or a percentage of the "
    "bounding-box diagonal (2%%); default %(default)s (docs/method.md); 0.4 of the pattern's "
    "period is best when it is known"
)


def _add_parameters(
    parser: argparse.ArgumentParser,
    radius_help: str = _RADIUS_HELP,
    descriptor: bool = False,
    codes: bool = False,
) -> None:
    """The ring parameters; with ``descriptor`` (codes, describe) also --codes, --pool,
    --signal lab and several radii; with ``codes`` (locate) --codes alone."""
    from .descriptor import MAPPINGS
    from .radius import DEFAULT_RADIUS
    from .signals import CHANNEL_SIGNALS, SIGNALS

    group = parser.add_argument_group("edgeLBP parameters")
    if descriptor:
        radius_help += "; several radii, comma-separated (2%%,4%%), give a multi-scale descriptor"
    group.add_argument("--radius", "-r", default=str(DEFAULT_RADIUS), help=radius_help)
    group.add_argument("--rings", type=int, default=5, help="number of rings (default 5)")
    group.add_argument(
        "--samples", type=int, default=15, help="samples per ring; codes lie in 0..samples (15)"
    )
    group.add_argument(
        "--signal",
        default="lightness",
        choices=SIGNALS + tuple(CHANNEL_SIGNALS) if descriptor else SIGNALS,
        help="the scalar the pattern lives in (default lightness: CIELab L* of the colours"
        + ("; lab: L*, a* and b*, three channels)" if descriptor else ")"),
    )
    if descriptor or codes:
        group.add_argument(
            "--codes",
            default="sum",
            choices=MAPPINGS,
            help="sum: the paper's count of ones (default); riu2: the count for uniform "
            "patterns (at most 2 transitions), one extra bin for the others",
        )
    if descriptor:
        group.add_argument(
            "--pool",
            default="auto",
            choices=("auto", "all", "quiet"),
            help="which vertices the descriptor counts: all, or quiet (where the signal is "
            "quietest, keeping a shape's own detail out of a relief descriptor); auto "
            "(default): quiet for --signal relief, all otherwise",
        )
    group.add_argument(
        "--hole-tolerance",
        type=float,
        default=0.5,
        help="a second loop at least this fraction of a ring makes a vertex not admissible "
        "(default 0.5; 0 is the strictest)",
    )


def _parameters(args: argparse.Namespace) -> dict[str, Any]:
    out = {
        "radius": args.radius,
        "rings": args.rings,
        "samples": args.samples,
        "signal": args.signal,
        "hole_tolerance": args.hole_tolerance,
    }
    if getattr(args, "codes", "sum") != "sum":  # codes, describe and locate have --codes
        out["codes"] = args.codes
    if hasattr(args, "pool"):  # codes and describe; resolved here so that --append checks it
        from .descriptor import auto_pool

        out["pool"] = auto_pool(args.signal) if args.pool == "auto" else args.pool
    return out


def _check_parameters(args: argparse.Namespace) -> None:
    """Reject bad parameters before any mesh is read."""
    from .radius import parse_radii

    if args.radius is not None:
        parse_radii(str(args.radius))
    if args.rings < 1:
        raise ParameterError(f"--rings must be at least 1, got {args.rings}")
    if args.samples < 3:
        raise ParameterError(f"--samples must be at least 3, got {args.samples}")
    if not 0 <= args.hole_tolerance <= 1:
        raise ParameterError(f"--hole-tolerance must lie in [0, 1], got {args.hole_tolerance}")


def _add_force(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", "-f", action="store_true", help="replace existing outputs")


# --- codes ---------------------------------------------------------------------------------


def _codes_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mesh", help="input mesh (PLY, OBJ, OFF, STL, ... anything PyMeshLab reads)"
    )
    parser.add_argument("-o", "--output", required=True, help="output .ply")
    _add_parameters(parser, descriptor=True)
    parser.add_argument(
        "--ring", type=int, default=None, help="which ring goes into the quality (default: largest)"
    )
    parser.add_argument(
        "--color-by",
        choices=("mesh", "codes", "none"),
        default="mesh",
        help="vertex colours of the output: the mesh's own (default), the codes, or none",
    )
    _add_force(parser)


def _codes_run(args: argparse.Namespace) -> int:
    from .io import check_output_path, compute_codes, load_mesh, save_codes_ply

    _check_parameters(args)
    if args.ring is not None and not 1 <= args.ring <= args.rings:
        raise ParameterError(f"--ring must lie in 1..{args.rings}, got {args.ring}")
    out = check_output_path(args.output, inputs=[args.mesh], force=args.force, suffix=".ply")
    with _progress(total=3, desc=Path(args.mesh).name, unit="step") as bar:
        mesh = load_mesh(args.mesh)
        for note in mesh.notes_for(args.signal):
            _say(note)
        bar.update()
        codes = compute_codes(mesh, **_parameters(args), progress=_progress)
        for warning in codes.warnings:
            _say(warning)
        bar.update()
        # --ring counts the rings of the first channel at the largest radius.
        first = (codes.descriptor.n_radii - 1) * args.rings
        ring = first + (args.ring or args.rings)
        save_codes_ply(
            out,
            mesh,
            codes.result,
            ring=ring,
            color_by=args.color_by,
            comments=[_provenance(codes, mesh)],
            force=args.force,
            labels=codes.descriptor.row_labels,
        )
        bar.update()
    d = codes.descriptor
    given = f" ({codes.radius_given})" if codes.radius_given.endswith("%") else ""
    pooled = f" (the descriptor counts the {d.pool} {d.n_admissible:,})" if d.pool != "all" else ""
    print(
        f"wrote {out}: {codes.result.n_admissible:,} of {d.n_vertices:,} vertices admissible"
        f"{pooled}, radius {codes.radius:.6g}{given}, {d.rings} rings x {d.samples} samples of "
        f"{d.signal}; quality = {d.row_labels[ring - 1].replace('ring', 'ring ').replace('_', ' ')}"
    )
    return 0


def _provenance(codes: Any, mesh: Any) -> str:
    d = codes.descriptor
    source = mesh.path.name if mesh.path else mesh.name
    return (
        f"source {source} radius {codes.radius!r} ({codes.radius_given}) rings {d.rings} "
        f"samples {d.samples} signal {d.signal} hole_tolerance {d.hole_tolerance}"
        + (f" codes {d.mapping}" if d.mapping != "sum" else "")
    )


# --- describe ------------------------------------------------------------------------------


def _describe_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("meshes", nargs="+", help="input meshes")
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("-o", "--output", help="output .npz (+ .json, .csv)")
    out.add_argument(
        "--append",
        metavar="ARCHIVE",
        help="add the meshes to this .npz (written by describe) instead: same parameters "
        "required, files already in it (same SHA-256) skipped, the others not recomputed",
    )
    _add_parameters(parser, descriptor=True)
    parser.add_argument(
        "--jobs",
        "-j",
        type=int,
        default=None,
        help="worker processes (default 1, with --dask 2; 0: one per core)",
    )
    parser.add_argument(
        "--dask",
        action="store_true",
        help="run on a Dask LocalCluster of --jobs processes started for the run "
        "(pip install 'edgelbp[distributed]')",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler, e.g. tcp://HOST:8786 (its workers "
        "must read the mesh paths as given)",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="stop at the first mesh that cannot be described (default: skip it and go on)",
    )
    _add_force(parser)


def _quiet_numba() -> None:
    # Numba's threading-layer notices are not about the user's data.
    with contextlib.suppress(ImportError):
        from numba.core.errors import NumbaWarning

        warnings.filterwarnings("ignore", category=NumbaWarning)


def _new_meshes(paths: Sequence[str], archive: Any = None) -> list[str]:
    """The paths whose content is not in ``archive`` (by SHA-256), each content once.

    A file listed twice, or two copies of one file, would be two models of one mesh, each
    the other's nearest neighbour: described once, the others told as skipped.
    """
    from .io import file_sha256

    seen = {h: "the archive" for h in (archive.hashes if archive is not None else ()) if h}
    new = []
    for path in paths:
        try:
            digest = file_sha256(path)
        except OSError:  # describe says what is wrong with it
            new.append(path)
            continue
        if digest in seen:
            _say(f"skipped {path}: already in {seen[digest]} (same SHA-256)")
        else:
            seen[digest] = path
            new.append(path)
    return new


def _describe_run(args: argparse.Namespace) -> int:
    from .archive import (
        append_descriptor_collection,
        check_appendable,
        load_descriptor_collection,
        save_descriptor_collection,
    )
    from .batch import dask_client, describe_collection
    from .io import check_output_path
    from .radius import radius_text

    _check_parameters(args)
    if args.jobs is not None and args.jobs < 0:
        raise ParameterError(f"--jobs must be 0 (one per core) or more, got {args.jobs}")
    jobs = (os.cpu_count() or 1) if args.jobs == 0 else args.jobs
    parameters = _parameters(args)
    paths = list(args.meshes)
    if args.append is not None:
        out = Path(args.append)
        archive = load_descriptor_collection(out)
        # Refused before any mesh is read; the descriptors are checked again before writing.
        check_appendable(archive, parameters | {"radius": radius_text(args.radius)}, out)
        paths = _new_meshes(paths, archive)
        if not paths:
            print(f"{out} holds every one of these meshes already: nothing to add")
            return 0
    else:
        out = Path(args.output)
        for target in (out, out.with_suffix(".json"), out.with_suffix(".csv")):
            check_output_path(target, inputs=paths, force=args.force, suffix=target.suffix)
        if out.suffix.lower() != ".npz":
            raise ParameterError(f"the output {out} must end in .npz")
        paths = _new_meshes(paths)
    on_dask = args.dask or args.scheduler is not None
    with contextlib.ExitStack() as stack:
        client, threads = (
            stack.enter_context(dask_client(args.scheduler, jobs or 2)) if on_dask else (None, None)
        )
        try:
            collection = describe_collection(
                paths, client, jobs=jobs or 1, threads=threads, strict=args.strict, **parameters
            )
        except EdgeLBPError as exc:
            if not args.strict:
                raise
            raise EdgeLBPError(f"{exc} (--strict: nothing was written)") from None
    if not collection.descriptors:
        raise EdgeLBPError(
            f"none of the {len(paths)} meshes could be described (see the warnings "
            "above); nothing was written"
        )
    skipped = f", {len(collection.failed)} skipped" if collection.failed else ""
    if args.append is not None:
        result = append_descriptor_collection(out, collection)
        print(
            f"appended {len(result.added)} descriptors to {out}{skipped}: "
            f"{len(result.collection)} in all"
        )
        return 0
    save_descriptor_collection(
        out,
        collection.descriptors,
        files=collection.files,
        hashes=collection.hashes,
        parameters={"radius": collection.parameters["radius"]},
        failed=collection.failed,
        force=args.force,
    )
    print(
        f"wrote {out} (+ {out.with_suffix('.json').name}, {out.with_suffix('.csv').name}): "
        f"{len(collection)} descriptors{skipped}"
    )
    return 0


# --- distance ------------------------------------------------------------------------------

_METRICS = ("bhattacharyya", "euclidean", "emd")


def _distance_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("a", help="a mesh, or a descriptor .npz (Descriptor.save)")
    parser.add_argument("b", help="a mesh, or a descriptor .npz")
    parser.add_argument(
        "--metric",
        "-m",
        choices=_METRICS,
        default="bhattacharyya",
        help="the distance between descriptors (default bhattacharyya; docs/method.md)",
    )
    _add_parameters(parser)


def _descriptor_file(item: str | Path) -> Any:
    """The descriptor in a ``.npz``: one ``Descriptor.save`` wrote, or a collection of one model
    (``edgelbp describe one.ply -o one.npz``)."""
    from .archive import load_descriptor_collection
    from .descriptor import Descriptor

    path = Path(item)
    if not path.is_file():
        raise ParameterError(f"descriptor file {path} does not exist: check the path")
    try:
        return Descriptor.load(path)
    except EdgeLBPError as single:
        try:
            collection = load_descriptor_collection(path)
        except EdgeLBPError:
            raise single from None
    if len(collection) != 1:
        raise ParameterError(
            f"{path} is a collection of {len(collection)} descriptors: pass the file of one "
            "model (edgelbp describe MESH -o ONE.npz), or name the model with retrieve --query"
        )
    return collection.descriptors[0]


def _descriptor_of(item: str, args: argparse.Namespace) -> Any:
    from .io import compute_codes, load_mesh

    if Path(item).suffix.lower() == ".npz":
        return _descriptor_file(item)
    mesh = load_mesh(item)
    for note in mesh.notes_for(args.signal):
        _say(note)
    codes = compute_codes(mesh, **_parameters(args))
    for warning in codes.warnings:
        _say(warning)
    return codes.descriptor


def _distance_run(args: argparse.Namespace) -> int:
    from .distances import distance

    _check_parameters(args)
    a = _descriptor_of(args.a, args)
    b = _descriptor_of(args.b, args)
    print(f"{distance(a, b, metric=args.metric):.6f}")
    return 0


# --- locate --------------------------------------------------------------------------------


def _locate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", help="the mesh to search (PLY, OBJ, OFF, ...)")
    parser.add_argument(
        "--query",
        "-q",
        required=True,
        help="the pattern sought: a sample mesh (described at --radius) or a descriptor .npz "
        "(Descriptor.save; then --radius defaults to its radius)",
    )
    parser.add_argument("-o", "--output", required=True, help="output .ply")
    parser.add_argument(
        "--window",
        "-w",
        required=True,
        help="radius of each vertex's window: a length or a percentage of the bounding-box "
        "diagonal (15%%); 2.5-4 x the radius (3.75 x chose best on held-out models)",
    )
    parser.add_argument(
        "--metric",
        "-m",
        choices=_METRICS,
        default="bhattacharyya",
        help="the distance of each window's descriptor to the query's (default bhattacharyya)",
    )
    parser.add_argument(
        "--rule",
        choices=("cut", "background", "otsu"),
        default="cut",
        help="the region: each vertex's own evidence labelled by a minimum graph cut over the "
        "mesh edges (default); windows nearer the query than the mesh's background, averaged, "
        "with the mesh's own tones (the cut's start); or Otsu's threshold of the distances",
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="a fixed distance at or below which a vertex is in the region (instead of --rule)",
    )
    from .radius import DEFAULT_RADIUS

    default = str(DEFAULT_RADIUS).replace("%", "%%")
    _add_parameters(
        parser,
        radius_help="radius of the largest ring: a length in model units (0.05) or a percentage "
        f"of the bounding-box diagonal (2%%); default: a descriptor .npz query's own radius, "
        f"{default} of this mesh's diagonal for a mesh query (docs/method.md)",
        codes=True,
    )
    parser.set_defaults(radius=None)
    _add_force(parser)


def _locate_query(args: argparse.Namespace, radius: float | None) -> Any:
    """The query descriptor: loaded from .npz, or described on the sample mesh at ``radius``
    and half of it (:func:`edgelbp.locate.query_radii`)."""
    from .io import compute_codes, load_mesh

    path = Path(args.query)
    if not path.is_file():
        raise ParameterError(f"query {path} does not exist: pass a sample mesh or a .npz")
    if path.suffix.lower() == ".npz":
        return _descriptor_file(path)
    from .locate import query_radii

    sample = load_mesh(path)
    parameters = _parameters(args) | {"radius": query_radii(radius)}
    return compute_codes(sample, **parameters).descriptor


def _locate_run(args: argparse.Namespace) -> int:
    from .io import (
        check_output_path,
        check_signal_source,
        load_mesh,
        package_version,
        save_located_ply,
    )
    from .locate import locate
    from .radius import DEFAULT_RADIUS, parse_radius

    _check_parameters(args)
    window_spec = parse_radius(args.window, "window")
    out = check_output_path(
        args.output, inputs=[args.mesh, args.query], force=args.force, suffix=".ply"
    )
    with _progress(total=3, desc=Path(args.mesh).name, unit="step") as bar:
        mesh = load_mesh(args.mesh)
        for note in mesh.notes_for(args.signal):
            _say(note)
        check_signal_source(mesh.name, args.signal, mesh)
        # One default radius (docs/method.md), taken from the searched mesh so that the sample
        # is described at the same absolute radius; a descriptor query brings its own.
        spec = args.radius
        if spec is None and Path(args.query).suffix.lower() != ".npz":
            spec = str(DEFAULT_RADIUS)
        radius = None if spec is None else parse_radius(spec).resolve(mesh.vertices)
        query = _locate_query(args, radius)
        if query.mapping != args.codes:  # as locate checks rings and samples against the query
            raise ParameterError(
                f"query {args.query}: the query was described with codes={query.mapping!r} but "
                f"--codes {args.codes} was asked: pass --codes {query.mapping}"
            )
        bar.update()
        try:
            result = locate(
                mesh.vertices,
                mesh.faces,
                query,
                colors=mesh.colors,
                radius=radius,
                window=window_spec.resolve(mesh.vertices),
                signal=args.signal,
                rings=args.rings,
                samples=args.samples,
                metric=args.metric,
                rule=args.rule,
                threshold=args.threshold,
                quality=mesh.quality,
                progress=True,  # the rings' and windows' bars, on a terminal only
            )
        except ParameterError as exc:
            raise ParameterError(f"query {args.query}: {exc}") from None
        except NoAdmissibleVertexError as exc:  # nothing to locate: say why, write nothing
            raise NoAdmissibleVertexError(f"{mesh.name}: {exc}") from None
        if not (result.window_count >= result.min_vertices).any():  # a file of NaN: no
            raise ParameterError(
                f"{mesh.name}: no window of radius {result.window:.4g} holds the "
                f"{result.min_vertices} admissible vertices a distance needs, so no vertex "
                f"has one: use a larger --window (a few times the radius {result.radius:.4g}; "
                "the default of the filters is 15%)"
            )
        bar.update()
        p = result.parameters
        save_located_ply(
            out,
            mesh,
            result,
            [
                f"edgelbp {package_version()} locate",
                "quality = edgelbp_distance (-1 where undefined)",
                f"query {Path(args.query).name} radius {p['radius']:.6g} window "
                f"{p['window']:.6g} metric {p['metric']} threshold {p['threshold']:.6g} "
                f"({p['threshold_rule']})",
            ],
        )
        bar.update()
    n = mesh.n_vertices
    undefined = int((~(result.window_count >= result.min_vertices)).sum())
    background = result.threshold_rule == "background"
    cut = f"{'score' if background else 'distance'} <= {result.threshold:.4g}"
    if result.threshold_rule == "cut":
        cut = f"minimum cut, beta {result.beta:.4g}"
    print(
        f"wrote {out}: {int(result.region.sum()):,} of {n:,} vertices in the region ({cut}, "
        f"{result.threshold_rule}); radius {result.radius:.6g}, "
        f"window {result.window:.6g}; {undefined:,} vertices with too few admissible "
        f"neighbours (< {result.min_vertices}) have no distance"
    )
    return 0


# --- retrieve ------------------------------------------------------------------------------


def _retrieve_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("collection", help="descriptors .npz written by `edgelbp describe`")
    parser.add_argument(
        "--query",
        "-q",
        required=True,
        help="a model of the collection (its name or file), or a mesh / descriptor file",
    )
    parser.add_argument("-k", type=int, default=10, help="number of results (default 10)")
    parser.add_argument(
        "--metric",
        "-m",
        choices=_METRICS,
        default="bhattacharyya",
        help="the distance between descriptors (default bhattacharyya; an index serves one metric)",
    )
    parser.add_argument(
        "--format",
        choices=("table", "json", "csv"),
        default="table",
        help="output: an aligned table (default), JSON or CSV (rank,name,distance,file)",
    )
    parser.add_argument(
        "--index",
        default=None,
        help="nearest-neighbour index (edgelbp index build); default: COLLECTION.index when it "
        "exists and fits, brute force otherwise",
    )


def _retrieve_run(args: argparse.Namespace) -> int:
    from .archive import load_descriptor_collection
    from .io import compute_codes, load_mesh

    if args.k < 1:
        raise ParameterError(f"-k must be at least 1, got {args.k}")
    collection = load_descriptor_collection(args.collection)
    exclude = None
    try:
        exclude = collection.index(args.query)
        query = collection.descriptors[exclude]
    except ParameterError:
        path = Path(args.query)
        if not path.is_file():
            if path.exists() or path.parent != Path("."):  # a path, not a model's name
                problem = "is not a file" if path.exists() else "does not exist"
                raise ParameterError(
                    f"the query {path} {problem}, and no model of the collection has that "
                    "name: pass a mesh file, a descriptor .npz or one of the collection's names"
                ) from None
            raise
        if path.suffix.lower() == ".npz":
            query = _descriptor_file(path)
        else:
            p = collection.parameters
            codes = compute_codes(
                load_mesh(path),
                radius=p["radius"],
                rings=p["rings"],
                samples=p["samples"],
                signal=p["signal"],
                hole_tolerance=p["hole_tolerance"],
            )
            query = codes.descriptor
    from .index import default_index_path, nearest

    explicit = args.index is not None
    order, dist, how = nearest(
        collection,
        query,
        args.k,
        args.metric,
        exclude=exclude,
        index_path=args.index if explicit else default_index_path(args.collection),
        required=explicit,
    )
    _say(f"retrieve: {how}", "note")
    rows = [
        {
            "rank": rank,
            "name": collection.descriptors[i].name,
            "distance": d,
            "file": collection.files[i],
        }
        for rank, (i, d) in enumerate(zip(order, dist, strict=True), start=1)
    ]
    if args.format == "json":
        import json

        payload = {
            "query": query.name or args.query,
            "metric": args.metric,
            "models": len(collection),
            "parameters": collection.parameters,
            "results": rows,
        }
        print(json.dumps(payload, indent=2))
    elif args.format == "csv":
        import csv

        writer = csv.DictWriter(sys.stdout, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({**r, "distance": repr(r["distance"])} for r in rows)
    else:
        width = max([4, *(len(r["name"]) for r in rows)])
        print(
            f"query: {query.name or args.query}  ({args.metric} distance, {len(collection)} "
            f"models, radius {collection.parameters.get('radius')})"
        )
        print(f"{'rank':>4}  {'name':<{width}}  {'distance':>10}  file")
        for r in rows:
            print(f"{r['rank']:>4}  {r['name']:<{width}}  {r['distance']:>10.6f}  {r['file']}")
    return 0


# --- index ---------------------------------------------------------------------------------


def _index_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    build = actions.add_parser(
        "build",
        help="build the index of a descriptor collection",
        description="Build a faiss nearest-neighbour index of a descriptor collection, used by "
        "`edgelbp retrieve` when it sits beside the collection (needs the index extra: "
        "pip install 'edgelbp[index]').",
        epilog="example:\n  edgelbp index build archive.npz -o archive.index --metric "
        "bhattacharyya",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    build.add_argument("collection", help="descriptors .npz written by `edgelbp describe`")
    build.add_argument(
        "-o", "--output", default=None, help="the index file (default: COLLECTION.index)"
    )
    build.add_argument(
        "--metric",
        "-m",
        choices=_METRICS,
        default="bhattacharyya",
        help="the distance the index serves (EMD has none: retrieve uses brute force)",
    )
    from .index import AUTO_HNSW_EF, EXACT_UP_TO, TARGET_RECALL

    mode = build.add_mutually_exclusive_group()
    for flag, what in (
        ("exact", f"exact search (default up to {EXACT_UP_TO:,} descriptors)"),
        ("hnsw", f"HNSW graph (default above), efSearch calibrated to recall@10 {TARGET_RECALL}"),
        ("pq", f"4-bit PQ scan re-ranked in float64 (default above when HNSW needs efSearch > "
               f"{AUTO_HNSW_EF} and the scan is cheaper)"),
    ):  # fmt: skip
        mode.add_argument(f"--{flag}", action="store_const", const=flag, dest="mode", help=what)
    build.set_defaults(mode="auto")
    _add_force(build)


def _index_run(args: argparse.Namespace) -> int:
    from .archive import load_descriptor_collection
    from .index import DescriptorIndex, default_index_path, require_faiss
    from .io import check_output_path

    require_faiss()  # before reading a large archive
    out = Path(args.output) if args.output else default_index_path(args.collection)
    check_output_path(out, inputs=[args.collection], force=args.force)
    collection = load_descriptor_collection(args.collection)
    started = time.perf_counter()
    index = DescriptorIndex.build(collection, args.metric, mode=args.mode, progress=_progress)
    index.save(out, force=args.force)
    settings = index.hnsw or index.pq
    tuned = "" if "recall" not in settings else (
        f"; {'efSearch' if index.hnsw else 'k_factor'} "
        f"{settings['ef_search' if index.hnsw else 'k_factor']}: recall@10 {settings['recall']} "
        "on held-out archive members"
    )  # fmt: skip
    print(
        f"wrote {out}: {index.mode} {index.metric} index of {len(index):,} descriptors in "
        f"{time.perf_counter() - started:.1f} s{tuned}"
    )
    return 0


# --- demo ----------------------------------------------------------------------------------

#: Meshes that ship with PyMeshLab: file, signal, what the demo shows on it.
_DEMO_SAMPLES = (
    ("bunny10k_textured.obj", "lightness", "textured: colour from the texture image"),
    ("colored_airplane.ply", "lightness", "vertex colours"),
    ("bone.ply", "shape_index", "all white: relief pattern (shape index)"),
    ("cow.obj", "shape_index", "no colour: relief pattern (shape index)"),
)
_DEMO_PERIOD = 0.5  # wavelength of the generated patterns (model units)
# The generated patterns' period is known: R_max is 0.4 of it, the experiments' held-out
# choice. PyMeshLab's meshes get the default radius (edgelbp.radius.DEFAULT_RADIUS).
_DEMO_RADIUS = 0.4 * _DEMO_PERIOD


def _demo_patterns() -> list[Any]:
    """Two patterns (stripes, a 3-D checker) on two shapes (sphere, torus), black and white."""
    import numpy as np

    from .io import MeshData
    from .synthetic import icosphere, torus

    def stripes(v: np.ndarray) -> np.ndarray:
        return np.sin(2 * np.pi * v[:, 0] / _DEMO_PERIOD) > 0

    def checker(v: np.ndarray) -> np.ndarray:
        waves = np.sin(2 * np.pi * v / _DEMO_PERIOD)
        return waves.prod(axis=1) > 0

    shapes = {"sphere": icosphere(4, 1.0), "torus": torus(1.0, 0.45, 100, 44)}
    meshes = []
    for shape, (v, f) in shapes.items():
        for pattern, function in (("stripes", stripes), ("checker", checker)):
            grey = 0.1 + 0.8 * function(v)
            colors = np.column_stack([grey, grey, grey, np.ones(len(v))])
            meshes.append(MeshData(v, f, colors=colors, name=f"{shape}_{pattern}"))
    return meshes


def run_demo(
    folder: str | os.PathLike[str],
    *,
    force: bool = False,
    progress: Callable[..., Any] = _progress,
    warn: Callable[[str], None] = _say,
) -> list[Path]:
    """Describe PyMeshLab's sample meshes and generated patterns; write PLYs and a report.

    Every mesh gets ``<name>_codes.ply``, coloured by the code of its largest ring (grey where
    not admissible), with the codes in the quality and per-ring properties. ``report.md``
    lists the meshes, their parameters and admissible vertices, and the distances between the
    generated patterns: the same pattern on two shapes is nearer than two patterns on one shape.

    Returns
    -------
    list of pathlib.Path
        The files written, the report last.
    """
    import numpy as np
    import pymeshlab

    from .distances import distance_matrix
    from .io import check_output_path, compute_codes, load_mesh, package_version, save_codes_ply
    from .radius import DEFAULT_RADIUS

    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{out} is a file: give a folder for the demo")
    if not out.parent.is_dir():
        raise ParameterError(f"the folder {out.parent} does not exist: create it first")
    samples_dir = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
    jobs: list[tuple[str, str, Callable[[], Any], str, Any]] = []
    for file, signal, what in _DEMO_SAMPLES:
        path = samples_dir / file
        if path.is_file():
            jobs.append((path.stem, what, lambda path=path: load_mesh(path), signal, None))
        else:
            warn(f"PyMeshLab's sample mesh {file} is missing; the demo goes on without it")
    for mesh in _demo_patterns():
        jobs.append(
            (mesh.name, "generated pattern", lambda mesh=mesh: mesh, "lightness", _DEMO_RADIUS)
        )
    targets = [out / f"{name}_codes.ply" for name, *_ in jobs] + [out / "report.md"]
    out.mkdir(exist_ok=True)
    for target in targets:
        check_output_path(target, force=force)

    rows, generated, written = [], [], []
    for name, what, make, signal, radius in progress(jobs, desc="demo", unit="mesh"):
        started = time.perf_counter()
        mesh = make()
        codes = compute_codes(
            mesh, radius=DEFAULT_RADIUS if radius is None else radius, signal=signal
        )
        for warning in codes.warnings:
            warn(warning)
        ply = save_codes_ply(
            out / f"{name}_codes.ply",
            mesh,
            codes.result,
            color_by="codes",
            comments=[_provenance(codes, mesh)],
            force=force,
        )
        written.append(ply)
        d = codes.descriptor
        rows.append(
            f"| {name} | {what} | {d.n_vertices:,} | {d.n_admissible:,} "
            f"({100 * d.n_admissible / d.n_vertices:.0f}%) | {signal} | {codes.radius:.4g} "
            f"({codes.radius_given}) | "
            f"{ply.name} | {time.perf_counter() - started:.1f} s |"
        )
        if what == "generated pattern":
            generated.append(d)

    lines = [
        "# edgeLBP demo",
        "",
        f"edgelbp {package_version()}; 5 rings of 15 samples; PLYs coloured by the code of the "
        "largest ring (dark violet 0 .. yellow 15, grey: not admissible). MeshLab shows the "
        "quality (the same code; Colorize by quality); the properties edgelbp_ring1..5 (every "
        "ring), edgelbp_admissible and edgelbp_reason are read by plyfile, by Open3D's "
        "`open3d.t.io.read_point_cloud`, and by `edgelbp.io.load_codes(path, ms)`, which also "
        "puts them back on a PyMeshLab MeshSet (PyMeshLab's reader alone keeps only the "
        "quality).",
        "",
        "| mesh | input | vertices | admissible | signal | radius | output | time |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    if len(generated) > 1:
        distances = distance_matrix(generated)
        names = [d.name for d in generated]
        lines += [
            "",
            "## Distances between the generated patterns (Bhattacharyya)",
            "",
            "| | " + " | ".join(names) + " |",
            "|---" * (len(names) + 1) + "|",
        ]
        for name, row in zip(names, distances, strict=True):
            lines.append(f"| {name} | " + " | ".join(f"{x:.3f}" for x in row) + " |")
        lines += ["", "Nearest neighbour of each pattern:", ""]
        for i, name in enumerate(names):
            others = [j for j in np.argsort(distances[i], kind="stable") if j != i]
            lines.append(f"- {name} -> {names[others[0]]} ({distances[i, others[0]]:.3f})")
    from ._files import atomic_write_text

    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    return [*written, report]


def _demo_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o", "--output", default="edgelbp-demo", help="output folder (default ./edgelbp-demo)"
    )
    _add_force(parser)


def _demo_run(args: argparse.Namespace) -> int:
    written = run_demo(args.output, force=args.force)
    print(f"wrote the demo to {written[-1].parent}{os.sep}:")
    for path in written:
        print(f"  {path}")
    print(f"start with {written[-1]}")
    return 0


# --- the command table ---------------------------------------------------------------------

COMMANDS: dict[str, Command] = {
    c.name: c
    for c in (
        Command(
            "codes",
            "per-vertex codes of one mesh, written as a PLY (quality + one property per ring)",
            "edgelbp codes fragment.ply -o fragment_lbp.ply --radius 2% --rings 5 --samples 15",
            _codes_arguments,
            _codes_run,
        ),
        Command(
            "describe",
            "descriptors of a collection of meshes (.npz + .json + .csv)",
            "edgelbp describe meshes/*.ply -o descriptors.npz --radius 2% --jobs 2\n"
            "  edgelbp describe meshes/*.ply -o archive.npz --radius 2% --dask\n"
            "  edgelbp describe new/*.ply --append archive.npz --radius 2%",
            _describe_arguments,
            _describe_run,
        ),
        Command(
            "distance",
            "distance between two meshes or descriptor files",
            "edgelbp distance a.ply b.ply --radius 2%",
            _distance_arguments,
            _distance_run,
        ),
        Command(
            "retrieve",
            "the models of a collection nearest to a query, as a ranked table",
            "edgelbp retrieve descriptors.npz --query cow -k 10",
            _retrieve_arguments,
            _retrieve_run,
        ),
        Command(
            "index",
            "a nearest-neighbour index of a collection, which retrieve then uses",
            "edgelbp index build archive.npz -o archive.index",
            _index_arguments,
            _index_run,
        ),
        Command(
            "locate",
            "where on a mesh a pattern is: per-vertex distance of its window to a query, a region",
            "edgelbp locate vase.ply --query sherd.ply -o located.ply --radius 2% --window 5%",
            _locate_arguments,
            _locate_run,
        ),
        Command(
            "demo",
            "run on PyMeshLab's sample meshes and generated patterns; write PLYs and a report",
            "edgelbp demo -o edgelbp-demo",
            _demo_arguments,
            _demo_run,
        ),
    )
}


def _external_command(name: str) -> Command:
    module_name, _ = EXTERNAL_COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        module = None
    factory = getattr(module, "cli_command", None)
    if factory is None:
        raise ParameterError(
            f"the '{name}' command is not available in this installation ({module_name} does "
            "not provide it yet)"
        )
    return factory()


def _add_subparser(sub: Any, command: Command) -> None:
    parser = sub.add_parser(
        command.name,
        help=command.help,
        description=command.help[:1].upper() + command.help[1:] + ".",
        epilog=f"example:\n  {command.example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    command.add_arguments(parser)
    parser.set_defaults(run=command.run)


def _first_positional(argv: Sequence[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser; an external subcommand's module is imported only if ``argv`` uses it.

    Raises
    ------
    ParameterError
        When ``argv`` names an external subcommand that is not available.
    """
    from .io import package_version

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="edgeLBP descriptors of colour and relief patterns on triangle meshes.",
        epilog="example:\n  edgelbp demo\n  edgelbp codes mesh.ply -o codes.ply --radius 2%",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS.values():
        _add_subparser(sub, command)
    wanted = _first_positional(list(argv or []))
    for name, (_, help_line) in EXTERNAL_COMMANDS.items():
        if name == wanted:
            _add_subparser(sub, _external_command(name))
        else:
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """Print Python warnings as one ``edgelbp: warning:`` line each."""
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        _say(str(message))

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        _quiet_numba()
        warnings.showwarning = show
        try:
            yield
        finally:
            warnings.showwarning = previous


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``edgelbp`` command; returns the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on bad input (one ``edgelbp: error:`` line; also a place that cannot
        be written in), 1 on an unexpected error, 130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    with _one_line_warnings():
        try:
            parser = build_parser(argv)
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # argparse has printed its usage and message
                return int(exc.code or 0) if not isinstance(exc.code, str) else 2
            code = args.run(args)
        except EdgeLBPError as exc:
            _say(str(exc), "error")
            return 2
        except OSError as exc:
            target = f"{exc.filename}: " if exc.filename else ""
            if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):  # the place, not a bug
                _say(f"{target}{exc.strerror}: choose another place or make it writable", "error")
                return 2
            _say(f"{target}{exc.strerror or exc}", "error")
            return 1
        except KeyboardInterrupt:
            _say("interrupted", "error")
            return 130
        except MemoryError as exc:  # a resource, not a bug: say what makes the work smaller
            _say(
                f"out of memory ({exc or 'no detail'}): use fewer --rings or --samples, or a "
                "simplified mesh (MeshLab's meshing_decimation_quadric_edge_collapse)",
                "error",
            )
            return 1
        except Exception as exc:  # noqa: BLE001  # the promise is: no traceback, one line
            _say(
                f"unexpected {type(exc).__name__}: {exc} (this is a bug: please report it)", "error"
            )
            return 1
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

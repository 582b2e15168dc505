"""Mesh input, per-vertex code output (PLY) and simplification.

- :func:`load_mesh` reads every format PyMeshLab reads into plain arrays (:class:`MeshData`):
  polygons are triangulated, a texture becomes per-vertex colour, and the damage MeshLab
  repairs silently (vertices with NaN coordinates are dropped on load) is reported instead.
- :func:`save_codes_ply` writes the codes of every vertex: ``quality`` (which MeshLab shows and
  colours), one integer property per ring and the admissibility flag and reason. PyMeshLab's
  writer drops custom attributes, so the file is written with ``plyfile``.
- :func:`load_codes` reads those properties back as arrays, and puts them back on a
  ``pymeshlab.MeshSet`` as custom attributes (PyMeshLab's reader keeps only the quality).
  Which tool sees what: MeshLab shows the quality; plyfile and Open3D's
  ``open3d.t.io.read_point_cloud`` read every property; ``open3d.t.io.read_triangle_mesh``
  keeps only positions and colours.
- :func:`simplify_mesh` is the paper's resampling (MeshLab's quadric edge collapse).

Descriptor collections (archives of many meshes' descriptors) live in :mod:`edgelbp.archive`.

Every file is written atomically (:mod:`edgelbp._files`); no function overwrites an input, and
an existing output only with ``force=True``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._files import atomic_writer, check_writable_folder
from ._mesh_files import (
    COMPRESSED,
    decimal_comma_line,
    float32_note,
    obj_bad_face,
    obj_lines,
    off_counts,
    off_undeclared_faces,
    ply_header,
    ply_undeclared_records,
    read_ply_colours,
    readable_copy,
)
from .admissibility import cut_text, cut_vertices, no_admissible_error, reasons_text
from .descriptor import Descriptor
from .errors import EdgeLBPError, MeshError, ParameterError
from .mesh import validate_mesh

__all__ = [
    "MeshData",
    "load_mesh",
    "MeshCodes",
    "compute_codes",
    "save_codes_ply",
    "save_located_ply",
    "colored_ply_bytes",
    "code_colors",
    "check_output_path",
    "check_signal_source",
    "file_sha256",
    "package_version",
    "keep_working_directory",
    "CodesFile",
    "CodesWarning",
    "load_codes",
    "simplify_mesh",
]

#: Code written for the vertices that are not admissible (quality and ring properties).
NOT_ADMISSIBLE = -1


def package_version() -> str:
    """The installed edgelbp version (or the package's ``__version__`` in a source checkout)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("edgelbp")
    except PackageNotFoundError:
        import edgelbp

        return str(getattr(edgelbp, "__version__", "unknown"))


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --- input ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh as plain arrays, as :func:`load_mesh` returns it.

    Attributes
    ----------
    vertices : ndarray of float64, shape (n, 3)
    faces : ndarray of int64, shape (m, 3)
        Triangles (polygons of the file are fan-triangulated by PyMeshLab).
    colors : ndarray of float64, shape (n, 4), or None
        RGBA in [0, 1]; from the file's vertex colours, else its texture, else its face
        colours. None when the file has no colour (or its texture image is missing).
    quality : ndarray of float64, shape (n,), or None
        The file's per-vertex quality (MeshLab's scalar), if any.
    name : str
        A label, by default the file's stem.
    path : pathlib.Path or None
        The file it was read from.
    color_source : str
        'vertex', 'texture', 'face' or 'none'.
    notes : tuple of str
        What the reader noticed and worked around (e.g. a texture image that is missing).
    colour_notes : tuple of str
        Those of ``notes`` about the colours only (a missing texture image, colours that cannot
        be used): worth saying only for a signal that reads colours (:meth:`notes_for`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None
    quality: np.ndarray | None = None
    name: str = ""
    path: Path | None = None
    color_source: str = "none"
    notes: tuple[str, ...] = field(default=())
    colour_notes: tuple[str, ...] = field(default=())

    def notes_for(self, signal: Any) -> tuple[str, ...]:
        """The notes worth saying when computing ``signal``: those about the colours only when
        it reads them (a relief user need not hear that a texture image is missing)."""
        from .signals import reads_colours

        if reads_colours(signal):
            return self.notes
        return tuple(note for note in self.notes if note not in self.colour_notes)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


_DETAILS = re.compile(r"Error details:\s*(.+)", re.S)


def _pymeshlab_message(exc: Exception) -> str:
    text = str(exc)
    match = _DETAILS.search(text)
    detail = match.group(1) if match else text
    return " ".join(detail.split()).rstrip(".")


def _texture_missing(mesh: Any, folder: Path) -> list[str]:
    """Texture names of ``mesh`` whose image file is not in the mesh's folder.

    MeshLab resolves a texture name against the mesh file's folder, never against the working
    directory, so an image that happens to lie in the working directory does not count.
    """
    return [name for name in mesh.textures() if not (folder / name).is_file()]


@contextlib.contextmanager
def keep_working_directory() -> Iterator[None]:
    """Restore the process's working directory after a PyMeshLab call.

    PyMeshLab changes the working directory to a mesh's folder while it loads or saves it, and
    leaves it changed when the call fails (a truncated file), which would make every later
    relative path of the run point into that folder. Every PyMeshLab call that takes a path goes
    through this, with an absolute path.
    """
    cwd = os.getcwd()
    try:
        yield
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)


def load_mesh(path: str | os.PathLike[str], *, name: str | None = None) -> MeshData:
    """Read a triangle mesh with PyMeshLab.

    Parameters
    ----------
    path : str or path-like
        Any format PyMeshLab reads (PLY, OBJ with its MTL and texture, OFF, STL, ...), also
        gzipped (``scan.ply.gz``). Binary big-endian PLYs, which PyMeshLab misreads, and PLY
        colours PyMeshLab drops (16-bit or float) are read with plyfile.
    name : str, optional
        Label of the mesh; default: the file's stem (without ``.gz``).

    Returns
    -------
    MeshData
        Triangles, and per-vertex colours from the vertex colours, the texture or the face
        colours (in that order of preference).

    Raises
    ------
    MeshError
        Missing file, unsupported extension, unreadable or truncated file, an empty mesh, a
        point cloud (no faces), vertices with NaN or infinite coordinates, bad face indices.
    """
    p = Path(path)
    if not p.exists():
        raise MeshError(f"mesh file {p} does not exist: check the path")
    if not p.is_file():
        raise MeshError(f"{p} is not a file: pass a mesh file (PLY, OBJ, OFF, STL, ...)")
    if not p.suffix:
        raise MeshError(
            f"{p} has no extension, and the reader is chosen by extension: rename it, e.g. "
            f"to {p.name}.ply"
        )
    if p.stat().st_size == 0:
        raise MeshError(f"{p} is an empty file (0 bytes): export the mesh again")
    stem = Path(p.stem).stem if p.suffix.lower() in COMPRESSED else p.stem
    label = stem if name is None else name
    with readable_copy(p) as source:
        return _load_source(p, source, label)


def _refuse_decimal_commas(p: Path, data: bytes) -> None:
    """MeshError when a text mesh writes its numbers with decimal commas (``data``: its bytes)."""
    line = decimal_comma_line(data)
    if line is not None:
        raise MeshError(
            f"{p}: line {line} writes its coordinates with decimal commas (an exporter set to "
            "a locale that does), which MeshLab reads as other numbers: export it again with "
            "decimal points"
        )


def _undeclared_note(p: Path, element: str, more: int, declared: int) -> str:
    # MeshLab reads the header's counts and drops what follows: holes, codes changed near them.
    return (
        f"{p.name} holds {more:,} more {element} record{'s' if more > 1 else ''} than the "
        f"{declared:,} its header declares, and MeshLab reads only those, so the mesh misses "
        f"them: if they belong to it, correct the count in the header ({declared + more:,} "
        f"{element}s) or export the mesh again"
    )


def _load_source(p: Path, source: Path, label: str) -> MeshData:
    """:func:`load_mesh` of ``source`` (``p`` itself or a readable copy of it)."""
    import pymeshlab  # imported here: loading it takes a while and only I/O needs it

    ext = source.suffix
    notes: list[str] = []
    ms = pymeshlab.MeshSet()
    try:
        try:
            with keep_working_directory():
                ms.load_new_mesh(str(source.resolve()))
        except pymeshlab.PyMeshLabException as exc:
            message = _pymeshlab_message(exc)
            if message.startswith("Unknown format for load"):
                raise MeshError(
                    f"unsupported mesh format '{ext}' ({p}): use a format PyMeshLab "
                    "reads, such as PLY, OBJ, OFF or STL"
                ) from None
            header = ply_header(source) if ext.lower() == ".ply" else None
            if header is not None and header.format == "ascii":
                _refuse_decimal_commas(p, source.read_bytes())
            raise MeshError(
                f"cannot read {p} ({message}): the file is damaged, truncated or not a valid "
                f"{ext.lstrip('.').upper()} file; export it again"
            ) from None
        mesh = ms.current_mesh()
        n = mesh.vertex_number()
        if n == 0:
            raise MeshError(f"{p} holds an empty mesh (no vertices): pass a mesh with a surface")
        header = ply_header(source) if ext.lower() == ".ply" else None
        obj = source.read_bytes() if ext.lower() == ".obj" else None
        obj_vertices, obj_faces = obj_lines(obj) if obj is not None else (None, None)
        off_header = None
        if obj is not None:
            _refuse_decimal_commas(p, obj)
        elif ext.lower() == ".off":
            off = source.read_bytes()
            off_header = off_counts(off)
            if not off[:64].split(b"\n", 1)[0].upper().rstrip().endswith(b"BINARY"):
                _refuse_decimal_commas(p, off)
                if off_header is not None:
                    undeclared = off_undeclared_faces(off, off_header)
                    if undeclared is not None:
                        notes.append(_undeclared_note(p, "face", *undeclared))
        if header is not None:
            declared = header.vertex_count
        elif obj is not None:
            declared = obj_vertices
        else:
            declared = off_header[0] if off_header is not None else None
        if declared is not None and n < declared:
            raise MeshError(
                f"{p}: {declared - n} of its {declared} vertices have NaN or infinite "
                "coordinates (MeshLab drops them and their faces): repair or remove them"
            )
        if header is not None:
            # The original, not a little-endian copy: plyfile copies only the declared records.
            original = p if p.suffix.lower() == ".ply" else source
            own = header if original == source else ply_header(original)
            undeclared = ply_undeclared_records(original, own or header)
            if undeclared is not None:
                notes.append(_undeclared_note(p, *undeclared))
        # Exporters end a text mesh with a line break; a copy or export interrupted does not.
        if obj and not obj[-64:].rstrip(b" \t").endswith((b"\n", b"\r")):
            notes.append(
                f"{p.name} does not end with a line break, so it may have been cut short (an "
                f"interrupted copy or export; {mesh.face_number():,} faces were read): if faces "
                "are missing, export it again"
            )
        if mesh.face_number() == 0:
            raise MeshError(
                f"{p} is a point cloud ({n} vertices, no faces): edgeLBP needs a triangle "
                "mesh; reconstruct a surface first (e.g. MeshLab's screened Poisson filter)"
                + "".join(f" ({note})" for note in notes)
            )
        raw_f = mesh.face_matrix()
        if obj is not None and (raw_f.max() >= n or mesh.face_number() < obj_faces):
            bad = obj_bad_face(obj)
            if bad is not None:
                raise MeshError(
                    f"{p}: {bad} (MeshLab would drop or misread that face): the face list is "
                    "damaged; export the mesh again"
                )
        source_name = "none"
        ply_colours = None
        colour_notes: list[str] = []
        if mesh.has_vertex_color():
            source_name = "vertex"
        elif header is not None and {"red", "green", "blue"} <= header.vertex_properties.keys():
            ply_colours, why = read_ply_colours(source, header.vertex_properties, n)
            if ply_colours is None:
                notes.append(f"the vertex colours of {p.name} are not used: {why}")
                colour_notes.append(notes[-1])
            else:
                source_name = "vertex"
        elif mesh.texture_number() > 0 and (
            mesh.has_wedge_tex_coord() or mesh.has_vertex_tex_coord()
        ):
            # A failed PyMeshLab filter can leave the MeshSet in a state that crashes later,
            # so the texture images are checked before the filter runs.
            missing = _texture_missing(mesh, source.resolve().parent)
            if missing:
                notes.append(
                    f"the texture image of {p.name} was not found beside it (MeshLab "
                    f"substituted {', '.join(missing)}), so the mesh has no colour: put the "
                    "image next to the mesh file"
                )
                colour_notes.append(notes[-1])
            else:
                if not mesh.has_wedge_tex_coord():
                    ms.compute_texcoord_transfer_vertex_to_wedge()
                with keep_working_directory():
                    ms.compute_color_from_texture_per_vertex()
                source_name = "texture"
        elif mesh.has_face_color():
            ms.compute_color_transfer_face_to_vertex()
            source_name = "face"
        mesh = ms.current_mesh()
        if ply_colours is not None:
            colors = ply_colours
        elif source_name != "none":
            colors = np.array(mesh.vertex_color_matrix(), dtype=np.float64)
        else:
            colors = None
        quality = (
            np.array(mesh.vertex_scalar_array(), dtype=np.float64)
            if mesh.has_vertex_scalar()
            else None
        )
        raw_v = mesh.vertex_matrix()
        raw_f = mesh.face_matrix()
    finally:
        del ms  # released here, before any other MeshSet exists
    try:
        vertices, faces = validate_mesh(raw_v, raw_f)
    except MeshError as exc:
        raise MeshError(f"{p}: {exc}") from None
    if header is not None and header.vertex_properties.get("x") in ("float", "float32"):
        notes.extend(float32_note(p, vertices, faces))
    if quality is not None and not np.isfinite(quality).all():
        notes.append(f"the vertex quality of {p.name} has NaN or infinite values; it is ignored")
        quality = None
    return MeshData(
        vertices=vertices,
        faces=faces,
        colors=colors,
        quality=quality,
        name=label,
        path=p,
        color_source=source_name,
        notes=tuple(notes),
        colour_notes=tuple(colour_notes),
    )


# --- codes of one mesh ---------------------------------------------------------------------


def check_signal_source(label: str, signal: Any, mesh: MeshData) -> None:
    """A named signal the mesh cannot give, with the alternatives this mesh does have."""
    from .errors import SignalError
    from .signals import reads_colours

    if not isinstance(signal, str):
        return
    if reads_colours(signal) and mesh.colors is None:
        need = "per-vertex colours"
    elif signal == "quality" and mesh.quality is None:
        need = "a per-vertex quality"
    else:
        return
    others = ["signal='quality'"] if mesh.quality is not None and signal != "quality" else []
    if mesh.colors is not None:
        others.append("signal='lightness'")
    others.append("signal='shape_index' (relief)")
    notes = "".join(f" ({note})" for note in mesh.notes_for(signal))
    raise SignalError(
        f"{label}: signal {signal!r} needs {need}, which the mesh does not have{notes}: use "
        + " or ".join(others)
    )


class CodesWarning(UserWarning):
    """The codes were computed but describe little: a constant signal, few admissible vertices."""


#: Share of the vertices with one signal value above which the signal counts as constant.
CONSTANT_SHARE = 0.99
#: Share of admissible vertices below which the codes describe too little of the mesh.
MIN_ADMISSIBLE_SHARE = 0.5


def _warn_if_uninformative(
    label: str, signal: Any, h: np.ndarray, n_adm: int, n: int, radius: str, cut: bool = False
) -> None:
    """``warnings.warn`` (a :class:`CodesWarning`) when the codes carry little information.

    A constant signal makes every code 0 (the comparison is strict); a signal with one value on
    nearly every vertex makes nearly every code 0. Few admissible vertices mean the radius is
    large for the mesh (or the mesh is mostly boundary, ``cut``: cut by unmerged duplicate
    vertices, which a smaller radius does not help). The command line prints these as
    ``edgelbp: warning:`` lines.
    """
    import warnings

    what = f"signal {signal!r}" if isinstance(signal, str) else "the signal"
    _, counts = np.unique(h, return_counts=True)
    share = counts.max() / len(h)
    if share >= CONSTANT_SHARE:
        amount = "every vertex" if share == 1 else f"{100 * share:.1f}% of the vertices"
        warnings.warn(
            f"{label}: {what} has one value on {amount}, so (nearly) every code is 0 and the "
            "descriptor says nothing: use a signal that varies on this mesh"
            + (" (e.g. 'shape_index' for relief)" if signal != "shape_index" else ""),
            CodesWarning,
            stacklevel=3,
        )
    if n_adm < MIN_ADMISSIBLE_SHARE * n:
        warnings.warn(
            f"{label}: only {n_adm:,} of its {n:,} vertices ({100 * n_adm / n:.0f}%) are "
            f"admissible at radius {radius}: the codes describe little of the mesh; "
            + ("merge its duplicate vertices" if cut else "use a smaller radius"),
            CodesWarning,
            stacklevel=3,
        )


@dataclass(frozen=True, eq=False)
class MeshCodes:
    """Per-vertex codes and the descriptor of one mesh, as :func:`compute_codes` returns them.

    Attributes
    ----------
    result : edgelbp.rings.EdgeLBPResult
        Per-vertex values, admissibility and reasons; with several channels or radii, one
        column per row of the descriptor (:func:`edgelbp.descriptor.stack_results`).
    descriptor : Descriptor
    radius : float
        The absolute radius used (model units); with several radii, the largest.
    radius_given : str
        The radius as the user gave it ('2%' or '0.05'; '2%,4%' for several).
    warnings : tuple of str
        One line per topological problem that made vertices not admissible.
    """

    result: Any
    descriptor: Descriptor
    radius: float
    radius_given: str
    warnings: tuple[str, ...] = ()


def _component_count(n: int, faces: np.ndarray) -> int:
    """Number of connected components of the faces (vertices no face uses are ignored)."""
    edges = faces[:, [0, 1, 1, 2]].reshape(-1, 2)
    labels = np.arange(n)
    while True:
        low = np.minimum(labels[edges[:, 0]], labels[edges[:, 1]])
        new = labels.copy()
        np.minimum.at(new, edges[:, 0], low)
        np.minimum.at(new, edges[:, 1], low)
        new = new[new]  # pointer jumping: a label follows its own label's label
        if np.array_equal(new, labels):
            break
        labels = new
    return int(np.unique(labels[np.unique(faces)]).size)


def compute_codes(
    mesh: MeshData,
    *,
    radius: Any,
    rings: int = 5,
    samples: int = 15,
    signal: str = "lightness",
    hole_tolerance: float = 0.5,
    codes: str = "sum",
    pool: str = "auto",
    progress: Callable[..., Any] | None = None,
) -> MeshCodes:
    """Per-vertex edgeLBP codes and the descriptor of a loaded mesh, in one pass.

    Parameters
    ----------
    mesh : MeshData
    radius : str, float, Radius, PureValue or PercentageValue, or a list of them
        Radius of the largest ring: a length, or a percentage of the bounding-box diagonal
        ('2%'), see :func:`edgelbp.radius.parse_radius`. Several radii (a list, or a string
        such as '2%,4%') give a multi-scale descriptor.
    rings, samples, signal, hole_tolerance, codes
        As in :func:`edgelbp.descriptor.describe` (``signal='lab'``: three channels).
    pool : {'auto', 'all', 'quiet'}
        As in :func:`edgelbp.descriptor.describe`: which vertices the descriptor counts (the
        per-vertex codes are every vertex's); 'auto' is 'quiet' for relief, else 'all'.
    progress : callable, optional
        A tqdm-like bar, called as ``progress(total=N, desc=..., unit=...)``: the rings of
        each vertex (channels x radii times), as they are computed.

    Returns
    -------
    MeshCodes

    Raises
    ------
    ParameterError, SignalError, MeshError
        Bad parameters; a colour signal on a mesh without colour; a malformed mesh. Messages
        start with the mesh's name.
    NoAdmissibleVertexError
        No vertex is admissible (the message gives the reasons and a smaller radius to try).
    """
    from .descriptor import (
        as_radii,
        check_codes,
        check_pool,
        pooled,
        ring_codes,
        stack_results,
        stacked_matrix,
    )
    from .mesh import topology
    from .radius import parse_radii, radius_text
    from .signals import CHANNEL_SIGNALS, compute_channels

    label = mesh.name or (mesh.path.name if mesh.path else "the mesh")
    specs = parse_radii(radius)
    spec = radius_text(specs)
    channels = CHANNEL_SIGNALS.get(signal, ()) if isinstance(signal, str) else ()
    check_signal_source(label, signal, mesh)
    try:
        validate_mesh(mesh.vertices, mesh.faces)  # a MeshData built by hand, e.g. a filter's
        radii = as_radii([s.resolve(mesh.vertices) for s in specs])
        absolute = radii[-1]
        channels_h = compute_channels(
            signal,
            mesh.vertices,
            mesh.faces,
            colors=mesh.colors,
            quality=mesh.quality,
            radius=float(absolute),
        )
        codes = check_codes(codes)
        if not isinstance(pool, str):
            raise ParameterError(f"pool must be 'auto', 'all' or 'quiet', got {pool!r}")
        pool = check_pool(pool, signal, len(mesh.vertices), channels_h.shape[1])
        topo = topology(mesh.vertices, mesh.faces)
        total = topo.n_vertices * channels_h.shape[1] * len(radii)
        bar = (
            contextlib.nullcontext()
            if progress is None
            else progress(total=total, desc="rings", unit="vertex", leave=False)
        )
        with bar:
            args = (topo, channels_h, radii, rings, samples, hole_tolerance)
            results = ring_codes(*args, update=getattr(bar, "update", None))
        result = stack_results(results)
        n_adm = min(r.n_admissible for r in results)
    except EdgeLBPError as exc:
        notes = "".join(f" ({note})" for note in mesh.notes_for(signal))
        raise type(exc)(f"{label}: {exc}{notes}") from None
    counts = result.reason_counts()
    n = mesh.n_vertices
    if n_adm == 0:
        raise no_admissible_error(label, topo, counts, absolute, spec)
    # The most varied channel: an isoluminant pattern has a flat L* but is not uninformative.
    h = channels_h[:, int(np.argmax(np.ptp(channels_h, axis=0)))]
    cut, _ = cut_vertices(topo) if counts.get("boundary", 0) else (0, 0)
    _warn_if_uninformative(label, signal, h, n_adm, n, spec, cut=cut > 0)
    warnings = [f"{label}: {cut_text(cut)}"] if cut else []
    nonmanifold = int(topo.nonmanifold_edges.sum())
    components = _component_count(n, topo.faces)
    if nonmanifold or components > 1:
        parts = []
        if components > 1:
            parts.append(f"{components} connected components")
        if nonmanifold:
            plural = "s" if nonmanifold > 1 else ""
            parts.append(f"{nonmanifold:,} non-manifold edge{plural}")
        if n_adm < n:
            consequence = (
                f"{n - n_adm:,} of its {n:,} vertices are not admissible ({reasons_text(counts)})"
                f"; their codes are {NOT_ADMISSIBLE}"
            )
        else:
            consequence = f"all {n:,} vertices are admissible and described together"
        warnings.append(f"{label} has {' and '.join(parts)}: {consequence}")
    try:
        results, pool = pooled(results, pool, channels_h, mesh.vertices, mesh.faces)
    except EdgeLBPError as exc:
        raise type(exc)(f"{label}: {exc}") from None
    matrix, n_adm = stacked_matrix(results, samples, codes)
    descriptor = Descriptor(
        matrix=matrix,
        n_admissible=n_adm,
        n_vertices=n,
        radius=absolute,
        rings=rings,
        samples=samples,
        signal=signal,
        hole_tolerance=hole_tolerance,
        mapping=codes,
        name=mesh.name,
        channels=channels,
        radii=radii,
        pool=pool,
    )
    return MeshCodes(result, descriptor, absolute, spec, tuple(warnings))


# --- output paths --------------------------------------------------------------------------


def _file_id(path: Path) -> tuple[int, int] | None:
    """(device, inode) of an existing file, else None."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def check_output_path(
    path: str | os.PathLike[str],
    *,
    inputs: Sequence[str | os.PathLike[str] | None] = (),
    force: bool = False,
    suffix: str | None = None,
) -> Path:
    """Check that ``path`` can be written, before any work is done.

    Parameters
    ----------
    path : str or path-like
        The output file.
    inputs : sequence of path-like
        Files the output must never replace (even with ``force``).
    force : bool
        Allow replacing an existing output.
    suffix : str, optional
        Required extension, e.g. '.ply'.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ParameterError
        The output is an input, its folder does not exist or cannot be written in, it exists
        already (without ``force``), it is a folder, or it has the wrong extension.
    """
    out = Path(path)
    # One stat per input (an archive of 10K files is checked in milliseconds): the same inode,
    # or, for an output that does not exist yet, the same resolved path (a path that does not
    # exist keeps its last component through resolve(), so only equal names can match).
    out_id, out_resolved = _file_id(out), out.resolve()
    for item in inputs:
        if item is None:
            continue
        src = Path(item)
        if (out_id is not None and _file_id(src) == out_id) or (
            src.name == out.name and src.resolve() == out_resolved
        ):
            raise ParameterError(
                f"the output {out} is the input file: choose another output name (inputs are "
                "never overwritten)"
            )
    if suffix is not None and out.suffix.lower() != suffix:
        raise ParameterError(
            f"the output {out} must end in {suffix}: name it e.g. {out.with_suffix(suffix).name}"
        )
    if not out.parent.is_dir():
        raise ParameterError(
            f"the output folder {out.parent} does not exist: create it first (mkdir -p "
            f"{out.parent})"
        )
    if out.is_dir():
        raise ParameterError(f"the output {out} is a folder: give a file name inside it")
    if out.exists() and not force:
        raise ParameterError(
            f"the output {out} exists already: pass force=True to replace it, or "
            "choose another name"
        )
    why = check_writable_folder(out)
    if why is not None:
        raise ParameterError(
            f"cannot write in the output folder {out.parent} ({why}): choose another folder "
            "or make it writable"
        )
    return out


# --- per-vertex codes as PLY ---------------------------------------------------------------


def code_colors(values: np.ndarray, samples: int) -> np.ndarray:
    """RGBA colours (n, 4) in [0, 1] for edgeLBP values 0..samples; grey for -1.

    The colours of the pictures (:func:`edgelbp.viz.colors.code_colors`, which needs no Open3D),
    so a PLY opened in MeshLab and a rendered picture show the same code in the same colour.
    """
    from .viz.colors import code_colors as _rgb

    rgb = _rgb(np.asarray(values), samples)
    return np.column_stack([rgb, np.ones(len(rgb))])


def colored_ply_bytes(
    vertices: ArrayLike, faces: ArrayLike, colors: ArrayLike, comment: str | None = None
) -> bytes:
    """A binary little-endian PLY: float32 positions, uchar RGB vertex colours, triangles.

    ``colors`` is (n, 3+) uint8 sRGB (channels past the third are dropped). The compact form the
    pattern datasets and their simplified copies are written in; MeshLab reads it as is.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    n, m = len(v), len(f)
    note = f"comment {comment}\n" if comment else ""
    header = (
        f"ply\nformat binary_little_endian 1.0\n{note}"
        f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        f"element face {m}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    vert = np.zeros(n, dtype=[("p", "<f4", 3), ("c", "u1", 3)])
    vert["p"] = v
    vert["c"] = np.asarray(colors)[:, :3]
    face = np.zeros(m, dtype=[("k", "u1"), ("i", "<i4", 3)])
    face["k"] = 3
    face["i"] = f
    return header + vert.tobytes() + face.tobytes()


def save_codes_ply(
    path: str | os.PathLike[str],
    mesh: MeshData,
    result: Any,
    *,
    ring: int | None = None,
    color_by: str = "mesh",
    comments: Sequence[str] = (),
    force: bool = False,
    labels: Sequence[str] | None = None,
) -> Path:
    """Write a mesh with its per-vertex edgeLBP codes as a binary PLY.

    Vertex properties: ``x y z`` (double), ``red green blue alpha`` (uchar, when there are
    colours), ``quality`` (float: the value of ring ``ring``, -1 where not admissible),
    ``edgelbp_ring1`` .. ``edgelbp_ring<N>`` (int: the value of each ring, -1 where not
    admissible), ``edgelbp_admissible`` (uchar 0/1) and ``edgelbp_reason`` (uchar, a
    :class:`edgelbp.rings.Reason`). Faces: ``vertex_indices`` (list uchar int). MeshLab reads
    the quality (``save_vertex_quality`` round trip); Open3D's tensor API reads every property
    (``open3d.t.io.read_point_cloud``). Codes of several channels or radii (the columns of
    :attr:`edgelbp.io.MeshCodes.result`) get one property per channel and ring, named by
    ``labels`` (:attr:`edgelbp.Descriptor.row_labels`): ``edgelbp_L_ring1`` ..
    ``edgelbp_b_ring5``, ``edgelbp_r2_ring1`` for the second radius.

    Parameters
    ----------
    path : str or path-like
        Output ``.ply``; its folder must exist.
    mesh : MeshData
        The mesh the codes were computed on.
    result : edgelbp.rings.EdgeLBPResult
        Output of :func:`edgelbp.rings.edge_lbp` on ``mesh``.
    ring : int, optional
        Which column of the codes (1..N) goes into ``quality``; default the last (the largest
        ring; with several channels, of the last channel).
    color_by : {'mesh', 'codes', 'none'}
        Vertex colours: the mesh's own, the code of ``ring`` on a violet-to-yellow ramp
        (viridis-like; grey where not admissible), or none.
    comments : sequence of str
        Extra header comments (parameters, provenance).
    force : bool
        Replace an existing file.
    labels : sequence of str, optional
        A name per column of the codes (default ``ring1`` .. ``ring<N>``); the properties are
        ``edgelbp_<label>``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ParameterError
        Bad ``ring``, ``color_by`` or ``labels``, a result of another mesh, or an output path
        that cannot be used (see :func:`check_output_path`).
    """
    import plyfile

    out = check_output_path(path, inputs=[mesh.path], force=force, suffix=".ply")
    values = np.asarray(result.values)
    n = mesh.n_vertices
    if values.ndim != 2 or values.shape[0] != n:
        raise ParameterError(
            f"the codes are for {values.shape[0]} vertices but the mesh has {n}: pass the "
            "result computed on this mesh"
        )
    rings = values.shape[1]
    names = [f"ring{k}" for k in range(1, rings + 1)] if labels is None else list(labels)
    if (
        len(names) != rings
        or len(set(names)) != rings
        or not all(isinstance(x, str) and x.isidentifier() for x in names)
    ):
        raise ParameterError(
            f"labels must be {rings} distinct names, one per column of the codes, got {labels!r}:"
            " pass Descriptor.row_labels"
        )
    ring = rings if ring is None else ring
    if isinstance(ring, bool) or not isinstance(ring, (int, np.integer)) or not 1 <= ring <= rings:
        raise ParameterError(f"ring must be an integer in 1..{rings}, got {ring!r}")
    if color_by not in ("mesh", "codes", "none"):
        raise ParameterError(f"color_by must be 'mesh', 'codes' or 'none', got {color_by!r}")
    if color_by == "codes":
        colors = code_colors(values[:, ring - 1], int(result.samples))
    elif color_by == "mesh":
        colors = mesh.colors
    else:
        colors = None

    dtype: list[tuple[str, str]] = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    if colors is not None:
        dtype += [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
    dtype += [("quality", "f4")]
    dtype += [(f"edgelbp_{name}", "i4") for name in names]
    dtype += [("edgelbp_admissible", "u1"), ("edgelbp_reason", "u1")]
    vertex = np.empty(n, dtype=dtype)
    vertex["x"], vertex["y"], vertex["z"] = mesh.vertices.T
    if colors is not None:
        rgba = np.clip(np.rint(np.asarray(colors, dtype=np.float64) * 255.0), 0, 255)
        if rgba.shape[1] == 3:
            rgba = np.column_stack([rgba, np.full(n, 255.0)])
        for j, channel in enumerate(("red", "green", "blue", "alpha")):
            vertex[channel] = rgba[:, j].astype(np.uint8)
    vertex["quality"] = values[:, ring - 1].astype(np.float32)
    for k, name in enumerate(names):
        vertex[f"edgelbp_{name}"] = values[:, k]
    vertex["edgelbp_admissible"] = np.asarray(result.admissible, dtype=np.uint8)
    vertex["edgelbp_reason"] = np.asarray(result.reason, dtype=np.uint8)
    face = np.empty(mesh.n_faces, dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = mesh.faces
    header = [f"edgelbp {package_version()}", f"quality = edgelbp_{names[ring - 1]}"]
    header += [_ply_comment(c) for c in comments]
    data = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vertex, "vertex"),
            plyfile.PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}),
        ],
        text=False,
        byte_order="<",
        comments=header,
    )
    with atomic_writer(out, "wb") as fh:
        data.write(fh)
    return out


@dataclass(frozen=True, eq=False)
class CodesFile:
    """The per-vertex edgeLBP codes of a PLY, as :func:`load_codes` returns them.

    Attributes
    ----------
    values : ndarray of int64, shape (n, rings)
        ``values[v, k - 1]`` is the code of ring k, -1 where not admissible; with several
        channels or radii, one column per ``labels`` entry.
    admissible : ndarray of bool, shape (n,)
    reason : ndarray of uint8, shape (n,)
        A :class:`edgelbp.rings.Reason` per vertex.
    quality : ndarray of float64, shape (n,), or None
    parameters : dict
        ``rings``, ``samples`` and ``radius`` (absolute) where the file records them (the
        header comment of ``edgelbp codes``, or the ``edgelbp_rings`` / ``edgelbp_samples`` /
        ``edgelbp_radius`` properties of :func:`edgelbp.plugin.save`).
    comments : tuple of str
    path : pathlib.Path
    labels : tuple of str
        The name of each column (``ring1`` ..., or ``L_ring1`` ... for several channels), the
        PLY properties without their ``edgelbp_`` prefix.
    """

    values: np.ndarray
    admissible: np.ndarray
    reason: np.ndarray
    quality: np.ndarray | None
    parameters: dict[str, Any]
    comments: tuple[str, ...]
    path: Path
    labels: tuple[str, ...] = ()

    @property
    def rings(self) -> int:
        """Number of columns of :attr:`values` (the rings, for one channel and one radius)."""
        return int(self.values.shape[1])


def _ply_comment(text: Any) -> str:
    """``text`` as one PLY header line: whitespace runs become one space, and characters past
    ASCII (a file name such as ``tesson à décor.ply``) backslash escapes, since a PLY header
    is ASCII (plyfile refuses anything else)."""
    return " ".join(str(text).split()).encode("ascii", "backslashreplace").decode("ascii")


_COMMENT_PARAMETERS = re.compile(r"radius (\S+) .*?rings (\d+) samples (\d+)")
# Codes of several channels or radii: edgelbp_L_ring1, edgelbp_r2_ring1, edgelbp_L_r2_ring1.
_CODE_COLUMN = re.compile(r"edgelbp_((?:[A-Za-z]\w*_)?(?:r\d+_)?ring\d+)")


def save_located_ply(
    path: str | os.PathLike[str], mesh: MeshData, result: Any, comments: Sequence[str]
) -> Path:
    """Write ``mesh`` with ``result`` (a LocateResult) as a binary PLY, atomically.

    Vertex properties: ``x y z``, the mesh's colours if any, ``quality`` (the distance, -1
    where it is undefined, so that MeshLab's colour ramps work), ``edgelbp_distance`` (NaN
    where undefined), ``edgelbp_score`` (what the region cuts, :attr:`LocateResult.score`) and
    ``edgelbp_region`` (uchar 1 in the region).
    """
    import plyfile

    n = mesh.n_vertices
    dtype = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    if mesh.colors is not None:
        dtype += [(c, "u1") for c in ("red", "green", "blue", "alpha")]
    dtype += [("quality", "f4"), ("edgelbp_distance", "f4"), ("edgelbp_score", "f4")]
    dtype += [("edgelbp_region", "u1")]
    vertex = np.empty(n, dtype=dtype)
    vertex["x"], vertex["y"], vertex["z"] = mesh.vertices.T
    if mesh.colors is not None:
        rgba = np.clip(np.rint(np.asarray(mesh.colors, float) * 255.0), 0, 255)
        if rgba.shape[1] == 3:
            rgba = np.column_stack([rgba, np.full(n, 255.0)])
        for j, channel in enumerate(("red", "green", "blue", "alpha")):
            vertex[channel] = rgba[:, j]
    vertex["quality"] = np.nan_to_num(result.distance, nan=-1.0)
    vertex["edgelbp_distance"] = result.distance
    vertex["edgelbp_score"] = result.score
    vertex["edgelbp_region"] = result.region
    face = np.empty(mesh.n_faces, dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = mesh.faces
    data = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vertex, "vertex"),
            plyfile.PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}),
        ],
        text=False,
        byte_order="<",
        comments=[_ply_comment(c) for c in comments],
    )
    with atomic_writer(path, "wb") as fh:
        data.write(fh)
    return Path(path)


def load_codes(path: str | os.PathLike[str], ms: Any = None) -> CodesFile:
    """Read the edgeLBP codes of a PLY written by ``edgelbp codes``, the demo or ``plugin.save``.

    Parameters
    ----------
    path : str or path-like
        The ``.ply``.
    ms : pymeshlab.MeshSet, optional
        When given, the mesh is loaded into it as a new current mesh whose ``edgelbp_*``
        custom attributes hold the codes again (PyMeshLab's reader brings back only the
        quality), so that the plugin's filters (e.g. ``compute_color_by_edgelbp_per_vertex``)
        work on it.

    Returns
    -------
    CodesFile

    Raises
    ------
    MeshError
        A missing or unreadable file, or a PLY without ``edgelbp_ring<k>`` properties.
    """
    import plyfile

    p = Path(path)
    if not p.is_file():
        raise MeshError(f"codes file {p} does not exist: check the path")
    try:
        with open(p, "rb") as fh:
            data = plyfile.PlyData.read(fh)
        vertex = data["vertex"].data
    except (plyfile.PlyParseError, KeyError, ValueError, OSError, EOFError) as exc:
        raise MeshError(
            f"cannot read {p} as a PLY ({exc}): pass a .ply written by edgelbp"
        ) from None
    names = vertex.dtype.names or ()
    rings = 0
    while f"edgelbp_ring{rings + 1}" in names:
        rings += 1
    columns = [f"ring{k}" for k in range(1, rings + 1)]
    if rings == 0:  # several channels or radii, in the file's order
        columns = [m.group(1) for m in map(_CODE_COLUMN.fullmatch, names) if m]
        rings = len(columns)
    if rings == 0:
        raise MeshError(
            f"{p} has no edgelbp_ring<k> properties: write it with `edgelbp codes` or "
            "edgelbp.plugin.save(ms, path)"
        )
    parameters: dict[str, Any] = {}
    comments = tuple(str(c) for c in data.comments)
    for comment in comments:
        match = _COMMENT_PARAMETERS.search(comment)
        if match:
            parameters = {
                "radius": float(match.group(1)),
                "rings": int(match.group(2)),
                "samples": int(match.group(3)),
            }
    for key in ("rings", "samples", "radius"):
        column = f"edgelbp_{key}"
        if column in names and len(vertex):
            value = float(vertex[column][0])
            parameters[key] = value if key == "radius" else int(value)
    if columns[0] == "ring1":  # later rings: of an earlier, larger run
        columns = columns[: min(rings, parameters.get("rings", rings))]
    values = np.column_stack([np.rint(vertex[f"edgelbp_{c}"]).astype(np.int64) for c in columns])
    admissible = (
        np.asarray(vertex["edgelbp_admissible"]) > 0.5
        if "edgelbp_admissible" in names
        else (values >= 0).all(axis=1)
    )
    reason = (
        np.rint(vertex["edgelbp_reason"]).astype(np.uint8)
        if "edgelbp_reason" in names
        else np.where(admissible, 0, 1).astype(np.uint8)
    )
    quality = np.asarray(vertex["quality"], dtype=np.float64) if "quality" in names else None
    codes = CodesFile(values, admissible, reason, quality, parameters, comments, p, tuple(columns))
    if ms is not None:
        _attach_codes(ms, codes)
    return codes


def _attach_codes(ms: Any, codes: CodesFile) -> None:
    import pymeshlab

    p = codes.path
    try:
        with keep_working_directory():
            ms.load_new_mesh(str(p.resolve()))
    except pymeshlab.PyMeshLabException as exc:
        raise MeshError(f"cannot read {p} ({_pymeshlab_message(exc)})") from None
    mesh = ms.current_mesh()
    n = len(codes.values)
    if mesh.vertex_number() != n:
        raise MeshError(
            f"{p}: PyMeshLab read {mesh.vertex_number()} vertices but the file has {n} codes: "
            "the file is damaged; write it again"
        )
    labels = codes.labels or tuple(f"ring{k + 1}" for k in range(codes.rings))
    columns = {f"edgelbp_{c}": codes.values[:, k] for k, c in enumerate(labels)}
    columns["edgelbp_admissible"] = codes.admissible
    columns["edgelbp_reason"] = codes.reason
    for key, value in codes.parameters.items():
        columns[f"edgelbp_{key}"] = np.full(n, float(value))
    for name, column in columns.items():
        mesh.add_vertex_custom_scalar_attribute(np.asarray(column, dtype=np.float64), name)


# --- resampling ----------------------------------------------------------------------------


def simplify_mesh(
    vertices: ArrayLike, faces: ArrayLike, colors: ArrayLike | None, n_target: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Quadric edge collapse (PyMeshLab) to about ``n_target`` vertices, keeping vertex colours.

    The paper's resampling: MeshLab's simplification that keeps the geometry as well as it can
    with the given number of vertices; surviving vertices keep their colours.

    Returns
    -------
    vertices, faces, colors (or None)
    """
    import pymeshlab

    v, f = validate_mesh(vertices, faces)
    n_target = int(n_target)
    if not 4 <= n_target < len(v):
        raise ParameterError(
            f"the simplified mesh must have 4..{len(v) - 1} vertices (fewer than the "
            f"{len(v):,} of the mesh), got {n_target}"
        )
    kwargs: dict[str, Any] = {"vertex_matrix": v, "face_matrix": f.astype(np.int32)}
    if colors is not None:
        c = np.asarray(colors, dtype=np.float64)
        if c.shape[1] == 3:
            c = np.column_stack([c, np.ones(len(c))])
        kwargs["v_color_matrix"] = np.ascontiguousarray(c)
    ms = pymeshlab.MeshSet()
    try:
        ms.add_mesh(pymeshlab.Mesh(**kwargs))
        ms.meshing_decimation_quadric_edge_collapse(
            targetfacenum=max(8, int(round(n_target * len(f) / len(v)))),
            qualitythr=0.3,
            preservenormal=True,
            preservetopology=True,
            optimalplacement=True,
            autoclean=True,
        )
        ms.meshing_remove_unreferenced_vertices()
        m = ms.current_mesh()
        out_v = np.array(m.vertex_matrix(), dtype=np.float64)
        out_f = np.array(m.face_matrix(), dtype=np.int64)
        out_c = np.array(m.vertex_color_matrix(), dtype=np.float64) if colors is not None else None
    finally:
        del ms
    return out_v, out_f, out_c

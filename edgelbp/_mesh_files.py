"""What PyMeshLab's mesh readers get wrong, noticed or worked around for edgelbp.io.

MeshLab drops vertices with NaN coordinates and faces on missing vertices without a word,
reads binary big-endian PLYs as little-endian and gzipped files not at all, keeps only
8-bit PLY colours, and ignores the faces of a PLY beyond the count its header declares.
These read the file's own bytes (headers, ``v`` / ``f`` lines) to notice it, or give
PyMeshLab a copy it reads right; :func:`edgelbp.io.load_mesh` calls them.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import MeshError

# An OBJ line's element: v (vertex), f (face). Matched after a newline (the data gets one in
# front) rather than at ^ with re.M: a literal first character is searched for fast, 2.5x here.
_OBJ_ELEMENT = re.compile(rb"\n[ \t]*([vf])[ \t]")


def obj_lines(data: bytes) -> tuple[int, int]:
    """Numbers of vertex (``v``) and face (``f``) lines of an OBJ file's bytes, in one pass.

    MeshLab drops vertices with NaN or infinite coordinates (and their faces) and faces on
    missing vertices while loading; comparing with these counts is how that damage is noticed.
    """
    kinds = _OBJ_ELEMENT.findall(b"\n" + data)
    vertices = kinds.count(b"v")
    return vertices, len(kinds) - vertices


def off_counts(data: bytes) -> tuple[int, int, int] | None:
    """(vertices, faces, header lines) a text OFF's header declares; None if not one.

    The counts follow the ``OFF`` keyword (``NOFF``, ``COFF``, ...) on its line or the next
    ones; ``#`` comments and blank lines are skipped, and the header lines are the lines that
    hold the keyword and the counts. As :func:`obj_lines` and :func:`ply_header` for their
    formats: the vertex count MeshLab's must reach, or it dropped vertices with NaN or infinite
    coordinates.
    """
    numbers: list[bytes] = []
    lines = 0
    for line in data[: 1 << 16].splitlines()[:50]:
        words = line.split(b"#", 1)[0].split()
        if not words:
            continue
        if lines == 0:
            if not words[0].upper().endswith(b"OFF"):
                return None
            words = words[1:]
        lines += 1
        numbers += words
        if len(numbers) >= 2:
            break
    try:
        return int(numbers[0]), int(numbers[1]), lines
    except (IndexError, ValueError):  # a binary OFF ("OFF BINARY") or a damaged header
        return None


#: A line holding something before any ``#`` comment.
_DATA_LINE = re.compile(rb"^[ \t]*[^\s#]", re.M)


def off_undeclared_faces(data: bytes, counts: tuple[int, int, int]) -> tuple[int, int] | None:
    """Face lines of a text OFF after the ones its header declares: (more, declared) or None.

    ``counts`` is :func:`off_counts` of ``data``. As :func:`ply_undeclared_records`: MeshLab
    reads the declared counts and ignores the rest. One vertex or face a line after the header;
    blank lines and ``#`` comments are not records.
    """
    nv, nf, header_lines = counts
    declared = nv + nf + header_lines
    # Line breaks first (fast): only a file with more lines than it declares is looked into.
    if data.rstrip().count(b"\n") + 1 <= declared:
        return None
    more = len(_DATA_LINE.findall(data)) - declared
    return (more, nf) if more > 0 else None


#: Compressed mesh files read by decompressing them first (``scan.ply.gz``).
COMPRESSED = (".gz",)
#: PLY vertex colour properties, in RGBA order.
PLY_COLOURS = ("red", "green", "blue", "alpha")


class PlyHeader(NamedTuple):
    format: str  # ascii, binary_little_endian, binary_big_endian
    vertex_properties: dict[str, str]  # name -> type
    vertex_count: int | None  # None: not declared
    # (name, count, properties): a property is its type, or (count type, item type) for a list
    elements: tuple[tuple[str, int, tuple[str | tuple[str, str], ...]], ...] = ()
    data_start: int = 0  # offset of the first byte after ``end_header`` and its line break
    last_names: tuple[str, ...] = ()  # the names of the last element's properties


#: Bytes of each PLY scalar type, under both of its names.
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def ply_header(path: Path) -> PlyHeader | None:
    """The format, vertex properties and declared vertex count of a PLY.

    ``None`` when the file does not start like a PLY (PyMeshLab then says what is wrong).
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError:
        return None
    if not head.startswith(b"ply"):
        return None
    text, end, rest = head.partition(b"end_header")
    # The header ends with the line break after end_header ("\n", or "\r\n" on Windows).
    data_start = len(text) + len(end) + (2 if rest.startswith(b"\r\n") else 1)
    fmt, element, props, count, names = "", "", {}, None, []
    elements: list[tuple[str, int, list]] = []
    for line in text.decode("ascii", "replace").splitlines():
        words = line.split()
        if len(words) >= 2 and words[0] == "format":
            fmt = words[1]
        elif len(words) >= 2 and words[0] == "element":
            element = words[1]
            n = int(words[2]) if len(words) >= 3 and words[2].isdigit() else -1
            elements.append((element, n, []))
            names = []
            if element == "vertex" and n >= 0:
                count = n
        elif len(words) == 3 and words[0] == "property" and elements:
            elements[-1][2].append(words[1])
            names.append(words[2])
            if element == "vertex":
                props[words[2]] = words[1]
        elif len(words) == 5 and words[:2] == ["property", "list"] and elements:
            elements[-1][2].append((words[2], words[3]))
            names.append(words[4])
    if not end:
        elements = []
    return PlyHeader(
        fmt,
        props,
        count,
        tuple((e, n, tuple(ps)) for e, n, ps in elements),
        data_start,
        tuple(names),
    )


def _ply_record_spec(props: tuple, order: str) -> list[int | tuple[np.dtype, np.dtype]]:
    """Each property of a binary record: its size, or (count type, item type) for a list."""
    return [
        np.dtype(_PLY_TYPES[p]).itemsize
        if isinstance(p, str)
        else tuple(np.dtype(_PLY_TYPES[t]).newbyteorder(order) for t in p)
        for p in props
    ]


def _ply_record_layout(
    data: np.ndarray, at: int, spec: list
) -> tuple[int, list[tuple[int, np.dtype, int, int, np.dtype]]] | None:
    """Size of the binary record of ``spec`` (:func:`_ply_record_spec`) at ``at``, and its lists.

    Each list is (offset of its count in the record, count type, its length here, offset of
    its items, item type). None when the record runs past the data.
    """
    size, lists = 0, []
    for prop in spec:
        if isinstance(prop, int):
            size += prop
            continue
        ctype, itype = prop
        if at + size + ctype.itemsize > data.size:
            return None
        length = int(data[at + size : at + size + ctype.itemsize].view(ctype)[0])
        if length < 0:
            return None
        lists.append((size, ctype, length, size + ctype.itemsize, itype))
        size += ctype.itemsize + length * itype.itemsize
    return size, lists


def _same_layout(rows: np.ndarray, lists: list) -> np.ndarray:
    """Which of the records ``rows`` (k, record size) have every list of the first's length."""
    good = np.ones(len(rows), bool)
    for at, ctype, length, _, _ in lists:
        good &= rows[:, at : at + ctype.itemsize].copy().view(ctype)[:, 0] == length
    return good


def _ply_records_end(data: np.ndarray, start: int, n: int, props: tuple, order: str) -> int | None:
    """Offset just after ``n`` binary records of ``props`` from ``start``; None if unknown.

    Records whose lists (a face's vertex indices, MeshLab's per-face texture coordinates) have
    the lengths of the first record's are read as one block and checked on every record; mixed
    lengths (triangles and quads) are walked one record at a time, up to 2 million.
    """
    if n == 0:
        return start
    spec = _ply_record_spec(props, order)
    layout = _ply_record_layout(data, start, spec)
    if layout is None:
        return None
    record, lists = layout
    if start + n * record <= data.size and (
        not lists or _same_layout(data[start : start + n * record].reshape(n, record), lists).all()
    ):
        return start + n * record
    if n > 2_000_000:
        return None
    offset = start
    for _ in range(n):
        layout = _ply_record_layout(data, offset, spec)
        if layout is None:
            return None
        offset += layout[0]
    return offset


def _index_list(props: tuple, names: tuple[str, ...]) -> int | None:
    """Which of the element's lists holds the vertex indices (by name, else the first)."""
    lists = [i for i, p in enumerate(props) if not isinstance(p, str)]
    for k, i in enumerate(lists):
        if names[i] in ("vertex_indices", "vertex_index"):
            return k
    return 0 if lists else None


def ply_undeclared_records(path: Path, header: PlyHeader) -> tuple[str, int, int] | None:
    """Records a PLY holds after the ones its header declares: (element, more, declared).

    MeshLab reads the declared counts and ignores what follows, so a header that declares
    fewer faces than the file holds (a hand-edited or mis-written count) loses faces without a
    word. Counted for the last element (the faces, as exporters write them): whole records
    after the declared ones, as many as look like records (binary: a face record of the same
    layout, with at least 3 vertex indices, all in range; text: a non-blank line). None when
    all are declared or the layout is not one this reads.
    """
    types = {
        t for _, _, ps in header.elements for p in ps for t in ((p,) if isinstance(p, str) else p)
    }
    if (
        not header.elements
        or any(n < 0 for _, n, _ in header.elements)
        or types - _PLY_TYPES.keys()
    ):
        return None  # a count or a type this does not read: PyMeshLab's reading stands
    name, declared, props = header.elements[-1]
    try:
        if header.format == "ascii":
            with open(path, "rb") as fh:
                fh.seek(header.data_start)
                text = fh.read()
        else:
            body = np.fromfile(path, dtype=np.uint8)[header.data_start :]
    except OSError:
        return None
    if header.format == "ascii":
        records = sum(n for _, n, _ in header.elements)
        # One record a line. Counting line breaks is 30x faster than splitting into lines, and
        # only a file with more of them than records (blank lines?) is looked at line by line.
        if text.rstrip().count(b"\n") + 1 <= records:
            return None
        more = len(_DATA_LINE.findall(text)) - records
        return (name, more, declared) if more > 0 else None
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(header.format)
    if order is None:
        return None
    offset = 0
    for _, n, element_props in header.elements:
        end = _ply_records_end(body, offset, n, element_props, order)
        if end is None or end > body.size:
            return None
        offset = end
    which = _index_list(props, header.last_names)
    if offset == body.size or which is None:
        return None  # nothing after the records, or after records that hold no faces
    nv = header.vertex_count or 0
    spec = _ply_record_spec(props, order)
    more = 0
    # Runs of records of one layout (a few thousand at a time), while they look like faces.
    for _ in range(100_000):
        layout = _ply_record_layout(body, offset, spec)
        if layout is None:
            break
        record, lists = layout
        _, _, length, items, itype = lists[which]
        k = min((body.size - offset) // record, 4096) if length >= 3 else 0
        if k == 0:
            break
        rows = body[offset : offset + k * record].reshape(k, record)
        index = rows[:, items : items + length * itype.itemsize].copy().view(itype)
        good = _same_layout(rows, lists) & ((index >= 0) & (index < nv)).all(axis=1)
        run = k if good.all() else int(np.argmin(good))
        if run == 0:
            break
        more += run
        offset += run * record
    return (name, more, declared) if more > 0 else None


@contextlib.contextmanager
def readable_copy(p: Path) -> Iterator[Path]:
    """The file PyMeshLab should read for ``p``: ``p`` itself, or a temporary copy.

    Two kinds of file PyMeshLab misreads are passed through a temporary copy: a gzipped mesh
    (``scan.ply.gz``; PyMeshLab picks its reader by the last extension and knows no ``.gz``) is
    decompressed, and a binary big-endian PLY (which PyMeshLab reads as little-endian, giving
    garbage coordinates without an error) is rewritten little-endian with plyfile. The
    textures the mesh names are linked beside the copy (:func:`link_side_files`).
    """
    import tempfile

    source = p
    with contextlib.ExitStack() as stack:
        if p.suffix.lower() in COMPRESSED:
            inner = Path(p.stem)
            if not inner.suffix:
                raise MeshError(
                    f"{p} is compressed but its name does not say the format inside: name it "
                    f"e.g. {inner.name}.ply{p.suffix}"
                )
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="edgelbp-")))
            source = folder / inner.name
            import gzip

            try:
                with gzip.open(p, "rb") as fh, open(source, "wb") as out:
                    while block := fh.read(1 << 20):
                        out.write(block)
            except (OSError, EOFError) as exc:
                raise MeshError(
                    f"cannot decompress {p} ({exc}): the file is damaged or not gzip; "
                    "decompress it yourself (gunzip) or export it again"
                ) from None
            link_side_files(p.parent, folder, source.name)
        header = ply_header(source) if source.suffix.lower() == ".ply" else None
        if header is not None and header.format == "binary_big_endian":
            import plyfile

            try:
                data = plyfile.PlyData.read(str(source))
            except (plyfile.PlyParseError, ValueError, OSError, EOFError) as exc:
                raise MeshError(
                    f"cannot read {p} ({exc}): the file is damaged, truncated or not a valid "
                    "PLY file; export it again"
                ) from None
            data.byte_order = "<"
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="edgelbp-")))
            source = folder / source.name
            data.write(str(source))
            link_side_files(p.parent, folder, source.name)
        yield source


# MTL statements naming a texture file (relative to the OBJ's folder, as MeshLab reads them).
_MTL_MAPS = re.compile(r"^[ \t]*(?:map_\w+|bump|disp|decal|refl|norm)[ \t]+(.+?)[ \t]*$", re.M)
_OBJ_MTLLIB = re.compile(r"^[ \t]*mtllib[ \t]+(.+?)[ \t]*$", re.M)
_PLY_TEXTURE = re.compile(r"^comment[ \t]+TextureFile[ \t]+(.+?)[ \t]*$", re.M)


def _text(path: Path, limit: int | None = None) -> str:
    with open(path, "rb") as fh:
        return fh.read(limit).decode("utf-8", "replace")


def link_side_files(original: Path, copy: Path, name: str) -> None:
    """Link into folder ``copy`` the files mesh ``name`` names beside it in folder ``original``.

    A mesh read from a temporary copy (decompressed) would lose its textures: an OBJ names its
    MTL libraries, and they their textures, and a PLY its ``TextureFile``, by paths relative to
    the mesh's folder (MeshLab reads an MTL's textures from the OBJ's folder, not the MTL's).
    Each one found is linked (copied where links are not allowed) at the same relative place
    in ``copy``. Absolute names need no link; names that climb out of the folder (``..``) get
    none, and their texture is lost as the mesh would lose it moved alone.
    """
    import shutil

    def link(relative: str) -> Path | None:
        target = (original / relative).resolve()
        place = copy / relative
        if Path(relative).is_absolute() or ".." in Path(relative).parts or not target.is_file():
            return None
        if place.is_symlink() or place.exists():  # named twice: never copy onto the link
            return Path(relative)
        place.parent.mkdir(parents=True, exist_ok=True)
        try:
            place.symlink_to(target)
        except OSError:
            shutil.copyfile(target, place)
        return Path(relative)

    mesh = copy / name
    if mesh.suffix.lower() == ".ply":
        header = _text(mesh, 1 << 16).split("end_header", 1)[0]
        for texture in _PLY_TEXTURE.findall(header):
            link(texture)
    elif mesh.suffix.lower() == ".obj":
        # The rest of an mtllib line is one name (it may hold spaces) or else a list of names.
        for rest in _OBJ_MTLLIB.findall(_text(mesh)):
            whole = link(rest)
            for library in [whole] if whole else [link(w) for w in rest.split()]:
                for texture in _MTL_MAPS.findall(_text(original / library)) if library else ():
                    link(texture)


def read_ply_colours(path: Path, props: dict[str, str], n: int) -> tuple[np.ndarray | None, str]:
    """Vertex colours of a PLY that PyMeshLab does not read (16-bit or float), in [0, 1].

    PyMeshLab keeps only 8-bit (``uchar``) colours and silently drops the others. Integer
    colours are scaled by their type's maximum (65535 for ``ushort``), float colours are taken
    as [0, 1] (or as 0..255 when they go above 1). Returns ``(rgba, '')``, or ``(None, why)``
    when they cannot be used.
    """
    import plyfile

    vertex = plyfile.PlyData.read(str(path))["vertex"].data
    if len(vertex) != n:
        return None, "the file's vertex count differs from what MeshLab read"
    channels = [name for name in PLY_COLOURS if name in props]
    raw = np.column_stack([np.asarray(vertex[c]) for c in channels])
    if np.issubdtype(raw.dtype, np.integer):
        top = np.iinfo(raw.dtype).max
        rgba = raw.astype(np.float64) / top
        if raw.min() < 0:
            return None, f"its {raw.dtype} colours have negative values"
    else:
        rgba = raw.astype(np.float64)
        bad = ~np.isfinite(rgba).all(axis=1)
        if bad.any():
            return None, (
                f"{int(bad.sum()):,} of its vertices have NaN or infinite colours (first: "
                f"vertex {int(np.flatnonzero(bad)[0])}); repair them to use the colours"
            )
        if rgba.min() < 0 or rgba.max() > 255:
            return None, (
                f"its float colours span [{rgba.min():.4g}, {rgba.max():.4g}], neither [0, 1] "
                "nor 0..255"
            )
        if rgba.max() > 1:
            rgba = rgba / 255.0
    if rgba.shape[1] == 3:
        rgba = np.column_stack([rgba, np.ones(n)])
    return rgba, ""


OBJ_LINE = re.compile(rb"^[ \t]*(v|f)[ \t]+([^\r\n#]*)", re.M)


def obj_bad_face(data: bytes) -> str | None:
    """The first face of an OBJ that names a vertex that does not exist, as a phrase; or None.

    MeshLab drops such a triangle without a word (and keeps such a polygon with a wrong
    index), so a file with a broken face list would otherwise give codes of another surface.
    Indices are 1-based; negative ones count back from the last vertex so far. ``data`` is the
    file's bytes.
    """
    vertices = 0
    for match in OBJ_LINE.finditer(data):
        if match.group(1) == b"v":
            vertices += 1
            continue
        for token in match.group(2).split():
            try:
                index = int(token.split(b"/", 1)[0])
            except ValueError:
                continue
            if index == 0 or not -vertices <= index <= vertices:
                line = data.count(b"\n", 0, match.start()) + 1
                return (
                    f"line {line} is a face on vertex {index}, but the file has {vertices} "
                    "vertices before it"
                )
    return None


# A line of a text mesh (OBJ, OFF, ASCII PLY) that starts with a number with a decimal comma
# ("v 0,125 1,5 2", "0,125 1,5 2"): exporters running in a locale that writes them so. MeshLab
# reads 0,125 as 0 (OBJ, OFF) or fails (PLY), so the shape is lost.
_DECIMAL_COMMA = re.compile(rb"\n[ \t]*(?:v[ \t]+)?[-+]?\d*,\d")


def decimal_comma_line(data: bytes) -> int | None:
    """The number of the first line of a text mesh whose numbers have decimal commas; or None.

    ``data`` is the file's bytes (of an OBJ, OFF or ASCII PLY: binary data may match).
    """
    if b"," not in data:  # memchr-fast; the pattern costs 0.7 s on a 39 MB OBJ
        return None
    match = _DECIMAL_COMMA.search(b"\n" + data)
    return None if match is None else data.count(b"\n", 0, match.start()) + 1


#: Rounding step of 32-bit coordinates, as a share of the mean edge, above which it is said.
FLOAT32_STEP_SHARE = 0.01


def float32_note(p: Path, vertices: np.ndarray, faces: np.ndarray) -> list[str]:
    """A note when a file's 32-bit coordinates are too coarse for its edges, else nothing.

    A georeferenced scan (coordinates of 1e6) stored as ``float`` steps by 0.0625 units: its
    shape is rounded at the scale of its edges before edgelbp sees it.
    """
    largest = float(np.abs(vertices).max())
    step = float(np.spacing(np.float32(largest)))
    edge = float(np.linalg.norm(vertices[faces[:, 1]] - vertices[faces[:, 0]], axis=1).mean())
    if not step > FLOAT32_STEP_SHARE * edge:
        return []
    return [
        f"{p.name} stores its coordinates as 32-bit floats, which step by {step:.3g} at "
        f"{largest:.4g}, {step / edge:.0%} of its mean edge length: the shape is rounded and "
        "its codes are not the scan's; export it with double coordinates, or nearer the origin"
    ]

"""Atomic file output shared by every module that writes results, and the one reader of
``.npz`` archives (:func:`open_npz`), which names a file that is not one instead of failing
inside numpy.

A reader (or a crashed run) never sees a half-written file: data goes to a temporary file in the
destination's own directory (so the final ``os.replace`` is a same-filesystem rename), is flushed
and fsynced, then renamed over the destination. On any error the temporary file is removed and the
destination is left as it was.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import stat
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import EdgeLBPError

__all__ = [
    "atomic_path",
    "atomic_save_npz",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_writer",
    "check_writable_folder",
    "open_npz",
]

_MODES = ("wb", "w", "wt")


def _open_temporary(path: Path, suffix: str = "") -> tuple[int, Path]:
    """Create a fresh temporary file next to ``path``, its name ending in ``suffix``; return its
    descriptor and path."""
    # os.open with 0o666 (rather than tempfile.mkstemp's 0o600) lets the umask decide the
    # permissions, as for a file opened normally.
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp{suffix}")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as exc:  # name the output, not the temporary file nobody asked for
            raise type(exc)(exc.errno, exc.strerror, str(path)) from None
    raise FileExistsError(f"could not create a temporary file next to {path}")  # pragma: no cover


def _fsync_directory(directory: Path) -> None:
    """Persist the rename itself (best effort: not every platform can open a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """A fresh temporary file beside ``path`` that replaces it when the block ends without error.

    For writers that take a file name rather than a file object (PyMeshLab's
    ``save_current_mesh`` picks its format by the name's extension: pass it as ``suffix``).

    Parameters
    ----------
    path : str or path-like
        Destination. Its directory must exist. An existing file is replaced (keeping its
        permission bits) only once the block has written the temporary file completely.
    suffix : str
        The end of the temporary file's name (e.g. ``'.ply'``).

    Yields
    ------
    Path
        The temporary file (created empty): write the content to it by name.

    Raises
    ------
    OSError
        If the directory does not exist or is not writable (nothing is left behind).
    """
    path = Path(path)
    fd, tmp = _open_temporary(path, suffix)
    os.close(fd)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDWR | getattr(os, "O_BINARY", 0))  # the content, durably
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        with contextlib.suppress(OSError):
            os.chmod(tmp, stat.S_IMODE(os.stat(path).st_mode))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_directory(path.parent)


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file that replaces ``path`` when the ``with`` block ends without error.

    Parameters
    ----------
    path : str or path-like
        Destination. Its directory must exist. An existing file is replaced (keeping its
        permission bits) only once the new content is completely written.
    mode : {'wb', 'w', 'wt'}
        Binary, or text (UTF-8).

    Yields
    ------
    file object
        Write the content to it; do not close it yourself.

    Raises
    ------
    ValueError
        For a mode other than the three above.
    OSError
        If the directory does not exist or is not writable (nothing is left behind).

    Examples
    --------
    >>> with atomic_writer("table.csv", "w") as fh:  # doctest: +SKIP
    ...     fh.write("a,b\\n")
    """
    if mode not in _MODES:
        raise ValueError(f"mode must be one of {_MODES}, got {mode!r}: use 'wb' or 'w'")
    encoding = None if "b" in mode else "utf-8"
    with atomic_path(path) as tmp, open(tmp, mode, encoding=encoding) as fh:
        yield fh


def check_writable_folder(path: str | os.PathLike[str]) -> str | None:
    """Why no file can be created next to ``path`` (e.g. 'Permission denied'), or None.

    Tried for real (a temporary file created and removed): permission bits say nothing for
    root, nor about read-only mounts or immutable folders.
    """
    try:
        fd, tmp = _open_temporary(Path(path))
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return None


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_writer`) and return the path."""
    with atomic_writer(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    with atomic_writer(path, "w") as fh:
        fh.write(text)
    return Path(path)


def atomic_save_npz(
    path: str | os.PathLike[str],
    arrays: Mapping[str, Any],
    *,
    compressed: bool = False,
) -> Path:
    """Save ``arrays`` as a ``.npz`` archive at exactly ``path`` (no suffix added), atomically.

    Parameters
    ----------
    path : str or path-like
        Destination file.
    arrays : mapping of str to array-like
        Archive members; load them back with ``np.load(path, allow_pickle=False)``, so object
        arrays are refused here rather than producing a file that cannot be read safely.
    compressed : bool
        Use ``np.savez_compressed``.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    members = {str(k): np.asarray(v) for k, v in arrays.items()}
    for key, value in members.items():
        if value.dtype.hasobject:
            raise ValueError(
                f"array {key!r} has dtype object, which np.load cannot read without pickle: "
                "convert it to a numeric or string array"
            )
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **members)
    return atomic_write_bytes(path, buffer.getvalue())


#: What numpy raises on a damaged archive or member (zipfile and zlib errors are not OSErrors).
NPZ_ERRORS = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error)


@contextlib.contextmanager
def open_npz(path: str | os.PathLike[str], what: str, fix: str) -> Iterator[Any]:
    """The ``.npz`` archive at ``path``, open for reading (``np.load``, no pickles), closed after.

    Parameters
    ----------
    path : str or path-like
        An existing file.
    what : str
        What the file should be, for the message ("a descriptor collection").
    fix : str
        What to do instead, for the message.

    Yields
    ------
    numpy.lib.npyio.NpzFile

    Raises
    ------
    EdgeLBPError
        The file is empty, a single ``.npy`` array, another format, or a damaged archive.
    """
    with open(path, "rb") as fh:  # our handle: numpy leaks its own when the zip is damaged
        magic = fh.read(6)
        fh.seek(0)
        if not magic.startswith((b"PK", b"\x93NUMPY")):
            kind = "an empty file" if not magic else "not an .npz archive"
            raise EdgeLBPError(f"{path} is not {what} ({kind}): {fix}")
        try:
            data = np.load(fh, allow_pickle=False)
        except NPZ_ERRORS as exc:
            raise EdgeLBPError(f"{path} is not {what} ({exc}): {fix}") from None
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise EdgeLBPError(f"{path} holds a single .npy array, not {what}: {fix}")
        with data:
            yield data

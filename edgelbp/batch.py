"""Describing many mesh files at once: a process pool on this machine, or a Dask cluster.

:func:`describe_collection` runs :func:`describe_file` on every path and gathers a
:class:`~edgelbp.archive.DescriptorCollection`, in input order, whatever finishes first. Each
task reads its mesh itself and sends back only the descriptor (a few hundred bytes) and the
file's status, never a mesh, so a Dask worker needs only the paths (on a file system it can
read). A file that cannot be described becomes an entry of the collection's ``failed``, as in
the serial run, never a lost run. The descriptors are bit-identical to the serial run's: the
same function computes them, and edgeLBP's results do not depend on the thread count.

On Dask, a task whose worker dies (killed, out of memory) is run again on another worker by
the scheduler (up to ``distributed.scheduler.allowed-failures`` times, 3 by default; then the
file is recorded as failed), and tasks are submitted with ``retries=`` so that an exception
outside edgelbp's own handling (a worker that cannot import a module, say) is retried too.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from .archive import DescriptorCollection, collection_parameters
from .errors import EdgeLBPError, ParameterError

__all__ = [
    "DescribeWarning",
    "dask_client",
    "describe_collection",
    "describe_file",
    "require_distributed",
]

#: Times Dask reruns a task that raised (a killed worker is rescheduled by the scheduler itself).
RETRIES = 2
_EXTRA = "pip install 'edgelbp[distributed]'"


class DescribeWarning(UserWarning):
    """A file of the collection was skipped, or its mesh or codes need attention."""


def require_distributed() -> Any:
    """The ``distributed`` module, or a one-line error saying which extra to install."""
    try:
        import distributed
    except ImportError:
        raise EdgeLBPError(f"describing on Dask needs the distributed package: {_EXTRA}") from None
    return distributed


def _set_threads(threads: int | None) -> None:
    """Numba threads of this process (or thread: the setting is per thread)."""
    with contextlib.suppress(ImportError):
        from numba.core.errors import NumbaWarning

        # Numba's threading-layer notices are not about the user's data.
        warnings.filterwarnings("ignore", category=NumbaWarning)
    if threads is None:
        return
    with contextlib.suppress(ImportError, ValueError):
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _failure(error: str) -> dict[str, Any]:
    return {"descriptor": None, "sha256": "", "warnings": [], "error": error}


def describe_file(
    path: str, parameters: dict[str, Any], threads: int | None = None, progress: Any = None
) -> dict[str, Any]:
    """Describe one mesh file; never raises for bad input (a worker's task).

    Parameters
    ----------
    path : str
        A mesh file the worker can read.
    parameters : dict
        Keyword arguments of :func:`edgelbp.io.compute_codes` (radius, rings, samples, ...).
    threads : int, optional
        Numba threads for this task (default: leave the process's setting).
    progress : callable, optional
        A tqdm-like bar over the mesh's vertices (:func:`edgelbp.io.compute_codes`).

    Returns
    -------
    dict
        ``descriptor`` (or None), ``sha256``, ``warnings`` (list of str) and ``error`` (str or
        None).
    """
    from .io import CodesWarning, compute_codes, file_sha256, load_mesh

    _set_threads(threads)
    try:
        # Recorded, not printed: a worker process's stderr is not the user's terminal.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            mesh = load_mesh(path)
            codes = compute_codes(mesh, **parameters, progress=progress)
        return {
            "descriptor": codes.descriptor,
            "sha256": file_sha256(path),
            "warnings": list(mesh.notes_for(parameters.get("signal", "lightness")))
            + list(codes.warnings)
            + [str(w.message) for w in caught if issubclass(w.category, CodesWarning)],
            "error": None,
        }
    except EdgeLBPError as exc:
        return _failure(str(exc))
    except OSError as exc:
        return _failure(f"{path}: {exc}")
    except Exception as exc:  # noqa: BLE001  # one bad mesh must not stop a collection
        return _failure(f"{path}: unexpected {type(exc).__name__}: {exc}")


def _progress(total: int, show: bool) -> Any:
    from tqdm import tqdm

    # disable=None: shown on a terminal only.
    return tqdm(
        total=total,
        desc="describe",
        unit="mesh",
        disable=None if show else True,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def _run_serial(paths, parameters, strict, bar) -> list[dict | None]:
    from tqdm import tqdm

    results: list[dict | None] = [None] * len(paths)
    # Each mesh's vertices under the collection's bar (a large mesh takes minutes).
    per_mesh = functools.partial(tqdm, disable=bar.disable, file=sys.stderr, dynamic_ncols=True)
    for i, path in enumerate(paths):
        results[i] = describe_file(path, parameters, progress=per_mesh)
        bar.update()
        if strict and results[i]["error"] is not None:
            break
    return results


def _run_pool(paths, parameters, strict, bar, jobs: int) -> list[dict | None]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list[dict | None] = [None] * len(paths)
    # 'spawn': Numba's threading layers and forked interpreters do not mix.
    threads = max(1, (os.cpu_count() or 1) // jobs)
    with ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_set_threads,
        initargs=(threads,),
    ) as pool:
        futures = {pool.submit(describe_file, p, parameters): i for i, p in enumerate(paths)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                results[i] = future.result()
            except Exception as exc:  # noqa: BLE001  # a worker died (e.g. a crash)
                results[i] = _failure(f"{paths[i]}: the worker process failed ({exc})")
            bar.update()
            if strict and results[i]["error"] is not None:
                for pending in futures:
                    pending.cancel()
                break
    return results


def _import_pymeshlab_plugin() -> Any:
    """A worker plugin that imports PyMeshLab in each worker's main thread, now and on workers
    that join later.

    Tasks run in a worker's executor thread. When PyMeshLab is first imported there, not in the
    main thread, and Numba is loaded too, glibc finds the heap corrupted when the process exits
    (``malloc_consolidate(): unaligned fastbin chunk detected``, SIGABRT; reproduced without
    Dask by importing both in a ``threading.Thread``). Importing it in the main thread first
    avoids that.
    """
    from distributed.diagnostics.plugin import WorkerPlugin

    class ImportPyMeshLab(WorkerPlugin):
        name = "edgelbp-import-pymeshlab"

        def setup(self, worker: Any) -> None:
            import pymeshlab  # noqa: F401

    return ImportPyMeshLab()


def _run_dask(paths, parameters, strict, bar, client, threads) -> list[dict | None]:
    distributed = require_distributed()
    client.register_plugin(_import_pymeshlab_plugin())
    results: list[dict | None] = [None] * len(paths)
    # pure=False: a file's content may change between runs while its path stays the same.
    futures = [
        client.submit(describe_file, p, parameters, threads, retries=RETRIES, pure=False)
        for p in paths
    ]
    where = {f.key: i for i, f in enumerate(futures)}
    try:
        for future in distributed.as_completed(futures):
            i = where[future.key]
            try:
                results[i] = future.result()
            except Exception as exc:  # noqa: BLE001  # KilledWorker: died on it too many times
                results[i] = _failure(
                    f"{paths[i]}: the Dask task failed ({type(exc).__name__}: {exc})"
                )
            bar.update()
            if strict and results[i]["error"] is not None:
                break
    finally:
        client.cancel(futures)
    return results


@contextlib.contextmanager
def dask_client(
    scheduler: str | None = None, n_workers: int = 2
) -> Iterator[tuple[Any, int | None]]:
    """A Dask client for one run: on the cluster at ``scheduler``, or on a
    ``distributed.LocalCluster`` of ``n_workers`` processes (one thread each) started for the run
    and closed after it.

    Yields
    ------
    (client, threads)
        ``threads``: the Numba threads each task should use (the cores shared among the local
        workers; None for a cluster of unknown machines).

    Raises
    ------
    EdgeLBPError
        No ``distributed`` package, or no scheduler at ``scheduler``.
    """
    import logging

    distributed = require_distributed()
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise EdgeLBPError(
                f"cannot reach a Dask scheduler at {scheduler!r} ({type(exc).__name__}: "
                f"{' '.join(str(exc).split())}): start one with `dask scheduler` and pass its "
                "address, e.g. tcp://HOST:8786"
            ) from None
        with client:
            yield client, None
        return
    cluster = distributed.LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,  # no web server: the port may be taken on a shared machine
        silence_logs=logging.ERROR,
    )
    with cluster, distributed.Client(cluster) as client:
        yield client, max(1, (os.cpu_count() or 1) // n_workers)


def _check_parameters(parameters: dict[str, Any]) -> str:
    """Refuse bad parameters before any file is read (not once per file); the radius as given."""
    import inspect

    from ._parameters import check_ring_parameters
    from .io import compute_codes
    from .radius import DEFAULT_RADIUS, radius_text

    known = set(inspect.signature(compute_codes).parameters) - {"mesh"}
    unknown = sorted(set(parameters) - known)
    if unknown:
        raise ParameterError(
            f"unknown parameter {unknown[0]!r} of describe_collection: use "
            + ", ".join(sorted(known))
        )
    parameters.setdefault("radius", str(DEFAULT_RADIUS))
    given = radius_text(parameters["radius"])
    check_ring_parameters(
        1.0, parameters.get("rings", 5), parameters.get("samples", 15),
        parameters.get("hole_tolerance", 0.5),
    )  # fmt: skip
    return given


def describe_collection(
    paths: Sequence[str | os.PathLike[str]],
    client: Any = None,
    *,
    jobs: int | None = None,
    threads: int | None = None,
    progress: bool = True,
    strict: bool = False,
    **parameters: Any,
) -> DescriptorCollection:
    """Describe every mesh file of ``paths``: in a process pool, or on a Dask cluster.

    Parameters
    ----------
    paths : sequence of path-like
        Mesh files (anything :func:`edgelbp.io.load_mesh` reads). With a Dask client, every
        worker must be able to read them under these paths.
    client : distributed.Client, optional
        Run one task per file on this cluster. Without it, a process pool of ``jobs`` processes
        on this machine (``edgelbp describe --jobs``).
    jobs : int, optional
        Processes of the pool (default: one per core; 1 runs in this process). Ignored with a
        client.
    threads : int, optional
        Numba threads of each Dask task (default: the worker's own setting).
    progress : bool
        Show a tqdm progress bar (on a terminal).
    strict : bool
        Raise at the first file that cannot be described instead of recording it.
    **parameters
        ``radius``, ``rings``, ``samples``, ``signal``, ``hole_tolerance``: as in
        :func:`edgelbp.io.compute_codes` (default radius: 4% of each mesh's diagonal).

    Returns
    -------
    DescriptorCollection
        The descriptors in input order (bit-identical to a serial run), the files, their
        SHA-256, the shared parameters (the radius as given), and one ``failed`` entry
        ``{'file', 'error'}`` per file that could not be described. Each skipped file, and each
        problem noticed on a mesh, is also told as a :class:`DescribeWarning`.

    Raises
    ------
    EdgeLBPError
        Bad parameters (before any file is read); with ``strict``, the first failure; without
        the ``distributed`` package when a client is given.

    Examples
    --------
    >>> from distributed import Client, LocalCluster  # doctest: +SKIP
    >>> with LocalCluster(n_workers=2, threads_per_worker=1) as cluster, Client(cluster) as c:
    ...     collection = edgelbp.describe_collection(paths, c, radius="2%")
    """
    paths = [os.fspath(p) for p in paths]
    given = _check_parameters(parameters)
    with _progress(len(paths), progress) as bar:
        if client is not None:
            results = _run_dask(paths, parameters, strict, bar, client, threads)
        elif (jobs is not None and jobs <= 1) or len(paths) <= 1:
            results = _run_serial(paths, parameters, strict, bar)
        else:
            results = _run_pool(paths, parameters, strict, bar, jobs or os.cpu_count() or 1)
    kept, files, hashes, failed = [], [], [], []
    for path, result in zip(paths, results, strict=True):
        if result is None:  # not run: strict stopped before it
            continue
        if strict and result["error"] is not None:
            raise EdgeLBPError(result["error"])
        for warning in result["warnings"]:
            warnings.warn(warning, DescribeWarning, stacklevel=2)
        if result["error"] is None:
            kept.append(result["descriptor"])
            files.append(path)
            hashes.append(result["sha256"])
        else:
            warnings.warn(f"skipped {path}: {result['error']}", DescribeWarning, stacklevel=2)
            failed.append({"file": path, "error": result["error"]})
    from .io import package_version

    return DescriptorCollection(
        descriptors=tuple(kept),
        files=tuple(files),
        hashes=tuple(hashes),
        parameters=collection_parameters(kept, {"radius": given}),
        failed=tuple(failed),
        edgelbp_version=package_version(),
    )

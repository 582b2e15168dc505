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

Progress: under the collection's bar, one bar per mesh a worker is describing (its vertices),
drawn in this process from the workers' reports, at most ~10 a second per worker: on the pool
through a queue each worker gets when it starts, on Dask as events of topic :data:`TOPIC`
(``Worker.log_event``, ``Client.subscribe_topic``). A task run again starts its bar over.
Without bars (``progress=False``, or stderr not a terminal) workers send nothing.
"""

from __future__ import annotations

import contextlib
import functools
import os
import queue
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ._progress import bar_factory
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
    """A file of the collection was skipped, its mesh or codes need attention, or more worker
    processes than cores were asked for."""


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


def _oversubscribed(processes: int, name: str) -> None:
    """Warn once when more worker processes than cores are asked for (not refused)."""
    cores = os.cpu_count() or 1
    if processes > cores:
        warnings.warn(
            f"{name}={processes} starts {processes} worker processes on this machine's {cores} "
            "cores: each holds a whole mesh in memory (hundreds of MB for a large scan) and "
            f"they share the cores, so the run is no faster than with {name}={cores}",
            DescribeWarning,
            stacklevel=4,
        )


#: Seconds between two progress reports of a worker's task (at most ~10 messages a second).
REPORT_INTERVAL = 0.1


class _Report:
    """A tqdm-like bar of a worker's task that sends ``(*key, token, done, total)`` instead of
    drawing itself: when made, then at most every :data:`REPORT_INTERVAL` seconds, and at its
    end; the parent draws the bar (:class:`_MeshBars`). ``token`` is new for each bar, so that
    a task run again (its Dask worker died) starts its bar over."""

    def __init__(self, send: Callable[[tuple], Any], key: tuple, total: int, **_: Any) -> None:
        self._send, self._key, self.total, self.n = send, key, int(total), 0
        self._token, self._sent = uuid.uuid4().hex[:16], -1
        self._post()

    def _post(self) -> None:
        self._last, self._sent = time.monotonic(), self.n
        with contextlib.suppress(Exception):  # progress must never fail a mesh
            self._send((*self._key, self._token, self.n, self.total))

    def update(self, n: int = 1) -> None:
        self.n += n
        if self.n >= self.total or time.monotonic() - self._last >= REPORT_INTERVAL:
            self._post()

    def close(self) -> None:
        if self._sent != self.n:
            self._post()

    def __enter__(self) -> _Report:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _MeshBars:
    """One bar per mesh a worker describes, under the collection's bar, drawn from the workers'
    ``(index, token, done, total)`` reports (in this process: bars are not pickled)."""

    def __init__(self, paths: Sequence[str], make: Callable[..., Any]) -> None:
        self._paths, self.make = paths, make
        self._open: dict[int, list] = {}  # index -> [token, bar, position]
        self._old: dict[int, set[str]] = {}  # tokens of earlier runs of a task
        self._finished: set[int] = set()

    def report(self, index: int, token: str, done: int, total: int) -> None:
        if index in self._finished or token in self._old.get(index, ()):
            return  # a late report of a task that finished, or of a dead run of it
        entry = self._open.get(index)
        if entry is None:
            taken = {position for *_, position in self._open.values()}
            position = min(set(range(1, len(taken) + 2)) - taken)
            name = os.path.basename(self._paths[index])
            bar = self.make(total=total, desc=name, unit="vertex", position=position, leave=False)
            entry = self._open[index] = [token, bar, position]
        elif entry[0] != token:  # the task runs again (its worker died): its bar starts over
            self._old.setdefault(index, set()).add(entry[0])
            entry[0] = token
            entry[1].reset(total=total)
        entry[1].update(done - entry[1].n)

    def close(self, index: int, described: bool = False) -> None:
        self._finished.add(index)
        entry = self._open.pop(index, None)
        if entry is not None:
            if described:  # its last report may come after its result
                entry[1].update(entry[1].total - entry[1].n)
            entry[1].close()

    def close_all(self) -> None:
        for index in list(self._open):
            self.close(index)


def _run_serial(paths, parameters, strict, bar, mesh_bars) -> list[dict | None]:
    results: list[dict | None] = [None] * len(paths)
    # Each mesh's vertices under the collection's bar (a large mesh takes minutes).
    progress = None if mesh_bars is None else mesh_bars.make
    for i, path in enumerate(paths):
        results[i] = describe_file(path, parameters, progress=progress)
        bar.update()
        if strict and results[i]["error"] is not None:
            break
    return results


def _collect(futures, paths, strict, bar, mesh_bars, events, failed, poll=None):
    """The futures' results in input order, as they finish; the mesh bars drawn meanwhile.

    ``events`` receives ``('done', index)`` from each future's callback and, on Dask,
    ``('report', report)``; ``poll()`` returns the reports that came in another way (the pool's
    queue), read every 0.1 s. ``failed(path, exc)``: the error of a task that raised.
    """
    results: list[dict | None] = [None] * len(paths)
    for i, future in enumerate(futures):
        future.add_done_callback(lambda _, i=i: events.put(("done", i)))
    left = len(futures)
    while left:
        try:
            kind, item = events.get(timeout=None if poll is None else 0.1)
        except queue.Empty:
            kind, item = None, None
        for report in poll() if poll is not None else ():
            mesh_bars.report(*report)
        if kind == "report" and mesh_bars is not None:
            mesh_bars.report(*item)
        if kind != "done":
            continue
        left -= 1
        try:
            results[item] = futures[item].result()
        except Exception as exc:  # noqa: BLE001  # a worker died (a crash, KilledWorker)
            results[item] = _failure(failed(paths[item], exc))
        if mesh_bars is not None:
            mesh_bars.close(item, described=results[item]["error"] is None)
        bar.update()
        if strict and results[item]["error"] is not None:
            break
    return results


_POOL_REPORTS: Any = None  # a pool worker's queue of progress reports (None: no bars)


def _pool_worker(threads: int, reports: Any) -> None:
    global _POOL_REPORTS
    _set_threads(threads)
    if reports is not None:
        reports.cancel_join_thread()  # a report left unsent must not hold the worker at exit
    _POOL_REPORTS = reports


def _pool_task(index: int, path: str, parameters: dict[str, Any]) -> dict[str, Any]:
    reports = _POOL_REPORTS
    progress = None if reports is None else functools.partial(_Report, reports.put, (index,))
    return describe_file(path, parameters, progress=progress)


def _drain(reports: Any) -> list[tuple]:
    out = []
    with contextlib.suppress(queue.Empty, OSError, EOFError):
        while True:
            out.append(reports.get_nowait())
    return out


def _stop_workers(pool: Any) -> None:
    """Terminate a process pool's workers now (a task running there would hold its exit for
    the rest of its mesh: minutes on a large scan)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()


def _run_pool(paths, parameters, strict, bar, mesh_bars, jobs: int) -> list[dict | None]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    _oversubscribed(jobs, "jobs")
    # 'spawn': Numba's threading layers and forked interpreters do not mix.
    context = multiprocessing.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // jobs)
    # Handed to each worker when it starts (a spawn queue cannot travel with a task).
    reports = None if mesh_bars is None else context.Queue()
    try:
        with ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=context,
            initializer=_pool_worker,
            initargs=(threads, reports),
        ) as pool:
            futures = [pool.submit(_pool_task, i, p, parameters) for i, p in enumerate(paths)]
            try:
                return _collect(
                    futures, paths, strict, bar, mesh_bars, queue.SimpleQueue(),
                    lambda path, exc: f"{path}: the worker process failed ({exc})",
                    None if reports is None else functools.partial(_drain, reports),
                )  # fmt: skip
            finally:
                # Interrupted (Ctrl-C), or stopped by strict at a failure: the meshes not
                # started are cancelled and those still being described are not waited for.
                for future in futures:
                    future.cancel()
                if not all(future.done() for future in futures):
                    _stop_workers(pool)
    finally:
        if reports is not None:
            reports.close()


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


#: The Dask event topic of the progress reports (one topic: the scheduler keeps each topic's
#: last events, ``distributed.admin.low-level-log-length``); each report starts with its run.
TOPIC = "edgelbp-progress"
_DASK_RUNS: dict[str, Any] = {}  # run -> its events queue, for the topic's one handler


def _dispatch(event: tuple[float, Any]) -> None:
    """The client's handler of :data:`TOPIC` (on the client's event loop): to the run's queue."""
    run, *report = event[1]
    events = _DASK_RUNS.get(run)
    if events is not None:
        events.put(("report", report))


def _dask_task(path, parameters, threads, key) -> dict[str, Any]:
    """:func:`describe_file` on a Dask worker; with ``key`` (run, index), progress reports to
    :data:`TOPIC` (``Worker.log_event``, sent through the scheduler to the subscribed client)."""
    progress = None
    if key is not None:
        from distributed import get_worker

        send = functools.partial(get_worker().log_event, TOPIC)
        progress = functools.partial(_Report, send, tuple(key))
    return describe_file(path, parameters, threads, progress=progress)


def _run_dask(paths, parameters, strict, bar, mesh_bars, client, threads) -> list[dict | None]:
    require_distributed()
    client.register_plugin(_import_pymeshlab_plugin())
    events: queue.SimpleQueue = queue.SimpleQueue()
    run = None if mesh_bars is None else uuid.uuid4().hex
    if run is not None:
        _DASK_RUNS[run] = events
        client.subscribe_topic(TOPIC, _dispatch)
    # pure=False: a file's content may change between runs while its path stays the same.
    futures = [
        client.submit(
            _dask_task, p, parameters, threads, None if run is None else (run, i),
            retries=RETRIES, pure=False,
        )
        for i, p in enumerate(paths)
    ]  # fmt: skip
    try:
        return _collect(
            futures, paths, strict, bar, mesh_bars, events,
            lambda path, exc: f"{path}: the Dask task failed ({type(exc).__name__}: {exc})",
        )  # fmt: skip
    finally:
        client.cancel(futures)
        if run is not None:
            del _DASK_RUNS[run]
            if not _DASK_RUNS:
                client.unsubscribe_topic(TOPIC)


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
    _oversubscribed(n_workers, "n_workers")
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
    progress: bool | Callable[..., Any] = True,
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
    progress : bool or tqdm-like class
        True: tqdm bars on stderr when it is a terminal: the collection's, and under it one per
        mesh being described (its vertices, updated while a worker runs it). False: none. A
        tqdm-like class (``tqdm.notebook.tqdm``, a subclass): those bars, made with it.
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
    make = bar_factory(progress)
    with make(total=len(paths), desc="describe", unit="mesh") as bar:
        # Each mesh's vertices under the collection's bar, when the collection's is shown.
        mesh_bars = None if getattr(bar, "disable", False) else _MeshBars(paths, make)
        try:
            if client is not None:
                results = _run_dask(paths, parameters, strict, bar, mesh_bars, client, threads)
            elif (jobs is not None and jobs <= 1) or len(paths) <= 1:
                results = _run_serial(paths, parameters, strict, bar, mesh_bars)
            else:
                jobs = jobs or os.cpu_count() or 1
                results = _run_pool(paths, parameters, strict, bar, mesh_bars, jobs)
        finally:
            if mesh_bars is not None:
                mesh_bars.close_all()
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

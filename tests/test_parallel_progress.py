"""Per-mesh progress bars where long work runs: the process pool, Dask, the CLI, the filters.

Real worker processes (a spawn pool, a distributed LocalCluster), real PyMeshLab meshes saved as
PLY, real tqdm bars: a tqdm subclass drawn into a string that remembers what it showed. The
reference is always the serial run in this process, without bars.
"""

from __future__ import annotations

import fcntl
import io
import multiprocessing
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
import warnings
from pathlib import Path

import pymeshlab
import pytest
from tqdm import tqdm

import edgelbp.plugin  # noqa: F401  # registers the filters
from edgelbp.batch import describe_collection
from edgelbp.errors import EdgeLBPError, ParameterError
from edgelbp.io import load_mesh

distributed = pytest.importorskip("distributed")  # the 'test' extra installs it
import pymeshlab_edgelbp.filters as filters  # noqa: E402
import test_batch  # noqa: E402
from test_batch import _same  # noqa: E402

client = test_batch.client  # its fixture: a LocalCluster of 2 processes, one per module

REPO = Path(__file__).resolve().parent.parent
PARAMETERS = {"radius": "8%", "rings": 3, "samples": 8}
STRIPES = "255*(sin(9*x)*cos(9*y)>0)"  # a grey pattern, so that lightness has codes


class Bars(tqdm):
    """Real tqdm bars, drawn into a string, that remember each count they showed."""

    made: list[Bars] = []

    def __init__(self, *args, **kwargs):
        kwargs["file"] = io.StringIO()
        super().__init__(*args, **kwargs)
        self.shown, self.resets = [self.n], 0
        type(self).made.append(self)

    def update(self, n=1):
        super().update(n)
        self.shown.append(self.n)

    def reset(self, total=None):
        super().reset(total)
        self.resets += 1
        self.shown.append(self.n)


@pytest.fixture
def bars() -> type[Bars]:
    class Recorded(Bars):
        made: list[Bars] = []

    return Recorded


def _save(path: Path, make: str, **kwargs) -> str:
    ms = pymeshlab.MeshSet()
    getattr(ms, make)(**kwargs)
    ms.compute_color_by_function_per_vertex(x=STRIPES, y=STRIPES, z=STRIPES)
    ms.save_current_mesh(str(path))
    return str(path)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> list[str]:
    """Five small meshes of 2,400 to 40,962 vertices: several kernel blocks each, the last
    long enough (a fraction of a second on a fast CPU) to be seen running, not only done."""
    folder = tmp_path_factory.mktemp("progress")
    return [
        _save(folder / "torus_a.ply", "create_torus", hsubdiv=60, vsubdiv=40),
        _save(folder / "sphere_a.ply", "create_sphere", subdiv=4),
        _save(folder / "torus_b.ply", "create_torus", hsubdiv=80, vsubdiv=50),
        _save(folder / "sphere_b.ply", "create_sphere", subdiv=5),
        _save(folder / "sphere_c.ply", "create_sphere", subdiv=6),
    ]


@pytest.fixture(scope="module")
def vertices(meshes) -> dict[str, int]:
    return {Path(m).name: load_mesh(m).n_vertices for m in meshes}


@pytest.fixture(scope="module")
def serial(meshes):
    return describe_collection(meshes, jobs=1, progress=False, **PARAMETERS)


def _mesh_bars(bars: type[Bars]) -> dict[str, Bars]:
    made = {b.desc: b for b in bars.made if b.desc != "describe"}
    assert len(made) == len([b for b in bars.made if b.desc != "describe"])  # one bar a mesh
    return made


def _check_bars(bars: type[Bars], vertices: dict[str, int]) -> None:
    """One closed bar per mesh that reached its vertex count, under the collection's bar."""
    (collection,) = [b for b in bars.made if b.desc == "describe"]
    assert collection.n == collection.total == len(vertices)
    made = _mesh_bars(bars)
    assert set(made) == set(vertices)
    for name, bar in made.items():
        assert bar.total == vertices[name] and bar.n == vertices[name], name
        assert bar.disable  # closed (tqdm disables a bar it closes)
        assert bar.pos != 0  # a line of its own, under the collection's bar
    # The largest mesh's bar moved while its worker ran it, not only at the end.
    largest = made[max(vertices, key=vertices.get)]
    assert any(0 < n < largest.total for n in largest.shown), largest.shown


def test_process_pool_draws_a_bar_per_mesh(meshes, vertices, serial, bars):
    pooled = describe_collection(meshes, jobs=2, progress=bars, **PARAMETERS)
    _same(pooled, serial)
    _check_bars(bars, vertices)


def test_serial_run_draws_the_same_bars_in_this_process(meshes, vertices, serial, bars):
    _same(describe_collection(meshes, jobs=1, progress=bars, **PARAMETERS), serial)
    rings = [b for b in bars.made if b.desc == "rings"]  # compute_codes' own bar, one a mesh
    assert [(b.n, b.total) for b in rings] == [(n, n) for n in vertices.values()]
    assert all(b.disable and b.pos != 0 for b in rings)


def test_crashed_pool_worker_is_a_failure_and_closes_its_bar(meshes, bars):
    before = {p.pid for p in multiprocessing.active_children()}
    box: dict = {}

    def run() -> None:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            box["collection"] = describe_collection(meshes, jobs=2, progress=bars, **PARAMETERS)

    runner = threading.Thread(target=run)
    runner.start()
    largest = Path(meshes[-1]).name
    deadline = time.monotonic() + 120
    while not any(b.desc == largest and 0 < b.n < b.total for b in list(bars.made)):
        assert time.monotonic() < deadline and runner.is_alive(), "the largest mesh never ran"
        time.sleep(0.005)
    workers = [p for p in multiprocessing.active_children() if p.pid not in before]
    assert len(workers) == 2
    os.kill(workers[0].pid, signal.SIGKILL)
    runner.join(timeout=120)
    assert not runner.is_alive()
    collection = box["collection"]
    failed = {Path(f["file"]).name: f["error"] for f in collection.failed}
    assert largest in failed and "the worker process failed" in failed[largest]
    assert len(collection) + len(failed) == len(meshes)
    assert all(bar.disable for bar in bars.made)  # every bar closed, the crashed ones too


def test_strict_pool_stops_at_the_first_failure_with_bars(meshes, tmp_path, bars):
    broken = tmp_path / "broken.ply"
    broken.write_bytes(Path(meshes[0]).read_bytes()[:300])
    paths = [str(broken), *meshes[:2]]
    with pytest.raises(EdgeLBPError, match="broken.ply"):
        describe_collection(paths, jobs=2, progress=bars, strict=True, **PARAMETERS)
    (collection,) = [b for b in bars.made if b.desc == "describe"]
    assert collection.n < len(paths)  # stopped before the last result
    assert all(bar.disable for bar in bars.made)  # every bar closed


def test_dask_workers_feed_a_bar_per_mesh(client, meshes, vertices, serial, bars):
    on_dask = describe_collection(meshes, client, progress=bars, **PARAMETERS)
    _same(on_dask, serial)
    _check_bars(bars, vertices)


def test_no_bar_means_no_report_and_the_same_result(client, meshes, serial):
    from edgelbp.batch import TOPIC

    before = len(client.get_events(TOPIC))
    _same(describe_collection(meshes, client, progress=False, **PARAMETERS), serial)
    assert len(client.get_events(TOPIC)) == before  # the workers sent nothing


def test_killed_dask_worker_restarts_the_bar(client, meshes, bars):
    # The 10K-vertex sphere at a large radius: seconds of work, so that the kill lands while
    # it runs.
    mesh, parameters = meshes[3], {**PARAMETERS, "radius": "25%"}
    reference = describe_collection([mesh], jobs=1, progress=False, **parameters)
    box: dict = {}

    def run() -> None:
        box["collection"] = describe_collection([mesh], client, progress=bars, **parameters)

    runner = threading.Thread(target=run)
    runner.start()
    deadline = time.monotonic() + 120
    while not any(b.desc != "describe" and b.n > 0 for b in list(bars.made)):
        assert time.monotonic() < deadline and runner.is_alive(), "the task never ran"
        time.sleep(0.005)
    (busy,) = [w for w, tasks in client.processing().items() if tasks]
    pid = client.run(os.getpid, workers=[busy])[busy]
    os.kill(pid, signal.SIGKILL)
    runner.join(timeout=300)
    assert not runner.is_alive()
    _same(box["collection"], reference)
    (bar,) = _mesh_bars(bars).values()
    assert bar.resets >= 1  # started over when the task ran again on another worker
    assert bar.n == bar.total == load_mesh(mesh).n_vertices and bar.disable


def _cli(*args: object, cwd: Path, stderr=subprocess.PIPE) -> subprocess.CompletedProcess:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-m", "edgelbp", *map(str, args)],
        stdout=subprocess.PIPE, stderr=stderr, text=True, env=env, cwd=cwd, timeout=600,
    )  # fmt: skip


def _errors(text: str) -> list[str]:
    """stderr's lines but the one-time compile notice (a cold Numba cache)."""
    return [line for line in text.splitlines() if "compiling the kernels" not in line]


def test_cli_jobs_above_the_cores_warns_once_and_shows_no_bar_off_a_terminal(meshes, tmp_path):
    cores = os.cpu_count() or 1
    proc = _cli(
        "describe", *meshes[:2], "-o", "a.npz", "-r", "8%", "--jobs", cores + 1, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    (line,) = _errors(proc.stderr)  # the one warning, no bar text
    assert line.startswith(f"edgelbp: warning: --jobs {cores + 1} starts {cores + 1} worker")
    assert f"{cores} cores" in line and "memory" in line and f"--jobs {cores}" in line
    assert proc.stdout.startswith("wrote a.npz") and len(proc.stdout.splitlines()) == 1


def _on_a_terminal(*args: object, cwd: Path) -> tuple[subprocess.CompletedProcess, str]:
    """``edgelbp ARGS`` with stderr on a pseudo-terminal: the process, and what the terminal
    showed."""
    main, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    out: list[bytes] = []

    def read() -> None:
        while True:
            try:
                chunk = os.read(main, 4096)
            except OSError:  # the terminal's other end closed
                return
            if not chunk:
                return
            out.append(chunk)

    reader = threading.Thread(target=read)
    reader.start()
    try:
        proc = _cli(*args, cwd=cwd, stderr=terminal)
    finally:
        os.close(terminal)
        reader.join(timeout=30)
        os.close(main)
    return proc, b"".join(out).decode(errors="replace")


def test_cli_bars_go_to_the_terminal_not_stdout(meshes, tmp_path):
    proc, shown = _on_a_terminal(
        "describe", *meshes[:2], "-o", "a.npz", "-r", "8%", "--jobs", "2", cwd=tmp_path
    )
    assert proc.returncode == 0, shown
    assert "describe" in shown and "mesh" in shown  # the collection's bar
    for path in meshes[:2]:  # and a bar of each mesh's vertices
        assert f"{Path(path).name}:" in shown, shown
    assert "vertex" in shown
    assert proc.stdout.startswith("wrote a.npz") and len(proc.stdout.splitlines()) == 1
    assert "\r" not in proc.stdout and "%" not in proc.stdout


def test_cli_locate_shows_the_rings_and_windows_bars_on_a_terminal(meshes, tmp_path):
    proc, shown = _on_a_terminal(
        "locate", meshes[0], "--query", meshes[1], "-o", "where.ply", "--window", "25%",
        "-r", "8%", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, shown
    assert re.search(r"rings: +100%", shown), shown  # the ring kernel's vertices, both radii
    assert re.search(r"windows: +100%", shown), shown
    assert proc.stdout.startswith("wrote where.ply") and "%|" not in proc.stdout


def _colour_meshset(*subdivs: int) -> pymeshlab.MeshSet:
    """A MeshSet of striped spheres, the last one current."""
    ms = pymeshlab.MeshSet()
    for subdiv in subdivs:
        ms.create_sphere(subdiv=subdiv)
        ms.compute_color_by_function_per_vertex(x=STRIPES, y=STRIPES, z=STRIPES)
    return ms


RADIUS = pymeshlab.PercentageValue(8.0)


def test_filter_bar_reaches_the_vertex_count_when_shown(monkeypatch, capsys):
    monkeypatch.setattr(filters, "PROGRESS_DISABLE", False)  # as on a terminal
    ms = _colour_meshset(3, 4)
    n, small = ms.current_mesh().vertex_number(), ms.mesh(0).vertex_number()
    out = ms.compute_scalar_by_edgelbp_per_vertex(radius=RADIUS, rings=3)
    captured = capsys.readouterr()
    assert out["n_vertices"] == n and captured.out == ""
    assert f"{n}/{n}" in captured.err and "edgeLBP" in captured.err
    assert f"{small}/{small}" not in captured.err  # that mesh was not described
    ms.get_edgelbp_distance_matrix(radius=RADIUS, rings=3)  # each visible mesh
    captured = capsys.readouterr()
    assert f"{n}/{n}" in captured.err and f"{small}/{small}" in captured.err
    assert captured.out == ""


def test_pattern_filter_bars_follow_progress_disable(monkeypatch, capsys):
    # locate's rings and windows bars obey the filters' switch, as compute_codes' bar does.
    monkeypatch.setattr(filters, "PROGRESS_DISABLE", False)  # as on a terminal
    ms = _colour_meshset(3, 4)
    n = ms.current_mesh().vertex_number()
    ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=0, radius=RADIUS, rings=3)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert re.search(r"rings: +100%", captured.err), captured.err
    assert re.search(r"windows: +100%", captured.err), captured.err
    assert f"{2 * n}/{2 * n}" in captured.err  # the rings at the query's two radii
    monkeypatch.setattr(filters, "PROGRESS_DISABLE", True)
    ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=0, radius=RADIUS, rings=3)
    assert capsys.readouterr().err == ""


def test_locate_takes_a_bar_class(bars):
    ms = _colour_meshset(3, 4)
    v, f = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    rgb = ms.current_mesh().vertex_color_matrix()[:, :3]
    sample = ms.mesh(0)
    query = edgelbp.describe(
        sample.vertex_matrix(), sample.face_matrix(), colors=sample.vertex_color_matrix()[:, :3],
        radius=0.3, rings=3,
    )  # fmt: skip
    edgelbp.locate(v, f, query, colors=rgb, radius=0.3, window=0.6, rings=3, progress=bars)
    made = {bar.desc: bar for bar in bars.made}
    assert set(made) == {"rings", "windows"}
    assert made["rings"].n == len(v) and made["windows"].n >= 1
    with pytest.raises(ParameterError, match="progress must be"):
        edgelbp.locate(v, f, query, colors=rgb, radius=0.3, window=0.6, rings=3, progress="yes")


def test_filters_write_nothing_off_a_terminal(capfd):
    ms = _colour_meshset(3, 4)  # mesh 0: a sample of the pattern of mesh 1
    ms.compute_scalar_by_edgelbp_per_vertex(radius=RADIUS, rings=3)
    capfd.readouterr()  # a cold Numba cache says once that it compiles
    ms.compute_scalar_by_edgelbp_per_vertex(radius=RADIUS, rings=3)
    ms.get_edgelbp_distance_matrix(radius=RADIUS, rings=3)
    ms.compute_scalar_by_edgelbp_pattern_distance_per_vertex(query=0, radius=RADIUS, rings=3)
    assert capfd.readouterr() == ("", "")


def test_an_interrupt_terminates_the_pool_workers_instead_of_waiting_for_their_meshes(
    tmp_path, bars, interrupt
):
    # was: Ctrl-C in `describe --jobs 2` waited 43 s for the meshes being described (163K
    # vertices each) before the run stopped; now the workers are terminated at once
    import multiprocessing

    big = [  # 30,000 and 30,300 vertices: several kernel blocks each
        _save(tmp_path / f"big_{i}.ply", "create_torus", hsubdiv=300, vsubdiv=100 + i)
        for i in range(2)
    ]
    workers: list = []

    class Interrupting(bars):
        def update(self, n=1):
            super().update(n)
            if self.desc != "describe" and 0 < self.n < self.total and not workers:
                workers.extend(multiprocessing.active_children())
                os.kill(os.getpid(), signal.SIGUSR1)  # "Ctrl-C" while a worker is mid-mesh

    with pytest.raises(interrupt):
        describe_collection(big, jobs=2, progress=Interrupting, **PARAMETERS)
    pool = [p for p in workers if p.name.startswith("SpawnProcess")]
    assert pool, workers
    for process in pool:
        process.join(timeout=30)
        assert process.exitcode == -signal.SIGTERM, (process, process.exitcode)
    assert not [b for b in bars.made if b.desc != "describe" and not b.disable]  # bars closed


def test_strict_pool_terminates_the_workers_still_describing_at_the_first_failure(tmp_path):
    # was: strict raised only once the other workers had finished their meshes
    import multiprocessing

    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n")  # cut short: fails at once
    big = _save(tmp_path / "big.ply", "create_torus", hsubdiv=300, vsubdiv=100)
    seen: dict = {}
    running = True

    def watch() -> None:  # the pool's worker processes, as they come
        while running:
            for process in multiprocessing.active_children():
                seen[process.pid] = process
            time.sleep(0.02)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        with pytest.raises(EdgeLBPError, match="broken.ply"):
            describe_collection([str(broken), big], jobs=2, progress=False, strict=True)
    finally:
        running = False
        watcher.join()
    pool = [p for p in seen.values() if p.name.startswith("SpawnProcess")]
    assert len(pool) == 2, seen
    for process in pool:
        process.join(timeout=30)
        assert process.exitcode == -signal.SIGTERM, (process, process.exitcode)

"""Describing collections: the process pool and a real Dask LocalCluster (issue 14, item 1).

Every test runs real meshes (PyMeshLab's sample meshes, generated PLY files) through real worker
processes; the reference is always the serial run in this process.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_cli import SAMPLES, edgelbp, write_ply

import edgelbp as lib
from edgelbp.archive import load_descriptor_collection
from edgelbp.batch import DescribeWarning, describe_collection
from edgelbp.synthetic import icosphere, torus

distributed = pytest.importorskip("distributed")  # the 'test' extra installs it

REPO = Path(__file__).resolve().parent.parent
PARAMETERS = {"radius": "8%", "rings": 3, "samples": 8}


def _pattern(vertices: np.ndarray, frequency: float) -> np.ndarray:
    grey = 0.2 + 0.6 * (np.sin(frequency * vertices[:, 0]) * np.cos(frequency * vertices[:, 1]) > 0)
    return np.column_stack([grey, grey, grey])


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> list[str]:
    """Five small real meshes and, third, a truncated PLY."""
    folder = tmp_path_factory.mktemp("meshes")
    paths = []
    for k, frequency in enumerate((3.0, 7.0)):
        v, f = icosphere(3)
        paths.append(write_ply(folder / f"sphere{k}.ply", v, f, _pattern(v, frequency)))
    broken = folder / "broken.ply"
    broken.write_bytes((SAMPLES / "colored_airplane.ply").read_bytes()[:300])
    paths.insert(2, broken)
    v, f = torus(1.0, 0.35, 48, 16)
    paths.append(write_ply(folder / "torus.ply", v, f, _pattern(v, 5.0)))
    shutil.copy(SAMPLES / "colored_airplane.ply", folder / "airplane.ply")
    paths.append(folder / "airplane.ply")
    return [str(p) for p in paths]


@pytest.fixture(scope="module")
def serial(meshes):
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        return describe_collection(meshes, jobs=1, progress=False, **PARAMETERS)


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


def _same(a, b) -> None:
    """Bit-identical descriptors, same files, hashes and failures, in the same order."""
    assert a.files == b.files and a.hashes == b.hashes
    assert [d.parameters for d in a.descriptors] == [d.parameters for d in b.descriptors]
    for x, y in zip(a.descriptors, b.descriptors, strict=True):
        assert x.matrix.tobytes() == y.matrix.tobytes()
    assert a.failed == b.failed
    assert a.parameters == b.parameters


def test_serial_run_records_the_broken_file(serial, meshes):
    assert len(serial) == 4 and serial.files == tuple(m for m in meshes if "broken" not in m)
    assert [f["file"] for f in serial.failed] == [meshes[2]]
    assert "broken.ply" in serial.failed[0]["error"]
    assert serial.parameters["radius"] == "8%" and serial.parameters["rings"] == 3


def test_dask_is_bit_identical_to_serial_in_input_order(client, serial, meshes):
    pids = set(client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids  # two real worker processes
    with pytest.warns(DescribeWarning, match="skipped .*broken.ply"):
        on_dask = lib.describe_collection(meshes, client, progress=False, **PARAMETERS)
    _same(on_dask, serial)


def test_process_pool_is_bit_identical_to_serial(serial, meshes):
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        pooled = describe_collection(meshes, jobs=2, progress=False, **PARAMETERS)
    _same(pooled, serial)


def test_strict_raises_the_first_failure_on_dask(client, meshes):
    with pytest.raises(lib.errors.EdgeLBPError, match="broken.ply"):
        describe_collection(meshes, client, progress=False, strict=True, **PARAMETERS)


def test_killed_worker_is_retried_and_the_run_completes(client, tmp_path):
    # Tasks of a few seconds each, so that the kill lands while they run.
    paths = []
    for k in range(4):
        v, f = torus(1.0, 0.4, 160 + 8 * k, 50)
        paths.append(str(write_ply(tmp_path / f"t{k}.ply", v, f, _pattern(v, 4.0 + k))))
    parameters = {"radius": "10%", "rings": 5, "samples": 15}
    reference = describe_collection(paths, jobs=1, progress=False, **parameters)
    assert not reference.failed

    box: dict = {}

    def run() -> None:
        box["collection"] = describe_collection(paths, client, progress=False, **parameters)

    runner = threading.Thread(target=run)
    runner.start()
    deadline = time.monotonic() + 120
    while not any(client.processing().values()):  # a worker has started a task
        assert time.monotonic() < deadline, "no task started"
        time.sleep(0.05)
    busy = next(w for w, tasks in client.processing().items() if tasks)
    pid = client.run(os.getpid, workers=[busy])[busy]
    os.kill(pid, signal.SIGKILL)
    assert runner.is_alive()  # killed mid-run
    runner.join(timeout=600)
    assert not runner.is_alive()
    assert pid not in client.run(os.getpid).values()  # that worker process is gone
    _same(box["collection"], reference)


def test_describe_on_dask_from_the_command_line(meshes, tmp_path):
    dask_dir, serial_dir = tmp_path / "dask", tmp_path / "serial"
    dask_dir.mkdir(), serial_dir.mkdir()
    proc = edgelbp(
        "describe", *meshes, "-o", "a.npz", "-r", "8%", "--rings", "3",
        "--samples", "8", "--dask", "--jobs", "2", cwd=dask_dir,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "4 descriptors, 1 skipped" in proc.stdout
    assert "broken.ply" in proc.stderr and "Traceback" not in proc.stderr
    # Workers that first import PyMeshLab in their task thread abort at exit on a heap check.
    assert "malloc" not in proc.stderr, proc.stderr
    serial = edgelbp(
        "describe", *meshes, "-o", "a.npz", "-r", "8%", "--rings", "3",
        "--samples", "8", cwd=serial_dir,
    )  # fmt: skip
    assert serial.returncode == 0, serial.stderr
    for name in ("a.npz", "a.json", "a.csv"):  # the same bytes
        assert (dask_dir / name).read_bytes() == (serial_dir / name).read_bytes()


def test_describe_on_an_existing_scheduler(client, meshes, tmp_path):
    proc = edgelbp(
        "describe", meshes[0], meshes[1], "-o", tmp_path / "s.npz", "-r", "8%",
        "--scheduler", client.scheduler.address,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert len(load_descriptor_collection(tmp_path / "s.npz")) == 2


def test_bad_scheduler_address_is_one_line(meshes, tmp_path):
    proc = edgelbp(
        "describe", meshes[0], "-o", tmp_path / "x.npz", "--scheduler", "tcp://127.0.0.1:9"
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("edgelbp: error: cannot reach a Dask scheduler")
    assert not (tmp_path / "x.npz").exists()


def test_without_distributed_the_message_names_the_extra(meshes, tmp_path):
    # A real interpreter in which `distributed` cannot be imported.
    blocker = tmp_path / "block"
    blocker.mkdir()
    (blocker / "distributed.py").write_text("raise ImportError('blocked for the test')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(blocker), str(REPO)])}
    proc = subprocess.run(
        [sys.executable, "-m", "edgelbp", "describe", meshes[0], "-o", tmp_path / "x.npz",
         "--dask"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "edgelbp: error: describing on Dask needs the distributed package: "
        "pip install 'edgelbp[distributed]'"
    )


def test_bad_parameters_are_refused_before_any_file_is_read(meshes):
    for bad, named in (({"rings": 0}, "rings"), ({"radius": "x"}, "radius"), ({"foo": 1}, "foo")):
        with pytest.raises(lib.errors.ParameterError, match=named):
            describe_collection(meshes, jobs=1, progress=False, **bad)

"""edge_lbp from several Python threads at once gives the serial result."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from edgelbp import edge_lbp, mean_edge_length, synthetic

FIELDS = ("values", "transitions", "reason", "start")


def test_two_python_threads_at_once_give_the_serial_result():
    v, f = synthetic.torus(3.0, 1.0, 48, 20)
    rng = np.random.default_rng(0)
    hs = [rng.standard_normal(len(v)), np.round(np.sin(4 * v[:, 0]), 1)]
    radius = 4 * mean_edge_length(v, f)
    serial = [edge_lbp(v, f, h, radius) for h in hs]
    for _ in range(3):
        barrier = threading.Barrier(2)
        out: list = [None, None]
        errors: list = []

        def work(i, barrier=barrier, out=out, errors=errors):
            try:
                barrier.wait()
                out[i] = edge_lbp(v, f, hs[i], radius)
            except BaseException as exc:  # re-raised in the main thread below
                errors.append(exc)

        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors, errors
        for got, want in zip(out, serial, strict=True):
            assert got.n_admissible > 0
            for name in FIELDS:
                assert getattr(got, name).tobytes() == getattr(want, name).tobytes(), name


def test_an_interrupt_stops_the_threads_after_their_block_not_after_the_mesh(interrupt):
    # was: Ctrl-C during edge_lbp on 2 threads waited for every vertex (17.9 s of a 163K-vertex
    # sphere interrupted at 1 s); now each thread finishes its block and takes no other
    import os
    import signal

    import numba

    # 40,960 vertices at 6 edges: 128 blocks, so that on a fast CPU (a Zen 5 did a 10K-vertex
    # mesh at 4 edges in the time the interrupt took to land) the mesh outlasts the interrupt
    v, f = synthetic.torus(3.0, 1.0, 320, 128)
    h = np.sin(5 * v[:, 0]) * np.cos(3 * v[:, 1])
    radius = 6 * mean_edge_length(v, f)
    done: list[int] = []

    def update(n: int) -> None:
        done.append(n)
        if len(done) == 1:  # after the first block: "Ctrl-C", delivered to the main thread
            os.kill(os.getpid(), signal.SIGUSR1)

    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(2)
        with pytest.raises(interrupt):
            edge_lbp(v, f, h, radius, update=update)
    finally:
        numba.set_num_threads(threads)
    assert sum(done) < len(v) // 2, (sum(done), len(v))  # a few blocks, not the mesh

"""edge_lbp from several Python threads at once gives the serial result."""

from __future__ import annotations

import threading

import numpy as np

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

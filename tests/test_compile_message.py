"""The first call on a cold Numba cache says once on stderr that it compiles; a warm one is quiet.

One cold compile, in a subprocess with a fresh NUMBA_CACHE_DIR, on a tiny mesh; then a second
process on the same (now warm) cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = """
from edgelbp import edge_lbp, ring_geometry, synthetic, topology
v, f = synthetic.icosphere(1)
h = v[:, 0].copy()
topology(v, f)
res = edge_lbp(v, f, h, 0.5, rings=2, samples=4)
edge_lbp(v, f, h, 0.5, rings=2, samples=4)
ring_geometry(v, f, h, 0, 0.5, rings=2, samples=4)
print(res.n_admissible)
"""


def _run(cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=900
    )


def test_cold_cache_announces_compile_once_warm_is_silent(tmp_path):
    cold = _run(tmp_path)
    assert cold.returncode == 0, cold.stderr
    lines = [line for line in cold.stderr.splitlines() if line.startswith("edgelbp:")]
    assert lines == [lines[0]] and "compiling the kernels once" in lines[0], cold.stderr
    assert "cached for later runs" in lines[0]
    assert int(cold.stdout) > 0
    warm = _run(tmp_path)
    assert warm.returncode == 0, warm.stderr
    assert "edgelbp:" not in warm.stderr, warm.stderr
    assert warm.stdout == cold.stdout

"""Where a timing was measured: the CPU model (lscpu) and Numba's target CPU and features."""

from __future__ import annotations

import platform
import subprocess


def cpu_model() -> str:
    """The CPU's model name as ``lscpu`` gives it (else the platform's, else 'unknown CPU')."""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        text = ""
    for line in text.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def numba_target() -> str:
    """The CPU Numba compiles for: ``NUMBA_CPU_NAME`` if set, else the host's."""
    import llvmlite.binding as ll
    import numba

    return numba.config.CPU_NAME or ll.get_host_cpu_name()


def machine() -> str:
    """'CPU model; Numba target NAME (features)', printed beside every timing."""
    import llvmlite.binding as ll
    import numba

    wanted = ("sse4.2", "avx", "avx2", "fma", "avx512f")
    features = [f[1:] for f in ll.get_host_cpu_features().flatten().split(",") if f[0] == "+"]
    found = " ".join(f for f in wanted if f in features)
    return (
        f"{cpu_model()}; Numba target {numba_target()} ({found}); {numba.get_num_threads()} threads"
    )

"""Where a timing was measured: the CPU model (lscpu) and Numba's target CPU and features."""

from __future__ import annotations

import subprocess


def machine() -> str:
    """'CPU model; Numba target NAME (features)', printed beside every timing."""
    import llvmlite.binding as ll
    import numba

    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        models = [ln.split(":", 1)[1] for ln in text.splitlines() if ln.startswith("Model name:")]
        cpu = models[0].strip() if models else "unknown CPU"
    except (OSError, subprocess.CalledProcessError):
        cpu = "unknown CPU"
    wanted = ("sse4.2", "avx", "avx2", "fma", "avx512f")
    features = [f[1:] for f in ll.get_host_cpu_features().flatten().split(",") if f[0] == "+"]
    name = numba.config.CPU_NAME or ll.get_host_cpu_name()
    found = " ".join(f for f in wanted if f in features)
    return f"{cpu}; Numba target {name} ({found}); {numba.get_num_threads()} threads"

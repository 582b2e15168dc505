"""Whether the kernels are in Numba's on-disk cache, and one line on stderr when they are not.

The first call on a fresh install compiles the kernels (5-20 s) and would otherwise sit
silent; later runs load them from the cache in about a second and print nothing.
"""

from __future__ import annotations

import sys

# Cold compile of what edge_lbp needs (topology and ring kernels, fresh cache; bench_kernel.py):
# 4.4 s wall on a 2-vCPU AMD EPYC Zen 5 (znver5), 12.4-18 s on a Zen 1 (znver1), about 1.7x
# the Zen 1's on a 2.0 GHz Skylake-SP. Loaded machines take longer.
COLD_COMPILE = "5-20 s, by CPU"
_announced = False


def _is_cached(dispatcher) -> bool:
    if dispatcher.overloads:  # compiled or loaded in this process already
        return True
    try:
        cache = dispatcher._cache
        # The index key is (signature, CPU and Numba target, bytecode hash); any signature
        # will do, the rest must match this machine and this source.
        want = cache._index_key(None, dispatcher.targetctx.codegen())[1:]
        return any(key[1:] == want for key in cache._cache_file._load_index())
    except Exception:  # a Numba without these internals: say nothing rather than guess
        return True


def announce_compile(*dispatchers) -> None:
    """Print once per process that the kernels compile now, if any of these is not cached."""
    global _announced
    if _announced or all(_is_cached(d) for d in dispatchers):
        return
    _announced = True
    print(
        f"edgelbp: compiling the kernels once ({COLD_COMPILE}; cached for later runs)",
        file=sys.stderr,
        flush=True,
    )

"""Every Numba kernel of edgelbp lives in this package; arrays in, arrays out.

The kernels never see Python objects and are called only through typed wrappers that validate
their input (``edgelbp.rings`` for the ring operator). One module per concept:

- ``rings``: the ring operator (region growth, cuts, chaining, start point, sampling).
"""

from __future__ import annotations

import os

import numba

# TBB (if some other package brought it) starts slowly and warns about its version; OpenMP is
# the better default for this workload. A user's NUMBA_THREADING_LAYER(_PRIORITY) still wins.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

"""Every Numba kernel of edgelbp lives in this package; arrays in, arrays out.

The kernels never see Python objects and are called only through typed wrappers that validate
their input (``edgelbp.rings`` for the ring operator, ``edgelbp.mesh`` for topology). One module
per concept:

- ``rings``: the ring operator (region growth, cuts, chaining, start point, sampling);
- ``topology``: face cleaning, unique edges, CSR adjacency, normals, Morton renumbering;
- ``cache``: whether the kernels are in Numba's disk cache (one line on stderr when not).

Threading
---------
Importing edgelbp sets Numba's threading-layer priority to ``omp, workqueue, tbb`` (TBB, when
some other package brought it, starts slowly and warns about its version), unless the user set
``NUMBA_THREADING_LAYER`` or ``NUMBA_THREADING_LAYER_PRIORITY``, which then win. What that means:

- **fork**: GNU OpenMP (what ``omp`` usually is on Linux) is not fork-safe once its threads
  have started, i.e. after the first edge_lbp call: a forked child that runs a parallel kernel
  may hang. Use the ``spawn`` or ``forkserver`` start method for process pools
  (``multiprocessing.get_context("spawn")``); ``edgelbp describe --jobs`` uses ``spawn``.
- **several Python threads**: ``omp`` and ``tbb`` accept parallel kernels launched from several
  Python threads at once. ``workqueue`` (the fallback when no OpenMP runtime loads) does not and
  aborts the process, so ``edge_lbp`` serialises its kernel launches with a lock under that
  layer (and on the very first launch, before the layer is known). Results are the same bit for
  bit whatever the layer and the thread count.
"""

from __future__ import annotations

import os

import numba

# TBB (if some other package brought it) starts slowly and warns about its version; OpenMP is
# the better default for this workload. A user's NUMBA_THREADING_LAYER(_PRIORITY) still wins.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

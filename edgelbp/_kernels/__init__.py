"""Every Numba kernel of edgelbp lives in this package; arrays in, arrays out.

The kernels never see Python objects and are called only through typed wrappers that validate
their input (``edgelbp.rings`` for the ring operator, ``edgelbp.mesh`` for topology). One module
per concept:

- ``rings``: the ring operator (region growth, cuts, chaining, start point, sampling);
- ``topology``: face cleaning, unique edges, CSR adjacency, normals, Morton renumbering;
- ``windows``: walks over geodesic balls (locate's pooling, means over balls, the relief's
  low-pass);
- ``relief``: the relief signal's local fits;
- ``meshlbp``: the meshLBP baseline's ordered facet rings and codes;
- ``cache``: whether the kernels are in Numba's disk cache (one line on stderr when not).

Threading
---------
The ring kernel (``edge_lbp``, ``ring_geometry``) runs without the GIL on
``numba.get_num_threads()`` Python threads that ``edgelbp.rings`` starts and joins within each
call; it does not use Numba's threading layer, so it is fork-safe between calls and can be
called from several Python threads at once. Results are the same bit for bit whatever the
thread count.

The parallel kernels that remain (``windows``, for ``locate``) use Numba's threading layer.
Importing edgelbp sets its priority to ``omp, workqueue, tbb`` (TBB, when some other package
brought it, starts slowly and warns about its version), unless the user set
``NUMBA_THREADING_LAYER`` or ``NUMBA_THREADING_LAYER_PRIORITY``, which then win. GNU OpenMP
(what ``omp`` usually is on Linux) is not fork-safe once its threads have started: a forked
child that runs a parallel kernel may hang, so use the ``spawn`` or ``forkserver`` start method
for process pools (``edgelbp describe --jobs`` uses ``spawn``). ``workqueue`` (the fallback
when no OpenMP runtime loads) aborts the process when parallel kernels are launched from
several Python threads at once.
"""

from __future__ import annotations

import os

import numba

# TBB (if some other package brought it) starts slowly and warns about its version; OpenMP is
# the better default for this workload. A user's NUMBA_THREADING_LAYER(_PRIORITY) still wins.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

"""numba, where it imports: every compiled loop of the engine is optional.

``nb`` is the numba module, or None when it cannot be imported (an older FreeCAD bundle, a
numba built for another numpy); each module with compiled loops keeps its numpy or scipy
path for then.  Compiled code is cached on disk (``cache=True``: next to the module, or in
the user's cache directory when that is read-only), so only the first run on a machine
compiles.
"""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:                                    # optional: numpy and scipy stand in
    import numba as nb
except Exception:                       # ImportError, or a numba/numpy mismatch
    nb = None


#: Work split between threads goes to at most this many (a compiled loop with ``nogil``
#: runs in all of them at once).
MAX_THREADS = 8


def in_threads_plan(count, parallel_from):
    """The shares ``[(start, stop), ...]`` of 0..count :func:`in_threads` runs: one when count
    is below ``parallel_from`` or the machine has one core, else one a core."""
    workers = min(os.cpu_count() or 1, MAX_THREADS)
    if count < parallel_from or workers < 2:
        return [(0, count)]
    cuts = np.linspace(0, count, workers + 1).astype(np.int64)
    return [(int(cuts[k]), int(cuts[k + 1])) for k in range(workers)]


def in_threads(kernel, count, parallel_from):
    """``[kernel(start, stop), ...]`` over 0..count in order: one call when count is below
    ``parallel_from`` or the machine has one core, else one share a core, run in threads."""
    shares = in_threads_plan(count, parallel_from)
    if len(shares) == 1:
        return [kernel(*shares[0])]
    with ThreadPoolExecutor(max_workers=len(shares)) as pool:
        return list(pool.map(lambda share: kernel(*share), shares))


def available():
    """True when the compiled loops can run here (numba imports)."""
    return nb is not None

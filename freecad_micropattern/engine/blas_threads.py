"""numpy's BLAS held to one thread while a run goes on (OpenBLAS, where numpy uses it).

The engine's matrix products are (n, 3) by (3, 3) or (3,): one pass over memory.  OpenBLAS
(numpy's BLAS on Debian 12) shares each between its own threads, which then wait for the next
call spinning on ``sched_yield``: on two cores they took 18 % of the CPU samples of the glass'
refinement (perf) and slowed the threads doing the work.  With one BLAS thread the glass at
0.1 mm through the CLI took 10.0 s of CPU instead of 11.6 s (8.4 s instead of 8.9 s end to
end, four interleaved runs each; make bench's *whole call* has the CLI).  The products are
the same to the bit: OpenBLAS shares out rows, and each is summed alike whoever sums it.

:func:`one_thread` decorates the entry points (``pattern``, the CAD layer's, the command
line's job): the count is set to one on the way in and put back on the way out of the
outermost call, so FreeCAD's other users of numpy keep theirs.  Without OpenBLAS (reference
BLAS on Debian 13 runs in one thread anyway; another platform's numpy bundles its own, which
is not looked for) nothing is done.
"""

import ctypes
import functools
import threading

_lock = threading.Lock()
#: The OpenBLAS library numpy loaded (False: looked for, not there), the depth of the calls
#: inside :func:`one_thread` and the thread count to put back.
_state = {"lib": None, "depth": 0, "saved": 0}


def _openblas():
    """The loaded OpenBLAS as a ctypes library, or None (looked for once, in the shared
    libraries this process has mapped, as numpy loaded them)."""
    if _state["lib"] is None:
        _state["lib"] = False
        try:
            with open("/proc/self/maps") as fh:
                paths = sorted({line.split()[-1] for line in fh
                                if "blas" in line.lower() and ".so" in line})
        except OSError:                  # not Linux
            paths = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
                get, put = lib.openblas_get_num_threads, lib.openblas_set_num_threads
            except (OSError, AttributeError):
                continue
            get.restype, get.argtypes = ctypes.c_int, []
            put.restype, put.argtypes = None, [ctypes.c_int]
            _state["lib"] = lib
            break
    return _state["lib"] or None


def threads():
    """OpenBLAS' thread count now, or None without OpenBLAS."""
    lib = _openblas()
    return None if lib is None else int(lib.openblas_get_num_threads())


def _enter():
    with _lock:
        lib = _openblas()
        if _state["depth"] == 0 and lib is not None:
            _state["saved"] = int(lib.openblas_get_num_threads())
            if _state["saved"] > 1:
                lib.openblas_set_num_threads(1)
        _state["depth"] += 1


def _leave():
    with _lock:
        _state["depth"] -= 1
        lib = _openblas()
        if _state["depth"] == 0 and lib is not None and _state["saved"] > 1:
            lib.openblas_set_num_threads(_state["saved"])


def one_thread(fn):
    """``fn`` run with OpenBLAS held to one thread (see the module docstring)."""
    @functools.wraps(fn)
    def run(*args, **kwargs):
        _enter()
        try:
            return fn(*args, **kwargs)
        finally:
            _leave()
    return run

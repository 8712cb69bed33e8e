"""The child process of a budgeted texture run (started by :mod:`.supervisor`).

``python3 -m freecad_micropattern.cad.texture.worker JOB FD``: JOB is the run as
JSON (file paths and settings, never shapes), FD the write end of a pipe to the
parent.  The child imports FreeCAD, limits its own address space
(``RLIMIT_AS``) to the memory budget, runs :func:`.files.texture_command` with
its files in the parent's staging folders (or, for a solid job of
:mod:`.isolated`, :mod:`.solid_job` on BREP files), and tells the
parent on FD, one JSON object a line: ``{"progress": [fraction, text]}`` while it runs, then one
``{"outcome": KIND, ...}`` (:data:`OUTCOMES`).  It never moves a file into
place; the parent does that, and only after ``"ok"``.

If the parent dies first (its end of the child's stdin closes), the child
removes the staging folders and exits: nothing is left behind.
"""

import json
import os
import shutil
import sys
import threading
import traceback

#: Exit code of each outcome (the parent reads the outcome line; the code is its fallback).
OUTCOMES = {"ok": 0, "internal": 1, "user": 2, "memory": 3, "check": 4}
#: Exit code when the parent went away before the run finished.
EXIT_ORPHANED = 5

#: Words in an exception's text that mean an allocation failed (FreeCAD passes
#: ``std::bad_alloc`` and OCC's ``Standard_OutOfMemory`` on as plain exceptions,
#: and ``dlopen`` fails with "failed to map segment" under RLIMIT_AS).
MEMORY_WORDS = ("bad_alloc", "standard_outofmemory", "out of memory", "cannot allocate memory",
                "failed to map segment")


def is_memory_error(exc):
    """True when ``exc`` (or an exception it was raised from) is an allocation failure."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, MemoryError):
            return True
        text = str(exc).lower()
        if any(word in text for word in MEMORY_WORDS):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def peak_address_space():
    """Bytes: the most address space this process has used (``VmPeak``), or 0 (no /proc)."""
    try:
        with open("/proc/self/status") as fh:
            return next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmPeak:"))
    except (OSError, ValueError, IndexError, StopIteration):
        return 0


def outcome_of(exc, memory_limit=None):
    """The outcome line (a dict) that tells the parent how the run failed with ``exc``.

    An allocation failure is a memory outcome.  So is an unexpected exception,
    a failed check or an unreadable CAD file once the process came near
    ``memory_limit`` (bytes): OpenCASCADE catches some allocation failures
    itself and fails later ("Face has no triangulation", "Error in reading
    STEP").  Errors raised on purpose keep their message unless it says memory.
    """
    from ...engine.errors import CadReadError, MicroPatternError
    from ...engine.budget import near_limit
    from .errors import TextureCheckError

    starved = memory_limit is not None and near_limit(peak_address_space(), memory_limit)
    if is_memory_error(exc) or (starved and (isinstance(exc, CadReadError)
                                             or not isinstance(exc, MicroPatternError))):
        return {"outcome": "memory", "message": "%s: %s" % (type(exc).__name__, exc)}
    if isinstance(exc, TextureCheckError):
        return {"outcome": "check", "message": str(exc)}
    if isinstance(exc, MicroPatternError):
        return {"outcome": "user", "class": type(exc).__name__, "message": str(exc),
                "setting": getattr(exc, "setting", None)}
    return {"outcome": "internal", "type": type(exc).__name__, "message": str(exc),
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}


class _Channel:
    """The pipe to the parent: one JSON object a line, progress thinned to changes."""

    def __init__(self, fd):
        self.stream = os.fdopen(fd, "w", encoding="utf-8", buffering=1)
        self.last = None

    def send(self, message):
        self.stream.write(json.dumps(message) + "\n")

    def progress(self, fraction, text):
        """The ``progress(fraction, text)`` callback of texture_command (whole percents)."""
        key = (int(100 * fraction), str(text))
        if key != self.last:
            self.last = key
            self.send({"progress": [max(0.0, min(1.0, float(fraction))), str(text)]})


def _leave_with_parent(folders):
    """A thread that ends this process, staging folders removed, when the parent is gone.

    The parent holds the write end of our stdin and never writes: end of file
    means it died (killed, or interrupted past its own clean-up).
    """
    def watch():
        try:
            while sys.stdin.buffer.read(4096):
                pass
        except (OSError, ValueError):
            pass
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)
        os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _limit_memory(size):
    """Cap this process's address space at ``size`` bytes (soft and hard: no way back)."""
    try:
        import resource
    except ImportError:         # not on this platform: the time limit still holds
        return
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    if hard != resource.RLIM_INFINITY:
        size = min(size, hard)          # a lower limit set outside (ulimit -v) stays
    resource.setrlimit(resource.RLIMIT_AS, (int(size), int(size)))


#: The signals of a crash in native code.
CRASH_SIGNALS = ("SIGSEGV", "SIGBUS", "SIGFPE", "SIGILL", "SIGABRT")


def die_on_crash():
    """Make a crash in native code end this process at once, its Python stacks on stderr.

    FreeCAD's own handler of SIGSEGV and SIGABRT (installed when FreeCAD is imported) prints
    a backtrace, which allocates memory: a crash inside the allocator (seen: the signal
    arriving while ``realloc`` held its lock) then waits on that lock for ever, and the
    parent heard nothing until its time limit, half an hour by default.  Put back to the
    default action, with :mod:`faulthandler` (which allocates nothing) before it, the crash
    kills the process and the parent says which signal ended it."""
    import faulthandler
    import signal

    for name in CRASH_SIGNALS:
        number = getattr(signal, name, None)
        if number is not None:
            signal.signal(number, signal.SIG_DFL)
    faulthandler.enable(file=sys.stderr, all_threads=True)


def _run(job, channel):
    """Import the CAD layer, set the memory limit, texture; raises what texture_command raises
    (a ``"kind": "solid"`` job: what texture_solid raises, see :mod:`.isolated`)."""
    # FreeCAD first and its crash handler replaced at once (the window in which a crash
    # meets FreeCAD's own is its import); everything the run imports is imported before the
    # limit: the limit is for the work.
    from ..freecad_env import import_freecad

    import_freecad()
    die_on_crash()
    if job.get("kind") == "solid":
        from . import solid, solid_job  # noqa: F401

        _limit_memory(job["memory_limit"])
        solid_job.run_solid_job(job, channel.progress)
        return
    from ...engine.report import report_header  # noqa: F401
    from ...engine.settings import Settings
    from ...engine.writers import write_json  # noqa: F401
    from ..faces import select_faces  # noqa: F401
    from ..loading import load_cad  # noqa: F401
    from ..run import pattern_faces  # noqa: F401
    from . import files

    settings = Settings.from_mapping(job["settings"])
    _limit_memory(job["memory_limit"])
    files.texture_command(job["input"], settings, job["feature"], job["diameter"], job["depth"],
                          job["out"], job["report"], write_to=(job["stage_step"],
                                                               job["stage_report"]),
                          progress=channel.progress, **job["options"])


def main(argv):
    """Run the job ``argv[0]`` (JSON), telling the parent on the pipe ``argv[1]``; exit code."""
    job = json.loads(argv[0])
    channel = _Channel(int(argv[1]))
    _leave_with_parent(job["folders"])
    try:
        _run(job, channel)
        outcome = {"outcome": "ok"}
    except BaseException as exc:  # noqa: BLE001 - every failure goes to the parent as a line
        outcome = outcome_of(exc, job["memory_limit"])
    try:
        channel.send(outcome)
        channel.stream.flush()
    except BaseException:  # noqa: BLE001 - out of memory even now: the exit code tells
        pass
    return OUTCOMES[outcome["outcome"]]


if __name__ == "__main__":
    _code = main(sys.argv[1:])
    sys.stdout.flush()
    sys.stderr.flush()
    # No interpreter teardown: the outcome is sent, and FreeCAD's teardown can hang or crash.
    os._exit(_code)

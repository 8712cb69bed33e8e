"""A texture run in a child process that keeps its budget: :func:`texture_in_child`.

The parent (this module, no FreeCAD needed) makes a private staging folder
(``.micropattern-texture-XXXX``) beside each output, starts
:mod:`.worker` with ``subprocess`` in a session of its own (a new process
group: fork is unsafe with OpenCASCADE's thread pools, and a fresh interpreter
gets its own address-space limit), passes on its progress lines, and waits up
to the time limit.  Only after the child said ``ok`` are the STEP file and the
report moved into place (``os.replace``, atomic); on a timeout, a memory
failure, an error or Ctrl-C the child's whole process group is killed and the
staging folders removed, so every file that was there stays as it was.
"""

import builtins
import json
import os
import select
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from collections import deque

from ...engine.errors import MicroPatternError
from . import errors as texture_errors
from ...engine.budget import (DEFAULT_TIME_LIMIT, NOTHING_WRITTEN, check_memory_limit,
                              check_time_limit, memory_exceeded, near_limit, time_exceeded)
from .worker import OUTCOMES

#: How the staging folders' names start (one per output folder, removed after the run).
STAGING_PREFIX = ".micropattern-texture-"
WORKER = "freecad_micropattern.cad.texture.worker"
#: Seconds between two looks at the child (its lines, its clock, its memory).
POLL = 0.2
#: texture_command's keyword options the child takes (all JSON values).
OPTIONS = ("faces", "fuse", "skip_boundary", "drill_point", "point_angle", "strategy",
           "tile_size")
_PACKAGE_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


class TextureWorkerError(RuntimeError):
    """The child process ended without saying how (a crash): an internal error."""


class _RemoteTraceback(Exception):
    """The child's traceback, as the cause of the exception raised again in the parent."""

    def __str__(self):
        return "\n" + self.args[0]


class _Staging:
    """The private folders beside the outputs that the child writes into."""

    def __init__(self, out, report):
        self.folders = {}               # {output folder: its staging folder}
        try:
            self.step = self._place(out)
            self.report = self._place(report)
        except OSError as exc:
            self.remove()
            raise texture_errors.TextureError("cannot make a staging folder beside %s: %s"
                                              % (out, exc.strerror or exc)) from None

    def _place(self, path):
        folder = os.path.dirname(path)
        if folder not in self.folders:
            self.folders[folder] = tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=folder)
        return os.path.join(self.folders[folder], os.path.basename(path))

    def public(self, text):
        """``text`` with the staged paths named as the final ones."""
        for folder, stage in self.folders.items():
            text = text.replace(stage, folder)
        return text

    @staticmethod
    def commit(staged, final, keep_mode=False):
        """Move ``staged`` onto ``final`` (atomic); ``keep_mode``: keep an existing file's mode."""
        if keep_mode and os.path.exists(final):
            os.chmod(staged, stat.S_IMODE(os.stat(final).st_mode))
        os.replace(staged, final)

    def remove(self):
        for stage in self.folders.values():
            shutil.rmtree(stage, ignore_errors=True)


def child_python():
    """The interpreter for the child: this one, or the plain Python beside an embedding one.

    None when there is none (a FreeCAD build that bundles no ``python``
    program): the caller then runs in-process, without a budget.
    """
    exe = sys.executable or ""
    if os.path.basename(exe).startswith("python"):
        return exe
    # freecadcmd and the FreeCAD GUI embed Python: their sys.executable is FreeCAD itself
    guess = os.path.join(sys.base_exec_prefix, "bin", "python%d.%d" % sys.version_info[:2])
    if os.path.exists(guess):
        return guess
    found = shutil.which("python%d.%d" % sys.version_info[:2])
    return found or None


class _Child:
    """The worker process: started in a session of its own, its lines read from a pipe."""

    def __init__(self, job):
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (_PACKAGE_ROOT, env.get("PYTHONPATH"))
                                            if p)
        python = child_python()
        if python is None:
            raise texture_errors.TextureError("no Python interpreter found to run the texture "
                                              "in a child process")
        read_fd, write_fd = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [python, "-m", WORKER, json.dumps(job), str(write_fd)], stdin=subprocess.PIPE,
                pass_fds=(write_fd,), start_new_session=True, env=env)
        except BaseException:
            os.close(read_fd)
            raise
        finally:
            os.close(write_fd)
        self.fd, self.buffer, self.open = read_fd, b"", True

    def lines(self, timeout):
        """The messages (dicts) that arrive within ``timeout`` s; ``open`` false at the end."""
        if not self.open:
            return []
        ready, _, _ = select.select([self.fd], [], [], timeout)
        if not ready:
            return []
        chunk = os.read(self.fd, 1 << 16)
        if not chunk:
            self.open = False
        self.buffer += chunk
        *lines, self.buffer = self.buffer.split(b"\n")
        return [json.loads(line) for line in lines if line.strip()]

    def stop(self):
        """Kill the child's whole process group and reap the child."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass                        # already gone (its group with it)
        self.proc.wait()

    def close(self):
        self.stop()
        os.close(self.fd)
        self.proc.stdin.close()


class _MemoryWatch:
    """Notices a child stuck against its address-space limit.

    Most code fails cleanly when ``RLIMIT_AS`` refuses an allocation
    (``MemoryError``, ``std::bad_alloc``, ``Standard_OutOfMemory``), but some
    native code retries for ever instead (seen: OpenBLAS's buffer allocator and
    scipy's cKDTree threads): the child then sits within a few MiB of its limit
    and spends its time in the kernel, in failed ``mmap`` calls.  After
    ``window`` seconds of that the run is over.  Reads ``/proc`` (Linux); elsewhere
    it never fires and the time limit still holds.
    """

    def __init__(self, pid, limit, window=3.0):
        self.pid, self.limit, self.window = pid, limit, window
        self.samples = deque()          # (monotonic s, system CPU s) since it came near
        self.near = False               # the last look saw it near its limit
        self.tick = float(os.sysconf("SC_CLK_TCK"))

    def _look(self):
        """(address space bytes, system CPU seconds) of the child, or None."""
        try:
            with open("/proc/%d/status" % self.pid) as fh:
                size = next(int(line.split()[1]) * 1024 for line in fh
                            if line.startswith("VmSize:"))
            with open("/proc/%d/stat" % self.pid) as fh:
                # the fields after "(command)": state is the 3rd field, stime the 15th
                system = int(fh.read().rsplit(")", 1)[1].split()[12]) / self.tick
        except (OSError, IndexError, ValueError, StopIteration):
            return None
        return size, system

    def stuck(self):
        """True when the child has been at its limit, half of it in the kernel, for ``window`` s."""
        seen = self._look()
        self.near = seen is not None and near_limit(seen[0], self.limit)
        if not self.near:
            self.samples.clear()
            return False
        now = time.monotonic()
        self.samples.append((now, seen[1]))
        while now - self.samples[0][0] > self.window:
            self.samples.popleft()
        since, system = self.samples[0]
        return now - since >= self.window - 2 * POLL and seen[1] - system >= 0.5 * (now - since)


def _supervise(child, time_limit, memory_limit, progress, cancel, consequence):
    """Pass progress on and wait for the child's outcome (a dict) within the budget.

    ``cancel()`` is asked at every look (about five times a second; the
    workbench processes its events there) and kills the child when True.
    Returns ``(outcome or None, memory watch)``; raises BudgetExceeded when a
    limit is reached and TextureCancelled when cancelled (the child killed).
    """
    start = time.monotonic()
    watch = _MemoryWatch(child.proc.pid, memory_limit)
    last_step, outcome = None, None
    while child.open:
        for message in child.lines(POLL):
            if "progress" in message:
                fraction, text = message["progress"]
                last_step = "%d %% %s" % (int(100 * fraction), text)
                if progress is not None:
                    progress(fraction, text)
            else:
                outcome = message
        if outcome is not None:
            break
        if cancel is not None and cancel():
            child.stop()
            raise texture_errors.TextureCancelled("texture cancelled; the model was not changed")
        if time.monotonic() - start >= time_limit:
            child.stop()
            raise time_exceeded(time_limit, last_step, memory_limit if watch.near else None,
                                consequence)
        if watch.stuck():
            child.stop()
            raise memory_exceeded(memory_limit, consequence)
    try:
        child.proc.wait(timeout=max(1.0, min(10.0, time_limit - (time.monotonic() - start))))
    except subprocess.TimeoutExpired:
        pass                            # done but not gone: close() kills it
    return outcome, watch


def _user_error(outcome):
    """The MicroPatternError the child raised, made again (its class where it is plain)."""
    from ...engine import errors

    cls = getattr(texture_errors, outcome["class"], None) or getattr(errors, outcome["class"],
                                                                     None)
    if isinstance(cls, type) and issubclass(cls, MicroPatternError):
        try:
            return cls(outcome["message"], setting=outcome["setting"])
        except TypeError:               # a class with other arguments (MeshReadError)
            pass
    return MicroPatternError(outcome["message"], setting=outcome["setting"])


def _internal_error(outcome):
    """The child's unexpected exception again (a builtin class kept), its traceback as the cause."""
    cls, exc = getattr(builtins, outcome["type"], None), None
    if isinstance(cls, type) and issubclass(cls, Exception):
        try:
            exc = cls(outcome["message"])
        except TypeError:
            exc = None
    if exc is None:
        exc = TextureWorkerError("%s: %s" % (outcome["type"], outcome["message"]))
    exc.__cause__ = _RemoteTraceback(outcome["traceback"])
    return exc


def _failure(outcome, code, watch, memory_limit, staging, report_path,
             consequence=NOTHING_WRITTEN):
    """The exception for a child that did not end with ``ok`` (None: it did)."""
    kind = outcome["outcome"] if outcome else None
    if kind == "ok":
        return None
    if kind == "memory" or (kind is None and (code == OUTCOMES["memory"]
                                              or (code < 0 and watch.near))):
        return memory_exceeded(memory_limit, consequence)
    if kind == "user" and "not enough memory" in outcome["message"].lower():
        return memory_exceeded(memory_limit, consequence)   # OCC's words, as a file error
    if kind == "user":
        outcome = dict(outcome, message=staging.public(outcome["message"]))
        return _user_error(outcome)
    if kind == "check":                 # the report says why; it is written as in-process
        with open(staging.report, encoding="utf-8") as fh:
            written = json.load(fh)
        if report_path is None:         # a solid job: the report is the result's own
            return texture_errors.TextureCheckError(outcome["message"], written)
        staging.commit(staging.report, report_path, keep_mode=True)
        return texture_errors.TextureCheckError(staging.public(outcome["message"]),
                                                written.get("result"))
    if kind == "internal":
        return _internal_error(outcome)
    how = ("by signal %s" % signal.Signals(-code).name if code < 0
           else "with exit code %d" % code)
    return TextureWorkerError("the texture's child process ended %s without saying why; %s"
                              % (how, consequence))


def texture_in_child(input_path, settings, feature, diameter, depth, out, report_path,
                     time_limit=DEFAULT_TIME_LIMIT, memory_limit=None, progress=None, **options):
    """:func:`.files.texture_command` in a child process, within a time and memory budget.

    Parameters
    ----------
    input_path, settings, feature, diameter, depth, out, report_path, progress
        As for ``texture_command`` (diameter and depth in mm); ``options`` are its
        other keyword options (:data:`OPTIONS`).
    time_limit : float or str
        Seconds the run may take, child start to outcome (default 1800).
    memory_limit : int, str or None
        Bytes of address space the child may use (``RLIMIT_AS``; a text as
        ``"8G"``), None: 75 % of the physical memory.

    Returns
    -------
    dict
        The report, as ``texture_command`` returns it.

    Raises
    ------
    BudgetExceeded
        The run took longer or needed more memory than allowed; nothing was written.
    MicroPatternError
        What ``texture_command`` raises on purpose (bad settings, files), its message kept.
    TextureCheckError
        As from ``texture_command``: the failed report is written, the STEP file not.
    """
    time_limit = check_time_limit(time_limit)
    memory_limit = check_memory_limit(memory_limit)
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise TypeError("texture_in_child() got unexpected options %s" % ", ".join(unknown))
    out, report_path = os.path.abspath(out), os.path.abspath(report_path)
    staging = _Staging(out, report_path)
    try:
        run_child({"input": os.path.abspath(input_path), "settings": settings.as_dict(),
                   "feature": feature, "diameter": diameter, "depth": depth, "out": out,
                   "report": report_path, "stage_step": staging.step,
                   "stage_report": staging.report, "options": options,
                   "memory_limit": memory_limit, "folders": list(staging.folders.values())},
                  staging, time_limit, memory_limit, progress, report_path=report_path)
        with open(staging.report, encoding="utf-8") as fh:
            report = json.load(fh)
        staging.commit(staging.step, out)
        staging.commit(staging.report, report_path, keep_mode=True)
        return report
    finally:
        staging.remove()


def run_child(job, staging, time_limit, memory_limit, progress=None, cancel=None,
              report_path=None, consequence=NOTHING_WRITTEN):
    """Run the worker on ``job`` (a JSON-able dict) within the budget; returns when it said ok.

    ``staging`` names the child's files (``.report``, ``.public(text)``);
    ``report_path`` the final report of a file job (None: a solid job, whose
    failed-check report stays in ``staging``); ``consequence`` what the
    messages of a stopped run say is left.  Raises what :func:`_failure`
    makes of any other end, BudgetExceeded or TextureCancelled; the child's
    process group is gone when this returns or raises.
    """
    child = _Child(job)
    try:
        outcome, watch = _supervise(child, time_limit, memory_limit, progress, cancel,
                                    consequence)
        child.stop()
        error = _failure(outcome, child.proc.returncode, watch, memory_limit, staging,
                         report_path, consequence)
        if error is not None:
            raise error
    finally:
        child.close()

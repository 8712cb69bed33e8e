"""The temporary files of atomic writes: their names, whether a run still writes one, and
removing those a killed run left.

A temporary is ``.NAME.pid<pid>.XXXX.tmp`` beside NAME (hidden, recognisable).  Its writer
holds an exclusive ``flock`` on it from creation until it is renamed into place
(:func:`hold`), so another run knows it is in use whatever process numbering it sees: in a
container or a ``chroot`` with its own PID namespace every run can be pid 9, and a dead
run's pid may be a live process of another namespace.  A temporary nobody holds is left by a
killed run when its pid is gone here, or when it is older than :data:`UNHELD_GRACE` (a
writer takes the lock a moment after creating the file; a temporary of a version without
locks is written in seconds).  Where ``fcntl`` is missing (Windows) or the file system takes
no locks, the pid alone decides, as before.
"""

import os
import time

try:
    import fcntl
except ImportError:               # pragma: no cover - not on Linux
    fcntl = None

#: Seconds after which a temporary nobody holds is stale even if a process has its pid.
UNHELD_GRACE = 10.0


def temporary_prefix(path):
    """How the temporary files of ``path`` start: ``.NAME.pid<this process>.``."""
    return ".%s.pid%d." % (os.path.basename(path), os.getpid())


def hold(fd):
    """Lock the temporary open as ``fd`` for this run: a duplicate descriptor carrying the
    lock, to close (:func:`release`) once the file is renamed or removed; None where locks
    are unavailable.  (The lock belongs to the open file, so it outlives closing ``fd``.)"""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return os.dup(fd)
    except OSError:
        return None


def make_temporary(path, folder, suffix=".tmp"):
    """``(fd, name, lock)``: a new temporary of ``path`` in ``folder``, open and held
    (:func:`hold`).  A cleaner of another PID namespace may remove it in the moment before
    it is held; a temporary found removed once held is made again.  Raises OSError."""
    import tempfile

    for attempt in range(3):
        fd, name = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=suffix, dir=folder)
        lock = hold(fd)
        if lock is None or os.fstat(fd).st_nlink > 0 or attempt == 2:
            return fd, name, lock           # (removed thrice: its rename will fail, by name)
        release(lock)
        os.close(fd)


def release(lock):
    """Let go of what :func:`hold` returned."""
    if lock is not None:
        try:
            os.close(lock)
        except OSError:
            pass


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True                     # someone else's process: leave its files alone
    return True


def _held(path):
    """True when a run holds the temporary ``path``; False when nobody does; None when it
    cannot be told (no locks here, or the file cannot be opened)."""
    if fcntl is None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return None
    finally:
        os.close(fd)                    # (our own lock, if taken, goes with it)
    return False


def _stale(path, pid):
    held = _held(path)
    if held is None:
        return not _alive(pid)
    if held:
        return False
    try:
        age = time.time() - os.stat(path).st_mtime
    except OSError:
        return False
    return not _alive(pid) or age > UNHELD_GRACE


def remove_stale_temporaries(path, folder):
    """Remove the temporaries of ``path`` (in ``folder``) that killed runs left; how many.

    A run killed with ``kill -9`` (or a power cut) during a large write leaves
    ``.NAME.pid<pid>.XXXX.tmp`` beside NAME; the next run writing NAME clears it.
    """
    head = "." + os.path.basename(path) + ".pid"
    removed = 0
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    for entry in names:
        if not (entry.startswith(head) and entry.endswith((".tmp", ".tmp.step"))):
            continue
        pid = entry[len(head):].split(".", 1)[0]
        full = os.path.join(folder, entry)
        if not pid.isdigit() or not _stale(full, int(pid)):
            continue
        try:
            os.unlink(full)
            removed += 1
        except OSError:
            pass
    return removed

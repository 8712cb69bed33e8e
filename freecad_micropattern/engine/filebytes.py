"""Loading a mesh file's bytes, and the guard every parser runs under.

Shared by :mod:`.readers` (format detection) and the parsers :mod:`.stl` and
:mod:`.vrml`; it imports neither, so the parsers never import the reader.
"""

import os
import stat

from .errors import MeshReadError

#: Files larger than this (bytes) are refused before they are read.
MAX_FILE_BYTES = 1 << 30


def load_bytes(path):
    """Return the whole content of ``path`` as ``bytes``.

    Refuses, with a :class:`MeshReadError`, a missing file, a directory or
    other non-regular file, an unreadable file, an empty file and a file
    larger than :data:`MAX_FILE_BYTES`.
    """
    try:
        name = os.fspath(path)
    except TypeError:
        raise MeshReadError(repr(path), "not a file path") from None
    limit = MAX_FILE_BYTES
    try:
        info = os.stat(name)
    except FileNotFoundError:
        raise MeshReadError(name, "file not found") from None
    except (OSError, ValueError) as exc:
        raise MeshReadError(name, "cannot access the file: %s" % _reason(exc)) from None
    if stat.S_ISDIR(info.st_mode):
        raise MeshReadError(name, "is a directory, not a mesh file")
    if not stat.S_ISREG(info.st_mode):
        raise MeshReadError(name, "is not a regular file (a device, pipe or socket)")
    if info.st_size > limit:
        raise MeshReadError(name, "file is too large to be read as a mesh: %d bytes, "
                                  "the limit is %d bytes" % (info.st_size, limit))
    try:
        with open(name, "rb") as handle:
            # read(n) allocates n bytes up front, so ask for the stated size;
            # a file that is longer than stat said is read on in 1 MB steps.
            chunks = [handle.read(info.st_size + 1)]
            total = len(chunks[0])
            while chunks[-1] and total > info.st_size and total <= limit:
                chunks.append(handle.read(1 << 20))
                total += len(chunks[-1])
            data = b"".join(chunks)
    except OSError as exc:
        raise MeshReadError(name, "cannot read the file: %s" % _reason(exc)) from None
    if len(data) > limit:
        raise MeshReadError(name, "file is too large to be read as a mesh: more than "
                                  "%d bytes" % limit)
    if not data:
        raise MeshReadError(name, "file is empty (0 bytes)")
    return data


def guarded(source, what, parse, data):
    """Call ``parse(data, source)``; turn any unexpected exception into MeshReadError.

    A reader raises specific :class:`MeshReadError` s itself; anything else
    escaping from deep inside numpy or the parser (a bug, or memory running
    out) still reaches the caller as a ``MeshReadError`` marked "internal",
    never as a bare traceback and never with a partial mesh.
    """
    try:
        return parse(data, source)
    except MeshReadError:
        raise
    except MemoryError:
        raise MeshReadError(source, "not enough memory to read this %s file" % what) from None
    except RecursionError:
        raise MeshReadError(source, "%s file is nested too deeply to be read" % what) from None
    except Exception as exc:  # noqa: BLE001 - the whole point is to catch everything
        raise MeshReadError(source, "internal error while reading the %s file (%s: %s); "
                                    "the file is probably malformed"
                            % (what, type(exc).__name__, exc)) from exc


def _reason(exc):
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__

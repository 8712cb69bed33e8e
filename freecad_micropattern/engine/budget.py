"""The budget of a texture run: its time and memory limits, read, checked and reported.

OpenCASCADE's Booleans can run unbounded (issues 12 and 14: conical dimples on a
cylinder take 110 s for 200 features on OCC 7.8 where 0.20.2 takes 3 s;
overlapping features ran for more than 15 minutes; memory grew to 12 GB).  The
command line's ``texture`` therefore runs in a child process
(``cad.texture.supervisor`` and ``cad.texture.worker``) that is stopped when it
exceeds either limit; then nothing is written.  This module holds the limits
themselves and the error that says one was exceeded: pure Python, so the command
line reads and checks ``--time-limit`` and ``--memory-limit`` (and prints its
``--help``) without the CAD layer.
"""

import math
import os

from .errors import MicroPatternError

#: Seconds a texture run may take, by default (half an hour).
DEFAULT_TIME_LIMIT = 1800.0

#: Share of the machine's physical memory a texture run may use, by default.
DEFAULT_MEMORY_SHARE = 0.75

_MIB = 1 << 20
#: {suffix: factor}: binary sizes as 8G, 8GB and 8GiB alike; times in s, min or h.
_SIZE_UNITS = {letter + tail: 1 << (10 * power)
               for power, letter in enumerate("kmgt", 1) for tail in ("", "b", "ib")}
_TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0}


class BudgetExceeded(MicroPatternError):
    """A texture run took longer or needed more memory than its budget allows.

    ``limit`` is ``"time_limit"`` or ``"memory_limit"`` (also its ``setting``);
    nothing was written when this is raised.
    """

    def __init__(self, message, limit):
        super().__init__(message, setting=limit)
        self.limit = limit


def default_memory_limit():
    """Bytes: 75 % of the machine's physical memory (4 GiB where it cannot be read)."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        total = 0
    if total <= 0:
        return 4 << 30
    return int(total * DEFAULT_MEMORY_SHARE)


def _number(raw, units, default_unit):
    """The value of a number with an optional unit suffix from ``units`` ({suffix: factor}).

    Raises ValueError for text that is no number (NaN and infinities are numbers here).
    """
    text = raw.strip().lower()
    for suffix in sorted(units, key=len, reverse=True):
        if text.endswith(suffix) and len(text) > len(suffix):
            return float(text[:-len(suffix)].strip()) * units[suffix]
    return float(text) * units[default_unit]


def _positive(text, units, default_unit, minimum, expected):
    """:func:`_number` of ``text`` when finite and at least ``minimum``, else ValueError."""
    try:
        value = _number(str(text), units, default_unit)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value >= minimum and value > 0):
        raise ValueError("expected %s, got %r" % (expected, text))
    return value


def parse_seconds(text):
    """Seconds from ``"1800"``, ``"90s"``, ``"30min"`` or ``"2h"``: finite and > 0.

    Raises
    ------
    ValueError
        Anything else, with a message saying what is expected.
    """
    return _positive(text, _TIME_UNITS, "s", 0.0,
                     "a time > 0 in seconds (e.g. 1800, 90s, 30min or 2h)")


#: The smallest memory limit accepted (bytes): less and a FreeCAD child cannot even start,
#: so the run would stop at once with a confusing "more than 0 MiB".
MIN_MEMORY_LIMIT = 64 << 20


def parse_size(text):
    """Bytes from ``"8G"``, ``"8GiB"``, ``"512M"``, ``"2048k"`` or plain MiB (``"300"``).

    The units are binary (``1G`` = 1024 MiB); the size must be finite and at least
    :data:`MIN_MEMORY_LIMIT`.

    Raises
    ------
    ValueError
        Anything else, with a message saying what is expected.
    """
    return int(_positive(text, _SIZE_UNITS, "m", MIN_MEMORY_LIMIT,
                         "a size of at least 64M (FreeCAD needs that much to start) such as "
                         "8G, 512M or a number of MiB"))


def format_size(size):
    """``8 GiB``, ``300 MiB``, ``1.5 GiB``: a byte count as the messages give it."""
    if size >= 1 << 30:
        return "%g GiB" % round(size / float(1 << 30), 2)
    return "%g MiB" % round(size / float(_MIB), 1)


def check_time_limit(value):
    """Seconds (float) of a time limit given as a number or a text (:func:`parse_seconds`).

    Raises
    ------
    MicroPatternError
        With ``setting="time_limit"``, for a value that is not finite and > 0.
    """
    try:
        if isinstance(value, bool):
            raise ValueError("expected a number of seconds, got %r" % (value,))
        return parse_seconds(value)
    except ValueError as exc:
        raise MicroPatternError("time_limit: %s" % exc, setting="time_limit") from None


def check_memory_limit(value):
    """Bytes (int) of a memory limit: None (the default), a byte count or a text size.

    A number is a count of bytes (the Python API); a text is read by
    :func:`parse_size` (plain numbers there are MiB, as on the command line).

    Raises
    ------
    MicroPatternError
        With ``setting="memory_limit"``, for a size that is not finite and > 0.
    """
    if value is None:
        return default_memory_limit()
    try:
        if isinstance(value, bool):
            raise ValueError("expected a size, got %r" % (value,))
        if isinstance(value, (int, float)):
            if not (math.isfinite(value) and value >= MIN_MEMORY_LIMIT):
                raise ValueError("expected a size of at least %d bytes (64 MiB: FreeCAD "
                                 "needs that much to start), got %r" % (MIN_MEMORY_LIMIT, value))
            return int(value)
        return parse_size(value)
    except ValueError as exc:
        raise MicroPatternError("memory_limit: %s" % exc, setting="memory_limit") from None


def near_limit(size, limit):
    """True when ``size`` bytes of address space is within reach of ``limit``.

    Within 256 MiB or an eighth of the limit, whichever is more: allocations of
    that order (OpenBLAS's 128 MiB buffers, glibc's 64 MiB arenas) can fail there.
    """
    return size >= limit - max(256 << 20, limit // 8)


#: What a stopped run leaves, by default (the command line's files).
NOTHING_WRITTEN = "nothing was written"


def time_exceeded(seconds, last_step=None, memory_full=None, consequence=NOTHING_WRITTEN):
    """The :class:`BudgetExceeded` of a run stopped after ``seconds`` (its time limit).

    ``last_step`` is the child's last progress text, ``memory_full`` its memory
    limit in bytes when it was stopped with its memory at that limit (else None),
    ``consequence`` what the message says is left (``"nothing was written"``).
    """
    text = "texture stopped after %g s (time limit): " % round(seconds, 1)
    if last_step:
        text += "the texture did not finish (last step: %s)" % last_step
    else:
        text += "the texture did not finish"
    if memory_full:
        text += ", its memory at the limit of %s" % format_size(memory_full)
    return BudgetExceeded(text + "; " + consequence, "time_limit")


def memory_exceeded(limit, consequence=NOTHING_WRITTEN):
    """The :class:`BudgetExceeded` of a run that needed more than ``limit`` bytes."""
    return BudgetExceeded("texture stopped: it needed more than %s of memory (memory limit); "
                          "%s" % (format_size(limit), consequence), "memory_limit")

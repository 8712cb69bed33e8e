"""Output files: the machine CSV and JSON reports, written atomically.

Every writer goes through :func:`atomic_write`: the content goes into a
temporary file in the destination folder, which then replaces the
destination in one ``os.replace``.  A failure at any point removes the
temporary file and leaves an existing destination untouched.

Numbers in the CSV are fixed-point with 10 decimals and trailing zeros
stripped (``0.35``, ``25``, ``-12.3456789012``): exact to 5e-11 mm (or deg),
readable, and formatted by a vectorised numpy encoder (1-2 s of CPU per
million 11-column rows, against about 4 s for ``%.15g`` formatting).
Values of 1e8 or more, and non-finite values, fall back to Python's ``repr``.
"""

import contextlib
import io
import json
import math
import os
import stat
import tempfile
import threading
from typing import Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from . import temp_files
from .errors import MicroPatternError
from .machine_report import CSV_COLUMNS

#: A file path as the writers take it.
PathLike = Union[str, "os.PathLike[str]"]

#: Rows encoded per block: small blocks keep the temporaries in cache.
_BLOCK_ROWS = 4096
#: |value| from which the fixed-point encoder hands over to repr().
_FIXED_LIMIT = 1e8
#: Tables of at least this many rows are encoded by the compiled loop where numba is
#: (:mod:`.fixed_text`: the same bytes; 1.2 M rows of 11 columns 1.9 s -> 0.95 s, measured
#: once, not in make bench; 0.25 s since, see :func:`write_rows`).
COMPILED_FROM_ROWS = 20_000


# ---------------------------------------------------------------- atomic files

def _folder_of(path):
    return os.path.dirname(os.path.abspath(os.fspath(path))) or os.sep


def check_writable(path):
    """Raise :class:`MicroPatternError` unless ``path`` can be written.

    Checks that the folder exists, is a folder, accepts a new file (a real
    probe file is created and removed: permission bits say little when
    running as root, or on /proc), and that ``path`` is not a folder or a
    device.  Returns the absolute path.
    """
    try:
        name = os.path.abspath(os.fspath(path))
    except TypeError:
        raise MicroPatternError("not a file path: %r" % (path,)) from None
    folder = _folder_of(name)
    if not os.path.exists(folder):
        # Say which part is wrong: a missing folder or a file used as one.
        probe = folder
        while probe and not os.path.exists(probe):
            parent = os.path.dirname(probe)
            if parent == probe:
                break
            probe = parent
        if probe and os.path.exists(probe) and not os.path.isdir(probe):
            raise MicroPatternError("cannot write %s: %s is a file, not a folder" % (name, probe))
        raise MicroPatternError("cannot write %s: the folder %s does not exist" % (name, folder))
    if not os.path.isdir(folder):
        raise MicroPatternError("cannot write %s: %s is not a folder" % (name, folder))
    if os.path.lexists(name):
        st = os.stat(name) if os.path.exists(name) else os.lstat(name)
        if stat.S_ISDIR(st.st_mode):
            raise MicroPatternError("cannot write %s: it is a folder" % name)
        if not stat.S_ISREG(st.st_mode):
            raise MicroPatternError("cannot write %s: it exists and is not a regular file" % name)
    try:
        fd, probe = tempfile.mkstemp(prefix=".micropattern-", suffix=".probe", dir=folder)
    except OSError as exc:
        raise MicroPatternError("cannot write %s: new files cannot be created in the folder %s "
                                "(%s)" % (name, folder, exc.strerror or exc)) from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return name


def _final_mode(name):
    """Permission bits the finished file should get (mkstemp makes 0600)."""
    try:
        return stat.S_IMODE(os.stat(name).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def remove_stale_temporaries(path):
    """Remove the temporaries of ``path`` that killed runs left (:mod:`.temp_files`); how
    many."""
    return temp_files.remove_stale_temporaries(path, _folder_of(path))


_PENDING = threading.local()


@contextlib.contextmanager
def transaction():
    """Write several files as one: inside, :func:`atomic_write` leaves every file in its
    temporary; they are renamed into place, in order, only when the block ends without an
    exception (on one, every temporary is removed and every old file stays).

    A full disk while the last file is written therefore leaves the earlier set whole,
    not a new CSV beside an old report.  Nested transactions join the outer one.
    """
    outer = getattr(_PENDING, "files", None)
    if outer is not None:
        yield
        return
    _PENDING.files = files = []
    try:
        yield
    except BaseException:
        _PENDING.files = None
        for tmp, _, lock in files:
            _discard(tmp, lock)
        raise
    _PENDING.files = None
    for i, (tmp, name, lock) in enumerate(files):
        try:
            os.replace(tmp, name)
            temp_files.release(lock)
        except OSError as exc:
            for rest, _, held in files[i:]:
                _discard(rest, held)
            raise MicroPatternError("cannot write %s: %s" % (name, exc.strerror or exc)) \
                from exc


def _discard(tmp, lock):
    """Remove a temporary and let go of its lock."""
    try:
        os.unlink(tmp)
    except OSError:
        pass
    temp_files.release(lock)


def atomic_write(path, write_fn, mode="w"):
    """Write ``path`` through ``write_fn(handle)`` without ever leaving it half-written.

    mode: "w" (text, UTF-8, newlines as written) or "wb".  The handle is a
    temporary file in the same folder; after ``write_fn`` returns it is
    flushed, synced and renamed over ``path``.  On any exception the
    temporary file is removed, ``path`` keeps its old content, and the
    exception propagates (an ``OSError`` becomes :class:`MicroPatternError`).
    Returns the absolute path written.
    """
    if mode not in ("w", "wb"):
        raise ValueError("mode must be 'w' or 'wb', got %r" % (mode,))
    name = check_writable(path)
    folder = _folder_of(name)
    remove_stale_temporaries(name)
    try:
        # held until renamed: another run sees it is in use (:mod:`.temp_files`)
        fd, tmp, lock = temp_files.make_temporary(name, folder)
    except OSError as exc:
        raise MicroPatternError("cannot write %s: %s" % (name, exc.strerror or exc)) from None
    try:
        if mode == "w":
            handle = os.fdopen(fd, "w", encoding="utf-8", newline="")
        else:
            handle = os.fdopen(fd, "wb")
        with handle:
            write_fn(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _final_mode(name))
        pending = getattr(_PENDING, "files", None)
        if pending is None:
            os.replace(tmp, name)
            temp_files.release(lock)
        else:
            pending.append((tmp, name, lock))   # renamed when the transaction ends
    except BaseException as exc:
        _discard(tmp, lock)
        if isinstance(exc, OSError):
            raise MicroPatternError("cannot write %s: %s" % (name, exc.strerror or exc)) from exc
        raise
    return name


# ---------------------------------------------------------------- number encoding

def _table(fn):
    return np.frombuffer(b"".join(fn(i) for i in range(10000)), dtype="<u4").copy()


# Four digits per uint32 word; NUL bytes are padding removed at the end.
_D4 = _table(lambda i: b"%04d" % i)                                   # "0042"
_D4_TRAIL = _table(lambda i: (b"%04d" % i).rstrip(b"0").ljust(4, b"\0"))  # "4200" -> "42"
_D4_LEAD = _table(lambda i: (b"%d" % i).rjust(4, b"\0"))               # "42", and "0" for 0


def _word(text):
    return np.frombuffer(text.ljust(4, b"\0"), dtype="<u4")[0]


_DOT, _COMMA, _NEWLINE, _MINUS = _word(b"."), _word(b","), _word(b"\n"), _word(b"-")


def _encode_fixed(block):
    """CSV bytes of a (n, k) float64 block, every |value| < 1e8 and finite.

    Each value is rounded to 10 decimals and laid out in 8 uint32 words
    (sign, 8 integer digits, point, 12 fraction digits, separator) with
    leading and trailing zeros as NUL bytes, which ``bytes.translate`` drops.
    """
    n, k = block.shape
    v = np.rint(block * 1e10)
    a = np.abs(v).astype(np.int64)
    ip, fp = np.divmod(a, 10 ** 10)
    w = np.empty((n, k, 8), dtype="<u4")
    w[..., 0] = np.where(v < 0, _MINUS, 0)
    hi, lo = np.divmod(ip, 10000)
    hz = hi == 0
    w[..., 1] = np.where(hz, 0, _D4_LEAD[hi])
    w[..., 2] = np.where(hz, _D4_LEAD[lo], _D4[lo])
    f1, rest = np.divmod(fp, 10 ** 6)            # 4 digits, then 6 (padded to 8)
    f2, f3 = np.divmod(rest * 100, 10000)
    n1, n2, n3 = f1 != 0, f2 != 0, f3 != 0
    w[..., 6] = np.where(n3, _D4_TRAIL[f3], 0)
    w[..., 5] = np.where(n3, _D4[f2], np.where(n2, _D4_TRAIL[f2], 0))
    later = n3 | n2
    w[..., 4] = np.where(later, _D4[f1], np.where(n1, _D4_TRAIL[f1], 0))
    w[..., 3] = np.where(later | n1, _DOT, 0)
    w[..., 7] = _COMMA
    w[:, -1, 7] = _NEWLINE
    return w.tobytes().translate(None, b"\0")


def _encode_slow(block):
    lines = []
    for row in block.tolist():
        lines.append(",".join(_number_text(x) for x in row))
    return ("\n".join(lines) + "\n").encode("ascii") if lines else b""


def _number_text(x):
    if math.isfinite(x) and abs(x) < _FIXED_LIMIT:
        text = ("%.10f" % x).rstrip("0").rstrip(".")
        return "0" if text in ("-0", "") else text
    return repr(x)


def encode_rows(values):
    """CSV bytes (comma-separated, '\\n'-terminated) of an (n, k) float array."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError("expected an (n, k) array, got shape %s" % (values.shape,))
    if len(values) >= COMPILED_FROM_ROWS and _compiled_text() and _fixed(values):
        from . import fixed_text

        return fixed_text.encode(values)           # the same bytes, faster
    out = []
    for start in range(0, len(values), _BLOCK_ROWS):
        block = values[start:start + _BLOCK_ROWS]
        if _fixed(block):
            out.append(_encode_fixed(block))
        else:
            out.append(_encode_slow(block))
    return b"".join(out)


def write_rows(handle, table):
    """Write the CSV text of ``table`` (n, k) float64 to the binary ``handle``, block by
    block (:func:`encode_rows`'s bytes); a large table's blocks encoded by the compiled loop
    into buffers kept for the whole table and written from them (1.2 M rows of 11 columns
    encoded in 0.25 s, written to a file in 0.37 s; measured once, not in make bench)."""
    buffers = []
    compiled = len(table) >= COMPILED_FROM_ROWS and _compiled_text()
    for start in range(0, len(table), 16 * _BLOCK_ROWS):
        block = table[start:start + 16 * _BLOCK_ROWS]
        if compiled and _fixed(block):
            from . import fixed_text

            for piece in fixed_text.encode_pieces(block, buffers):
                handle.write(piece)
        else:
            handle.write(encode_rows(block))


def _compiled_text():
    """True when the compiled encoder can run (numba is imported only for a large table)."""
    from . import fixed_text

    return fixed_text.available()


def _fixed(block):
    """True when every value of ``block`` can be written fixed-point (finite, below 1e8;
    False for nan and inf)."""
    return bool(np.all(np.abs(block) < _FIXED_LIMIT))


# ---------------------------------------------------------------- machine CSV

def machine_table(machine_xyz, b_deg, a_deg, points, normals, extra_columns=None):
    """Column names and (N, 11 + e) float64 values of the machine CSV."""
    cols = [np.asarray(machine_xyz, dtype=np.float64).reshape(-1, 3),
            np.asarray(b_deg, dtype=np.float64).reshape(-1, 1),
            np.asarray(a_deg, dtype=np.float64).reshape(-1, 1),
            np.asarray(points, dtype=np.float64).reshape(-1, 3),
            np.asarray(normals, dtype=np.float64).reshape(-1, 3)]
    names = list(CSV_COLUMNS)
    for key, value in (extra_columns or {}).items():
        cols.append(np.asarray(value, dtype=np.float64).reshape(-1, 1))
        names.append(str(key))
    lengths = {len(c) for c in cols}
    if len(lengths) != 1:
        raise MicroPatternError("machine CSV columns differ in length: %s"
                                % ", ".join("%s=%d" % (nm, len(c)) for nm, c in
                                            zip(["machine_xyz", "b_deg", "a_deg", "points",
                                                 "normals"] + names[11:], cols)))
    return names, np.hstack(cols)


def write_machine_csv(path: PathLike, machine_xyz: ArrayLike, b_deg: ArrayLike,
                      a_deg: ArrayLike, points: ArrayLike, normals: ArrayLike,
                      header: bool = True, extra_columns: Optional[dict] = None) -> str:
    """Write the machine CSV of thesis appendix D (atomically).

    Parameters
    ----------
    path : str or os.PathLike
    machine_xyz : (N, 3) float64, mm
    b_deg, a_deg : (N,) float64, degrees
    points : (N, 3) float64, mm
    normals : (N, 3) float64, unit vectors
    header : bool
        Write the column-name row (False gives the thesis' bare layout).
    extra_columns : dict or None
        {name: (N,) numbers} appended after the 11 columns, in order.

    Returns
    -------
    str
        The absolute path of the CSV (ASCII, ``\\n`` line ends).

    Raises
    ------
    MicroPatternError
        Mismatched shapes, or a path that cannot be written.
    """
    names, table = machine_table(machine_xyz, b_deg, a_deg, points, normals, extra_columns)

    def write(handle):
        if header:
            handle.write((",".join(names) + "\n").encode("ascii"))
        write_rows(handle, table)

    return atomic_write(path, write, mode="wb")


def read_machine_csv(path):
    """Read a machine CSV back: (column names, (N, k) float64 values).

    A file without a header row gets the standard names (and ``col12``... for
    extra columns).
    """
    with open(path, "r", encoding="utf-8") as handle:
        text = handle.read()
    lines = text.splitlines()
    names = None
    if lines and lines[0][:1].isalpha():
        names = [c.strip() for c in lines[0].split(",")]
        lines = lines[1:]
    lines = [ln for ln in lines if ln.strip()]
    if lines:
        data = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2)
    else:
        data = np.zeros((0, len(names) if names else len(CSV_COLUMNS)))
    if names is None:
        names = list(CSV_COLUMNS) + ["col%d" % (i + 1) for i in range(len(CSV_COLUMNS),
                                                                       data.shape[1])]
    return names, data


# ---------------------------------------------------------------- JSON

def to_jsonable(obj):
    """A copy of ``obj`` that ``json`` can write: numpy scalars and arrays to
    Python numbers and lists, tuples and sets to lists, paths to strings,
    NaN and infinities to None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def write_json(path: PathLike, obj, indent: int = 2) -> str:
    """Write ``obj`` as JSON (atomically, UTF-8, numpy types converted).

    Parameters
    ----------
    path : str or os.PathLike
    obj : JSON-like data (dicts, lists, numbers, numpy arrays and scalars)
    indent : int

    Returns
    -------
    str
        The absolute path of the JSON file (ending in a newline).

    Raises
    ------
    MicroPatternError
        A path that cannot be written.
    ValueError
        NaN or infinite numbers (not JSON).
    """
    text = json.dumps(to_jsonable(obj), indent=indent, ensure_ascii=False, allow_nan=False)

    def write(handle):
        handle.write(text)
        handle.write("\n")

    return atomic_write(path, write, mode="w")

"""The machine CSV's numbers as text, by a compiled loop (numba, optional).

:func:`encode` writes the same bytes as ``writers._encode_fixed`` (the numpy encoder that runs
without numba): every value rounded to 10 decimals, no leading or trailing zeros, ``0`` for
zero and for values that round to it, ``-`` before negative ones, comma-separated rows ending
in ``\\n``.  Only for finite values below 1e8 in magnitude (the caller checks).  Digits are
copied four at a time from a table, and the rows are split between the cores (1.2 M rows of
11 columns: 1.7 s by numpy; the compiled loop one digit at a time 0.66-0.77 s on one core,
four at a time 0.31 s, measured once; make bench's *whole call* has the CLI's CSV as a whole).
"""

import numpy as np

from .compiled import in_threads, in_threads_plan
from .compiled import available  # noqa: F401  (fixed_text.available(): callers ask)
from .compiled import nb as _nb

#: Bytes one value takes at most: sign, 8 integer digits, point, 10 decimals, separator.
MAX_BYTES = 21
#: Fewer rows than this are encoded in one thread.
PARALLEL_FROM = 20_000



#: The digits of 0000-9999, four bytes each: numbers are written four digits at a time.
_DIGITS4 = np.frombuffer(b"".join(b"%04d" % i for i in range(10000)), dtype=np.uint8).copy()


if _nb is not None:
    @_nb.njit(cache=True, nogil=True, inline="always")
    def _four(digits, group, out, at):
        """Write the four digits of ``group`` (0-9999) at out[at:at + 4]."""
        g = 4 * group
        out[at] = digits[g]
        out[at + 1] = digits[g + 1]
        out[at + 2] = digits[g + 2]
        out[at + 3] = digits[g + 3]

    @_nb.njit(cache=True, nogil=True, inline="always")
    def _leading(digits, group, out, at):
        """Write ``group`` (0-9999) at ``at`` without leading zeros (one digit for 0); the
        position after it."""
        n = 4 if group >= 1000 else 3 if group >= 100 else 2 if group >= 10 else 1
        g = 4 * group + 4 - n
        for m in range(n):
            out[at + m] = digits[g + m]
        return at + n

    @_nb.njit(cache=True, nogil=True)
    def _encode(table, start, stop, out, digits):
        """Text of rows start..stop of ``table`` (n, k) into ``out`` (uint8); its length.
        digits: :data:`_DIGITS4`."""
        at = 0
        k = table.shape[1]
        for i in range(start, stop):
            for j in range(k):
                v = np.rint(table[i, j] * 1e10)
                if v < 0:
                    out[at] = 45                    # '-'
                    at += 1
                a = np.int64(abs(v))
                ip = a // 10000000000
                fp = a - ip * 10000000000
                # integer part (< 1e8): at least one digit, no leading zeros
                if ip >= 10000:
                    hi = ip // 10000
                    at = _leading(digits, hi, out, at)
                    _four(digits, ip - hi * 10000, out, at)
                    at += 4
                else:
                    at = _leading(digits, ip, out, at)
                if fp != 0:
                    # ten decimals as 4 + 4 + 2 digits, then the trailing zeros taken back
                    out[at] = 46                    # '.'
                    f1 = fp // 1000000
                    rest = fp - f1 * 1000000
                    f2 = rest // 100
                    f3 = rest - f2 * 100
                    _four(digits, f1, out, at + 1)
                    _four(digits, f2, out, at + 5)
                    out[at + 9] = 48 + f3 // 10
                    out[at + 10] = 48 + f3 % 10
                    at += 11
                    while out[at - 1] == 48:
                        at -= 1
                out[at] = 44 if j < k - 1 else 10   # ',' or '\n'
                at += 1
        return at


def encode(table):
    """CSV bytes of ``table`` (n, k) float64, every |value| < 1e8 and finite."""
    return b"".join(encode_pieces(table, []))


def encode_pieces(table, buffers):
    """The CSV text of ``table`` (n, k) float64 (every |value| < 1e8 and finite) as
    memoryviews of ``buffers``, a list of uint8 arrays, one a share of the rows (encoded in
    threads), grown as needed and kept there: a writer passes the same list for every block
    of a large table, so the text is neither copied nor written into fresh pages each time."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    k = table.shape[1]
    shares = in_threads_plan(len(table), PARALLEL_FROM)
    buffers.extend(np.empty(0, dtype=np.uint8) for _ in range(len(shares) - len(buffers)))
    for i, (lo, hi) in enumerate(shares):
        if len(buffers[i]) < (hi - lo) * k * MAX_BYTES:
            buffers[i] = np.empty((hi - lo) * k * MAX_BYTES, dtype=np.uint8)
    share_of = {lo: i for i, (lo, _) in enumerate(shares)}

    def one(lo, hi):
        out = buffers[share_of[lo]]
        return memoryview(out)[:_encode(table, lo, hi, out, _DIGITS4)]

    return in_threads(one, len(table), PARALLEL_FROM)

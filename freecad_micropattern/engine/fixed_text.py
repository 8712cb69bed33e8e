"""The machine CSV's numbers as text, by a compiled loop (numba, optional).

:func:`encode` writes the same bytes as ``writers._encode_fixed`` (the numpy encoder that runs
without numba): every value rounded to 10 decimals, no leading or trailing zeros, ``0`` for
zero and for values that round to it, ``-`` before negative ones, comma-separated rows ending
in ``\\n``.  Only for finite values below 1e8 in magnitude (the caller checks).  The rows are
split between the cores (1.2 M rows of 11 columns: 1.7 s by numpy, see make bench's *whole
call* for the CLI's CSV as a whole).
"""

import numpy as np

from .compiled import in_threads
from .compiled import available  # noqa: F401  (fixed_text.available(): callers ask)
from .compiled import nb as _nb

#: Bytes one value takes at most: sign, 8 integer digits, point, 10 decimals, separator.
MAX_BYTES = 21
#: Fewer rows than this are encoded in one thread.
PARALLEL_FROM = 20_000



if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _encode(table, start, stop, out):
        """Text of rows start..stop of ``table`` (n, k) into ``out`` (uint8); its length."""
        at = 0
        k = table.shape[1]
        digits = np.empty(10, np.uint8)
        for i in range(start, stop):
            for j in range(k):
                v = np.rint(table[i, j] * 1e10)
                if v < 0:
                    out[at] = 45                    # '-'
                    at += 1
                a = np.int64(abs(v))
                ip = a // 10000000000
                fp = a % 10000000000
                # integer part: at least one digit
                n = 0
                while True:
                    digits[n] = 48 + ip % 10
                    n += 1
                    ip //= 10
                    if ip == 0:
                        break
                for m in range(n - 1, -1, -1):
                    out[at] = digits[m]
                    at += 1
                if fp != 0:
                    out[at] = 46                    # '.'
                    at += 1
                    for m in range(9, -1, -1):
                        digits[m] = 48 + fp % 10
                        fp //= 10
                    last = 9
                    while digits[last] == 48:
                        last -= 1
                    for m in range(last + 1):
                        out[at] = digits[m]
                        at += 1
                out[at] = 44 if j < k - 1 else 10   # ',' or '\n'
                at += 1
        return at


def encode(table):
    """CSV bytes of ``table`` (n, k) float64, every |value| < 1e8 and finite."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    k = table.shape[1]

    def one(lo, hi):
        out = np.empty((hi - lo) * k * MAX_BYTES, dtype=np.uint8)
        return out[:_encode(table, lo, hi, out)].tobytes()

    return b"".join(in_threads(one, len(table), PARALLEL_FROM))

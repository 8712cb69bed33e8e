"""Nearest point within a radius, by a hashed uniform grid (compiled with numba).

The quality report asks two questions millions of times: which other pattern point is
nearest to each point (within about two pitches), and is there a point within 0.8 pitch of
each surface sample.  Both have a small, known radius, so a grid of cubes one radius wide
answers them by looking in at most 2 × 2 × 2 cubes, in a compiled loop over the queries
split between the machine's cores; scipy's k-d tree walks its tree from the root for every
query (measured once on the glass at 0.1 mm, 2 M samples against 1.2 M points, not in make
bench: 0.89 s by the tree, see make bench's *whole call* for the report as a whole).

The answer is exact: the same distances as ``cKDTree.query(..., distance_upper_bound=r)``
(the squared distance summed in the same order, so equal to the last bit), ``inf`` and
index ``n`` beyond the radius; among points at the same distance the lowest index wins.
The occupied cubes are kept in an open-addressing hash table (a dense grid of a metre-long
part at micron pitch would not fit in memory).

numba is optional: :func:`available` is False without it, and callers keep the k-d tree.
"""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .marching import available as _numba_here

try:                                    # optional, as for the compiled march
    import numba as _nb
except Exception:
    _nb = None

#: Cube coordinates are packed in 21 bits each (a 63-bit key); a point cloud wider than
#: this many cubes along an axis is left to the k-d tree (:func:`grid_for` returns None).
MAX_CELLS_PER_AXIS = (1 << 21) - 2
#: Fewer queries than this run in one thread (starting threads costs more).
PARALLEL_FROM = 50_000


def available():
    """True when the grid search can run here (numba imports)."""
    return _nb is not None and _numba_here()


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _slot(table, key, mask, shift):
        # Fibonacci hashing: the product's high bits (its low bits are the key's low bits)
        h = ((key * np.int64(-7046029254386353131)) >> shift) & mask
        while table[h, 0] != -1 and table[h, 0] != key:
            h = (h + 1) & mask
        return h

    @_nb.njit(cache=True, nogil=True)
    def _fill(table, keys, starts, counts, shift):
        mask = np.int64(len(table) - 1)
        for c in range(len(keys)):
            h = _slot(table, keys[c], mask, shift)
            table[h, 0] = keys[c]
            table[h, 1] = starts[c]
            table[h, 2] = starts[c] + counts[c]

    @_nb.njit(cache=True, nogil=True)
    def _query(queries, lo, cell, radius, table, shift, pts, index, skip, out_d, out_i, start,
               stop):
        mask = np.int64(len(table) - 1)
        r2 = radius * radius
        n = len(pts)
        top = float(MAX_CELLS_PER_AXIS)
        for i in range(start, stop):
            q0 = queries[i, 0]
            q1 = queries[i, 1]
            q2 = queries[i, 2]
            best = np.inf
            bi = n
            if not np.isfinite(q0 + q1 + q2):       # no cube to look in
                out_d[i] = best
                out_i[i] = bi
                continue
            # the cubes the ball around q touches, clipped to the grid (a far query's
            # coordinates would spill into the next axis' bits of the key)
            a0 = int(max(np.floor((q0 - radius - lo[0]) / cell), 0.0))
            a1 = int(max(np.floor((q1 - radius - lo[1]) / cell), 0.0))
            a2 = int(max(np.floor((q2 - radius - lo[2]) / cell), 0.0))
            b0 = int(min(np.floor((q0 + radius - lo[0]) / cell), top))
            b1 = int(min(np.floor((q1 + radius - lo[1]) / cell), top))
            b2 = int(min(np.floor((q2 + radius - lo[2]) / cell), top))
            own = skip[i] if len(skip) else -1
            for c2 in range(a2, b2 + 1):
                for c1 in range(a1, b1 + 1):
                    for c0 in range(a0, b0 + 1):
                        key = (np.int64(c2) << 42) | (np.int64(c1) << 21) | np.int64(c0)
                        h = _slot(table, key, mask, shift)
                        if table[h, 0] == -1:
                            continue
                        for j in range(table[h, 1], table[h, 2]):
                            k = index[j]
                            if k == own:
                                continue
                            d0 = q0 - pts[j, 0]
                            d1 = q1 - pts[j, 1]
                            d2 = q2 - pts[j, 2]
                            s = 0.0
                            s += d0 * d0
                            s += d1 * d1
                            s += d2 * d2
                            if s < r2 and (s < best or (s == best and k < bi)):
                                best = s
                                bi = k
            if bi < n:
                out_d[i] = np.sqrt(best)
                out_i[i] = bi
            else:
                out_d[i] = np.inf
                out_i[i] = n


    @_nb.njit(cache=True, nogil=True)
    def _pairs(lo, cell, radius, table, shift, pts, index, out, start, stop, write, fill):
        """The pairs at most ``radius`` apart (as scipy's query_pairs) of the points in
        sorted positions start..stop with a later position: counted into out[p], or (write)
        written into ``fill``'s rows from the offsets out[p]."""
        mask = np.int64(len(table) - 1)
        r2 = radius * radius
        top = float(MAX_CELLS_PER_AXIS)
        for p in range(start, stop):
            q0 = pts[p, 0]
            q1 = pts[p, 1]
            q2 = pts[p, 2]
            a0 = int(max(np.floor((q0 - radius - lo[0]) / cell), 0.0))
            a1 = int(max(np.floor((q1 - radius - lo[1]) / cell), 0.0))
            a2 = int(max(np.floor((q2 - radius - lo[2]) / cell), 0.0))
            b0 = int(min(np.floor((q0 + radius - lo[0]) / cell), top))
            b1 = int(min(np.floor((q1 + radius - lo[1]) / cell), top))
            b2 = int(min(np.floor((q2 + radius - lo[2]) / cell), top))
            found = 0
            at = out[p] if write else 0
            for c2 in range(a2, b2 + 1):
                for c1 in range(a1, b1 + 1):
                    for c0 in range(a0, b0 + 1):
                        key = (np.int64(c2) << 42) | (np.int64(c1) << 21) | np.int64(c0)
                        h = _slot(table, key, mask, shift)
                        if table[h, 0] == -1 or table[h, 2] <= p + 1:
                            continue
                        for j in range(max(table[h, 1], p + 1), table[h, 2]):
                            d0 = q0 - pts[j, 0]
                            d1 = q1 - pts[j, 1]
                            d2 = q2 - pts[j, 2]
                            s = 0.0
                            s += d0 * d0
                            s += d1 * d1
                            s += d2 * d2
                            if s <= r2:
                                if write:
                                    i, k = index[p], index[j]
                                    fill[at + found, 0] = min(i, k)
                                    fill[at + found, 1] = max(i, k)
                                found += 1
            if not write:
                out[p] = found


class Grid:
    """Points (n, 3) mm hashed into cubes ``cell`` mm wide; see :func:`grid_for`."""

    def __init__(self, points, cell, lo, cube):
        self.n = len(points)
        self.cell = float(cell)
        self.lo = lo
        key = (cube[:, 2] << 42) | (cube[:, 1] << 21) | cube[:, 0]
        order = np.argsort(key, kind="stable")
        key = key[order]
        self.index = order.astype(np.int64)
        self.points = np.ascontiguousarray(points[order])
        new = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
        counts = np.diff(np.append(new, len(key))).astype(np.int64)
        bits = max(4, int(2 * len(new)).bit_length())     # at most half full
        size = 1 << bits
        self.shift = np.int64(64 - bits)
        # one row a slot: cube key (-1: empty), first and end of its points (one cache line)
        self.table = np.full((size, 3), -1, dtype=np.int64)
        _fill(self.table, key[new], new.astype(np.int64), counts, self.shift)

    def nearest(self, queries, radius, skip=None):
        """(distance (s,) mm, index (s,) int64) of the nearest point within ``radius`` mm
        (≤ the cell) of each query (s, 3) mm; ``inf`` and ``n`` where none is.  skip: (s,)
        int64, a point index each query ignores (the query point itself), or None."""
        queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        s = len(queries)
        out_d = np.empty(s)
        out_i = np.empty(s, dtype=np.int64)
        skip = (np.zeros(0, dtype=np.int64) if skip is None
                else np.ascontiguousarray(skip, dtype=np.int64))
        args = (queries, self.lo, self.cell, float(radius), self.table, self.shift, self.points,
                self.index, skip, out_d, out_i)
        self._split(lambda a, b: _query(*args, a, b), s)
        return out_d, out_i


    def _split(self, kernel, count):
        """Run ``kernel(start, stop)`` over 0..count, split between the cores when large."""
        workers = min(os.cpu_count() or 1, 8)
        if count < PARALLEL_FROM or workers < 2:
            kernel(0, count)
            return
        cuts = np.linspace(0, count, workers + 1).astype(np.int64)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(lambda k: kernel(int(cuts[k]), int(cuts[k + 1])), range(workers)))

    def pairs(self, radius):
        """(k, 2) int64 the pairs (i < j) of the grid's points at most ``radius`` mm apart:
        the set ``cKDTree.query_pairs(radius)`` gives (in another order)."""
        counts = np.zeros(self.n, dtype=np.int64)
        none = np.zeros((0, 2), dtype=np.int64)
        base = (self.lo, self.cell, float(radius), self.table, self.shift, self.points,
                self.index, counts)
        self._split(lambda a, b: _pairs(*base, a, b, False, none), self.n)
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]) if self.n else counts
        out = np.empty((int(counts.sum()), 2), dtype=np.int64)
        base = base[:-1] + (offsets,)
        self._split(lambda a, b: _pairs(*base, a, b, True, out), self.n)
        return out


def grid_for(points, cell):
    """A :class:`Grid` of ``points`` (n, 3) mm with cubes ``cell`` mm wide, or None: numba
    missing, no points, a cell that is not a positive number, or a cloud more than
    :data:`MAX_CELLS_PER_AXIS` cubes wide (the caller keeps its k-d tree)."""
    if not available():
        return None
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cell = float(cell)
    if len(points) == 0 or not (cell > 0 and np.isfinite(cell)):
        return None
    lo = points.min(axis=0) - cell
    span = (points.max(axis=0) - lo) / cell
    if not np.all(np.isfinite(span)) or span.max() + 2 > MAX_CELLS_PER_AXIS:
        return None
    cube = np.floor((points - lo) / cell).astype(np.int64)
    return Grid(points, cell, lo, cube)

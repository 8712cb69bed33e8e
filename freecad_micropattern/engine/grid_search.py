"""Nearest point within a radius, and close pairs, by a hashed uniform grid (numba).

The quality report and the rows where they meet ask three questions millions of times:
which other pattern point is nearest to each point (within about two pitches), is there a
point within 0.8 pitch of each surface sample, which pairs of points are closer than 0.9
pitch.  Each has a small, known radius, so a grid of cubes a few pitches wide (about ten
points a cube) answers it by looking in the few cubes the search ball touches, in a compiled
loop over the queries split between the machine's cores, where scipy's k-d tree walks its
tree from the root for every query (2 M samples against 1.2 M points on the glass at 0.1 mm:
0.89 s by the tree, 0.27 s by the grid, 0.15 s when the search stops at the first point;
measured once, not in make bench, whose *whole call* has the report as a whole).

The answers are exact: the same distances as ``cKDTree.query(..., distance_upper_bound=r)``
(the squared distance summed in the same order, so equal to the last bit), ``inf`` and
index ``n`` beyond the radius, among points at the same distance the lowest index; the
same set of pairs as ``cKDTree.query_pairs``.  The occupied cubes are kept in an
open-addressing hash table (a dense grid of a metre-long part at micron pitch would not fit
in memory), filled by a counting sort that lays the cubes' points out in the order of the
cube keys, so that neighbouring cubes' points are near each other in memory.

numba is optional: :func:`available` is False without it, and callers keep the k-d tree.
"""

import numpy as np

from . import run_cache
from .compiled import in_threads
from .compiled import available
from .compiled import nb as _nb

#: Cube coordinates are packed in 21 bits each (a 63-bit key); a point cloud wider than
#: this many cubes along an axis is left to the k-d tree (:func:`grid_for` returns None).
MAX_CELLS_PER_AXIS = (1 << 21) - 2
#: Fewer queries than this run in one thread (starting threads costs more; the 44 k points
#: of the 47 k glass at 0.5 mm found their nearest neighbours in 0.010 s in one thread,
#: 0.007 s in two, measured once).
PARALLEL_FROM = 20_000



if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _slot(table, key, mask, shift):
        # Fibonacci hashing: the product's high bits (its low bits are the key's low bits)
        h = ((key * np.int64(-7046029254386353131)) >> shift) & mask
        while table[h, 0] != -1 and table[h, 0] != key:
            h = (h + 1) & mask
        return h

    @_nb.njit(cache=True, nogil=True)
    def cube_points(table, c0, c1, c2, mask, shift):
        """(first, end): the positions in the grid's sorted points of cube (c0, c1, c2)'s
        points; (0, 0) for a cube with none."""
        key = (np.int64(c2) << 42) | (np.int64(c1) << 21) | np.int64(c0)
        h = _slot(table, key, mask, shift)
        if table[h, 0] == -1:
            return 0, 0
        return table[h, 1], table[h, 2]

    @_nb.njit(cache=True, nogil=True)
    def _squared(q0, q1, q2, pts, j):
        """|q - pts[j]|², summed as scipy's k-d tree sums it (from 0, x then y then z), so the
        distances are its own to the last bit."""
        d0 = q0 - pts[j, 0]
        d1 = q1 - pts[j, 1]
        d2 = q2 - pts[j, 2]
        s = 0.0
        s += d0 * d0
        s += d1 * d1
        s += d2 * d2
        return s

    @_nb.njit(cache=True, nogil=True)
    def _cubes(q0, q1, q2, radius, lo, cell):
        """The cubes (first and last along each axis) the ball of ``radius`` about q touches,
        clipped to the grid (a far query's coordinates would spill into the next axis' bits
        of the key) before they are made integers (a float past int64 has no integer)."""
        top = float(MAX_CELLS_PER_AXIS)
        return (int(min(max(np.floor((q0 - radius - lo[0]) / cell), 0.0), top)),
                int(min(max(np.floor((q1 - radius - lo[1]) / cell), 0.0), top)),
                int(min(max(np.floor((q2 - radius - lo[2]) / cell), 0.0), top)),
                int(max(min(np.floor((q0 + radius - lo[0]) / cell), top), -1.0)),
                int(max(min(np.floor((q1 + radius - lo[1]) / cell), top), -1.0)),
                int(max(min(np.floor((q2 + radius - lo[2]) / cell), top), -1.0)))

    @_nb.njit(cache=True, nogil=True)
    def _bounds(points):
        """(lo (3,), hi (3,)) of points (n, 3), n ≥ 1; NaN when a coordinate is not finite."""
        lo = points[0].copy()
        hi = points[0].copy()
        bad = False
        for i in range(len(points)):
            for c in range(3):
                x = points[i, c]
                if not np.isfinite(x):
                    bad = True
                if x < lo[c]:
                    lo[c] = x
                if x > hi[c]:
                    hi[c] = x
        if bad:
            lo[:] = np.nan
        return lo, hi

    @_nb.njit(cache=True, nogil=True)
    def _fill(table, points, lo, cell, shift, index, sorted_points):
        """Hash the points' cubes into ``table`` and group the points by cube: ``index`` (n,)
        and ``sorted_points`` (n, 3) (a counting sort, the points of a cube in their input
        order).  False when the table is more than half full (the caller makes a larger
        one)."""
        mask = np.int64(len(table) - 1)
        n = len(points)
        slot_of = np.empty(n, np.int64)
        used = 0
        for i in range(n):
            key = ((np.int64(np.floor((points[i, 2] - lo[2]) / cell)) << 42)
                   | (np.int64(np.floor((points[i, 1] - lo[1]) / cell)) << 21)
                   | np.int64(np.floor((points[i, 0] - lo[0]) / cell)))
            h = _slot(table, key, mask, shift)
            if table[h, 0] == -1:
                used += 1
                if 2 * used > len(table):
                    return False
                table[h, 0] = key
                table[h, 2] = 0
            table[h, 2] += 1
            slot_of[i] = h
        # the cubes in the order of their keys (z, then y, then x), not of their slots: the
        # points of neighbouring cubes then lie near each other in ``sorted_points``, not
        # scattered over it by the hash (a search reads a few cubes side by side)
        slots = np.flatnonzero(table[:, 0] != -1)
        slots = slots[np.argsort(table[slots, 0])]
        at = 0
        for h in slots:
            table[h, 1] = at
            at += table[h, 2]
            table[h, 2] = table[h, 1]            # the fill pointer, the end when done
        for i in range(n):
            h = slot_of[i]
            j = table[h, 2]
            index[j] = i
            for c in range(3):
                sorted_points[j, c] = points[i, c]
            table[h, 2] += 1
        return True

    @_nb.njit(cache=True, nogil=True)
    def _in_cube(q0, q1, q2, r2, key, table, mask, shift, pts):
        """The first point (its index in ``pts``) of the cube ``key`` closer than √r2 to q,
        or -1."""
        h = _slot(table, key, mask, shift)
        if table[h, 0] == -1:
            return -1
        for j in range(table[h, 1], table[h, 2]):
            if _squared(q0, q1, q2, pts, j) < r2:
                return j
        return -1

    @_nb.njit(cache=True, nogil=True)
    def first_within(q0, q1, q2, radius, lo, cell, table, mask, shift, pts, last):
        """A point (its index in ``pts``) closer than ``radius`` to q, or -1: the point
        ``last`` (found for the query before; -1: none) looked at first, then the query's
        own cube, then the others the ball touches; the search stops at the first point."""
        r2 = radius * radius
        if last >= 0 and _squared(q0, q1, q2, pts, last) < r2:
            return last
        a0, a1, a2, b0, b1, b2 = _cubes(q0, q1, q2, radius, lo, cell)
        o0, o1, o2 = _cubes(q0, q1, q2, 0.0, lo, cell)[:3]
        own = (np.int64(o2) << 42) | (np.int64(o1) << 21) | np.int64(o0)
        inside = a0 <= o0 <= b0 and a1 <= o1 <= b1 and a2 <= o2 <= b2
        j = _in_cube(q0, q1, q2, r2, own, table, mask, shift, pts) if inside else -1
        for c2 in range(a2, b2 + 1):
            for c1 in range(a1, b1 + 1):
                for c0 in range(a0, b0 + 1):
                    if j >= 0:
                        return j
                    key = (np.int64(c2) << 42) | (np.int64(c1) << 21) | np.int64(c0)
                    if key != own:
                        j = _in_cube(q0, q1, q2, r2, key, table, mask, shift, pts)
        return j

    @_nb.njit(cache=True, nogil=True)
    def _any(queries, where, lo, cell, radius, table, shift, pts, out, start, stop):
        """out[i]: a point closer than ``radius`` to query i (:func:`first_within`, the
        point found for the query before looked at first); False where ``where`` (bool,
        empty: every query) is.  Queries in a spatial order (as the surface samples are)
        mostly find the point of the one before: one distance instead of a cube search."""
        mask = np.int64(len(table) - 1)
        last = -1
        for i in range(start, stop):
            q0 = queries[i, 0]
            q1 = queries[i, 1]
            q2 = queries[i, 2]
            out[i] = False
            if (len(where) and not where[i]) or not np.isfinite(q0 + q1 + q2):
                continue
            j = first_within(q0, q1, q2, radius, lo, cell, table, mask, shift, pts, last)
            if j >= 0:
                out[i] = True
                last = j

    @_nb.njit(cache=True, nogil=True)
    def _hinted(q0, q1, q2, i, hint, own, original, r2):
        """The smallest squared distance below r2 from q to its hinted points (hint[i, :],
        -1 for none, never ``own``), or r2: the search need look no farther."""
        bound = r2
        for c in range(hint.shape[1]):
            h = hint[i, c]
            if h >= 0 and h != own:
                s = _squared(q0, q1, q2, original, h)
                if s < bound:
                    bound = s
        return bound

    @_nb.njit(cache=True, nogil=True)
    def _query(queries, lo, cell, radius, table, shift, pts, index, skip, hint, original,
               out_d, out_i, start, stop):
        mask = np.int64(len(table) - 1)
        r2 = radius * radius
        n = len(pts)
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
            own = skip[i] if len(skip) else -1
            reach = radius
            inclusive = False
            if len(hint):
                bound = _hinted(q0, q1, q2, i, hint, own, original, r2)
                if bound < r2:
                    # a hinted point is nearer than the radius: the nearest is at most as
                    # far, so only the cubes within its distance are looked in (widened by
                    # 1e-9 for the rounding of the cube bounds), and points as near count
                    r2 = bound
                    reach = np.sqrt(bound) * (1.0 + 1e-9)
                    inclusive = True
            a0, a1, a2, b0, b1, b2 = _cubes(q0, q1, q2, reach, lo, cell)
            for c2 in range(a2, b2 + 1):
                for c1 in range(a1, b1 + 1):
                    for c0 in range(a0, b0 + 1):
                        first, end = cube_points(table, c0, c1, c2, mask, shift)
                        for j in range(first, end):
                            k = index[j]
                            if k == own:
                                continue
                            s = _squared(q0, q1, q2, pts, j)
                            if (s < r2 or (inclusive and s == r2)) and \
                                    (s < best or (s == best and k < bi)):
                                best = s
                                bi = k
            r2 = radius * radius
            if bi < n:
                out_d[i] = np.sqrt(best)
                out_i[i] = bi
            else:
                out_d[i] = np.inf
                out_i[i] = n

    @_nb.njit(cache=True, nogil=True)
    def _pairs(lo, cell, radius, table, shift, pts, index, todo, out, start, stop, write,
               fill):
        """The pairs at most ``radius`` apart (as scipy's query_pairs) of the points in
        sorted positions todo[start..stop] with a later position: counted into out[i], or
        (write) written into ``fill``'s rows from the offsets out[i]."""
        mask = np.int64(len(table) - 1)
        r2 = radius * radius
        for i in range(start, stop):
            p = todo[i]
            q0 = pts[p, 0]
            q1 = pts[p, 1]
            q2 = pts[p, 2]
            a0, a1, a2, b0, b1, b2 = _cubes(q0, q1, q2, radius, lo, cell)
            found = 0
            at = out[i] if write else 0
            for c2 in range(a2, b2 + 1):
                for c1 in range(a1, b1 + 1):
                    for c0 in range(a0, b0 + 1):
                        first, end = cube_points(table, c0, c1, c2, mask, shift)
                        for j in range(max(first, p + 1), end):
                            s = _squared(q0, q1, q2, pts, j)
                            if s <= r2:
                                if write:
                                    a, b = index[p], index[j]
                                    fill[at + found, 0] = min(a, b)
                                    fill[at + found, 1] = max(a, b)
                                found += 1
            if not write:
                out[i] = found


class Grid:
    """Points (n, 3) mm hashed into cubes ``cell`` mm wide; see :func:`grid_for`."""

    def __init__(self, points, cell, lo):
        self.n = len(points)
        self.original = points                  # (n, 3), the hints' coordinates
        self.cell = float(cell)
        self.lo = lo
        self.index = np.empty(self.n, dtype=np.int64)
        self.points = np.empty((self.n, 3))
        # one row a slot: cube key (-1: empty), first and end of its points (one cache line);
        # at most half full, sized first for about four points a cube
        bits = max(4, int(self.n // 2).bit_length())
        while True:
            self.table = np.full((1 << bits, 3), -1, dtype=np.int64)
            self.shift = np.int64(64 - bits)
            if _fill(self.table, points, lo, self.cell, self.shift, self.index, self.points):
                break
            bits += 2

    def any_within(self, queries, radius, where=None):
        """(s,) bool: a point closer than ``radius`` mm to each query (s, 3) mm; the same as
        a finite :meth:`nearest`, found sooner (the search stops at the first point).
        where: (s,) bool, the queries to look for (False for the others), or None: all (no
        copy of the ones asked, as ``queries[where]`` would make)."""
        queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        out = np.empty(len(queries), dtype=np.bool_)
        where = (np.zeros(0, dtype=np.bool_) if where is None
                 else np.ascontiguousarray(where, dtype=np.bool_).reshape(len(queries)))
        args = (queries, where, self.lo, self.cell, float(radius), self.table, self.shift,
                self.points, out)
        in_threads(lambda a, b: _any(*args, a, b), len(queries), PARALLEL_FROM)
        return out

    def nearest(self, queries, radius, skip=None, hint=None):
        """(distance (s,) mm, index (s,) int64) of the nearest point within ``radius`` mm
        of each query (s, 3) mm; ``inf`` and ``n`` where none is.  skip: (s,) int64, a point
        index each query ignores (the query point itself), or None.  hint: (s, k) int64,
        points likely near each query (-1: none), or None: they change no answer, only how
        far the search looks (no farther than the nearest of them)."""
        queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        s = len(queries)
        out_d = np.empty(s)
        out_i = np.empty(s, dtype=np.int64)
        skip = (np.zeros(0, dtype=np.int64) if skip is None
                else np.ascontiguousarray(skip, dtype=np.int64))
        hint = (np.zeros((0, 1), dtype=np.int64) if hint is None
                else np.ascontiguousarray(hint, dtype=np.int64).reshape(s, -1))
        if len(hint) and (hint.max(initial=-1) >= self.n):
            raise ValueError("a hint names point %d of %d" % (hint.max(), self.n))
        args = (queries, self.lo, self.cell, float(radius), self.table, self.shift, self.points,
                self.index, skip, hint, self.original, out_d, out_i)
        in_threads(lambda a, b: _query(*args, a, b), s, PARALLEL_FROM)
        return out_d, out_i

    def pairs(self, radius):
        """(k, 2) int64 the pairs (i < j) of the grid's points at most ``radius`` mm apart:
        the set ``cKDTree.query_pairs(radius)`` gives (in another order)."""
        counts = np.zeros(self.n, dtype=np.int64)
        none = np.zeros((0, 2), dtype=np.int64)
        grid = (self.lo, self.cell, float(radius), self.table, self.shift, self.points,
                self.index)
        every = np.arange(self.n, dtype=np.int64)
        in_threads(lambda a, b: _pairs(*grid, every, counts, a, b, False, none), self.n,
                   PARALLEL_FROM)
        # written in a second pass over the few points that have a pair
        todo = np.flatnonzero(counts).astype(np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts[todo])[:-1]]).astype(np.int64)
        out = np.empty((int(counts.sum()), 2), dtype=np.int64)
        in_threads(lambda a, b: _pairs(*grid, todo, offsets, a, b, True, out), len(todo),
                   PARALLEL_FROM)
        return out


def grid_kept(points, cell, cache):
    """:func:`grid_for`, kept in ``cache`` (a dict for one run, or None) per points array:
    the thinning, the hole filling and the report of one run ask for the grid of the same
    points when neither thinning nor filling changed them (a run's arrays are not changed
    in place)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    # keyed by where the coordinates are: the entry keeps the array alive, so no other
    # array can be there while it is kept
    key = ("points grid", float(cell), points.ctypes.data, points.shape)
    return run_cache.kept(cache, key, lambda: (points, grid_for(points, cell)))[1]


def grid_for(points, cell):
    """A :class:`Grid` of ``points`` (n, 3) mm with cubes ``cell`` mm wide, or None: numba
    missing, no points, a cell that is not a positive number, or a cloud more than
    :data:`MAX_CELLS_PER_AXIS` cubes wide (the caller keeps its k-d tree)."""
    if not available():
        return None
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    cell = float(cell)
    if len(points) == 0 or not (cell > 0 and np.isfinite(cell)):
        return None
    lo, hi = _bounds(points)
    lo = lo - cell
    span = (hi - lo) / cell
    if not np.all(np.isfinite(span)) or span.max() + 2 > MAX_CELLS_PER_AXIS:
        return None
    return Grid(points, cell, lo)

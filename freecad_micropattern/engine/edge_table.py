"""The edge table of a triangle list: which sides of which triangles are one mesh edge.

Every side of every triangle is keyed by its two vertices (lower first); the sides of one
edge are found together in one stable sort of the keys.  numpy sorts the ``(3m,)`` int64
keys (0.1 s at 467 k triangles); the compiled loop (numba, where it imports) sorts them by
counting: each side into its lower vertex's bucket, then each bucket (a handful of sides)
by the higher vertex.  Both give the same order (by lower vertex, higher vertex, then
side), so the same table; ``tests/test_topology.py`` compares them.
"""

import numpy as np

from .compiled import nb as _nb

#: A bucket (one lower vertex's sides) longer than this is sorted by numba's merge sort
#: instead of by insertion (a fan of thousands of triangles round a cone's apex).
_INSERTION_SORT_UP_TO = 32


def checked_edge_table(triangles):
    """The edge table of ``triangles`` (m, 3) int64 (vertex indices, side k joins corners
    k and k + 1) and, from the same sort, the number of interior edges (two triangles)
    whose triangles traverse it the same way (an inconsistent winding).

    Returns ``(tri_edges (m, 3), edge_verts (E, 2), edge_count (E,), edge_tris (E, 2),
    n_inconsistent)``, all int64 but the last (an int): edges ordered by their vertices,
    lower first; ``edge_tris`` holds the two lowest-numbered triangles of an edge, -1 where
    it has only one (a boundary edge).
    """
    m = len(triangles)
    if m == 0:
        return (np.zeros((0, 3), np.int64), np.zeros((0, 2), np.int64), np.zeros(0, np.int64),
                np.zeros((0, 2), np.int64), 0)
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    if _nb is not None:
        tri_edges, edge_verts, count, edge_tris, n_bad = _table_compiled(
            triangles, int(triangles.max()) + 1)
        return tri_edges, edge_verts, count, edge_tris, int(n_bad)
    return _table_numpy(triangles)


def _table_numpy(triangles):
    """:func:`checked_edge_table` by one stable numpy sort of the sides' keys."""
    m = len(triangles)
    nxt = np.roll(triangles, -1, axis=1)
    lo = np.minimum(triangles, nxt).reshape(-1)
    forward = (triangles < nxt).reshape(-1)        # side runs from its lower vertex up
    n = int(triangles.max()) + 1
    hi = np.maximum(triangles, nxt).reshape(-1)
    keys = lo * n + hi
    order = np.argsort(keys, kind="stable")      # sides of one edge together, by triangle
    ordered = keys[order]
    new = run_starts(ordered)
    start = np.flatnonzero(new)
    count = np.diff(np.append(start, len(keys)))
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    first_side = order[start]
    edge_verts = np.stack([lo[first_side], hi[first_side]], axis=1)
    edge_tris = np.full((len(start), 2), -1, dtype=np.int64)
    edge_tris[:, 0] = first_side // 3
    two = count >= 2
    edge_tris[two, 1] = order[start[two] + 1] // 3
    pair = start[count == 2]
    n_bad = int(np.count_nonzero(forward[order[pair]] == forward[order[pair + 1]]))
    return inverse.reshape(m, 3), edge_verts, count.astype(np.int64), edge_tris, n_bad


def run_starts(ordered):
    """(n,) bool: True where a run of equal values (or rows) of a sorted array starts."""
    new = np.ones(len(ordered), dtype=bool)
    if len(ordered) > 1:
        differ = ordered[1:] != ordered[:-1]
        new[1:] = differ if differ.ndim == 1 else np.any(differ, axis=1)
    return new


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _sides_by_vertex(triangles, n):
        """The sides counted into their lower vertex's bucket, in side order within it:
        ``(bucket (n + 1,) starts, side (3m,), hi (3m,), forward (3m,))``, the last three in
        bucket order."""
        m = triangles.shape[0]
        bucket = np.zeros(n + 1, np.int64)
        for t in range(m):
            for k in range(3):
                bucket[min(triangles[t, k], triangles[t, (k + 1) % 3]) + 1] += 1
        for v in range(n):
            bucket[v + 1] += bucket[v]
        fill = bucket[:n].copy()
        side = np.empty(3 * m, np.int64)
        hi = np.empty(3 * m, np.int64)
        forward = np.empty(3 * m, np.bool_)
        for t in range(m):
            for k in range(3):
                a, b = triangles[t, k], triangles[t, (k + 1) % 3]
                v = min(a, b)
                j = fill[v]
                side[j], hi[j], forward[j] = 3 * t + k, max(a, b), a < b
                fill[v] = j + 1
        return bucket, side, hi, forward

    @_nb.njit(cache=True, nogil=True)
    def _sort_buckets(bucket, side, hi, forward):
        """Each bucket of :func:`_sides_by_vertex` stably by hi, in place: then the sides
        are in the order a stable sort of ``lo * n + hi`` gives."""
        for v in range(len(bucket) - 1):
            a, b = bucket[v], bucket[v + 1]
            if b - a > _INSERTION_SORT_UP_TO:
                o = np.argsort(hi[a:b], kind="mergesort") + a
                side[a:b], hi[a:b], forward[a:b] = side[o], hi[o], forward[o]
                continue
            for j in range(a + 1, b):            # stable insertion by hi
                x, key, f = side[j], hi[j], forward[j]
                k = j - 1
                while k >= a and hi[k] > key:
                    side[k + 1], hi[k + 1], forward[k + 1] = side[k], hi[k], forward[k]
                    k -= 1
                side[k + 1], hi[k + 1], forward[k + 1] = x, key, f

    @_nb.njit(cache=True, nogil=True)
    def _table_compiled(triangles, n):
        """:func:`_table_numpy`'s arrays by a counting sort (:func:`_sides_by_vertex`,
        :func:`_sort_buckets`)."""
        m = triangles.shape[0]
        bucket, side, hi, forward = _sides_by_vertex(triangles, n)
        _sort_buckets(bucket, side, hi, forward)
        n_edges = 0
        for v in range(n):
            for j in range(bucket[v], bucket[v + 1]):
                if j == bucket[v] or hi[j] != hi[j - 1]:
                    n_edges += 1
        inverse = np.empty(3 * m, np.int64)
        edge_verts = np.empty((n_edges, 2), np.int64)
        count = np.zeros(n_edges, np.int64)
        edge_tris = np.full((n_edges, 2), -1, np.int64)
        n_bad = 0
        e = -1
        for v in range(n):
            for j in range(bucket[v], bucket[v + 1]):
                if j == bucket[v] or hi[j] != hi[j - 1]:
                    if e >= 0 and count[e] == 2 and forward[j - 1] == forward[j - 2]:
                        n_bad += 1
                    e += 1
                    edge_verts[e, 0], edge_verts[e, 1] = v, hi[j]
                    edge_tris[e, 0] = side[j] // 3
                elif count[e] == 1:
                    edge_tris[e, 1] = side[j] // 3
                count[e] += 1
                inverse[side[j]] = e
        s = 3 * m
        if count[e] == 2 and forward[s - 1] == forward[s - 2]:
            n_bad += 1
        return inverse.reshape(m, 3), edge_verts, count, edge_tris, n_bad

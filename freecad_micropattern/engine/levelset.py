"""Level-set slicing: where a per-vertex scalar field crosses given levels.

Planes are the level sets of ``f(v) = u·v`` for a unit direction u, but the
code takes any per-vertex field (a surface distance, say).

Symbolic perturbation: a vertex counts as *above* a level when
``f(v) >= level``.  A triangle side crosses a level exactly when one end is
below and the other above, i.e. ``min(f) < level <= max(f)``; so a vertex
lying exactly on a level never creates a segment of its own, a side lying in
the level is never crossed twice, and every crossing triangle has exactly two
crossed sides.  Crossing points are computed once per (edge, level) from the
edge's canonical vertex order, so the two triangles of an edge agree bit for
bit.

Segments are oriented: with consistently wound triangles, each segment runs
from the side crossed below→above (in the triangle's winding) to the side
crossed above→below.  Across a shared edge the neighbour traverses that edge
the other way, so at every crossing node exactly one segment ends and one
starts.  That makes chaining a successor lookup (see ``chains``).
"""

from dataclasses import dataclass

import numpy as np

from .compiled import nb as _nb
from .tolerances import LEVEL_SNAP


@dataclass
class LevelSegments:
    """Level-set crossings of a mesh, as nodes and oriented segments.

    node_edge:   (k,) int64, mesh edge of each crossing node.
    node_level:  (k,) int64, level index of each node.
    node_t:      (k,) float64, position along the edge (0 at ``edge_verts[e, 0]``).
    node_points: (k, 3) float64, mm.
    seg_tri:     (s,) int64, the triangle each segment lies in.
    seg_level:   (s,) int64, level index of each segment.
    seg_start:   (s,) int64, node where the segment starts.
    seg_end:     (s,) int64, node where it ends.
    levels:      (L,) float64, the level values (sorted ascending).
    seg_k_start: (s,) int64, side of ``seg_tri`` (corner k -> k+1) holding the start node.
    seg_k_end:   (s,) int64, side holding the end node.
    """

    node_edge: np.ndarray
    node_level: np.ndarray
    node_t: np.ndarray
    node_points: np.ndarray
    seg_tri: np.ndarray
    seg_level: np.ndarray
    seg_start: np.ndarray
    seg_end: np.ndarray
    levels: np.ndarray
    seg_k_start: np.ndarray = None
    seg_k_end: np.ndarray = None

    @property
    def n_segments(self):
        return len(self.seg_tri)

    def segment_lengths(self):
        """(s,) float64 segment lengths, mm."""
        if _nb is not None and self.n_segments:
            # one compiled pass (1.2 M segments: 0.06-0.12 -> 0.01 s, measured once, not in
            # make bench), the squares summed as numpy's einsum sums a row of three on this
            # machine ((x0 + x2) + x1): the same bits here, within an ulp where it pairs
            # them otherwise
            return _lengths(self.node_points, self.seg_start, self.seg_end)
        return self._segment_lengths_numpy()

    def _segment_lengths_numpy(self):
        """:meth:`segment_lengths` by numpy alone."""
        d = self.node_points.take(self.seg_end, axis=0) - \
            self.node_points.take(self.seg_start, axis=0)       # take: faster than [ ]
        return np.sqrt(np.einsum("ij,ij->i", d, d))


def plane_field(vertices, direction):
    """(n,) float64: ``u·v`` for the unit vector along ``direction`` (3,)."""
    u = np.asarray(direction, dtype=np.float64)
    u = u / np.linalg.norm(u)
    return vertices @ u


def _expand(lo, count):
    """For ranges [lo_i, lo_i + count_i): (owner (s,), value (s,)) int64 arrays."""
    total = int(count.sum())
    owner = np.repeat(np.arange(len(count), dtype=np.int64), count)
    value = np.repeat(lo - (np.cumsum(count) - count), count) + np.arange(total, dtype=np.int64)
    return owner, value


def snap_to_levels(field, levels):
    """``field`` with values within float rounding of a level set exactly onto it.

    field: (n,) float64; levels: (L,) sorted float64.  A vertex a hair off a level
    (``LEVEL_SNAP`` times the field's magnitude) is put on it, where the consistent
    side rule of :func:`level_segments` applies: no level then runs along an edge whose
    two ends straddle it by rounding alone (and back along the next triangle).
    """
    if not len(levels) or not len(field):
        return field
    tol = LEVEL_SNAP * max(1.0, float(np.max(np.abs(field))))
    k = np.clip(np.searchsorted(levels, field), 1, len(levels) - 1) if len(levels) > 1 else \
        np.zeros(len(field), dtype=np.int64)
    near = levels[k]
    if len(levels) > 1:
        below = levels[k - 1]
        near = np.where(np.abs(field - below) < np.abs(field - near), below, near)
    snap = np.abs(field - near) <= tol
    if not snap.any():
        return field
    out = field.copy()
    out[snap] = near[snap]
    return out


def level_segments(topology, field, levels):
    """Cut a mesh with levels of a per-vertex scalar field.

    topology: :class:`~.topology.Topology` (consistent winding expected).
    field:    (n,) float64 value at each vertex of ``topology.mesh``.
    levels:   (L,) float64 level values; sorted here if they are not.
    Returns :class:`LevelSegments`.

    Interval based, with no per-(triangle, level) geometry: nodes are made per
    edge for the levels in ``(min f, max f]`` of its two ends, so a node's
    index is arithmetic (``node_offset[edge] + level - first_level[edge]``)
    and needs no sort.  A triangle's levels split at its middle corner value
    into two ranges; in each range the pair of crossed sides, and which one
    the segment starts from, is the same, so it is decided once per triangle.
    """
    mesh = topology.mesh
    tris = mesh.triangles
    levels = np.sort(np.asarray(levels, dtype=np.float64).reshape(-1))
    field = snap_to_levels(np.asarray(field, dtype=np.float64), levels)
    if _nb is not None and not np.isnan(field).any():
        # compiled passes, the same arithmetic, so the same arrays (1.1 M segments 0.50-0.62
        # -> 0.14 s, measured once, not in make bench; NaN, which numpy sorts apart, takes
        # the numpy path).  Each vertex's place among the levels is found once: searchsorted
        # is monotone, so an edge's or a triangle's range is its corners' min and max.
        place = np.searchsorted(levels, field, side="right").astype(np.int64)
        out = _segments_kernel(topology.edge_verts, field, place, levels, mesh.vertices, tris,
                               topology.tri_edges)
        return LevelSegments(*out[:8], levels, *out[8:])

    # Nodes, edge by edge.
    ev = topology.edge_verts
    fa = field[ev[:, 0]]
    fb = field[ev[:, 1]]
    e_lo = np.searchsorted(levels, np.minimum(fa, fb), side="right")
    e_hi = np.searchsorted(levels, np.maximum(fa, fb), side="right")
    e_cnt = e_hi - e_lo
    e_off = np.cumsum(e_cnt) - e_cnt
    node_edge, node_level = _expand(e_lo, e_cnt)
    fa_n = fa[node_edge]
    node_t = (levels[node_level] - fa_n) / (fb[node_edge] - fa_n)   # never 0/0: the edge is crossed
    ends = ev.take(node_edge, axis=0)           # take: faster than [ ] (see normals.py)
    va = mesh.vertices.take(ends[:, 0], axis=0)
    node_points = va + node_t[:, None] * (mesh.vertices.take(ends[:, 1], axis=0) - va)

    # Segments, triangle by triangle, in two ranges split at the middle value.
    ft = field[tris]                                        # (m, 3)
    order = np.argsort(ft, axis=1, kind="stable")
    rows = np.arange(len(tris))
    i_min, i_max = order[:, 0], order[:, 2]
    f_min, f_mid, f_max = ft[rows, i_min], ft[rows, order[:, 1]], ft[rows, i_max]
    lo = np.searchsorted(levels, f_min, side="right")
    mid = np.searchsorted(levels, f_mid, side="right")
    hi = np.searchsorted(levels, f_max, side="right")
    # (f_min, f_mid]: only the min corner is below; the side leaving it (along
    # the winding) goes below->above, the side arriving at it above->below.
    tA, lA = _expand(lo, mid - lo)
    ksA = i_min[tA]
    keA = (ksA + 2) % 3
    # (f_mid, f_max]: only the max corner is above.
    tB, lB = _expand(mid, hi - mid)
    keB = i_max[tB]
    ksB = (keB + 2) % 3
    seg_tri = np.concatenate([tA, tB])
    seg_level = np.concatenate([lA, lB])
    seg_k_start = np.concatenate([ksA, ksB])
    seg_k_end = np.concatenate([keA, keB])
    flat_edges = topology.tri_edges.reshape(-1)
    e_s = flat_edges.take(seg_tri * 3 + seg_k_start)
    e_e = flat_edges.take(seg_tri * 3 + seg_k_end)
    seg_start = e_off[e_s] + (seg_level - e_lo[e_s])
    seg_end = e_off[e_e] + (seg_level - e_lo[e_e])
    return LevelSegments(node_edge, node_level, node_t, node_points, seg_tri, seg_level,
                         seg_start, seg_end, levels, seg_k_start, seg_k_end)


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _lengths(points, start, end):
        """(s,) |points[end] - points[start]| (:meth:`LevelSegments.segment_lengths`)."""
        out = np.empty(len(start))
        for i in range(len(start)):
            a, b = start[i], end[i]
            d0 = points[b, 0] - points[a, 0]
            d1 = points[b, 1] - points[a, 1]
            d2 = points[b, 2] - points[a, 2]
            out[i] = np.sqrt((d0 * d0 + d2 * d2) + d1 * d1)
        return out

    @_nb.njit(cache=True, nogil=True)
    def _nodes_kernel(ev, field, place, levels, vertices):
        """The nodes of :func:`level_segments` (node_edge, node_level, node_t, node_points)
        and each edge's first level and first node (e_lo, e_off), edge by edge."""
        ne = len(ev)
        e_lo = np.empty(ne, np.int64)
        e_hi = np.empty(ne, np.int64)
        e_off = np.empty(ne, np.int64)
        total = 0
        for e in range(ne):
            pa = place[ev[e, 0]]
            pb = place[ev[e, 1]]
            e_lo[e] = min(pa, pb)
            e_hi[e] = max(pa, pb)
            e_off[e] = total
            total += e_hi[e] - e_lo[e]
        node_edge = np.empty(total, np.int64)
        node_level = np.empty(total, np.int64)
        node_t = np.empty(total)
        node_points = np.empty((total, 3))
        at = 0
        for e in range(ne):
            a, b = ev[e, 0], ev[e, 1]
            fa = field[a]
            for lv in range(e_lo[e], e_hi[e]):
                t = (levels[lv] - fa) / (field[b] - fa)
                node_edge[at] = e
                node_level[at] = lv
                node_t[at] = t
                for j in range(3):
                    node_points[at, j] = vertices[a, j] + t * (vertices[b, j] - vertices[a, j])
                at += 1
        return node_edge, node_level, node_t, node_points, e_lo, e_off

    @_nb.njit(cache=True, nogil=True)
    def _ranges_kernel(field, place, tris):
        """Each triangle's min and max corner (m, 2) and its lo, mid, hi level places (m, 3):
        the corners in a stable argsort of three (ties keep the corner order)."""
        m = len(tris)
        corner = np.empty((m, 2), np.int64)
        rng = np.empty((m, 3), np.int64)
        for t in range(m):
            v = (field[tris[t, 0]], field[tris[t, 1]], field[tris[t, 2]])
            i0, i1, i2 = 0, 1, 2
            if v[1] < v[0]:
                i0, i1 = 1, 0
            if v[2] < v[i1]:
                i2, i1 = i1, 2
                if v[2] < v[i0]:
                    i1, i0 = i0, 2
            corner[t, 0] = i0
            corner[t, 1] = i2
            rng[t, 0] = place[tris[t, i0]]
            rng[t, 1] = place[tris[t, i1]]
            rng[t, 2] = place[tris[t, i2]]
        return corner, rng

    @_nb.njit(cache=True, nogil=True)
    def _segments_kernel(ev, field, place, levels, vertices, tris, tri_edges):
        """:func:`level_segments`' arrays (node_edge, node_level, node_t, node_points,
        seg_tri, seg_level, seg_start, seg_end, seg_k_start, seg_k_end) in compiled loops,
        in the same order and by the same arithmetic as its numpy expressions; place: (n,)
        each vertex's ``searchsorted(levels, field, "right")``."""
        node_edge, node_level, node_t, node_points, e_lo, e_off = _nodes_kernel(
            ev, field, place, levels, vertices)
        corner, rng = _ranges_kernel(field, place, tris)
        s = int((rng[:, 2] - rng[:, 0]).sum())
        seg_tri = np.empty(s, np.int64)
        seg_level = np.empty(s, np.int64)
        seg_start = np.empty(s, np.int64)
        seg_end = np.empty(s, np.int64)
        k_start = np.empty(s, np.int64)
        k_end = np.empty(s, np.int64)
        at = 0
        for part in range(2):
            for t in range(len(tris)):
                if part == 0:                  # (f_min, f_mid]: the min corner below
                    ks = corner[t, 0]
                    ke = (ks + 2) % 3
                    first, stop = rng[t, 0], rng[t, 1]
                else:                          # (f_mid, f_max]: the max corner above
                    ke = corner[t, 1]
                    ks = (ke + 2) % 3
                    first, stop = rng[t, 1], rng[t, 2]
                es = tri_edges[t, ks]
                ee = tri_edges[t, ke]
                for lv in range(first, stop):
                    seg_tri[at] = t
                    seg_level[at] = lv
                    seg_start[at] = e_off[es] + (lv - e_lo[es])
                    seg_end[at] = e_off[ee] + (lv - e_lo[ee])
                    k_start[at] = ks
                    k_end[at] = ke
                    at += 1
        return (node_edge, node_level, node_t, node_points, seg_tri, seg_level, seg_start,
                seg_end, k_start, k_end)


def segment_end_weights(topology, segs, seg, at_end):
    """Barycentric coordinates of segment start (or end) nodes.

    seg: (k,) segment indices; at_end: False for start nodes, True for end
    nodes.  Returns (k, 3) float64 barycentric coordinates in ``seg_tri[seg]``:
    a node on side k (corner k -> k+1) is ``(1 - t) c_k + t c_(k+1)``.
    """
    side = segs.seg_k_end[seg] if at_end else segs.seg_k_start[seg]
    node = segs.seg_end[seg] if at_end else segs.seg_start[seg]
    tri = segs.seg_tri[seg]
    corner = topology.mesh.triangles[tri, side]
    t = segs.node_t[node]
    forward = corner == topology.edge_verts[segs.node_edge[node], 0]
    t_side = np.where(forward, t, 1.0 - t)
    bary = np.zeros((len(seg), 3))
    r = np.arange(len(seg))
    bary[r, side] = 1.0 - t_side
    bary[r, (side + 1) % 3] = t_side
    return bary


def segment_weights(topology, segs, seg, frac):
    """(k, 3) float64: the barycentric coordinates, in ``seg_tri[seg]``, of the points a
    fraction ``frac`` (k,) along segments ``seg`` (k,) int64:
    ``(1 - frac) · start weights + frac · end weights`` (:func:`segment_end_weights`), in one
    compiled pass where numba is (the same numbers; the numpy way gathered the segments'
    arrays twice over: 0.15-0.2 s for a million points, against 0.04 s, measured once)."""
    if _nb is None or not len(seg):
        b0 = segment_end_weights(topology, segs, seg, at_end=False)
        b1 = segment_end_weights(topology, segs, seg, at_end=True)
        f = np.asarray(frac)[:, None]
        return (1.0 - f) * b0 + f * b1
    out = np.empty((len(seg), 3))
    _weights(np.asarray(seg, np.int64), np.asarray(frac, np.float64), segs.seg_tri,
             segs.seg_start, segs.seg_end, segs.seg_k_start, segs.seg_k_end, segs.node_t,
             segs.node_edge, np.asarray(topology.mesh.triangles, np.int64),
             np.asarray(topology.edge_verts, np.int64), out)
    return out


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _side_weights(node, side, tri, node_t, node_edge, triangles, edge_verts, b):
        """Into ``b`` (3,): the weights of ``node`` on side ``side`` of ``tri``, as
        :func:`segment_end_weights` makes them."""
        t = node_t[node]
        corner = triangles[tri, side]
        t_side = t if corner == edge_verts[node_edge[node], 0] else 1.0 - t
        b[0] = 0.0
        b[1] = 0.0
        b[2] = 0.0
        b[side] = 1.0 - t_side
        b[(side + 1) % 3] = t_side

    @_nb.njit(cache=True, nogil=True)
    def _weights(seg, frac, seg_tri, seg_start, seg_end, k_start, k_end, node_t, node_edge,
                 triangles, edge_verts, out):
        """Into ``out`` (k, 3): :func:`segment_weights` of every point, its segment's start
        and end weights blended as numpy blends them (the same operations, the same bits);
        the segments' indices are the engine's own, read unchecked."""
        b0 = np.empty(3)
        b1 = np.empty(3)
        for i in range(len(seg)):
            s = seg[i]
            tri = seg_tri[s]
            _side_weights(seg_start[s], k_start[s], tri, node_t, node_edge, triangles,
                          edge_verts, b0)
            _side_weights(seg_end[s], k_end[s], tri, node_t, node_edge, triangles, edge_verts,
                          b1)
            f = frac[i]
            for c in range(3):
                out[i, c] = (1.0 - f) * b0[c] + f * b1[c]

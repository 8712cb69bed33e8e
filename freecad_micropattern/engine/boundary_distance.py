"""Distances from surface samples to a mesh's boundary edges, exact: the quality report's
margin, the points kept off the boundary, the hole filling.

The boundary edges are cut into points at most h apart.  Without a reach, a k-d tree over
those finds candidate edges for each sample and the exact point-to-segment distance is
certified by widening the query until every boundary point within the best distance + h/2
was seen.  Within a reach (the usual question: is a sample farther than the margin), a
compiled loop measures the segments of every boundary point within reach + h/2, found by a
grid (the nearest segment, when within the reach, has one); numpy and the tree without
numba.  The same distances either way, to rounding.
"""

import numpy as np
from scipy.spatial import cKDTree

from . import grid_search
from .compiled import in_threads
from .compiled import nb as _nb
from .errors import SettingsError
from .subdivision import side_lengths
from .tolerances import ROUNDING_EPS

_CHUNK = 262_144
#: Points put on the boundary edges by :func:`distance_to_segments`, at most about this many.
MAX_BOUNDARY_POINTS = 2_000_000
#: ... and no boundary edge in more than about this many pieces (of the median edge's length).
MAX_PIECES_PER_EDGE = 1024


def _segment_distances(p, a, b):
    """Exact distances (n, c) from points p (n, 3) to segments a-b (n, c, 3), mm."""
    ab = b - a
    ap = p[:, None, :] - a
    den = np.einsum("ijk,ijk->ij", ab, ab)
    t = np.einsum("ijk,ijk->ij", ap, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(t, 0.0, 1.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d))


def boundary_resolution(topology, pitch):
    """The boundary points' spacing for :func:`distance_to_boundary` near a pattern of pitch
    ``pitch`` mm: half the pitch, or the boundary edges' median length when shorter (the
    distances are exact either way; with points sparser than the edges the query widens
    again and again: a 5 mm pitch on a 5 mm wide ring took twice as long as a 2 mm one)."""
    seg = topology.boundary_segments()
    if len(seg) == 0:
        return 0.5 * float(pitch)
    median = float(np.median(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)))
    return min(0.5 * float(pitch), median) if median > 0 else 0.5 * float(pitch)


def distance_to_boundary(samples, topology, resolution, max_distance=None):
    """Euclidean distance from every sample to the nearest boundary edge.

    samples: (s, 3) float64 mm; topology: :class:`Topology`; resolution: mm,
    the spacing of the points put on the boundary edges to find candidate
    edges.  Every point of an edge is within resolution/2 of one of its
    points, so the edges of all boundary points within (best exact distance
    found + resolution/2) include the nearest edge; the query is widened
    until that holds, so the result is the exact point-to-segment distance.

    max_distance: mm or None; distances greater than it are returned as
    ``inf`` (and cost almost nothing), which is all a threshold test needs.

    Returns (s,) float64 mm; all ``inf`` when the mesh has no boundary.
    """
    return distance_to_segments(samples, topology.boundary_segments(), resolution, max_distance)


#: Triangles longer than this quantile of the longest sides count as near the boundary
#: without a look (a few slivers 5 mm long among 0.35 mm triangles made every corner's
#: search reach 5 mm).
LONG_SIDE_QUANTILE = 0.99


def near_boundary_triangles(topology, reach):
    """(m,) bool, kept on the topology per ``reach`` mm: False for a triangle every point of
    which is farther than ``reach`` from the boundary edges.  A point p of triangle t is
    within its longest side of each corner c, so its distance is at least D(c) less that
    side, for any lower bound D(c) of the corner's distance: here the distance to the
    nearest of points put along the edges at most h apart, less h/2 (found up to ``reach``
    plus the :data:`LONG_SIDE_QUANTILE` of the sides and h/2, beyond which the bound is
    inf; a triangle with a longer side is near).  The report's samples lie mostly far from
    the boundary: :mod:`.hole_scan` places and measures for its margin only those on the few
    percent of triangles near it (the 47 k glass at 0.5 mm: 60 k of 1.45 M)."""
    kept = topology.__dict__.setdefault("_near_boundary", {})
    if reach not in kept:
        mesh = topology.mesh
        side = _row_max(side_lengths(mesh))
        # a little slack for the rounding of the sums: a triangle at the limit is near
        slack = ROUNDING_EPS * (float(np.abs(mesh.vertices).max()) + 1.0)
        long = float(np.quantile(side, LONG_SIDE_QUANTILE))
        pts, _, h = _segment_points(topology.boundary_segments(), max(reach, slack))
        radius = reach + long + slack + 0.5 * h
        nearest = _nearest_within(pts, mesh.vertices, radius, radius)
        bound = _row_max((nearest - 0.5 * h)[mesh.triangles]) - side
        kept[reach] = (side > long) | (bound <= reach + slack)
    return kept[reach]


def _row_max(a):
    """(n,) the largest of each row of ``a`` (n, 3): column by column, as numpy 1.24 reduces
    a short axis six times slower."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _nearest_within(pts, queries, radius, cell):
    """(q,) mm: each query's distance to the nearest of ``pts`` (p, 3), inf beyond
    ``radius``: by a grid of ``cell`` mm cubes where numba is, else a k-d tree (the same)."""
    grid = grid_search.grid_for(pts, cell) if np.isfinite(radius) else None
    if grid is not None:
        return grid.nearest(queries, radius)[0]
    return cKDTree(pts).query(queries, k=1, distance_upper_bound=radius, workers=-1)[0]


def _segment_points(seg, resolution):
    """(points (p, 3) mm along the segments (k, 2, 3), each segment's ends and its pieces'
    ends, the segment of each point (p,) int64, h mm: no two neighbours on a segment are
    farther apart): h is ``resolution``, or coarser where the segments would otherwise get
    more than ~MAX_BOUNDARY_POINTS points or ~MAX_PIECES_PER_EDGE pieces each."""
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    # The distances are exact at any resolution; at most ~MAX_BOUNDARY_POINTS points (a margin
    # of 1e-300 mm asked for more pieces than an int64 holds: an internal error), and no edge
    # in more than ~MAX_PIECES_PER_EDGE pieces (finer only slows the k-d tree: a unit
    # square's boundary in 2 M points took 40 s for 4 500 samples; the same distances).
    positive = length[length > 0]
    h = max(float(resolution), float(length.sum()) / MAX_BOUNDARY_POINTS,
            float(np.median(positive)) / MAX_PIECES_PER_EDGE if len(positive) else 0.0)
    pieces = np.maximum(1, np.ceil(length / h)).astype(np.int64)
    owner = np.repeat(np.arange(len(seg), dtype=np.int64), pieces + 1)
    first = np.repeat(np.cumsum(pieces + 1) - (pieces + 1), pieces + 1)
    frac = (np.arange(len(owner)) - first) / np.repeat(pieces, pieces + 1)
    pts = seg[owner, 0] + frac[:, None] * (seg[owner, 1] - seg[owner, 0])
    return pts, owner, h


def distance_to_segments(samples, seg, resolution, max_distance=None):
    """Exact Euclidean distance from every sample (s, 3) to the nearest of the segments
    ``seg`` (k, 2, 3), mm; see :func:`distance_to_boundary` (all ``inf`` without segments)."""
    samples = np.asarray(samples, dtype=np.float64).reshape(-1, 3)
    seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 3)
    out = np.full(len(samples), np.inf)
    if len(seg) == 0 or len(samples) == 0:
        return out
    if not resolution > 0:
        raise SettingsError("boundary resolution must be > 0 mm, got %r" % (resolution,))
    pts, owner, h = _segment_points(seg, resolution)
    owner = np.append(owner, -1)          # index len(pts) = "no neighbour"
    n_pts = len(pts)
    scale = float(np.abs(pts).max()) + 1.0
    eps = ROUNDING_EPS * scale
    half = 0.5 * h + eps
    bound = np.inf if max_distance is None else float(max_distance) + half

    if max_distance is not None:
        grid = grid_search.grid_for(pts, WITHIN_GRID_CELL * bound)
        if grid is not None:
            return _within_by_grid(samples, seg, owner, grid, bound, float(max_distance))
    tree = cKDTree(pts)                   # the k-d tree path only: the grid's needs none
    pending = np.arange(len(samples))
    if max_distance is not None:
        # Most samples are far from the boundary: drop them with one cheap query (by a grid
        # where numba is: the same answer; 0.35-0.5 s by the tree, 0.085 s by the grid for
        # the glass' 2 M samples at 0.1 mm, measured once, not in make bench)
        r1 = _nearest_within(pts, samples, bound, BOUNDARY_GRID_CELL * bound)
        pending = pending[np.isfinite(r1)]
    k = min(8, n_pts)
    while len(pending):
        still = []
        chunk = max(1024, _CHUNK * 8 // k)
        for lo in range(0, len(pending), chunk):
            idx = pending[lo:lo + chunk]
            p = samples[idx]
            r, nb = tree.query(p, k=list(range(1, k + 1)), distance_upper_bound=bound, workers=-1)
            found = np.isfinite(r[:, 0])
            if not np.any(found):
                continue
            idx, p, r, nb = idx[found], p[found], r[found], nb[found]
            s = owner[nb]
            s_safe = np.where(s >= 0, s, 0)
            d = _segment_distances(p, seg[s_safe, 0], seg[s_safe, 1])
            d[s < 0] = np.inf
            best = d.min(axis=1)
            # Certified: every boundary point within best + h/2 was returned.
            ok = (k >= n_pts) | ~(r[:, -1] <= best + half)
            out[idx[ok]] = best[ok]
            still.append(idx[~ok])
        pending = np.concatenate(still) if still else np.zeros(0, dtype=np.int64)
        k = min(2 * k, n_pts)
        if k > MAX_NEIGHBOURS_ASKED and len(pending):
            _by_ball(samples, pending, tree, owner, seg, half, out)
            break
    if max_distance is not None:
        out[out > max_distance] = np.inf
    return out


#: The grid's cubes for the boundary points, in search radii (a boundary is a curve: most
#: cubes a search touches are empty, so wider cubes, fewer look-ups: 0.16 s at 2, 0.085 s
#: at 8 for the glass' 2 M samples, measured once).
BOUNDARY_GRID_CELL = 8.0

#: The grid's cubes for :func:`_within_by_grid`, in search radii: a ball touches at most
#: two along each axis.
WITHIN_GRID_CELL = 2.0

#: Samples from which :func:`_within_by_grid` runs in threads.
PARALLEL_FROM = 50_000


def _within_by_grid(samples, seg, owner, grid, bound, max_distance):
    """(s,) mm: :func:`distance_to_segments` with a ``max_distance``, by a compiled loop:
    each sample's exact distance to the segments (k, 2, 3) owning any of the boundary points
    within ``bound`` (max_distance + h/2, plus rounding) of it, found in ``grid`` (of the
    points, owner (p + 1,) their segments); inf beyond max_distance.  The nearest segment,
    when within max_distance, has a point within bound, so it is among those measured.  The
    distances are :func:`_segment_distances`' steps, the same to rounding (einsum sums in
    another order); the 47 k glass' 60 k samples near its boundary at 0.5 mm: 0.025-0.04 ->
    0.004 s, measured once."""
    out = np.empty(len(samples))
    args = (np.ascontiguousarray(samples), np.ascontiguousarray(seg), owner, grid.lo,
            grid.cell, float(bound), grid.table, grid.shift, grid.points, grid.index,
            float(max_distance), out)
    in_threads(lambda a, b: _within(*args, a, b), len(samples), PARALLEL_FROM)
    return out


if _nb is not None:
    from .grid_search import _cubes, _squared, cube_points

    @_nb.njit(cache=True, nogil=True)
    def _segment_distance(p0, p1, p2, seg, s):
        """|p - segment s of seg (k, 2, 3)|, mm, in :func:`_segment_distances`' steps."""
        ab0 = seg[s, 1, 0] - seg[s, 0, 0]
        ab1 = seg[s, 1, 1] - seg[s, 0, 1]
        ab2 = seg[s, 1, 2] - seg[s, 0, 2]
        ap0 = p0 - seg[s, 0, 0]
        ap1 = p1 - seg[s, 0, 1]
        ap2 = p2 - seg[s, 0, 2]
        den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
        t = (ap0 * ab0 + ap1 * ab1 + ap2 * ab2) / (den if den > 0 else 1.0)
        t = min(max(t, 0.0), 1.0)
        d0 = ap0 - t * ab0
        d1 = ap1 - t * ab1
        d2 = ap2 - t * ab2
        return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)

    @_nb.njit(cache=True, nogil=True)
    def _within(samples, seg, owner, lo, cell, bound, table, shift, pts, index, max_distance,
                out, start, stop):
        """out[i] for samples start..stop: see :func:`_within_by_grid`."""
        mask = np.int64(len(table) - 1)
        b2 = bound * bound
        for i in range(start, stop):
            q0 = samples[i, 0]
            q1 = samples[i, 1]
            q2 = samples[i, 2]
            best = np.inf
            if np.isfinite(q0 + q1 + q2):
                a0, a1, a2, c0, c1, c2 = _cubes(q0, q1, q2, bound, lo, cell)
                for z in range(a2, c2 + 1):
                    for y in range(a1, c1 + 1):
                        for x in range(a0, c0 + 1):
                            first, end = cube_points(table, x, y, z, mask, shift)
                            for j in range(first, end):
                                if _squared(q0, q1, q2, pts, j) <= b2:
                                    d = _segment_distance(q0, q1, q2, seg, owner[index[j]])
                                    if d < best:
                                        best = d
            out[i] = best if best <= max_distance else np.inf


#: Past this many nearest boundary points a sample's distance is certified by a ball query.
MAX_NEIGHBOURS_ASKED = 64


def _by_ball(samples, pending, tree, owner, seg, half, out):
    """``out[pending]``: each sample's exact distance to the segments owning any boundary
    point within its first estimate + h/2 (a sample far from a finely divided boundary has
    thousands of such points but only a few segments: doubling k to reach past them all took
    a minute on a unit square divided at 2e-6 mm)."""
    p = samples[pending]
    first, nb = tree.query(p, k=1, workers=-1)
    s0 = owner[nb]
    start = _segment_distances(p, seg[s0, 0][:, None, :], seg[s0, 1][:, None, :])
    radius = start[:, 0] + half
    balls = tree.query_ball_point(p, radius, workers=-1, return_sorted=False)
    for i, (row, ball) in enumerate(zip(pending, balls)):
        s = np.unique(owner[np.asarray(ball, dtype=np.int64)])
        s = s[s >= 0]
        d = _segment_distances(p[i][None, :], seg[s, 0][None], seg[s, 1][None])
        out[row] = min(float(d.min()) if d.size else np.inf, float(start[i, 0]))

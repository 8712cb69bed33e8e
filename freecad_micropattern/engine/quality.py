"""How uniform a pattern is: the figures of docs/architecture.md, "What 'uniform' is measured by".

coverage   N · d² / A (square) or N · (√3/2) · d² / A (hex): points obtained
           against the points an ideal lattice would put on the area.
within5    share of points whose nearest neighbour is within ±5 % of d.
crowded    share of points whose nearest neighbour is closer than 0.9 d.
holes      share of the surface farther than 0.75 d from its boundary that is
           farther than 0.8 d from every point, estimated over area-uniform
           samples of the surface.

Coverage alone rewards crowding, so it is always read with crowded and holes.
Everything is vectorised over points and samples; the only Python loops run
over chunks and over a few rounds of widening a k-d tree query.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import creases, grid_search, hole_regions, run_cache
from .surface_sampling import sample_surface  # noqa: F401  (re-exported: ridges, tests)
from .errors import SettingsError
from .subdivision import side_lengths
from .tolerances import DUPLICATE_DISTANCE, ROUNDING_EPS

#: Hole sample counts: the figure is a share of samples, about 30 per pattern point (stratified
#: over the surface, a hole of one cell is seen by ~30 of them), at least MIN_HOLE_SAMPLES so a
#: small pattern still resolves 0.1 % of its surface, at most MAX_HOLE_SAMPLES to keep a
#: million points fast.  (A fixed floor of 200 000 made a 30-point pattern spend seconds here:
#: a coarse pitch was slower than a fine one.)
MIN_HOLE_SAMPLES = 20_000
MAX_HOLE_SAMPLES = 2_000_000
HOLE_SAMPLES_PER_POINT = 30


def hole_sample_target(area, pitch):
    """Surface samples for the holes figure of a pattern of pitch ``pitch`` mm on ``area`` mm²."""
    return min(MAX_HOLE_SAMPLES, max(MIN_HOLE_SAMPLES, HOLE_SAMPLES_PER_POINT * area / pitch ** 2))

#: Nearest neighbours are looked for this many pitches away first (the rest farther) ...
NEAR_SEARCH = 2.0
#: ... and, by the grid, this share of that before (1.25 d).
FIRST_SEARCH = 0.625

#: A point is crowded when its nearest neighbour is closer than this many pitches.
CROWDED_BELOW = 0.9
#: The holes figure looks at the surface farther than this many pitches from its boundary ...
HOLE_MARGIN = 0.75
#: ... and counts what is farther than this many pitches from every point.
HOLE_RADIUS = 0.8

#: Area of one lattice cell per d², by layout.
CELL_AREA = {"square": 1.0, "hex": math.sqrt(3.0) / 2.0}

_CHUNK = 262_144
#: Points put on the boundary edges by :func:`distance_to_segments`, at most about this many.
MAX_BOUNDARY_POINTS = 2_000_000
#: ... and no boundary edge in more than about this many pieces (of the median edge's length).
MAX_PIECES_PER_EDGE = 1024
#: Margin samples kept for the map (every k-th beyond this many).
MAX_MARGIN_KEPT = 200_000


@dataclass
class QualityDetail:
    """What the figures were computed from, for the uniformity map.

    nn: (N,) float64 mm, each point's nearest-neighbour distance (along the surface across
    creases where the figures measured so), None when N < 2; near: (N,) int64 its index;
    holes: (h, 3) mm the hole samples, hole_tri (h,) int64 their triangles of the
    topology's mesh; regions: their :class:`~.hole_regions.HoleRegions`; margin: (k, 3) mm
    samples of the excluded boundary band (at most :data:`MAX_MARGIN_KEPT`, evenly thinned),
    margin_tri (k,); spacing: the samples' spacing, mm; pitch: d, mm.
    """

    nn: object
    near: object
    holes: np.ndarray
    hole_tri: np.ndarray
    regions: object
    margin: np.ndarray
    margin_tri: np.ndarray
    spacing: float
    pitch: float


def point_tree(points):
    """A k-d tree over (n, 3) points, built the fast way.

    Unbalanced, uncompacted trees build about 3x faster and answer the
    queries here no slower; ``tree.indices`` is a spatially coherent order.
    """
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def nearest_neighbour_distances(points, tree=None):
    """Distance from every point to its nearest other point.

    points: (n, 3) float64, mm; tree: optional :func:`point_tree` of them.
    Returns (n,) float64 mm; all ``inf`` when n < 2.  Coincident points give 0.
    """
    return nearest_other(points, tree)[0]


class LazyTree:
    """A :func:`point_tree` of (n, 3) points made on its first query: where a
    :class:`~.grid_search.Grid` answers the bounded searches, most reports never need it
    (0.2 s to build at 1.2 M points)."""

    def __init__(self, points):
        self._points = points
        self._tree = None

    def _made(self):
        if self._tree is None:
            self._tree = point_tree(self._points)
        return self._tree

    def query(self, *args, **kwargs):
        return self._made().query(*args, **kwargs)


#: The grid's cubes for the report's searches, in pitches: about ten points a cube on a
#: surface, so a search 0.8 d wide looks in about three cubes and one 2 d wide in about
#: eleven (wider cubes hold more points to measure, narrower ones take more look-ups:
#: 2 M samples against 1.2 M points took 0.27 s at 3.2 d, 0.58 s at 1.6 d, measured once,
#: not in make bench).
GRID_CELL = 3.2


def nearest_other(points, tree=None, within=None, grid=None):
    """(distance (n,) mm, index (n,) int64) of every point's nearest other point; index n
    and distance inf when n < 2 (see :func:`nearest_neighbour_distances`).  within: mm, a
    distance most points have a neighbour inside (twice the pitch): the points are searched
    that far first (by ``grid``, a :class:`~.grid_search.Grid` of them, when given, else by
    the tree: 0.53 s instead of 0.75 s for 1.1 M points, measured once on numpy 1.24, not
    in make bench), the others again by the tree without a bound; the same distances."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:
        return np.full(len(points), np.inf), np.full(len(points), len(points), dtype=np.int64)
    if within is not None and grid is not None:
        tree = LazyTree(points) if tree is None else tree
        # a lattice point's neighbour is about a pitch away: most are found looking half as
        # far (0.25 s instead of 0.48 for 1.1 M points, measured once), the rest within
        # the points' neighbours in their own order (a row's next point) as hints: the
        # search looks no farther than the nearer of them (the same answers)
        own = np.arange(len(points))
        hint = np.stack([own - 1, np.where(own + 1 < len(points), own + 1, -1)], axis=1)
        out, near = grid.nearest(points, FIRST_SEARCH * within, skip=own, hint=hint)
        far = np.flatnonzero(~np.isfinite(out))
        if len(far):
            out[far], near[far] = grid.nearest(points[far], within, skip=far)
            far = far[~np.isfinite(out[far])]
        if len(far):
            out[far], near[far] = _other_of_two(*tree.query(points[far], k=2, workers=-1), far)
        return out, near
    tree = point_tree(points) if tree is None else tree
    # Querying in the tree's own order keeps the walk in cache (3-5x faster
    # than a random order).
    order = tree.indices
    if within is None:
        dist, idx = tree.query(points[order], k=2, workers=-1)
    else:
        dist, idx = tree.query(points[order], k=2, workers=-1, distance_upper_bound=within)
        far = np.flatnonzero(~np.isfinite(dist[:, 1]))
        if len(far):
            dist[far], idx[far] = tree.query(points[order[far]], k=2, workers=-1)
    out = np.empty(len(points))
    near = np.empty(len(points), dtype=np.int64)
    out[order], near[order] = _other_of_two(dist, idx, order)
    return out, near


def nearest_point(queries, tree, grid=None, within=None):
    """(distance (s,) mm, index (s,) int64) of the nearest point to each query (s, 3) mm, no
    bound: by ``grid`` (a :class:`~.grid_search.Grid` of the points, or None) within
    ``within`` mm first, the rest by ``tree`` (a :class:`LazyTree` is built only for them: a
    k-d tree of 1.2 M points takes 0.2 s); the same distances as the tree's alone."""
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    if grid is None or within is None:
        return tree.query(queries, k=1, workers=-1)
    dist, idx = grid.nearest(queries, within)
    far = np.flatnonzero(~np.isfinite(dist))
    if len(far):
        dist[far], idx[far] = tree.query(queries[far], k=1, workers=-1)
    return dist, idx


def _other_of_two(dist, idx, own):
    """(distance (k,), index (k,)) of the nearest other point, from a two-neighbour query
    ``dist, idx`` (k, 2) of the points numbered ``own`` (k,): a coincident point may come
    first in place of the point itself."""
    return dist[:, 1], np.where(idx[:, 0] == own, idx[:, 1], idx[:, 0])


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


def distance_to_boundary(samples, topology, resolution, max_distance=None, tri=None):
    """Euclidean distance from every sample to the nearest boundary edge.

    samples: (s, 3) float64 mm; topology: :class:`Topology`; resolution: mm,
    the spacing of the points put on the boundary edges to find candidate
    edges.  Every point of an edge is within resolution/2 of one of its
    points, so the edges of all boundary points within (best exact distance
    found + resolution/2) include the nearest edge; the query is widened
    until that holds, so the result is the exact point-to-segment distance.

    max_distance: mm or None; distances greater than it are returned as
    ``inf`` (and cost almost nothing), which is all a threshold test needs.
    tri: optional (s,) int64, the triangle of ``topology.mesh`` each sample lies on; with
    max_distance and at least :data:`SAMPLES_PER_TRIANGLE` samples a triangle, the samples
    on triangles wholly farther than it from the boundary (:func:`_near_boundary_triangles`)
    are ``inf`` without a query (the same distances).

    Returns (s,) float64 mm; all ``inf`` when the mesh has no boundary.
    """
    seg = topology.boundary_segments()
    if tri is None or max_distance is None or len(seg) == 0 or \
            len(samples) < SAMPLES_PER_TRIANGLE * topology.mesh.n_triangles:
        return distance_to_segments(samples, seg, resolution, max_distance)
    near = np.flatnonzero(_near_boundary_triangles(topology, float(max_distance))[tri])
    out = np.full(len(samples), np.inf)
    out[near] = distance_to_segments(np.asarray(samples, dtype=np.float64)[near], seg,
                                     resolution, max_distance)
    return out


#: Samples a triangle from which :func:`distance_to_boundary` looks at the triangles first:
#: the look costs about what 4 queries a triangle do (467 k triangles: 0.1 s), so it pays
#: for the report's samples on a mesh coarser than the pattern (the 47 k glass at 0.5 mm:
#: 30 a triangle, the report 0.02-0.03 s sooner), not for a pattern's points (about one a
#: triangle: slicing-chain's 47 k call 0.003-0.02 s slower with it).
SAMPLES_PER_TRIANGLE = 8

#: Triangles longer than this quantile of the longest sides count as near the boundary
#: without a look (a few slivers 5 mm long among 0.35 mm triangles made every corner's
#: search reach 5 mm).
LONG_SIDE_QUANTILE = 0.99


def _near_boundary_triangles(topology, reach):
    """(m,) bool, kept on the topology per ``reach`` mm: False for a triangle every point of
    which is farther than ``reach`` from the boundary edges.  A point p of triangle t is
    within its longest side of each corner c, so its distance is at least D(c) less that
    side, for any lower bound D(c) of the corner's distance: here the distance to the
    nearest of points put along the edges at most h apart, less h/2 (found up to ``reach``
    plus the :data:`LONG_SIDE_QUANTILE` of the sides and h/2, beyond which the bound is
    inf; a triangle with a longer side is near).  The report's samples lie mostly far from
    the boundary: the 47 k glass' 1.4 M at 0.5 mm are then looked up on the few percent of
    triangles near it (0.06-0.09 -> 0.025-0.04 s, measured once)."""
    kept = topology.__dict__.setdefault("_near_boundary", {})
    if reach not in kept:
        mesh = topology.mesh
        side = side_lengths(mesh).max(axis=1)
        # a little slack for the rounding of the sums: a triangle at the limit is near
        slack = ROUNDING_EPS * (float(np.abs(mesh.vertices).max()) + 1.0)
        long = float(np.quantile(side, LONG_SIDE_QUANTILE))
        pts, _, h = _segment_points(topology.boundary_segments(), max(reach, slack))
        radius = reach + long + slack + 0.5 * h
        nearest = _nearest_within(pts, mesh.vertices, radius, radius)
        bound = (nearest - 0.5 * h)[mesh.triangles].max(axis=1) - side
        kept[reach] = (side > long) | (bound <= reach + slack)
    return kept[reach]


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
    tree = cKDTree(pts)
    n_pts = len(pts)
    scale = float(np.abs(pts).max()) + 1.0
    eps = ROUNDING_EPS * scale
    half = 0.5 * h + eps
    bound = np.inf if max_distance is None else float(max_distance) + half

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


def _stat(values, fn):
    return None if values is None or len(values) == 0 else float(fn(values))


def measure(points, pitch, topology, layout="square", exact=None, seed=0, hole_samples=None,
            tri=None):
    """The figures of :func:`measure_detailed` (the dict alone)."""
    return measure_detailed(points, pitch, topology, layout, exact, seed, hole_samples, tri)[0]


def measure_detailed(points, pitch, topology, layout="square", exact=None, seed=0,
                     hole_samples=None, tri=None, cache=None):
    """(figures, :class:`QualityDetail`): the uniformity figures of a pattern (a
    JSON-serialisable dict) and what they were computed from.

    points: (N, 3) float64 mm; pitch: d, mm; topology: :class:`Topology` of
    the patterned surface; layout: "square" or "hex" (the lattice cell is d²
    or (√3/2)·d²).  exact: optional dict with ``deviation`` ((N,) mm, distance
    of each point to the exact surface) and/or ``normal_error_deg`` ((N,)
    degrees).  hole_samples: number of surface samples for the holes figure;
    None chooses about 30 per point, kept between 20 000 and 2 000 000.  tri: optional
    (N,) int64, the triangle of ``topology.mesh`` each point lies on; given, distances
    between points (and from hole samples to points) on either side of a sharp edge are
    measured along the surface (:mod:`.creases`), else in space.  cache: a dict for one
    run, or None: the surface samples are kept there (:func:`hole_samples_of`).

    Keys: points, pitch_mm, area_mm2, layout, expected_points, coverage;
    nn_min, nn_p5, nn_median, nn_mean, nn_p95, nn_max (mm) and the same with
    ``_rel`` (divided by d), None when N < 2; within5, crowded (shares of
    points, None when N < 2), duplicates (count of points within 1e-9 mm of
    another); holes (share, None when no surface lies 0.75 d from the
    boundary), holes_area_mm2, interior_area_mm2, hole_samples,
    interior_samples, surface_samples, hole_sample_spacing_mm; hole_regions, worst_region,
    hole_regions_largest (where the holes are, :func:`.hole_regions.summary`); distance
    ("surface" when some distance crossed a crease along the surface, else "space"); with
    ``exact``:
    deviation_max, deviation_mean, normal_error_max_deg, normal_error_mean_deg.
    """
    if layout not in CELL_AREA:
        raise SettingsError("layout must be one of %s, got %r" % (sorted(CELL_AREA), layout))
    d = float(pitch)
    if not d > 0:
        raise SettingsError("pitch must be > 0 mm, got %r" % (pitch,))
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    area = topology.mesh.area()
    cell = CELL_AREA[layout] * d * d
    out = {"points": int(n), "pitch_mm": d, "area_mm2": area, "layout": layout,
           "expected_points": area / cell, "coverage": n * cell / area if area > 0 else 0.0}

    # the surface samples made in a thread while the points are searched (they do not
    # depend on each other; the compiled searches and numpy run without the GIL), unless
    # the run made or started them already
    made = hole_samples_ahead(d, topology, seed, hole_samples, cache)
    grid = grid_search.grid_kept(points, GRID_CELL * d, cache) if n else None  # None: no numba
    tree = None if n == 0 else LazyTree(points) if grid is not None else point_tree(points)
    found = creases.find(topology, d) if tri is not None and n else None
    tri = None if found is None else np.asarray(tri, dtype=np.int64).reshape(-1)
    nn = near = None
    if n >= 2:
        nn, near = nearest_other(points, tree, within=NEAR_SEARCH * d, grid=grid)
        if found is not None:
            regions = found.region[tri]
            nn = creases.nearest(found, points, regions, points, regions, tree, nn, near,
                                 skip_self=True)
    out["distance"] = "surface" if found is not None else "space"
    out.update(_spacing_figures(nn, d))
    figures, detail = _holes(tree, d, topology, area, run_cache.ready(made), found, points,
                             tri, grid)
    out.update(figures)
    detail.nn, detail.near = nn, near
    for key, prefix, unit in (("deviation", "deviation", ""),
                              ("normal_error_deg", "normal_error", "_deg")):
        if exact and exact.get(key) is not None:
            v = np.abs(np.asarray(exact[key], dtype=np.float64).reshape(-1))
            out[prefix + "_max" + unit] = _stat(v, np.max)
            out[prefix + "_mean" + unit] = _stat(v, np.mean)
    return out, detail


def _spacing_figures(nn, d):
    """The nearest-neighbour figures of :func:`measure_detailed` from the distances nn (n,)
    mm (None: fewer than two points) at pitch d mm."""
    out = {}
    # both percentiles from one partition (the same values as one call each)
    p5, p95 = (None, None) if nn is None or len(nn) == 0 else np.percentile(nn, [5, 95])
    for name, fn in (("min", np.min), ("p5", lambda v: p5), ("median", np.median),
                     ("mean", np.mean), ("p95", lambda v: p95), ("max", np.max)):
        value = _stat(nn, fn)
        out["nn_" + name] = value
        out["nn_%s_rel" % name] = None if value is None else value / d
    out["within5"] = _stat(nn, lambda v: np.mean(np.abs(v - d) <= 0.05 * d))
    out["crowded"] = _stat(nn, lambda v: np.mean(v < CROWDED_BELOW * d))
    out["duplicates"] = 0 if nn is None else int(np.count_nonzero(nn < DUPLICATE_DISTANCE))
    return out


def _samples_key(d, topology, seed, hole_samples):
    return ("hole samples", id(topology), float(d), seed, hole_samples)


def hole_samples_of(d, topology, seed=0, hole_samples=None, cache=None):
    """The holes figure's surface samples for pitch ``d`` mm on ``topology``, which do not
    depend on the points: ``(samples (s, 3) mm, their triangles (s,), interior (s,) bool:
    farther than HOLE_MARGIN · d from the boundary, spacing mm)``, read-only; kept in
    ``cache`` (a dict for one run, or None: :mod:`.run_cache`), so a run can make them
    before its points."""
    return run_cache.kept(cache, _samples_key(d, topology, seed, hole_samples),
                          lambda: _make_hole_samples(d, topology, seed, hole_samples))


def hole_samples_ahead(d, topology, seed=0, hole_samples=None, cache=None):
    """:func:`hole_samples_of` started in a thread (or what the run has already): read it
    with :func:`.run_cache.ready`."""
    return run_cache.ahead(cache, _samples_key(d, topology, seed, hole_samples),
                           lambda: _make_hole_samples(d, topology, seed, hole_samples))


def _make_hole_samples(d, topology, seed, hole_samples):
    area = topology.mesh.area()
    if hole_samples is None:
        target = hole_sample_target(area, d)
    else:
        target = max(1, int(hole_samples))
    spacing = math.sqrt(area / target) if area > 0 else d / 3.0
    samples, sample_tri = sample_surface(topology.mesh, spacing,
                                         max_samples=int(math.ceil(target)), seed=seed)
    margin = HOLE_MARGIN * d
    interior = distance_to_boundary(samples, topology, resolution=boundary_resolution(topology, d),
                                    max_distance=margin, tri=sample_tri) > margin
    for a in (samples, sample_tri, interior):
        a.setflags(write=False)
    return samples, sample_tri, interior, spacing


def _holes(tree, d, topology, area, made, found=None, points=None, tri=None, grid=None):
    """(the holes figures and sample counts (see :func:`measure_detailed`), a
    :class:`QualityDetail` without nn); tree: of the points or None; made: what
    :func:`hole_samples_of` returned; found: the :class:`~.creases.Creases` to measure across
    along the surface (the points and their triangles ``tri`` given with it), or None; grid:
    a :class:`~.grid_search.Grid` of the points, or None."""
    samples, sample_tri, interior, spacing = made
    n_s, n_i = len(samples), int(np.count_nonzero(interior))
    if tree is None or n_i == 0:
        hole = interior
    else:
        # the interior samples asked in place (their copy cost as much as the search)
        hole = interior & ~creases.covered(found, samples, sample_tri, points, tri, tree,
                                           HOLE_RADIUS * d, grid, where=interior)
    hole_pts, hole_tri = samples[hole], sample_tri[hole]
    n_h = len(hole_pts)
    interior_area = area * n_i / n_s if n_s else 0.0
    holes = n_h / n_i if n_i else None
    holes_area = interior_area * holes if holes is not None else 0.0
    regions = hole_regions.group(hole_pts, hole_tri, topology.mesh.face_ids, spacing,
                                 area / n_s if n_s else 0.0)
    figures = {
        "holes": holes,
        "holes_area_mm2": holes_area,
        "interior_area_mm2": interior_area,
        "hole_samples": n_h,
        "interior_samples": n_i,
        "surface_samples": int(n_s),
        "hole_sample_spacing_mm": spacing,
    }
    figures.update(hole_regions.summary(regions, holes_area))
    margin = np.flatnonzero(~interior)
    margin = margin[::max(1, -(-len(margin) // MAX_MARGIN_KEPT))]
    return figures, QualityDetail(None, None, hole_pts, hole_tri, regions, samples[margin],
                                  sample_tri[margin], spacing, d)

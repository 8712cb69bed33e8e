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

from . import creases, grid_search, hole_regions, hole_scan, run_cache
from .boundary_distance import (  # noqa: F401  (re-exported: ridges, samples, surface_rows)
    boundary_resolution, distance_to_boundary, distance_to_segments)
from .surface_sampling import sample_surface  # noqa: F401  (re-exported: ridges, tests)
from .errors import SettingsError
from .tolerances import DUPLICATE_DISTANCE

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
    depend on the points: a :class:`~.hole_scan.HoleSamples` (its margin: the samples within
    HOLE_MARGIN · d of the boundary), read-only; kept in ``cache`` (a dict for one run, or
    None: :mod:`.run_cache`), so a run can make them before its points."""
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
    return hole_scan.make(topology, spacing, int(math.ceil(target)), seed, HOLE_MARGIN * d,
                          boundary_resolution(topology, d))


def _holes(tree, d, topology, area, made, found=None, points=None, tri=None, grid=None):
    """(the holes figures and sample counts (see :func:`measure_detailed`), a
    :class:`QualityDetail` without nn); tree: of the points or None; made: what
    :func:`hole_samples_of` returned; found: the :class:`~.creases.Creases` to measure across
    along the surface (the points and their triangles ``tri`` given with it), or None; grid:
    a :class:`~.grid_search.Grid` of the points, or None."""
    spacing, n_s, n_i = made.spacing, made.n, made.interior_count
    if tree is not None and n_i and found is None and grid is not None:
        # only the samples no point covers are placed (:mod:`.hole_scan`): the same ones
        index, hole_pts, hole_tri = hole_scan.uncovered(made, grid, HOLE_RADIUS * d)
        inner = ~np.isin(index, made.margin, assume_unique=True)
        hole_pts, hole_tri = hole_pts[inner], hole_tri[inner]
    else:
        samples, sample_tri, interior = made.arrays()
        hole = interior
        if tree is not None and n_i:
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
    kept = slice(None, None, max(1, -(-len(made.margin) // MAX_MARGIN_KEPT)))
    return figures, QualityDetail(None, None, hole_pts, hole_tri, regions,
                                  made.margin_points[kept], made.margin_tri[kept], spacing, d)

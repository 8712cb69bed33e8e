"""Where rows meet: no two points closer than 0.9 d along the surface, and no hole left.

Rows at equal distance from a seed meet where the distance field has a ridge: behind a
hole, in the middle of a box top reached from all four sides, where two fillets' rows
cross, at a pole.  There two branches of one row, or the last rows of two fronts, come
closer than a pitch and the points crowd.  :func:`thin_crowded` removes points greedily,
keeping the points nearest the seed first: a point is kept unless a kept point with a lower
priority is closer than ``limit · d`` to it (along the surface across creases,
:mod:`.creases`).  The gap left where the two fronts were more than 0.6 d apart is wider
than the quality report's hole radius (0.8 d); :func:`fill_holes` then puts a point at the
surface sample farthest from every point in each such gap, as long as it is 0.9 d from
every point (a point where rows end at a pole or a cone tip too).  Away from ridges nothing
is closer than 0.9 d or farther than 0.9 d from a point and nothing changes.
"""

import math

import numpy as np
from scipy.sparse import coo_matrix

from . import creases as creases_mod
from . import grid_search, run_cache
from .quality import (CROWDED_BELOW, GRID_CELL, HOLE_MARGIN, LazyTree, boundary_resolution,
                      distance_to_boundary, hole_sample_target, nearest_point, point_tree,
                      sample_surface)
from .samples import Samples, subset
from .subdivision import barycentric_on

#: Surface samples looked at for holes, per sample the quality report takes (it takes ~30
#: per point: a hole of one cell is still seen by ~10).
FILL_SAMPLE_SHARE = 1.0 / 3.0

#: A gap's nearest point is looked for by the points' grid this many pitches away first (the
#: k-d tree, for the rest only, costs 0.2 s to build at 1.2 M points).
FILL_NEAREST_WITHIN = 2.0


def crowded_pairs(points, pitch, found=None, regions=None, limit=CROWDED_BELOW, cache=None):
    """(k, 2) int64 pairs of points closer than ``limit · pitch`` mm (along the surface where
    ``found``, the :class:`~.creases.Creases`, and the points' ``regions`` (N,) are given);
    cache: a dict for one run, or None (:func:`.grid_search.grid_kept`)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    grid = grid_search.grid_kept(points, GRID_CELL * pitch, cache)
    if grid is not None:
        pairs = grid.pairs(limit * pitch)
    else:
        pairs = point_tree(points).query_pairs(limit * pitch, output_type="ndarray")
    if len(pairs) and found is not None:
        along = creases_mod.surface_distances(found, points[pairs[:, 0]], regions[pairs[:, 0]],
                                              points[pairs[:, 1]], regions[pairs[:, 1]])
        pairs = pairs[along < limit * pitch]
    return pairs.astype(np.int64).reshape(-1, 2)


def keep_mask(n, pairs, priority):
    """(n,) bool: the greedy choice of :func:`thin_crowded` for ``pairs`` (k, 2) and
    ``priority`` (n,) float (lower is kept first; ties by index)."""
    keep = np.ones(n, dtype=bool)
    if len(pairs) == 0:
        return keep
    both = np.concatenate([pairs, pairs[:, ::-1]])
    adj = coo_matrix((np.ones(len(both), dtype=np.int8), (both[:, 0], both[:, 1])),
                     shape=(n, n)).tocsr()
    involved = np.unique(pairs)
    order = involved[np.lexsort((involved, np.asarray(priority)[involved]))]
    kept = np.zeros(n, dtype=bool)
    indptr, indices = adj.indptr, adj.indices
    for i in order.tolist():
        if kept[indices[indptr[i]:indptr[i + 1]]].any():
            keep[i] = False
        else:
            kept[i] = True
    return keep


def thin_crowded(samples, topology, pitch, priority, limit=CROWDED_BELOW, cache=None):
    """(samples, removed count): ``samples`` without the points crowding a kept one.

    samples: :class:`~.samples.Samples` on ``topology``; pitch: d, mm; priority: (N,) float,
    lower is kept first (the distance of the point's row from the seed).
    """
    n = len(samples.points)
    if n < 2:
        return samples, 0
    found = creases_mod.find(topology, pitch)
    regions = None if found is None else found.region[samples.tri]
    pairs = crowded_pairs(samples.points, pitch, found, regions, limit, cache)
    if len(pairs) == 0:
        return samples, 0
    keep = keep_mask(n, pairs, priority)
    removed = int(n - keep.sum())
    return (subset(samples, keep) if removed else samples), removed


def fill_samples(topology, pitch, seed=1, cache=None):
    """(samples (s, 3) mm, triangles (s,)), read-only: the surface samples
    :func:`fill_holes` looks for gaps with on ``topology`` at pitch ``pitch`` mm (a third as
    many as the quality report takes).  They do not depend on the points: kept in ``cache``
    (a dict for one run, or None: :mod:`.run_cache`), the candidate directions share them."""
    return run_cache.kept(cache, _fill_key(topology, pitch, seed),
                          lambda: _make_fill_samples(topology, pitch, seed))


def _fill_key(topology, pitch, seed):
    return ("fill samples", id(topology), round(float(pitch), 12), seed)


def _make_fill_samples(topology, pitch, seed):
    mesh = topology.mesh
    area = mesh.area()
    target = FILL_SAMPLE_SHARE * hole_sample_target(area, pitch)
    spacing = math.sqrt(area / target)
    made = sample_surface(mesh, spacing, max_samples=int(math.ceil(target)), seed=seed)
    for a in made:
        a.setflags(write=False)
    return made


def fill_holes(samples, topology, pitch, margin=0.0, limit=CROWDED_BELOW, seed=1, cache=None):
    """(samples, added count): ``samples`` with a point added in every gap that has room.

    A surface sample farther than ``limit · d`` (along the surface) from every point and
    farther than max(0.75 d, margin) from the boundary is a candidate; candidates are taken
    farthest from the points first, each kept unless a kept one is closer than ``limit · d``.
    Each added point goes right after its nearest point, in that point's row and chain (so a
    row's points keep their order for the machining tours).  samples: on ``topology``;
    cache: a dict for one run, or None (:func:`fill_samples`).
    """
    n = len(samples.points)
    mesh = topology.mesh
    area = mesh.area()
    if n == 0 or not area > 0:
        return samples, 0
    cand, cand_tri = fill_samples(topology, pitch, seed, cache)
    found = creases_mod.find(topology, pitch)
    grid = grid_search.grid_kept(samples.points, GRID_CELL * pitch, cache)
    tree = LazyTree(samples.points) if grid is not None else point_tree(samples.points)
    upper = limit * pitch
    free = np.flatnonzero(~creases_mod.covered(found, cand, cand_tri, samples.points,
                                               samples.tri, tree, upper, grid))
    # the boundary distance only of the few samples far from every point (it costs more
    # than the query: a fine pattern has almost none)
    keep_out = max(HOLE_MARGIN * pitch, margin)
    if len(free):
        inner = distance_to_boundary(cand[free], topology,
                                     resolution=boundary_resolution(topology, pitch),
                                     max_distance=keep_out) > keep_out
        free = free[inner]
    if len(free) == 0:
        return samples, 0
    cand, cand_tri = cand[free], cand_tri[free]
    # the candidates are farther than limit · d from every point: most have one within 2 d
    gap, near = nearest_point(cand, tree, grid, FILL_NEAREST_WITHIN * pitch)
    cand_regions = None if found is None else found.region[cand_tri]
    pairs = crowded_pairs(cand, pitch, found, cand_regions, limit)
    chosen = np.flatnonzero(keep_mask(len(cand), pairs, -gap))
    pts, tri, near = cand[chosen], cand_tri[chosen], near[chosen]
    bary = barycentric_on(mesh, pts, tri)
    order = np.argsort(np.concatenate([np.arange(n, dtype=np.float64), near + 0.5]),
                       kind="stable")
    info = dict(samples.info)
    merged = Samples(np.concatenate([samples.tri, tri])[order],
                     np.concatenate([samples.bary, bary])[order],
                     np.concatenate([samples.points, pts])[order],
                     np.concatenate([samples.row, samples.row[near]])[order],
                     np.concatenate([samples.chain, samples.chain[near]])[order], info,
                     topology=samples.topology)
    return merged, int(len(chosen))

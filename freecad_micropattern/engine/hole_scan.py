"""The holes figure's surface samples, placed only where the figure needs their coordinates.

The quality report's holes figure asks, of about 30 area-uniform samples a pattern point,
whether each lies farther than ``HOLE_MARGIN · d`` from the boundary and whether a point is
within ``HOLE_RADIUS · d`` of it.  Placed all at once and asked one question after the
other, the 47 k glass at 0.5 mm wrote 1.4 M sample coordinates and read them back twice.
Here the samples are kept as their :class:`~.surface_sampling.SamplePlan` (each triangle's
share and the random numbers): the margin is asked of the samples on triangles near the
boundary only (the others are wholly farther from it), placed for that; the points are asked
by a compiled loop that places a triangle's samples in a scratch buffer and looks each up in
the points' grid at once; and only the samples no point covers are placed for the report.
The same samples and the same answers as placing them all (``tests/test_hole_scan.py``);
without numba, or where the report measures across creases, every sample is placed as before
(:meth:`HoleSamples.arrays`).
"""

from dataclasses import dataclass, field

import numpy as np

from . import boundary_distance
from .compiled import in_threads
from .compiled import nb as _nb
from .surface_sampling import place, place_some, plan_samples

#: Triangles from which the scan runs in threads (one share a core).
PARALLEL_FROM = 20_000
#: The points the grid found for the last few samples are asked before the grid (the point
#: of the sample before first): a triangle's samples are covered by a handful of points.
#: The 47 k glass at 0.5 mm: 1.45 M samples, 520 k grid searches with the last point alone,
#: 140 k with four (0.069 -> 0.048 s in one thread, placing included; eight: 107 k, no
#: faster), measured once, not in make bench.
RECENT = 4


@dataclass
class HoleSamples:
    """The holes figure's samples of one surface for one pitch.

    mesh: the :class:`~.mesh.TriMesh` they lie on; plan: their
    :class:`~.surface_sampling.SamplePlan`, None when there are none; spacing: mm, about one
    sample per spacing²; margin: (b,) int64, rising, the samples within the margin of the
    boundary (the others are the *interior*); margin_points (b, 3) mm, margin_tri (b,) int64
    their coordinates and triangles.  Read-only.
    """

    mesh: object
    plan: object
    spacing: float
    margin: np.ndarray
    margin_points: np.ndarray
    margin_tri: np.ndarray
    _arrays: tuple = field(default=None, repr=False)

    @property
    def n(self):
        """The number of samples."""
        return 0 if self.plan is None else self.plan.n

    @property
    def interior_count(self):
        """The number of samples farther than the margin from the boundary."""
        return self.n - len(self.margin)

    def arrays(self):
        """``(samples (s, 3) mm, triangles (s,) int64, interior (s,) bool)``, every sample
        placed (kept after the first call), read-only."""
        if self._arrays is None:
            samples, tri = place(self.mesh, self.plan)
            interior = np.ones(len(samples), dtype=bool)
            interior[self.margin] = False
            for a in (samples, tri, interior):
                a.setflags(write=False)
            self._arrays = (samples, tri, interior)
        return self._arrays


def make(topology, spacing, max_samples, seed, margin, resolution):
    """The :class:`HoleSamples` of ``topology``'s mesh: about one a ``spacing``² (at most
    ``max_samples``, by :func:`~.surface_sampling.sample_surface`'s plan with ``seed``), the
    margin those within ``margin`` mm of the boundary edges (exact distances, boundary points
    ``resolution`` mm apart: :func:`~.boundary_distance.distance_to_segments`)."""
    mesh = topology.mesh
    plan = plan_samples(mesh, spacing, max_samples=max_samples, seed=seed)
    none = np.zeros(0, dtype=np.int64)
    if plan is None or len(topology.boundary_segments()) == 0:
        return _read_only(HoleSamples(mesh, plan, spacing, none, np.zeros((0, 3)), none))
    # a triangle wholly farther than the margin from the boundary has no sample within it
    near = boundary_distance.near_boundary_triangles(topology, margin)[plan.visit]
    points, tri, index = place_some(mesh, plan, np.flatnonzero(near & (plan.counts > 0)))
    close = ~(boundary_distance.distance_to_segments(
        points, topology.boundary_segments(), resolution, max_distance=margin) > margin)
    order = np.argsort(index[close], kind="stable")
    return _read_only(HoleSamples(mesh, plan, spacing, index[close][order],
                                  points[close][order], tri[close][order]))


def _read_only(made):
    for a in (made.margin, made.margin_points, made.margin_tri):
        a.setflags(write=False)
    return made


def uncovered(made, grid, radius):
    """``(index (u,) int64 rising, samples (u, 3) mm, triangles (u,) int64)``: the samples
    of ``made`` (:class:`HoleSamples`) that no point of ``grid`` (a
    :class:`~.grid_search.Grid`) is closer to than ``radius`` mm, in and out of the margin
    (the same as ``~grid.any_within(samples, radius)`` over every sample placed).  Needs
    numba (``grid`` exists only with it)."""
    plan = made.plan
    if plan is None:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    flags = np.zeros(plan.n, dtype=np.bool_)
    per = np.zeros(len(plan.counts), dtype=np.int64)
    mesh = made.mesh
    args = (plan.visit, plan.counts, plan.k, mesh.vertices, np.asarray(mesh.triangles, np.int64),
            plan.u_strat, plan.u_rest, plan.strat_at, plan.rest_at, grid.lo, grid.cell,
            float(radius), grid.table, grid.shift, grid.points, flags, per,
            int(plan.counts.max(initial=0)))
    in_threads(lambda a, b: _scan(*args, a, b), len(plan.counts), PARALLEL_FROM)
    samples, tri, index = place_some(mesh, plan, np.flatnonzero(per))
    keep = np.flatnonzero(flags[index])
    keep = keep[np.argsort(index[keep], kind="stable")]
    return index[keep], samples[keep], tri[keep]


if _nb is not None:
    from .grid_search import _squared, first_within
    from .surface_sampling import _place_triangle

    @_nb.njit(cache=True, nogil=True)
    def _covering(q0, q1, q2, radius, lo, cell, table, mask, shift, pts, last, recent, at):
        """(a point closer than ``radius`` to q or -1, the ring's new position): the point
        ``last`` asked first, then the ``recent`` ring (:data:`RECENT` points the grid found,
        the newest at ``at``), then the grid, whose find goes into the ring."""
        r2 = radius * radius
        if last >= 0 and _squared(q0, q1, q2, pts, last) < r2:
            return last, at
        for c in range(len(recent)):
            if recent[c] >= 0 and _squared(q0, q1, q2, pts, recent[c]) < r2:
                return recent[c], at
        hit = first_within(q0, q1, q2, radius, lo, cell, table, mask, shift, pts, -1)
        if hit >= 0:
            at = at + 1 if at + 1 < len(recent) else 0
            recent[at] = hit
        return hit, at

    @_nb.njit(cache=True, nogil=True)
    def _scan(visit, counts, k, vertices, triangles, u_strat, u_rest, strat_at, rest_at, lo,
              cell, radius, table, shift, pts, flags, per, most, start, stop):
        """For the visited triangles ``start..stop``: each one's samples placed in a scratch
        buffer (``most`` rows, the largest share) as :func:`_place` places them, each asked
        of the grid (:func:`_covering`: the points found for the samples before first); ``flags[i]``
        True for sample i no point is closer to than ``radius``, ``per[v]`` their number on
        visited triangle v."""
        mask = np.int64(len(table) - 1)
        buf = np.empty((most, 3))
        tri = np.empty(most, dtype=np.int64)
        o = np.empty(3)
        e1 = np.empty(3)
        e2 = np.empty(3)
        n_strat = len(u_strat)
        recent = np.full(RECENT, -1, dtype=np.int64)
        at = 0
        last = -1
        for v in range(start, stop):
            kk = k[v] * k[v]
            rest = counts[v] - kk
            _place_triangle(visit[v], k[v], rest, vertices, triangles, u_strat, u_rest,
                            strat_at[v], rest_at[v] - n_strat, buf, tri, 0, kk, o, e1, e2)
            found = 0
            for j in range(counts[v]):
                q0 = buf[j, 0]
                q1 = buf[j, 1]
                q2 = buf[j, 2]
                hit = -1
                # a sample with no coordinates is covered by none (as the grid's any_within)
                if np.isfinite(q0 + q1 + q2):
                    hit, at = _covering(q0, q1, q2, radius, lo, cell, table, mask, shift, pts,
                                        last, recent, at)
                if hit >= 0:
                    last = hit
                else:
                    flags[strat_at[v] + j if j < kk else rest_at[v] + j - kk] = True
                    found += 1
            per[v] = found

"""Pattern points located on a mesh: what every placement method returns.

:class:`Samples` says where each point is (triangle and barycentric
coordinates), where it lies in space, and which row and chain it belongs to;
the thesis methods (:mod:`.methods`) and the geodesic rows
(:mod:`.surface_rows`) both make them.
"""

from dataclasses import dataclass, field

import numpy as np

from . import levelset
from .tolerances import MARGIN_SLACK


@dataclass
class Samples:
    """Pattern points located on a mesh.

    tri:    (N,) int64 triangle index.
    bary:   (N, 3) float64 barycentric coordinates in that triangle.
    points: (N, 3) float64 mm.
    row:    (N,) int64 row (level index; triangle index for ``direct``).
    chain:  (N,) int64 chain index (triangle index for ``direct``).
    info:   dict with counts (levels, chains, closed loops, ...).
    seg, frac, segs: for slicing methods, the segment each point lies on, its
            position along it and the :class:`~.levelset.LevelSegments`; then
            ``bary`` is computed only when asked for.
    """

    tri: np.ndarray
    bary_: object
    points: np.ndarray
    row: np.ndarray
    chain: np.ndarray
    info: dict = field(default_factory=dict)
    seg: object = None
    frac: object = None
    segs: object = None
    topology: object = None

    @property
    def bary(self):
        if self.bary_ is None:
            self.bary_ = levelset.segment_weights(self.topology, self.segs, self.seg,
                                                  self.frac)
        return self.bary_


def samples_from_placed(topology, segs, placed):
    """Turn :class:`~.placement.Placed` points into :class:`Samples`."""
    tri = segs.seg_tri[placed.seg]
    row = segs.seg_level[placed.seg]
    return Samples(tri, None, placed.points, row, placed.chain, {}, placed.seg, placed.frac,
                   segs, topology)


def subset(samples, keep):
    """The samples where ``keep`` (N,) bool is True."""
    # the mask read once, each array taken by index (a mask read again for every array took
    # 0.09 s for 1.2 M points, measured once)
    at = np.flatnonzero(keep)

    def take(a):
        return None if a is None else a.take(at, axis=0)

    return Samples(take(samples.tri), take(samples.bary_), take(samples.points),
                   take(samples.row), take(samples.chain), dict(samples.info), take(samples.seg),
                   take(samples.frac), samples.segs, samples.topology)


def drop_near_boundary(samples, topology, margin):
    """(samples, dropped count): points nearer the boundary than the margin left out.

    A row may run along the boundary (where the boundary is nearly at one distance
    from the seed): the arc-length margin only guards row ends.
    """
    if not (len(topology.boundary_edges) and len(samples.points) and margin > 0):
        return samples, 0
    from .quality import distance_to_boundary

    gap = distance_to_boundary(samples.points, topology, margin / 2.0, max_distance=margin)
    keep = gap >= margin * (1.0 - MARGIN_SLACK)
    n_edge = int((~keep).sum())
    if n_edge:
        samples = subset(samples, keep)
    return samples, n_edge

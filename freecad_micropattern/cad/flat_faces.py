"""CAD faces unrolled flat for the uniformity map: (u, v) scaled to arc length, mm.

A point's (u, v) on its face is its triangle's corner parameters (from the tessellation)
weighted by its barycentric coordinates, so a sample, a point and a boundary edge are laid
out alike and a periodic face's seam stays where the triangulation cut it.  The face's map
to millimetres is, on a 65 × 65 grid over the (u, v) its triangles span,

    s(u, v) = ∫ from u_mid to u of |S_u(u', v)| du',
    t(u, v) = ∫ from v_mid to v of |S_v(u, v')| dv'

(trapezoids, then bilinear interpolation): exact along every parameter line, so a cylinder
unrolls to its true width and height and a plane keeps its shape; a sphere becomes its
sinusoidal projection (parallels true length, areas kept).  The derivatives come from
:mod:`.surface_eval` (numpy for the common surfaces, OCC otherwise: 8 450 calls a face).
"""

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from ..engine.flat_map import corner_weights
from .refine import clamp_bounds, topology_corner_uv
from .surface_eval import evaluator

#: Grid of the arc-length map, per parameter (odd: the middle line is a grid line).
GRID = 65


def _running_trapezoid(y, x, axis):
    """The trapezoid rule's running integral of ``y`` (GRID, GRID) over the nodes ``x``
    (GRID,) along ``axis``, 0 at the first node: scipy's ``cumulative_trapezoid(...,
    initial=0)`` to the bit, without importing scipy.integrate (50 ms of a new process' first
    map, for this one line)."""
    ya = np.moveaxis(y, axis, 0)
    run = np.cumsum(np.diff(x)[:, None] * (ya[1:] + ya[:-1]) / 2.0, axis=0)
    return np.moveaxis(np.concatenate([np.zeros_like(ya[:1]), run]), 0, axis)


class ArcLength:
    """``flatten(face, xyz (n, 3), tri (n,)) -> (n, 2)`` mm, the engine's flatten protocol
    (:func:`freecad_micropattern.engine.flat_map.panels`), for a :class:`Tessellation`
    ``tess`` and the engine's :class:`Topology` of it."""

    kind = "surface"

    def __init__(self, tess, topology):
        self.tess = tess
        self.topology = topology
        self.corner_uv = topology_corner_uv(tess, topology)[0]      # (m, 3, 2)
        self._maps = {}

    def uv(self, xyz, tri):
        """(n, 2) face parameters of ``xyz`` (n, 3) on triangles ``tri`` (n,)."""
        tri = np.asarray(tri, dtype=np.int64).reshape(-1)
        if len(tri) == 0:
            return np.zeros((0, 2))
        w = corner_weights(self.topology, xyz, tri)
        return np.einsum("ik,ikj->ij", w, self.corner_uv[tri])

    def face_map(self, face):
        """(s, t) interpolators of ``face`` (:class:`RegularGridInterpolator` each)."""
        if face not in self._maps:
            self._maps[face] = self._make_map(face)
        return self._maps[face]

    def _make_map(self, face):
        own = self.topology.mesh.face_ids == face
        cuv = self.corner_uv[own].reshape(-1, 2)
        lo, hi = cuv.min(axis=0), cuv.max(axis=0)
        hi = np.where(hi > lo, hi, lo + 1e-9)
        ug, vg = np.linspace(lo[0], hi[0], GRID), np.linspace(lo[1], hi[1], GRID)
        grid = np.stack(np.meshgrid(ug, vg, indexing="ij"), axis=-1).reshape(-1, 2)
        surface = self.tess.surfaces[face]
        ev = evaluator(surface, clamp_bounds(self.tess.faces[face], surface))
        _, _, su, sv = ev.evaluate(grid, derivatives=True)
        lu = np.linalg.norm(su, axis=1).reshape(GRID, GRID)             # [iu, iv]
        lv = np.linalg.norm(sv, axis=1).reshape(GRID, GRID)
        mid = GRID // 2
        s = _running_trapezoid(lu, ug, axis=0)
        s -= s[mid:mid + 1, :]
        t = _running_trapezoid(lv, vg, axis=1)
        t -= t[:, mid:mid + 1]
        make = lambda values: RegularGridInterpolator(  # noqa: E731
            (ug, vg), values, bounds_error=False, fill_value=None)
        return make(s), make(t)

    def __call__(self, face, xyz, tri):
        """(n, 2) arc-length coordinates (mm) of ``xyz`` on triangles ``tri`` of ``face``."""
        return self.of_uv(face, self.uv(xyz, tri))

    def of_uv(self, face, uv):
        """(n, 2) arc-length coordinates (mm) of face parameters ``uv`` (n, 2) (linear
        beyond the face's range: a region carried across a seam)."""
        if len(uv) == 0:
            return np.zeros((0, 2))
        s, t = self.face_map(face)
        return np.stack([s(uv), t(uv)], axis=1)

    def periods(self, face):
        """(u period or None, v period or None): the periods the face wraps (a full
        cylinder's u), None where it does not."""
        bounds = clamp_bounds(self.tess.faces[face], self.tess.surfaces[face])
        surface = self.tess.surfaces[face]
        out = []
        for k, name in ((0, "UPeriod"), (2, "VPeriod")):
            wraps = bounds[k] == -np.inf
            out.append(float(getattr(surface, name)()) if wraps else None)
        return tuple(out)


def unwrap(values, period):
    """``values`` (n,) of a periodic parameter shifted by whole periods so the largest gap
    between them falls where the seam is not: a region across the seam becomes contiguous.
    Unchanged when ``period`` is None or the largest gap is the one across the seam."""
    if period is None or len(values) < 2:
        return values
    order = np.sort(values)
    gaps = np.diff(order)
    i = int(np.argmax(gaps))
    across = order[0] + period - order[-1]
    if gaps[i] <= across:
        return values
    return np.where(values <= order[i], values + period, values)


def name_regions(flatten, figures, detail, labels):
    """Name the face and the (u, v) box of every hole region the report lists.

    flatten: an :class:`ArcLength`; figures: the quality figures, whose
    ``hole_regions_largest`` entries (region i is entry i; ``worst_region`` is entry 0) get,
    in place, ``face`` as its label, ``face_index``, and ``u_mm``/``v_mm`` [lo, hi], the
    region's box on the face's arc-length map (a region across a periodic face's seam is
    carried over it: its box then reaches past the map's edge, and ``across_seam`` is
    true); detail: the :class:`QualityDetail`."""
    face_of = flatten.topology.mesh.face_ids[detail.hole_tri]
    for i, entry in enumerate(figures.get("hole_regions_largest") or []):
        face = entry.get("face")
        if face is None or isinstance(face, str):
            continue
        mine = np.flatnonzero((detail.regions.label == i) & (face_of == face))
        uv = flatten.uv(detail.holes[mine], detail.hole_tri[mine])
        before = uv.copy()
        for k, period in enumerate(flatten.periods(face)):
            if len(uv):
                uv[:, k] = unwrap(uv[:, k], period)
        st = flatten.of_uv(face, uv)
        entry["across_seam"] = bool(np.any(uv != before))
        entry["face_index"] = int(face)
        entry["face"] = labels[face] if face < len(labels) else "Face%d" % (face + 1)
        if len(st):
            entry["u_mm"] = [float(st[:, 0].min()), float(st[:, 0].max())]
            entry["v_mm"] = [float(st[:, 1].min()), float(st[:, 1].max())]

"""Which texture features can be built directly and which need Booleans.

After the rims are solved every feature is classified: crossing the face
boundary or a periodic seam, overlapping a neighbour, too close to one (its
rim grown by :data:`build.RIM_MARGIN` touches the other's), or cut through
the wall (refused).  :func:`plan_direct` then picks the features whose
faces are built directly (:mod:`.build`); the rest are cut by Booleans.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ...engine.tolerances import OCC_CONFUSION, RAY_START_OFFSET
from ..freecad_env import import_freecad
from . import build
from .errors import TextureError
from .surface import RIM_SAMPLES, local_frames, solve_rims

FreeCAD, Part, Mesh, MeshPart = import_freecad()


@dataclass
class Rims:
    """The rims of N features, M = :data:`surface.RIM_SAMPLES` samples each.

    uv: (N, M, 2) rim parameters on the feature's face; points: (N, M, 3) mm;
    converged: (N,) bool, the rim equation was solved; left: (N,) bool, the
    rim left the face's parameter range; kappa: (N, M) normal curvature (1/mm)
    in each sampled direction; e1, e2: (N, 3) tangent frame; scales: face
    index -> metric scale of its (u, v) (:func:`build.metric_scale`).
    """

    uv: np.ndarray
    points: np.ndarray
    converged: np.ndarray
    left: np.ndarray
    kappa: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    scales: dict

    def grown_uv(self, loc, sel):
        """(k, M, 2) rims of the features ``sel`` grown by :data:`build.RIM_MARGIN` in (u, v)."""
        centre = loc.uv[sel][:, None, :]
        return centre + build.RIM_MARGIN * (self.uv[sel] - centre)


def solve_all_rims(infos, loc, spec):
    """:class:`Rims` of every located feature (``loc``: :class:`surface.Located`)."""
    n, m = len(loc.points), RIM_SAMPLES
    rims = Rims(np.zeros((n, m, 2)), np.zeros((n, m, 3)), np.zeros(n, dtype=bool),
                np.zeros(n, dtype=bool), np.zeros((n, m)), np.zeros((n, 3)), np.zeros((n, 3)), {})
    for k, info in enumerate(infos):
        sel = np.flatnonzero(loc.face == k)
        if not len(sel):
            continue
        fr = local_frames(info, loc.uv[sel], loc.normals[sel], m)
        ruv, rq, ok, out = solve_rims(info, spec, loc.uv[sel], loc.points[sel], loc.normals[sel],
                                      fr)
        rims.uv[sel], rims.points[sel], rims.converged[sel], rims.left[sel] = ruv, rq, ok, out
        rims.kappa[sel] = fr.kappa
        rims.e1[sel], rims.e2[sel] = fr.e1, fr.e2
        rims.scales[k] = build.metric_scale(fr)
    return rims


@dataclass
class Classes:
    """Per-feature classification, each (N,) bool, and the overlapping pairs (m, 2) int64."""

    boundary: np.ndarray
    seam: np.ndarray
    overlapping: np.ndarray
    too_close: np.ndarray
    skipped: np.ndarray
    pairs: np.ndarray


def overlaps(points, rim_points, frames_e1, frames_e2):
    """Pairs (i, j) of features whose rims overlap (i < j), as an (m, 2) array."""
    from matplotlib.path import Path

    n = len(points)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    radius = np.max(np.linalg.norm(rim_points - points[:, None, :], axis=2), axis=1)
    tree = cKDTree(points)
    cand = tree.query_pairs(2.0 * float(radius.max()), output_type="ndarray")
    if len(cand) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    dist = np.linalg.norm(points[cand[:, 0]] - points[cand[:, 1]], axis=1)
    near = cand[dist < radius[cand[:, 0]] + radius[cand[:, 1]]]
    out = []
    for i, j in near.tolist():
        e1, e2, p = frames_e1[i], frames_e2[i], points[i]
        own = np.column_stack([(rim_points[i] - p) @ e1, (rim_points[i] - p) @ e2])
        other = np.column_stack([(rim_points[j] - p) @ e1, (rim_points[j] - p) @ e2])
        if Path(own).contains_points(other).any() or Path(other).contains_points(own).any():
            out.append((i, j))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def groups(n, pairs):
    """Connected groups (lists of indices, size > 1) of an undirected pair list."""
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs.tolist():
        a, b = root(i), root(j)
        if a != b:
            parent[a] = b
    out = {}
    for i in set(pairs.reshape(-1).tolist()):
        out.setdefault(root(i), []).append(i)
    return [sorted(g) for g in out.values()]


def through_wall(solid, spec, points, normals, own):
    """Indices of cut features whose axis meets another face of the solid within their depth.

    The segment from each point down to its deepest point (plus 2 % of D)
    is tested against the faces (other than its own, ``own`` indices into
    ``solid.Faces``) whose bounding boxes it enters; ``isInside`` is not
    used because OpenCASCADE's classifier misjudges points near B-spline
    faces.
    """
    if spec.fuse or len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    reach = spec.reach + 0.02 * spec.radius
    start = points - RAY_START_OFFSET * normals
    end = points - reach * normals
    lo = np.minimum(start, end) - OCC_CONFUSION
    hi = np.maximum(start, end) + OCC_CONFUSION
    bad = set()
    for j, face in enumerate(solid.Faces):
        bb = face.BoundBox
        hit = np.flatnonzero((lo[:, 0] <= bb.XMax) & (hi[:, 0] >= bb.XMin) &
                             (lo[:, 1] <= bb.YMax) & (hi[:, 1] >= bb.YMin) &
                             (lo[:, 2] <= bb.ZMax) & (hi[:, 2] >= bb.ZMin) & (own != j))
        for i in hit.tolist():
            if i in bad:
                continue
            seg = Part.LineSegment(FreeCAD.Vector(*start[i]), FreeCAD.Vector(*end[i])).toShape()
            if seg.distToShape(face)[0] <= OCC_CONFUSION:
                bad.add(i)
    return np.array(sorted(bad), dtype=np.int64)


def _boundary_and_seam(infos, loc, rims):
    """((N,) bool, (N,) bool): the grown rim leaves the face; it only leaves it across a seam."""
    n = len(loc.points)
    boundary = rims.left.copy()
    seam = np.zeros(n, dtype=bool)
    for k, info in enumerate(infos):
        sel = np.flatnonzero((loc.face == k) & ~rims.left)
        if not len(sel):
            continue
        flat = rims.grown_uv(loc, sel).reshape(-1, 2)
        inside = info.inside(flat)
        pu, pv = info.periods
        shifted = inside.copy()
        for du, dv in ((pu, 0.0), (-pu, 0.0), (0.0, pv), (0.0, -pv)):
            if du or dv:
                shifted |= info.inside(flat + np.array([du, dv]))
        inside = inside.reshape(len(sel), RIM_SAMPLES).all(axis=1)
        shifted = shifted.reshape(len(sel), RIM_SAMPLES).all(axis=1)
        boundary[sel] = ~inside & ~shifted
        seam[sel] = ~inside & shifted
    return boundary, seam


def classify(solid, spec, infos, loc, rims, given):
    """:class:`Classes` of the located features; ``given``: (N, 3) the pattern's own points.

    Raises :class:`TextureError` (setting ``depth``) when a cut feature would go
    through the wall of the part.
    """
    n = len(loc.points)
    p = loc.points
    boundary, seam = _boundary_and_seam(infos, loc, rims)
    pairs = overlaps(p, rims.points, rims.e1, rims.e2)
    overlapping = np.zeros(n, dtype=bool)
    overlapping[pairs.reshape(-1)] = True
    grown_pts = p[:, None, :] + build.RIM_MARGIN * (rims.points - p[:, None, :])
    close_pairs = overlaps(p, grown_pts, rims.e1, rims.e2)
    too_close = np.zeros(n, dtype=bool)
    too_close[close_pairs.reshape(-1)] = True
    too_close &= ~overlapping
    skipped = boundary & spec.skip_boundary
    own = np.array([infos[k].index for k in loc.face], dtype=np.int64)
    deep = through_wall(solid, spec, p[~skipped], loc.normals[~skipped], own[~skipped])
    if len(deep):
        where = np.flatnonzero(~skipped)[deep]
        q = given[where[0]]
        raise TextureError(
            "depth %g mm%s is larger than the wall under %d of %d features (e.g. at "
            "(%.4g, %.4g, %.4g)): the feature would go through the part; use a smaller "
            "depth or pattern other faces"
            % (spec.depth, " plus a %.3g mm drill point" % spec.tip if spec.tip else "",
               len(deep), n, q[0], q[1], q[2]), setting="depth")
    return Classes(boundary, seam, overlapping, too_close, skipped, pairs)


def warnings_of(spec, cls):
    """The report's warnings about overlapping and boundary features (list of str)."""
    out = []
    if cls.pairs.shape[0]:
        out.append("%d pairs of neighbouring features overlap (%d features); they are "
                   "built by Booleans and reported, the overlap is counted once"
                   % (cls.pairs.shape[0], int(cls.overlapping.sum())))
    if cls.boundary.any():
        out.append("%d features cross the face boundary%s"
                   % (int(cls.boundary.sum()), " and were skipped" if spec.skip_boundary else
                      "; they are cut by Booleans (use skip_boundary to leave them out)"))
    return out


@dataclass
class Plan:
    """How each feature is made: direct (N,) bool, built directly; crossing (N,) bool, a tile
    border or the face boundary is too near for a direct build; tiles (N,) int64 tile ids;
    tiled: the strategy tiles the faces; untiled: 0-based indices of the faces that could not
    be tiled (their features went to the Booleans)."""

    direct: np.ndarray
    crossing: np.ndarray
    tiles: np.ndarray
    tiled: bool
    untiled: list = field(default_factory=list)

    def boolean(self, cls):
        """(N,) bool: the features cut (or fused) by Booleans."""
        return ~self.direct & ~cls.skipped

    def status(self, cls):
        """(N,) int8 per feature: 0 built directly, 1 by Boolean, 2 skipped."""
        return np.where(self.direct, 0, np.where(cls.skipped, 2, 1)).astype(np.int8)


def plan_direct(spec, infos, loc, rims, cls):
    """The :class:`Plan`: tiles, and which features ``auto`` builds directly.

    A feature is built directly on a plane (sphere, hole, cone) or as a
    spherical or conical feature on a curved face when its rim converged, stays on its
    face away from the seam, overlaps nothing and its grown rim crosses no
    tile border.
    """
    n = len(loc.points)
    plan = Plan(np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64),
                spec.strategy in ("auto", "boolean"))
    if not plan.tiled:
        return plan
    for k, info in enumerate(infos):
        sel = np.flatnonzero((loc.face == k) & ~cls.skipped)
        if not len(sel):
            continue
        xy = loc.uv[sel] * rims.scales[k]
        plan.tiles[sel] = build.tile_ids(xy, spec.tile_size)
        ok_kind = (spec.feature in ("sphere", "hole", "cone")) if info.planar else \
            (spec.feature in ("sphere", "cone"))
        if spec.strategy != "auto" or not ok_kind:
            continue
        cand = rims.converged[sel] & ~cls.boundary[sel] & ~cls.seam[sel] & \
            ~cls.overlapping[sel] & ~cls.too_close[sel]
        grown = rims.grown_uv(loc, sel)
        cross = build.crossing_tiles(xy, plan.tiles[sel], grown * rims.scales[k],
                                     np.arange(len(sel)))
        plan.crossing[sel] = cross & cand
        plan.direct[sel] = cand & ~cross
    return plan

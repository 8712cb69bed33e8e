"""Texturing a solid: a feature (dimple, hole, cone, bump, user tool) at every pattern point.

``texture_solid(solid, points, normals, spec)`` returns a :class:`TextureResult`
whose ``shape`` is one new solid and whose ``report`` says what was made and
how it was checked: ``isValid()``, one solid, and the volume change against
the sum of the features' own volumes (exact on planes, to 1e-3 relative on
curved faces, see :mod:`.texture_tools`).  Nothing is changed when an input
is bad: a pattern point that is not on the solid, D ≤ 0, a depth that goes
through the wall raise :class:`TextureError` before any geometry is made.

How the solid is built (speed by construction, measured in
docs/benchmarks.md) is in :mod:`.texture_build`.  ``texture_file`` is the
command line's ``texture``: load, pattern, texture, write STEP atomically,
read it back and compare the volume.

Example::

    from freecad_micropattern.cad.texture import TextureSpec, texture_solid
    spec = TextureSpec(feature="sphere", diameter=0.1, depth=0.01)
    result = texture_solid(solid, pattern.points, pattern.normals, spec,
                           faces=[f for _, f in faces], face_ids=pattern.face_ids)
    result.shape.exportStep("textured.step"); result.report["volume"]
"""

import math
import os
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import texture_build as build
from .freecad_env import import_freecad
from .texture_surface import RIM_SAMPLES, FaceInfo, local_frames, locate, solve_rims
from .texture_tools import (STRATEGIES, TextureCancelled, TextureError, TextureSpec,
                            feature_volumes, local_tool, placed, planar_volume)

FreeCAD, Part, Mesh, MeshPart = import_freecad()

__all__ = ["TextureSpec", "TextureResult", "TextureError", "TextureCancelled", "TextureCheckError",
           "texture_solid", "texture_file", "load_tool", "export_step", "pitch_for", "STRATEGIES"]

#: Relative tolerance of the volume check on planar and on curved faces.
VOLUME_TOLERANCE_PLANAR = 1e-6
VOLUME_TOLERANCE_CURVED = 1e-3
#: Features listed one by one in a report (counts are always complete).
LISTED = 200
#: Overlapping features whose union volume is computed exactly for the check.
EXACT_OVERLAP_LIMIT = 2000
#: Features made by Booleans that are measured by one Boolean difference when the solid's
#: own volume is not precise enough (about 25 ms a feature on a curved face).
EXACT_BOOLEAN_LIMIT = 500


class TextureCheckError(RuntimeError):
    """The textured solid failed its own checks (a bug: please report); ``report`` has the figures."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


@dataclass
class TextureResult:
    """shape: the textured solid; report: JSON-serialisable dict (see :func:`texture_solid`);
    status: (N,) int8 per pattern point, 0 built directly, 1 by Boolean, 2 skipped."""

    shape: object
    report: dict
    status: np.ndarray = field(default=None, repr=False)


def pitch_for(diameter, density, layout="square"):
    """The pattern pitch (mm) that gives features of ``diameter`` an area ``density`` (0-1)."""
    from ..engine.settings import Settings

    return Settings(dimple_diameter=diameter, density=density,
                    layout=layout if layout != "auto" else "square").pitch


# ---------------------------------------------------------------- inputs

def one_solid(shape, what="the part"):
    """The single solid of ``shape`` (a Solid, or a compound/compsolid holding one)."""
    if shape is None or not isinstance(shape, Part.Shape) or shape.isNull():
        raise TextureError("%s has no shape to texture" % what)
    solids = shape.Solids
    if len(solids) != 1:
        raise TextureError("%s must be one solid to texture; it holds %d solids%s"
                           % (what, len(solids), "" if solids else
                              " (only %d faces: make it a closed solid first)" % len(shape.Faces)))
    return solids[0]


def face_index(solid, face):
    """Index in ``solid.Faces`` of ``face`` (the same face, or one with the same geometry)."""
    faces = solid.Faces
    for i, f in enumerate(faces):
        if f.isSame(face):
            return i
    area, com = face.Area, face.CenterOfMass
    kind = type(face.Surface).__name__
    for i, f in enumerate(faces):
        if type(f.Surface).__name__ != kind:
            continue
        if abs(f.Area - area) <= 1e-7 * max(1.0, area) and (f.CenterOfMass - com).Length <= 1e-6:
            return i
    return None


def _face_list(faces):
    out = []
    for item in faces:
        out.append(item[1] if isinstance(item, tuple) else item)
    return out


def _listed(indices):
    idx = [int(i) for i in np.asarray(indices).reshape(-1)[:LISTED]]
    return idx


# ---------------------------------------------------------------- classification

def _overlaps(points, rim_points, frames_e1, frames_e2):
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


def _groups(n, pairs):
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
    groups = {}
    for i in set(pairs.reshape(-1).tolist()):
        groups.setdefault(root(i), []).append(i)
    return [sorted(g) for g in groups.values()]


def _through_wall(solid, spec, points, normals, own):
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
    start = points - 1e-6 * normals
    end = points - reach * normals
    lo = np.minimum(start, end) - 1e-7
    hi = np.maximum(start, end) + 1e-7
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
            if seg.distToShape(face)[0] <= 1e-7:
                bad.add(i)
    return np.array(sorted(bad), dtype=np.int64)


# ---------------------------------------------------------------- the run

def texture_solid(solid, points, normals, spec, faces=None, face_ids=None, progress=None,
                  cancel=None, tolerance=None):
    """Make the textured solid.

    solid: a ``Part.Shape`` holding one solid; points, normals: (N, 3) mm and
    outward unit normals of the pattern; spec: :class:`TextureSpec`; faces:
    the pattern's faces (``Part.Face`` or ``(label, face)``; default: every
    face of the solid) and face_ids: (N,) index into ``faces`` per point;
    progress(fraction, text) and cancel() -> bool: see
    :class:`texture_build.Steps`; tolerance: how far (mm) a point may be from
    its face (default max(1e-3, D/10)); points are moved onto the face.

    The report holds: ``features`` (counts: total, direct, boolean,
    skipped_boundary, boundary, seam, overlapping, too_close, crossing_tiles,
    other), ``overlaps`` (pairs), ``boundary`` (indices), ``volume``
    (before, after, change, expected, relative_error, tolerance, ok, note),
    ``valid``, ``solids``, ``timings`` and ``warnings``.
    """
    t_start = time.perf_counter()
    timings = {}
    steps = build.Steps(progress, cancel)
    if not isinstance(spec, TextureSpec):
        raise TextureError("spec must be a TextureSpec, got %r" % type(spec).__name__)
    solid = one_solid(solid)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(points) != len(normals):
        raise TextureError("the pattern has %d points but %d normals" % (len(points), len(normals)))
    if len(points) == 0:
        raise TextureError("the pattern has no points: nothing to texture")
    if not np.all(np.isfinite(points)) or not np.all(np.isfinite(normals)):
        raise TextureError("the pattern has points or normals that are not finite numbers")
    warnings = []
    steps.stage(0.0, 0.05)
    steps.tick(0.0, "checking the solid")
    with build.timed(timings, "check_input"):
        if not solid.isValid():
            raise TextureError("the solid to texture is not valid (Part > Check geometry shows "
                               "why); repair it first")
        volume_before = float(solid.Volume)
    # faces and points
    with build.timed(timings, "locate"):
        if faces is None:
            indices = list(range(len(solid.Faces)))
            face_of = None
        else:
            given = _face_list(faces)
            indices, pattern_to_info = [], []
            for j, f in enumerate(given):
                i = face_index(solid, f)
                if i is None:
                    raise TextureError("face %d of the pattern (%s, %.4g mm²) is not a face of "
                                       "the solid: the pattern was made on another part"
                                       % (j + 1, type(f.Surface).__name__, f.Area))
                if i not in indices:
                    indices.append(i)
                pattern_to_info.append(indices.index(i))
            face_of = None
            if face_ids is not None:
                ids = np.asarray(face_ids, dtype=np.int64).reshape(-1)
                if len(ids) and (ids.min() < 0 or ids.max() >= len(pattern_to_info)):
                    raise TextureError("face ids of the pattern run from %d to %d but it has "
                                       "%d faces" % (ids.min(), ids.max(), len(pattern_to_info)))
                face_of = np.asarray(pattern_to_info, dtype=np.int64)[ids]
        infos = [FaceInfo.of(i, solid.Faces[i]) for i in indices]
        tol = tolerance if tolerance is not None else max(1e-3, spec.diameter / 10.0)
        loc = locate(infos, points, normals, face_of, tol)
    n_total = len(points)
    steps.tick(0.5, "features: rims")
    p, nrm = loc.points, loc.normals
    M = RIM_SAMPLES
    rim_uv = np.zeros((n_total, M, 2))
    rim_pts = np.zeros((n_total, M, 3))
    converged = np.zeros(n_total, dtype=bool)
    left = np.zeros(n_total, dtype=bool)
    kappa = np.zeros((n_total, M))
    e1 = np.zeros((n_total, 3))
    e2 = np.zeros((n_total, 3))
    scales = {}
    with build.timed(timings, "rims"):
        for k, info in enumerate(infos):
            sel = np.flatnonzero(loc.face == k)
            if not len(sel):
                continue
            fr = local_frames(info, loc.uv[sel], nrm[sel], M)
            ruv, rq, ok, out = solve_rims(info, spec, loc.uv[sel], p[sel], nrm[sel], fr)
            rim_uv[sel], rim_pts[sel], converged[sel], left[sel] = ruv, rq, ok, out
            kappa[sel] = fr.kappa
            e1[sel], e2[sel] = fr.e1, fr.e2
            scales[k] = build.metric_scale(fr)
    # boundary, seam, overlap, wall
    with build.timed(timings, "classify"):
        boundary = left.copy()
        seam = np.zeros(n_total, dtype=bool)
        for k, info in enumerate(infos):
            sel = np.flatnonzero((loc.face == k) & ~left)
            if not len(sel):
                continue
            centre = loc.uv[sel][:, None, :]
            grown = centre + build.RIM_MARGIN * (rim_uv[sel] - centre)
            flat = grown.reshape(-1, 2)
            inside = info.inside(flat)
            pu, pv = info.periods
            shifted = inside.copy()
            for du, dv in ((pu, 0.0), (-pu, 0.0), (0.0, pv), (0.0, -pv)):
                if du or dv:
                    shifted |= info.inside(flat + np.array([du, dv]))
            inside = inside.reshape(len(sel), M).all(axis=1)
            shifted = shifted.reshape(len(sel), M).all(axis=1)
            boundary[sel] = ~inside & ~shifted
            seam[sel] = ~inside & shifted
        pairs = _overlaps(p, rim_pts, e1, e2)
        overlapping = np.zeros(n_total, dtype=bool)
        overlapping[pairs.reshape(-1)] = True
        grown_pts = p[:, None, :] + build.RIM_MARGIN * (rim_pts - p[:, None, :])
        close_pairs = _overlaps(p, grown_pts, e1, e2)
        too_close = np.zeros(n_total, dtype=bool)
        too_close[close_pairs.reshape(-1)] = True
        too_close &= ~overlapping
        skipped = boundary & spec.skip_boundary
        own = np.array([infos[k].index for k in loc.face], dtype=np.int64)
        deep = _through_wall(solid, spec, p[~skipped], nrm[~skipped], own[~skipped])
        if len(deep):
            where = np.flatnonzero(~skipped)[deep]
            q = points[where[0]]
            raise TextureError(
                "depth %g mm%s is larger than the wall under %d of %d features (e.g. at "
                "(%.4g, %.4g, %.4g)): the feature would go through the part; use a smaller "
                "--depth or pattern other faces"
                % (spec.depth, " plus a %.3g mm drill point" % spec.tip if spec.tip else "",
                   len(deep), n_total, q[0], q[1], q[2]))
    if pairs.shape[0]:
        warnings.append("%d pairs of neighbouring features overlap (%d features); they are "
                        "built by Booleans and reported, the overlap is counted once"
                        % (pairs.shape[0], int(overlapping.sum())))
    if boundary.any():
        warnings.append("%d features cross the face boundary%s"
                        % (int(boundary.sum()), " and were skipped" if spec.skip_boundary else
                           "; they are cut by Booleans (use skip_boundary to leave them out)"))
    # which features can be built directly
    direct = np.zeros(n_total, dtype=bool)
    crossing = np.zeros(n_total, dtype=bool)
    tiles = np.zeros(n_total, dtype=np.int64)
    tiled = spec.strategy in ("auto", "boolean")
    if tiled:
        for k, info in enumerate(infos):
            sel = np.flatnonzero((loc.face == k) & ~skipped)
            if not len(sel):
                continue
            xy = loc.uv[sel] * scales[k]
            tiles[sel] = build.tile_ids(xy, spec.tile_size)
            ok_kind = (spec.feature in ("sphere", "hole", "cone")) if info.planar else \
                (spec.feature == "sphere")
            if spec.strategy != "auto" or not ok_kind:
                continue
            cand = converged[sel] & ~boundary[sel] & ~seam[sel] & ~overlapping[sel] & \
                ~too_close[sel]
            grown = loc.uv[sel][:, None, :] + build.RIM_MARGIN * (rim_uv[sel] - loc.uv[sel][:, None, :])
            cross = build.crossing_tiles(xy, tiles[sel], grown * scales[k], np.arange(len(sel)))
            crossing[sel] = cross & cand
            direct[sel] = cand & ~cross
    boolean = ~direct & ~skipped
    status = np.where(direct, 0, np.where(skipped, 2, 1)).astype(np.int8)
    steps.tick(1.0, "features classified")

    # ---- build
    shape = solid
    built_direct = np.zeros(n_total, dtype=bool)
    edges, ffaces = {}, {}
    split = None
    used = [k for k in range(len(infos))
            if tiled and len(np.unique(tiles[(loc.face == k) & ~skipped])) > 1]
    if tiled and (used or direct.any()):
        steps.stage(0.05, 0.15)
        steps.tick(0.0, "tiles")
        with build.timed(timings, "tiles"):
            rebuild = sorted(set(used) | {k for k in range(len(infos))
                                          if np.any(direct & (loc.face == k))})
            rebuilt, rfaces = build.rebuild_on_surfaces(solid, [infos[k] for k in rebuild])
            borders = []
            for k in rebuild:
                sel = np.flatnonzero((loc.face == k) & ~skipped)
                xy = loc.uv[sel] * scales[k]
                grown = (rim_uv[sel] - loc.uv[sel][:, None, :]) * scales[k]
                radius = np.max(np.linalg.norm(grown, axis=2), axis=1)
                curves = build.border_curves(infos[k], xy, tiles[sel], scales[k], radius)
                near = build.border_clearance(curves, xy, radius, scales[k])
                crossing[sel[near & direct[sel]]] = True
                direct[sel[near]] = False
                borders.append([c.toShape(infos[k].surface) for c in curves])
            all_faces = list(rebuilt.Faces)
            split, pieces = build.split_faces(all_faces, [infos[k].index for k in rebuild], borders)
            piece_list, piece_face, assignment = [], [], np.full(n_total, -1, dtype=np.int64)
            for k, face_pieces in zip(rebuild, pieces):
                sel = np.flatnonzero(direct & (loc.face == k))
                got = build.assign_pieces(face_pieces, loc.uv[sel], tiles[sel])
                good = got >= 0
                assignment[sel[good]] = got[good] + len(piece_list)
                piece_list.extend(face_pieces)
                piece_face.extend([k] * len(face_pieces))
            lost = direct & (assignment < 0)
            if lost.any():
                direct &= ~lost
        shape = split
    if direct.any():
        steps.stage(0.15, 0.55)
        failed = []
        with build.timed(timings, "features"):
            fit = build.rim_fit_matrix(2.0 * np.pi * np.arange(M) / M)
            alpha = build.rim_alpha(spec) if spec.feature == "sphere" else None
            planar_tool = None
            order = np.flatnonzero(direct)
            for count, i in enumerate(order):
                info = infos[loc.face[i]]
                try:
                    if info.planar:
                        if planar_tool is None:
                            planar_tool = build.PlanarTool(spec)
                        e, fs = planar_tool.feature(p[i], nrm[i])
                    else:
                        e, fs = build.curved_sphere_feature(info, spec, rim_uv[i], fit, p[i],
                                                            nrm[i], alpha)
                except (Part.OCCError, TextureError, RuntimeError, ValueError):
                    failed.append(i)
                    continue
                edges[i], ffaces[i] = e, fs
                if count % 200 == 0:
                    steps.tick(count / max(1, len(order)), "features %d of %d"
                               % (count, len(order)))
            for i in failed:
                direct[i] = False
                assignment[i] = -1
        steps.stage(0.55, 0.65)
        with build.timed(timings, "assemble"):
            sel = np.flatnonzero(direct)
            local_edges = [edges[i] for i in sel]
            local_faces = [ffaces[i] for i in sel]
            shape = build.assemble(split, piece_list, assignment[sel], local_edges, local_faces,
                                   steps, np.array(piece_face))
            built_direct[sel] = True
    boolean = ~direct & ~skipped
    status = np.where(direct, 0, np.where(skipped, 2, 1)).astype(np.int8)

    above = _tool_reach(spec, p, nrm, rim_pts, boolean)
    if boolean.any():
        steps.stage(0.65, 0.9)
        with build.timed(timings, "boolean"):
            idx = np.flatnonzero(boolean)
            idx = idx[build.spatial_order(p[idx], math.sqrt(spec.chunk_size) * 2.0 * spec.diameter)]
            proto = local_tool(spec, above)
            tools = [placed(proto, p[i], nrm[i]) for i in idx]
            mode = {"single": "single", "onebyone": "onebyone"}.get(spec.strategy, "tiled")
            shape = build.boolean_features(shape, tools, spec.fuse, spec.chunk_size, steps, mode)

    # ---- checks
    steps.stage(0.9, 1.0)
    steps.tick(0.0, "checking the result")
    report = {
        "spec": spec.as_dict(),
        "faces": [{"index": info.index + 1, "surface": info.kind,
                   "features": int(np.count_nonzero(loc.face == k))} for k, info in enumerate(infos)],
        "features": {
            "total": int(n_total),
            "direct": int(np.count_nonzero(direct)),
            "boolean": int(np.count_nonzero(boolean)),
            "skipped_boundary": int(np.count_nonzero(skipped)),
            "boundary": int(np.count_nonzero(boundary)),
            "seam": int(np.count_nonzero(seam)),
            "overlapping": int(np.count_nonzero(overlapping)),
            "too_close": int(np.count_nonzero(too_close)),
            "crossing_tiles": int(np.count_nonzero(crossing)),
        },
        "overlaps": {"pairs": int(pairs.shape[0]), "listed": pairs[:LISTED].tolist()},
        "boundary": {"count": int(np.count_nonzero(boundary)), "skipped": bool(spec.skip_boundary),
                     "listed": _listed(np.flatnonzero(boundary))},
        "point_offset_max_mm": float(loc.offset.max()) if n_total else 0.0,
        "normal_deviation_max_deg": float(np.degrees(np.arccos(np.clip(loc.normal_dot.min(), -1, 1)))),
        "warnings": warnings,
    }
    if report["normal_deviation_max_deg"] > 1.0:
        warnings.append("pattern normals differ from the exact face normals by up to %.2f°; the "
                        "features follow the exact normals" % report["normal_deviation_max_deg"])
    with build.timed(timings, "check"):
        solid_out = shape
        if solid_out.ShapeType != "Solid" and len(solid_out.Solids) == 1:
            solid_out = solid_out.Solids[0]
        n_solids = len(shape.Solids)
        kinds = {"sphere": ("Sphere",), "cone": ("Cone",), "hole": ("Cylinder",)}.get(spec.feature)
        if kinds:
            own = sum(1 for f in solid_out.Faces if type(f.Surface).__name__ in kinds)
            before_own = sum(1 for f in solid.Faces if type(f.Surface).__name__ in kinds)
            report["feature_faces"] = own - before_own
        valid = bool(solid_out.isValid()) if spec.check else None
        volume_after = float(solid_out.Volume)
        report["solids"] = n_solids
        report["valid"] = valid
        lens_data = (edges, ffaces) if direct.any() else ({}, {})
        report["volume"] = _volume_check(solid, spec, infos, loc, kappa, built_direct | boolean,
                                         boundary & ~skipped, overlapping & ~skipped, pairs, above,
                                         volume_before, volume_after,
                                         lambda: _lens_volumes(spec, infos, loc, direct, *lens_data),
                                         lambda: (solid_out.cut(solid) if spec.fuse
                                                  else solid.cut(solid_out)).Volume)
    timings["total"] = time.perf_counter() - t_start
    report["timings"] = timings
    problems = []
    if n_solids != 1:
        problems.append("the result holds %d solids instead of 1" % n_solids)
    if spec.check and not valid:
        problems.append("the result is not a valid solid (isValid() is False)")
    built_count = int(np.count_nonzero(built_direct | boolean))
    if "feature_faces" in report and report["feature_faces"] < built_count:
        problems.append("the result has %d feature faces for %d features"
                        % (report["feature_faces"], built_count))
    vol = report["volume"]
    if vol.get("ok") is False:
        problems.append("the volume changed by %.9g mm³ but the features account for %.9g mm³ "
                        "(relative error %.2e, tolerance %.0e)"
                        % (vol["change"], vol["expected"], vol["relative_error"], vol["tolerance"]))
    if problems:
        raise TextureCheckError("texture check failed: " + "; ".join(problems), report)
    steps.tick(1.0, "done")
    return TextureResult(solid_out, report, status)


def _tool_reach(spec, p, nrm, rim_pts, which):
    """How far (mm) Boolean tools reach past the surface, so they cross it cleanly."""
    if not np.any(which):
        return max(0.25 * spec.reach, 0.02 * spec.radius)
    rise = spec.sign * np.einsum("kmj,kj->km", rim_pts[which] - p[which][:, None, :], nrm[which])
    top = float(np.nanmax(rise)) if rise.size else 0.0
    return max(0.25 * spec.reach, 2.0 * max(top, 0.0) + 0.05 * spec.radius)


def _lens_volumes(spec, infos, loc, direct, edges, faces):
    """(indices, volumes) of the directly built features, each measured on its own.

    The volume between a feature's faces and the part of the original face
    inside its rim (the same rim edge): the material the feature removes or
    adds, integrated by OpenCASCADE on a small closed surface.
    """
    idx = np.flatnonzero(direct)
    out = np.zeros(len(idx))
    for j, i in enumerate(idx):
        info = infos[loc.face[i]]
        disc = Part.Face(info.surface, Part.Wire([edges[i]]))
        u, v = loc.uv[i]
        try:
            up = np.dot(np.array(tuple(disc.normalAt(u, v))), loc.normals[i])
        except Part.OCCError:
            up = 1.0
        if (up > 0) != (spec.sign > 0):
            disc = disc.reversed()
        own = [f.reversed() for f in faces[i]] if spec.sign > 0 else list(faces[i])
        out[j] = Part.makeCompound([disc] + own).Volume
    return idx, out


#: OpenCASCADE's Volume of a solid is a Gauss integration over its faces; on curved faces
#: with many holes its error was measured up to 1.6e-6 of the body's volume (a cylinder
#: r 10 × 20 with 314 bumps: 1.2e-3 of their total), so this much is taken as its accuracy.
OCC_VOLUME_ACCURACY = 1e-5


def _volume_check(solid, spec, infos, loc, kappa, built, boundary, overlapping, pairs, above,
                  before, after, local=None, difference=None):
    """The expected volume change against the measured one.

    The measured change is the solid's volume before minus after (after minus
    before for a fuse), as FreeCAD shows it.  When that misses the tolerance
    on a curved face but by less than OpenCASCADE's own integration accuracy
    (:data:`OCC_VOLUME_ACCURACY` × the body's volume), the directly built
    features are measured one by one (``local()``) and must then match.
    """
    n = len(loc.points)
    vol = np.zeros(n)
    planar = np.array([infos[k].planar for k in loc.face], dtype=bool)
    vol[planar] = planar_volume(spec)
    curved = ~planar
    if curved.any():
        vol[curved] = feature_volumes(spec, kappa[curved])
    exact_needed = built & (boundary | ~np.isfinite(vol))
    notes = []
    proto = None
    count_exact = 0
    if exact_needed.any():
        proto = local_tool(spec, above)
        for i in np.flatnonzero(exact_needed):
            tool = placed(proto, loc.points[i], loc.normals[i])
            part = tool.cut(solid) if spec.fuse else tool.common(solid)
            vol[i] = float(part.Volume)
            count_exact += 1
        notes.append("%d boundary or user-tool features measured one by one with Booleans"
                     % count_exact)
    groups = _groups(n, pairs) if pairs.shape[0] else []
    checked = True
    in_groups = sum(len(g) for g in groups)
    if groups and in_groups <= EXACT_OVERLAP_LIMIT:
        proto = proto or local_tool(spec, above)
        for g in groups:
            g = [i for i in g if built[i]]
            if not g:
                continue
            tools = [placed(proto, loc.points[i], loc.normals[i]) for i in g]
            union = tools[0].fuse(tools[1:]) if len(tools) > 1 else tools[0]
            part = union.cut(solid) if spec.fuse else union.common(solid)
            vol[g] = 0.0
            vol[g[0]] = float(part.Volume)
        notes.append("%d overlapping features counted by the exact volume of their union"
                     % in_groups)
    elif groups:
        checked = False
        notes.append("%d features overlap: too many for an exact union, the volume is not "
                     "checked" % in_groups)
    expected = float(np.sum(vol[built]))
    change = (after - before) if spec.fuse else (before - after)
    rel = (change - expected) / expected if expected > 0 else float("nan")
    tol = VOLUME_TOLERANCE_PLANAR if bool(np.all(planar[built])) else VOLUME_TOLERANCE_CURVED
    ok = bool(abs(rel) <= tol) if (checked and np.isfinite(rel)) else None
    out = {"before_mm3": before, "after_mm3": after, "change": change, "expected": expected,
           "relative_error": rel, "measured_relative_error": rel,
           "tolerance": tol, "ok": ok, "checked_by": "solid volume",
           "notes": notes, "per_feature_planar_mm3": planar_volume(spec)}
    noise = OCC_VOLUME_ACCURACY * abs(before)
    # Measure the features themselves when the solid's volume misses the tolerance by no more
    # than OpenCASCADE's own accuracy (about 1 ms a feature, so only then).
    if ok is False and abs(change - expected) <= noise:
        notes.append("the solid's volume misses the tolerance by less than OpenCASCADE's "
                     "integration accuracy (%.0e of %.6g mm³)" % (OCC_VOLUME_ACCURACY, before))
        idx, lens = local() if local is not None else (np.zeros(0, dtype=np.int64), None)
        others = built.copy()
        others[idx] = False
        if not len(idx) and 0 < np.count_nonzero(others) <= EXACT_BOOLEAN_LIMIT and \
                difference is not None:
            measured = float(difference())
            rel_diff = (measured - expected) / expected if expected > 0 else float("nan")
            out.update({"difference": measured, "difference_relative_error": rel_diff,
                        "ok": bool(abs(rel_diff) <= tol), "measured_relative_error": rel_diff,
                        "checked_by": "Boolean difference of the solid before and after"})
            notes.append("the material between the solid before and after (one Boolean) was "
                         "measured: %.9g mm³" % measured)
        elif len(idx) and not np.any(others):
            per = (lens - vol[idx]) / np.where(vol[idx] > 0, vol[idx], 1.0)
            measured = float(lens.sum())
            rel_local = (measured - expected) / expected if expected > 0 else float("nan")
            out.update({"feature_sum": measured, "feature_relative_error": rel_local,
                        "feature_relative_error_max": float(np.max(np.abs(per))),
                        "ok": bool(abs(rel_local) <= tol), "measured_relative_error": rel_local,
                        "checked_by": "features one by one"})
            notes.append("the %d features were measured one by one (each feature's faces with the "
                         "part of the face inside its rim)" % len(idx))
        else:
            out.update({"ok": None, "checked_by": "not decidable"})
            notes.append("%d features made by Booleans cannot be measured one by one: the volume "
                         "is within OpenCASCADE's accuracy but not checked to the tolerance"
                         % int(np.count_nonzero(others)))
    return out


# ---------------------------------------------------------------- files

def load_tool(path):
    """A tool solid from a STEP/IGES/BREP/FCStd file (its own frame: z along the normal)."""
    from .loading import final_objects, load_cad

    model = load_cad(path)
    shapes = [o.shape for o in final_objects(model)]
    solids = [s for shape in shapes for s in shape.Solids]
    if len(solids) != 1:
        raise TextureError("%s: a tool file must hold exactly one solid, it holds %d"
                           % (path, len(solids)))
    return solids[0]


def export_step(shape, path):
    """Write ``shape`` to a STEP file atomically (temporary file in the same folder, renamed)."""
    from ..engine.writers import check_writable

    name = check_writable(path)
    folder = os.path.dirname(name)
    handle, tmp = tempfile.mkstemp(prefix=".texture-", suffix=".step", dir=folder)
    os.close(handle)
    try:
        shape.exportStep(tmp)
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise TextureError("%s: FreeCAD wrote no STEP data" % name)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)          # mkstemp makes 0600; a STEP file is shared
        os.replace(tmp, name)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return name


def step_roundtrip(path, volume):
    """Read a written STEP back: {"solids", "volume_mm3", "relative_difference"}."""
    shape = Part.read(path)
    v = float(sum(s.Volume for s in shape.Solids))
    return {"solids": len(shape.Solids), "volume_mm3": v,
            "relative_difference": (v - volume) / volume if volume else float("nan")}


def find_solid(model, faces):
    """The solid of a loaded CAD model that holds the chosen faces (``(label, face)`` list)."""
    from .loading import final_objects

    candidates = []
    for obj in final_objects(model):
        for s in obj.shape.Solids:
            candidates.append(s)
    for obj in model.objects:
        for s in obj.shape.Solids:
            if not any(s.isSame(c) for c in candidates):
                candidates.append(s)
    face_list = _face_list(faces)
    for s in candidates:
        if all(face_index(s, f) is not None for f in face_list):
            return s
    if not candidates:
        raise TextureError("%s holds no solid: texturing needs a closed solid" % model.path)
    raise TextureError("the selected faces do not all belong to one solid of %s; select faces "
                       "of one solid" % model.path)


def parse_feature(text):
    """``sphere``, ``hole``, ``cone`` or ``tool:FILE`` -> (kind, path or None)."""
    raw = str(text).strip()
    if raw.lower().startswith("tool:"):
        path = raw[5:].strip()
        if not path:
            raise TextureError("write the tool as tool:FILE (a STEP/IGES/BREP/FCStd solid)")
        return "tool", path
    if raw.lower() not in ("sphere", "hole", "cone"):
        raise TextureError("--feature must be sphere, hole, cone or tool:FILE, got %r" % text)
    return raw.lower(), None


def texture_command(input_path, settings, feature, diameter, depth, out, report_path,
                    faces="all", fuse=False, skip_boundary=False, drill_point=True,
                    point_angle=118.0, strategy="auto", tile_size=64, progress=None,
                    version=""):
    """The command line's ``texture``: pattern, texture, write STEP and the JSON report.

    Everything is checked before geometry is made; the STEP file is written
    atomically and read back (volume compared).  Returns the report dict.
    A :class:`TextureCheckError` still writes the report (with
    ``"status": "failed checks"``) but no STEP file.
    """
    from ..engine import writers

    kind, tool_path = parse_feature(feature)
    tool_shape = load_tool(tool_path) if tool_path else None
    spec = TextureSpec(feature=kind, diameter=diameter, depth=depth, fuse=bool(fuse),
                       drill_point=bool(drill_point), point_angle=float(point_angle),
                       tool_shape=tool_shape, tool_name=os.path.basename(tool_path) if tool_path
                       else None, skip_boundary=bool(skip_boundary), strategy=strategy,
                       tile_size=int(tile_size))
    if spec.diameter > settings.pitch:
        message = ("the feature diameter %g mm is larger than the pitch %g mm: neighbouring "
                   "features overlap" % (spec.diameter, settings.pitch))
    else:
        message = None
    report = {"tool": {"name": "MicroPattern", "version": version, "command": "texture"},
              "input": input_path, "faces": faces,
              "outputs": {"step": out, "report": report_path},
              "settings": settings.as_dict(), "texture": spec.as_dict()}
    t0 = time.perf_counter()
    try:
        result, pattern, timings = texture_file(input_path, settings, spec, faces=faces,
                                                progress=progress)
    except TextureCheckError as exc:
        report.update({"status": "failed checks", "error": str(exc), "result": exc.report})
        writers.write_json(report_path, report)
        raise
    t = time.perf_counter()
    export_step(result.shape, out)
    timings["write_step"] = time.perf_counter() - t
    t = time.perf_counter()
    back = step_roundtrip(out, float(result.shape.Volume))
    timings["read_back"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    rep = result.report
    if message:
        rep["warnings"].insert(0, message)
    report.update({
        "status": "ok",
        "pattern": {"points": int(pattern.count), "pitch_mm": float(settings.pitch),
                    "coverage": pattern.quality.get("coverage"),
                    "timings": pattern.timings},
        "result": rep,
        "step_roundtrip": back,
        "timings": timings,
    })
    if back["solids"] != 1 or abs(back["relative_difference"]) > 1e-6:
        report["status"] = "failed checks"
        writers.write_json(report_path, report)
        os.remove(out)
        raise TextureCheckError("the STEP file read back as %d solids with volume %.9g mm³ "
                                "(written: %.9g mm³)" % (back["solids"], back["volume_mm3"],
                                                          float(result.shape.Volume)), rep)
    writers.write_json(report_path, report)
    return report


def texture_file(path, settings, spec, faces="all", progress=None, cancel=None):
    """Pattern the faces of a CAD file and texture its solid.

    Returns ``(TextureResult, CadPatternResult, timings)``.
    """
    from .faces import select_faces
    from .loading import load_cad
    from .run import pattern_faces

    timings = {}
    t = time.perf_counter()
    model = load_cad(path)
    chosen = select_faces(model, faces)
    solid = find_solid(model, chosen)
    timings["load"] = time.perf_counter() - t
    t = time.perf_counter()
    pattern = pattern_faces(chosen, settings, check=0)
    timings["pattern"] = time.perf_counter() - t
    if pattern.count == 0:
        raise TextureError("the pattern placed no points on %s with pitch %g mm; use a smaller "
                           "pitch" % (faces, settings.pitch))
    t = time.perf_counter()
    result = texture_solid(solid, pattern.points, pattern.normals, spec, faces=chosen,
                           face_ids=pattern.face_ids, progress=progress, cancel=cancel)
    timings["texture"] = time.perf_counter() - t
    return result, pattern, timings

"""Texturing a solid: a feature (dimple, hole, cone, bump, user tool) at every pattern point.

``texture_solid(solid, points, normals, spec)`` returns a :class:`TextureResult`
whose ``shape`` is one new solid and whose ``report`` says what was made and
how it was checked: ``isValid()``, one solid, and the volume change against
the sum of the features' own volumes (exact on planes, to 1e-3 relative on
curved faces, see :mod:`.tools` and :mod:`.checks`).  Nothing is changed when
an input is bad: a pattern point that is not on the solid, D ≤ 0, a depth
that goes through the wall raise :class:`TextureError` before any geometry
is made.

The run goes in timed phases: check the input, locate the points on the
faces (:mod:`.surface`), solve the rims and classify the features
(:mod:`.classify`), tile the faces and build the direct features, cut the
rest by Booleans (:mod:`.construct`, geometry in :mod:`.build`; speed by
construction, measured in docs/benchmarks.md), check the result
(:mod:`.checks`).

Example::

    from freecad_micropattern.cad.texture import TextureSpec, texture_solid
    spec = TextureSpec(feature="sphere", diameter=0.1, depth=0.01)
    result = texture_solid(solid, pattern.points, pattern.normals, spec,
                           faces=[f for _, f in faces], face_ids=pattern.face_ids)
    result.shape.exportStep("textured.step"); result.report["volume"]
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ...engine.tolerances import FACE_LOOKUP_AREA_EPS, FACE_LOOKUP_CENTRE_EPS, ON_FACE_TOLERANCE
from ..freecad_env import import_freecad
from . import build
from .checks import (boolean_volumes, check_shape, feature_faces, lens_volumes, make_report,
                     raise_problems, volume_check)
from .classify import classify, plan_direct, solve_all_rims, warnings_of
from .construct import (assemble, build_direct, cut_booleans, split_tiles, tiled_faces,
                        tool_reach)
from .errors import TextureError
from .spec import TextureSpec
from .surface import FaceInfo, locate, seam_clear_directions

FreeCAD, Part, Mesh, MeshPart = import_freecad()


@dataclass
class TextureResult:
    """shape: the textured solid; report: JSON-serialisable dict (see :func:`texture_solid`);
    status: (N,) int8 per pattern point, 0 built directly, 1 by Boolean, 2 skipped."""

    shape: object
    report: dict
    status: np.ndarray = field(default=None, repr=False)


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
        if abs(f.Area - area) <= FACE_LOOKUP_AREA_EPS * max(1.0, area) and \
                (f.CenterOfMass - com).Length <= FACE_LOOKUP_CENTRE_EPS:
            return i
    return None


def face_list_of(faces):
    """The ``Part.Face`` of each entry of ``faces`` (a face or a ``(label, face)`` pair)."""
    out = []
    for item in faces:
        out.append(item[1] if isinstance(item, tuple) else item)
    return out


def _checked_pattern(solid, points, normals, spec):
    """``(solid, points (N, 3), normals (N, 3))`` as float64 arrays, or :class:`TextureError`."""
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
    return solid, points, normals


def _solid_faces(solid, faces, face_ids):
    """``(indices into solid.Faces, face_of (N,) int64 or None)`` of the pattern's faces."""
    if faces is None:
        return list(range(len(solid.Faces))), None
    indices, pattern_to_info = [], []
    for j, f in enumerate(face_list_of(faces)):
        i = face_index(solid, f)
        if i is None:
            raise TextureError("face %d of the pattern (%s, %.4g mm²) is not a face of "
                               "the solid: the pattern was made on another part"
                               % (j + 1, type(f.Surface).__name__, f.Area))
        if i not in indices:
            indices.append(i)
        pattern_to_info.append(indices.index(i))
    if face_ids is None:
        return indices, None
    ids = np.asarray(face_ids, dtype=np.int64).reshape(-1)
    if len(ids) and (ids.min() < 0 or ids.max() >= len(pattern_to_info)):
        raise TextureError("face ids of the pattern run from %d to %d but it has "
                           "%d faces" % (ids.min(), ids.max(), len(pattern_to_info)))
    return indices, np.asarray(pattern_to_info, dtype=np.int64)[ids]


def _locate(solid, points, normals, spec, faces, face_ids, tolerance):
    """``(infos, loc)``: the :class:`surface.FaceInfo` of the textured faces and the points on
    them (:class:`surface.Located`)."""
    indices, face_of = _solid_faces(solid, faces, face_ids)
    infos = [FaceInfo.of(i, solid.Faces[i]) for i in indices]
    tol = tolerance if tolerance is not None else max(ON_FACE_TOLERANCE, spec.diameter / 10.0)
    return infos, locate(infos, points, normals, face_of, tol)


# ---------------------------------------------------------------- the run

def _occ_failure(spec, infos, exc):
    """The :class:`TextureError` of an OpenCASCADE failure while building: which faces, what
    it said, what to try."""
    faces = ", ".join("Face%d (%s)" % (i.index + 1, type(i.face.Surface).__name__)
                      for i in infos[:6]) + (" and %d more" % (len(infos) - 6)
                                             if len(infos) > 6 else "")
    return TextureError("OpenCASCADE could not build the %s features on %s: %s; try the "
                        "boolean strategy, a smaller tile size or leaving out the features on "
                        "the face boundary" % (spec.feature, faces, str(exc) or type(exc).__name__))


#: Turns tried for the Boolean tools until every feature has its face: None is the shortest
#: rotation from +Z to the normal (it keeps the tool's seam in the plane of the normal and
#: world z); numbers are degrees about each normal from halfway between the face's u and v
#: directions (:func:`.surface.seam_clear_directions`).  OpenCASCADE's cut leaves a tool
#: out without a word when the seams meet badly, and where that happens differs between
#: 7.6 and 7.8: a revolved cone lost its dimple on the seam with the first, a cylinder with
#: its seam turned lost three with a fixed 37° turn.
SEAM_TURNS_DEG = (None, 0.0, 37.0, 71.0)


def _cut_checked(shape, solid, spec, infos, loc, boolean, above, steps, plain, expected):
    """:func:`cut_booleans` with the tools' seams turned away from the faces' (see
    :data:`SEAM_TURNS_DEG`): the first turn that leaves ``expected`` feature faces."""
    idx = np.flatnonzero(boolean)
    n = loc.normals[idx]
    out = clear = None
    for deg in SEAM_TURNS_DEG:
        across = None
        if deg is not None:
            if clear is None:                # only when the first cut lost a feature
                clear = seam_clear_directions(infos, loc, idx)
            t = math.radians(deg)
            across = np.zeros((len(loc.points), 3))
            across[idx] = clear * math.cos(t) + np.cross(n, clear) * math.sin(t)
        out = cut_booleans(shape, spec, loc, boolean, above, steps, plain, across)
        count = feature_faces(out, solid, spec)
        if count is None or count >= expected:
            break
    return out


def _build_direct_features(solid, spec, infos, loc, rims, cls, plan, steps, timings):
    """``(shape, built_direct (N,) bool, edges, faces)`` after tiling and the direct build."""
    shape = solid
    built_direct = np.zeros(len(loc.points), dtype=bool)
    edges, faces, tiles = {}, {}, None
    rebuild = tiled_faces(infos, loc, cls, plan)
    while rebuild:
        steps.stage(0.05, 0.15)
        steps.tick(0.0, "tiles")
        try:
            with build.timed(timings, "tiles"):
                tiles = split_tiles(solid, infos, loc, rims, cls, plan, rebuild)
        except build.FaceRebuildError as exc:
            # that face cannot be tiled: its features are cut by Booleans instead
            k = next(k for k in rebuild if infos[k].index == exc.index)
            rebuild = [j for j in rebuild if j != k]
            plan.direct[loc.face == k] = False
            plan.untiled.append(infos[k].index)
            continue
        shape = tiles.split
        break
    if plan.direct.any():
        steps.stage(0.15, 0.55)
        with build.timed(timings, "features"):
            edges, faces = build_direct(spec, infos, loc, rims, plan, tiles, steps)
        steps.stage(0.55, 0.65)
        with build.timed(timings, "assemble"):
            shape = assemble(tiles, plan, edges, faces, steps)
            built_direct[plan.direct] = True
    return shape, built_direct, edges, faces


def _checked_result(shape, solid, spec, infos, loc, rims, cls, plan, built, above, before,
                    edges, faces, report):
    """The one textured solid; fills ``report`` (solids, valid, volume)."""
    solid_out = check_shape(shape, solid, spec, report)
    after = float(solid_out.Volume)
    boolean = plan.boolean(cls)
    report["volume"] = volume_check(
        solid, spec, infos, loc, rims.kappa, built | boolean, cls.boundary & ~cls.skipped,
        cls.pairs, above, before, after,
        lambda: lens_volumes(spec, infos, loc, plan.direct, edges, faces),
        lambda: (solid_out.cut(solid) if spec.fuse else solid.cut(solid_out)).Volume,
        lambda which, guess: None if np.any(cls.overlapping[which])
        else boolean_volumes(solid, spec, loc, which, above, guess))
    return solid_out


def texture_solid(solid, points, normals, spec, faces=None, face_ids=None, progress=None,
                  cancel=None, tolerance=None):
    """Make the textured solid.

    solid: a ``Part.Shape`` holding one solid; points, normals: (N, 3) mm and
    outward unit normals of the pattern; spec: :class:`TextureSpec`; faces:
    the pattern's faces (``Part.Face`` or ``(label, face)``; default: every
    face of the solid) and face_ids: (N,) index into ``faces`` per point;
    progress(fraction, text) and cancel() -> bool: see
    :class:`build.Steps`; tolerance: how far (mm) a point may be from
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
    solid, points, normals = _checked_pattern(solid, points, normals, spec)
    steps.stage(0.0, 0.05)
    steps.tick(0.0, "checking the solid")
    with build.timed(timings, "check_input"):
        if not solid.isValid():
            raise TextureError("the solid to texture is not valid (Part > Check geometry shows "
                               "why); repair it first")
        volume_before = float(solid.Volume)
    with build.timed(timings, "locate"):
        infos, loc = _locate(solid, points, normals, spec, faces, face_ids, tolerance)
    steps.tick(0.5, "features: rims")
    with build.timed(timings, "rims"):
        rims = solve_all_rims(infos, loc, spec)
    with build.timed(timings, "classify"):
        cls = classify(solid, spec, infos, loc, rims, points)
    warnings = warnings_of(spec, cls)
    plan = plan_direct(spec, infos, loc, rims, cls)
    steps.tick(1.0, "features classified")
    try:
        shape, built_direct, edges, faces = _build_direct_features(solid, spec, infos, loc, rims,
                                                                   cls, plan, steps, timings)
        boolean = plan.boolean(cls)
        status = plan.status(cls)
        above = tool_reach(spec, loc.points, loc.normals, rims.points, boolean)
        if boolean.any():
            steps.stage(0.65, 0.9)
            with build.timed(timings, "boolean"):
                shape = _cut_checked(shape, solid, spec, infos, loc, boolean, above, steps,
                                     ~(cls.boundary | cls.overlapping | cls.too_close),
                                     int(np.count_nonzero(built_direct | boolean)))
    except Part.OCCError as exc:
        raise _occ_failure(spec, infos, exc) from None
    steps.stage(0.9, 1.0)
    steps.tick(0.0, "checking the result")
    for index in plan.untiled:
        warnings.append("Face%d could not be cut into tiles on its own surface (rebuilt from "
                        "its wires it was another face); its features were cut by Booleans"
                        % (index + 1))
    report = make_report(spec, infos, loc, cls, plan, warnings)
    with build.timed(timings, "check"):
        solid_out = _checked_result(shape, solid, spec, infos, loc, rims, cls, plan, built_direct,
                                    above, volume_before, edges, faces, report)
    timings["total"] = time.perf_counter() - t_start
    report["timings"] = timings
    raise_problems(spec, report, int(np.count_nonzero(built_direct | boolean)))
    steps.tick(1.0, "done")
    return TextureResult(solid_out, report, status)

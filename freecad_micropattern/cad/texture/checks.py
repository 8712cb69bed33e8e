"""Checking a textured solid: the report, validity, one solid, and the volume change.

The volume removed (or added) must equal the sum of the features' own
volumes (:mod:`.tools`): to :data:`VOLUME_TOLERANCE_PLANAR` relative on
planes, :data:`VOLUME_TOLERANCE_CURVED` on curved faces.  Boundary features
and user tools are measured one by one with Booleans, overlapping ones by
the volume of their union.  A failed check raises
:class:`~.errors.TextureCheckError` with the report.
"""

import numpy as np

from ...engine.tolerances import (OCC_VOLUME_ACCURACY, VOLUME_TOLERANCE_CURVED,
                                  VOLUME_TOLERANCE_PLANAR)
from ..freecad_env import import_freecad
from .classify import groups
from .errors import TextureCheckError
from .measure import measured_one_by_one, sanity_guess, union_volumes
from .tools import closed_form_error, feature_volumes, planar_volume

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Features listed one by one in a report (counts are always complete).
LISTED = 200
#: Overlapping features whose union volume is computed exactly for the check.
EXACT_OVERLAP_LIMIT = 2000
#: Features made by Booleans that are measured by one Boolean difference when the solid's
#: own volume is not precise enough (about 25 ms a feature on a curved face).
EXACT_BOOLEAN_LIMIT = 500


def _listed(indices):
    return [int(i) for i in np.asarray(indices).reshape(-1)[:LISTED]]


def make_report(spec, infos, loc, cls, plan, warnings):
    """The report's counts, overlaps, boundary and point figures (JSON-serialisable dict).

    ``warnings`` (list of str) becomes the report's list, and gets one more when
    the pattern's normals differ from the exact ones by more than 1°.
    """
    n_total = len(loc.points)
    direct, boolean = plan.direct, plan.boolean(cls)
    count = np.count_nonzero
    report = {
        "spec": spec.as_dict(),
        "faces": [{"index": info.index + 1, "surface": info.kind,
                   "features": int(count(loc.face == k))} for k, info in enumerate(infos)],
        "features": {
            "total": int(n_total),
            "direct": int(count(direct)),
            "boolean": int(count(boolean)),
            "skipped_boundary": int(count(cls.skipped)),
            "boundary": int(count(cls.boundary)),
            "seam": int(count(cls.seam)),
            "overlapping": int(count(cls.overlapping)),
            "too_close": int(count(cls.too_close)),
            "crossing_tiles": int(count(plan.crossing)),
        },
        "overlaps": {"pairs": int(cls.pairs.shape[0]), "listed": cls.pairs[:LISTED].tolist()},
        "boundary": {"count": int(count(cls.boundary)), "skipped": bool(spec.skip_boundary),
                     "listed": _listed(np.flatnonzero(cls.boundary))},
        "point_offset_max_mm": float(loc.offset.max()) if n_total else 0.0,
        "normal_deviation_max_deg": float(np.degrees(np.arccos(np.clip(loc.normal_dot.min(),
                                                                       -1, 1)))),
        "warnings": warnings,
    }
    if report["normal_deviation_max_deg"] > 1.0:
        warnings.append("pattern normals differ from the exact face normals by up to %.2f°; the "
                        "features follow the exact normals" % report["normal_deviation_max_deg"])
    return report


def feature_faces(shape, solid, spec):
    """Faces of the feature's own kind (sphere, cone, cylinder) that ``shape`` has more than
    ``solid``, or None for a feature without one kind (a tool)."""
    kinds = {"sphere": ("Sphere",), "cone": ("Cone",), "hole": ("Cylinder",)}.get(spec.feature)
    if not kinds:
        return None
    own = sum(1 for f in shape.Faces if type(f.Surface).__name__ in kinds)
    return own - sum(1 for f in solid.Faces if type(f.Surface).__name__ in kinds)


def check_shape(shape, solid, spec, report):
    """The one solid of ``shape`` (the textured result); adds ``feature_faces``, ``solids`` and
    ``valid`` to ``report``."""
    solid_out = shape
    if solid_out.ShapeType != "Solid" and len(solid_out.Solids) == 1:
        solid_out = solid_out.Solids[0]
    count = feature_faces(solid_out, solid, spec)
    if count is not None:
        report["feature_faces"] = count
    report["solids"] = len(shape.Solids)
    report["valid"] = bool(solid_out.isValid()) if spec.check else None
    return solid_out


def raise_problems(spec, report, built_count):
    """Raise :class:`TextureCheckError` when the result failed a check (``report`` complete)."""
    problems = []
    if report["solids"] != 1:
        problems.append("the result holds %d solids instead of 1" % report["solids"])
    if spec.check and not report["valid"]:
        problems.append("the result is not a valid solid (isValid() is False)")
    if "feature_faces" in report and report["feature_faces"] < built_count:
        problems.append("the result has %d feature faces for %d features"
                        % (report["feature_faces"], built_count))
    vol = report["volume"]
    if vol.get("ok") is False:
        problems.append(_volume_problem(report))
    if problems:
        raise TextureCheckError("texture check failed: " + "; ".join(problems), report)


def measured_change(volume):
    """mm³ the features removed (added) by the measure that decided the report's ``volume``
    dict: the features one by one, one Boolean difference, or the solid's volume change."""
    for key in ("feature_sum", "difference"):
        if volume.get(key) is not None:
            return float(volume[key])
    return float(volume["change"])


def _volume_problem(report):
    """What a failed volume check says: the faces, the measure that decided, and the feature
    farthest from its own volume when they were measured one by one."""
    vol = report["volume"]
    faces = ", ".join("Face%d (%s, %d features)" % (f["index"], f["surface"], f["features"])
                      for f in report["faces"][:6])
    if vol["checked_by"] == "features one by one":
        text = ("measured one by one, the features on %s remove %.9g mm³ but account for %.9g "
                "mm³" % (faces, vol["feature_sum"], vol["expected"]))
    else:
        text = ("the volume changed by %.9g mm³ but the features on %s account for %.9g mm³"
                % (vol["change"], faces, vol["expected"]))
    text += " (relative error %.2e, tolerance %.0e)" % (vol["measured_relative_error"],
                                                       vol["tolerance"])
    if "worst_feature" in vol:
        text += "; the farthest from its own volume is feature %d on %s at (%s) mm, %.1e off" % (
            vol["worst_feature"] + 1, vol["worst_feature_face"],
            ", ".join("%.4g" % c for c in vol["worst_feature_point"]),
            vol["feature_relative_error_max"])
    return text


def lens_volumes(spec, infos, loc, direct, edges, faces):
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


def _by_booleans(solid, spec, loc, vol, guess, which, unknown, above, notes):
    """Measure the features ``which`` one by one (:func:`.measure.measured_one_by_one`); a
    boundary or user-tool feature (``unknown`` (N,) bool: no closed form) whose Boolean
    failed has no expected volume (NaN), a large one keeps its closed form; says so in
    ``notes``."""
    if not which.any():
        return
    failed = measured_one_by_one(solid, spec, loc, vol, which, above, guess)
    notes.append("%d boundary, user-tool or large features measured one by one with Booleans"
                 % np.count_nonzero(which & ~failed))
    if failed.any():
        vol[failed & unknown] = np.nan
        notes.append("%d features' own Booleans failed (OpenCASCADE gave no sound part): %s"
                     % (np.count_nonzero(failed), "the volume is not checked"
                        if np.isnan(vol[failed]).any() else "their closed forms are used"))


def expected_volumes(solid, spec, infos, loc, kappa, built, boundary, pairs, above):
    """``(vol (N,) mm³, guess (N,) mm³, planar (N,) bool, checked, notes)``: what each
    feature should change.

    From the closed forms (:func:`tools.feature_volumes`, ``guess``: NaN where
    they do not apply); boundary features, user tools on curved faces and
    features large for the surface's curvature (the closed form may miss by
    more than the tolerance, :func:`closed_form_error`; up to
    :data:`EXACT_BOOLEAN_LIMIT` of them) by their own Boolean, overlapping groups
    by the volume of their union (unless there are more than
    :data:`EXACT_OVERLAP_LIMIT`: then ``checked`` is False).
    """
    n = len(loc.points)
    vol = np.zeros(n)
    planar = np.array([infos[k].planar for k in loc.face], dtype=bool)
    vol[planar] = planar_volume(spec)
    curved = ~planar
    bound = np.zeros(n)                     # the closed forms' relative error bound
    if curved.any():
        vol[curved] = feature_volumes(spec, kappa[curved])
        bound[curved] = closed_form_error(spec, kappa[curved])
    unknown = boundary | ~np.isfinite(vol)
    large = built & ~unknown & (bound > VOLUME_TOLERANCE_CURVED)
    guess = sanity_guess(vol, bound, ~unknown)
    notes = []
    if np.count_nonzero(large) > EXACT_BOOLEAN_LIMIT:
        notes.append("%d features are large for the surface's curvature (their closed forms "
                     "may miss by up to %.1e): too many to measure one by one"
                     % (np.count_nonzero(large), bound[large].max()))
        large[:] = False
    _by_booleans(solid, spec, loc, vol, guess, built & (unknown | large), unknown, above, notes)
    feature_groups = groups(n, pairs) if pairs.shape[0] else []
    checked = True
    in_groups = sum(len(g) for g in feature_groups)
    if feature_groups and in_groups <= EXACT_OVERLAP_LIMIT:
        union_volumes(solid, spec, loc, vol, built, feature_groups, above)
        notes.append("%d overlapping features counted by the exact volume of their union"
                     % in_groups)
    elif feature_groups:
        checked = False
        notes.append("%d features overlap: too many for an exact union, the volume is not "
                     "checked" % in_groups)
    return vol, guess, planar, checked, notes


def _relative(measured, expected):
    return (measured - expected) / expected if expected > 0 else float("nan")


def boolean_volumes(solid, spec, loc, which, above, guess):
    """mm³ the features ``which`` ((N,) bool) remove (add), each by its own Boolean with the
    untextured solid: their exact sum when no two of them overlap; None when OpenCASCADE
    gave no sound Boolean for one of them.  guess: (N,) closed forms (NaN: none)."""
    vol = np.array(guess, dtype=float)
    failed = measured_one_by_one(solid, spec, loc, vol, which, above, guess)
    return None if failed.any() else float(vol[which].sum())


def _remeasure(out, vol, guess, built, tol, why, local, difference, booleans=None):
    """The measured volume again, by the features themselves or one Boolean difference.

    Called when the solid's volume misses the tolerance by no more than
    OpenCASCADE's own accuracy, or cannot decide at all (``why``: the note
    that says which; about 1 ms a feature, so only then); updates
    ``out`` (``ok``, ``checked_by``, ``notes`` ...).  ``booleans(which, guess)``: the
    volume of the Boolean-made features ``which``, each by its own Boolean (None
    when they overlap or one fails; ``guess`` (N,): their closed forms, NaN where
    there is none), so a mix of direct and Boolean features is decided too.
    """
    notes, expected = out["notes"], out["expected"]
    notes.append(why)
    idx, lens = local() if local is not None else (np.zeros(0, dtype=np.int64), None)
    others = built.copy()
    others[idx] = False
    if len(idx):
        per = (lens - vol[idx]) / np.where(vol[idx] > 0, vol[idx], 1.0)
        worst = int(np.argmax(np.abs(per)))
        out.update({"feature_relative_error_max": float(abs(per[worst])),
                    "worst_feature": int(idx[worst])})
    if not len(idx) and 0 < np.count_nonzero(others) <= EXACT_BOOLEAN_LIMIT and \
            difference is not None:
        measured = float(difference())
        rel_diff = _relative(measured, expected)
        out.update({"difference": measured, "difference_relative_error": rel_diff,
                    "ok": bool(abs(rel_diff) <= tol), "measured_relative_error": rel_diff,
                    "checked_by": "Boolean difference of the solid before and after"})
        notes.append("the material between the solid before and after (one Boolean) was "
                     "measured: %.9g mm³" % measured)
    elif len(idx) and not np.any(others):
        measured = float(lens.sum())
        rel_local = _relative(measured, expected)
        out.update({"feature_sum": measured, "feature_relative_error": rel_local,
                    "ok": bool(abs(rel_local) <= tol), "measured_relative_error": rel_local,
                    "checked_by": "features one by one"})
        notes.append("the %d features were measured one by one (each feature's faces with the "
                     "part of the face inside its rim)" % len(idx))
    elif len(idx) and booleans is not None and \
            0 < np.count_nonzero(others) <= EXACT_BOOLEAN_LIMIT and \
            (extra := booleans(others, guess)) is not None:
        measured = float(lens.sum()) + extra
        rel_mixed = _relative(measured, expected)
        out.update({"feature_sum": measured, "feature_relative_error": rel_mixed,
                    "ok": bool(abs(rel_mixed) <= tol), "measured_relative_error": rel_mixed,
                    "checked_by": "features one by one"})
        notes.append("the %d direct features were measured one by one by their own faces, the "
                     "%d made by Booleans each by its own Boolean with the part"
                     % (len(idx), int(np.count_nonzero(others))))
    else:
        out.update({"ok": None, "checked_by": "not decidable"})
        notes.append("%d features made by Booleans cannot be measured one by one: the volume "
                     "is within OpenCASCADE's accuracy but not checked to the tolerance"
                     % int(np.count_nonzero(others)))


def volume_not_checkable(infos):
    """The names of the textured faces whose surface is a rational B-spline or Bézier patch
    (list of str; empty when OpenCASCADE's volume can check the texture).

    OpenCASCADE's Gauss integration is exact for polynomial patches, not for rational
    ones.  Measured once (not in make bench) on a sphere scaled 20 : 12 : 8: its volume
    3.5 mm³ (4.4e-4) off the exact one (the test holds it to more than 1 mm³), its half
    7.9 mm³, the same body as two faces 1.1 mm³ away from it whole; a Boolean difference
    with it 15 mm³ off for 15 mm³ of dimples."""
    out = []
    for info in infos:
        surface = info.surface
        if type(surface).__name__ in ("BSplineSurface", "BezierSurface") and \
                (surface.isURational() or surface.isVRational()):
            out.append("Face%d" % (info.index + 1))
    return out


def volume_check(solid, spec, infos, loc, kappa, built, boundary, pairs, above,
                 before, after, local=None, difference=None, booleans=None):
    """The expected volume change against the measured one (the report's ``volume`` dict).

    The measured change is the solid's volume before minus after (after minus
    before for a fuse), as FreeCAD shows it (mm³).  built, boundary: (N,) bool;
    pairs: (m, 2) overlapping features.  When the change misses the tolerance
    on a curved face but by less than OpenCASCADE's own integration accuracy
    (:data:`OCC_VOLUME_ACCURACY` × the body's volume), the directly built
    features are measured one by one (``local()``) or the material between
    the solids by one Boolean (``difference()``), and must then match.  On
    rational faces (:func:`volume_not_checkable`) the features are always
    measured one by one (never by the solid's volume or a difference).
    """
    vol, guess, planar, checked, notes = expected_volumes(solid, spec, infos, loc, kappa, built,
                                                   boundary, pairs, above)
    expected = float(np.sum(vol[built]))
    change = (after - before) if spec.fuse else (before - after)
    rel = _relative(change, expected)
    tol = VOLUME_TOLERANCE_PLANAR if bool(np.all(planar[built])) else VOLUME_TOLERANCE_CURVED
    ok = bool(abs(rel) <= tol) if (checked and np.isfinite(rel)) else None
    out = {"before_mm3": before, "after_mm3": after, "change": change, "expected": expected,
           "relative_error": rel, "measured_relative_error": rel,
           "tolerance": tol, "ok": ok, "checked_by": "solid volume",
           "notes": notes, "per_feature_planar_mm3": planar_volume(spec)}
    rational = volume_not_checkable(infos)
    if rational and checked:
        why = ("OpenCASCADE's volume is not exact on rational B-spline faces (%s): the "
               "features are checked one by one" % ", ".join(rational[:6]))
        out["solid_volume_ok"] = ok
        _remeasure(out, vol, guess, built, tol, why, local, None, booleans)
    elif ok is False and abs(change - expected) <= OCC_VOLUME_ACCURACY * abs(before):
        why = ("the solid's volume misses the tolerance by less than OpenCASCADE's "
               "integration accuracy (%.0e of %.6g mm³)" % (OCC_VOLUME_ACCURACY, before))
        _remeasure(out, vol, guess, built, tol, why, local, difference, booleans)
    if "worst_feature" in out:
        i = out["worst_feature"]
        out.update({"worst_feature_face": "Face%d" % (infos[loc.face[i]].index + 1),
                    "worst_feature_point": [float(c) for c in loc.points[i]]})
    return out

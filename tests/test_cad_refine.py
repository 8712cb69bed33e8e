"""Exact refinement: points on the B-rep faces, exact normals, orientation, speed."""

import os
import time

import numpy as np
import pytest

from cad_support import HERE, MAKE, FreeCAD, MeshPart, Part, data  # noqa: E402,F401
from freecad_micropattern import engine  # noqa: E402
from freecad_micropattern.cad import check_points, pattern_faces  # noqa: E402
from freecad_micropattern.cad.refine import refine_points  # noqa: E402
from freecad_micropattern.cad.tessellate import tessellate_faces  # noqa: E402
from freecad_micropattern.engine import Settings  # noqa: E402
from freecad_micropattern.engine.tolerances import STEP_TOLERANCE  # noqa: E402



def _revolved(profile, turn=None):
    """A face of a SurfaceOfRevolution about z of the B-spline through ``profile`` ((r, z)
    pairs, in the x-z plane, tilted out of it by 10° so the basis curve is no meridian),
    all the way round or ``turn`` radians of it."""
    import math

    tilt = math.radians(10.0)
    pts = [FreeCAD.Vector(r * math.cos(tilt), r * math.sin(tilt), z) for r, z in profile]
    curve = Part.BSplineCurve()
    curve.interpolate(pts)
    surface = Part.SurfaceOfRevolution(curve, FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0, 0, 1))
    u1 = 2.0 * math.pi if turn is None else turn
    return surface.toShape(0.0, u1, curve.FirstParameter, curve.LastParameter).Faces[0]


VASE = [(4.0, 0.0), (5.5, 2.0), (3.0, 5.0), (3.5, 7.0), (6.0, 9.0)]
DOME = [(0.0, 5.0), (2.0, 4.6), (3.6, 3.0), (4.5, 0.0)]         # touches the axis at the top

FACES = {
    "revolution": lambda: _revolved(VASE),
    "revolution_part": lambda: _revolved(VASE, 4.4),
    "revolution_pole": lambda: _revolved(DOME),
    "bspline": lambda: MAKE.wavy_face(),
    "cylinder": lambda: Part.makeCylinder(4, 6).Faces[0],
    "sphere": lambda: Part.makeSphere(4).Faces[0],
    "torus": lambda: Part.makeTorus(5, 2).Faces[0],
    "cone_apex": lambda: Part.makeCone(4, 0, 5).Faces[0],
}
PITCH = {"bspline": 1.0, "cylinder": 0.4, "sphere": 0.4, "torus": 0.4, "cone_apex": 0.4,
         "revolution": 0.3, "revolution_part": 0.3, "revolution_pole": 0.2}


@pytest.mark.parametrize("name", sorted(FACES))
def test_every_point_on_the_exact_face_with_exact_normal(name):
    face = FACES[name]()
    r = pattern_faces([(name, face)], Settings(pitch=PITCH[name], direction="z"), check=None)
    assert r.count > 200
    check = r.quality["exact_check"]
    assert check["points"] == r.count                      # every point, measured by OCC
    assert check["deviation_max_mm"] <= 1e-6, check
    assert check["normal_error_max_deg"] <= 0.01, check
    assert r.quality["deviation_max"] <= 1e-6 and r.quality["normal_error_max_deg"] <= 0.01
    assert np.allclose(np.linalg.norm(r.normals, axis=1), 1.0)
    assert r.refinement["not_converged"] == 0
    # The chord error removed is about the deflection, never much more.
    assert r.quality["offset_max_mm"] <= 1.5 * r.tessellation["deflection_mm"]


@pytest.mark.parametrize("name, meridian", [("revolution", True), ("revolution_part", False),
                                           ("revolution_pole", True)])
def test_a_whole_surface_of_revolution_is_projected_in_its_meridian(name, meridian, monkeypatch):
    """A face that goes all the way round is projected by its meridian (cad/meridian.py: v by
    steps along the profile, u in closed form), a face cut short in u by the two-parameter
    steps; a point on the axis (above the dome's pole) is left to those.  Either way every
    point lands where the two-parameter steps put it and OCC's own projection does, with the
    surface's normal there."""
    from freecad_micropattern.cad import meridian as meridian_mod
    from freecad_micropattern.cad import refine
    from freecad_micropattern.cad.surface_eval import evaluator

    face = FACES[name]()
    used = []
    whole = meridian_mod.project
    monkeypatch.setattr(meridian_mod, "project", lambda *a: used.append(
        whole(*a)) or used[-1])
    r = pattern_faces([(name, face)], Settings(pitch=PITCH[name]), check=None)
    assert r.refinement["evaluation"] == {"revolution": r.count} and r.count > 300
    assert (used != [] and used[0] is not None) == meridian
    surface = face.Surface
    bounds = refine.clamp_bounds(face, surface)
    ev = evaluator(surface, bounds)
    assert meridian_mod.whole_turn(bounds) == meridian
    if not meridian:
        with pytest.raises(ValueError):
            meridian_mod.project(ev, np.ones((1, 3)), np.zeros((1, 2)), bounds, 10, 1e-8)
    # off the surface along and across it, from the mesh points' starts
    tess = tessellate_faces([face], 0.01)
    res = engine.pattern(tess.mesh, Settings(pitch=PITCH[name]), quality=False)
    cuv, _ = refine.topology_corner_uv(tess, res.topology)
    start = np.einsum("ik,ikj->ij", res.bary, cuv[res.tri])
    p = res.points + 0.03 * res.normals
    if name == "revolution_pole":           # a point on the axis above the pole: by 2-D
        top = int(np.argmax(p[:, 2]))
        p = np.vstack([p, [0.0, 0.0, p[top, 2] + 0.01]])
        start = np.vstack([start, start[top]])
        assert not meridian_mod.project(ev, p[-1:], start[-1:], bounds, 10, 1e-8)[5][0]
    both = refine._project_split(surface, p, start, bounds, ev)
    plain = refine.project(surface, p, start, bounds, ev=ev)
    # each stops within its step tolerance of the foot point
    assert np.abs(both[1] - plain[1]).max() < STEP_TOLERANCE
    assert np.abs(both[2] - plain[2]).max() < STEP_TOLERANCE
    assert np.abs(ev.value(both[0]) - both[1]).max() < 1e-9       # uv and point agree
    assert np.abs(ev.normal(both[0]) - both[2]).max() < 1e-9
    idx = np.random.default_rng(2).choice(len(p), 100, replace=False)
    for i in idx:
        u, v = surface.parameter(FreeCAD.Vector(*p[i]))
        assert np.linalg.norm(np.array(tuple(surface.value(u, v))) - both[1][i]) < 1e-7


def _revolved_curve(curve):
    """A whole face of the SurfaceOfRevolution of ``curve`` about z."""
    import math

    surface = Part.SurfaceOfRevolution(curve, FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0, 0, 1))
    return surface.toShape(0.0, 2.0 * math.pi, curve.FirstParameter,
                           curve.LastParameter).Faces[0]


def _ring_profile():
    """A closed (periodic) B-spline profile beside the axis: a ring's cross-section."""
    import math

    curve = Part.BSplineCurve()
    curve.interpolate([FreeCAD.Vector(6.0 + 1.5 * math.cos(a) + 0.3 * math.cos(3 * a), 0.4,
                                      1.2 * math.sin(a)) for a in np.linspace(0, 6.0, 9)],
                      PeriodicFlag=True)
    return curve


def _arc_profile():
    """A rational profile: half a circle of radius 2 about (5, 0.4, 0), from two rational
    quadratic quarters (the middle poles weighted cos 45°)."""
    import math

    w = math.sqrt(0.5)
    poles = [FreeCAD.Vector(x, 0.4, z) for x, z in ((5, -2), (7, -2), (7, 0), (7, 2), (5, 2))]
    curve = Part.BSplineCurve()
    curve.buildFromPolesMultsKnots(poles, [3, 2, 3], [0.0, 1.0, 2.0], False, 2,
                                   [1.0, w, 1.0, w, 1.0])
    return curve


@pytest.mark.parametrize("name", ["vase", "ring", "arc", "glass"])
def test_the_compiled_meridian_steps_are_numpys(name, monkeypatch):
    """The meridian's steps in one compiled loop a point (cad/meridian_steps.py) against the
    numpy steps they stand in for, on a plain, a periodic (a closed profile: parameters
    wrap round) and a rational (half a circle, an inner knot repeated) B-spline profile and
    the bundled glass STEP, from the starts the refinement takes and from starts pushed a
    span or two off: the same iterations and foot points within rounding, and the profile
    the polynomial gives is scipy's spline's.  The surface's value without derivatives is
    the one with them."""
    from freecad_micropattern.cad import meridian, meridian_steps, refine
    from freecad_micropattern.cad.surface_eval import evaluator

    if meridian_steps._nb is None:
        pytest.skip("numba is not installed")
    if name == "glass":
        face = Part.read(os.path.join(HERE, "..", "resources", "samples", "glass.step")).Faces[0]
    else:
        face = {"vase": lambda: _revolved(VASE), "ring": lambda: _revolved_curve(_ring_profile()),
                "arc": lambda: _revolved_curve(_arc_profile())}[name]()
    surface = face.Surface
    bounds = refine.clamp_bounds(face, surface)
    ev = evaluator(surface, bounds)
    assert meridian_steps.usable(ev.curve) and meridian.whole_turn(bounds)
    assert ev.curve.rational == (name == "arc") and (ev.curve.period is not None) == \
        (name == "ring")
    tess = tessellate_faces([face], 0.01)
    res = engine.pattern(tess.mesh, Settings(pitch=0.3), quality=False)
    cuv, _ = refine.topology_corner_uv(tess, res.topology)
    start = np.einsum("ik,ikj->ij", res.bary, cuv[res.tri])
    p = res.points + 0.02 * res.normals
    rng = np.random.default_rng(4)
    pushed = start + np.column_stack([np.zeros(len(start)), rng.normal(0.0, 0.2, len(start))])
    for begin in (start, pushed):
        compiled = meridian.project(ev, p, begin, bounds, 10, STEP_TOLERANCE)
        with monkeypatch.context() as m:
            m.setattr(meridian_steps, "usable", lambda curve: False)
            plain = meridian.project(ev, p, begin, bounds, 10, STEP_TOLERANCE)
        assert np.abs(compiled[1] - plain[1]).max() < STEP_TOLERANCE      # foot points
        assert np.abs(compiled[2] - plain[2]).max() < 1e-6                # normals
        assert np.mean(compiled[3] == plain[3]) > 0.999                   # iterations
        np.testing.assert_array_equal(compiled[5], plain[5])
        assert compiled[4].mean() > 0.99 and np.array_equal(compiled[4], plain[4])
    # the surface's points without its derivatives (the refinement's start distances) are
    # the points it gives with them, to the bit
    np.testing.assert_array_equal(ev.value(pushed), ev.evaluate(pushed)[0])
    # the polynomial's profile is scipy's spline's, anywhere on the curve and past its ends
    frame = meridian._frame(ev.d)
    lo, hi = ev.curve.spline.t[0], ev.curve.spline.t[-1]
    v = np.concatenate([rng.uniform(lo, hi, 2000), ev.curve.spline.t, [lo - 0.1, hi + 0.1]])
    got = meridian_steps.newton(ev, frame, np.zeros(len(v)), np.zeros(len(v)), v,
                                (-np.inf, np.inf, lo - 1.0, hi + 1.0), 10, STEP_TOLERANCE,
                                meridian.AXIS_GAP)[3]
    want = np.column_stack(meridian._profile(ev, frame, v))
    scale = 1.0 + np.abs(want).max(axis=0)
    assert (np.abs(got - want) / scale).max() < 1e-12


def test_refined_point_is_the_closest_point_of_the_mesh_point():
    face = MAKE.wavy_face()
    tess = tessellate_faces([face], 0.02)
    res = engine.pattern(tess.mesh, Settings(pitch=1.0, direction="x"), quality=False)
    ref = refine_points(tess, res.topology, res.tri, res.bary, res.points, res.normals)
    # exact: the output is the projection, so its deviation and normal error, not computed,
    # are what computing them gives
    from freecad_micropattern.cad.refine import _angle_deg

    np.testing.assert_array_equal(ref.deviation,
                                  np.linalg.norm(ref.points - ref.projected, axis=1))
    np.testing.assert_array_equal(ref.normal_error_deg, _angle_deg(ref.normals, ref.exact_normals))
    s = face.Surface
    idx = np.random.default_rng(1).choice(len(res.points), 200, replace=False)
    for i in idx:
        u, v = s.parameter(FreeCAD.Vector(*res.points[i]))
        q = np.array(tuple(s.value(u, v)))
        assert np.linalg.norm(q - ref.points[i]) < 1e-6
    # ... and it moved along the normal only (by the chord error).
    d = ref.points - res.points
    tangential = d - np.einsum("ij,ij->i", d, ref.normals)[:, None] * ref.normals
    assert np.abs(tangential).max() < 1e-6
    assert ref.offset.max() <= 1.5 * 0.02


@pytest.mark.parametrize("name, solid", [
    ("sphere", lambda: Part.makeSphere(5)),
    ("cylinder", lambda: Part.makeCylinder(4, 6)),
    ("torus", lambda: Part.makeTorus(6, 2)),
    ("tray", lambda: MAKE.tray_solid()),
])
def test_normals_point_out_of_the_solid(name, solid):
    """Reversed faces included: p + 0.01 n is outside, p - 0.01 n inside, for every point."""
    body = solid()
    assert name != "tray" or any(f.Orientation == "Reversed" for f in body.Faces)
    pitch = 1.5 if name == "tray" else 0.6
    for invert in (False, True):
        r = pattern_faces([("F%d" % i, f) for i, f in enumerate(body.Faces)],
                          Settings(pitch=pitch, direction="z", invert_normals=invert), check=100)
        out = [body.isInside(FreeCAD.Vector(*(p + 0.01 * n)), 1e-9, True)
               for p, n in zip(r.points, r.normals)]
        ins = [body.isInside(FreeCAD.Vector(*(p - 0.01 * n)), 1e-9, True)
               for p, n in zip(r.points, r.normals)]
        if invert:
            out, ins = ins, out
        assert not any(out), (name, invert, np.mean(out))
        assert all(ins), (name, invert, np.mean(ins))
        assert r.quality["exact_check"]["normal_error_max_deg"] <= 0.01


def test_inconsistent_selection_follows_the_mesh_orientation():
    """A face handed in reversed: the engine makes the surface consistent, the normals follow."""
    box = Part.makeBox(10, 10, 4)
    top, side = box.Faces[5], box.Faces[0]              # +z top, x = 0 side
    r = pattern_faces([("top", top), ("side", side.reversed())],
                      Settings(pitch=0.5, direction="y"), check=None)
    assert r.refinement["flipped_by_mesh_orientation"] == np.count_nonzero(r.face_ids == 1) > 0
    assert np.allclose(r.normals[r.face_ids == 0], [0, 0, 1])
    assert np.allclose(r.normals[r.face_ids == 1], [-1, 0, 0])      # out of the box again
    assert r.quality["exact_check"]["normal_error_max_deg"] <= 0.01


@pytest.mark.parametrize("mode", ["smooth", "facet"])
def test_mesh_normal_modes_keep_engine_points_and_report_their_error(mode):
    face = MAKE.wavy_face()
    s = Settings(pitch=1.0, direction="x", normals=mode)
    r = pattern_faces([face], s, check=200)
    e = r.engine
    assert np.array_equal(r.points, e.points) and np.array_equal(r.normals, e.normals)
    q = r.quality
    assert 0 < q["deviation_max"] <= 1.5 * r.tessellation["deflection_mm"]
    assert q["exact_check"]["deviation_max_mm"] <= q["deviation_max"] + 1e-9
    assert q["normal_error_max_deg"] > 0.01                # what refinement removes
    exact = pattern_faces([face], s.replace(normals="exact"), check=200)
    assert exact.quality["normal_error_max_deg"] < 1e-6 < q["normal_error_mean_deg"]
    print("\n%s normals on the B-spline face: deviation max %.4g mm, mean %.4g mm; normal error "
          "max %.3f deg, mean %.3f deg" % (mode, q["deviation_max"], q["deviation_mean"],
                                          q["normal_error_max_deg"], q["normal_error_mean_deg"]))


def test_check_points_catches_a_point_off_the_face():
    face = Part.makeCylinder(3, 5).Faces[0]
    pts = np.array([[3.0, 0.0, 1.0], [0.0, 3.001, 2.0]])
    nrm = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    summary, (idx, dev, err) = check_points(pts, nrm, np.zeros(2, int), np.ones(2), [face],
                                            count=None)
    assert dev[0] < 1e-12 and abs(dev[1] - 0.001) < 1e-9
    assert err[0] < 1e-9 and abs(err[1] - 90.0) < 1e-6
    assert summary["deviation_max_mm"] == pytest.approx(0.001)


def test_check_points_keeps_to_its_time_budget():
    """A spent budget: the first MIN_CHECKED points of a random order are still measured
    (and a quarter as many by distToShape), the report says the check stopped; without a
    budget every sampled point is measured."""
    from freecad_micropattern.cad.verify import MIN_CHECKED

    face = Part.makeCylinder(3, 5).Faces[0]
    r = pattern_faces([face], Settings(pitch=0.2), check=0)
    args = (r.points, r.normals, np.zeros(r.count, int), np.ones(r.count), [face])
    summary, (idx, dev, _) = check_points(*args, count=300, face_count=40, seconds=0.0)
    assert summary["stopped_by_time"] and summary["points"] == len(idx) == MIN_CHECKED
    assert summary["face_distance_points"] == MIN_CHECKED // 4
    assert set(idx) <= set(range(r.count)) and dev.max() < 1e-9
    summary, (idx, _, _) = check_points(*args, count=300, face_count=40)
    assert not summary["stopped_by_time"] and summary["points"] == 300
    assert summary["face_distance_points"] == 40


def test_refinement_speed_50k_points_on_a_bspline_face():
    """Measured and printed; only a generous sanity bound is asserted (target: < 3 s)."""
    face = MAKE.wavy_face()
    s = Settings(pitch=0.25, direction="x")
    t0 = time.perf_counter()
    r = pattern_faces([face], s, check=500)
    total = time.perf_counter() - t0
    n = r.count
    assert n > 45_000
    t = r.timings
    print("\nrefine %d points on a B-spline face: %.2f s (%.1f us/point); tessellate %.2f s "
          "(%d triangles, deflection %.4g mm, %s), pattern %.2f s, quality %.2f s, total %.2f s; "
          "deviation max %.2g mm, normal error max %.2g deg (OCC check of %d points); "
          "Gauss-Newton steps mean %.2f, max %d"
          % (n, t["refine"], 1e6 * t["refine"] / n, t["tessellate"], r.tessellation["triangles"],
             r.tessellation["deflection_mm"], r.tessellation["deflection_source"], t["pattern"],
             t["quality"], total, r.quality["deviation_max"], r.quality["normal_error_max_deg"],
             r.quality["exact_check"]["points"], r.refinement["iterations_mean"],
             r.refinement["iterations_max"]))
    assert t["refine"] < 30.0
    assert r.quality["deviation_max"] <= 1e-6 and r.quality["normal_error_max_deg"] <= 0.01
    assert r.quality["crowded"] < 0.01 and (r.quality["holes"] or 0) < 0.01


@pytest.mark.parametrize("name", ["bspline", "torus", "cone_apex"])
def test_points_shared_among_threads_refine_to_the_same_answer(name, monkeypatch):
    """Large faces are projected in one thread a core (refine._project_split): every point's
    iteration is its own, so the points, normals and counts are those of one thread, apex and
    restarts included."""
    from freecad_micropattern.cad import refine

    face = FACES[name]()
    one = pattern_faces([(name, face)], Settings(pitch=PITCH[name], direction="z"),
                        check=None)
    monkeypatch.setattr(refine, "SPLIT_FROM", 100)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)             # uneven shares
    calls = []
    whole = refine.project
    monkeypatch.setattr(refine, "project", lambda *a, **k: calls.append(1) or whole(*a, **k))
    split = pattern_faces([(name, face)], Settings(pitch=PITCH[name], direction="z"),
                          check=None)
    assert len(calls) == 3                                      # one share a thread
    assert split.count == one.count > 200
    np.testing.assert_array_equal(split.points, one.points)
    np.testing.assert_array_equal(split.normals, one.normals)
    assert split.refinement["not_converged"] == one.refinement["not_converged"]

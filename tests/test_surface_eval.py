"""Vectorised surface evaluation (cad.surface_eval) against OpenCASCADE's own, point by point."""

import math

import numpy as np
import pytest

from cad_support import FreeCAD, Part

from freecad_micropattern.cad import surface_eval as se
from freecad_micropattern.cad.refine import clamp_bounds as _bounds

V = FreeCAD.Vector


def _bspline_curve(points, periodic=False):
    c = Part.BSplineCurve()
    c.interpolate([V(*p) for p in points], PeriodicFlag=periodic)
    return c


def _faces():
    out = []
    out += [("plane", f) for f in Part.makeBox(3, 4, 5, V(1, 2, 3), V(0.3, 0.2, 1)).Faces[:2]]
    out.append(("cylinder", Part.makeCylinder(2, 5, V(1, 2, 3), V(1, 1, 0.2)).Faces[0]))
    out.append(("cone", Part.makeCone(2, 1, 5, V(1, 2, 3), V(0.1, 1, 0.2)).Faces[0]))
    out.append(("sphere", Part.makeSphere(3, V(1, 2, 3), V(0.2, 0.3, 1)).Faces[0]))
    out.append(("toroid", Part.makeTorus(5, 1, V(1, 2, 3), V(0.2, 0.3, 1)).Faces[0]))
    profile = _bspline_curve([(3, 0, 0), (4, 0, 1), (3.5, 0, 2.5), (5, 0, 4)])
    out.append(("revolution", profile.toShape().revolve(V(0, 0, 0), V(0, 0.1, 1), 300).Faces[0]))
    arc = Part.ArcOfCircle(Part.Circle(V(5, 0, 0), V(0, 1, 0), 1), 0, 3).toBSpline()
    out.append(("revolution", arc.toShape().revolve(V(0, 0, 0), V(0, 0, 1), 270).Faces[0]))
    loop = _bspline_curve([(3, 0, 0), (4, 0, 1), (3.5, 0, 2), (2.5, 0, 1)], periodic=True)
    out.append(("revolution", loop.toShape().revolve(V(0, 0, 0), V(0, 0, 1), 360).Faces[0]))
    wave = _bspline_curve([(0, 0, 0), (1, 2, 0), (2, 1.5, 0), (4, 3, 0)])
    out.append(("extrusion", wave.toShape().extrude(V(0.2, 0.1, 3)).Faces[0]))
    # B-spline surfaces: interpolated (cubic, not rational), periodic in u, and NURBS
    # (rational) spheres and tori, periodic in one and two directions, with poles.
    grid = Part.BSplineSurface()
    grid.interpolate([[(i, j, 0.3 * ((i * j) % 3)) for j in range(5)] for i in range(6)])
    out.append(("bspline", Part.Face(grid)))
    ring = grid.copy()
    ring.setUPeriodic()
    out.append(("bspline", Part.Face(ring)))
    out.append(("bspline", Part.makeSphere(3, V(1, 2, 3)).toNurbs().Faces[0]))
    out.append(("bspline", Part.makeTorus(5, 1, V(1, 2, 3), V(0.2, 0.3, 1)).toNurbs().Faces[0]))
    return out


@pytest.mark.parametrize("kind,face", _faces(), ids=lambda x: x if isinstance(x, str) else "")
def test_vectorised_evaluation_is_occs(kind, face):
    surface = face.Surface
    bounds = _bounds(face, surface)
    ev = se.evaluator(surface, bounds)
    assert ev.kind == kind, type(surface).__name__
    u0, u1, v0, v1 = face.ParameterRange
    rng = np.random.default_rng(1)
    uv = np.column_stack([rng.uniform(u0, u1, 400), rng.uniform(v0, v1, 400)])
    occ = se.OccEvaluator(surface)
    s, n, du, dv = ev.evaluate(uv)
    size = max(1.0, float(np.abs(occ.value(uv)).max()))
    np.testing.assert_allclose(s, occ.value(uv), rtol=0, atol=1e-10 * size)
    od_u, od_v = occ.derivatives(uv)
    np.testing.assert_allclose(du, od_u, rtol=0, atol=1e-10 * max(1.0, np.abs(od_u).max()))
    np.testing.assert_allclose(dv, od_v, rtol=0, atol=1e-10 * max(1.0, np.abs(od_v).max()))
    on = occ.normal(uv)
    finite = np.all(np.isfinite(on), axis=1) & np.all(np.isfinite(n), axis=1)
    assert finite.mean() > 0.99
    np.testing.assert_allclose(n[finite], on[finite], rtol=0, atol=1e-10)
    # value() and derivatives() on their own give the same as evaluate()
    np.testing.assert_array_equal(ev.value(uv), s)
    np.testing.assert_array_equal(ev.derivatives(uv)[0], du)


def test_other_surfaces_use_occ():
    bez = Part.BezierSurface()
    bez.increase(2, 2)
    bez.setPole(2, 2, V(0.5, 0.5, 0.7))
    ev = se.evaluator(bez)
    assert ev.kind == "occ"
    uv = np.array([[0.2, 0.3], [0.5, 0.9]])
    np.testing.assert_allclose(ev.value(uv)[0], tuple(bez.value(0.2, 0.3)), atol=1e-15)


def test_an_evaluator_that_disagrees_with_occ_is_not_used(monkeypatch):
    face = Part.makeCylinder(2, 5).Faces[0]
    bounds = _bounds(face, face.Surface)
    good = se.CylinderEvaluator(face.Surface)
    assert se.matches_occ(good, bounds)

    class Off(se.CylinderEvaluator):
        def _eval(self, u, v):
            s, su, sv = super()._eval(u, v)
            return s + 1e-6, su, sv

    assert not se.matches_occ(Off(face.Surface), bounds)
    monkeypatch.setitem(se.VECTORISED, "Cylinder", Off)
    assert se.evaluator(face.Surface, bounds).kind == "occ"


def test_normal_at_a_pole_is_asked_of_occ():
    sphere = Part.makeSphere(2).Faces[0].Surface
    ev = se.evaluator(sphere, [0, 2 * math.pi, -math.pi / 2, math.pi / 2])
    assert ev.kind == "sphere"
    uv = np.array([[0.3, math.pi / 2], [0.3, 0.2]])
    got, occ = ev.normal(uv), se.OccEvaluator(sphere).normal(uv)
    assert np.array_equal(np.isfinite(got), np.isfinite(occ))
    both = np.isfinite(got) & np.isfinite(occ)
    np.testing.assert_allclose(got[both], occ[both], atol=1e-12)


def test_periodic_curve_parameters_wrap_as_occs():
    loop = _bspline_curve([(3, 0, 0), (4, 0, 1), (3.5, 0, 2), (2.5, 0, 1)], periodic=True)
    ev = se.CurveEvaluator(loop)
    t = np.array([-1.0, 0.5, loop.LastParameter + 0.7, 3 * loop.LastParameter + 0.1])
    ref = np.array([tuple(loop.value(x)) for x in t])
    np.testing.assert_allclose(ev.eval(t)[0], ref, atol=1e-12)

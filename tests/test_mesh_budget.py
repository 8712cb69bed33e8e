"""The tessellation's triangle budget: estimated before meshing, the angular deflection
coarsened on wavy faces, a run that cannot fit stopped with its estimate (issue 13)."""

import math

import numpy as np
import pytest

from cad_support import FreeCAD, MeshPart, Part  # noqa: F401
from freecad_micropattern.cad import mesh_budget
from freecad_micropattern.cad.run import pattern_faces
from freecad_micropattern.cad.tessellate import default_deflection
from freecad_micropattern.engine import Settings
from freecad_micropattern.engine.errors import SettingsError


def terrain(n, size=300.0, amp=2.0, seed=1):
    """A terrain-like bicubic B-spline face of n × n poles over size × size mm, heights
    random with standard deviation ``amp`` mm (a wavy freeform face)."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(0, size, n)
    z = rng.normal(0, amp, (n, n))
    poles = [[FreeCAD.Vector(xs[i], xs[j], float(z[i, j])) for j in range(n)] for i in range(n)]
    knots = [0.0] + list(np.linspace(0, 1, n - 2)[1:-1]) + [1.0]
    mults = [4] + [1] * (n - 4) + [4]
    s = Part.BSplineSurface()
    s.buildFromPolesMultsKnots(poles, mults, mults, knots, knots, False, False, 3, 3)
    return s.toShape()


def _count(faces, deflection, angle):
    m = MeshPart.meshFromShape(Shape=Part.Compound(faces).copy(), LinearDeflection=deflection,
                               AngularDeflection=angle, Relative=False)
    return m.CountFacets


@pytest.mark.parametrize("name", ["terrain", "glass", "seal ring", "cylinder R 1", "sphere"])
def test_estimate_is_within_a_factor_of_four_of_what_opencascade_makes(name):
    """The estimate against BRepMesh itself, at the default deflection of a ~3 000-point
    pattern (0.021 mm on the R 1 cylinder: the micro-pitch case), at 0.1 and 0.4 rad:
    within a factor of four (or a thousand triangles: a guard of a 300 000-triangle budget
    does not need small counts exact)."""
    import os

    samples = os.path.join(os.path.dirname(os.path.dirname(__file__)), "resources", "samples")
    faces, pitch = {
        "terrain": ([terrain(30)], None),
        "glass": (Part.read(os.path.join(samples, "glass.step")).Faces, 0.1),
        "seal ring": (Part.read(os.path.join(samples, "seal.step")).Faces, None),
        "cylinder R 1": (Part.makeCylinder(1, 5).Faces[:1], 0.021),
        "sphere": (Part.makeSphere(10).Faces, None),
    }[name]
    area = sum(f.Area for f in faces)
    pitch = pitch or math.sqrt(area / 3000)
    deflection = default_deflection(pitch, area)
    samples_ = mesh_budget.face_samples(faces, deflection, 0.1)
    for angle in (0.1, 0.4):
        est = mesh_budget.estimate(samples_, deflection, angle)
        actual = _count(faces, deflection, angle)
        assert actual / 4 - 1000 <= est <= 4 * actual + 1000, (name, angle, est, actual)


def test_a_wavy_face_gets_a_coarser_angle_and_its_mesh_fits(monkeypatch):
    """With a budget the default angle's estimate exceeds, the angle is coarsened to the
    finest that fits; the mesh OpenCASCADE then makes fits it too (within the estimate's
    factor), the report says so, and the pattern meets the spacing targets."""
    face = terrain(30)
    monkeypatch.setattr(mesh_budget, "MIN_BUDGET", 10_000)
    r = pattern_faces([("Terrain", face)], Settings(pitch=math.sqrt(face.Area / 2000)))
    tess = r.tessellation
    assert tess["angular_deflection_rad"] > mesh_budget.COARSER[0]
    assert tess["angular_deflection_source"].startswith("coarsened")
    assert tess["estimated_triangles"] <= tess["triangle_budget"] == 10_000
    assert tess["triangles"] <= 2 * tess["triangle_budget"]
    q = r.quality
    assert q["within5"] >= 0.95 and q["crowded"] <= 0.005 and q["holes"] <= 0.005, q


def test_a_run_that_cannot_fit_stops_with_its_estimate_before_meshing(monkeypatch):
    """Beyond the budget at every angle: the default stops and says how many triangles, and
    how to go on; a user's angle is kept up to MAX_TRIANGLES, beyond it it stops too."""
    face = terrain(30)
    monkeypatch.setattr(mesh_budget, "MIN_BUDGET", 500)
    with pytest.raises(SettingsError, match=r"would make about [\d.e+]+ triangles even at an "
                                            r"angular deflection of 34.4°.*give an angular "
                                            r"deflection"):
        pattern_faces([("Terrain", face)], Settings(pitch=30.0))
    r = pattern_faces([("Terrain", face)], Settings(pitch=30.0, angular_deflection=20.0))
    assert r.tessellation["angular_deflection_source"] == "user"
    assert r.tessellation["angular_deflection_rad"] == pytest.approx(math.radians(20.0))
    monkeypatch.setattr(mesh_budget, "MAX_TRIANGLES", 1_000)
    with pytest.raises(SettingsError, match="angular deflection 20° would make about"):
        pattern_faces([("Terrain", face)], Settings(pitch=30.0, angular_deflection=20.0))


def test_default_runs_keep_the_fine_angle():
    """Ordinary parts are far inside the budget: 0.1 rad, as before."""
    r = pattern_faces([Part.makeCylinder(5, 10).Faces[0]], Settings(pitch=0.5))
    assert r.tessellation["angular_deflection_rad"] == 0.1
    assert r.tessellation["angular_deflection_source"] == "default"


@pytest.mark.parametrize("value", [0, -1, 0.001, 61, "a"])
def test_angular_deflection_setting_is_checked(value):
    with pytest.raises(SettingsError, match="angular_deflection"):
        Settings(pitch=1.0, angular_deflection=value)

"""The texture check where OpenCASCADE's volume cannot decide: large features on a torus
(the closed form misses), a rational B-spline body (OpenCASCADE's volume misses), and the
failed Booleans met while measuring features one by one."""

import math

import numpy as np
import pytest

import corpus_runs as C
from corpus import PARTS, FreeCAD, Part

from freecad_micropattern.cad.texture import TextureSpec, measure
from freecad_micropattern.cad.texture.checks import volume_not_checkable
from freecad_micropattern.cad.texture.surface import FaceInfo
from freecad_micropattern.cad.texture.tools import closed_form_error
from freecad_micropattern.engine.tolerances import VOLUME_TOLERANCE_CURVED


def _part(name):
    return PARTS[name][1]()


def test_a_failed_boolean_is_never_taken_for_a_volume():
    """What OpenCASCADE returned for a ball's common with the ellipsoid at four of its points:
    nothing, the whole body, 30 % too much; each is refused, the right one is taken."""
    ball = Part.makeSphere(1.0)
    body = Part.makeBox(40, 24, 16)
    tool_volume = ball.Volume
    assert measure._sound(Part.Shape(), tool_volume, 4.0) is None
    assert measure._sound(body, tool_volume, float("nan")) is None            # the whole body
    assert measure._sound(ball.common(Part.makeBox(2, 2, 2, FreeCAD.Vector(-1, -1, -1.3))),
                          tool_volume, 1.0) is None                         # far from guess
    half = ball.common(Part.makeBox(2, 2, 1, FreeCAD.Vector(-1, -1, 0)))
    assert measure._sound(half, tool_volume, tool_volume / 2) == pytest.approx(tool_volume / 2)
    assert measure._sound(half, tool_volume, float("nan")) == pytest.approx(tool_volume / 2)


def test_only_rational_faces_stop_the_solid_volume_check():
    ellipsoid = _part("ellipsoid")
    assert volume_not_checkable([FaceInfo.of(0, ellipsoid.Faces[0])]) == ["Face1"]
    patch = _part("bspline_patch")
    spline = [k for k, f in enumerate(patch.Faces) if type(f.Surface).__name__ == "BSplineSurface"]
    assert spline and volume_not_checkable([FaceInfo.of(k, patch.Faces[k]) for k in spline]) == []
    cylinder = Part.makeCylinder(5, 10)
    assert volume_not_checkable([FaceInfo.of(0, cylinder.Faces[0])]) == []


def test_the_ellipsoid_is_textured_and_checked_feature_by_feature():
    """A sphere scaled 20 : 12 : 8 is one rational B-spline face; OpenCASCADE's volume of it is
    3.5 mm³ off the exact 4/3 π·20·12·8, more than the dimples remove.  Its texture is checked
    feature by feature (each feature's own faces against the face inside its rim) and passes;
    the solid's volume change alone would not have."""
    solid = _part("ellipsoid")
    assert abs(solid.Volume - 4.0 / 3.0 * math.pi * 20 * 12 * 8) > 1.0
    t = C.texture_part(solid, 60)
    rep = t["report"]
    vol = rep["volume"]
    assert rep["valid"] and rep["solids"] == 1 and vol["ok"] is True, vol
    assert vol["checked_by"] == "features one by one"
    assert vol["solid_volume_ok"] is False
    assert abs(vol["feature_relative_error"]) <= vol["tolerance"] / 5
    assert rep["feature_faces"] == rep["features"]["total"] == t["points"]
    assert any("rational B-spline faces (Face1)" in n for n in vol["notes"])


def test_large_dimples_on_a_torus_are_expected_by_their_own_booleans():
    """Dimples 0.32 × the tube radius: the closed form (the surface as its quadric) misses by
    up to 3.6e-3 against a 1e-3 tolerance; each such feature's expected volume is its own
    Boolean with the solid, and the solid's volume change matches it."""
    solid = _part("torus")
    spec = TextureSpec(feature="sphere", diameter=3.2, depth=0.32)
    assert closed_form_error(spec, np.full((1, 8), 1 / 5.0))[0] > VOLUME_TOLERANCE_CURVED
    t = C.texture_part(solid, 60)
    vol = t["report"]["volume"]
    assert vol["ok"] is True and vol["checked_by"] == "solid volume", vol
    assert abs(vol["relative_error"]) <= vol["tolerance"]
    assert any("large features measured one by one" in n for n in vol["notes"])


def test_the_feature_by_feature_check_fails_a_wrong_sum(monkeypatch):
    """The check on the ellipsoid has teeth: with every expected feature volume 1 % off it
    fails (the features were measured, not taken from the expectation), and says where."""
    from freecad_micropattern.cad.texture import checks
    from freecad_micropattern.cad.texture.errors import TextureCheckError

    real = checks.feature_volumes
    monkeypatch.setattr(checks, "feature_volumes", lambda spec, kappa: 1.01 * real(spec, kappa))
    with pytest.raises(TextureCheckError, match="texture check failed") as err:
        C.texture_part(_part("ellipsoid"), 60)
    vol = err.value.report["volume"]
    assert vol["checked_by"] == "features one by one" and vol["ok"] is False
    # the message names the face, the measure that decided and the farthest feature
    text = str(err.value)
    assert "measured one by one, the features on Face1 (BSplineSurface, " in text, text
    assert "the farthest from its own volume is feature %d on Face1 at (" % (
        vol["worst_feature"] + 1) in text, text


def test_the_command_line_textures_the_ellipsoid_step_file(tmp_path):
    """The user's way in: ``texture`` on the ellipsoid's STEP file; the summary gives what the
    features removed by the measure that decided, not the solid's own volume change."""
    import json

    from cli_support import run_cli
    from corpus import build

    path = build(str(tmp_path), names=["ellipsoid"])[0][1]
    out = tmp_path / "ell.step"
    res = run_cli("texture", path, "--pitch", "3", "--feature", "sphere", "--diameter", "1",
                  "--depth", "0.1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    vol = json.loads((tmp_path / "ell.json").read_text())["result"]["volume"]
    assert vol["ok"] is True and vol["checked_by"] == "features one by one"
    removed = float(res.stdout.split(" mm³ removed")[0].rsplit(" ", 1)[1])
    assert removed == pytest.approx(vol["feature_sum"], rel=1e-5)
    assert removed == pytest.approx(vol["expected"], rel=vol["tolerance"])
    assert "features one by one" in res.stdout


@pytest.mark.parametrize("diameter", [1.0, 2.0, 3.2])
@pytest.mark.parametrize("phi_deg", [0.0, 90.0, 180.0])
def test_the_closed_forms_bound_holds_on_a_torus(diameter, phi_deg):
    """``tools.closed_form_error`` against the exact volume (the feature's own Boolean with
    the solid) on the corpus torus (R 20, r 5) outside, on top and inside (a saddle), for
    dimples up to 0.32 × the tube radius: the closed form misses by no more than its bound."""
    from freecad_micropattern.cad.texture.tools import feature_volumes

    R, r = 20.0, 5.0
    solid = _part("torus")
    phi = math.radians(phi_deg)
    n = np.array([math.cos(phi), 0.0, math.sin(phi)])               # outward, in the x-z plane
    p = np.array([R, 0.0, 0.0]) + r * n
    theta = 2 * math.pi * np.arange(16) / 16                          # 0: along the tube
    k_tube, k_around = 1.0 / r, math.cos(phi) / (R + r * math.cos(phi))
    kappa = -(k_tube * np.cos(theta) ** 2 + k_around * np.sin(theta) ** 2)[None, :]
    spec = TextureSpec(feature="sphere", diameter=diameter, depth=0.1 * diameter)
    exact = measure.feature_boolean(solid, spec, measure.reaching_tools(spec, 0.5), p, n,
                                    float("nan"))
    closed = feature_volumes(spec, kappa)[0]
    bound = closed_form_error(spec, kappa)[0]
    assert exact is not None and abs(closed / exact - 1.0) <= bound, (closed, exact, bound)

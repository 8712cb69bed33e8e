"""The texture (issue 7): features at pattern points, checked solids, bad inputs, CLI, App feature.

Real FreeCAD; every case is small (at most a few hundred features) so the
file runs in well under a minute.  Speed is measured by ``make bench``.
"""

import json
import math
import os
import subprocess

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cad_support import FreeCAD, MAKE, Part  # noqa: F401  (FreeCAD first)
from freecad_micropattern.cad.texture import (TextureCancelled, TextureError, TextureSpec,
                                              export_step, texture_solid)
from freecad_micropattern.cad.texture.tools import planar_volume

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3"
V = FreeCAD.Vector


def grid_on_top(size=20.0, height=5.0, pitch=1.0, margin=None):
    """Points and normals of a square grid on the top face of a box (size × size × height)."""
    margin = pitch / 2 if margin is None else margin
    xs = np.arange(margin, size - margin + 1e-9, pitch)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, height)])
    return pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1))


def grid_on_cylinder(radius=10.0, length=20.0, pitch=1.0):
    nu = int(round(2 * math.pi * radius / pitch))
    nv = int(round(length / pitch))
    u = (np.arange(nu) + 0.5) * 2 * math.pi / nu
    v = (np.arange(nv) + 0.5) * length / nv
    gu, gv = np.meshgrid(u, v, indexing="ij")
    gu, gv = gu.ravel(), gv.ravel()
    pts = np.column_stack([radius * np.cos(gu), radius * np.sin(gu), gv])
    nrm = np.column_stack([np.cos(gu), np.sin(gu), np.zeros_like(gu)])
    return pts, nrm


def check_result(res, n, tol):
    rep = res.report
    assert rep["valid"] is True and rep["solids"] == 1
    assert res.shape.isValid() and len(res.shape.Solids) == 1
    assert rep["features"]["total"] == n
    vol = rep["volume"]
    assert vol["ok"] is True, vol
    err = vol["measured_relative_error"]
    assert abs(err) <= tol, vol
    return rep


# ---------------------------------------------------------------- geometry

def test_spherical_dimples_on_a_plane_exact_volume():
    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top()
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    res = texture_solid(box, pts, nrm, spec)
    rep = check_result(res, len(pts), 1e-6)
    assert rep["features"]["direct"] == len(pts)           # no Boolean at all
    assert rep["volume"]["tolerance"] == 1e-6
    removed = box.Volume - res.shape.Volume
    assert removed == pytest.approx(len(pts) * planar_volume(spec), rel=1e-6)
    spheres = [f for f in res.shape.Faces if type(f.Surface).__name__ == "Sphere"]
    assert len(spheres) == len(pts)


def test_spherical_dimples_on_a_cylinder_within_1e3():
    cyl = Part.makeCylinder(10, 20)
    pts, nrm = grid_on_cylinder(pitch=1.2)
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    res = texture_solid(cyl, pts, nrm, spec, faces=[cyl.Faces[0]],
                        face_ids=np.zeros(len(pts), dtype=int))
    rep = check_result(res, len(pts), 1e-3)
    assert rep["volume"]["tolerance"] == 1e-3
    assert rep["features"]["direct"] == len(pts)
    # on a convex face a dimple removes less than on a plane
    assert rep["volume"]["expected"] < len(pts) * planar_volume(spec)


def cone_on_cylinder_volume(radius, a, h, fuse=False, samples=4001):
    """mm³ one conical dimple (pin with ``fuse``), rim radius a on a plane, depth (height) h,
    removes from (adds to) the outside of a cylinder of ``radius``.

    Integrated independently of OpenCASCADE: over the tangent plane at the
    point, the height between the cylinder and the cone, where the feature is.
    """
    y = np.linspace(-2.0 * a, 2.0 * a, samples)
    gy, gw = np.meshgrid(y, y)
    surface = np.sqrt(np.maximum(radius ** 2 - gy ** 2, 0.0)) - radius
    if fuse:
        gap = h - h * np.hypot(gy, gw) / a - surface
    else:
        gap = surface - (-h + h * np.hypot(gy, gw) / a)
    step = y[1] - y[0]
    return float(np.maximum(gap, 0.0).sum() * step * step)


@pytest.mark.parametrize("fuse, radius, diameter, rel", [(False, 2.0, 1.0, 1e-4),
                                                         (True, 10.0, 0.5, 1e-3)])
def test_conical_features_on_a_cylinder_are_built_on_their_own_cone(fuse, radius, diameter, rel):
    """Cones on a curved face are built directly (no cone/cylinder Boolean, which OpenCASCADE
    7.8 takes seconds for each): every feature face is the tool's analytic cone, and the
    volume is what an independent integral says (a strongly curved cut, D/R = 1/2, and pins;
    ``rel`` is OpenCASCADE's volume accuracy on each body)."""
    depth = 0.1
    cyl = Part.makeCylinder(radius, 20)
    pts, nrm = grid_on_cylinder(radius=radius, pitch=2.0)
    spec = TextureSpec(feature="cone", diameter=diameter, depth=depth, fuse=fuse)
    res = texture_solid(cyl, pts, nrm, spec, faces=[cyl.Faces[0]],
                        face_ids=np.zeros(len(pts), dtype=int))
    rep = check_result(res, len(pts), 1e-3)
    assert rep["features"]["direct"] == len(pts) and rep["features"]["boolean"] == 0
    cones = [f for f in res.shape.Faces if type(f.Surface).__name__ == "Cone"]
    assert len(cones) == len(pts)
    apexes = np.array([tuple(f.Surface.Apex) for f in cones])
    want = pts - (-1.0 if fuse else 1.0) * depth * nrm
    dist, _ = cKDTree(want).query(apexes)
    assert dist.max() < 1e-9
    for f in cones:
        assert math.degrees(f.Surface.SemiAngle) == pytest.approx(
            math.degrees(math.atan(diameter / 2 / depth)), abs=1e-9)
    truth = len(pts) * cone_on_cylinder_volume(radius, diameter / 2, depth, fuse)
    assert abs(res.shape.Volume - cyl.Volume) == pytest.approx(truth, rel=rel)


def test_bumps_fuse_on_a_plane():
    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top(pitch=2.0)
    spec = TextureSpec(feature="sphere", diameter=1.0, depth=0.2, fuse=True)
    res = texture_solid(box, pts, nrm, spec)
    check_result(res, len(pts), 1e-6)
    added = res.shape.Volume - box.Volume
    assert added == pytest.approx(len(pts) * planar_volume(spec), rel=1e-6)
    assert res.shape.BoundBox.ZMax == pytest.approx(5.2, abs=1e-7)


def test_bumps_fuse_on_a_cylinder():
    cyl = Part.makeCylinder(10, 20)
    pts, nrm = grid_on_cylinder(pitch=2.0)
    spec = TextureSpec(feature="sphere", diameter=0.8, depth=0.1, fuse=True)
    res = texture_solid(cyl, pts, nrm, spec)
    check_result(res, len(pts), 1e-3)
    assert res.shape.Volume > cyl.Volume


@pytest.mark.parametrize("kind,kw", [("hole", {}), ("hole", {"drill_point": False}),
                                     ("cone", {}), ("hole", {"fuse": True})])
def test_holes_cones_and_pins_on_a_plane(kind, kw):
    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top(pitch=2.0)
    spec = TextureSpec(feature=kind, diameter=0.6, depth=0.5, **kw)
    res = texture_solid(box, pts, nrm, spec)
    check_result(res, len(pts), 1e-6)


def test_holes_on_a_cylinder_use_tiled_booleans():
    cyl = Part.makeCylinder(10, 20)
    pts, nrm = grid_on_cylinder(pitch=2.5)
    spec = TextureSpec(feature="hole", diameter=0.6, depth=0.4)
    res = texture_solid(cyl, pts, nrm, spec)
    rep = check_result(res, len(pts), 1e-3)
    assert rep["features"]["boolean"] == len(pts)


def test_user_tool_on_a_plane(tmp_path):
    tool = Part.makeBox(0.4, 0.4, 0.6, V(-0.2, -0.2, -0.3))      # half of it below z = 0
    path = str(tmp_path / "tool.step")
    tool.exportStep(path)
    from freecad_micropattern.cad.texture import load_tool

    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top(pitch=4.0)
    spec = TextureSpec(feature="tool", tool_shape=load_tool(path), tool_name="tool.step")
    res = texture_solid(box, pts, nrm, spec)
    check_result(res, len(pts), 1e-6)
    assert box.Volume - res.shape.Volume == pytest.approx(len(pts) * 0.4 * 0.4 * 0.3, rel=1e-9)


def test_step_round_trip_keeps_the_volume(tmp_path):
    cyl = Part.makeCylinder(10, 20)
    pts, nrm = grid_on_cylinder(pitch=2.0)
    res = texture_solid(cyl, pts, nrm, TextureSpec(feature="sphere", diameter=0.6, depth=0.06))
    path = export_step(res.shape, str(tmp_path / "textured.step"))
    back = Part.read(path)
    assert len(back.Solids) == 1 and back.isValid()
    assert back.Volume == pytest.approx(res.shape.Volume, rel=1e-9)
    assert os.listdir(str(tmp_path)) == ["textured.step"]           # no temporary left


def test_skip_boundary_and_boundary_features():
    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top(pitch=2.0, margin=0.1)       # the outer ring crosses the edges
    spec = TextureSpec(feature="sphere", diameter=0.8, depth=0.08)
    res = texture_solid(box, pts, nrm, spec)
    rep = res.report
    n_edge = int(np.sum((pts[:, 0] < 0.5) | (pts[:, 0] > 19.5) | (pts[:, 1] < 0.5) |
                        (pts[:, 1] > 19.5)))
    assert rep["features"]["boundary"] == n_edge
    assert rep["features"]["boolean"] == n_edge and rep["valid"]
    assert rep["volume"]["ok"] is True                  # boundary ones measured one by one
    skipped = texture_solid(box, pts, nrm, TextureSpec(feature="sphere", diameter=0.8, depth=0.08,
                                                       skip_boundary=True))
    srep = skipped.report
    assert srep["features"]["skipped_boundary"] == n_edge
    assert srep["features"]["direct"] == len(pts) - n_edge
    assert box.Volume - skipped.shape.Volume == pytest.approx(
        (len(pts) - n_edge) * planar_volume(spec), rel=1e-6)


def test_overlapping_features_are_reported():
    box = Part.makeBox(20, 20, 5)
    pts = np.array([[5.0, 5.0, 5.0], [5.3, 5.0, 5.0], [12.0, 12.0, 5.0]])
    nrm = np.tile([0.0, 0.0, 1.0], (3, 1))
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    res = texture_solid(box, pts, nrm, spec)
    rep = res.report
    assert rep["overlaps"]["pairs"] == 1 and rep["overlaps"]["listed"] == [[0, 1]]
    assert rep["features"]["overlapping"] == 2 and rep["features"]["direct"] == 1
    assert any("overlap" in w for w in rep["warnings"])
    assert rep["valid"] and rep["volume"]["ok"] is True  # the union, counted once
    assert box.Volume - res.shape.Volume < 3 * planar_volume(spec)


def test_a_row_of_overlapping_features_is_checked_by_its_union():
    """Seven dimples in a chain, each overlapping the next (an odd group, fused pair by pair):
    the removed volume is the union's, equal to one fuse of all seven spheres."""
    from freecad_micropattern.cad.texture.measure import fused
    box = Part.makeBox(20, 20, 5)
    pts = np.array([[5.0 + 0.3 * k, 5.0, 5.0] for k in range(7)])
    nrm = np.tile([0.0, 0.0, 1.0], (7, 1))
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    res = texture_solid(box, pts, nrm, spec)
    rep = res.report
    assert rep["features"]["overlapping"] == 7 and rep["overlaps"]["pairs"] == 6
    assert rep["valid"] and rep["volume"]["ok"] is True
    assert any("7 overlapping features counted by the exact volume of their union" in t
               for t in rep["volume"]["notes"])
    removed = box.Volume - res.shape.Volume
    assert 2 * planar_volume(spec) < removed < 7 * planar_volume(spec)
    spheres = [Part.makeSphere(1.0, FreeCAD.Vector(x, 5, 5)) for x in pts[:, 0]]
    one_fuse = spheres[0].fuse(spheres[1:]).Volume
    assert fused(spheres).Volume == pytest.approx(one_fuse, rel=1e-9)


def test_progress_and_cancel():
    box = Part.makeBox(20, 20, 5)
    pts, nrm = grid_on_top(pitch=2.0)
    seen = []
    texture_solid(box, pts, nrm, TextureSpec(feature="sphere", diameter=0.5, depth=0.05),
                  progress=lambda f, text: seen.append(f))
    assert seen and seen[-1] == 1.0 and all(b >= a - 1e-12 for a, b in zip(seen, seen[1:]))
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 2

    with pytest.raises(TextureCancelled):
        texture_solid(box, pts, nrm, TextureSpec(feature="sphere", diameter=0.5, depth=0.05),
                      cancel=cancel)


# ---------------------------------------------------------------- bad input

def test_bad_sizes():
    with pytest.raises(TextureError, match="diameter must be > 0 mm"):
        TextureSpec(feature="sphere", diameter=0.0, depth=0.01)
    with pytest.raises(TextureError, match="diameter must be > 0 mm"):
        TextureSpec(feature="hole", diameter=-1.0, depth=0.01)
    with pytest.raises(TextureError, match="depth must be > 0 mm"):
        TextureSpec(feature="sphere", diameter=0.2, depth=0.0)
    with pytest.raises(TextureError, match="at most a hemisphere"):
        TextureSpec(feature="sphere", diameter=0.2, depth=0.2)
    with pytest.raises(TextureError, match="feature must be one of"):
        TextureSpec(feature="star", diameter=0.2, depth=0.1)


def test_pattern_not_on_the_solid():
    box = Part.makeBox(20, 20, 5)
    other = Part.makeBox(20, 20, 5, V(0, 0, 10))
    pts, nrm = grid_on_top(height=15.0, pitch=4.0)              # on the other box
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    with pytest.raises(TextureError, match="not on the faces of the solid"):
        texture_solid(box, pts, nrm, spec)
    with pytest.raises(TextureError, match="not a face of the solid"):
        texture_solid(box, pts, nrm, spec, faces=[other.Faces[5]])
    with pytest.raises(TextureError, match="point into the solid"):
        texture_solid(box, grid_on_top(pitch=4.0)[0], -grid_on_top(pitch=4.0)[1], spec)


def test_depth_larger_than_the_wall():
    plate = Part.makeBox(20, 20, 0.3)
    pts, nrm = grid_on_top(height=0.3, pitch=4.0)
    with pytest.raises(TextureError, match="larger than the wall"):
        texture_solid(plate, pts, nrm, TextureSpec(feature="hole", diameter=0.5, depth=0.4))
    # a fuse may be taller than the plate is thick
    res = texture_solid(plate, pts, nrm, TextureSpec(feature="hole", diameter=0.5, depth=0.4,
                                                     fuse=True))
    assert res.report["valid"]


# ---------------------------------------------------------------- the App feature

def test_feature_recomputes_when_the_pattern_changes(tmp_path):
    from freecad_micropattern.cad import feature, texture_feature
    from freecad_micropattern.engine.errors import MicroPatternError

    doc = FreeCAD.newDocument("TextureFeature")
    try:
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = 10, 10, 3
        doc.recompute()
        top = [i + 1 for i, f in enumerate(box.Shape.Faces) if abs(f.CenterOfMass.z - 3) < 1e-9][0]
        pat = feature.make_pattern([(box, ("Face%d" % top,))], pitch=1.0)
        tex = texture_feature.make_texture(pat, feature="sphere", diameter=0.4, depth=0.04)
        assert tex.Proxy.Type == "MicroPatternTexture" and tex.Status == "ok"
        assert tex.FeatureCount == pat.Count == 100 and tex.Valid
        assert abs(tex.VolumeError) < 1e-6
        before = tex.Shape.Volume
        pat.Pitch = 2.0
        doc.recompute()
        assert 0 < pat.Count < 100 and tex.FeatureCount == pat.Count and tex.Status == "ok"
        assert tex.Shape.Volume > before
        report = json.loads(tex.Report)
        assert report["features"]["total"] == pat.Count
        # bad inputs leave nothing behind
        names = [o.Name for o in doc.Objects]
        with pytest.raises(MicroPatternError, match="diameter must be > 0"):
            texture_feature.make_texture(pat, feature="sphere", diameter=0.0, depth=0.04)
        with pytest.raises(MicroPatternError, match="larger than the wall"):
            texture_feature.make_texture(pat, feature="hole", diameter=0.4, depth=5.0)
        assert [o.Name for o in doc.Objects] == names
        # plain points and normals, and the proxy survives save / reopen
        pts, nrm = grid_on_top(size=10, height=3, pitch=2.5)
        plain = texture_feature.make_texture(base=box, points=pts, normals=nrm, feature="cone",
                                             diameter=0.5, depth=0.3, name="Plain")
        assert plain.FeatureCount == len(pts) and plain.Valid
        path = str(tmp_path / "texture.FCStd")
        doc.saveAs(path)
    finally:
        FreeCAD.closeDocument(doc.Name)
    doc = FreeCAD.openDocument(path)
    try:
        tex = doc.getObject("Texture")
        assert tex.Proxy.Type == "MicroPatternTexture"
        doc.getObject("MicroPattern").Pitch = 5.0
        doc.recompute()
        assert tex.Status == "ok" and tex.FeatureCount == doc.getObject("MicroPattern").Count
    finally:
        FreeCAD.closeDocument(doc.Name)


# ---------------------------------------------------------------- the command line

def _cli(*args, cwd):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=REPO)
    return subprocess.run([PY, "-m", "freecad_micropattern"] + [str(a) for a in args],
                          cwd=str(cwd), capture_output=True, text=True, timeout=300, env=env)


def test_cli_texture_on_a_step_file(tmp_path):
    src = str(tmp_path / "tray.step")
    MAKE.tray_solid().exportStep(src)
    top, _ = MAKE.tray_face_numbers(MAKE.tray_solid())
    out = tmp_path / "textured.step"
    proc = _cli("texture", src, "--faces", "Face%d" % top, "--pitch", "1.5", "--feature", "sphere",
                "--diameter", "500um", "--depth", "0.05", "--out", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    report = json.loads((tmp_path / "textured.json").read_text())
    assert report["status"] == "ok"
    feats = report["result"]["features"]
    assert feats["total"] == report["pattern"]["points"] > 100
    assert report["result"]["valid"] and report["result"]["volume"]["ok"]
    assert abs(report["step_roundtrip"]["relative_difference"]) < 1e-6
    back = Part.read(str(out))
    assert back.isValid() and len(back.Solids) == 1
    before = Part.read(src).Volume
    assert before - back.Volume == pytest.approx(report["result"]["volume"]["expected"], rel=1e-6)
    assert (os.stat(str(out)).st_mode & 0o044) == 0o044        # not left 0600 by mkstemp


def test_cli_texture_bad_input(tmp_path):
    src = str(tmp_path / "tray.step")
    MAKE.tray_solid().exportStep(src)
    out = tmp_path / "t.step"
    proc = _cli("texture", src, "--pitch", "2", "--feature", "sphere", "--diameter", "0",
                "--depth", "0.05", "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "diameter must be > 0 mm" in proc.stderr
    proc = _cli("texture", src, "--pitch", "2", "--feature", "hole", "--diameter", "0.5",
                "--depth", "20", "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "larger than the wall" in proc.stderr
    proc = _cli("texture", src, "--pitch", "2", "--feature", "star", "--diameter", "0.5",
                "--depth", "0.1", "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "sphere, hole, cone or tool:FILE" in proc.stderr
    assert not out.exists() and "Traceback" not in proc.stderr


def test_readme_example_textures_the_bundled_seal_ring(tmp_path):
    """The README's texture command, verbatim, on resources/samples/seal.step (also in make run)."""
    src = os.path.join(REPO, "resources", "samples", "seal.step")
    ring = Part.read(src).Solids[0]
    sealing = ring.Faces[1]
    assert type(sealing.Surface).__name__ == "Plane" and abs(sealing.CenterOfMass.z - 10) < 1e-9
    out = tmp_path / "seal_textured.step"
    proc = _cli("texture", src, "--faces", "Face2", "--feature", "sphere", "--diameter", "0.2",
                "--depth", "0.01", "--density", "0.15", "--skip-boundary", "--out", out,
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "seal_textured.json").read_text())
    res = report["result"]
    assert res["features"]["total"] == res["features"]["direct"] == 2431     # as the README says
    assert res["valid"] and res["solids"] == 1 and res["volume"]["ok"]
    assert abs(res["volume"]["relative_error"]) < 1e-6                      # a planar face
    back = Part.read(str(out))
    assert back.isValid() and len(back.Solids) == 1
    assert ring.Volume - back.Volume == pytest.approx(res["volume"]["expected"], rel=1e-6)


@pytest.mark.parametrize("pitch, turn, feature", [("0.5", 0.0, "sphere"), ("0.7", 0.0, "sphere"),
                                                  ("0.6", 37.3, "sphere"), ("0.6", 37.3, "cone")])
def test_cli_textures_its_own_pattern_on_a_full_cylinder_from_step(tmp_path, pitch, turn, feature):
    """The pattern the CLI makes on a full cylinder read from STEP, points at the seam included
    (the seam turned by an odd angle too), is textured: every point is found on its face."""
    cyl = Part.makeCylinder(5, 8)       # 11+ rows, each with a point at or near the seam
    cyl.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0.2, 0.1, 1), turn)
    step = str(tmp_path / "cylinder.step")
    cyl.exportStep(step)
    out = tmp_path / "textured.step"
    proc = _cli("texture", step, "--faces", "Face1", "--pitch", pitch, "--feature", feature,
                "--diameter", float(pitch) / 2, "--depth", 0.05, "--out", out, "--quiet",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "textured.json").read_text())
    assert report["status"] == "ok" and report["result"]["valid"]
    assert report["result"]["features"]["total"] == report["pattern"]["points"]


@pytest.mark.parametrize("feature", ["sphere", "hole"])
def test_cli_textures_a_part_with_an_internal_void(tmp_path, feature):
    """A solid with a void (two shells) from STEP, textured on the pattern the CLI makes: the
    tile split keeps the void's shell as it is (it made one shell of all faces and failed)."""
    part = Part.makeBox(20, 20, 5).cut(Part.makeSphere(1.5, FreeCAD.Vector(10, 10, 2.5)))
    part = part.Solids[0]
    assert len(part.Shells) == 2
    src = str(tmp_path / "voided.step")
    part.exportStep(src)
    top = [i + 1 for i, f in enumerate(Part.read(src).Solids[0].Faces)
           if type(f.Surface).__name__ == "Plane" and abs(f.CenterOfMass.z - 5) < 1e-9][0]
    out = tmp_path / "textured.step"
    proc = _cli("texture", src, "--faces", "Face%d" % top, "--pitch", "1", "--feature", feature,
                "--diameter", "0.5", "--depth", "0.05", "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = json.loads((tmp_path / "textured.json").read_text())["result"]
    assert res["valid"] and res["solids"] == 1 and res["features"]["direct"] == 400
    assert abs(res["volume"]["relative_error"]) < 1e-6
    back = Part.read(str(out)).Solids[0]
    assert back.isValid() and len(back.Shells) == 2
    void = [f for f in back.Faces if type(f.Surface).__name__ == "Sphere"
            and abs(f.Area - 4 * math.pi * 1.5 ** 2) < 1e-6]
    assert len(void) == 1                                   # the void untouched
    assert part.Volume - back.Volume == pytest.approx(res["volume"]["expected"], rel=1e-6)


def test_curved_face_of_a_part_with_a_void():
    cyl = Part.makeCylinder(10, 20).cut(Part.makeSphere(2, FreeCAD.Vector(0, 0, 10))).Solids[0]
    side = [f for f in cyl.Faces if type(f.Surface).__name__ == "Cylinder"]
    pts, nrm = grid_on_cylinder(pitch=2.0)
    spec = TextureSpec(feature="sphere", diameter=0.5, depth=0.05)
    res = texture_solid(cyl, pts, nrm, spec, faces=side, face_ids=np.zeros(len(pts), dtype=int))
    check_result(res, len(pts), 1e-3)
    assert res.report["features"]["direct"] == len(pts) and len(res.shape.Shells) == 2


def _revolved_profile():
    V = FreeCAD.Vector
    wire = Part.makePolygon([V(5, 0, 0), V(8, 0, 2), V(6, 0, 8), V(5, 0, 8), V(5, 0, 0)])
    return Part.Solid(Part.Face(Part.Wire(wire)).revolve(V(0, 0, 0), V(0, 0, 1), 360))


@pytest.mark.parametrize("name", ["sphere", "torus", "cone", "revolved"])
def test_cli_textures_its_own_pattern_on_periodic_faces_turned_by_an_odd_angle(tmp_path, name):
    """The pattern the CLI makes on a full sphere (poles), torus (two seams), cone and a
    revolved profile, the part turned 23° about a skew axis and read from STEP, is textured
    on that same face: every point found, a valid solid, the STEP read back."""
    make = {"sphere": lambda: Part.makeSphere(5), "torus": lambda: Part.makeTorus(7, 2.5),
            "cone": lambda: Part.makeCone(6, 2, 10), "revolved": _revolved_profile}
    solid = make[name]()
    solid.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0.3, 0.2, 1), 23.0)
    step = str(tmp_path / (name + ".step"))
    solid.exportStep(step)
    faces = Part.read(step).Solids[0].Faces
    face = "Face%d" % (max(range(len(faces)), key=lambda i: faces[i].Area) + 1)
    out = tmp_path / "textured.step"
    proc = _cli("texture", step, "--faces", face, "--pitch", "1.0", "--feature", "sphere",
                "--diameter", "0.5", "--depth", "0.05", "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "textured.json").read_text())
    res = report["result"]
    assert report["status"] == "ok" and res["valid"] and res["solids"] == 1
    assert res["features"]["total"] == report["pattern"]["points"] > 50
    assert res["volume"]["ok"] and abs(report["step_roundtrip"]["relative_difference"]) < 1e-6


def test_the_same_solid_gives_the_same_step_bytes_however_many_files_were_written(tmp_path):
    """OCC numbers the product of every STEP file a session writes ('... 9', '... 10'); the
    texture's STEP files do not carry it, so the 1st and the 12th file are byte-identical."""
    box = Part.makeBox(3, 2, 1)
    paths = []
    for i in range(12):
        (tmp_path / str(i)).mkdir()
        paths.append(str(tmp_path / str(i) / "box.step"))     # FILE_NAME holds the file's name
        export_step(box, paths[-1])
    first = open(paths[0], "rb").read()
    assert b"'MicroPattern texture'" in first
    assert all(open(p, "rb").read() == first for p in paths[1:])
    assert all(os.listdir(os.path.dirname(p)) == ["box.step"] for p in paths)


@pytest.mark.parametrize("booleans_measure, ok", [(0.5, True), (0.9, False), (None, None)])
def test_a_mix_of_direct_and_boolean_features_is_still_decided(booleans_measure, ok):
    """When the solid's volume is within OpenCASCADE's accuracy but not the tolerance, the
    direct features are measured by their faces and the Boolean ones each by its own Boolean:
    a right sum passes, a wrong one fails; only overlapping Boolean features stay undecided."""
    from freecad_micropattern.cad.texture import checks

    vol = np.array([1.0, 1.0, 0.25, 0.25])               # expected per feature, mm³
    built = np.ones(4, dtype=bool)
    out = {"notes": [], "expected": 2.5, "ok": False}
    checks._remeasure(out, vol, vol, built, 1e-3, "why",
                      lambda: (np.array([0, 1]), np.array([1.0, 1.0])), None,
                      lambda which, guess: booleans_measure)
    assert out["ok"] is ok
    if ok is not None:
        assert out["checked_by"] == "features one by one"
        assert "2 made by Booleans each by its own Boolean" in out["notes"][-1]
    else:
        assert out["checked_by"] == "not decidable"

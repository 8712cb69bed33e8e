"""The pattern as a FreeCAD Path object and our ``*_post.py`` post-processor.

Real FreeCAD (plain /usr/bin/python3 with FreeCAD's modules) and real rs274: the
exported program is read back like every other program (tests/test_gcode.py).
FreeCAD's own ``PathSegmentWalker`` (behind ``Path.BoundBox`` and the 3D preview)
un-rotates A/B/C about ``Path.Center``: the tests show that it puts each hole of
our Path at its true CAD position.
"""

import json
import os

import numpy as np
import pytest

from freecad_micropattern.cad import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()
import Path  # noqa: E402

from freecad_micropattern import micropattern_post  # noqa: E402
from freecad_micropattern.cad import path as cpath  # noqa: E402
from freecad_micropattern.engine import gcode, ordering, readback  # noqa: E402
from freecad_micropattern.engine.errors import MicroPatternError  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARC_STL = os.path.join(REPO, "resources", "samples", "arc.stl")
needs_rs274 = pytest.mark.skipif(readback.rs274_path() is None,
                                 reason="rs274 missing: apt-get install linuxcnc-uspace")


@pytest.fixture(scope="module")
def arc():
    from freecad_micropattern.engine import Settings, pattern, read_mesh

    res = pattern(read_mesh(ARC_STL), Settings(pitch=1.0, direction="z"))
    rng = np.random.default_rng(0)
    v = rng.normal(size=(60, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.5
    v /= np.linalg.norm(v, axis=1)[:, None]
    p = np.vstack([res.points[:150], 20.0 * v + [25.0, -30.0, 2.0]])
    n = np.vstack([res.normals[:150], v])
    return p, n


@pytest.fixture()
def doc():
    d = FreeCAD.newDocument("MicroPatternPathTest")
    yield d
    FreeCAD.closeDocument(d.Name)


@pytest.mark.parametrize("name", ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt"))
def test_path_object_holds_the_program_with_the_pivot_as_centre(doc, arc, name):
    plan = ordering.plan_machining(*arc, name, compare=False, time_budget=0.5)
    obj = cpath.make_path(doc, plan, gcode.GcodeOptions(cycle="G83"))
    doc.recompute()
    prof = plan.solution.profile
    assert obj.TypeId == "Path::Feature"
    assert tuple(obj.Path.Center) == tuple(prof.pivot)
    assert obj.Holes == len(plan.order)
    assert json.loads(obj.MachineProfile)["name"] == name
    names = [c.Name for c in obj.Path.Commands]
    assert names.count("G83") == len(plan.order)
    rot = [c for c in obj.Path.Commands if c.Name == "G0" and "C" in c.Parameters]
    assert rot and all(set(c.Parameters) <= {"A", "B", "C"} for c in rot)
    # physical letters: the thesis' B (about Z) is C here, the A/B tilt by axis
    tilt = "A" if prof.tilt_axis == "x" else "B"
    assert all(tilt in c.Parameters for c in rot)
    # feeds in mm/s inside FreeCAD
    feeds = {round(c.Parameters["F"], 9) for c in obj.Path.Commands if "F" in c.Parameters}
    assert feeds == {round(prof.feed_mm_min / 60.0, 9)}


@pytest.mark.parametrize("name", ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt"))
def test_freecads_walker_shows_every_hole_at_its_cad_position(arc, name):
    """Path.BoundBox runs FreeCAD's PathSegmentWalker, the code behind the 3D preview.
    With the pivot at the origin and no tilt-axis offset, a path of one rotation and one
    rapid to a hole spans exactly from the origin (the start) to the un-rotated hole."""
    from freecad_micropattern.engine.profiles import load_profile

    prof = load_profile(name).replace(tilt_offset=[0, 0, 0], pivot=[0, 0, 0],
                                      linear_limits=None)
    p, n = arc
    plan = ordering.plan_machining(p, n, prof, compare=False, time_budget=0.5)
    program = gcode.make_program(plan, gcode.GcodeOptions())
    cmds = cpath.program_commands(program, prof)
    rotation = None
    checked = 0
    holes = iter(plan.order.tolist())
    for c in cmds:
        if c.Name == "G0" and "C" in c.Parameters:
            rotation = c
        if c.Name == "G81":
            i = next(holes)
            surface = dict(c.Parameters)
            xyz = (surface["X"], surface["Y"], surface["Z"] + 0.05)    # depth 0.05
            path = Path.Path([rotation, Path.Command("G0", {"X": xyz[0], "Y": xyz[1],
                                                           "Z": xyz[2]})])
            path.Center = FreeCAD.Vector(0, 0, 0)
            bb = path.BoundBox
            want = p[i]
            seen = np.where(want > 0, [bb.XMax, bb.YMax, bb.ZMax], [bb.XMin, bb.YMin, bb.ZMin])
            assert np.abs(seen - want).max() < 2e-4, (i, seen, want)
            checked += 1
    assert checked == len(plan.order) > 150


@needs_rs274
@pytest.mark.parametrize("name, cycle", [("thesis", "G81"), ("linuxcnc-xyzac-trt", "G83"),
                                         ("linuxcnc-xyzbc-trt", "laser")])
def test_post_processor_output_passes_rs274_and_the_hole_check(doc, arc, tmp_path, name, cycle):
    plan = ordering.plan_machining(*arc, name, tolerance=1.0, compare=False, time_budget=0.5)
    opt = gcode.GcodeOptions(cycle=cycle)
    obj = cpath.make_path(doc, plan, opt)
    out = tmp_path / "post.ngc"
    text = micropattern_post.export([obj], str(out), "")
    assert out.read_text() == text
    assert "G21" in text and ("F100" in text) == (cycle != "laser")
    prog = gcode.make_program(plan, opt)
    res = readback.check_program(readback.run_rs274(str(out)), plan, opt, prog)
    assert res.ok, res.problems[:5]
    assert res.holes.tolist() == plan.order.tolist()
    # through the cad layer's helper too, and without the comment lines
    bare = cpath.export_gcode([obj], "-", "--no-header")
    assert "(" not in bare and bare.count("\n") < text.count("\n")


def test_saved_and_reopened(arc, tmp_path):
    plan = ordering.plan_machining(*arc, "linuxcnc-xyzac-trt", compare=False, time_budget=0.5)
    doc = FreeCAD.newDocument("MicroPatternPathSave")
    obj = cpath.make_path(doc, plan)
    name, n_cmds = obj.Name, len(obj.Path.Commands)
    path = str(tmp_path / "path.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    again = FreeCAD.openDocument(path)
    try:
        o = again.getObject(name)
        # FreeCAD keeps G21 as the path's unit setting, not as a command, once restored;
        # the post-processor writes G21 itself
        assert len(o.Path.Commands) == n_cmds - 1 and tuple(o.Path.Center) == (0.0, 0.0, 0.0)
        assert "G21" not in [c.Name for c in o.Path.Commands]
        assert json.loads(o.GcodeOptions)["cycle"] == "G81"
        text = micropattern_post.export([o], "-", "")
        assert sum(ln.startswith("G81 ") for ln in text.splitlines()) == len(plan.order)
        assert [ln for ln in text.splitlines() if not ln.startswith("(")][0] == "G21"
        if readback.rs274_path():
            out = tmp_path / "reopened.ngc"
            out.write_text(text)
            res = readback.check_program(readback.run_rs274(str(out)), plan,
                                         gcode.GcodeOptions(), gcode.make_program(plan))
            assert res.ok, res.problems[:5]
    finally:
        FreeCAD.closeDocument(again.Name)


def test_heads_and_tcp_are_refused(doc, arc):
    plan = ordering.plan_machining(*arc, "head-bc", compare=False, time_budget=0.5)
    with pytest.raises(MicroPatternError, match="rotary tables only"):
        cpath.make_path(doc, plan)
    plan2 = ordering.plan_machining(*arc, "thesis", compare=False, time_budget=0.5)
    with pytest.raises(MicroPatternError, match="3\\+2"):
        cpath.make_path(doc, plan2, gcode.GcodeOptions(dialect="linuxcnc-tcp"))


def test_post_writes_angles_in_degrees_for_any_path_object(doc):
    obj = doc.addObject("Path::Feature", "Plain")
    obj.Path = Path.Path([Path.Command("G0", {"X": 1.23456, "A": 12.5, "C": 370.0}),
                          Path.Command("G1", {"Z": -1, "F": 2.0})])
    text = micropattern_post.export([obj], "-", "--machine linuxcnc-xyzac-trt")
    assert text.splitlines() == ["G21", "G0 X1.2346 A12.5 C370", "G1 Z-1 F120"]
    thesis = micropattern_post.export([obj], "-", "")          # no profile: the thesis'
    assert thesis.splitlines()[1] == "G0 X1.2346 A12.5 B370"
    assert micropattern_post.export([object()], "-", "") is None

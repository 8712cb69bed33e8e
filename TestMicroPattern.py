"""App-side tests of the MicroPattern feature, run by FreeCAD's own test runner.

    FREECAD_USER_HOME=<tmp with Mod/MicroPattern -> repo> freecadcmd -t TestMicroPattern

(``tests/test_freecad_suites.py`` runs it from ``make test``.)  Real FreeCAD,
real documents, no mocks: create a pattern on a box face and a cylinder
face, recompute after the cylinder changes, save and reopen, and compare
the feature's CSV with the command line's for the same saved document.
"""

import json
import math
import os
import shutil
import subprocess
import tempfile
import unittest

import FreeCAD

import freecad_micropattern
from freecad_micropattern.cad import feature
from tools.feature_cli import command_line
from freecad_micropattern.engine.errors import MicroPatternError, SettingsError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(freecad_micropattern.__file__)))
PYTHON = "/usr/bin/python3"
PITCH = 0.5
CLI_TIMEOUT = 240


def run_cli(args, timeout=CLI_TIMEOUT):
    """Run ``python3 -m freecad_micropattern ARGS`` as a user would (no PYTHONPATH); the result."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    return subprocess.run([PYTHON, "-m", "freecad_micropattern"] + list(args), cwd=REPO, env=env,
                          stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, timeout=timeout)


def make_parts(doc):
    """The box and the cylinder both suites pattern, recomputed: (box, cylinder)."""
    box = doc.addObject("Part::Box", "Box")
    box.Length, box.Width, box.Height = 20.0, 10.0, 5.0
    cyl = doc.addObject("Part::Cylinder", "Cylinder")
    cyl.Radius, cyl.Height = 5.0, 10.0
    cyl.Placement.Base = FreeCAD.Vector(40.0, 0.0, 0.0)
    doc.recompute()
    return box, cyl


def make_pad(doc, length=4.0):
    """A PartDesign Body holding a 12 x 6 mm rectangle padded ``length`` mm up from the XY
    plane, recomputed: (body, pad, the number of the pad's top face)."""
    import Part
    body = doc.addObject("PartDesign::Body", "Body")
    sketch = body.newObject("Sketcher::SketchObject", "Sketch")
    support = "AttachmentSupport" if hasattr(sketch, "AttachmentSupport") else "Support"
    setattr(sketch, support, (body.Origin.OriginFeatures[3], [""]))       # XY plane
    sketch.MapMode = "FlatFace"
    corners = [FreeCAD.Vector(*c) for c in ((0, 0, 0), (12, 0, 0), (12, 6, 0), (0, 6, 0))]
    for i in range(4):
        sketch.addGeometry(Part.LineSegment(corners[i], corners[(i + 1) % 4]))
    pad = body.newObject("PartDesign::Pad", "Pad")
    pad.Profile, pad.Length = sketch, length
    doc.recompute()
    top = 1 + [i for i, f in enumerate(pad.Shape.Faces)
               if abs(f.CenterOfMass.z - length) < 1e-9][0]
    return body, pad, top


def _radii(obj, centre=(40.0, 0.0)):
    pts = obj.Proxy.arrays(obj)[0]
    on_cylinder = pts[pts[:, 0] > 30.0]
    return [math.hypot(p[0] - centre[0], p[1] - centre[1]) for p in on_cylinder]


def _same_within(a, b, tol):
    """True when two JSON values are equal, floats within ``tol`` (absolute)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_within(a[k], b[k], tol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_within(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return abs(a - b) <= tol
    return a == b


class MicroPatternFeatureTest(unittest.TestCase):

    def setUp(self):
        self.doc = FreeCAD.newDocument("MicroPatternAppTest")
        self.box, self.cyl = make_parts(self.doc)
        self.tmp = tempfile.mkdtemp(prefix="micropattern-app-")

    def tearDown(self):
        FreeCAD.closeDocument(self.doc.Name)
        shutil.rmtree(self.tmp, ignore_errors=True)

    def make(self, **settings):
        settings.setdefault("pitch", PITCH)
        return freecad_micropattern.make_pattern(
            [(self.cyl, ("Face1",)), (self.box, ("Face6",))], **settings)

    # ---------------------------------------------------------------- creating

    def test_create(self):
        obj = self.make()
        self.assertEqual(obj.TypeId, "Part::FeaturePython")
        self.assertEqual(obj.Proxy.Type, "MicroPattern")
        self.assertTrue(feature.is_pattern(obj))
        self.assertEqual(obj.Status, "ok")
        self.assertGreater(obj.Count, 500)
        self.assertEqual(len(obj.Points), obj.Count)
        self.assertEqual(len(obj.Normals), obj.Count)
        self.assertEqual(len(obj.Shape.Vertexes), obj.Count)
        self.assertEqual(obj.Shape.ShapeType, "Compound")
        # Faces kept in document order, as the CLI orders them.
        self.assertEqual(obj.FaceSpec, "Box.Face6,Cylinder.Face1")
        self.assertEqual([(o.Name, subs) for o, subs in obj.Faces],
                         [("Box", ("Face6",)), ("Cylinder", ("Face1",))])
        for name in ("Coverage", "Within5", "Holes"):
            value = getattr(obj, name)
            self.assertTrue(0.0 <= value <= 1.5, (name, value))
        self.assertGreater(obj.Coverage, 0.5)
        self.assertLess(obj.DeviationMax, 1e-6)
        # Every setting is a property; results are read-only.
        for p in feature.SETTING_PROPERTIES:
            self.assertIn(p.name, obj.PropertiesList)
        for name, _, _ in feature.RESULT_PROPERTIES:
            self.assertIn("ReadOnly", obj.getEditorMode(name), name)
        self.assertAlmostEqual(obj.Pitch.Value, PITCH)
        self.assertTrue(obj.UsePitch)
        self.assertEqual(feature.settings_from_object(obj).pitch, PITCH)
        # The normals are unit vectors, outward on the cylinder (Face1 is its side).
        pts, nrm, reachable = obj.Proxy.arrays(obj)
        self.assertTrue(reachable.all())
        lengths = (nrm ** 2).sum(axis=1) ** 0.5
        self.assertLess(abs(lengths - 1.0).max(), 1e-9)
        side = pts[:, 0] > 30.0
        radial = pts[side] - [40.0, 0.0, 0.0]
        radial[:, 2] = 0.0
        self.assertGreater(((radial * nrm[side]).sum(axis=1)).min(), 0.0)

    def test_the_pattern_cannot_be_moved_on_its_own(self):
        """Issue 15: Placement moved the drawn points and Shape but not Points, the CSV or
        the G-code; now it is hidden from the property editor and a set is undone."""
        obj = self.make()
        points = [tuple(p) for p in obj.Points]
        box = obj.Shape.BoundBox
        self.assertIn("Hidden", obj.getEditorMode("Placement"))
        obj.Placement = FreeCAD.Placement(FreeCAD.Vector(5, 0, 0),
                                          FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), 30))
        self.assertTrue(obj.Placement.isIdentity())
        self.doc.recompute()
        self.assertEqual([tuple(p) for p in obj.Points], points)
        self.assertTrue(obj.Shape.BoundBox.isInside(box.Center))
        self.assertAlmostEqual(obj.Shape.BoundBox.XMin, box.XMin, places=9)
        self.assertTrue(obj.Placement.isIdentity())

    def test_settings_round_trip(self):
        obj = self.make(method="slicing-chain", direction="x", invert_normals=True, margin=0.1,
                        max_a=80.0)
        s = feature.settings_from_object(obj)
        self.assertEqual(s.direction, "x")
        self.assertTrue(s.invert_normals)
        self.assertAlmostEqual(s.margin, 0.1)
        self.assertAlmostEqual(s.max_a, 80.0)
        self.assertIsNone(s.deflection)
        self.assertFalse(obj.UseDeflection)

    def test_max_a_marks_unreachable_points(self):
        # The box top faces +Z (A = 0); the cylinder side is at A = 90 deg.
        obj = self.make(max_a=45.0)
        pts = obj.Proxy.arrays(obj)[0]
        on_side = int((pts[:, 0] > 30.0).sum())
        self.assertEqual(obj.Unreachable, on_side)
        self.assertEqual(len(obj.UnreachableIndices), on_side)
        self.assertEqual(obj.Count, len(pts))

    # ---------------------------------------------------------------- recompute

    def test_recompute_after_the_base_changes(self):
        obj = self.make()
        count = obj.Count
        self.assertLess(max(abs(r - 5.0) for r in _radii(obj)), 1e-6)
        self.cyl.Radius = 8.0
        self.doc.recompute()
        self.assertEqual(obj.Status, "ok")
        self.assertGreater(obj.Count, count)
        self.assertLess(max(abs(r - 8.0) for r in _radii(obj)), 1e-6)
        self.assertEqual(len(obj.Shape.Vertexes), obj.Count)

    def test_a_setting_change_recomputes(self):
        obj = self.make()
        count = obj.Count
        obj.Pitch = 2 * PITCH
        self.doc.recompute()
        self.assertLess(obj.Count, count / 2.5)
        self.assertAlmostEqual(obj.PitchUsed.Value, 2 * PITCH)

    def test_a_broken_recompute_empties_the_results_without_a_traceback(self):
        obj = self.make()
        obj.Pitch = 0.0                     # invalid
        self.doc.recompute()
        self.assertTrue(obj.Status.startswith("error: pitch must be > 0"), obj.Status)
        self.assertEqual(obj.Count, 0)
        self.assertEqual(len(obj.Points), 0)
        obj.Pitch = PITCH
        self.doc.recompute()
        self.assertEqual(obj.Status, "ok")
        self.assertGreater(obj.Count, 0)

    # ---------------------------------------------------------------- errors

    def test_errors_make_nothing(self):
        before = [o.Name for o in self.doc.Objects]
        with self.assertRaises(MicroPatternError):
            freecad_micropattern.make_pattern([], pitch=PITCH)
        with self.assertRaises(SettingsError) as ctx:
            freecad_micropattern.make_pattern([(self.box, ("Face6",))], pitch=-0.2)
        self.assertIn("pitch must be > 0 mm", str(ctx.exception))
        with self.assertRaises(SettingsError) as ctx:
            freecad_micropattern.make_pattern([(self.box, ("Face6",))], pich=0.2)
        self.assertIn("unknown setting", str(ctx.exception))
        with self.assertRaises(MicroPatternError) as ctx:
            freecad_micropattern.make_pattern([(self.box, ("Edge1",))], pitch=PITCH)
        self.assertIn("not a face", str(ctx.exception))
        with self.assertRaises(MicroPatternError) as ctx:
            freecad_micropattern.make_pattern([(self.box, ("Face9",))], pitch=PITCH)
        self.assertIn("Face9", str(ctx.exception))
        with self.assertRaises(MicroPatternError) as ctx:
            freecad_micropattern.make_pattern([(self.box, ("Face6",))], pitch=1000.0)
        self.assertIn("no points", str(ctx.exception))
        self.assertEqual([o.Name for o in self.doc.Objects], before)

    def test_untessellatable_face_is_a_message(self):
        import Part
        wire = Part.makePolygon([FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(1, 0, 0),
                                 FreeCAD.Vector(2, 0, 0), FreeCAD.Vector(0, 0, 0)])
        bad = self.doc.addObject("Part::Feature", "Degenerate")
        bad.Shape = Part.Face(Part.Wire(wire))
        self.doc.recompute()
        before = [o.Name for o in self.doc.Objects]
        with self.assertRaises(MicroPatternError) as ctx:
            freecad_micropattern.make_pattern([(bad, ("Face1",))], pitch=PITCH)
        self.assertIn("Degenerate.Face1 cannot be tessellated", str(ctx.exception))
        self.assertEqual([o.Name for o in self.doc.Objects], before)

    # ---------------------------------------------------------------- undo

    def test_undo_redo(self):
        self.doc.UndoMode = 1
        self.doc.openTransaction("Create MicroPattern")
        obj = self.make()
        name = obj.Name
        self.doc.commitTransaction()
        self.assertIsNotNone(self.doc.getObject(name))
        self.doc.undo()
        self.assertIsNone(self.doc.getObject(name))
        self.doc.redo()
        again = self.doc.getObject(name)
        self.assertIsNotNone(again)
        self.assertGreater(again.Count, 0)

    # ---------------------------------------------------------------- files

    def test_save_and_reopen(self):
        obj = self.make(method="slicing-chain", direction="y", max_a=45.0)
        points = [tuple(v) for v in obj.Points]
        normals = [tuple(v) for v in obj.Normals]
        unreachable = list(obj.UnreachableIndices)
        spacing, holes, worst = list(obj.Spacing), [tuple(v) for v in obj.HoleSamples], \
            obj.WorstRegion
        # the uniformity map's figures: one spacing per point, as the report measures it
        self.assertEqual(len(spacing), obj.Count)
        self.assertAlmostEqual(sum(abs(v - 1.0) <= 0.05 for v in spacing) / len(spacing),
                               obj.Within5, places=12)
        state = obj.Proxy.__getstate__()
        json.dumps(state)
        self.assertEqual(state, obj.Proxy.dumps())
        path = os.path.join(self.tmp, "saved.FCStd")
        self.doc.saveAs(path)
        FreeCAD.closeDocument(self.doc.Name)
        self.doc = FreeCAD.openDocument(path)
        again = self.doc.getObject("MicroPattern")
        self.assertIsNotNone(again)
        self.assertEqual(type(again.Proxy).__module__, "freecad_micropattern.cad.feature")
        self.assertEqual(type(again.Proxy).__name__, "MicroPatternFeature")
        self.assertEqual(again.Proxy.Type, "MicroPattern")
        self.assertEqual([tuple(v) for v in again.Points], points)     # bit for bit
        self.assertEqual([tuple(v) for v in again.Normals], normals)
        self.assertEqual(list(again.UnreachableIndices), unreachable)
        self.assertEqual(list(again.Spacing), spacing)
        self.assertEqual([tuple(v) for v in again.HoleSamples], holes)
        self.assertEqual(again.WorstRegion, worst)
        self.assertEqual(again.Count, len(points))
        self.assertEqual(again.Direction, "y")
        self.assertEqual(len(again.Shape.Vertexes), len(points))
        self.assertNotIn("Invalid", again.State)
        # Still parametric after the reopen.
        self.doc.getObject("Cylinder").Radius = 7.0
        self.doc.recompute()
        self.assertEqual(again.Status, "ok")
        self.assertLess(max(abs(r - 7.0) for r in _radii(again)), 1e-6)

    def test_state_pairs(self):
        proxy = feature.MicroPatternFeature.__new__(feature.MicroPatternFeature)
        self.assertIsNone(proxy.__setstate__({"Type": "MicroPattern", "Version": 1}))
        self.assertEqual(proxy.Type, "MicroPattern")
        proxy.loads("MicroPattern")
        self.assertEqual(proxy.Type, "MicroPattern")
        self.assertEqual(proxy.dumps(), {"Type": "MicroPattern", "Version": feature.VERSION})

    # ---------------------------------------------------------------- the CLI

    def test_same_points_and_csv_as_the_cli(self):
        obj = self.make(max_a=60.0)
        path = os.path.join(self.tmp, "parts.FCStd")
        self.doc.saveAs(path)
        ours = os.path.join(self.tmp, "feature.csv")
        ours_report = os.path.join(self.tmp, "feature.json")
        feature.write_csv(obj, ours, report=ours_report)
        theirs = os.path.join(self.tmp, "cli.csv")
        report = os.path.join(self.tmp, "cli.json")
        args = command_line(obj, path, theirs) + ["--report", report, "--quiet"]
        self.assertIn("--max-a=60.0", args)
        proc = run_cli(args)
        self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
        with open(ours, "rb") as a, open(theirs, "rb") as b:
            mine, cli = a.read(), b.read()
        self.assertGreater(mine.count(b"\n"), 100)
        self.assertEqual(mine, cli)
        with open(report, encoding="utf-8") as handle:
            rep = json.load(handle)
        self.assertEqual(rep["counts"]["points"], obj.Count)
        self.assertEqual(rep["counts"]["excluded"], obj.Unreachable)
        self.assertAlmostEqual(rep["coverage"], obj.Coverage, places=12)
        # the feature's own report: the same counts, excluded points and machine entry
        with open(ours_report, encoding="utf-8") as handle:
            mine_rep = json.load(handle)
        self.assertGreater(mine_rep["counts"]["excluded"], 0)
        # the CLI reads the shapes back from the saved file, whose coordinates may differ
        # from the live document's in their last bits: floats agree to 1e-9
        for key in ("counts", "excluded", "machine", "faces"):
            self.assertTrue(_same_within(mine_rep[key], rep[key], 1e-9), key)
        self.assertEqual(mine_rep["settings"]["pitch"], rep["settings"]["pitch"])


    def test_named_machine_profile_csv_is_the_cli_csv(self):
        from freecad_micropattern.engine import machine_export as export
        names = [n for n in export.profile_names() if n != export.DEFAULT_PROFILE]
        if not names:
            self.skipTest("no machine profiles besides the thesis kinematics yet")
        obj = self.make(method="slicing-chain", direction="x", machine={"profile": names[0]})
        self.assertEqual(obj.MachineProfile, names[0])
        self.assertEqual(obj.Status, "ok")
        path = os.path.join(self.tmp, "parts.FCStd")
        self.doc.saveAs(path)
        ours = os.path.join(self.tmp, "feature.csv")
        feature.write_csv(obj, ours)
        theirs = os.path.join(self.tmp, "cli.csv")
        args = command_line(obj, path, theirs) + ["--quiet"]
        self.assertIn("--machine=%s" % names[0], args)
        proc = run_cli(args)
        self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
        with open(ours, "rb") as a, open(theirs, "rb") as b:
            self.assertEqual(a.read(), b.read())

    def test_results_have_units_and_off_settings_are_hidden(self):
        """The property editor shows "Area 1 806 mm²", "Coverage Percent 98.9" (the panel's
        figure), and no "Margin 0.00 mm" for a margin that is off (pitch / 2)."""
        obj = self.make(method="slicing-chain", direction="x", pitch=1.0)
        self.assertEqual(str(obj.Area.Unit), str(FreeCAD.Units.Area))
        self.assertAlmostEqual(obj.Area.Value, self.box.Shape.Faces[5].Area
                               + self.cyl.Shape.Faces[0].Area, delta=1e-3 * obj.Area.Value)
        self.assertEqual(str(obj.PitchUsed.Unit), str(FreeCAD.Units.Length))
        self.assertEqual(str(obj.NormalErrorMax.Unit), str(FreeCAD.Units.Angle))
        for name in ("Coverage", "Within5", "Crowded", "Holes"):
            self.assertAlmostEqual(getattr(obj, name + "Percent"), 100.0 * getattr(obj, name),
                                   places=9)
            self.assertIn("Hidden", obj.getEditorMode(name))         # the fraction, for scripts
            self.assertNotIn("Hidden", obj.getEditorMode(name + "Percent"))
        self.assertGreater(obj.CoveragePercent, 50.0)
        self.assertFalse(obj.UseMargin)
        self.assertIn("Hidden", obj.getEditorMode("Margin"))
        self.assertIn("Hidden", obj.getEditorMode("MaxA"))
        self.assertIn("Hidden", obj.getEditorMode("GcodeFeed"))
        obj.UseMargin = True
        self.assertNotIn("Hidden", obj.getEditorMode("Margin"))
        obj.UseGcodeFeed = True
        self.assertNotIn("Hidden", obj.getEditorMode("GcodeFeed"))
        path = os.path.join(self.tmp, "units.FCStd")
        self.doc.saveAs(path)
        name = obj.Name
        FreeCAD.closeDocument(self.doc.Name)
        self.doc = FreeCAD.openDocument(path)
        again = self.doc.getObject(name)
        self.assertNotIn("Hidden", again.getEditorMode("Margin"))
        self.assertIn("Hidden", again.getEditorMode("MaxA"))
        self.assertIn("Hidden", again.getEditorMode("Coverage"))

    def test_a_mesh_feature_is_patterned_and_not_textured(self):
        """A Mesh feature (the bundled arc STL) is patterned as the command line patterns the
        file; texturing it is refused by name (a mesh is not a solid), nothing crashes."""
        import Mesh
        from freecad_micropattern.cad.texture.feature import create
        mesh = self.doc.addObject("Mesh::Feature", "Arc")
        mesh.Mesh = Mesh.Mesh(os.path.join(REPO, "resources", "samples", "arc.stl"))
        self.doc.recompute()
        obj = freecad_micropattern.make_pattern([mesh], pitch=1.0)
        self.assertEqual((obj.Status, obj.FaceSpec), ("ok", "Arc.Mesh"))
        self.assertGreater(obj.Count, 400)
        # facet normals (the thesis' rule): every normal is the normal of a mesh triangle
        facet = freecad_micropattern.make_pattern([mesh], pitch=1.0, normals="facet",
                                                  name="Facet")
        import numpy as np
        own = np.array([tuple(f.Normal) for f in mesh.Mesh.Facets])
        got = np.array([tuple(n) for n in facet.Normals])
        nearest = np.linalg.norm(got[:, None, :] - own[None, :, :], axis=2).min(axis=1)
        self.assertLess(float(nearest.max()), 1e-6)
        self.assertNotEqual(list(facet.Normals), list(obj.Normals))     # smooth by default
        with self.assertRaisesRegex(MicroPatternError, "not on both"):
            freecad_micropattern.make_pattern([mesh, (self.box, ("Face6",))], pitch=1.0)
        tex = create(pattern=obj, doc=self.doc, feature="sphere", diameter=0.4, depth=0.05)
        self.doc.recompute()
        self.assertTrue(tex.Status.startswith("error: Arc has no solid to texture"), tex.Status)

    def test_faces_inside_a_partdesign_body(self):
        """A face of a Pad inside a Body (what clicking the solid in the 3D view selects) is
        patterned and textured from outside the Body as any other face: Global links, so
        FreeCAD's scope check stays quiet at every recompute (``tests/test_freecad_suites.py``
        fails on its "out of the allowed scope" message); the pattern follows the Pad."""
        from freecad_micropattern.cad.texture.feature import make_texture
        body, pad, top = make_pad(self.doc)
        obj = freecad_micropattern.make_pattern([(pad, "Face%d" % top)], pitch=1.0)
        self.assertEqual(obj.getTypeIdOfProperty("Faces"), "App::PropertyLinkSubListGlobal")
        self.assertNotIn(obj, body.Group)
        self.assertEqual(obj.Count, 72)
        self.assertEqual({round(v.z, 9) for v in obj.Points}, {4.0})
        tex = make_texture(pattern=obj, doc=self.doc, feature="sphere", diameter=0.4,
                           depth=0.05)
        for name in ("Pattern", "Base", "Tool"):
            self.assertEqual(tex.getTypeIdOfProperty(name), "App::PropertyLinkGlobal")
        self.assertEqual((tex.Status, tex.FeatureCount), ("ok", 72))
        self.assertLess(tex.Shape.Volume, pad.Shape.Volume)
        pad.Length = 7.0
        self.doc.recompute()
        self.assertEqual((obj.Status, obj.Count), ("ok", 72))
        self.assertEqual({round(v.z, 9) for v in obj.Points}, {7.0})
        self.assertEqual(tex.Status, "ok")
        self.assertAlmostEqual(tex.Shape.BoundBox.ZMax, 7.0, places=9)
        self.assertEqual([o.Name for o in self.doc.Objects if "Invalid" in o.State], [])

    def test_gcode_properties_are_the_cli_flags(self):
        """The feature's G-code group drills as the command line's flags do, byte for byte;
        editing it does not recompute the pattern; a value the CLI refuses is refused."""
        from freecad_micropattern.cad import gcode_properties as gp
        obj = self.make(method="slicing-chain", direction="x", pitch=2.0)
        self.assertEqual(gp.program_of(obj), gp.DEFAULT_PROGRAM)
        self.assertEqual(obj.getGroupOfProperty("GcodeCycle"), "G-code")
        gp.apply_fields(obj, {"gcode_order": "zigzag", "gcode_cycle": "G83",
                              "gcode_depth": 0.02, "gcode_clearance": 0.5, "gcode_feed": 120.0,
                              "gcode_peck": 0.1, "gcode_tool": 3, "gcode_spindle": 24000.0,
                              "gcode_dialect": "linuxcnc-tcp"})
        self.assertNotIn("Touched", obj.State)         # a program option, not a pattern one
        self.assertTrue(obj.UseGcodeFeed)
        self.assertFalse(obj.UseGcodeDwell)
        path = os.path.join(self.tmp, "parts.FCStd")
        self.doc.saveAs(path)
        ours = os.path.join(self.tmp, "feature.ngc")
        feature.write_gcode(obj, ours)
        theirs = os.path.join(self.tmp, "cli.ngc")
        args = command_line(obj, path, os.path.join(self.tmp, "cli.csv"), gcode=theirs)
        for flag in ("--cycle=G83", "--feed=120.0", "--order=zigzag", "--tool=3",
                     "--dialect=linuxcnc-tcp"):
            self.assertIn(flag, args)
        self.assertFalse(any(a.startswith("--dwell") for a in args), args)
        proc = run_cli(args + ["--quiet"])
        self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
        with open(ours, "rb") as a, open(theirs, "rb") as b:
            mine, cli = a.read(), b.read()
        self.assertIn(b"G83", mine)
        self.assertIn(b"F120", mine)
        self.assertIn(b"T3", mine)
        self.assertEqual(mine, cli)
        # reopened, the properties are the same
        name = obj.Name
        FreeCAD.closeDocument(self.doc.Name)
        self.doc = FreeCAD.openDocument(path)
        reopened = self.doc.getObject(name)
        self.assertEqual(gp.program_of(reopened)["gcode_options"]["cycle"], "G83")
        # G83 with a zero peck is refused by name, as the command line refuses it
        reopened.GcodePeck = 0.0
        with self.assertRaisesRegex(MicroPatternError, "peck"):
            feature.write_gcode(reopened, os.path.join(self.tmp, "bad.ngc"))
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "bad.ngc")))
        with self.assertRaisesRegex(MicroPatternError, "head|3\\+2|dialect"):
            gp.check_program(dict(gp.DEFAULT_PROGRAM), "head-bc")


if __name__ == "__main__":  # pragma: no cover - FreeCAD's runner imports it
    unittest.main()

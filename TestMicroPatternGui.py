"""GUI tests of the MicroPattern workbench, run by FreeCAD's own test runner under Xvfb.

    FREECAD_USER_HOME=<tmp with Mod/MicroPattern -> repo> QTWEBENGINE_DISABLE_SANDBOX=1 \\
        xvfb-run -a freecad -t TestMicroPatternGui

(``tests/test_freecad_suites.py`` runs it from ``make test`` and fails on
any traceback in FreeCAD's output.)  The steps are what a designer does:
switch to MicroPattern, click faces, run Create pattern, type a pitch,
watch the preview, press OK, change the part, undo and redo, cancel, export
the CSV; each is checked against the document, the Coin scene graph and the
command line.  The tests run in order (``test_NN_...``) on one document.

Environment: ``MICROPATTERN_SCREENSHOT`` (default ``docs/images/workbench.png``
in the repository) is where the screenshot goes; ``MICROPATTERN_GUI_LOG``, if
set, receives the Report view's text at the end.  A faulthandler watchdog
ends FreeCAD (exit code 1) if the suite hangs.
"""

import contextlib
import faulthandler
import math
import os
import shutil
import tempfile
import time
import unittest

import FreeCAD
import FreeCADGui as Gui

import freecad_micropattern
from freecad_micropattern.cad import feature
from tools.feature_cli import command_line
from freecad_micropattern.gui import preferences, task_panel, testing
# Functions only: importing the test class would make FreeCAD's runner run it here too.
from TestMicroPattern import make_pad, make_parts, run_cli

REPO = os.path.dirname(os.path.dirname(os.path.abspath(freecad_micropattern.__file__)))
#: The whole suite must finish within this (then the watchdog ends FreeCAD).
WATCHDOG_SECONDS = float(os.environ.get("MICROPATTERN_GUI_WATCHDOG", "240"))
SCREENSHOT = os.environ.get("MICROPATTERN_SCREENSHOT",
                            os.path.join(REPO, "docs", "images", "workbench.png"))
PITCH_TEXT = "500 µm"
PITCH = 0.5
METHOD = "slicing-chain"


class State:
    """What the ordered steps hand on to each other."""
    doc = None
    pattern = None
    watchdog = None
    tmp = None
    log = None


def _radii(obj, centre=(40.0, 0.0)):
    pts = obj.Proxy.arrays(obj)[0]
    side = pts[pts[:, 0] > 30.0]
    return [math.hypot(p[0] - centre[0], p[1] - centre[1]) for p in side]


def _open_panel_on(*faces):
    Gui.Selection.clearSelection()
    for obj_name, sub in faces:
        Gui.Selection.addSelection(State.doc.Name, obj_name, sub)
    Gui.runCommand("MicroPattern_Create", 0)
    testing.process(0.05)
    panel = task_panel.active_panel()
    assert panel is not None, "Create pattern did not open the task panel"
    return panel


def _tour(test, name):
    """One picture of the README's tour (``tour_<name>.png`` beside the screenshot): the whole
    FreeCAD window, its 3D view not blank."""
    path = os.path.join(os.path.dirname(SCREENSHOT), "tour_%s.png" % name)
    testing.window_shot(path)
    pixels = testing.image_pixels(path)
    test.assertGreater(float(pixels.std()), 10.0, "the tour picture %s is blank" % path)
    return path


def _wait_preview(panel, timeout=60.0):
    testing.wait_until(lambda: not panel.busy(), timeout, "the preview")


@contextlib.contextmanager
def _side_document(name):
    """A new document for one test, closed afterwards, the suite's own active again."""
    doc = FreeCAD.newDocument(name)
    try:
        yield doc
    finally:
        FreeCAD.closeDocument(doc.Name)
        FreeCAD.setActiveDocument(State.doc.Name)
        testing.process(0.1)


def _pattern_by_a_click(test, doc, point, listed):
    """Open the panel with nothing selected, click ``point`` (a FreeCAD.Vector) in the 3D
    view seen from the top, check the panel lists ``listed``, and OK at d = 1 mm: the
    pattern made."""
    Gui.ActiveDocument.ActiveView.viewTop()
    Gui.SendMsgToActiveView("ViewFit")
    testing.process(0.1)
    panel = _open_panel_on()
    testing.click_in_view(point)
    testing.process(0.05)
    test.assertEqual([panel.face_list.item(i).text() for i in range(panel.face_list.count())],
                     [listed])
    testing.type_text(panel.fields["pitch"].editor, "1 mm")
    _wait_preview(panel)
    test.assertEqual(panel.last_error, "")
    test.assertTrue(panel.accept())
    testing.process(0.05)
    return [o for o in doc.Objects if feature.is_pattern(o)][0]


class MicroPatternGuiTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        State.tmp = tempfile.mkdtemp(prefix="micropattern-gui-")
        State.log = open(os.path.join(State.tmp, "faulthandler.txt"), "w")
        faulthandler.dump_traceback_later(WATCHDOG_SECONDS, exit=True, file=State.log)
        State.watchdog = testing.ModalWatchdog()
        State.saved_preferences = {key: preferences.get(key) for key in preferences.DEFAULTS}
        preferences.set("PreviewDelay", 150)
        Gui.activateWorkbench("MicroPatternWorkbench")
        doc = FreeCAD.newDocument("MicroPatternGuiTest")
        doc.UndoMode = 1
        make_parts(doc)
        doc.clearUndos()
        Gui.SendMsgToActiveView("ViewFit")
        testing.process(0.1)
        State.doc = doc

    @classmethod
    def tearDownClass(cls):
        if State.watchdog is not None:
            State.watchdog.stop()
        for key, value in State.saved_preferences.items():     # the user's own values back
            preferences.set(key, value)
        log = os.environ.get("MICROPATTERN_GUI_LOG")
        if log:
            with open(log, "w", encoding="utf-8") as handle:
                handle.write(testing.report_view_text())
        # Close what the suite opened: FreeCAD 1.0 crashes at exit when a test run leaves a
        # document open in the GUI (docs/freecad-notes.md).
        if Gui.Control.activeDialog():
            Gui.Control.closeDialog()
        for name in list(FreeCAD.listDocuments()):
            FreeCAD.closeDocument(name)
        testing.process(0.1)
        faulthandler.cancel_dump_traceback_later()
        # The programs the panel and the feature wrote stay for the pytest session, which
        # reads every one back through rs274 (tests/program_limits.py).
        keep = os.environ.get("MICROPATTERN_TEST_OUTPUTS")
        if keep:
            os.makedirs(keep, exist_ok=True)
            for name in os.listdir(State.tmp):
                if name.endswith(".ngc"):
                    shutil.copy(os.path.join(State.tmp, name), os.path.join(keep, name))
        shutil.rmtree(State.tmp, ignore_errors=True)

    def tearDown(self):
        panel = task_panel.active_panel()
        if panel is not None:           # a failed step must not leave the panel open
            panel.reject()
            testing.process(0.05)
        unexpected = list(State.watchdog.unexpected)
        del State.watchdog.unexpected[:]
        self.assertEqual(unexpected, [], "unexpected dialogs")

    # ---------------------------------------------------------------- the workbench

    def test_01_workbench(self):
        self.assertEqual(Gui.activeWorkbench().__class__.__name__, "MicroPatternWorkbench")
        commands = Gui.listCommands()
        for name in ("MicroPattern_Create", "MicroPattern_ExportCSV", "MicroPattern_ExportGCode",
                     "MicroPattern_CreateDatums"):
            self.assertIn(name, commands)
        actions = testing.toolbar_actions("MicroPattern")
        self.assertIsNotNone(actions, "no MicroPattern toolbar")
        self.assertIn("Create pattern", actions)
        page = preferences.PreferencesPage()
        page.loadSettings()
        self.assertAlmostEqual(page.widgets["DefaultPitch"].property("rawValue"),
                               preferences.get("DefaultPitch"))
        page.widgets["DatumLimit"].setValue(123)
        page.saveSettings()
        self.assertEqual(preferences.get("DatumLimit"), 123)
        # The page is in Edit > Preferences.
        found = []

        def look(dialog):
            found.append(dialog.findChild(testing.QtGui.QWidget, "DefaultPitch") is not None)
            dialog.reject()

        State.watchdog.expect("QDialog", look)
        Gui.showPreferences("MicroPattern", 0)
        testing.process(0.05)
        self.assertEqual(found, [True])

    # ---------------------------------------------------------------- create through the panel

    def test_02_create_pattern_in_the_panel(self):
        doc = State.doc
        scene_before = testing.scene_children()
        panel = _open_panel_on()
        # the box's top is added by a mouse click on it in the 3D view, the cylinder's side as
        # FreeCAD's selection reports a pick (a scripted one: the view looks from the top)
        under = testing.click_in_view(doc.getObject("Box").Shape.Faces[5].CenterOfMass)
        self.assertEqual(((under or {}).get("Object"), (under or {}).get("Component")),
                         ("Box", "Face6"), under)
        Gui.Selection.addSelection(doc.Name, "Cylinder", "Face1")
        testing.process(0.05)
        self.assertEqual([panel.face_list.item(i).text() for i in range(panel.face_list.count())],
                         ["Box.Face6", "Cylinder.Face1"])
        # the faces being edited are highlighted in the 3D view, and follow the list
        both = panel.highlight.triangle_count()
        self.assertGreater(both, 0)
        self.assertEqual(testing.scene_children(), scene_before + 2)   # preview, highlight
        panel.face_list.setCurrentRow(1)
        panel.remove_selected_items()
        one = panel.highlight.triangle_count()
        self.assertTrue(0 < one < both, (one, both))
        panel._add_link(State.doc.getObject("Cylinder"), "Face1")
        self.assertEqual(panel.highlight.triangle_count(), both)
        shot = os.path.join(State.tmp, "highlight.png")
        Gui.Selection.clearSelection()             # not the selection's green: the overlay's
        testing.process(0.1)
        Gui.ActiveDocument.ActiveView.saveImage(shot, 400, 300, "White")
        px = testing.image_pixels(shot).astype(int)
        teal = (px[..., 1] > px[..., 0] + 60) & (px[..., 2] > px[..., 0] + 60)
        self.assertGreater(teal.mean(), 0.005, "the faces are not highlighted")
        Gui.ActiveDocument.ActiveView.viewIsometric()
        Gui.ActiveDocument.ActiveView.fitAll()
        _tour(self, "1_create")
        # every box fits FreeCAD's default task panel (~264 px; it needed ~350 and clipped
        # Cancel, Remove, the pitch and From selection), labels above fields where needed
        for box in panel.form:
            self.assertLessEqual(box.minimumSizeHint().width(), 240, box.windowTitle())
        # tooltips speak the panel's words ("dimple_diameter" was there, issue 15)
        import re
        from freecad_micropattern.gui.fields import humane
        for name, field in panel.fields.items():
            tip = field.editor.toolTip()
            self.assertTrue(tip, name)
            self.assertIsNone(re.search(r"\b[a-z]+_[a-z_]+\b", tip), (name, tip))
        self.assertEqual(humane("give a dimple_diameter with max_a"),
                         "give a dimple diameter with maximum a")
        panel.fields["method"].write(METHOD)
        pitch = panel.fields["pitch"]
        # Both spellings of a pitch are read by the quantity field.
        testing.type_text(pitch.editor, "50 µm")
        self.assertAlmostEqual(pitch.value(), 0.05, places=12)
        testing.type_text(pitch.editor, "0.05 mm")
        self.assertAlmostEqual(pitch.value(), 0.05, places=12)
        testing.type_text(pitch.editor, PITCH_TEXT)
        self.assertAlmostEqual(pitch.value(), PITCH, places=12)
        # The preview is computed off the main thread: the event loop keeps turning.
        gaps, last = [], [time.perf_counter()]

        def beat():
            now = time.perf_counter()
            gaps.append(now - last[0])
            last[0] = now

        heart = testing.QtCore.QTimer()
        heart.setInterval(20)
        heart.timeout.connect(beat)
        heart.start()
        _wait_preview(panel)
        heart.stop()
        _tour(self, "2_preview")
        self.assertEqual(panel.last_error, "")
        # unchecked fields show what this pitch gives (they kept the opening pitch's values)
        margin = panel.fields["margin"]
        self.assertIsNone(margin.value())
        self.assertAlmostEqual(float(margin.editor.property("rawValue")), PITCH / 2, places=9)
        self.assertIsNotNone(panel.preview)
        count = panel.preview.result.count
        self.assertGreater(count, 500)
        self.assertEqual(panel.figures["points"].text(), str(count))
        self.assertTrue(panel.figures["coverage"].text().endswith("%"))
        self.assertIn("√3/2·d² for hex", panel.figures["coverage"].toolTip())
        self.assertEqual(panel.nodes.point_count(), count)
        self.assertEqual(panel.nodes.glyph_count(), count)
        longest = max(gaps) if gaps else 0.0
        testing.console("MICROPATTERN_TIMING preview_longest_event_gap_s=%.3f preview_s=%.2f\n"
                        % (longest, panel.preview.seconds))
        self.assertLess(longest, 1.0, "the GUI froze for %.2f s during the preview" % longest)
        # The panel's own export writes the preview's CSV (compared with the feature's below).
        panel_csv = os.path.join(State.tmp, "panel.csv")
        self.assertEqual(panel.export_csv(panel_csv), panel_csv)
        # A mouse click on the panel's own Export CSV... button opens the file dialog and
        # writes the same bytes (clicked(bool) once passed False as the path).
        clicked_csv = os.path.join(State.tmp, "panel_clicked.csv")
        State.watchdog.expect("file", clicked_csv)
        testing.click(panel.csv_button)
        self.assertEqual([k for k, _ in State.watchdog.seen][-1:], ["file"])
        with open(panel_csv, "rb") as a, open(clicked_csv, "rb") as b:
            self.assertEqual(a.read(), b.read())
        # The G-code box: what Export G-code drills, typed key by key and checked as the
        # command line checks it (the command line's defaults were the only program before).
        g = panel.gcode.fields
        testing.choose_by_keys(g["gcode_cycle"].editor, "G83")
        self.assertEqual(g["gcode_cycle"].value(), "G83")
        testing.click(g["gcode_peck"].use)
        self.assertTrue(g["gcode_peck"].used())
        testing.press_keys(g["gcode_peck"].editor, "0 mm")
        self.assertIn("peck", panel.gcode.status.text())            # G83 needs a peck
        State.watchdog.expect("message", testing.QtGui.QMessageBox.Ok)
        self.assertIsNone(panel.export_gcode(os.path.join(State.tmp, "refused.ngc")))
        self.assertFalse(os.path.exists(os.path.join(State.tmp, "refused.ngc")))
        testing.press_keys(g["gcode_peck"].editor, "10 µm")
        self.assertAlmostEqual(g["gcode_peck"].value(), 0.01, places=12)
        testing.press_keys(g["gcode_depth"].editor, "20 µm")
        self.assertAlmostEqual(g["gcode_depth"].value(), 0.02, places=12)
        testing.click(g["gcode_feed"].use)
        testing.press_keys(g["gcode_feed"].editor, "150")
        self.assertEqual(g["gcode_feed"].value(), 150.0)
        testing.choose_by_keys(g["gcode_order"].editor, "zigzag")
        self.assertEqual(g["gcode_order"].value(), "zigzag")
        self.assertEqual(panel.gcode.status.text(), "")
        panel_ngc, clicked_ngc = (os.path.join(State.tmp, n) for n in ("panel.ngc", "click.ngc"))
        self.assertEqual(panel.export_gcode(panel_ngc), panel_ngc)
        State.watchdog.expect("file", clicked_ngc)
        testing.click(panel.gcode_button)
        with open(panel_ngc, "rb") as a, open(clicked_ngc, "rb") as b:
            self.assertEqual(a.read(), b.read())
        # The uniformity map is shown under the figures, as wide as the panel, and a click on
        # Save map… writes the full map through the file dialog.
        pixmap = panel.map_label.pixmap()
        self.assertTrue(pixmap is not None and not pixmap.isNull(), panel.preview.map_error)
        self.assertGreater(pixmap.width(), 100)
        self.assertLessEqual(pixmap.width(), panel.map_label.parentWidget().width())
        clicked_map = os.path.join(State.tmp, "panel_map.svg")
        State.watchdog.expect("file", clicked_map)
        testing.click(panel.map_button)
        with open(clicked_map, "rb") as handle:
            self.assertTrue(handle.read(5).startswith(b"<?xml"))
        # OK creates the feature in one undoable step.
        self.assertTrue(panel.accept())
        testing.process(0.05)
        self.assertIsNone(task_panel.active_panel())
        self.assertEqual(Gui.Selection.getSelectionEx(), [])             # the faces let go
        scene = Gui.ActiveDocument.ActiveView.getSceneGraph()
        self.assertEqual(scene.findChild(panel.nodes.root), -1)          # the preview is gone
        self.assertEqual(scene.findChild(panel.highlight.root), -1)      # the highlight too
        patterns = [o for o in doc.Objects if feature.is_pattern(o)]
        self.assertEqual(len(patterns), 1)
        obj = patterns[0]
        State.pattern = obj
        self.assertEqual(obj.Status, "ok")
        self.assertEqual(obj.Count, count)
        self.assertAlmostEqual(obj.Pitch.Value, PITCH)
        self.assertEqual(obj.Method, METHOD)
        self.assertEqual(obj.FaceSpec, "Box.Face6,Cylinder.Face1")
        self.assertEqual(type(obj.ViewObject.Proxy).__name__, "ViewProviderMicroPattern")
        drawn = testing.coin_counts(obj)
        self.assertEqual(drawn["points"], obj.Count)
        self.assertEqual(drawn["glyphs"], obj.Count)
        self.assertTrue(drawn["visible"])
        self.assertEqual(doc.UndoNames[:1], ["Create MicroPattern"])
        # selected (a click in the tree), its points take FreeCAD's selection colour
        from freecad_micropattern.gui.view_provider import selection_colour
        nodes = obj.ViewObject.Proxy.nodes
        self.assertFalse(nodes.highlighted())
        Gui.Selection.addSelection(doc.Name, obj.Name)
        testing.process(0.05)
        _tour(self, "3_result")
        self.assertTrue(nodes.highlighted())
        drawn = nodes.point_color.rgb[0].getValue()
        self.assertEqual(tuple(round(c, 3) for c in drawn),
                         tuple(round(c, 3) for c in selection_colour()))
        Gui.Selection.clearSelection()
        testing.process(0.05)
        self.assertFalse(nodes.highlighted())
        feature_csv = os.path.join(State.tmp, "feature.csv")
        feature.write_csv(obj, feature_csv)
        with open(panel_csv, "rb") as a, open(feature_csv, "rb") as b:
            self.assertEqual(a.read(), b.read())
        # OK stored the G-code box in the feature: its program is the panel's, byte for byte
        # (tests/TestMicroPattern checks the feature's against the command line's flags)
        self.assertEqual((obj.GcodeCycle, obj.GcodeOrder), ("G83", "zigzag"))
        self.assertAlmostEqual(obj.GcodeDepth.Value, 0.02, places=12)
        self.assertTrue(obj.UseGcodeFeed and obj.UseGcodePeck and not obj.UseGcodeDwell)
        feature_ngc = os.path.join(State.tmp, "feature.ngc")
        feature.write_gcode(obj, feature_ngc, title="pattern")
        with open(panel_ngc, "rb") as a, open(feature_ngc, "rb") as b:
            mine = a.read()
            self.assertIn(b"G83", mine)
            self.assertIn(b"F150", mine)
            self.assertEqual(mine, b.read())

    def test_02c_every_length_field_reads_micrometres(self):
        """"50 µm" typed key by key in every length field of the Create panel (settings and
        G-code) is 0.05 mm (the Texture panel's: tests/test_texture_gui.py)."""
        from freecad_micropattern.gui.fields import QuantityField
        panel = _open_panel_on(("Box", "Face6"))
        fields = dict(panel.fields, **panel.gcode.fields)
        lengths = {name: f for name, f in fields.items()
                   if isinstance(f, QuantityField) and f.prop.unit == "mm"}
        self.assertEqual(sorted(lengths), ["deflection", "dimple_diameter", "gcode_clearance",
                                           "gcode_depth", "gcode_peck", "margin", "pitch"])
        for name, field in lengths.items():
            if field.use is not None and not field.use.isChecked():
                testing.click(field.use)                    # a real click on its check box
            self.assertTrue(field.used(), name)
            testing.type_text(field.editor, "50 µm")
            self.assertAlmostEqual(field.value(), 0.05, places=12, msg=name)
        panel.reject()
        testing.process(0.05)

    def test_03_recompute_after_the_radius_changes(self):
        doc, obj = State.doc, State.pattern
        count = obj.Count
        doc.openTransaction("Radius")
        doc.getObject("Cylinder").Radius = 7.0
        doc.commitTransaction()
        doc.recompute()
        testing.process(0.05)
        self.assertEqual(obj.Status, "ok")
        self.assertGreater(obj.Count, count)
        self.assertLess(max(abs(r - 7.0) for r in _radii(obj)), 1e-6)
        self.assertEqual(testing.coin_counts(obj)["points"], obj.Count)
        State.count_r7 = obj.Count
        State.count_r5 = count

    def test_04_undo_redo(self):
        doc, obj = State.doc, State.pattern
        name = obj.Name
        doc.undo()                                      # the radius
        doc.recompute()
        testing.process(0.05)
        self.assertEqual(doc.getObject("Cylinder").Radius.Value, 5.0)
        self.assertEqual(obj.Count, State.count_r5)
        self.assertEqual(testing.coin_counts(obj)["points"], State.count_r5)
        doc.undo()                                      # the pattern
        testing.process(0.05)
        self.assertIsNone(doc.getObject(name))
        doc.redo()
        testing.process(0.05)
        again = doc.getObject(name)
        self.assertIsNotNone(again)
        self.assertEqual(again.Count, State.count_r5)
        self.assertEqual(testing.coin_counts(again)["points"], State.count_r5)
        doc.redo()                                      # the radius again
        doc.recompute()
        testing.process(0.05)
        self.assertEqual(again.Count, State.count_r7)
        self.assertEqual(testing.coin_counts(again)["points"], State.count_r7)
        State.pattern = again

    def test_04b_unreachable_points_in_their_own_colour(self):
        doc, obj = State.doc, State.pattern
        doc.openTransaction("Maximum A")
        obj.UseMaxA = True
        obj.MaxA = 45.0                     # the cylinder's side (A = 90) is out of reach
        doc.commitTransaction()
        doc.recompute()
        testing.process(0.05)
        self.assertGreater(obj.Unreachable, 0)
        self.assertLess(obj.Unreachable, obj.Count)
        drawn = testing.coin_counts(obj)
        self.assertEqual(drawn["unreachable"], obj.Unreachable)
        self.assertEqual(drawn["points"], obj.Count)
        drawn_colour = obj.ViewObject.Proxy.nodes.unreachable_color.rgb[0].getValue()
        self.assertEqual(tuple(round(c, 2) for c in drawn_colour),
                         tuple(round(c, 2) for c in obj.ViewObject.UnreachableColor[:3]))
        doc.undo()
        doc.recompute()
        testing.process(0.05)
        self.assertEqual(obj.Unreachable, 0)
        self.assertEqual(testing.coin_counts(obj)["unreachable"], 0)

    def test_05_cancel_leaves_nothing(self):
        doc = State.doc
        names = [o.Name for o in doc.Objects]
        undo = list(doc.UndoNames)
        scene = testing.scene_children()
        panel = _open_panel_on(("Box", "Face2"))
        panel.fields["method"].write(METHOD)
        testing.type_text(panel.fields["pitch"].editor, "1 mm")
        _wait_preview(panel)
        self.assertGreater(panel.nodes.point_count(), 0)
        self.assertTrue(panel.reject())
        testing.process(0.05)
        self.assertIsNone(task_panel.active_panel())
        self.assertEqual([o.Name for o in doc.Objects], names)
        self.assertEqual(list(doc.UndoNames), undo)
        self.assertEqual(testing.scene_children(), scene)
        self.assertFalse(Gui.Control.activeDialog())

    def test_05b_closing_the_document_closes_the_panel(self):
        """Issue 15: closing the document while Create is open left the panel open and the
        Report view full of ReferenceError; now the panel closes with its document."""
        other = FreeCAD.newDocument("MicroPatternClosing")
        part = other.addObject("Part::Box", "Box")
        other.recompute()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(other.Name, part.Name, "Face6")
        Gui.runCommand("MicroPattern_Create", 0)
        testing.process(0.05)
        panel = task_panel.active_panel()
        self.assertIsNotNone(panel)
        before = testing.report_view_text()
        FreeCAD.closeDocument(other.Name)
        testing.wait_until(lambda: not Gui.Control.activeDialog(), 10.0, "the panel to close")
        testing.process(0.3)
        self.assertTrue(panel.closed)
        self.assertIsNone(task_panel.active_panel())
        Gui.Selection.clearSelection()
        testing.process(0.1)
        added = testing.report_view_text()[len(before):]
        self.assertNotIn("ReferenceError", added, added[-2000:])
        self.assertNotIn("Traceback", added, added[-2000:])
        Gui.setActiveDocument(State.doc.Name)

    def test_06_edit_by_double_click(self):
        doc, obj = State.doc, State.pattern
        count = obj.Count
        vobj = obj.ViewObject
        self.assertTrue(vobj.Proxy.doubleClicked(vobj))
        testing.process(0.05)
        panel = task_panel.active_panel()
        self.assertIsNotNone(panel)
        self.assertIs(panel.obj, obj)
        self.assertFalse(testing.coin_counts(obj)["visible"])        # the preview replaces it
        self.assertEqual(panel.face_list.count(), 2)
        self.assertAlmostEqual(panel.fields["pitch"].value(), PITCH)
        # Remove the box face from the list, set a coarser pitch.
        panel.face_list.item(0).setSelected(True)
        panel.remove_button.setChecked(True)
        self.assertEqual(panel.face_list.count(), 1)
        testing.type_text(panel.fields["pitch"].editor, "1 mm")
        _wait_preview(panel)
        self.assertEqual(panel.last_error, "")
        self.assertTrue(panel.accept())
        testing.process(0.05)
        self.assertIsNone(Gui.ActiveDocument.getInEdit())
        self.assertTrue(testing.coin_counts(obj)["visible"])
        self.assertEqual(obj.FaceSpec, "Cylinder.Face1")
        self.assertAlmostEqual(obj.Pitch.Value, 1.0)
        self.assertLess(obj.Count, count)
        self.assertEqual(testing.coin_counts(obj)["points"], obj.Count)
        self.assertEqual(doc.UndoNames[0], "Edit MicroPattern")
        doc.undo()
        testing.process(0.05)
        self.assertAlmostEqual(obj.Pitch.Value, PITCH)
        self.assertEqual(obj.Count, count)
        self.assertEqual(testing.coin_counts(obj)["points"], count)

    def test_06b_edit_mode_left_by_freecad(self):
        """FreeCAD leaves the edit mode itself (a reset edit: Edit > Toggle edit mode, a
        double-click on another object) and closes the dialog without our Cancel: the panel
        lets go of the selection and the 3D view, and the next Create works without
        "Internal C++ object already deleted" in the Report view (issue 15)."""
        doc, obj = State.doc, State.pattern
        before = testing.report_view_text()
        scene = testing.scene_children()
        vobj = obj.ViewObject
        self.assertTrue(vobj.Proxy.doubleClicked(vobj))
        testing.process(0.05)
        panel = task_panel.active_panel()
        self.assertIsNotNone(panel)
        testing.type_text(panel.fields["pitch"].editor, "2 mm")    # a preview is due
        Gui.ActiveDocument.resetEdit()
        testing.process(0.3)
        self.assertFalse(Gui.Control.activeDialog())
        self.assertIsNone(task_panel.active_panel())
        self.assertTrue(panel.closed)
        self.assertTrue(testing.coin_counts(obj)["visible"])
        self.assertAlmostEqual(obj.Pitch.Value, PITCH)                 # nothing was applied
        # a macro or another workbench closes the dialog under the Create panel
        other = _open_panel_on(("Box", "Face6"))
        testing.type_text(other.fields["pitch"].editor, "2 mm")
        Gui.Control.closeDialog()
        testing.process(0.3)
        self.assertTrue(other.closed)
        self.assertIsNone(task_panel.active_panel())
        self.assertEqual(testing.scene_children(), scene)               # preview, highlight gone
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, "Box", "Face6")
        testing.process(0.6)                                           # past the preview delay
        fresh = _open_panel_on(("Box", "Face6"))
        _wait_preview(fresh)
        fresh.reject()
        testing.process(0.05)
        after = testing.report_view_text()[len(before):]
        self.assertNotIn("already deleted", after)
        self.assertNotIn("Traceback", after)

    def refused(self, panel, text):
        """OK on a panel that cannot make the pattern: False, and a message box naming why."""
        State.watchdog.expect("message", testing.QtGui.QMessageBox.Ok)
        self.assertFalse(panel.accept())
        kind, shown = State.watchdog.seen[-1]
        self.assertEqual(kind, "message")
        self.assertIn(text, shown)

    def test_07_errors_are_messages(self):
        doc = State.doc
        names = [o.Name for o in doc.Objects]
        panel = _open_panel_on()
        _wait_preview(panel)
        self.assertIn("no faces selected", panel.last_error)
        # the status is the panel's first box, as in PartDesign, and OK says why in a box
        self.assertIs(panel.form[0], panel.status_box)
        self.assertIn("no faces selected", panel.status.text())
        self.refused(panel, "no faces selected")            # stays open, nothing made
        self.assertIs(task_panel.active_panel(), panel)
        Gui.Selection.addSelection(doc.Name, "Box", "Face6")  # picked while the panel is open
        testing.process(0.05)
        self.assertEqual(panel.face_list.count(), 1)
        Gui.Selection.addSelection(doc.Name, "Box", "Edge1")  # the gate refuses edges
        testing.process(0.05)
        self.assertEqual(panel.face_list.count(), 1)
        for text, expected in (("abc", "cannot read"), ("0 mm", "pitch must be > 0")):
            testing.type_text(panel.fields["pitch"].editor, text)
            _wait_preview(panel)
            self.assertIn(expected, panel.last_error, text)
            self.refused(panel, expected)
        # A face OpenCASCADE cannot mesh.
        import Part
        wire = Part.makePolygon([FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(1, 0, 0),
                                 FreeCAD.Vector(2, 0, 0), FreeCAD.Vector(0, 0, 0)])
        bad = doc.addObject("Part::Feature", "Degenerate")
        bad.Shape = Part.Face(Part.Wire(wire))
        doc.recompute()
        names.append(bad.Name)
        panel.face_list.selectAll()
        panel.remove_selected_items()
        panel._add_link(bad, "Face1")
        testing.type_text(panel.fields["pitch"].editor, "1 mm")
        _wait_preview(panel)
        self.assertIn("cannot be tessellated", panel.last_error)
        self.refused(panel, "cannot be tessellated")
        self.assertEqual([o.Name for o in doc.Objects], names)
        panel.reject()
        testing.process(0.05)
        report = testing.report_view_text()
        self.assertIn("no faces selected", report)
        self.assertIn("cannot be tessellated", report)
        doc.removeObject(bad.Name)

    def test_08_direction_from_an_edge(self):
        panel = _open_panel_on(("Box", "Face6"))
        field = panel.fields["direction"]
        field.pick.setChecked(True)
        self.assertEqual(panel.mode, "direction")
        Gui.Selection.addSelection(State.doc.Name, "Box", "Edge1")   # along z on a Part box
        testing.process(0.05)
        self.assertFalse(field.pick.isChecked())
        edge = State.doc.getObject("Box").Shape.Edge1
        d = edge.Curve.Direction
        value = tuple(float(c) for c in field.value().split(","))
        self.assertLess(sum((a - b) ** 2 for a, b in zip(value, (d.x, d.y, d.z))), 1e-20)
        panel.reject()

    # ---------------------------------------------------------------- files

    def test_09_export_csv_is_the_cli_csv(self):
        doc, obj = State.doc, State.pattern
        path = os.path.join(State.tmp, "parts.FCStd")
        doc.saveAs(path)
        ours = os.path.join(State.tmp, "gui.csv")
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(State.doc.Name, obj.Name)
        State.watchdog.expect("file", ours)
        Gui.runCommand("MicroPattern_ExportCSV", 0)
        testing.process(0.05)
        self.assertEqual([k for k, _ in State.watchdog.seen][-1:], ["file"])
        self.assertTrue(os.path.isfile(ours))
        theirs = os.path.join(State.tmp, "cli.csv")
        args = command_line(obj, path, theirs) + ["--quiet"]
        proc = run_cli(args, timeout=180)
        self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
        with open(ours, "rb") as a, open(theirs, "rb") as b:
            mine, cli = a.read(), b.read()
        self.assertEqual(mine.count(b"\n"), obj.Count + 1)
        self.assertEqual(mine, cli)
        # the JSON report beside it carries the figures the command line's report has
        import json

        with open(os.path.join(State.tmp, "gui.json"), encoding="utf-8") as handle:
            ours_report = json.load(handle)
        with open(os.path.join(State.tmp, "cli.json"), encoding="utf-8") as handle:
            cli_report = json.load(handle)
        self.assertEqual(ours_report["counts"], cli_report["counts"])
        self.assertEqual(ours_report["machine"], cli_report["machine"])
        self.assertEqual(ours_report["faces"], cli_report["faces"])
        self.assertAlmostEqual(ours_report["coverage"], cli_report["coverage"], places=6)

    def test_10_reopen_in_the_gui(self):
        doc = State.doc
        path = doc.FileName
        count = State.pattern.Count
        FreeCAD.closeDocument(doc.Name)
        testing.process(0.05)
        doc = FreeCAD.openDocument(path)
        doc.UndoMode = 1
        testing.process(0.1)
        obj = doc.getObject("MicroPattern")
        self.assertIsNotNone(obj)
        self.assertEqual(type(obj.ViewObject.Proxy).__name__, "ViewProviderMicroPattern")
        self.assertEqual(obj.Count, count)
        self.assertEqual(testing.coin_counts(obj)["points"], count)
        State.doc, State.pattern = doc, obj

    def test_11_gcode_command(self):
        doc = State.doc
        small = freecad_micropattern.make_pattern([(doc.getObject("Box"), ("Face6",))], pitch=4.0,
                                                  method=METHOD, name="Small")
        State.small = small
        self.assertGreater(small.Count, 3)
        doc.save()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, small.Name)
        ours = os.path.join(State.tmp, "gui.ngc")
        State.watchdog.expect("file", ours)
        Gui.runCommand("MicroPattern_ExportGCode", 0)
        testing.process(0.05)
        self.assertTrue(os.path.isfile(ours), "no G-code written")
        theirs = os.path.join(State.tmp, "cli.ngc")
        args = command_line(small, doc.FileName, os.path.join(State.tmp, "small.csv"))
        args += ["--gcode", theirs, "--quiet"]
        proc = run_cli(args, timeout=180)
        self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
        with open(ours, "rb") as a, open(theirs, "rb") as b:
            mine, cli = a.read(), b.read()
        self.assertIn(b"G21", mine)
        self.assertEqual(mine, cli)

    def test_12_datums(self):
        doc = State.doc
        small = State.small
        n = small.Count
        self.assertGreater(n, 3)
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, small.Name)
        preferences.set("DatumLimit", n - 1)
        before = len(doc.Objects)
        State.watchdog.expect("message", testing.QtGui.QMessageBox.No)
        Gui.runCommand("MicroPattern_CreateDatums", 0)
        testing.process(0.05)
        self.assertEqual(len(doc.Objects), before)               # answered No: nothing
        State.watchdog.expect("message", testing.QtGui.QMessageBox.Yes)
        Gui.runCommand("MicroPattern_CreateDatums", 0)
        testing.process(0.05)
        self.assertEqual(len(doc.Objects), before + 1 + 2 * n)   # group, points, lines
        group = doc.getObject("MicroPatternDatums")
        self.assertEqual(len(group.Group), 2 * n)
        self.assertEqual(doc.UndoNames[0], "Create datums")
        # The pattern changes (a new pitch): its datums are marked stale, not left as if right.
        self.assertFalse(small.DatumsStale)
        doc.openTransaction("Pitch")
        pitch = small.Pitch.Value
        small.Pitch = pitch * 0.8
        doc.commitTransaction()
        doc.recompute()
        testing.process(0.1)
        self.assertNotEqual(small.Count, n)
        self.assertTrue(small.DatumsStale)
        self.assertTrue(group.Label.endswith("(stale)"), group.Label)
        self.assertIn("make the datums again", testing.report_view_text())
        doc.undo()
        doc.recompute()
        testing.process(0.1)
        self.assertEqual(small.Count, n)
        self.assertFalse(small.DatumsStale)
        self.assertFalse(group.Label.endswith("(stale)"), group.Label)
        # In the active Body: PartDesign datums.
        preferences.set("DatumLimit", 500)
        body = doc.addObject("PartDesign::Body", "Body")
        Gui.ActiveDocument.ActiveView.setActiveObject("pdbody", body)
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, small.Name)
        Gui.runCommand("MicroPattern_CreateDatums", 0)
        testing.process(0.05)
        kinds = sorted({o.TypeId for o in body.Group})
        self.assertEqual(kinds, ["PartDesign::Line", "PartDesign::Point"])
        self.assertEqual(len(body.Group), 2 * n)
        pts = small.Proxy.arrays(small)[0]
        first = [o for o in body.Group if o.TypeId == "PartDesign::Point"][0]
        self.assertLess((first.Placement.Base - FreeCAD.Vector(*pts[0])).Length, 1e-9)
        Gui.ActiveDocument.ActiveView.setActiveObject("pdbody", None)

    def test_12b_a_face_inside_a_body_picked_by_a_click(self):
        """A click on a Pad's face in a PartDesign Body adds that face; the pattern OK makes of
        it, outside the Body, links into it without FreeCAD's "out of the allowed scope" at
        each recompute (Global links, cad/link_scope.py), and follows the Pad."""
        with _side_document("MicroPatternBody") as doc:
            body, pad, top = make_pad(doc)
            obj = _pattern_by_a_click(self, doc, pad.Shape.Faces[top - 1].CenterOfMass,
                                      "Pad.Face%d" % top)
            self.assertNotIn(obj, body.Group)
            self.assertEqual([(o.Name, subs) for o, subs in obj.Faces],
                             [("Pad", ("Face%d" % top,))])
            self.assertEqual((obj.Status, obj.Count), ("ok", 72))
            pad.Length = 7.0
            doc.recompute()
            testing.process(0.05)
            self.assertEqual((obj.Status, obj.Count), ("ok", 72))
            self.assertEqual({round(v.z, 9) for v in obj.Points}, {7.0})
            self.assertNotIn("out of the allowed scope", testing.report_view_text())
        self.assertEqual(Gui.ActiveDocument.Document.Name, State.doc.Name)

    def test_12c_a_linked_part_in_an_assembly_picked_by_a_click(self):
        """A click on a face of an App::Link inside a moved App::Part (how an assembly holds
        its parts) adds ``Link.FaceN``, and the pattern lies on the face where the 3D view
        shows it, not at the App::Part's origin."""
        import Part
        with _side_document("MicroPatternAssembly") as doc:
            box = doc.addObject("Part::Box", "Box")
            box.Length, box.Width, box.Height = 10.0, 6.0, 3.0
            box.Placement.Base = FreeCAD.Vector(-40.0, -40.0, 0.0)
            box.Visibility = False
            assembly = doc.addObject("App::Part", "Assembly")
            assembly.Placement = FreeCAD.Placement(FreeCAD.Vector(30.0, 0.0, 0.0),
                                                   FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), 30))
            link = doc.addObject("App::Link", "Link")
            link.setLink(box)
            link.LinkPlacement = FreeCAD.Placement(FreeCAD.Vector(0.0, 10.0, 0.0),
                                                   FreeCAD.Rotation())
            assembly.addObject(link)
            doc.recompute()
            shown = Part.getShape(assembly, "Link.Face6", needSubElement=True)
            obj = _pattern_by_a_click(self, doc, shown.CenterOfMass, "Link.Face6")
            self.assertEqual((obj.Status, obj.Count), ("ok", 60))
            far = max(shown.distToShape(Part.Vertex(p))[0] for p in obj.Points)
            self.assertLess(far, 1e-6)
        self.assertEqual(Gui.ActiveDocument.Document.Name, State.doc.Name)

    # ---------------------------------------------------------------- picture and speed

    def test_13_screenshot(self):
        doc, obj = State.doc, State.pattern
        for o in doc.Objects:
            if o.Name.startswith("MicroPattern") and o is not obj or o.Name in ("Small", "Body"):
                o.ViewObject.Visibility = False
        for o in doc.Objects:
            if o.TypeId in ("Part::Vertex", "Part::Line", "PartDesign::Point", "PartDesign::Line"):
                o.ViewObject.Visibility = False
        obj.ViewObject.Visibility = True
        obj.ViewObject.ShowNormals = True
        obj.ViewObject.GlyphLength = 1.5
        view = Gui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        testing.process(0.2)
        folder = os.path.dirname(SCREENSHOT)
        os.makedirs(folder, exist_ok=True)
        view.saveImage(SCREENSHOT, 800, 600, "White")
        pixels = testing.image_pixels(SCREENSHOT)
        point = testing.colour_share(pixels, tuple(obj.ViewObject.PointColor))
        normal = testing.colour_share(pixels, tuple(obj.ViewObject.NormalColor))
        white = testing.colour_share(pixels, (1.0, 1.0, 1.0), 2)
        testing.console("MICROPATTERN_SCREENSHOT %s point=%.4f normal=%.4f white=%.3f\n"
                        % (SCREENSHOT, point, normal, white))
        self.assertGreater(point, 0.002, "the point colour is missing from the screenshot")
        self.assertGreater(normal, 0.002, "the normal colour is missing from the screenshot")
        self.assertLess(white, 0.995, "the screenshot is blank")

    def test_13b_points_coloured_by_spacing_and_the_holes_drawn(self):
        """The top of a filleted block by slicing-chain across x (a strip of holes on the
        fillets along y): ColorBy Spacing draws each point in the map's colour of its stored
        spacing, ShowHoles draws the stored hole samples black on the faces, both seen in a
        screenshot; Uniform and hiding the holes go back."""
        import numpy as np
        from freecad_micropattern.engine.plot import COLOURS, spacing_colours
        from freecad_micropattern.gui.view_provider import ViewProviderMicroPattern

        doc = State.doc
        box = FreeCAD.ActiveDocument.addObject("Part::Feature", "FilletBlock")
        solid = __import__("Part").makeBox(40, 30, 10)
        solid = solid.makeFillet(3, [e for e in solid.Edges if e.BoundBox.ZMin > 9.99])
        box.Shape = solid
        names = tuple("Face%d" % (i + 1) for i, f in enumerate(solid.Faces)
                      if f.BoundBox.ZMin > 6.99)
        obj = feature.make_pattern([(box, names)], doc, name="Strip",
                                   view_provider=ViewProviderMicroPattern, pitch=0.5,
                                   method="slicing-chain", direction="x")
        testing.process(0.1)
        self.assertEqual(len(obj.Spacing), obj.Count)
        self.assertGreater(len(obj.HoleSamples), 100)
        self.assertIn("mm²", obj.WorstRegion)
        vp = obj.ViewObject
        nodes = vp.Proxy.nodes
        self.assertFalse(nodes.coloured())
        vp.ColorBy = "Spacing"
        testing.process(0.1)
        self.assertTrue(nodes.coloured())
        want = spacing_colours(np.asarray(obj.Spacing))
        drawn = np.array([c.getValue() for c in nodes.point_color.rgb])
        self.assertEqual(len(drawn), obj.Count)
        self.assertLess(float(np.abs(drawn - want).max()), 1e-6)
        vp.ShowHoles = True
        testing.process(0.1)
        self.assertEqual(nodes.hole_count(), len(obj.HoleSamples))
        shown = {o.Name: o.ViewObject.Visibility for o in doc.Objects}
        for o in doc.Objects:
            o.ViewObject.Visibility = o is obj      # the points alone: edges are dark too
        view = Gui.ActiveDocument.ActiveView
        view.viewTop()
        view.fitAll()
        testing.process(0.2)
        shot = os.path.join(State.tmp, "spacing.png")
        view.saveImage(shot, 800, 600, "White")
        pixels = testing.image_pixels(shot)
        hole = tuple(int(COLOURS["hole"][i:i + 2], 16) / 255.0 for i in (1, 3, 5))
        typical = tuple(float(c) for c in want[int(np.argmin(np.abs(np.asarray(obj.Spacing)
                                                                      - 1.0)))])
        self.assertGreater(testing.colour_share(pixels, hole, 8), 0.0005)
        self.assertGreater(testing.colour_share(pixels, typical, 8), 0.002)
        vp.ColorBy = "Uniform"
        vp.ShowHoles = False
        testing.process(0.1)
        self.assertFalse(nodes.coloured())
        self.assertEqual(nodes.hole_count(), 0)
        for o in doc.Objects:
            o.ViewObject.Visibility = shown[o.Name]
        doc.removeObject(obj.Name)
        doc.removeObject(box.Name)
        testing.process(0.05)

    def test_14_200k_points_draw(self):
        """200 k points recompute and draw completely (every point and glyph in Coin).

        The times are printed as a MICROPATTERN_TIMING line; the < 2 s target is
        measured and written down by ``make bench`` (section ``gui``), not asserted
        here: performance targets live in benchmarks, never in timed unit tests.
        """
        doc = State.doc
        plate = doc.addObject("Part::Box", "Plate")
        plate.Length, plate.Width, plate.Height = 100.0, 100.0, 1.0
        plate.Placement.Base = FreeCAD.Vector(0, 40, 0)
        doc.recompute()
        t0 = time.perf_counter()
        big = freecad_micropattern.make_pattern([(plate, ("Face6",))], pitch=0.2236,
                                                method=METHOD, direction="x", name="Big")
        first = time.perf_counter() - t0
        testing.process(0.05)
        self.assertGreater(big.Count, 195_000)
        engine = big.ComputeTime
        # The same recompute again with the engine's result handed over: what is left is
        # the feature's work (machine angles, properties, vertex compound, Part's and our
        # view provider) plus the redraw.
        faces = feature.resolve_faces(big.Faces)
        settings = feature.settings_from_object(big)
        runs = []
        for _ in range(3):                  # the best of three: less noise from other jobs
            big.Proxy.set_precomputed(faces, settings, big.Proxy.last_result)
            big.touch()
            w0, c0 = time.perf_counter(), time.process_time()
            doc.recompute()
            testing.process(0.0)
            Gui.ActiveDocument.ActiveView.fitAll()
            Gui.ActiveDocument.ActiveView.redraw()
            testing.process(0.0)
            runs.append((time.process_time() - c0, time.perf_counter() - w0))
        cpu, wall = min(runs)
        vp = big.ViewObject.Proxy
        w1, c1 = time.perf_counter(), time.process_time()
        vp._drawn = None
        vp.redraw()
        Gui.ActiveDocument.ActiveView.redraw()
        testing.process(0.0)
        draw_wall, draw_cpu = time.perf_counter() - w1, time.process_time() - c1
        self.assertEqual(big.Status, "ok")
        self.assertEqual(testing.coin_counts(big)["points"], big.Count)
        self.assertEqual(testing.coin_counts(big)["glyphs"], big.Count)
        testing.console("MICROPATTERN_TIMING points=%d first_recompute_s=%.2f engine_s=%.2f "
                        "feature_recompute_and_draw_s=%.2f (cpu %.2f) redraw_only_s=%.2f "
                        "(cpu %.2f)\n" % (big.Count, first, engine, wall, cpu, draw_wall,
                                          draw_cpu))
        doc.removeObject(big.Name)
        doc.removeObject(plate.Name)

    def test_15_a_mesh_feature_is_patterned(self):
        """A Mesh feature (the bundled arc STL imported) selected in the tree is patterned
        through the panel by the engine, as the command line patterns the STL file: the
        same CSV bytes.  CAD faces and a mesh in one pattern are refused by name."""
        import Mesh
        stl = os.path.join(REPO, "resources", "samples", "arc.stl")
        doc = FreeCAD.newDocument("MicroPatternMesh")
        try:
            Mesh.insert(stl, doc.Name)
            mesh = doc.Objects[-1]
            box = doc.addObject("Part::Box", "MeshBox")
            doc.recompute()
            Gui.Selection.clearSelection()
            Gui.Selection.addSelection(doc.Name, mesh.Name)        # a click in the tree
            Gui.runCommand("MicroPattern_Create", 0)
            testing.process(0.05)
            panel = task_panel.active_panel()
            self.assertIsNotNone(panel, "Create pattern ignored the mesh")
            self.assertEqual([panel.face_list.item(i).text()
                              for i in range(panel.face_list.count())],
                             ["%s.Mesh" % mesh.Label])
            self.assertEqual(panel.highlight.triangle_count(), mesh.Mesh.CountFacets)
            testing.type_text(panel.fields["pitch"].editor, "500 µm")
            _wait_preview(panel)
            self.assertEqual(panel.last_error, "")
            count = panel.preview.result.count
            self.assertGreater(count, 1000)
            # a CAD face picked beside the mesh: refused with a message, nothing computed
            panel._add_link(box, "Face6")
            _wait_preview(panel)
            self.assertIn("not on both", panel.last_error)
            panel.face_list.setCurrentRow(1)
            panel.remove_selected_items()
            _wait_preview(panel)
            self.assertEqual(panel.last_error, "")
            self.assertTrue(panel.accept())
            testing.process(0.05)
            obj = [o for o in doc.Objects if feature.is_pattern(o)][0]
            self.assertEqual((obj.Status, obj.Count, obj.FaceSpec),
                             ("ok", count, "%s.Mesh" % mesh.Name))
            self.assertGreater(obj.Area.Value, 500.0)
            self.assertEqual(testing.coin_counts(obj)["points"], count)
            ours = os.path.join(State.tmp, "mesh_feature.csv")
            feature.write_csv(obj, ours)
            theirs = os.path.join(State.tmp, "mesh_cli.csv")
            proc = run_cli(["pattern", stl, "--pitch=0.5", "--out", theirs, "--quiet"])
            self.assertEqual(proc.returncode, 0, proc.stderr.decode("utf-8", "replace"))
            with open(ours, "rb") as a, open(theirs, "rb") as b:
                self.assertEqual(a.read(), b.read())
            # the mesh moved: the pattern follows on recompute
            mesh.Placement.Base = FreeCAD.Vector(0, 0, 5)
            doc.recompute()
            self.assertEqual(obj.Count, count)
            self.assertAlmostEqual(min(p.z for p in obj.Points) - 5.0,
                                   min(p.z for p in Mesh.Mesh(stl).Points), delta=0.5)
        finally:
            if Gui.Control.activeDialog():
                Gui.Control.closeDialog()
            FreeCAD.closeDocument(doc.Name)
            testing.process(0.05)
            FreeCAD.setActiveDocument(State.doc.Name)

    def test_16_texture_tour(self):
        """The tour's last picture: the small pattern's box textured with spherical dimples
        through the Texture panel (values typed with keys, OK pressed)."""
        from freecad_micropattern.gui.texture_panel import TexturePanel
        import gc
        doc, small = State.doc, State.small
        for o in doc.Objects:
            if o.ViewObject is not None and o.Name not in ("Box", small.Name):
                o.ViewObject.Visibility = False
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, small.Name)
        Gui.runCommand("MicroPattern_Texture", 0)
        testing.process(0.05)
        panel = [o for o in gc.get_objects() if isinstance(o, TexturePanel)][-1]
        testing.type_text(panel.diameter.editor, "2 mm")
        testing.type_text(panel.depth.editor, "400 µm")
        self.assertEqual((panel.values()["diameter"], panel.values()["depth"]), (2.0, 0.4))
        self.assertTrue(panel.accept())
        testing.process(0.1)
        tex = [o for o in doc.Objects if o.Name.startswith("Texture")][-1]
        self.assertEqual(tex.Status, "ok")
        self.assertEqual(tex.FeatureCount, small.Count)
        Gui.Selection.clearSelection()
        Gui.ActiveDocument.ActiveView.viewIsometric()
        Gui.ActiveDocument.ActiveView.fitAll()
        Gui.Selection.addSelection(doc.Name, tex.Name)
        _tour(self, "4_texture")
        Gui.Selection.clearSelection()
        doc.removeObject(tex.Name)
        doc.getObject("Box").ViewObject.Visibility = True
        doc.recompute()

    def test_99_no_traceback(self):
        report = testing.report_view_text()
        self.assertNotIn("Traceback", report, report[-4000:])


if __name__ == "__main__":  # pragma: no cover - FreeCAD's runner imports it
    unittest.main()

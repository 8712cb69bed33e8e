"""The Texture command in the real GUI (FreeCAD under Xvfb, about 20 s).

A designer's steps: select a pattern, run ``MicroPattern_Texture``, tick the
preview (instanced Coin shapes, no Boolean), OK; build it; change the
pattern's pitch and see the texture follow; undo.  The script runs inside
``freecad`` and writes what it saw to a JSON file; any traceback fails.
"""

import textwrap

from gui_support import gui_script, needs_gui, run_gui_script

SCRIPT = textwrap.dedent('''
    import json, os, traceback
    out = {}
    try:
        import FreeCAD, FreeCADGui as Gui
        from PySide import QtGui
        Gui.activateWorkbench("MicroPatternWorkbench")
        out["registered"] = "MicroPattern_Texture" in Gui.listCommands()
        from freecad_micropattern.gui import commands
        out["toolbar"] = "MicroPattern_Texture" in commands.TOOLBAR
        doc = FreeCAD.newDocument("TextureGui")
        doc.UndoMode = 1
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = 10, 10, 3
        doc.recompute()
        from freecad_micropattern.cad import feature
        from freecad_micropattern.gui.view_provider import ViewProviderMicroPattern
        top = [i + 1 for i, f in enumerate(box.Shape.Faces) if abs(f.CenterOfMass.z - 3) < 1e-9][0]
        pat = feature.make_pattern([(box, ("Face%d" % top,))], pitch=1.0,
                                   view_provider=ViewProviderMicroPattern)
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(doc.Name, pat.Name)
        Gui.runCommand("MicroPattern_Texture", 0)
        out["dialog"] = bool(Gui.Control.activeDialog())
        import gc
        from freecad_micropattern.gui.texture_panel import TexturePanel
        panel = [o for o in gc.get_objects() if isinstance(o, TexturePanel)][-1]
        from freecad_micropattern.gui import testing
        testing.type_text(panel.diameter.editor, "400 µm")   # units as in FreeCAD's panels
        testing.type_text(panel.depth.editor, "0.04 mm")
        v = panel.values()
        out["typed"] = [v["diameter"], v["depth"]]
        testing.type_text(panel.depth.editor, "4 s")
        try:
            refused = panel.values()["depth"]      # the widget refused the key "s": "4 "
        except Exception as exc:
            refused = str(exc)
        out["wrong_unit"] = [panel.depth.text(), panel.info.text(), refused]
        testing.type_text(panel.depth.editor, "40 µm")
        out["typed_again"] = panel.values()["depth"]
        out["tips"] = [w.toolTip() for w in (panel.kind, panel.diameter.editor,
                                             panel.depth.editor, panel.density, panel.fuse,
                                             panel.drill, panel.skip, panel.preview,
                                             panel.cancel_button)]
        # fits FreeCAD's default task panel (the Combo View starts ~264 px wide)
        combo = [d for d in Gui.getMainWindow().findChildren(QtGui.QDockWidget)
                 if d.objectName() == "Combo View"]
        out["widths"] = [panel.form.minimumSizeHint().width(),
                         combo[0].width() if combo else None]
        panel.preview.setChecked(True)
        out["accepted"] = bool(panel.accept())
        tex = [o for o in doc.Objects if o.Name.startswith("Texture")][0]
        sw = tex.ViewObject.Proxy.switch
        out["preview"] = [tex.Status, sw.whichChild.getValue(), sw.getNumChildren()]
        tex.ViewObject.Visibility = False               # Hide (space bar) hides the discs too
        out["hidden"] = sw.whichChild.getValue()
        tex.ViewObject.Visibility = True
        out["shown"] = sw.whichChild.getValue()
        tex.Preview = False
        doc.recompute()
        out["built"] = [tex.Status, tex.FeatureCount, pat.Count, tex.Valid,
                        sw.whichChild.getValue()]
        pat.Pitch = 2.0
        doc.recompute()
        out["after_pitch"] = [pat.Count, tex.FeatureCount, tex.Status]
        n = len(doc.Objects)
        doc.undo()
        out["undo"] = [n, len(doc.Objects)]
    except Exception:
        out["error"] = traceback.format_exc()
    with open(os.environ["GUI_OUT"], "w") as fh:
        json.dump(out, fh)
    os._exit(0)
''')


@needs_gui
def test_texture_command_in_the_gui(tmp_path):
    out, _ = run_gui_script(tmp_path, SCRIPT)
    assert out["registered"] and out["toolbar"] and out["dialog"] and out["accepted"], out
    assert out["typed"] == [0.4, 0.04] and out["typed_again"] == 0.04   # 400 µm is 0.4 mm
    # "4 s" typed key by key: FreeCAD's quantity field drops the "s" and reads the "4 " left in
    # the unit it was showing (the schema showed 0.04 mm as "40 µm": 4 µm), as FreeCAD's own
    # panels do; or the text is refused by name.  Never a depth the field does not show.
    text, info, refused = out["wrong_unit"]
    if "s" in text:
        assert isinstance(refused, str) and refused.startswith("depth"), out["wrong_unit"]
        assert info == "<b>%s</b>" % refused
    else:
        assert text.strip() == "4" and refused in (4.0, 0.004), out["wrong_unit"]
    assert all(len(tip) > 20 for tip in out["tips"]), out["tips"]
    needed, combo_width = out["widths"]
    assert needed <= 240 and (combo_width is None or needed <= combo_width - 20), out["widths"]
    assert out["preview"] == ["preview", 0, 1]                     # instanced shapes drawn
    assert out["hidden"] == -1 and out["shown"] == 0
    status, made, points, valid, which = out["built"]
    assert status == "ok" and made == points == 100 and valid and which == -1
    count, made, status = out["after_pitch"]
    assert status == "ok" and made == count < 100                   # the texture followed
    assert out["undo"][1] == out["undo"][0] - 1                     # undo removed it


CANCEL_SCRIPT = gui_script('''
import time
from PySide import QtCore, QtGui
Gui.activateWorkbench("MicroPatternWorkbench")
doc = FreeCAD.newDocument("TextureCancel")
doc.UndoMode = 1
cyl = doc.addObject("Part::Cylinder", "Cyl")
cyl.Radius, cyl.Height = 10, 20
doc.recompute()
from freecad_micropattern.cad import feature
from freecad_micropattern.cad.texture.spec import KINDS
from freecad_micropattern.gui.view_provider import ViewProviderMicroPattern
pat = feature.make_pattern([(cyl, ("Face1",))], pitch=0.8,
                           view_provider=ViewProviderMicroPattern)
out["points"] = pat.Count
Gui.Selection.clearSelection()
Gui.Selection.addSelection(doc.Name, pat.Name)
Gui.runCommand("MicroPattern_Texture", 0)
import gc
from freecad_micropattern.gui.texture_panel import TexturePanel
panel = [o for o in gc.get_objects() if isinstance(o, TexturePanel)][-1]
panel.kind.setCurrentIndex(list(KINDS).index("hole"))     # Booleans: tens of seconds
panel.diameter.set_value(0.3)
panel.depth.set_value(0.2)
names = [o.Name for o in doc.Objects]
watchdog = testing.ModalWatchdog()
icons = []

def answer(box):
    icons.append(box.icon() == QtGui.QMessageBox.Information)
    box.button(QtGui.QMessageBox.Ok).click()

watchdog.expect("message", answer)
clicked = []

def press():
    clicked.append(time.time() - t0)
    testing.click(panel.cancel_button)                # real mouse events, during the build

t0 = time.time()
QtCore.QTimer.singleShot(4000, press)
accepted = panel.accept()
out["cancel"] = [bool(accepted), time.time() - t0, clicked, panel.cancelled,
                 [o.Name for o in doc.Objects] == names, watchdog.seen,
                 watchdog.unexpected, icons]
watchdog.stop()
Gui.Control.closeDialog()
''')


@needs_gui
def test_cancel_texturing_is_clicked_while_the_build_runs(tmp_path):
    """Issue 15: the Cancel button, clicked with the mouse 4 s into a build that takes tens of
    seconds, stops it at once (the build runs in a child the panel polls, so the click is not
    lost to the recompute); the document is as before and the panel says why."""
    out, _ = run_gui_script(tmp_path, CANCEL_SCRIPT)
    assert out["points"] > 1000
    accepted, seconds, clicked, cancelled, unchanged, seen, unexpected, icons = out["cancel"]
    assert clicked and cancelled and not accepted and unchanged
    assert seconds < clicked[0] + 5.0
    assert unexpected == [] and seen and "cancelled" in seen[0][1]
    assert "error" not in seen[0][1].lower() and icons == [True]   # information, not a warning

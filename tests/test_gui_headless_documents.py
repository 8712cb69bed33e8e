"""A document made without the GUI (FreeCADCmd, a batch script) opened in the GUI.

(And a pattern a script adds inside the GUI without giving a view provider.)

The pattern and the texture are made and saved in this (headless) process;
FreeCAD's GUI under Xvfb then opens the file straight away, without
activating the workbench, as a designer would from the start page.  The
objects must come up with MicroPattern's own view providers: point glyphs
in the Coin scene and double-click editing, not Part's default drawing.
"""

import textwrap

from cad_support import FreeCAD  # noqa: F401  (FreeCAD importable, GuiUp False)
from gui_support import needs_gui, run_gui_script

SCRIPT = textwrap.dedent('''
    import json, os, traceback
    out = {}
    try:
        import FreeCAD, FreeCADGui as Gui
        from freecad_micropattern.gui import testing
        doc = FreeCAD.openDocument(os.environ["HEADLESS_DOC"])
        testing.process(0.3)
        pat, tex = doc.getObject("MicroPattern"), doc.getObject("Texture")
        out["types"] = [type(pat.ViewObject.Proxy).__name__, type(tex.ViewObject.Proxy).__name__]
        out["display_mode"] = pat.ViewObject.DisplayMode
        out["count"] = pat.Count
        out["coin"] = testing.coin_counts(pat)
        out["texture_icon"] = os.path.basename(tex.ViewObject.Proxy.getIcon())
        out["edit"] = bool(Gui.ActiveDocument.setEdit(pat.Name, 0))
        testing.process(0.2)
        out["dialog"] = bool(Gui.Control.activeDialog())
        Gui.ActiveDocument.resetEdit()
        testing.process(0.1)
        from freecad_micropattern.cad import feature
        top = [i + 1 for i, f in enumerate(doc.getObject("Box").Shape.Faces)
               if abs(f.CenterOfMass.z - 3) < 1e-9][0]
        scripted = feature.make_pattern([(doc.getObject("Box"), ("Face%d" % top,))], pitch=2.0,
                                        name="Scripted")         # no view provider given
        testing.process(0.2)
        out["scripted"] = [type(scripted.ViewObject.Proxy).__name__,
                           testing.coin_counts(scripted)["points"], scripted.Count]
        path = os.path.join(os.path.dirname(os.environ["HEADLESS_DOC"]), "saved_in_gui.FCStd")
        doc.saveAs(path)
        FreeCAD.closeDocument(doc.Name)
        doc = FreeCAD.openDocument(path)
        testing.process(0.3)
        out["types_after_save"] = [type(doc.getObject(n).ViewObject.Proxy).__name__
                                   for n in ("MicroPattern", "Texture")]
        out["report"] = testing.report_view_text()
    except Exception:
        out["error"] = traceback.format_exc()
    with open(os.environ["GUI_OUT"], "w") as fh:
        json.dump(out, fh)
    os._exit(0)
''')


def _make_headless_document(path):
    import freecad_micropattern
    from freecad_micropattern.cad import texture_feature

    assert not FreeCAD.GuiUp
    doc = FreeCAD.newDocument("Headless")
    try:
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = 10, 10, 3
        doc.recompute()
        top = [i + 1 for i, f in enumerate(box.Shape.Faces) if abs(f.CenterOfMass.z - 3) < 1e-9][0]
        pat = freecad_micropattern.make_pattern([(box, ("Face%d" % top,))], pitch=1.0, doc=doc)
        tex = texture_feature.make_texture(pat, feature="sphere", diameter=0.4, depth=0.04)
        assert (pat.Name, tex.Name) == ("MicroPattern", "Texture") and tex.Status == "ok"
        doc.saveAs(str(path))
        return pat.Count
    finally:
        FreeCAD.closeDocument(doc.Name)


@needs_gui
def test_headless_document_opens_with_our_view_providers(tmp_path):
    count = _make_headless_document(tmp_path / "headless.FCStd")
    out, _ = run_gui_script(tmp_path, SCRIPT, {"HEADLESS_DOC": str(tmp_path / "headless.FCStd")})
    assert "Traceback" not in out["report"], out["report"][-3000:]
    assert out["types"] == ["ViewProviderMicroPattern", "ViewProviderTexture"]
    assert out["display_mode"] == "Pattern"
    assert out["count"] == count == 100
    assert out["coin"]["points"] == count                  # the glyphs are drawn
    assert out["texture_icon"] == "MicroPattern_Texture.svg"
    assert out["edit"] and out["dialog"]                    # double-click editing works
    assert out["types_after_save"] == ["ViewProviderMicroPattern", "ViewProviderTexture"]
    kind, drawn, made = out["scripted"]               # made by a script inside the GUI
    assert kind == "ViewProviderMicroPattern" and drawn == made > 0

"""Documents saved by MicroPattern 0.1.0 (before the code was restructured) open unchanged.

``tests/data/saved/micropattern-0.1.0.FCStd`` was saved headless (a box-face
pattern, a cylinder-face pattern, a spherical-dimple texture of the first);
``micropattern-0.1.0-gui.FCStd`` is the same document saved again by the GUI,
so it also stores the view providers' module and class paths.  The stored
proxy paths (``freecad_micropattern.cad.feature.MicroPatternFeature``,
``freecad_micropattern.cad.texture_feature.MicroPatternTextureFeature``,
``freecad_micropattern.gui.view_provider.ViewProviderMicroPattern``, ...) must
keep resolving, and the objects must recompute to the figures they were
saved with.
"""

import os
import shutil
import zipfile

from cad_support import FreeCAD
from gui_support import gui_script, needs_gui, run_gui_script

HERE = os.path.dirname(os.path.abspath(__file__))
SAVED = os.path.join(HERE, "data", "saved")
HEADLESS = os.path.join(SAVED, "micropattern-0.1.0.FCStd")
GUI_SAVED = os.path.join(SAVED, "micropattern-0.1.0-gui.FCStd")


def _stored_modules(path, member):
    with zipfile.ZipFile(path) as z:
        text = z.read(member).decode()
    import re
    return set(re.findall(r'module="([^"]+)"', text))


def test_saved_files_store_the_old_class_paths():
    assert {"freecad_micropattern.cad.feature",
            "freecad_micropattern.cad.texture_feature"} <= _stored_modules(HEADLESS,
                                                                          "Document.xml")
    assert {"freecad_micropattern.gui.view_provider",
            "freecad_micropattern.gui.texture_viewprovider"} <= _stored_modules(GUI_SAVED,
                                                                               "GuiDocument.xml")


def test_headless_document_opens_and_recomputes_unchanged(tmp_path):
    path = str(tmp_path / "saved.FCStd")
    shutil.copy(HEADLESS, path)
    doc = FreeCAD.openDocument(path)
    try:
        pat, cyl, tex = (doc.getObject(n) for n in ("MicroPattern", "CylPattern", "Texture"))
        saved = {"pattern": (pat.Count, len(pat.Points)), "cyl": (cyl.Count, len(cyl.Points)),
                 "volume": tex.Shape.Volume}
        assert type(pat.Proxy).__name__ == "MicroPatternFeature"
        assert type(tex.Proxy).__name__ == "MicroPatternTextureFeature"
        assert saved["pattern"] == (60, 60) and saved["cyl"] == (100, 100)
        # 0.1.0 stored the area and the pitch used as plain floats: now quantities, same values
        assert pat.getTypeIdOfProperty("Area") == "App::PropertyArea"
        assert pat.getTypeIdOfProperty("PitchUsed") == "App::PropertyLength"
        assert pat.Area.Value > 0 and str(pat.Area.Unit) == str(FreeCAD.Units.Area)
        assert "CoveragePercent" in pat.PropertiesList and "GcodeCycle" in pat.PropertiesList
        # 0.1.0 saved plain links, which FreeCAD finds out of scope when they reach into a
        # PartDesign Body: now Global ones, the same links, nothing marked for a recompute
        assert [(o.Name, subs) for o, subs in pat.Faces] == [("Box", ("Face6",))]
        assert [(o.Name, subs) for o, subs in cyl.Faces] == [("Cylinder", ("Face1",))]
        assert {pat.getTypeIdOfProperty("Faces"), cyl.getTypeIdOfProperty("Faces")} == {
            "App::PropertyLinkSubListGlobal"}
        assert pat.getGroupOfProperty("Faces") == "Pattern"
        assert (tex.Pattern, tex.Base, tex.Tool) == (pat, None, None)
        assert {tex.getTypeIdOfProperty(n) for n in ("Pattern", "Base", "Tool")} == {
            "App::PropertyLinkGlobal"}
        # (FreeCAD 1.0 marks every object of a 0.20 file, the box too; 0.20.2 none)
        touched = {o.Name for o in doc.Objects if "Touched" in o.State}
        assert touched in (set(), {o.Name for o in doc.Objects}), touched
        area = pat.Area.Value
        for obj in (pat, cyl, tex):
            obj.touch()
        doc.recompute()
        assert (pat.Count, cyl.Count) == (60, 100)
        assert abs(pat.Coverage - 1.0) < 1e-12
        assert abs(pat.CoveragePercent - 100.0) < 1e-9
        assert abs(pat.Area.Value - area) < 1e-9 * area
        assert tex.Status == "ok" and tex.Shape.isValid()
        assert abs(tex.Shape.Volume - saved["volume"]) < 1e-9 * saved["volume"]
        assert [o for o in doc.Objects if "Invalid" in o.State] == []
    finally:
        FreeCAD.closeDocument(doc.Name)


GUI_SCRIPT = gui_script('''
    doc = FreeCAD.openDocument(os.environ["SAVED_DOC"])
    testing.process(0.3)
    out["types"] = {o.Name: type(o.ViewObject.Proxy).__name__ for o in doc.Objects
                    if getattr(o.ViewObject, "Proxy", None) is not None}
    out["coin"] = testing.coin_counts(doc.getObject("MicroPattern"))
    doc.recompute()
    testing.process(0.2)
    out["count"] = doc.getObject("MicroPattern").Count
    out["report"] = testing.report_view_text()
    FreeCAD.closeDocument(doc.Name)
''')


@needs_gui
def test_gui_saved_document_gets_its_view_providers(tmp_path):
    path = str(tmp_path / "saved_gui.FCStd")
    shutil.copy(GUI_SAVED, path)
    out, said = run_gui_script(tmp_path, GUI_SCRIPT, env={"SAVED_DOC": path})
    assert out["types"] == {"MicroPattern": "ViewProviderMicroPattern",
                            "CylPattern": "ViewProviderMicroPattern",
                            "Texture": "ViewProviderTexture"}, out["types"]
    assert out["coin"]["points"] == 60 and out["count"] == 60
    assert "Traceback" not in out["report"] and "Traceback" not in said

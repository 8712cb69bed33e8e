"""``MicroPattern_Texture``: texture the solid under the selected pattern.

Select a MicroPattern feature (and, for a user tool, one more solid), run
the command, set the feature in the task panel, OK.  Registered from
``commands.register()``; its place on the toolbar and in the menu is in ``toolbar``.
"""

import FreeCAD
import FreeCADGui as Gui

from ..cad import feature
from .icons import icon_path

COMMAND = "MicroPattern_Texture"
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP


def selection():
    """``(pattern, tool)`` from the selection: the first MicroPattern feature and another solid."""
    pattern, tool = None, None
    for obj in Gui.Selection.getSelection():
        if feature.is_pattern(obj):
            pattern = pattern or obj
        elif tool is None and getattr(obj, "Shape", None) is not None and obj.Shape.Solids:
            tool = obj
    return pattern, tool


class CommandTexture:
    def GetResources(self):
        return {"Pixmap": icon_path("MicroPattern_Texture.svg"),
                "MenuText": QT_TRANSLATE_NOOP("MicroPattern", "Texture"),
                "ToolTip": QT_TRANSLATE_NOOP("MicroPattern", "Cut a dimple, hole or cone (or add a "
                                             "bump) at every point of the selected pattern, as a "
                                             "parametric textured solid")}

    def IsActive(self):
        return FreeCAD.ActiveDocument is not None and selection()[0] is not None

    def Activated(self):
        from .texture_panel import TexturePanel

        pattern, tool = selection()
        if pattern is None:
            return
        if Gui.Control.activeDialog():
            FreeCAD.Console.PrintWarning("MicroPattern: close the open task panel first\n")
            return
        Gui.Control.showDialog(TexturePanel(pattern=pattern, tool=tool))


def register():
    """Add the command to FreeCAD (GUI only, once)."""
    if getattr(register, "done", False):
        return
    Gui.addCommand(COMMAND, CommandTexture())
    register.done = True

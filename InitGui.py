# MicroPattern — GUI start-up file, exec'd by FreeCAD after Init.py when the
# GUI is up.
#
# Like Init.py it is exec()'d inside a function (no __file__, top-level names
# invisible in class bodies and methods), so everything the class needs is
# imported inside its methods.  Commands are registered in Initialize(), which
# FreeCAD calls the first time the workbench is activated; the view provider
# and the task panel load on their own when a document with a pattern opens.

import FreeCAD
import FreeCADGui as Gui

FreeCAD.__unit_test__ += ["TestMicroPatternGui"]


class MicroPatternWorkbench(Gui.Workbench):
    """Uniform micro-patterns of points and normals on CAD faces."""

    MenuText = "MicroPattern"
    ToolTip = "Uniform micro-patterning of arbitrary surfaces"

    def __init__(self):
        from freecad_micropattern.gui.icons import icon_path

        self.__class__.Icon = icon_path("MicroPattern.svg")

    def Initialize(self):
        """Called once, when the workbench is first activated."""
        from freecad_micropattern.gui import commands, preferences, toolbar
        from freecad_micropattern.gui.icons import ICON_DIR

        commands.register()
        self.appendToolbar("MicroPattern", toolbar.TOOLBAR)
        self.appendMenu("&MicroPattern", toolbar.MENU)
        Gui.addIconPath(ICON_DIR)
        preferences.register_page()

    def ContextMenu(self, recipient):
        from freecad_micropattern.gui import toolbar

        self.appendContextMenu("MicroPattern", toolbar.TOOLBAR)

    def Activated(self):
        pass

    def Deactivated(self):
        pass

    def GetClassName(self):
        return "Gui::PythonWorkbench"


Gui.addWorkbench(MicroPatternWorkbench())


def _install_restore_observer():
    """Patterns and textures made without the GUI get our view providers when opened."""
    import FreeCAD

    try:
        from freecad_micropattern.gui import restore

        restore.install()
    except Exception as exc:            # never stop FreeCAD from starting
        FreeCAD.Console.PrintWarning("MicroPattern: %s\n" % exc)


_install_restore_observer()

"""The workbench's commands (names are stable: macros and toolbars use them).

=========================  ===============================================
MicroPattern_Create        open the task panel on the selected faces
MicroPattern_ExportCSV     machine CSV of the selected pattern (file dialog)
MicroPattern_ExportGCode   G-code of the selected pattern (file dialog)
MicroPattern_CreateDatums  datum points and lines of the selected pattern
MicroPattern_Texture       (``texture_command``) texture the solid under a pattern
=========================  ===============================================

Their order on the toolbar and in the menu is in ``toolbar``.
"""

import FreeCAD
import FreeCADGui as Gui
from PySide import QtGui

from ..cad import feature
from ..engine.errors import MicroPatternError
from ..cad.mesh_input import MESH_SUB, is_mesh_object
from . import datums, exporting, preferences, texture_command
from .icons import icon_path
from .toolbar import MENU, TOOLBAR  # noqa: F401  (scripts and tests read commands.TOOLBAR)

QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP


def selected_faces():
    """Faces picked in the 3D view or the tree, as ``[(obj, ("Face1", ...))]``.

    A whole shape object (tree selection) stands for all its faces, a Mesh feature
    (picked anywhere) for its whole mesh (``(obj, ("Mesh",))``); edges, vertices and
    MicroPattern features are left out.
    """
    out = []
    for sel in Gui.Selection.getSelectionEx():
        obj = sel.Object
        if is_mesh_object(obj):
            out.append((obj, (MESH_SUB,)))
            continue
        if feature.is_pattern(obj) or not hasattr(obj, "Shape"):
            continue
        subs = [s for s in sel.SubElementNames if s.startswith("Face")]
        if subs:
            out.append((obj, tuple(subs)))
        elif not sel.SubElementNames and obj.Shape.Faces:
            out.append((obj, tuple("Face%d" % (k + 1) for k in range(len(obj.Shape.Faces)))))
    return out


def selected_patterns():
    return [o for o in Gui.Selection.getSelection() if feature.is_pattern(o)]


class CommandCreate:
    def GetResources(self):
        return {"Pixmap": icon_path("MicroPattern_Create.svg"),
                "MenuText": QT_TRANSLATE_NOOP("MicroPattern", "Create pattern"),
                "ToolTip": QT_TRANSLATE_NOOP("MicroPattern", "Place a uniform pattern of points "
                                             "with their normals on the selected faces (or pick "
                                             "them in the task panel)"),
                "Accel": "M, P"}

    def IsActive(self):
        return FreeCAD.ActiveDocument is not None and not Gui.Control.activeDialog()

    def Activated(self):
        from .task_panel import MicroPatternTaskPanel

        doc = FreeCAD.ActiveDocument
        if Gui.Control.activeDialog():
            exporting.show_error("Create pattern", "close the open task panel first")
            return
        try:
            faces = selected_faces()
        except MicroPatternError as exc:
            exporting.show_error("Create pattern", str(exc))
            return
        Gui.Control.showDialog(MicroPatternTaskPanel(doc, faces=faces))


class _PatternCommand:
    def IsActive(self):
        return bool(FreeCAD.ActiveDocument is not None and selected_patterns())


class CommandExport(_PatternCommand):
    """Write the first selected pattern with ``export(obj)`` (which asks for the file)."""

    def __init__(self, icon, menu_text, tool_tip, export):
        self.resources = {"Pixmap": icon_path(icon), "MenuText": menu_text, "ToolTip": tool_tip}
        self.export = export

    def GetResources(self):
        return dict(self.resources)

    def Activated(self):
        for obj in selected_patterns()[:1]:
            self.export(obj)


def export_commands():
    """``{name: command}`` of the two export commands."""
    return {
        "MicroPattern_ExportCSV": CommandExport(
            "MicroPattern_ExportCSV.svg",
            QT_TRANSLATE_NOOP("MicroPattern", "Export machine CSV"),
            QT_TRANSLATE_NOOP("MicroPattern", "Write the selected pattern as the 11-column "
                              "machine CSV (machine X/Y/Z, B, A, point, normal) — the command "
                              "line's file"),
            exporting.export_csv),
        "MicroPattern_ExportGCode": CommandExport(
            "MicroPattern_ExportGCode.svg",
            QT_TRANSLATE_NOOP("MicroPattern", "Export G-code"),
            QT_TRANSLATE_NOOP("MicroPattern", "Write a machining program for the selected "
                              "pattern"),
            exporting.export_gcode),
    }


class CommandCreateDatums(_PatternCommand):
    def GetResources(self):
        return {"Pixmap": icon_path("MicroPattern_CreateDatums.svg"),
                "MenuText": QT_TRANSLATE_NOOP("MicroPattern", "Create datums"),
                "ToolTip": QT_TRANSLATE_NOOP("MicroPattern", "Datum points and datum lines along "
                                             "the normals of the selected pattern (in the active "
                                             "Body, else Part objects in a group)")}

    def Activated(self):
        obj = selected_patterns()[0]
        count = int(obj.Count)
        if count == 0:
            exporting.show_error("Create datums", "%s has no points (%s)" % (obj.Label, obj.Status))
            return
        limit = int(preferences.get("DatumLimit"))
        if count > limit:
            answer = QtGui.QMessageBox.question(
                Gui.getMainWindow(), "Create datums",
                "%s has %d points: create %d datum points and %d datum lines?\n\nThousands of "
                "datums make the document slow (the limit of %d is set in Edit > Preferences > "
                "MicroPattern)." % (obj.Label, count, count, count, limit),
                QtGui.QMessageBox.Yes | QtGui.QMessageBox.No, QtGui.QMessageBox.No)
            if answer != QtGui.QMessageBox.Yes:
                return
        view = Gui.ActiveDocument.ActiveView if Gui.ActiveDocument else None
        body = view.getActiveObject("pdbody") if view is not None and hasattr(
            view, "getActiveObject") else None
        doc = obj.Document
        doc.openTransaction("Create datums")
        try:
            made = datums.create_datums(obj, body)
        except MicroPatternError as exc:
            doc.abortTransaction()
            exporting.show_error("Create datums", str(exc))
            return
        doc.commitTransaction()
        FreeCAD.Console.PrintMessage("MicroPattern: %d datum objects created%s\n"
                                     % (len(made), " in %s" % body.Label if body else ""))


def register():
    """Add the commands to FreeCAD (once; GUI only)."""
    if getattr(register, "done", False):
        return
    Gui.addCommand("MicroPattern_Create", CommandCreate())
    for name, command in export_commands().items():
        Gui.addCommand(name, command)
    Gui.addCommand("MicroPattern_CreateDatums", CommandCreateDatums())
    texture_command.register()
    register.done = True

"""File dialogs and messages of the export commands (CSV, G-code).

The files themselves are written by the shared writers (``engine.machine_export``,
``cad.feature.write_csv``), so they are identical to the command line's.
Dialogs are Qt's own (not the desktop's native one) unless the user turned
FreeCAD's "use native file dialog" preference on: Qt's dialog behaves the
same everywhere, including under Xvfb in the tests.
"""

import os

import FreeCAD
import FreeCADGui as Gui
from PySide import QtGui

from ..cad import feature
from ..engine import machine_export
from ..engine.errors import MicroPatternError

def _native_dialogs():
    group = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Dialog")
    return not group.GetBool("DontUseNativeDialog", True)


def _last_folder():
    group = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/MicroPattern")
    folder = group.GetString("LastExportFolder", "")
    if folder and os.path.isdir(folder):
        return folder
    doc = FreeCAD.ActiveDocument
    if doc is not None and doc.FileName:
        return os.path.dirname(doc.FileName)
    return os.path.expanduser("~")


def ask_save_path(title, default_name, file_filter, suffix, accepted=()):
    """A file name from a save dialog (``suffix`` added unless it ends in it or in one of
    ``accepted``), or None."""
    dialog = QtGui.QFileDialog(Gui.getMainWindow(), title, _last_folder(), file_filter)
    dialog.setAcceptMode(QtGui.QFileDialog.AcceptSave)
    dialog.setOption(QtGui.QFileDialog.DontUseNativeDialog, not _native_dialogs())
    dialog.setDefaultSuffix(suffix.lstrip("."))
    dialog.selectFile(default_name)
    if not dialog.exec_():
        return None
    files = dialog.selectedFiles()
    if not files or not files[0]:
        return None
    path = files[0]
    if not path.lower().endswith(tuple(x.lower() for x in (suffix,) + tuple(accepted))):
        path += suffix
    FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/MicroPattern").SetString(
        "LastExportFolder", os.path.dirname(os.path.abspath(path)))
    return path


def show_error(title, message):
    FreeCAD.Console.PrintError("MicroPattern: %s\n" % message)
    QtGui.QMessageBox.warning(Gui.getMainWindow(), title, message)


def safe_name(label):
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label) or "pattern"


def _csv_path(path, label):
    """``path``, or one asked for in a save dialog (None: cancelled)."""
    if path is not None:
        return path
    return ask_save_path("Export machine CSV", safe_name(label) + "_Results.csv",
                         "Machine CSV (*.csv)", ".csv")


def _write(title, write):
    """The path ``write()`` returns, or None once its MicroPatternError is shown."""
    try:
        return write()
    except MicroPatternError as exc:
        show_error(title, str(exc))
        return None


def export_csv(obj, path=None):
    """Ask for a file (unless ``path``), write the feature's machine CSV; the path or None."""
    path = _csv_path(path, obj.Label)
    if path is None:
        return None
    report = os.path.splitext(path)[0] + ".json"      # beside it, as the command line does
    written = _write("Export machine CSV", lambda: feature.write_csv(obj, path, report=report))
    if written is None:
        return None
    FreeCAD.Console.PrintMessage("MicroPattern: %d rows written to %s (report %s)\n"
                                 % (obj.Count - obj.Unreachable, written,
                                    os.path.basename(report)))
    return written


def export_output_csv(output, header, path=None, label="pattern"):
    """The task panel's export: a preview's :class:`engine.machine_export.MachineOutput`."""
    path = _csv_path(path, label)
    if path is None:
        return None
    written = _write("Export machine CSV", lambda: output.write_csv(path, header=header))
    if written is None:
        return None
    FreeCAD.Console.PrintMessage("MicroPattern: %d rows written to %s\n"
                                 % (int(output.reachable.sum()), written))
    return written


def export_gcode(obj=None, path=None, job=None, label="pattern", program=None):
    """Ask for a file (unless ``path``) and write G-code for a feature or a preview job.

    program: the G-code options (``cad.gcode_properties``); None: the feature's own, or the
    command line's defaults for a job."""
    if obj is not None:
        label = obj.Label
    if path is None:
        path = ask_save_path("Export G-code", safe_name(label) + ".ngc",
                             "G-code (*.ngc *.nc *.gcode)", ".ngc")
        if path is None:
            return None

    def write():
        if obj is not None:
            return feature.write_gcode(obj, path, program=program)
        m = job.machine
        result = job.result
        return machine_export.write_gcode(path, result.points, result.normals, m["max_a"],
                                          m["signs"], m["offset"], m["profile"], result.row,
                                          title=label, **(program or {}))

    written = _write("Export G-code", write)
    if written is None:
        return None
    FreeCAD.Console.PrintMessage("MicroPattern: G-code written to %s\n" % written)
    return written


def export_map(result, path=None, label="pattern"):
    """Ask for a file (unless ``path``) and write the uniformity map of a pattern result
    (PNG, SVG or PDF by the extension); the path or None."""
    from ..engine import plot

    if path is None:
        path = ask_save_path("Save uniformity map", safe_name(label) + "_map.png",
                             "Uniformity map (*.png *.svg *.pdf)", ".png", (".svg", ".pdf"))
        if path is None:
            return None

    def write():
        plot.plot_format(path)
        return plot.write_figure(path, plot.result_map(result, title=label))

    written = _write("Save uniformity map", write)
    if written is not None:
        FreeCAD.Console.PrintMessage("MicroPattern: uniformity map written to %s\n" % written)
    return written

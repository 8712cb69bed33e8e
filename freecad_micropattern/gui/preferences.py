"""MicroPattern preferences: Edit > Preferences > MicroPattern.

Stored in FreeCAD's parameter tree under ``BaseApp/Preferences/Mod/MicroPattern``:

=================  ========  =========================================================
key                type      meaning
=================  ========  =========================================================
DefaultPitch       float mm  pitch a new pattern starts with
GlyphLength        float mm  length of the normal glyphs; 0 = automatic (1.5 × pitch)
PointSize          int px    size of the drawn points
PointColor         colour    reachable points
NormalColor        colour    normal glyphs
UnreachableColor   colour    points beyond the maximum A
ShowNormals        bool      draw the normal glyphs
DatumLimit         int       Create datums asks before making more datum points than this
MachineProfile     text      machine profile a new pattern starts with
PreviewDelay       int ms    quiet time after an edit before the preview recomputes
=================  ========  =========================================================

Colours are packed FreeCAD-style as unsigned 0xRRGGBBAA.
"""

import FreeCAD
import FreeCADGui as Gui
from PySide import QtGui

from ..engine import machine_export
from .panel_base import freecad_widget

PARAM_PATH = "User parameter:BaseApp/Preferences/Mod/MicroPattern"

#: key -> (type, default).  Colours are (r, g, b) in 0-1.
DEFAULTS = {
    "DefaultPitch": (float, 0.35),
    "GlyphLength": (float, 0.0),
    "PointSize": (int, 4),
    "PointColor": ("color", (0.0, 0.33, 0.86)),
    "NormalColor": ("color", (0.86, 0.16, 0.10)),
    "UnreachableColor": ("color", (1.0, 0.55, 0.0)),
    "ShowNormals": (bool, True),
    "DatumLimit": (int, 500),
    "MachineProfile": (str, machine_export.DEFAULT_PROFILE),
    "PreviewDelay": (int, 400),
}


def params():
    return FreeCAD.ParamGet(PARAM_PATH)


def pack_color(rgb):
    """(r, g, b) 0-1 -> unsigned 0xRRGGBBAA (alpha 255)."""
    r, g, b = (max(0, min(255, int(round(c * 255)))) for c in rgb[:3])
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def unpack_color(value):
    """unsigned 0xRRGGBBAA -> (r, g, b) 0-1."""
    value = int(value) & 0xFFFFFFFF
    return tuple(((value >> shift) & 0xFF) / 255.0 for shift in (24, 16, 8))


def get(key):
    """The preference ``key`` (its default when never set)."""
    kind, default = DEFAULTS[key]
    p = params()
    if kind is float:
        return p.GetFloat(key, default)
    if kind is int:
        return p.GetInt(key, default)
    if kind is bool:
        return p.GetBool(key, default)
    if kind is str:
        return p.GetString(key, default)
    return unpack_color(p.GetUnsigned(key, pack_color(default)))


def set(key, value):  # noqa: A001 - the natural name beside get()
    kind, _ = DEFAULTS[key]
    p = params()
    if kind is float:
        p.SetFloat(key, float(value))
    elif kind is int:
        p.SetInt(key, int(value))
    elif kind is bool:
        p.SetBool(key, bool(value))
    elif kind is str:
        p.SetString(key, str(value))
    else:
        p.SetUnsigned(key, pack_color(value))


def reset(key):
    """Forget a stored preference (its default applies again)."""
    kind, _ = DEFAULTS[key]
    p = params()
    remove = {float: p.RemFloat, int: p.RemInt, bool: p.RemBool, str: p.RemString}.get(
        kind, p.RemUnsigned)
    remove(key)


# ---------------------------------------------------------------- the page

_LABELS = {
    "DefaultPitch": "Default pitch",
    "GlyphLength": "Normal glyph length (0: 1.5 × pitch)",
    "PointSize": "Point size (px)",
    "PointColor": "Point colour",
    "NormalColor": "Normal glyph colour",
    "UnreachableColor": "Unreachable point colour",
    "ShowNormals": "Show normal glyphs",
    "DatumLimit": "Ask before creating more datums than",
    "MachineProfile": "Default machine profile",
    "PreviewDelay": "Preview delay after an edit (ms)",
}


def _quantity_box(unit, parent):
    box = freecad_widget("Gui::QuantitySpinBox", parent)
    box.setProperty("unit", unit)
    box.setProperty("minimum", 0.0)
    box.setProperty("decimals", 4)
    return box


class PreferencesPage:
    """The preference page (FreeCAD calls ``loadSettings`` / ``saveSettings``)."""

    def __init__(self, parent=None):
        self.form = QtGui.QWidget(parent)
        self.form.setWindowTitle("MicroPattern")
        layout = QtGui.QFormLayout(self.form)
        self.widgets = {}
        for key, (kind, _) in DEFAULTS.items():
            if kind is float:
                widget = _quantity_box("mm", self.form)
            elif kind is int:
                widget = QtGui.QSpinBox()
                widget.setRange(1 if key == "PointSize" else 0, 10_000_000)
            elif kind is bool:
                widget = QtGui.QCheckBox()
            elif key == "MachineProfile":
                widget = QtGui.QComboBox()
                widget.addItems(machine_export.profile_names())
            elif kind is str:
                widget = QtGui.QLineEdit()
            else:
                widget = freecad_widget("Gui::ColorButton", self.form)
            widget.setObjectName(key)
            layout.addRow(_LABELS.get(key, key), widget)
            self.widgets[key] = widget

    def loadSettings(self):
        for key, widget in self.widgets.items():
            kind, _ = DEFAULTS[key]
            value = get(key)
            if kind is float:
                widget.setProperty("rawValue", value)
            elif kind is int:
                widget.setValue(value)
            elif kind is bool:
                widget.setChecked(value)
            elif isinstance(widget, QtGui.QComboBox):
                index = widget.findText(value)
                widget.setCurrentIndex(max(0, index))
            elif kind is str:
                widget.setText(value)
            else:
                widget.setProperty("color", QtGui.QColor.fromRgbF(*value))

    def saveSettings(self):
        for key, widget in self.widgets.items():
            kind, _ = DEFAULTS[key]
            if kind is float:
                set(key, widget.property("rawValue"))
            elif kind is int:
                set(key, widget.value())
            elif kind is bool:
                set(key, widget.isChecked())
            elif isinstance(widget, QtGui.QComboBox):
                set(key, widget.currentText())
            elif kind is str:
                set(key, widget.text())
            else:
                color = widget.property("color")
                set(key, (color.redF(), color.greenF(), color.blueF()))


def register_page():
    """Add the page to Edit > Preferences (once per session)."""
    if getattr(register_page, "done", False):
        return
    Gui.addPreferencePage(PreferencesPage, FreeCAD.Qt.QT_TRANSLATE_NOOP("QObject", "MicroPattern"))
    register_page.done = True

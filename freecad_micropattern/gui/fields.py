"""The task panel's settings fields: one widget (row) per setting of the Settings schema.

:func:`make_field` picks the widget from the setting's
:class:`cad.feature.SETTING_PROPERTIES` entry (which come from
:data:`engine.settings.FIELDS`): lengths (mm) and angles (deg) are
``Gui::QuantitySpinBox`` fields (``50 µm`` and ``0.05 mm`` both work),
choices are combo boxes, optional settings have a check box that switches
between their value and the default.  ``value()`` reads a field (None: the
default), ``set_value()`` shows one without signalling a change.
"""

import re

import FreeCAD
from PySide import QtGui

from ..cad.feature_properties import DEFAULT_TEXT as _DEFAULT_TEXT
from ..cad.gcode_properties import DEFAULT_TEXT as _GCODE_DEFAULT_TEXT
from ..engine.errors import SettingsError
from ..engine.settings import DIRECTIONS
from .panel_base import freecad_widget, narrow_combo

LABELS = {
    "pitch": "Pitch", "method": "Method", "direction": "Slicing direction", "layout": "Layout",
    "seed": "Rows start from", "dimple_diameter": "Dimple diameter", "density": "Dimple density",
    "margin": "Margin", "placement": "Placement", "normals": "Normals",
    "invert_normals": "Invert normals", "cut_direction": "Cut direction",
    "deflection": "Tessellation deflection", "angular_deflection": "Angular deflection",
    "max_a": "Maximum A", "max_points": "Maximum points",
    # the G-code box (cad.gcode_properties)
    "gcode_order": "Order", "gcode_tolerance": "Share a setting within",
    "gcode_dialect": "Dialect", "gcode_cycle": "Cycle", "gcode_depth": "Drill depth",
    "gcode_clearance": "Clearance", "gcode_feed": "Feed", "gcode_dwell": "Dwell",
    "gcode_peck": "Peck", "gcode_tool": "Tool", "gcode_spindle": "Spindle",
    "gcode_laser_output": "Laser output", "gcode_laser_mode": "Laser mode",
}
#: Fields shown in the "Advanced" box.
ADVANCED = ("seed", "dimple_diameter", "density", "placement", "cut_direction",
            "angular_deflection", "max_points")
#: What an unchecked optional field means (the feature's tooltips say the same).
DEFAULT_TEXT = dict(_DEFAULT_TEXT, **_GCODE_DEFAULT_TEXT)


def field_label(name):
    """The row label of setting ``name`` (``"max_a"`` -> ``"Maximum A"``)."""
    return LABELS.get(name, name.replace("_", " ").capitalize())


_SNAKE = re.compile(r"\b(%s)\b" % "|".join(sorted((n for n in LABELS if "_" in n), key=len,
                                                    reverse=True)))


def humane(text):
    """``text`` with the settings' code names as the panel's labels (a tooltip or message
    said ``dimple_diameter`` where the field reads "Dimple diameter")."""
    return _SNAKE.sub(lambda m: field_label(m.group(1)).lower(), text)


class Field:
    """One settings field's widget(s); ``value()`` raises SettingsError for unreadable text."""

    #: The editor's widget class and the name of its signal that reports an edit.
    EDITOR, SIGNAL = None, None

    def __init__(self, prop, on_change):
        self.prop = prop
        self.name = prop.field
        self.on_change = on_change
        self.use = None
        self.widget = QtGui.QWidget()
        layout = QtGui.QHBoxLayout(self.widget)
        layout.setContentsMargins(0, 0, 0, 0)
        if prop.use_name:
            self.use = QtGui.QCheckBox()
            self.use.setToolTip("Checked: use the value. Unchecked: %s"
                                % DEFAULT_TEXT.get(self.name, "the default"))
            self.use.toggled.connect(self._use_toggled)
            layout.addWidget(self.use)
        self.editor = self.make_editor()
        self.editor.setToolTip(humane(prop.help))
        self.widget.setToolTip(humane(prop.help))
        layout.addWidget(self.editor, 1)
        self.extra(layout)

    def make_editor(self):
        """A new ``EDITOR`` set up by :meth:`setup`, its ``SIGNAL`` connected to :meth:`changed`."""
        box = self.EDITOR()
        self.setup(box)
        getattr(box, self.SIGNAL).connect(self.changed)
        return box

    def setup(self, box):
        """Configure a new editor (items, ranges) before its signal is connected."""

    def extra(self, layout):
        pass

    def changed(self, *args):
        """Slot of the editor's change signal (whatever it passes)."""
        self.on_change()

    def write(self, value):
        """Show ``value`` in the editor without signalling a change."""
        self.editor.blockSignals(True)
        self.show(value)
        self.editor.blockSignals(False)

    def show(self, value):
        raise NotImplementedError

    def release(self):
        """See :meth:`QuantityField.release` (Qt's own widgets need nothing)."""

    def _use_toggled(self, checked):
        self.editor.setEnabled(checked)
        self.on_change()

    def used(self):
        return self.use is None or self.use.isChecked()

    def value(self):
        if not self.used():
            return None
        return self.read()

    def set_value(self, value):
        if self.use is not None:
            self.use.blockSignals(True)
            self.use.setChecked(value is not None)
            self.use.blockSignals(False)
            self.editor.setEnabled(value is not None)
        if value is not None:
            self.write(value)


class QuantityField(Field):
    """A length (mm) or an angle (deg) in a ``Gui::QuantitySpinBox``."""

    UNIT_TYPES = {"mm": ("Length",), "deg": ("Angle",)}

    def make_editor(self):
        box = freecad_widget("Gui::QuantitySpinBox", self.widget)
        box.setProperty("unit", self.prop.unit)
        box.setProperty("minimum", 0.0)
        box.setProperty("maximum", 180.0 if self.prop.unit == "deg" else 1.0e9)
        try:
            box.setProperty("decimals", 6)
        except Exception:  # noqa: BLE001 - older QuantitySpinBox without the property
            pass
        self.line = box.findChild(QtGui.QLineEdit)
        self._value = 0.0
        self._typed = False
        self._setting = False
        if self.line is not None:
            self.line.textEdited.connect(self._edited)
            self.line.textChanged.connect(self._changed)
        return box

    def _edited(self, text):
        self._typed = True

    def _changed(self, text):
        if not self._setting:
            self._typed = True
            self.on_change()

    def text(self):
        return self.line.text() if self.line is not None else ""

    def read(self):
        if not self._typed:
            return self._value
        parsed = self._parse(self.text().strip())
        # The widget's own value has full precision even after it reformats the text
        # with the user's display decimals; it refuses values out of its range, which
        # then go on to the settings' own checks with the typed value.
        raw = self.editor.property("rawValue")
        low = self.editor.property("minimum")
        high = self.editor.property("maximum")
        if raw is None or (low is not None and parsed < low) or \
                (high is not None and parsed > high):
            return parsed
        return float(raw)

    def _parse(self, text):
        unit = self.prop.unit
        example = "0.35 mm or 350 µm" if unit == "mm" else "55°"
        if not text:
            raise SettingsError("%s: enter a value (e.g. %s)"
                                % (field_label(self.name).lower(), example))
        try:
            q = FreeCAD.Units.Quantity(text.replace(",", "."))
        except Exception:  # noqa: BLE001 - FreeCAD's parser raises ValueError or its own
            raise SettingsError("%s: cannot read %r as a %s (write e.g. %s)"
                                % (field_label(self.name).lower(), text,
                                   "length" if unit == "mm" else "angle", example)) from None
        kind = q.Unit.Type
        if kind in ("", "Unit", None) or q.Unit == FreeCAD.Units.Unit():
            return float(q.Value)
        if kind not in self.UNIT_TYPES.get(unit, ()):
            raise SettingsError("%s must be a %s, got %s (%r)"
                                % (field_label(self.name).lower(),
                                   "length" if unit == "mm" else "angle", kind, text))
        return float(q.getValueAs(unit))

    def release(self):
        """Let go of the Python handles of FreeCAD's widget once its panel is closed.

        FreeCAD deletes the spin box with the dialog without PySide's wrapper knowing it
        was made by FreeCAD; a handle kept alive stays in PySide's map of addresses, and a
        new spin box made at the same address was handed that dead handle ("Internal C++
        object (QAbstractSpinBox) already deleted" when the next panel opened)."""
        self.editor = self.line = None

    def write(self, value):
        self._setting = True
        try:
            self.editor.setProperty("rawValue", float(value))
        finally:
            self._setting = False
        self._value = float(value)
        self._typed = False


class NumberField(Field):
    """A plain number: an int setting in a QSpinBox (1 and up), a float one in a QDoubleSpinBox;
    a G-code option's field has its own range, decimals and unit suffix (mm/min, s, rpm)."""

    def make_editor(self):
        low = getattr(self.prop, "minimum", None)
        high = getattr(self.prop, "maximum", None)
        if self.prop.kind is int:
            box = QtGui.QSpinBox()
            box.setRange(1 if low is None else int(low), 2 ** 31 - 1 if high is None
                         else int(high))
        else:
            box = QtGui.QDoubleSpinBox()
            box.setDecimals(getattr(self.prop, "decimals", 6))
            box.setRange(-1.0e12 if low is None else low, 1.0e12 if high is None else high)
            box.setSingleStep(0.01 if low is None else 10.0 ** -min(box.decimals(), 2))
        if self.prop.unit:
            box.setSuffix(" " + self.prop.unit)
        box.valueChanged.connect(self.changed)
        return box

    def read(self):
        return self.prop.kind(self.editor.value())

    def show(self, value):
        self.editor.setValue(self.prop.kind(value))


class BoolField(Field):
    EDITOR, SIGNAL = QtGui.QCheckBox, "toggled"

    def read(self):
        return bool(self.editor.isChecked())

    def show(self, value):
        self.editor.setChecked(bool(value))


class ChoiceField(Field):
    EDITOR, SIGNAL = QtGui.QComboBox, "currentIndexChanged"

    def setup(self, box):
        box.addItems(list(self.prop.choices))
        narrow_combo(box, 8)

    def read(self):
        return str(self.editor.currentText())

    def show(self, value):
        index = self.editor.findText(str(value))
        if index >= 0:
            self.editor.setCurrentIndex(index)


class TextField(Field):
    EDITOR, SIGNAL = QtGui.QLineEdit, "textChanged"

    def read(self):
        return str(self.editor.text()).strip()

    def show(self, value):
        self.editor.setText(str(value))


class DirectionField(Field):
    """x / y / z / auto, ux,uy,uz, or picked from an edge or a planar face."""

    EDITOR, SIGNAL = QtGui.QComboBox, "editTextChanged"

    def setup(self, box):
        box.setEditable(True)
        box.addItems(list(DIRECTIONS))
        box.setInsertPolicy(QtGui.QComboBox.NoInsert)
        narrow_combo(box, 5)

    def extra(self, layout):
        self.pick = QtGui.QToolButton()
        self.pick.setText("From selection")
        self.pick.setCheckable(True)
        self.pick.setToolTip("Then click a straight edge (planes across it) or a planar face "
                             "(planes parallel to it) in the 3D view")
        layout.addWidget(self.pick)

    def read(self):
        return str(self.editor.currentText()).strip()

    def show(self, value):
        if isinstance(value, (list, tuple)):
            value = ",".join("%.12g" % float(c) for c in value)
        self.editor.setEditText(str(value))


def make_field(prop, on_change):
    """The field of one ``SETTING_PROPERTIES`` entry; ``on_change()`` is called on every edit."""
    if prop.choices:
        return ChoiceField(prop, on_change)
    if prop.kind is bool:
        return BoolField(prop, on_change)
    if prop.kind is float and prop.unit in ("mm", "deg"):
        return QuantityField(prop, on_change)
    if prop.kind in (int, float):
        return NumberField(prop, on_change)
    if prop.kind is str and "direction" in prop.field:
        return DirectionField(prop, on_change)
    return TextField(prop, on_change)

"""The Create / Edit pattern task panel, with a live preview.

The settings fields are made from :data:`cad.feature.SETTING_PROPERTIES`
(which come from :data:`engine.settings.FIELDS`): lengths and angles are
``Gui::QuantitySpinBox`` fields (``50 µm`` and ``0.05 mm`` both work),
choices are combo boxes, optional settings have a check box that switches
between their value and the default.

Live preview without freezing FreeCAD: every edit restarts a single-shot
timer (``PreviewDelay`` ms, 400 by default); when it fires, the settings
and faces are read in the main thread (milliseconds) and the pattern is
computed in a worker thread on copies of the faces.  A timer polls the
worker every 40 ms; the result is drawn in the 3D view and the figures are
updated.  An edit made while the worker runs is computed after it, and the
stale result is dropped.  OK creates (or updates) the feature in one
undoable transaction, reusing the preview's result when nothing changed;
Cancel leaves the document as it was.
"""

import dataclasses
import threading
import time
import traceback
import warnings

import numpy as np

import FreeCAD
import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..cad import export, feature
from ..engine.errors import MicroPatternError, SettingsError
from ..engine.patterning import estimate_points
from ..engine.settings import DIRECTIONS, FIELDS
from . import exporting, icon_path, preferences
from .coin_pattern import PatternNodes

#: No live preview above this many (estimated) points; OK still computes them.
PREVIEW_LIMIT = 1_500_000
POLL_MS = 40

LABELS = {
    "pitch": "Pitch", "method": "Method", "direction": "Slicing direction", "layout": "Layout",
    "seed": "Rows start from", "dimple_diameter": "Dimple diameter", "density": "Dimple density",
    "margin": "Margin", "placement": "Placement", "normals": "Normals",
    "invert_normals": "Invert normals", "cut_direction": "Cut direction",
    "deflection": "Tessellation deflection", "max_a": "Maximum A", "max_points": "Maximum points",
}
#: Fields shown in the "Advanced" box.
ADVANCED = ("seed", "dimple_diameter", "density", "placement", "cut_direction", "max_points")
#: What an unchecked optional field means.
DEFAULT_TEXT = {"pitch": "from dimple diameter and density", "margin": "pitch / 2",
                "deflection": "tied to the pitch", "max_a": "no limit"}

_ACTIVE = None


def active_panel():
    """The open MicroPattern task panel, or None."""
    return _ACTIVE


def _label(name):
    return LABELS.get(name, name.replace("_", " ").capitalize())


# ---------------------------------------------------------------- fields

class Field:
    """One settings field's widget(s); ``value()`` raises SettingsError for unreadable text."""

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
        self.editor.setToolTip(prop.help)
        self.widget.setToolTip(prop.help)
        layout.addWidget(self.editor, 1)
        self.extra(layout)

    def make_editor(self):
        raise NotImplementedError

    def extra(self, layout):
        pass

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
        box = Gui.UiLoader().createWidget("Gui::QuantitySpinBox")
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
        if raw is None or (low is not None and parsed < low) or (high is not None and parsed > high):
            return parsed
        return float(raw)

    def _parse(self, text):
        unit = self.prop.unit
        example = "0.35 mm or 350 µm" if unit == "mm" else "55°"
        if not text:
            raise SettingsError("%s: enter a value (e.g. %s)" % (_label(self.name).lower(), example))
        try:
            q = FreeCAD.Units.Quantity(text.replace(",", "."))
        except Exception:  # noqa: BLE001 - FreeCAD's parser raises ValueError or its own
            raise SettingsError("%s: cannot read %r as a %s (write e.g. %s)"
                                % (_label(self.name).lower(), text,
                                   "length" if unit == "mm" else "angle", example)) from None
        kind = q.Unit.Type
        if kind in ("", "Unit", None) or q.Unit == FreeCAD.Units.Unit():
            return float(q.Value)
        if kind not in self.UNIT_TYPES.get(unit, ()):
            raise SettingsError("%s must be a %s, got %s (%r)"
                                % (_label(self.name).lower(),
                                   "length" if unit == "mm" else "angle", kind, text))
        return float(q.getValueAs(unit))

    def write(self, value):
        self._setting = True
        try:
            self.editor.setProperty("rawValue", float(value))
        finally:
            self._setting = False
        self._value = float(value)
        self._typed = False


class NumberField(Field):
    def make_editor(self):
        box = QtGui.QDoubleSpinBox()
        box.setDecimals(6)
        box.setRange(-1.0e12, 1.0e12)
        box.setSingleStep(0.01)
        box.valueChanged.connect(lambda *_: self.on_change())
        return box

    def read(self):
        return float(self.editor.value())

    def write(self, value):
        self.editor.blockSignals(True)
        self.editor.setValue(float(value))
        self.editor.blockSignals(False)


class IntegerField(Field):
    def make_editor(self):
        box = QtGui.QSpinBox()
        box.setRange(1, 2 ** 31 - 1)
        box.valueChanged.connect(lambda *_: self.on_change())
        return box

    def read(self):
        return int(self.editor.value())

    def write(self, value):
        self.editor.blockSignals(True)
        self.editor.setValue(int(value))
        self.editor.blockSignals(False)


class BoolField(Field):
    def make_editor(self):
        box = QtGui.QCheckBox()
        box.toggled.connect(lambda *_: self.on_change())
        return box

    def read(self):
        return bool(self.editor.isChecked())

    def write(self, value):
        self.editor.blockSignals(True)
        self.editor.setChecked(bool(value))
        self.editor.blockSignals(False)


class ChoiceField(Field):
    def make_editor(self):
        box = QtGui.QComboBox()
        box.addItems(list(self.prop.choices))
        box.currentIndexChanged.connect(lambda *_: self.on_change())
        return box

    def read(self):
        return str(self.editor.currentText())

    def write(self, value):
        self.editor.blockSignals(True)
        index = self.editor.findText(str(value))
        if index >= 0:
            self.editor.setCurrentIndex(index)
        self.editor.blockSignals(False)


class TextField(Field):
    def make_editor(self):
        box = QtGui.QLineEdit()
        box.textChanged.connect(lambda *_: self.on_change())
        return box

    def read(self):
        return str(self.editor.text()).strip()

    def write(self, value):
        self.editor.blockSignals(True)
        self.editor.setText(str(value))
        self.editor.blockSignals(False)


class DirectionField(Field):
    """x / y / z / auto, ux,uy,uz, or picked from an edge or a planar face."""

    def make_editor(self):
        box = QtGui.QComboBox()
        box.setEditable(True)
        box.addItems(list(DIRECTIONS))
        box.setInsertPolicy(QtGui.QComboBox.NoInsert)
        box.editTextChanged.connect(lambda *_: self.on_change())
        return box

    def extra(self, layout):
        self.pick = QtGui.QToolButton()
        self.pick.setText("From selection")
        self.pick.setCheckable(True)
        self.pick.setToolTip("Then click a straight edge (planes across it) or a planar face "
                             "(planes parallel to it) in the 3D view")
        layout.addWidget(self.pick)

    def read(self):
        return str(self.editor.currentText()).strip()

    def write(self, value):
        if isinstance(value, (list, tuple)):
            value = ",".join("%.12g" % float(c) for c in value)
        self.editor.blockSignals(True)
        self.editor.setEditText(str(value))
        self.editor.blockSignals(False)


def make_field(prop, on_change):
    if prop.choices:
        return ChoiceField(prop, on_change)
    if prop.kind is bool:
        return BoolField(prop, on_change)
    if prop.kind is int:
        return IntegerField(prop, on_change)
    if prop.kind is float and prop.unit in ("mm", "deg"):
        return QuantityField(prop, on_change)
    if prop.kind is float:
        return NumberField(prop, on_change)
    if prop.kind is str and "direction" in prop.field:
        return DirectionField(prop, on_change)
    return TextField(prop, on_change)


# ---------------------------------------------------------------- the worker

class PreviewJob(threading.Thread):
    """One pattern computation off the main thread (on copies of the faces)."""

    def __init__(self, generation, faces, settings, machine):
        super().__init__(name="MicroPattern preview %d" % generation, daemon=True)
        self.generation = generation
        self.faces = faces
        self.settings = settings
        self.machine = machine
        self.result = None
        self.solved = None
        self.error = None
        self.trace = None
        self.caught = []
        self.seconds = 0.0
        self.finished = threading.Event()

    def run(self):
        t0 = time.perf_counter()
        try:
            # Nothing may reach FreeCAD's Report view (a Qt widget) from this thread.
            with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
                warnings.simplefilter("always")
                result = feature.compute(self.faces, self.settings)
                if result.count == 0:
                    raise MicroPatternError(feature.no_points_message(
                        self.settings, result.tessellation.get("area_mm2", 0.0)))
                m = self.machine
                solved = export.machine_output(result.points, result.normals, m["max_a"],
                                               m["signs"], m["offset"], m["profile"], result.row)
                self.caught = [str(w.message) for w in caught]
            self.result, self.solved = result, solved
        except MicroPatternError as exc:
            self.error = str(exc)
        except Exception as exc:  # noqa: BLE001 - a bug: shown, and printed by the main thread
            self.error = "internal error: %s: %s (please report)" % (type(exc).__name__, exc)
            self.trace = traceback.format_exc()
        finally:
            self.seconds = time.perf_counter() - t0
            self.finished.set()


# ---------------------------------------------------------------- selection

class _Gate:
    """Faces only (edges and planar faces while a direction is being picked)."""

    def __init__(self, panel):
        self.panel = panel

    def allow(self, doc, obj, sub):
        panel = self.panel
        if panel.closed or doc is None or doc.Name != panel.doc.Name:
            return False
        if obj is None or feature.is_pattern(obj) or not sub:
            return False
        if panel.mode == "direction":
            if sub.startswith("Edge"):
                return True
            if sub.startswith("Face"):
                try:
                    return panel.direction_of(obj, sub) is not None
                except Exception:  # noqa: BLE001 - not a usable face
                    return False
            return False
        return sub.startswith("Face")


class _Observer:
    def __init__(self, panel):
        self.panel = panel

    def addSelection(self, doc, obj, sub, pnt):
        self.panel.picked(doc, obj, sub)

    def removeSelection(self, doc, obj, sub):
        pass

    def setSelection(self, doc):
        pass

    def clearSelection(self, doc):
        pass


# ---------------------------------------------------------------- the panel

class MicroPatternTaskPanel:
    """Create a MicroPattern feature (``obj`` None) or edit one."""

    def __init__(self, doc, faces=None, obj=None):
        global _ACTIVE
        self.doc = doc
        self.obj = obj
        self.gui_doc = Gui.getDocument(doc.Name)
        self.closed = False
        self.mode = "add"
        self.links = []                 # [(obj, "FaceN")] in list order
        self.job = None
        self.pending = False
        self.generation = 0
        self.preview = None             # the shown PreviewJob
        self.last_error = ""

        self.fields = {}
        self.form = [self._faces_box(), self._settings_box(), self._results_box(),
                     self._advanced_box()]
        self._load(faces)

        self.debounce = QtCore.QTimer()
        self.debounce.setSingleShot(True)
        self.debounce.timeout.connect(self.start_preview)
        self.poll = QtCore.QTimer()
        self.poll.setInterval(POLL_MS)
        self.poll.timeout.connect(self.check_job)

        self.nodes = PatternNodes(pickable=False)
        self._style_preview()
        self.scene = None
        view = getattr(self.gui_doc, "ActiveView", None)
        if view is not None and hasattr(view, "getSceneGraph"):
            self.scene = view.getSceneGraph()
            self.scene.addChild(self.nodes.root)
        if self.obj is not None:
            vp = getattr(self.obj.ViewObject, "Proxy", None)
            if hasattr(vp, "set_editing"):
                vp.set_editing(True)

        self.gate = _Gate(self)
        self.observer = _Observer(self)
        Gui.Selection.addSelectionGate(self.gate)
        Gui.Selection.addObserver(self.observer)
        _ACTIVE = self
        self.schedule(0)

    # -- building
    def _box(self, title, icon="MicroPattern_Create.svg"):
        w = QtGui.QWidget()
        w.setWindowTitle(title)
        w.setWindowIcon(QtGui.QIcon(icon_path(icon)))
        return w

    def _faces_box(self):
        w = self._box("Faces")
        layout = QtGui.QVBoxLayout(w)
        hint = QtGui.QLabel("Click faces in the 3D view to add them. Remove: select entries "
                            "and press Remove, or press Remove and click faces.")
        hint.setWordWrap(True)
        layout.addWidget(hint)
        row = QtGui.QHBoxLayout()
        self.add_button = QtGui.QPushButton("Add")
        self.add_button.setCheckable(True)
        self.add_button.setChecked(True)
        self.remove_button = QtGui.QPushButton("Remove")
        self.remove_button.setCheckable(True)
        self.add_button.toggled.connect(self._add_toggled)
        self.remove_button.toggled.connect(self._remove_toggled)
        row.addWidget(self.add_button)
        row.addWidget(self.remove_button)
        layout.addLayout(row)
        self.face_list = QtGui.QListWidget()
        self.face_list.setSelectionMode(QtGui.QAbstractItemView.ExtendedSelection)
        self.face_list.setMinimumHeight(80)
        layout.addWidget(self.face_list)
        shortcut = QtGui.QShortcut(QtGui.QKeySequence(QtGui.QKeySequence.Delete), self.face_list)
        shortcut.activated.connect(self.remove_selected_items)
        self._shortcut = shortcut
        return w

    def _settings_box(self):
        w = self._box("Pattern")
        self.settings_layout = QtGui.QFormLayout(w)
        for p in feature.SETTING_PROPERTIES:
            if p.field in ADVANCED:
                continue
            self._add_field(p, self.settings_layout)
        self.profile_box = QtGui.QComboBox()
        self.profile_box.addItems(export.profile_names())
        self.profile_box.setToolTip("machine kinematics profile of the CSV (B/A angles, "
                                    "reachable points)")
        self.profile_box.currentIndexChanged.connect(lambda *_: self.schedule())
        self.settings_layout.addRow("Machine profile", self.profile_box)
        return w

    def _advanced_box(self):
        w = self._box("Advanced")
        layout = QtGui.QFormLayout(w)
        for p in feature.SETTING_PROPERTIES:
            if p.field in ADVANCED:
                self._add_field(p, layout)
        return w

    def _add_field(self, p, layout):
        f = make_field(p, self.schedule)
        if isinstance(f, DirectionField):
            f.pick.toggled.connect(lambda on, field=f: self._pick_toggled(field, on))
        layout.addRow(_label(p.field), f.widget)
        self.fields[p.field] = f

    def _results_box(self):
        w = self._box("Preview")
        layout = QtGui.QVBoxLayout(w)
        form = QtGui.QFormLayout()
        self.figures = {}
        for key, text in (("points", "Points"), ("coverage", "Coverage"),
                          ("within5", "Spacing within ±5 %"), ("holes", "Holes"),
                          ("unreachable", "Unreachable (beyond max A)"), ("time", "Time")):
            label = QtGui.QLabel("–")
            label.setObjectName("figure_" + key)
            label.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
            form.addRow(text, label)
            self.figures[key] = label
        layout.addLayout(form)
        self.status = QtGui.QLabel("")
        self.status.setWordWrap(True)
        self.status.setObjectName("status")
        layout.addWidget(self.status)
        row = QtGui.QHBoxLayout()
        self.csv_button = QtGui.QPushButton(QtGui.QIcon(icon_path("MicroPattern_ExportCSV.svg")),
                                            "Export CSV…")
        self.gcode_button = QtGui.QPushButton(
            QtGui.QIcon(icon_path("MicroPattern_ExportGCode.svg")), "Export G-code…")
        self.csv_button.clicked.connect(self.export_csv)
        self.gcode_button.clicked.connect(self.export_gcode)
        row.addWidget(self.csv_button)
        row.addWidget(self.gcode_button)
        layout.addLayout(row)
        return w

    def _style_preview(self):
        self.nodes.set_style(point_color=preferences.get("PointColor"),
                             normal_color=preferences.get("NormalColor"),
                             unreachable_color=preferences.get("UnreachableColor"),
                             point_size=preferences.get("PointSize"))
        self.nodes.show_normals(preferences.get("ShowNormals"))

    def _load(self, faces):
        values = {}
        if self.obj is not None:
            values = feature.settings_values(self.obj)
            links = self.obj.Faces
            profile = self.obj.MachineProfile
        else:
            values = {name: (None if f.default is dataclasses.MISSING else f.default)
                      for name, f in FIELDS.items()}
            values["pitch"] = preferences.get("DefaultPitch")
            links = faces or []
            profile = preferences.get("MachineProfile")
        for name, field in self.fields.items():
            value = values.get(name)
            if isinstance(value, list):
                value = tuple(value)
            field.set_value(value)
            if value is None and isinstance(field, QuantityField):
                field.write(self._placeholder(name, values))
                field.set_value(None)
        index = self.profile_box.findText(profile)
        self.profile_box.setCurrentIndex(max(0, index))
        for obj, subs in feature.normalise_links(links) if links else []:
            for sub in subs:
                self._add_link(obj, sub, schedule=False)

    def _placeholder(self, name, values):
        pitch = values.get("pitch") or preferences.get("DefaultPitch")
        return {"margin": pitch / 2.0, "deflection": pitch / 20.0, "max_a": 90.0,
                "pitch": pitch}.get(name, 0.0)

    # -- faces
    def link_list(self):
        """The faces for ``Faces`` (``[(obj, ("Face1", ...))]``, document order)."""
        return feature.normalise_links([(o, (s,)) for o, s in self.links]) if self.links else []

    def _add_link(self, obj, sub, schedule=True):
        key = (obj.Name, sub)
        if any((o.Name, s) == key for o, s in self.links):
            return False
        self.links.append((obj, sub))
        item = QtGui.QListWidgetItem("%s.%s" % (obj.Label, sub))
        item.setToolTip("%s.%s" % (obj.Name, sub))
        item.setData(QtCore.Qt.UserRole, "%s.%s" % (obj.Name, sub))
        self.face_list.addItem(item)
        if schedule:
            self.schedule()
        return True

    def _remove_link(self, name, sub):
        for i, (o, s) in enumerate(self.links):
            if (o.Name, s) == (name, sub):
                del self.links[i]
                self.face_list.takeItem(i)
                self.schedule()
                return True
        return False

    def remove_selected_items(self):
        rows = sorted((self.face_list.row(item) for item in self.face_list.selectedItems()),
                      reverse=True)
        for row in rows:
            del self.links[row]
            self.face_list.takeItem(row)
        if rows:
            self.schedule()
        return len(rows)

    def _add_toggled(self, on):
        if on:
            self.remove_button.blockSignals(True)
            self.remove_button.setChecked(False)
            self.remove_button.blockSignals(False)
            self.mode = "add"
        elif not self.remove_button.isChecked():
            self.mode = None

    def _remove_toggled(self, on):
        if on and self.face_list.selectedItems():
            self.remove_selected_items()
            self.remove_button.blockSignals(True)
            self.remove_button.setChecked(False)
            self.remove_button.blockSignals(False)
            return
        if on:
            self.add_button.blockSignals(True)
            self.add_button.setChecked(False)
            self.add_button.blockSignals(False)
            self.mode = "remove"
        else:
            self.mode = "add" if self.add_button.isChecked() else None

    def _pick_toggled(self, field, on):
        if on:
            self._picking = field
            self.mode = "direction"
            self.set_status("Click a straight edge or a planar face for the %s."
                            % _label(field.name).lower())
        else:
            self._picking = None
            self.mode = "add" if self.add_button.isChecked() else (
                "remove" if self.remove_button.isChecked() else None)

    def picked(self, doc, obj_name, sub):
        """Selection observer: a click in the 3D view (or a scripted addSelection)."""
        if self.closed or doc != self.doc.Name or not sub:
            return
        obj = self.doc.getObject(obj_name)
        if obj is None:
            return
        if self.mode == "direction" and getattr(self, "_picking", None) is not None:
            field = self._picking
            try:
                vec = self.direction_of(obj, sub)
            except MicroPatternError as exc:
                self.set_status(str(exc), error=True)
                vec = None
            if vec is not None:
                field.write(tuple(vec))
                field.pick.setChecked(False)
                self.schedule()
            QtCore.QTimer.singleShot(0, lambda: self._unselect(obj_name, sub))
            return
        if not sub.startswith("Face"):
            return
        if self.mode == "add":
            self._add_link(obj, sub)
        elif self.mode == "remove":
            self._remove_link(obj.Name, sub)
            QtCore.QTimer.singleShot(0, lambda: self._unselect(obj_name, sub))

    def _unselect(self, obj_name, sub):
        if not self.closed:
            Gui.Selection.removeSelection(self.doc.Name, obj_name, sub)

    def direction_of(self, obj, sub):
        """Unit slicing direction from a straight edge (along it) or a planar face (its normal)."""
        shape = feature._global_shape(obj)
        element = shape.getElement(sub)
        if sub.startswith("Edge"):
            curve = element.Curve
            if hasattr(curve, "Direction"):
                v = curve.Direction
            else:
                v = element.Vertexes[-1].Point.sub(element.Vertexes[0].Point)
            if v.Length < 1e-12:
                raise MicroPatternError("%s.%s is closed: pick a straight edge or a planar face"
                                        % (obj.Label, sub))
        elif sub.startswith("Face"):
            surface = element.Surface
            if type(surface).__name__ != "Plane":
                return None
            u0, u1, v0, v1 = element.ParameterRange
            v = element.normalAt((u0 + u1) / 2.0, (v0 + v1) / 2.0)
        else:
            return None
        v.normalize()
        return (v.x, v.y, v.z)

    # -- settings
    def read_values(self):
        values = {}
        for name, field in self.fields.items():
            values[name] = field.value()
        return values

    def read_settings(self):
        return feature.check_settings(self.read_values())

    def machine_values(self):
        values = {"profile": str(self.profile_box.currentText()) or export.DEFAULT_PROFILE}
        if self.obj is not None:
            m = feature.machine_values(self.obj)
            values.update({"signs": m["signs"], "offset": m["offset"], "header": m["header"]})
        else:
            values.update({"signs": (1.0, 1.0, 1.0), "offset": (0.0, 0.0, 0.0), "header": True})
        return values

    # -- preview
    def schedule(self, delay=None):
        if self.closed:
            return
        self.debounce.start(int(preferences.get("PreviewDelay") if delay is None else delay))

    def busy(self):
        """True while a preview is waiting or computing (tests wait for False)."""
        return (not self.closed) and (self.debounce.isActive() or self.job is not None
                                      or self.pending)

    def alive(self):
        """False once the panel's document has been closed under it."""
        try:
            return self.doc.Name in FreeCAD.listDocuments()
        except (ReferenceError, RuntimeError, AttributeError):
            return False

    def start_preview(self):
        if self.closed:
            return
        if not self.alive():
            self.finish()
            return
        if self.job is not None:
            self.pending = True
            return
        try:
            settings = self.read_settings()
            faces = feature.resolve_faces(self.link_list())
        except MicroPatternError as exc:
            self._no_preview(str(exc), error=True)
            return
        area = sum(float(f.Area) for _, f in faces)
        estimate = estimate_points(area, settings)
        if estimate > settings.max_points:
            self._no_preview("pitch %g mm on %.6g mm² would make about %.3g points, more than "
                             "the limit of %d: use a larger pitch or raise Maximum points"
                             % (settings.pitch, area, estimate, settings.max_points), error=True)
            return
        if estimate > PREVIEW_LIMIT:
            self._no_preview("about %.3g points: too many for a live preview; OK computes them"
                             % estimate)
            return
        m = self.machine_values()
        values = {"max_a": settings.max_a, "signs": m["signs"], "offset": m["offset"],
                  "profile": m["profile"]}
        self.generation += 1
        self.job = PreviewJob(self.generation, faces, settings, values)
        self.job.key_faces = faces
        self.set_status("computing about %d points…" % estimate)
        self.job.start()
        self.poll.start()

    def check_job(self):
        job = self.job
        if job is None:
            self.poll.stop()
            return
        if not job.finished.is_set():
            return
        self.poll.stop()
        self.job = None
        if self.closed:
            return
        for text in job.caught:
            FreeCAD.Console.PrintLog("MicroPattern preview: %s\n" % text)
        if self.pending:
            self.pending = False
            self.start_preview()
            return
        self.show_job(job)

    def show_job(self, job):
        if job.error:
            if job.trace:
                FreeCAD.Console.PrintError("MicroPattern preview failed:\n%s" % job.trace)
            self._no_preview(job.error, error=True)
            return
        self.preview = job
        result, solved = job.result, job.solved
        glyph = preferences.get("GlyphLength") or 1.5 * job.settings.pitch
        self.nodes.set_data(result.points, result.normals, solved.reachable, glyph)
        q = result.quality

        def share(key):
            value = q.get(key)
            return "–" if value is None else "%.1f %%" % (100.0 * float(value))

        self.figures["points"].setText("%d" % result.count)
        self.figures["coverage"].setText(share("coverage"))
        self.figures["within5"].setText(share("within5"))
        self.figures["holes"].setText(share("holes"))
        self.figures["unreachable"].setText("%d" % solved.n_excluded)
        self.figures["time"].setText("%.2f s" % job.seconds)
        self.set_status("%d points at a pitch of %g mm on %d face%s."
                        % (result.count, job.settings.pitch, len(job.faces),
                           "" if len(job.faces) == 1 else "s"))

    def _no_preview(self, message, error=False):
        self.preview = None
        self.nodes.clear()
        for label in self.figures.values():
            label.setText("–")
        self.set_status(message, error=error)

    def set_status(self, text, error=False):
        self.last_error = text if error else ""
        self.status.setText(text)
        self.status.setStyleSheet("color: #c0392b;" if error else "")

    def report_error(self, message):
        """An error the designer must act on: in the panel and the Report view."""
        self.set_status(message, error=True)
        FreeCAD.Console.PrintError("MicroPattern: %s\n" % message)

    def current_preview(self):
        """The shown preview if it still matches the panel's settings and faces, else None."""
        job = self.preview
        if job is None or self.busy():
            return None
        try:
            settings = self.read_settings()
        except MicroPatternError:
            return None
        if settings != job.settings:
            return None
        return job

    # -- export from the panel
    def export_csv(self, path=None):
        job = self.current_preview()
        if job is None:
            exporting.show_error("Export machine CSV", self.last_error or
                                 "no preview to export yet: pick faces and wait for the preview")
            return None
        header = self.machine_values()["header"]
        return exporting.export_output_csv(job.solved, header, path,
                                           self.obj.Label if self.obj else "pattern")

    def export_gcode(self, path=None):
        if not exporting.gcode_available():
            return exporting.export_gcode(None, path)
        job = self.current_preview()
        if job is None:
            exporting.show_error("Export G-code", self.last_error or
                                 "no preview to export yet: pick faces and wait for the preview")
            return None
        return exporting.export_gcode(None, path, job=job,
                                      label=self.obj.Label if self.obj else "pattern")

    # -- the dialog's buttons
    def getStandardButtons(self):
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def accept(self):
        if self.closed:
            return True
        if not self.alive():
            self.finish()
            return True
        try:
            settings = self.read_settings()
            links = self.link_list()
            faces = feature.resolve_faces(links)
        except MicroPatternError as exc:
            self.report_error(str(exc))
            return False
        job = self.current_preview()
        creating = self.obj is None
        doc = self.doc
        name = "Create MicroPattern" if creating else "Edit MicroPattern"
        before = None if creating else self._snapshot(self.obj)
        created = None
        QtGui.QApplication.setOverrideCursor(QtCore.Qt.WaitCursor)
        doc.openTransaction(name)
        try:
            from .view_provider import ViewProviderMicroPattern

            if creating:
                created = feature.create(links, settings, doc, view_provider=ViewProviderMicroPattern,
                                         machine=self.machine_values())
                obj = created
            else:
                obj = self.obj
                feature.apply_settings(obj, settings)
                if feature.face_spec(obj.Faces) != feature.face_spec(links):
                    obj.Faces = links
                feature.apply_machine(obj, self.machine_values())
            if job is not None and job.result is not None:
                obj.Proxy.set_precomputed(faces, settings, job.result)
            doc.recompute()
            if obj.Status != "ok":
                status = obj.Status
                raise MicroPatternError(status[7:] if status.startswith("error: ") else status)
        except Exception as exc:  # noqa: BLE001 - nothing half-made stays in the document
            doc.abortTransaction()
            self._undo_partial(created, before)
            QtGui.QApplication.restoreOverrideCursor()
            if isinstance(exc, MicroPatternError):
                self.report_error(str(exc))
            else:
                FreeCAD.Console.PrintError("MicroPattern: %s" % traceback.format_exc())
                self.report_error("internal error: %s: %s (please report)"
                                  % (type(exc).__name__, exc))
            return False
        doc.commitTransaction()
        QtGui.QApplication.restoreOverrideCursor()
        self.created = obj
        self.finish()
        return True

    def _snapshot(self, obj):
        return {"values": feature.settings_values(obj), "faces": list(obj.Faces),
                "machine": feature.machine_values(obj)}

    def _undo_partial(self, created, before):
        """After an abort: remove / restore by hand when undo is off (UndoMode 0)."""
        doc = self.doc
        if created is not None:
            try:
                if doc.getObject(created.Name) is not None:
                    doc.removeObject(created.Name)
            except (ReferenceError, RuntimeError):
                pass
        elif before is not None and self.obj is not None:
            if feature.settings_values(self.obj) != before["values"] or \
                    feature.face_spec(self.obj.Faces) != feature.face_spec(before["faces"]):
                feature.apply_settings(self.obj, feature.check_settings(before["values"]))
                self.obj.Faces = before["faces"]
                feature.apply_machine(self.obj, before["machine"])
                doc.recompute()

    def reject(self):
        self.finish()
        return True

    def finish(self, close=True):
        """Stop the preview, restore the view and selection, close the dialog."""
        global _ACTIVE
        if self.closed:
            return
        self.closed = True
        self.debounce.stop()
        self.poll.stop()
        try:
            Gui.Selection.removeObserver(self.observer)
        except Exception:  # noqa: BLE001 - already removed
            pass
        Gui.Selection.removeSelectionGate()
        alive = self.alive()
        if self.scene is not None:
            if alive:
                self.scene.removeChild(self.nodes.root)
            self.scene = None
        if self.obj is not None and alive:
            vp = getattr(getattr(self.obj, "ViewObject", None), "Proxy", None)
            if hasattr(vp, "set_editing"):
                vp.set_editing(False)
        if _ACTIVE is self:
            _ACTIVE = None
        if close:
            in_edit = self.gui_doc.getInEdit() if self.obj is not None and alive else None
            if in_edit is not None and getattr(in_edit, "Object", None) is self.obj:
                self.gui_doc.resetEdit()
            if Gui.Control.activeDialog():
                Gui.Control.closeDialog()

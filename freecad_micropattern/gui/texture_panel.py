"""The Texture task panel: feature, size, density, preview, progress and Cancel.

Opened by ``MicroPattern_Texture`` on a selected pattern (new feature) or by
double-clicking a texture (edit).  ``Preview`` draws the features as
instanced Coin shapes without building them; OK builds the textured solid
inside one undo transaction, in a child process within the feature's
TimeLimit and MemoryLimit, before the recompute (during one FreeCAD swallows
clicks): progress bar; Cancel kills the child and leaves the document as it
was.  With a density set, the pattern's pitch
follows from D (the pattern gets ``DimpleDiameter`` and ``Density``).
"""

import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..cad import texture_feature
from ..cad.feature_properties import SettingProperty, quantity_value
from ..cad.texture.spec import KINDS
from ..engine.errors import MicroPatternError, SettingsError
from .fields import QuantityField
from .panel_base import TaskPanelBase, narrow_combo, narrow_form

#: Tooltips of the panel's rows (the feature's property documentation, in a sentence).
TIPS = {
    "kind": "sphere: a spherical dimple (or bump with 'add material'); hole: a drilled hole; "
            "cone: a conical dimple; tool: the selected solid, its z along the normal",
    "diameter": "Feature diameter D at the surface, with its unit (0.1 mm, 100 µm)",
    "depth": "Depth of a dimple or hole below the surface, or height of a bump or pin "
             "('add material'), with its unit",
    "density": "Share of the surface the features cover; the pattern's pitch then follows "
               "from D (pitch = D·sqrt(π/4/density) on a square layout)",
    "fuse": "Add material (bumps, pins) instead of cutting it away (dimples, holes)",
    "drill": "Holes end in a 118° drill point; unchecked: flat bottom",
    "skip": "Leave out the features that cross the face boundary",
    "preview": "Preview only: draw the features as instanced shapes without building the "
               "solid (no Booleans; fast)",
    "cancel": "Stop the build; the document stays as it was",
}


def _length(name, value, on_change):
    """A unit-aware length field (``Gui::QuantitySpinBox``, mm): ``50 µm`` reads 0.05."""
    field = QuantityField(SettingProperty(name, name.capitalize(), "App::PropertyLength", float,
                                          "mm", (), TIPS[name]), on_change)
    field.set_value(value)
    return field


def _spin(value, lo, hi, decimals, tip):
    box = QtGui.QDoubleSpinBox()
    box.setRange(lo, hi)
    box.setDecimals(decimals)
    box.setValue(value)
    box.setToolTip(tip)
    return box


class TexturePanel(TaskPanelBase):
    """Task panel; ``obj`` edits an existing texture, ``pattern`` (+ ``tool``) makes a new one."""

    FEATURE_TYPE = texture_feature.TYPE
    #: a failed check or any error of the build is shown and the transaction aborted
    ABORT_ON = (Exception,)

    def __init__(self, obj=None, pattern=None, tool=None):
        self.obj = obj
        self.pattern = pattern if obj is None else obj.Pattern
        self.tool = tool if obj is None else obj.Tool
        self.cancelled = False
        self.running = False
        self.form = QtGui.QWidget()
        self.form.setWindowTitle("MicroPattern texture")
        layout = narrow_form(self.form)
        self.kind = narrow_combo(QtGui.QComboBox())
        self.kind.addItems(list(KINDS))
        self.kind.setToolTip(TIPS["kind"])
        self.diameter = _length("diameter", 0.1, self._refresh)
        self.depth = _length("depth", 0.01, self._refresh)
        self.use_density = QtGui.QCheckBox("pitch from density")
        self.use_density.setToolTip(TIPS["density"])
        # (value, smallest, largest, decimals): the entry range, not a tolerance
        self.density = _spin(0.1, 0.001, 0.9, 3, TIPS["density"])
        # short texts: a check box does not wrap, and the default panel is ~260 px wide
        # (the tooltips say the rest)
        self.fuse = QtGui.QCheckBox("add material")
        self.drill = QtGui.QCheckBox("118° drill point")
        self.skip = QtGui.QCheckBox("skip the face's edge")
        self.preview = QtGui.QCheckBox("preview only")
        self.info = QtGui.QLabel()
        self.info.setWordWrap(True)
        self.bar = QtGui.QProgressBar()
        self.bar.setRange(0, 1000)
        self.cancel_button = QtGui.QPushButton("Cancel texturing")
        self.cancel_button.setEnabled(False)
        for widget, tip in ((self.fuse, "fuse"), (self.drill, "drill"), (self.skip, "skip"),
                            (self.preview, "preview"), (self.cancel_button, "cancel")):
            widget.setToolTip(TIPS[tip])
        layout.addRow("Feature", self.kind)
        layout.addRow("Diameter D", self.diameter.widget)
        layout.addRow("Depth / height", self.depth.widget)
        layout.addRow(self.use_density, self.density)
        layout.addRow(self.fuse)
        layout.addRow(self.drill)
        layout.addRow(self.skip)
        layout.addRow(self.preview)
        layout.addRow(self.info)
        layout.addRow(self.bar)
        layout.addRow(self.cancel_button)
        self._load()
        self.density.valueChanged.connect(self._refresh)
        for widget in (self.use_density, self.fuse, self.preview):
            widget.toggled.connect(self._refresh)
        self.kind.currentIndexChanged.connect(self._refresh)
        self.cancel_button.clicked.connect(self._cancel)
        self._refresh()

    # -- values
    def _load(self):
        src = self.obj
        if src is not None:
            self.kind.setCurrentIndex(list(KINDS).index(src.Feature))
            self.diameter.set_value(float(src.Diameter.Value))
            self.depth.set_value(float(src.Depth.Value))
            self.fuse.setChecked(bool(src.Fuse))
            self.drill.setChecked(bool(src.DrillPoint))
            self.skip.setChecked(bool(src.SkipBoundary))
            self.preview.setChecked(bool(src.Preview))
        else:
            self.drill.setChecked(True)
            if self.tool is not None:
                self.kind.setCurrentIndex(list(KINDS).index("tool"))
            pitch = self._pattern_pitch()
            if pitch:
                self.diameter.set_value(round(0.5 * pitch, 4))
                self.depth.set_value(round(0.05 * pitch, 4))

    def _pattern_pitch(self):
        pattern = self.pattern
        if pattern is None:
            return None
        used = quantity_value(getattr(pattern, "PitchUsed", 0.0))
        if used > 0:
            return used
        pitch = getattr(pattern, "Pitch", None)
        return float(pitch.Value) if pitch is not None else None

    def values(self):
        """Property values of the feature (``create``'s keyword arguments); SettingsError
        names the field whose text cannot be read as a length."""
        out = {"feature": self.kind.currentText(), "diameter": self.diameter.value(),
               "depth": self.depth.value(), "fuse": self.fuse.isChecked(),
               "drill_point": self.drill.isChecked(), "skip_boundary": self.skip.isChecked(),
               "preview": self.preview.isChecked()}
        if out["feature"] == "tool":
            out["tool"] = self.tool
        return out

    def _density_pitch(self):
        if not self.use_density.isChecked():
            return None
        from ..cad.texture import pitch_for

        layout = getattr(self.pattern, "Layout", "square") if self.pattern else "square"
        return pitch_for(self.diameter.value(), self.density.value(), layout)

    def _refresh(self, *args):
        try:
            diameter, depth = self.diameter.value(), self.depth.value()
            pitch = self._density_pitch() or self._pattern_pitch()
        except SettingsError as exc:          # text being typed that is not a length yet
            self.info.setText("<b>%s</b>" % exc)
            return
        lines = []
        if pitch:
            lines.append("pattern pitch %.4g mm%s" % (pitch, " (from D and density)"
                                                      if self.use_density.isChecked() else ""))
            if diameter > pitch:
                lines.append("<b>D is larger than the pitch: neighbouring features overlap</b>")
        if self.kind.currentText() == "sphere" and depth > diameter / 2:
            lines.append("<b>a spherical dimple is at most a hemisphere (depth ≤ D/2)</b>")
        if self.obj is not None and self.obj.Status:
            lines.append("last run: %s" % self.obj.Status)
        self.info.setText("<br>".join(lines))

    # -- running
    def _cancel(self):
        self.cancelled = True

    def _progress(self, fraction, text):
        self.bar.setValue(int(1000 * fraction))
        self.bar.setFormat("%s (%%p%%)" % text)
        QtGui.QApplication.processEvents(QtCore.QEventLoop.AllEvents, 50)

    def _poll_cancel(self):
        """Asked about five times a second while the build's child runs: keep FreeCAD
        responsive (Cancel can be clicked) and say whether it was."""
        QtGui.QApplication.processEvents(QtCore.QEventLoop.AllEvents, 50)
        return self.cancelled

    def _apply_density(self, doc):
        if not self.use_density.isChecked() or self.pattern is None:
            return
        from ..cad import feature

        settings = feature.settings_from_object(self.pattern).replace(
            pitch=None, dimple_diameter=self.diameter.value(), density=self.density.value())
        feature.apply_settings(self.pattern, settings)

    # -- OK (the transaction itself: TaskPanelBase.accept)
    def document(self):
        return (self.obj or self.pattern).Document

    def before_accept(self):
        if self.running:
            return False
        self.cancelled = False
        self.running = True
        self.cancel_button.setEnabled(True)
        return None

    def transaction_name(self):
        return "MicroPattern texture"

    def apply(self, doc):
        self._apply_density(doc)
        values = self.values()
        if self.obj is None:
            obj = texture_feature.create(pattern=self.pattern, doc=doc,
                                         view_provider=self.view_provider(), **values)
        else:
            obj = self.obj
            texture_feature.apply_spec(obj, values)
        if self.use_density.isChecked() and self.pattern is not None:
            self.pattern.recompute()        # its new pitch, before the texture is built
        # the build runs here, outside the recompute (whose GUI filter swallows clicks on
        # Cancel); the recompute then takes the result
        obj.Proxy.prebuild(obj, self._progress, self._poll_cancel)
        doc.recompute()
        if obj.Status not in ("ok", "preview"):
            raise MicroPatternError(obj.Status)
        return obj

    def aborted(self, exc):
        from ..cad.texture import TextureCancelled

        self.running = False
        self.cancel_button.setEnabled(False)
        self.bar.setValue(0)
        if self.cancelled or isinstance(exc, TextureCancelled):
            # what the user asked for, not an error
            QtGui.QMessageBox.information(Gui.getMainWindow(), "MicroPattern texture",
                                          "Texturing cancelled: the document is as it was.")
            return
        QtGui.QMessageBox.warning(Gui.getMainWindow(), "MicroPattern texture", str(exc))

    def fields_to_release(self):
        return (self.diameter, self.depth)

    def accepted(self, obj):
        base = texture_feature.base_object(obj)
        if base is not None and getattr(base, "ViewObject", None) is not None and \
                obj.Status == "ok":
            base.ViewObject.Visibility = False
        self.running = False

    def reject(self):
        if self.running:
            self.cancelled = True
            return False
        return super().reject()

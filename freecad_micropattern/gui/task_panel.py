"""The Create / Edit pattern task panel, with a live preview.

The settings fields (``fields``) are made from :data:`cad.feature.SETTING_PROPERTIES`
(which come from :data:`engine.settings.FIELDS`); the faces are picked in
the 3D view (``face_selection``).

Live preview without freezing FreeCAD: every edit restarts a single-shot
timer (``PreviewDelay`` ms, 400 by default); when it fires, the settings
and faces are read in the main thread (milliseconds) and the pattern is
computed in a worker thread on copies of the faces (``preview_job``).  A
timer polls the worker every 40 ms; the result is drawn in the 3D view and
the figures are updated.  An edit made while the worker runs is computed
after it, and the stale result is dropped.  OK creates (or updates) the
feature in one undoable transaction (``panel_base``), reusing the preview's
result when nothing changed; Cancel leaves the document as it was.
"""

import dataclasses
import traceback

import FreeCAD
import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..cad import feature
from ..cad import gcode_properties as gcode_props
from ..engine import machine_export
from ..engine.errors import MicroPatternError
from ..engine.patterning import estimate_points
from ..engine.settings import FIELDS
from . import preferences
from .coin_pattern import PatternNodes
from .face_highlight import FaceHighlight
from .face_selection import FaceSelection
from .gcode_box import GcodeBox
from .panel_exports import PanelExports
from .fields import ADVANCED, DirectionField, QuantityField, field_label, humane, make_field
from .icons import icon_path
from .panel_base import (DocumentWatch, TaskPanelBase, close_dialog, narrow_combo, narrow_form,
                         release_fields, task_box)
from .preview_job import POLL_MS, PREVIEW_LIMIT, PreviewJob

_ACTIVE = None


#: What each figure of the Preview box means (its tooltip).
FIGURE_TIPS = {
    "coverage": "Points against the lattice cells the faces hold: points × cell area / faces' "
                "area, the cell d² for square rows and √3/2·d² for hex, so a perfect pattern "
                "reads about 100 % in either layout (less the strip left at the boundary)",
    "within5": "Share of points whose nearest neighbour (along the surface across sharp "
               "edges) is within ±5 % of the pitch",
    "crowded": "Share of points whose nearest neighbour is closer than 0.9 × the pitch",
    "holes": "Share of the surface (away from its boundary) farther than 0.8 × the pitch from "
             "every point; the map below shows where",
    "unreachable": "Points whose A (tilt) angle exceeds the maximum A: left out of the CSV",
}


def active_panel():
    """The open MicroPattern task panel, or None."""
    return _ACTIVE


class MicroPatternTaskPanel(FaceSelection, PanelExports, TaskPanelBase):
    """Create a MicroPattern feature (``obj`` None) or edit one."""

    FEATURE_TYPE = feature.TYPE
    #: Anything raised while making the feature aborts it (a bug is reported as one).
    ABORT_ON = (Exception,)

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
        self.gcode = GcodeBox(lambda: self.machine_values()["profile"])
        self.form = [self._status_box(), self.faces_box(), self._settings_box(),
                     self._results_box(), self._advanced_box(), self.gcode.widget]
        # FreeCAD deletes the boxes when it closes the dialog by itself (not through OK or
        # Cancel): the panel must then let go of the selection, the timers and the 3D view, or
        # its handlers reach deleted widgets ("Internal C++ object already deleted")
        self.form[0].destroyed.connect(self._boxes_deleted)
        self._load(faces)

        self.debounce = QtCore.QTimer()
        self.debounce.setSingleShot(True)
        self.debounce.timeout.connect(self.start_preview)
        self.poll = QtCore.QTimer()
        self.poll.setInterval(POLL_MS)
        self.poll.timeout.connect(self.check_job)

        self.nodes = PatternNodes(pickable=False)
        self.highlight = FaceHighlight()
        self._style_preview()
        self.scene = None
        view = getattr(self.gui_doc, "ActiveView", None)
        if view is not None and hasattr(view, "getSceneGraph"):
            self.scene = view.getSceneGraph()
            self.scene.addChild(self.nodes.root)
            self.scene.addChild(self.highlight.root)
        self._show_faces()
        if self.obj is not None:
            vp = getattr(self.obj.ViewObject, "Proxy", None)
            if hasattr(vp, "set_editing"):
                vp.set_editing(True)

        self.start_selection()
        self.doc_watch = DocumentWatch(self, doc.Name)
        FreeCAD.addDocumentObserver(self.doc_watch)
        _ACTIVE = self
        self.schedule(0)

    def _boxes_deleted(self, *args):
        if not self.closed:
            self.finish(close=False)

    # -- building
    def _settings_box(self):
        w = task_box("Pattern")
        self.settings_layout = narrow_form(w)
        for p in feature.SETTING_PROPERTIES:
            if p.field in ADVANCED:
                continue
            self._add_field(p, self.settings_layout)
        self.profile_box = narrow_combo(QtGui.QComboBox())
        self.profile_box.addItems(machine_export.profile_names())
        self.profile_box.setToolTip("machine kinematics profile of the CSV (B/A angles, "
                                    "reachable points)")
        self.profile_box.currentIndexChanged.connect(lambda *_: self._profile_changed())
        self.settings_layout.addRow("Machine profile", self.profile_box)
        return w

    def _advanced_box(self):
        w = task_box("Advanced")
        layout = narrow_form(w)
        for p in feature.SETTING_PROPERTIES:
            if p.field in ADVANCED:
                self._add_field(p, layout)
        return w

    def _add_field(self, p, layout):
        f = make_field(p, self.schedule)
        if isinstance(f, DirectionField):
            f.pick.toggled.connect(lambda on, field=f: self._pick_toggled(field, on))
        layout.addRow(field_label(p.field), f.widget)
        self.fields[p.field] = f

    def _status_box(self):
        """The panel's first box: what it is doing, or what is wrong (as PartDesign's)."""
        self.status_box = w = task_box("Status")
        layout = QtGui.QVBoxLayout(w)
        self.status = QtGui.QLabel("Pick faces: click them in the 3D view.")
        self.status.setWordWrap(True)
        self.status.setObjectName("status")
        layout.addWidget(self.status)
        return w

    def _results_box(self):
        w = task_box("Preview")
        layout = QtGui.QVBoxLayout(w)
        form = narrow_form()
        self.figures = {}
        for key, text in (("points", "Points"), ("coverage", "Coverage"),
                          ("within5", "Spacing within ±5 %"), ("crowded", "Crowded (< 0.9 d)"),
                          ("holes", "Holes"),
                          ("unreachable", "Unreachable (beyond max A)"), ("time", "Time")):
            label = QtGui.QLabel("–")
            label.setObjectName("figure_" + key)
            label.setToolTip(FIGURE_TIPS.get(key, ""))
            label.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
            form.addRow(text, label)
            self.figures[key] = label
        layout.addLayout(form)
        self.map_label = QtGui.QLabel("")
        self.map_label.setObjectName("uniformity_map")
        self.map_label.setAlignment(QtCore.Qt.AlignCenter)
        self.map_label.setToolTip("Uniformity map: every face unrolled flat, points coloured by "
                                  "nearest-neighbour distance / pitch (blue 0.8, grey 1, red "
                                  "1.2), crowded points ringed magenta, holes black, the worst "
                                  "hole region boxed green")
        self.map_label.setMinimumHeight(0)
        layout.addWidget(self.map_label)
        self.map_png = None
        row = QtGui.QVBoxLayout()     # one above the other: side by side they need 250 px
        self.csv_button = QtGui.QPushButton(QtGui.QIcon(icon_path("MicroPattern_ExportCSV.svg")),
                                            "Export CSV…")
        self.gcode_button = QtGui.QPushButton(
            QtGui.QIcon(icon_path("MicroPattern_ExportGCode.svg")), "Export G-code…")
        # clicked(bool) passes "checked" (False): it must not reach the path argument.
        self.csv_button.clicked.connect(lambda checked=False: self.export_csv())
        self.gcode_button.clicked.connect(lambda checked=False: self.export_gcode())
        row.addWidget(self.csv_button)
        row.addWidget(self.gcode_button)
        self.map_button = QtGui.QPushButton("Save map…")
        self.map_button.setToolTip("Write the full uniformity map (PNG, SVG or PDF) with the "
                                   "spacing histogram, as the command line's --plot")
        self.map_button.clicked.connect(lambda checked=False: self.export_map())
        row.addWidget(self.map_button)
        layout.addLayout(row)
        return w

    def show_map(self, png):
        """Show the compact uniformity map (PNG bytes) scaled to the panel, or nothing."""
        self.map_png = png
        if not png:
            self.map_label.clear()
            return
        pixmap = QtGui.QPixmap()
        pixmap.loadFromData(png, "PNG")
        width = max(120, self.map_label.width() - 4, self.form_width() - 24)
        self.map_label.setPixmap(pixmap.scaledToWidth(width, QtCore.Qt.SmoothTransformation))

    def form_width(self):
        """The width the panel's boxes have (px), for the map picture."""
        parent = self.map_label.parentWidget()
        return parent.width() if parent is not None else 0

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
        self.profile_box.blockSignals(True)
        self.profile_box.setCurrentIndex(max(0, index))
        self.profile_box.blockSignals(False)
        self.gcode.load(self.obj)
        for obj, subs in feature.normalise_links(links) if links else []:
            for sub in subs:
                self._add_link(obj, sub, schedule=False)

    def _placeholder(self, name, values, area=None):
        """The greyed value of an unchecked field: what the run uses instead (area: mm² of
        the faces, for the deflection's default)."""
        from ..cad.tessellate import default_deflection

        pitch = values.get("pitch") or preferences.get("DefaultPitch")
        deflection = pitch / 20.0 if not area else default_deflection(pitch, area)
        return {"margin": pitch / 2.0, "deflection": deflection, "max_a": 90.0,
                "angular_deflection": 5.73, "pitch": pitch}.get(name, 0.0)

    def _refresh_placeholders(self, settings, area):
        """Unchecked fields show what this pitch and these faces give (they kept the values
        of the pitch the panel opened with)."""
        values = {"pitch": settings.pitch}
        for name, field in self.fields.items():
            if isinstance(field, QuantityField) and field.value() is None and name != "pitch":
                field.write(self._placeholder(name, values, area))

    # -- settings (the faces: FaceSelection)
    def read_values(self):
        values = {}
        for name, field in self.fields.items():
            values[name] = field.value()
        return values

    def read_settings(self):
        return feature.check_settings(self.read_values())

    def _profile_changed(self):
        self.gcode.check()
        self.schedule()

    def machine_values(self):
        values = {"profile": str(self.profile_box.currentText()) or machine_export.DEFAULT_PROFILE}
        if self.obj is not None:
            m = feature.machine_values(self.obj)
            values.update({"signs": m["signs"], "offset": m["offset"], "header": m["header"]})
        else:
            values.update({"signs": (1.0, 1.0, 1.0), "offset": (0.0, 0.0, 0.0), "header": True})
        return values

    # -- preview
    def _show_faces(self):
        """Highlight the listed faces in the 3D view (again only when the list changed)."""
        if getattr(self, "highlight", None) is None:
            return                      # still being built
        key = tuple((o.Name, sub) for o, sub in self.links)
        if key == self.highlight.key:
            return
        try:
            faces = [f for _, f in feature.resolve_faces(self.link_list())] if key else []
        except (MicroPatternError, ReferenceError, RuntimeError):
            faces = []
        self.highlight.set_faces(faces, key)

    def schedule(self, delay=None):
        if self.closed:
            return
        self._show_faces()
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
        self._refresh_placeholders(settings, area)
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
        self.figures["crowded"].setText(share("crowded"))
        self.figures["unreachable"].setText("%d" % solved.n_excluded)
        self.figures["time"].setText("%.2f s" % job.seconds)
        self.show_map(job.map_png)
        if job.map_error:
            FreeCAD.Console.PrintLog("MicroPattern preview map: %s\n" % job.map_error)
        self.set_status("%d points at a pitch of %g mm on %d face%s."
                        % (result.count, job.settings.pitch, len(job.faces),
                           "" if len(job.faces) == 1 else "s"))

    def _no_preview(self, message, error=False):
        self.preview = None
        self.nodes.clear()
        for label in self.figures.values():
            label.setText("–")
        self.show_map(None)
        self.set_status(message, error=error)

    def set_status(self, text, error=False):
        self.last_error = text if error else ""
        self.status.setText(text)
        self.status.setStyleSheet("color: #c0392b;" if error else "")

    def report_error(self, message):
        """An error that stops OK: in the panel's status, the Report view and a message box
        (OK that only printed looked as if nothing happened)."""
        message = humane(message)
        self.set_status(message, error=True)
        FreeCAD.Console.PrintError("MicroPattern: %s\n" % message)
        QtGui.QMessageBox.warning(Gui.getMainWindow(), "MicroPattern: the pattern was not made",
                                  message)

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

    # -- OK (the transaction itself: TaskPanelBase.accept)
    def document(self):
        return self.doc

    def before_accept(self):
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
        try:
            self.gcode.program()
        except MicroPatternError as exc:
            self.report_error("the G-code settings: %s" % exc)
            return False
        self._inputs = (settings, links, faces, self.current_preview())
        self._before = None if self.obj is None else self._snapshot(self.obj)
        self._made = None
        QtGui.QApplication.setOverrideCursor(QtCore.Qt.WaitCursor)
        return None

    def transaction_name(self):
        return "Create MicroPattern" if self.obj is None else "Edit MicroPattern"

    def apply(self, doc):
        settings, links, faces, job = self._inputs
        if self.obj is None:
            self._made = feature.create(links, settings, doc, view_provider=self.view_provider(),
                                        machine=self.machine_values())
            obj = self._made
            gcode_props.apply_fields(obj, self.gcode.values())
        else:
            obj = self.obj
            feature.apply_settings(obj, settings)
            if feature.face_spec(obj.Faces) != feature.face_spec(links):
                obj.Faces = links
            feature.apply_machine(obj, self.machine_values())
            gcode_props.apply_fields(obj, self.gcode.values())
        if job is not None and job.result is not None:
            obj.Proxy.set_precomputed(faces, settings, job.result)
        doc.recompute()
        if obj.Status != "ok":
            status = obj.Status
            raise MicroPatternError(status[7:] if status.startswith("error: ") else status)
        return obj

    def aborted(self, exc):
        self._undo_partial(self._made, self._before)
        QtGui.QApplication.restoreOverrideCursor()
        if isinstance(exc, MicroPatternError):
            self.report_error(str(exc))
        else:
            FreeCAD.Console.PrintError("MicroPattern: %s" % traceback.format_exc())
            self.report_error("internal error: %s: %s (please report)"
                              % (type(exc).__name__, exc))

    def accepted(self, obj):
        QtGui.QApplication.restoreOverrideCursor()
        self.created = obj
        # the faces picked for the pattern are not a selection the designer made: clear them
        # (they stayed selected, and the next command took them as its input)
        Gui.Selection.clearSelection()

    def close(self):
        self.finish()

    def _snapshot(self, obj):
        return {"values": feature.settings_values(obj), "faces": list(obj.Faces),
                "machine": feature.machine_values(obj),
                "gcode": gcode_props.field_values(obj)}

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
            gcode_props.apply_fields(self.obj, before["gcode"])

    def finish(self, close=True):
        """Stop the preview, restore the view and selection, close the dialog."""
        global _ACTIVE
        if self.closed:
            return
        self.closed = True
        self.debounce.stop()
        self.poll.stop()
        self.stop_selection()
        try:
            FreeCAD.removeDocumentObserver(self.doc_watch)
        except (RuntimeError, ValueError):
            pass
        alive = self.alive()
        if self.scene is not None:
            if alive:
                self.scene.removeChild(self.nodes.root)
                self.scene.removeChild(self.highlight.root)
            self.scene = None
        if self.obj is not None and alive:
            vp = getattr(getattr(self.obj, "ViewObject", None), "Proxy", None)
            if hasattr(vp, "set_editing"):
                vp.set_editing(False)
        if _ACTIVE is self:
            _ACTIVE = None
        if close:
            close_dialog(self.gui_doc if alive else None, self.obj)
        release_fields(self.fields_to_release())

    def fields_to_release(self):
        return list(self.fields.values()) + list(self.gcode.fields.values())

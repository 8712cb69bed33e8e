"""The task panel's faces: picked in the 3D view, listed, removed; the selection gate.

While the panel is open, a selection gate lets only faces be picked (and,
while a direction is being picked, straight edges and planar faces), and a
selection observer hands each click to the panel: ``mode`` ``"add"`` adds
the face to the list, ``"remove"`` takes it out, ``"direction"`` reads a
slicing direction for the field whose "From selection" button is down.
Entries can also be removed by selecting them and pressing Remove (or Delete).
"""

import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..cad import feature
from ..cad.mesh_input import MESH_SUB, is_mesh_object
from ..engine.errors import MicroPatternError
from ..engine.tolerances import UNIT_NORM_EPS
from .fields import field_label
from .panel_base import task_box


class _Gate:
    """Faces only (edges and planar faces while a direction is being picked)."""

    def __init__(self, panel):
        self.panel = panel

    def allow(self, doc, obj, sub):
        panel = self.panel
        if panel.closed or doc is None or doc.Name != panel.doc.Name:
            return False
        if obj is None or feature.is_pattern(obj):
            return False
        if is_mesh_object(obj):                   # a mesh is picked whole, by any facet
            return panel.mode in ("add", "remove")
        if not sub:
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


class FaceSelection:
    """Mixin of the pattern panel: its face list, the Add / Remove buttons, picking.

    The panel provides ``doc``, ``closed``, ``schedule()`` and ``set_status()``
    and starts ``links`` (``[(obj, "FaceN")]`` in list order) and ``mode``;
    :meth:`faces_box` makes ``face_list``, ``add_button`` and ``remove_button``.
    """

    def start_selection(self):
        """Gate the 3D view's selection and observe it (until :meth:`stop_selection`)."""
        self.gate = _Gate(self)
        self.observer = _Observer(self)
        Gui.Selection.addSelectionGate(self.gate)
        Gui.Selection.addObserver(self.observer)

    def stop_selection(self):
        try:
            Gui.Selection.removeObserver(self.observer)
        except Exception:  # noqa: BLE001 - already removed
            pass
        Gui.Selection.removeSelectionGate()

    def faces_box(self):
        """The "Faces" box: hint, Add / Remove, the list of picked faces."""
        w = task_box("Faces")
        layout = QtGui.QVBoxLayout(w)
        hint = QtGui.QLabel("Click faces (or a mesh) in the 3D view to add them. Remove: "
                            "select entries and press Remove, or press Remove and click faces.")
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
                            % field_label(field.name).lower())
        else:
            self._picking = None
            self.mode = "add" if self.add_button.isChecked() else (
                "remove" if self.remove_button.isChecked() else None)

    def picked(self, doc, obj_name, sub):
        """Selection observer: a click in the 3D view (or a scripted addSelection)."""
        if self.closed or doc != self.doc.Name:
            return
        obj = self.doc.getObject(obj_name)
        if obj is None:
            return
        if is_mesh_object(obj) and self.mode in ("add", "remove"):
            sub = MESH_SUB                        # the whole mesh, whichever facet was hit
        if not sub:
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
        if not (sub.startswith("Face") or sub == MESH_SUB):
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
        shape = feature.global_shape(obj)
        element = shape.getElement(sub)
        if sub.startswith("Edge"):
            curve = element.Curve
            if hasattr(curve, "Direction"):
                v = curve.Direction
            else:
                v = element.Vertexes[-1].Point.sub(element.Vertexes[0].Point)
            if v.Length < UNIT_NORM_EPS:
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

"""What the MicroPattern task panels share: OK in one undo transaction, Cancel, closing.

:class:`TaskPanelBase` runs OK as a template: ``before_accept()`` (checks,
may answer at once), ``apply(doc)`` inside one undo transaction named
``transaction_name()`` (committed, then ``accepted(obj)`` and ``close()``;
aborted on the ``ABORT_ON`` exceptions, then ``aborted(exc)`` and the
panel stays open).  The view provider a new feature gets is looked up by
its proxy ``Type`` in ``restore.VIEW_PROVIDERS``, so the panels do not
import the view provider modules (which import the panels to edit).
"""

import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..engine.errors import MicroPatternError
from . import restore
from .icons import icon_path


def _valid(widget):
    try:
        import shiboken6 as shiboken
    except ImportError:
        import shiboken2 as shiboken
    return shiboken.isValid(widget)


def freecad_widget(class_name, parent):
    """A new FreeCAD widget (``Gui::QuantitySpinBox``, ``Gui::ColorButton``), a child of
    ``parent``.

    FreeCAD makes it in C++ and PySide looks its address up: a Python handle kept to a
    widget FreeCAD has deleted since (a closed panel's, or one wrapped by
    ``findChildren``) stays under that address, and PySide hands it out for the new widget
    ("Internal C++ object (QAbstractSpinBox) already deleted").  The panels let go of
    their widgets when they close (:func:`release_fields`) and the tests no longer wrap
    FreeCAD's widgets; should another add-on leave such a handle, the widget met under it is
    left alone, without a parent (never shown), and another one is made.
    """
    for _ in range(16):
        widget = Gui.UiLoader().createWidget(class_name)
        if _valid(widget):
            widget.setParent(parent)
            return widget
        del widget                    # the dead handle is PySide's, not ours to keep
    raise RuntimeError("FreeCAD's %s could not be made (PySide kept 16 dead handles)"
                       % class_name)


def release_fields(fields):
    """After a panel closed: drop the handles of its FreeCAD widgets
    (:meth:`fields.QuantityField.release`): fewer dead handles for a new widget to meet."""
    for field in fields:
        field.release()


def task_box(title, icon="MicroPattern_Create.svg"):
    """An empty box of a task panel, with its title and icon (one of resources/icons)."""
    w = QtGui.QWidget()
    w.setWindowTitle(title)
    w.setWindowIcon(QtGui.QIcon(icon_path(icon)))
    return w


def narrow_form(parent=None):
    """A QFormLayout that fits FreeCAD's default task panel (~260 px): a row whose label and
    field do not fit side by side puts the label above the field."""
    form = QtGui.QFormLayout(parent) if parent is not None else QtGui.QFormLayout()
    form.setRowWrapPolicy(QtGui.QFormLayout.WrapLongRows)
    form.setFieldGrowthPolicy(QtGui.QFormLayout.AllNonFixedFieldsGrow)
    return form


def narrow_combo(combo, characters=10):
    """Let a combo box shrink below its longest entry (its list still shows them whole)."""
    combo.setSizeAdjustPolicy(QtGui.QComboBox.AdjustToMinimumContentsLengthWithIcon)
    combo.setMinimumContentsLength(characters)
    return combo


def close_dialog(gui_doc, obj):
    """Leave the edit mode of ``obj`` (when it is the object in edit) and close the task dialog.

    ``gui_doc`` is the GUI document of ``obj`` (None: its document is gone).
    """
    in_edit = gui_doc.getInEdit() if obj is not None and gui_doc is not None else None
    if in_edit is not None and getattr(in_edit, "Object", None) is obj:
        gui_doc.resetEdit()
    if Gui.Control.activeDialog():
        Gui.Control.closeDialog()


class TaskPanelBase:
    """A task panel that makes or edits one feature (``obj``: the edited one, or None)."""

    #: Proxy ``Type`` of the feature the panel makes (a key of ``restore.VIEW_PROVIDERS``).
    FEATURE_TYPE = None
    #: Exceptions of :meth:`apply` that abort the transaction and keep the panel open.
    ABORT_ON = (MicroPatternError,)

    obj = None

    def getStandardButtons(self):
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def view_provider(self):
        """The view provider class to give a feature this panel creates."""
        return restore.view_provider_class(self.FEATURE_TYPE)

    # -- hooks of accept()
    def document(self):
        """The App document the feature is (or goes) in."""
        raise NotImplementedError

    def before_accept(self):
        """Checks before the transaction: None goes on, True / False is OK's answer at once."""
        return None

    def transaction_name(self):
        raise NotImplementedError

    def apply(self, doc):
        """Make or change the feature (inside the open transaction); returns it."""
        raise NotImplementedError

    def aborted(self, exc):
        """After the transaction was aborted on ``exc``: tell the designer."""

    def accepted(self, obj):
        """After the transaction was committed, before the panel closes."""

    def close(self):
        """Close the panel: leave the edit mode of ``obj`` and close the dialog."""
        doc = self.document()
        close_dialog(Gui.getDocument(doc.Name), self.obj)
        release_fields(self.fields_to_release())

    def fields_to_release(self):
        """The panel's fields holding FreeCAD widgets (see :func:`release_fields`)."""
        return ()

    # -- the dialog's buttons
    def accept(self):
        answer = self.before_accept()
        if answer is not None:
            return answer
        doc = self.document()
        doc.openTransaction(self.transaction_name())
        try:
            obj = self.apply(doc)
        except self.ABORT_ON as exc:  # nothing half-made stays in the document
            doc.abortTransaction()
            self.aborted(exc)
            return False
        doc.commitTransaction()
        self.accepted(obj)
        self.close()
        return True

    def reject(self):
        self.close()
        return True


class DocumentWatch:
    """An App document observer: the panel closes when its document is closed under it
    (it stayed open, and its handlers raised ReferenceError on the deleted objects)."""

    def __init__(self, panel, name):
        self.panel = panel
        self.name = name

    def slotDeletedDocument(self, doc):
        try:
            mine = doc.Name == self.name
        except (ReferenceError, RuntimeError, AttributeError):
            mine = False
        if mine:
            # after FreeCAD has finished deleting it: close the dialog from the event loop
            QtCore.QTimer.singleShot(0, self.panel.finish)

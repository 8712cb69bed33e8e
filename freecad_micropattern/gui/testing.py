"""Helpers of the GUI test suite (``TestMicroPatternGui``): waiting, typing, dialogs, pixels.

Everything here drives the real widgets (no mocks): text goes into the
line edit of a ``Gui::QuantitySpinBox`` as a user types it, modal dialogs
are answered by a watchdog timer that finds them as the user would see
them, and screenshots are read back pixel by pixel.
"""

import os
import time

import numpy as np

import FreeCAD
import FreeCADGui as Gui
from PySide import QtCore, QtGui


def process(seconds=0.0):
    """Run the event loop for ``seconds`` (at least once)."""
    end = time.perf_counter() + seconds
    while True:
        QtGui.QApplication.processEvents()
        Gui.updateGui()
        if time.perf_counter() >= end:
            return
        time.sleep(0.005)


def wait_until(predicate, timeout=30.0, what="condition"):
    """Process events until ``predicate()`` is true; AssertionError after ``timeout`` s."""
    end = time.perf_counter() + timeout
    while not predicate():
        if time.perf_counter() > end:
            raise AssertionError("timed out after %.0f s waiting for %s" % (timeout, what))
        QtGui.QApplication.processEvents()
        time.sleep(0.005)
    Gui.updateGui()


def type_text(widget, text):
    """Type ``text`` into a line edit, or into the line edit inside a spin box, replacing what
    it held: key presses through Qt's dispatch (:func:`press_keys`)."""
    if not isinstance(widget, QtGui.QLineEdit) and widget.findChild(QtGui.QLineEdit) is None:
        raise AssertionError("%r has no line edit" % widget)
    press_keys(widget, text)


def press_keys(widget, text, replace=True):
    """Type ``text`` with key presses, as a user does: the events go through Qt's dispatch to
    the widget's line edit (a spin box's, an editable combo's) or to the widget itself
    (:func:`choose_by_keys` picks a combo box's item).  ``replace``: Ctrl+A first."""
    target = widget if isinstance(widget, QtGui.QLineEdit) else (
        widget.findChild(QtGui.QLineEdit) or widget)
    target.setFocus()

    if replace and isinstance(target, QtGui.QLineEdit):
        _key(target, QtCore.Qt.Key_A, "a", QtCore.Qt.ControlModifier)
    for char in text:
        code = ord(char.upper()) if char.isascii() and char.isalnum() else (
            QtCore.Qt.Key_Space if char == " " else QtCore.Qt.Key_unknown)
        _key(target, code, char)
    process()


def _key(target, code, chars="", modifiers=QtCore.Qt.NoModifier):
    """Press and release one key on ``target`` through Qt's dispatch."""
    for kind in (QtCore.QEvent.KeyPress, QtCore.QEvent.KeyRelease):
        QtGui.QApplication.sendEvent(target, QtGui.QKeyEvent(kind, code, modifiers, chars))


def choose_by_keys(combo, text):
    """Pick ``text`` in a (not editable) combo box with Up and Down key presses, as a user
    does from the keyboard (up to the first item, then down to it: Home is not a key every
    Qt's combo box takes); AssertionError when it is not an item."""
    index = combo.findText(text)
    if index < 0:
        raise AssertionError("%r is not an item of the combo box" % text)
    combo.setFocus()
    for code in [QtCore.Qt.Key_Up] * combo.currentIndex() + [QtCore.Qt.Key_Down] * index:
        _key(combo, code)
    process()


def click(widget, button=None):
    """Press and release the left mouse button in the middle of ``widget``, as a user does.

    The events go through Qt's event dispatch (``QApplication.sendEvent``), so the widget
    reacts exactly as to the mouse: a button emits ``pressed``, ``released``, then
    ``clicked(False)``.  A modal dialog the click opens runs inside this call; answer it
    with a :class:`ModalWatchdog`.
    """
    button = QtCore.Qt.LeftButton if button is None else button
    _mouse(widget, QtCore.QPointF(widget.rect().center()), button)
    process()


def _mouse(widget, pos, button, move=False, pause=0.0):
    """Press and release ``button`` at ``pos`` (widget coordinates) through Qt's dispatch,
    after a mouse move there when ``move`` (FreeCAD's 3D view picks what the move
    preselected); ``pause`` s of event processing after each event."""
    steps = [(QtCore.QEvent.MouseMove, QtCore.Qt.NoButton, QtCore.Qt.NoButton)] if move else []
    steps += [(QtCore.QEvent.MouseButtonPress, button, button),
              (QtCore.QEvent.MouseButtonRelease, button, QtCore.Qt.NoButton)]
    for kind, which, buttons in steps:
        event = QtGui.QMouseEvent(kind, pos, widget.mapToGlobal(pos.toPoint()), which, buttons,
                                  QtCore.Qt.NoModifier)
        QtGui.QApplication.sendEvent(widget, event)
        if pause:
            process(pause)


def gl_viewport(view):
    """The OpenGL widget a 3D view draws in (its QGraphicsView's viewport).

    Never ``findChildren(QWidget)`` on FreeCAD's window: PySide then keeps a handle for every
    widget FreeCAD made, FreeCAD deletes them later without PySide knowing, and the dead
    handles came back for new widgets at the same addresses ("Internal C++ object already
    deleted") and crashed FreeCAD at exit in shiboken's BindingManager."""
    if hasattr(view, "graphicsView"):
        return view.graphicsView().viewport()
    found = Gui.getMainWindow().findChildren(QtGui.QOpenGLWidget)
    return next((w for w in found if w.isVisible()), None)


def click_in_view(point, gui_doc=None):
    """Move the mouse onto the 3D point ``point`` (a FreeCAD.Vector) in the active 3D view
    and click it with the left button, as a user picks a face: the Qt mouse events go to the
    view's OpenGL viewport, and FreeCAD's own selection handles them.  Returns what the view
    says is under that pixel (``getObjectInfo``: Object, Component), or None."""
    gui_doc = gui_doc or Gui.ActiveDocument
    view = gui_doc.ActiveView
    x, y = view.getPointOnScreen(point)
    info = view.getObjectInfo((x, y))
    widget = gl_viewport(view)
    width, height = view.getSize()               # device pixels, origin bottom left
    pos = QtCore.QPointF(x * widget.width() / width, widget.height() - y * widget.height() / height)
    _mouse(widget, pos, QtCore.Qt.LeftButton, move=True, pause=0.02)
    return info


def window_shot(path, width=1000):
    """Save FreeCAD's main window as a PNG ``width`` pixels wide (the README's tour): the
    widgets as Qt grabs them, the 3D view as FreeCAD renders it (a widget grab leaves the
    OpenGL area empty under Xvfb).  Returns the path."""
    import tempfile

    window = Gui.getMainWindow()
    process(0.1)
    picture = window.grab()
    view = Gui.ActiveDocument.ActiveView if Gui.ActiveDocument is not None else None
    widget = gl_viewport(view) if view is not None else None
    if widget is not None:
        handle, rendered = tempfile.mkstemp(suffix=".png")
        os.close(handle)
        try:
            view.saveImage(rendered, widget.width(), widget.height(), "Current")
            painter = QtGui.QPainter(picture)
            painter.drawImage(widget.mapTo(window, QtCore.QPoint(0, 0)), QtGui.QImage(rendered))
            painter.end()
        finally:
            os.remove(rendered)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    picture.scaledToWidth(width, QtCore.Qt.SmoothTransformation).save(path, "PNG")
    return path


class ModalWatchdog:
    """Answers modal dialogs: queued answers first, anything unexpected is closed and recorded.

    ``expect(kind, answer)``: the next modal widget must be a ``kind``
    (``"file"``, ``"message"`` or a class name such as ``"QDialog"``);
    ``answer`` is a file path for file dialogs, a ``QMessageBox.StandardButton``
    for message boxes, or a callable that gets the widget (and closes it).
    """

    def __init__(self, interval_ms=100):
        self.queue = []
        self.seen = []          # (kind, text) of every dialog answered
        self.unexpected = []
        self.timer = QtCore.QTimer()
        self.timer.setInterval(interval_ms)
        self.timer.timeout.connect(self.check)
        self.timer.start()

    def stop(self):
        self.timer.stop()

    def expect(self, kind, answer):
        self.queue.append((kind, answer))

    def check(self):
        widget = QtGui.QApplication.activeModalWidget()
        if widget is None or not widget.isVisible():
            return
        kind = "file" if isinstance(widget, QtGui.QFileDialog) else (
            "message" if isinstance(widget, QtGui.QMessageBox) else type(widget).__name__)
        text = widget.text() if isinstance(widget, QtGui.QMessageBox) else widget.windowTitle()
        if self.queue and self.queue[0][0] == kind:
            _, answer = self.queue.pop(0)
            self.seen.append((kind, text))
            if callable(answer):
                answer(widget)
            elif kind == "file":
                line = widget.findChild(QtGui.QLineEdit, "fileNameEdit")
                line.setText(answer)
                widget.accept()
            else:
                button = widget.button(answer)
                if button is not None:
                    button.click()
                else:
                    widget.done(int(answer))
            return
        self.unexpected.append((kind, text))
        widget.reject() if hasattr(widget, "reject") else widget.close()


def report_view_text():
    """Everything the Report view shows so far."""
    mw = Gui.getMainWindow()
    for widget in mw.findChildren(QtGui.QTextEdit):
        if widget.objectName() == "Report view":
            return widget.toPlainText()
    return ""


def image_pixels(path):
    """(h, w, 3) uint8 RGB of an image file."""
    image = QtGui.QImage(path).convertToFormat(QtGui.QImage.Format_RGB32)
    if image.isNull():
        raise AssertionError("cannot read the image %s" % path)
    w, h = image.width(), image.height()
    data = np.frombuffer(image.constBits(), dtype=np.uint8, count=image.bytesPerLine() * h)
    data = data.reshape(h, image.bytesPerLine())[:, :4 * w].reshape(h, w, 4)
    return data[:, :, [2, 1, 0]].copy()         # BGRA in memory -> RGB


def colour_share(pixels, rgb, tolerance=12):
    """Share of pixels within ``tolerance`` (0-255 per channel) of ``rgb`` (0-1 floats)."""
    target = np.array([round(c * 255) for c in rgb[:3]], dtype=np.int16)
    diff = np.abs(pixels.astype(np.int16) - target).max(axis=2)
    return float(np.count_nonzero(diff <= tolerance)) / diff.size


def coin_counts(obj):
    """What the feature's view provider draws: dict(points, unreachable, glyphs)."""
    nodes = obj.ViewObject.Proxy.nodes
    return {"points": nodes.point_count(), "unreachable": nodes.unreachable_count(),
            "glyphs": nodes.glyph_count(), "visible": nodes.visible}


def scene_children(gui_doc=None):
    """Number of children of the active view's scene graph root."""
    gui_doc = gui_doc or Gui.ActiveDocument
    return gui_doc.ActiveView.getSceneGraph().getNumChildren()


def toolbar_actions(name):
    """Texts of the actions of a toolbar, or None when there is no such toolbar."""
    for bar in Gui.getMainWindow().findChildren(QtGui.QToolBar):
        if bar.objectName() == name or bar.windowTitle() == name:
            return [a.text() for a in bar.actions()]
    return None


def console(message):
    FreeCAD.Console.PrintMessage(message)

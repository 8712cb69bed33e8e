"""Give our view providers to patterns and textures made without the GUI.

A document written by FreeCADCmd (a batch run, ``make_pattern`` in a
script) stores no view provider proxy, so when a designer opens it in the
GUI, FreeCAD draws a MicroPattern feature with Part's default view provider:
no point glyphs, no double-click edit.  :func:`install` (called from
InitGui.py at start-up, before any document opens) adds an App document
observer; when a document is opened (or activated), or a script adds a
feature without a view provider, it gives each pattern and texture whose
view object has no proxy of ours the right one, on the next event-loop
turn, once the GUI document has restored its own view objects.
"""

import FreeCAD

#: proxy Type of the App feature -> (module, class) of its view provider.
VIEW_PROVIDERS = {
    "MicroPattern": ("freecad_micropattern.gui.view_provider", "ViewProviderMicroPattern"),
    "MicroPatternTexture": ("freecad_micropattern.gui.texture_viewprovider", "ViewProviderTexture"),
}

_observer = None


def view_provider_class(type_name):
    """Our view provider class for a feature's proxy ``Type`` (``"MicroPattern"``, ...).

    Imported by name, so the task panels that attach a view provider to the
    feature they create do not import the view provider modules (which open
    those panels).
    """
    import importlib

    module, name = VIEW_PROVIDERS[type_name]
    return getattr(importlib.import_module(module), name)


def _attach(cls, vobj):
    """Set a proxy of ``cls`` on a view object FreeCAD has already attached without one.

    FreeCAD calls a Python view provider's ``attach`` only when the proxy is
    set before the view object is attached, so here it is called by hand, and
    the proxy's display mode is added to the view object's list and chosen.
    """
    proxy = cls(vobj)
    if getattr(proxy, "ViewObject", None) is None:
        proxy.attach(vobj)
    modes = list(proxy.getDisplayModes(vobj)) if hasattr(proxy, "getDisplayModes") else []
    if modes and vobj.DisplayMode not in modes:
        enums = list(vobj.getEnumerationsOfProperty("DisplayMode"))
        vobj.DisplayMode = enums + [m for m in modes if m not in enums]
        vobj.DisplayMode = proxy.getDefaultDisplayMode() \
            if hasattr(proxy, "getDefaultDisplayMode") else modes[0]
    return proxy


def adopt(doc):
    """Give every MicroPattern object of ``doc`` our view provider if it lacks one.

    Returns the names of the objects that got one.
    """
    adopted = []
    if doc is None or not FreeCAD.GuiUp:
        return adopted
    for obj in doc.Objects:
        type_name = getattr(getattr(obj, "Proxy", None), "Type", None)
        if type_name not in VIEW_PROVIDERS:
            continue
        vobj = getattr(obj, "ViewObject", None)
        if vobj is None:
            continue
        cls = view_provider_class(type_name)
        if isinstance(getattr(vobj, "Proxy", None), cls):
            continue
        try:
            _attach(cls, vobj)
        except Exception as exc:      # a broken view must not stop the document from opening
            FreeCAD.Console.PrintWarning("MicroPattern: could not attach the view of %s: %s\n"
                                         % (obj.Label, exc))
            continue
        adopted.append(obj.Name)
    if adopted:
        FreeCAD.Console.PrintLog("MicroPattern: view providers given to %s (made without the "
                                 "GUI)\n" % ", ".join(adopted))
    return adopted


_pending = set()


def _adopt_later(name, tries=100):
    _pending.discard(name)
    try:
        doc = FreeCAD.listDocuments().get(name)
        if doc is None:
            return
        if getattr(doc, "Restoring", False) and tries > 0:    # still loading: look again
            _schedule(name, 50, tries - 1)
            return
        adopt(doc)
    except Exception as exc:          # never let an observer raise into FreeCAD
        FreeCAD.Console.PrintWarning("MicroPattern: %s\n" % exc)


def _schedule(name, msec=0, tries=100):
    """Adopt in document ``name`` after ``msec``; at most one check pending a document."""
    from PySide import QtCore

    if name in _pending:
        return
    _pending.add(name)
    QtCore.QTimer.singleShot(msec, lambda: _adopt_later(name, tries))


class _RestoreObserver:
    """App document observer: adopt once the event loop runs again after a document is
    created (opening a file creates it, then restores it) or activated.

    FreeCAD 0.20 does not pass the restore signals to Python observers, so the
    check runs on the next event-loop turn and waits while ``doc.Restoring``.
    """

    def _later(self, doc):
        try:
            _schedule(doc.Name)
        except Exception as exc:
            FreeCAD.Console.PrintWarning("MicroPattern: %s\n" % exc)

    def slotCreatedDocument(self, doc):
        self._later(doc)

    def slotActivateDocument(self, doc):
        self._later(doc)

    def slotCreatedObject(self, obj):              # made by a script without a view provider
        try:
            if obj.TypeId == "Part::FeaturePython":
                self._later(obj.Document)
        except Exception as exc:
            FreeCAD.Console.PrintWarning("MicroPattern: %s\n" % exc)

    def slotFinishRestoreDocument(self, doc):      # FreeCAD versions that pass it on
        self._later(doc)


def install():
    """Register the observer once (idempotent); documents already open are adopted now."""
    global _observer
    if _observer is not None or not FreeCAD.GuiUp:
        return _observer
    _observer = _RestoreObserver()
    FreeCAD.addDocumentObserver(_observer)
    for doc in FreeCAD.listDocuments().values():
        adopt(doc)
    return _observer

"""View provider of the MicroPattern feature: points and normal glyphs in Coin.

``freecad_micropattern.gui.view_provider.ViewProviderMicroPattern`` is
written into every document that holds a pattern: never rename it.

View properties: ``PointColor`` and ``PointSize`` (Part's own, reused),
``UnreachableColor``, ``ShowNormals``, ``NormalColor``, ``NormalWidth`` and
``GlyphLength`` (0: 1.5 × the pitch), ``ColorBy`` (*Uniform*: PointColor; *Spacing*: each
point by its nearest-neighbour distance / pitch on the uniformity map's scale, crowded points
magenta, unreachable ones in UnreachableColor) and ``ShowHoles`` (the samples the Holes
figure counts, drawn black on the faces).  Redrawing is coalesced: a recompute
sets several result properties in a row, and each ``updateData`` only asks
for one redraw at the next turn of the event loop, except ``Count`` (set
last by the feature), which redraws at once.
"""

import FreeCAD
import FreeCADGui as Gui
from PySide import QtCore, QtGui

from ..cad.feature_properties import quantity_value
from . import preferences
from .coin_pattern import PatternNodes
from .edit_view import EditableViewProxy
from .icons import icon_path

#: Result properties whose change means "draw again".
DATA_PROPERTIES = ("Points", "Normals", "UnreachableIndices", "Spacing", "HoleSamples")
STYLE_PROPERTIES = ("PointColor", "PointSize", "UnreachableColor", "NormalColor", "NormalWidth",
                    "ShowNormals", "GlyphLength", "ColorBy", "ShowHoles")
#: What the datums' group label gets while the datums are stale.
STALE = " (stale)"
#: ColorBy's choices.
COLOR_MODES = ["Uniform", "Spacing"]
DISPLAY_MODE = "Pattern"
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP


def _rgb(color):
    return tuple(color[:3])


def selection_colour():
    """FreeCAD's selection colour (Preferences > Display > Colors), RGB 0-1."""
    value = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/View").GetUnsigned(
        "SelectionColor", 0x1CAD1C00)
    return tuple(((value >> shift) & 0xFF) / 255.0 for shift in (24, 16, 8))


class _SelectionWatch:
    """Draws a pattern's points in the selection colour while it is selected (Coin points
    are not Part shapes: FreeCAD does not highlight them by itself).  One observer for all
    patterns, registered with the first one drawn."""

    def __init__(self):
        import weakref

        self.providers = weakref.WeakSet()

    def _update(self, *args):
        try:
            chosen = {(o.Document.Name, o.Name) for o in Gui.Selection.getSelection()}
        except Exception:  # noqa: BLE001 - during shutdown
            return
        colour = selection_colour()
        for vp in list(self.providers):
            try:
                obj = vp.ViewObject.Object
                on = (obj.Document.Name, obj.Name) in chosen
            except (ReferenceError, RuntimeError, AttributeError):
                continue
            if vp.nodes.highlighted() != on:
                vp.nodes.set_highlight(colour if on else None)

    addSelection = removeSelection = setSelection = clearSelection = _update


_WATCH = None


def _watch(vp):
    global _WATCH
    if _WATCH is None:
        _WATCH = _SelectionWatch()
        Gui.Selection.addObserver(_WATCH)
    _WATCH.providers.add(vp)


def add_map_properties(vobj):
    """Add ColorBy and ShowHoles when missing (also to patterns saved before they existed)."""
    props = vobj.PropertiesList
    if "ColorBy" not in props:
        vobj.addProperty("App::PropertyEnumeration", "ColorBy", "Pattern", QT_TRANSLATE_NOOP(
            "App::Property", "Uniform: every point in PointColor; Spacing: each point by its "
                             "nearest-neighbour distance / pitch (blue 0.8, grey 1, red 1.2; "
                             "crowded below 0.9 magenta)"))
        vobj.ColorBy = COLOR_MODES
        vobj.ColorBy = "Uniform"
    if "ShowHoles" not in props:
        vobj.addProperty("App::PropertyBool", "ShowHoles", "Pattern", QT_TRANSLATE_NOOP(
            "App::Property", "draw the holes on the faces: the surface farther than 0.8 pitch "
                             "from every point (black)"))
        vobj.ShowHoles = False


def add_view_properties(vobj):
    """Add the pattern's view properties (defaults from the preferences)."""
    props = vobj.PropertiesList

    def add(type_id, name, doc, value):
        if name not in props:
            vobj.addProperty(type_id, name, "Pattern", doc)
            setattr(vobj, name, value)

    add("App::PropertyColor", "UnreachableColor",
        QT_TRANSLATE_NOOP("App::Property", "colour of the points beyond the maximum A"),
        preferences.get("UnreachableColor"))
    add("App::PropertyColor", "NormalColor",
        QT_TRANSLATE_NOOP("App::Property", "colour of the normal glyphs"),
        preferences.get("NormalColor"))
    add("App::PropertyBool", "ShowNormals",
        QT_TRANSLATE_NOOP("App::Property", "draw a glyph along each point's normal"),
        preferences.get("ShowNormals"))
    add("App::PropertyFloat", "NormalWidth",
        QT_TRANSLATE_NOOP("App::Property", "line width of the normal glyphs (px)"), 1.0)
    add_map_properties(vobj)
    add("App::PropertyLength", "GlyphLength",
        QT_TRANSLATE_NOOP("App::Property", "length of the normal glyphs; 0: 1.5 × the pitch"),
        preferences.get("GlyphLength"))
    # Part's own view properties: added only when missing, set from the preferences always
    for name, type_id, doc in (
            ("PointColor", "App::PropertyColor",
             QT_TRANSLATE_NOOP("App::Property", "colour of the points")),
            ("PointSize", "App::PropertyFloat",
             QT_TRANSLATE_NOOP("App::Property", "size of the points (px)"))):
        if name not in props:
            vobj.addProperty(type_id, name, "Pattern", doc)
    vobj.PointColor = preferences.get("PointColor")
    vobj.PointSize = float(preferences.get("PointSize"))


class ViewProviderMicroPattern(EditableViewProxy):
    """Draws a MicroPattern feature; double-click edits it in the task panel."""

    def __init__(self, vobj):
        vobj.Proxy = self
        add_view_properties(vobj)

    # -- Coin
    def attach(self, vobj):
        self.ViewObject = vobj
        add_map_properties(vobj)
        self.nodes = PatternNodes()
        self._scheduled = False
        self._drawn = None
        self.editing = False
        vobj.addDisplayMode(self.nodes.root, DISPLAY_MODE)
        self._apply_style(vobj)
        _watch(self)
        self.schedule()

    def getDisplayModes(self, vobj):
        return [DISPLAY_MODE]

    def getDefaultDisplayMode(self):
        return DISPLAY_MODE

    def setDisplayMode(self, mode):
        return mode

    def getIcon(self):
        return icon_path("MicroPattern_Feature.svg")

    def updateData(self, obj, prop):
        if not hasattr(self, "nodes"):
            return
        if prop == "DatumsStale":
            QtCore.QTimer.singleShot(0, lambda: self._label_datums(obj))
        if prop == "Count":
            self.redraw()
        elif prop in DATA_PROPERTIES:
            self.schedule()

    def onChanged(self, vobj, prop):
        if not hasattr(self, "nodes"):
            return
        if prop in ("PointColor", "PointSize", "UnreachableColor", "NormalColor", "NormalWidth",
                    "ShowNormals"):
            self._apply_style(vobj)
        elif prop in ("ColorBy", "ShowHoles"):
            self._drawn = None
            self.schedule()
        elif prop == "GlyphLength":
            self.nodes.set_glyph_length(self.glyph_length())

    def _apply_style(self, vobj):
        props = vobj.PropertiesList

        def value(name, default):
            return getattr(vobj, name) if name in props else default

        self.nodes.set_style(
            point_color=_rgb(value("PointColor", preferences.get("PointColor"))),
            normal_color=_rgb(value("NormalColor", preferences.get("NormalColor"))),
            unreachable_color=_rgb(value("UnreachableColor", preferences.get("UnreachableColor"))),
            point_size=value("PointSize", preferences.get("PointSize")),
            line_width=value("NormalWidth", 1.0))
        self.nodes.show_normals(bool(value("ShowNormals", True)))

    def glyph_length(self):
        vobj = self.ViewObject
        length = 0.0
        if "GlyphLength" in vobj.PropertiesList:
            length = float(vobj.GlyphLength.Value)
        if length <= 0.0:
            obj = vobj.Object
            pitch = quantity_value(getattr(obj, "PitchUsed", 0.0))
            if pitch <= 0.0 and hasattr(obj, "Pitch"):
                pitch = float(obj.Pitch.Value)
            length = 1.5 * pitch if pitch > 0 else 1.0
        return length

    def schedule(self):
        """Redraw at the next turn of the event loop (several property changes, one redraw)."""
        if not self._scheduled:
            self._scheduled = True
            QtCore.QTimer.singleShot(0, self._deferred_redraw)

    def _deferred_redraw(self):
        self._scheduled = False
        try:
            self.redraw()
        except (ReferenceError, RuntimeError):
            pass            # the object was deleted before the timer fired

    def redraw(self):
        """Draw the feature's current points and normals now."""
        obj = self.ViewObject.Object
        proxy = getattr(obj, "Proxy", None)
        if proxy is None or not hasattr(proxy, "arrays"):
            return
        arrays = proxy.arrays(obj)
        if arrays is self._drawn:       # a reference, not an id: ids of freed tuples come back
            return
        self._drawn = arrays
        points, normals, reachable = arrays
        self.nodes.set_data(points, normals, reachable, self.glyph_length())
        self._draw_spacing(obj, proxy)

    def _draw_spacing(self, obj, proxy):
        """Colour by spacing and draw the holes, as ColorBy and ShowHoles ask."""
        vobj = self.ViewObject
        props = vobj.PropertiesList
        by_spacing = "ColorBy" in props and vobj.ColorBy == "Spacing"
        spacing = proxy.spacing(obj) if by_spacing and hasattr(proxy, "spacing") else None
        if spacing is not None:
            from ..engine.plot import spacing_colours

            self.nodes.set_colours(spacing_colours(spacing))
        else:
            self.nodes.set_colours(None)
        show = "ShowHoles" in props and bool(vobj.ShowHoles) and hasattr(proxy, "hole_samples")
        self.nodes.set_holes(proxy.hole_samples(obj) if show else [])
        self.nodes.show_holes(show)

    def _label_datums(self, obj):
        """"(stale)" after the label of the datum groups while the datums are stale."""
        try:
            stale = bool(obj.DatumsStale)
            for name in obj.DatumNames:
                o = obj.Document.getObject(name)
                if o is None or o.TypeId != "App::DocumentObjectGroup":
                    continue
                base = o.Label[:-len(STALE)] if o.Label.endswith(STALE) else o.Label
                o.Label = base + STALE if stale else base
        except (ReferenceError, RuntimeError, AttributeError):
            pass            # the pattern or its document went away before the timer fired

    def set_editing(self, editing):
        """Hide the feature's drawing while the task panel previews its new state."""
        self.editing = bool(editing)
        self.nodes.set_visible(not editing)

    # -- editing (double-click and setEdit: EditableViewProxy)
    def setupContextMenu(self, vobj, menu):
        action = QtGui.QAction(QtGui.QIcon(icon_path("MicroPattern_Create.svg")),
                               "Edit pattern", menu)
        action.triggered.connect(lambda: self.doubleClicked(vobj))
        menu.addAction(action)

    def edit_panel(self, vobj):
        # imported here: a document with patterns opens without loading the panel's modules
        from .task_panel import MicroPatternTaskPanel

        return MicroPatternTaskPanel(vobj.Object.Document, obj=vobj.Object)

    def unsetEdit(self, vobj, mode=0):
        if mode != 0:
            return None
        from . import task_panel

        panel = task_panel.active_panel()
        if panel is not None and panel.obj is vobj.Object:
            panel.finish(close=False)
        if Gui.Control.activeDialog():
            Gui.Control.closeDialog()
        return True

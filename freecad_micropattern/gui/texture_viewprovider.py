"""View provider of the MicroPattern Texture feature, with the light preview.

``freecad_micropattern.gui.texture_viewprovider.ViewProviderTexture`` is
written into documents that hold a texture: never rename it.

The textured solid itself is drawn by Part's own view provider.  With the
feature's ``Preview`` on, the solid stays the untextured base and every
feature is drawn as an instanced Coin shape (one shared SoCylinder or
SoCone, one SoTransform per point: a disc of diameter D and the feature's
depth for dimples and holes, a cone for cones), so size and spacing can be
judged before any Boolean runs.  At most :data:`PREVIEW_LIMIT` instances are
drawn (every k-th point beyond that).
"""

import math

import FreeCADGui as Gui

from ..engine.tolerances import DISPLAY_LENGTH_FLOOR
from .edit_view import EditableViewProxy
from .icons import icon_path

#: Instances drawn by the preview at most.
PREVIEW_LIMIT = 20000
PREVIEW_COLOR = (0.93, 0.45, 0.12)

#: Feature properties whose change redraws the preview.
PREVIEW_PROPERTIES = ("Preview", "Feature", "Diameter", "Depth", "Fuse", "Points", "Normals",
                      "Pattern", "Status", "Shape")


def preview_data(obj):
    """``(points (N, 3), normals (N, 3))`` the preview draws, or None."""
    from ..cad.texture_feature import pattern_input

    try:
        points, normals, _, _ = pattern_input(obj)
    except Exception:  # noqa: BLE001 - no pattern yet / broken link: nothing to draw
        return None
    return points, normals


def preview_node(points, normals, feature, diameter, depth, fuse, limit=PREVIEW_LIMIT):
    """An SoSeparator of instanced feature shapes at the points."""
    from pivy import coin

    root = coin.SoSeparator()
    mat = coin.SoMaterial()
    mat.diffuseColor.setValue(*PREVIEW_COLOR)
    mat.transparency.setValue(0.25)
    root.addChild(mat)
    height = max(float(depth), DISPLAY_LENGTH_FLOOR)
    if feature == "cone":
        shape = coin.SoCone()
        shape.bottomRadius.setValue(diameter / 2.0)
        shape.height.setValue(height)
    else:
        shape = coin.SoCylinder()
        shape.radius.setValue(diameter / 2.0)
        shape.height.setValue(height)
    n = len(points)
    step = max(1, int(math.ceil(n / float(limit)))) if limit else 1
    sign = 1.0 if fuse else -1.0
    up = coin.SbVec3f(0.0, 1.0, 0.0)
    for p, nrm in zip(points[::step].tolist(), normals[::step].tolist()):
        sep = coin.SoSeparator()
        tr = coin.SoTransform()
        centre = [p[k] + sign * 0.5 * height * nrm[k] for k in range(3)]
        tr.translation.setValue(*centre)
        # the shapes' axis is +Y; a cone's apex points along -n for a cut
        axis = nrm if (feature != "cone" or fuse) else [-c for c in nrm]
        tr.rotation.setValue(coin.SbRotation(up, coin.SbVec3f(*axis)))
        sep.addChild(tr)
        sep.addChild(shape)
        root.addChild(sep)
    return root


class ViewProviderTexture(EditableViewProxy):
    """Draws a texture feature (Part's drawing plus the optional preview)."""

    def __init__(self, vobj):
        vobj.Proxy = self

    def attach(self, vobj):
        from pivy import coin

        self.ViewObject = vobj
        self.switch = coin.SoSwitch()
        self.switch.whichChild = -1
        vobj.RootNode.addChild(self.switch)

    def getIcon(self):
        return icon_path("MicroPattern_Texture.svg")

    def claimChildren(self):
        obj = self.ViewObject.Object
        return [o for o in (getattr(obj, "Base", None), getattr(obj, "Tool", None)) if o]

    def updateData(self, obj, prop):
        if prop in PREVIEW_PROPERTIES and hasattr(self, "switch"):
            self.redraw_preview(obj)

    def redraw_preview(self, obj=None):
        """Rebuild the preview (or hide it when the feature's Preview is off)."""
        obj = obj or self.ViewObject.Object
        self.switch.removeAllChildren()
        self.switch.whichChild = -1
        if not getattr(obj, "Preview", False):
            return
        data = preview_data(obj)
        if data is None or len(data[0]) == 0:
            return
        node = preview_node(data[0], data[1], obj.Feature, float(obj.Diameter.Value),
                            float(obj.Depth.Value), bool(obj.Fuse))
        self.switch.addChild(node)
        self._show_preview()

    def _show_preview(self):
        """Draw the preview's shapes only while the feature is shown (the switch hangs
        on the root node, which Hide does not switch off)."""
        shown = bool(getattr(self.ViewObject, "Visibility", True))
        self.switch.whichChild = 0 if shown and self.switch.getNumChildren() else -1

    def onChanged(self, vobj, prop):
        if prop == "Visibility" and hasattr(self, "switch"):
            self._show_preview()

    def edit_panel(self, vobj):
        # imported here: a document with textures opens without loading the panel
        from .texture_panel import TexturePanel

        return TexturePanel(obj=vobj.Object)

    def unsetEdit(self, vobj, mode=0):
        if mode != 0:
            return None
        Gui.Control.closeDialog()
        return True

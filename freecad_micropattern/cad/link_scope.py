"""Links that may reach into a PartDesign Body or an App::Part.

FreeCAD checks at every recompute that an object's links stay in their scope.  A plain link
(``App::PropertyLink``, ``App::PropertyLinkSubList``) from an object outside a PartDesign Body
to a feature inside it (the Pad whose face a user clicked in the 3D view) prints "Link(s) to
object(s) 'Pad' go out of the allowed scope 'MicroPattern'. Instead, the linked object(s) reside
within 'Body'" in the Report view at each recompute.  The pattern's faces and the texture's
pattern, base and tool links are therefore *Global* links, the kind FreeCAD's own FEM objects
and the Fasteners workbench use for the same reason; a document saved with the plain kind
(MicroPattern 0.1.0) gets the Global kind when it is opened (:func:`make_global`), its links
kept.
"""

#: The Global kind of each plain link type used by the features.
GLOBAL = {"App::PropertyLink": "App::PropertyLinkGlobal",
          "App::PropertyLinkSubList": "App::PropertyLinkSubListGlobal"}


def make_global(obj, name, type_id):
    """Give ``obj``'s property ``name`` the Global link type ``type_id`` where an older document
    saved it as the plain kind (:data:`GLOBAL`): the same links, group and tooltip.  True when
    it was retyped.  An object that was up to date stays so (its results were computed from
    the same links), so opening an old document does not mark it for a recompute."""
    if name not in obj.PropertiesList or GLOBAL.get(obj.getTypeIdOfProperty(name)) != type_id:
        return False
    touched = "Touched" in obj.State
    value = getattr(obj, name)
    group, doc = obj.getGroupOfProperty(name), obj.getDocumentationOfProperty(name)
    obj.removeProperty(name)
    obj.addProperty(type_id, name, group, doc)
    setattr(obj, name, value)
    if not touched:
        obj.purgeTouched()
    return True

"""Face links of a feature: ``[(obj, ("Face1", ...)), ...]`` to faces in global coordinates.

A MicroPattern feature's ``Faces`` (a ``PropertyLinkSubListGlobal``) is resolved
exactly as the command line resolves faces in an FCStd file: global
placement applied (:func:`global_shape`), ordered by document object and face
number, labelled ``Name.FaceN``.  So the feature and ``python3 -m
freecad_micropattern pattern doc.FCStd --faces Box.Face6,...`` give the same
points.
"""

import re

from ..engine.errors import MicroPatternError
from .freecad_env import import_freecad
from .mesh_input import MESH_SUB, is_mesh_object, merged_input, split_inputs

FreeCAD, Part, Mesh, MeshPart = import_freecad()

_FACE = re.compile(r"^(?:.*\.)?Face(\d+)$")


def global_shape(obj):
    """``obj``'s shape in global coordinates (placements of App::Part containers applied).

    The one rule for the command line (FCStd files), the pattern feature's
    face links and the texture feature's base and tool.
    """
    if obj.isDerivedFrom("App::Link"):
        # the link's own placement is in its shape; a container's (an App::Part, the
        # Assembly that holds the link) is not: a Link in a moved App::Part was patterned
        # where the App::Part's origin is, not where the 3D view shows it
        shape = Part.getShape(obj)
        group = obj.getParentGeoFeatureGroup()
        if group is not None:
            outer = group.getGlobalPlacement()
            if not outer.isIdentity():
                shape.Placement = outer.multiply(shape.Placement)
        return shape
    shape = obj.Shape.copy()
    if hasattr(obj, "getGlobalPlacement") and hasattr(obj, "Placement"):
        parents = obj.getGlobalPlacement().multiply(obj.Placement.inverse())
        if not parents.isIdentity():
            shape.Placement = parents.multiply(shape.Placement)
    return shape


def _object_and_subs(item):
    """``(obj, [sub, ...])`` from ``(obj, ("Face1",))``, ``(obj, "Face1")``, ``obj`` or a
    SelectionObject."""
    if hasattr(item, "Object") and hasattr(item, "SubElementNames"):
        return item.Object, list(item.SubElementNames)
    if isinstance(item, (tuple, list)) and len(item) == 2:
        obj, subs = item
        if isinstance(subs, str):
            subs = [subs]
        return obj, list(subs or [])
    return item, []


def _face_number(sub):
    m = _FACE.match(str(sub))
    return int(m.group(1)) if m else None


def _as_list(faces):
    """The entries of ``faces``: one ``(obj, subs)`` pair or a shape object alone is one entry."""
    if faces is None:
        return []
    if not isinstance(faces, (list, tuple)):
        return [faces]
    names = faces[1] if len(faces) == 2 else None
    if (isinstance(names, str) or (isinstance(names, tuple) and
                                   all(isinstance(n, str) for n in names))) and (
            hasattr(faces[0], "Shape") or is_mesh_object(faces[0])):
        return [faces]
    return faces


def normalise_links(faces):
    """``[(obj, ("Face1", ...)), ...]`` for ``PropertyLinkSubList``.

    faces: ``[(obj, ("Face1", "Face6"))]``, ``[(obj, "Face1")]``, ``[obj]``
    (all its faces) or selection objects.  Several entries of one object are
    merged; the order is the document's object order, then face number (as
    the command line orders them).  Raises :class:`MicroPatternError` for
    anything that is not a face of a shape object.
    """
    merged = {}
    order = []
    for item in _as_list(faces):
        obj, subs = _object_and_subs(item)
        if is_mesh_object(obj):             # a Mesh feature is patterned whole
            key = (obj.Document.Name, obj.Name)
            if key not in merged:
                merged[key] = (obj, {MESH_SUB: None})
                order.append(key)
            continue
        if obj is None or not hasattr(obj, "Shape") or not hasattr(obj, "Document"):
            raise MicroPatternError("%r is not a FreeCAD shape object; pass faces as "
                                    "[(obj, (\"Face1\", ...))]" % (obj,))
        if not subs:
            subs = ["Face%d" % (k + 1) for k in range(len(obj.Shape.Faces))]
        key = (obj.Document.Name, obj.Name)
        if key not in merged:
            merged[key] = (obj, {})
            order.append(key)
        for sub in subs:
            number = _face_number(sub)
            if number is None:
                raise MicroPatternError("%s.%s is not a face: a pattern needs faces (Face1, "
                                        "Face2, ...), not edges or vertices" % (obj.Label, sub))
            merged[key][1][number] = None
    if not merged:
        raise MicroPatternError("no faces selected: select at least one face to pattern")

    def doc_index(key):
        obj = merged[key][0]
        try:
            return obj.Document.Objects.index(obj)
        except ValueError:
            return len(obj.Document.Objects)

    out = []
    for key in sorted(order, key=doc_index):
        obj, numbers = merged[key]
        if MESH_SUB in numbers:
            out.append((obj, (MESH_SUB,)))
            continue
        out.append((obj, tuple("Face%d" % k for k in sorted(numbers))))
    return out


def resolve_faces(links):
    """The faces of a ``Faces`` link list as ``[(label, Part.Face)]`` in global coordinates.

    Mesh features become one :class:`.mesh_input.MeshInput` entry (labelled
    ``Name.Mesh``), patterned as a mesh file is.

    Labels are ``Name.FaceN`` (as the CLI labels FCStd faces).  Raises
    :class:`MicroPatternError` naming the object and face when a link is
    broken (object deleted, face number beyond the shape's faces).
    """
    out = []
    if not links:
        raise MicroPatternError("no faces selected: select at least one face to pattern")
    meshes = []
    for obj, subs in normalise_links(list(links)):
        if is_mesh_object(obj):
            meshes.append(obj)
            continue
        try:
            shape = global_shape(obj)
        except Exception as exc:  # noqa: BLE001 - a broken base feature
            raise MicroPatternError("%s has no valid shape (%s)" % (obj.Label, exc)) from None
        faces = shape.Faces if not shape.isNull() else []
        for sub in subs:
            k = _face_number(sub)
            if k < 1 or k > len(faces):
                raise MicroPatternError("%s has %d face%s: %s does not exist any more; edit the "
                                        "pattern and pick the faces again"
                                        % (obj.Label, len(faces), "" if len(faces) == 1 else "s",
                                           sub))
            out.append(("%s.Face%d" % (obj.Name, k), faces[k - 1]))
    if meshes:
        mesh = merged_input(meshes)
        out.append((",".join(mesh.labels), mesh))
        split_inputs(out)                  # refuses CAD faces and meshes together
    return out


def face_spec(links):
    """The faces as the command line's ``--faces`` text (``Box.Face6,Cylinder.Face1``)."""
    return ",".join("%s.%s" % (obj.Name, sub) for obj, subs in normalise_links(list(links))
                    for sub in subs)

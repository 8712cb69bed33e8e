"""Reading CAD files (STEP, IGES, BREP, FCStd) into shapes.

STEP, IGES and BREP go through ``Part.read`` (OpenCASCADE's readers): it
keeps every face's orientation (checked: the faces of a solid read back from
STEP, IGES and BREP all have outward ``face.normalAt``), and the faces come
in the file's order, so ``Face3`` means the same face as in FreeCAD after
File > Open.  ``Import.insert`` would also read names and colours into a
document, which the pattern does not need.

FCStd documents are opened headless and hidden, the shapes of the shape
features (and links) are copied with their global placement (an App::Part
container's placement applied), and the document is closed again before
returning.
"""

import os
from dataclasses import dataclass, field
from typing import List

from ..engine.errors import CadReadError, MicroPatternError
from .face_links import global_shape
from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Extension -> format name, for the CAD files this module reads.
CAD_FORMATS = {
    ".step": "STEP", ".stp": "STEP",
    ".iges": "IGES", ".igs": "IGES",
    ".brep": "BREP", ".brp": "BREP",
    ".fcstd": "FCStd",
}
MESH_EXTENSIONS = (".stl", ".wrl", ".vrml", ".wrz")
SUPPORTED = ("STEP (.step, .stp), IGES (.iges, .igs), BREP (.brep, .brp), FreeCAD (.FCStd) "
             "and the meshes STL (.stl) and VRML (.wrl, .vrml, .wrz)")

_HOW_TO_FIX = {
    "STEP": "export the part again as STEP (AP203 or AP214) from your CAD program",
    "IGES": "export the part again as IGES from your CAD program",
    "BREP": "write the shape again with FreeCAD (Part > Export > BREP) or OpenCASCADE",
    "FCStd": "open and save it again in FreeCAD 0.20",
}


@dataclass
class ShapeObject:
    """One shape of a CAD file.

    name:  the FreeCAD object name (``Fillet``), or ``""`` for a STEP/IGES/BREP
           file, which holds one shape.
    label: the user-visible label (``Tray``), or ``""``.
    shape: ``Part.Shape`` in global coordinates, mm.
    type_id: FreeCAD type of the object (``Part::Fillet``), or the shape type.
    final: False when another object of the document uses this one (the Box
           below a Fillet); ``all`` picks only the final objects.
    """

    name: str
    label: str
    shape: object
    type_id: str = ""
    final: bool = True

    @property
    def faces(self):
        return self.shape.Faces


@dataclass
class CadModel:
    """The shapes read from one CAD file (``kind`` is STEP, IGES, BREP or FCStd)."""

    path: str
    kind: str
    objects: List[ShapeObject] = field(default_factory=list)

    @property
    def n_faces(self):
        return sum(len(o.faces) for o in self.objects)


def file_kind(path):
    """``"STEP"``, ``"IGES"``, ``"BREP"``, ``"FCStd"``, ``"mesh"``, or None (unknown)."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext in CAD_FORMATS:
        return CAD_FORMATS[ext]
    if ext in MESH_EXTENSIONS:
        return "mesh"
    return None


def check_file(path):
    """Raise :class:`MicroPatternError` unless ``path`` is an existing, non-empty regular file."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise MicroPatternError("%s: file not found; check the path and the spelling" % name)
    if os.path.isdir(name):
        raise MicroPatternError("%s: is a directory, not a CAD file" % name)
    if not os.path.isfile(name):
        raise MicroPatternError("%s: is not a regular file" % name)
    if not os.access(name, os.R_OK):
        raise MicroPatternError("%s: cannot be read (permission denied)" % name)
    if os.path.getsize(name) == 0:
        raise MicroPatternError("%s: file is empty (0 bytes)" % name)


def _head(path, n=4096):
    with open(path, "rb") as handle:
        return handle.read(n)


def _looks_like(kind, head):
    """Cheap content check, so a renamed file gets a clear message instead of OCC noise."""
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if kind == "STEP":
        return text.upper().startswith(b"ISO-10303-21")
    if kind == "BREP":
        return b"CASCADE Topology" in head[:512] or text.startswith(b"DBRep_DrawableShape")
    if kind == "IGES":
        # Fixed 80-column records; column 73 holds the section letter (S, G, D, P, T).
        first = head.split(b"\n", 1)[0].rstrip(b"\r")
        return len(first) >= 73 and first[72:73] in (b"S", b"G")
    if kind == "FCStd":
        return head.startswith(b"PK")      # a zip archive
    return True


def not_readable(path, kind, reason=None):
    text = "%s: is not a readable %s file" % (path, kind)
    if reason:
        text += " (%s)" % reason
    return CadReadError(text + "; " + _HOW_TO_FIX[kind])


def read_shape(path, kind=None):
    """Read a STEP, IGES or BREP file into one ``Part.Shape`` (mm).

    Raises :class:`MicroPatternError` naming the file for a missing file, a
    file that is not of its kind (a text renamed ``.step``) and a file that
    holds no faces.
    """
    name = os.fspath(path)
    kind = kind or file_kind(name)
    check_file(name)
    if not _looks_like(kind, _head(name)):
        raise not_readable(name, kind, "its content does not start like a %s file" % kind)
    try:
        shape = Part.read(name)
    except Exception as exc:  # noqa: BLE001 - OCC raises RuntimeError/OSError/Part.OCCError
        raise not_readable(name, kind, str(exc).strip() or type(exc).__name__) from None
    if shape is None or shape.isNull():
        raise not_readable(name, kind, "OpenCASCADE returned an empty shape")
    if not shape.Faces:
        raise MicroPatternError("%s: holds no faces (only %s); the pattern needs surfaces: "
                                "export the solid or surface bodies, not points or curves"
                                % (name, _content(shape)))
    return shape


def _content(shape):
    parts = []
    for attr, what in (("Edges", "edges"), ("Vertexes", "vertices")):
        n = len(getattr(shape, attr))
        if n:
            parts.append("%d %s" % (n, what))
    return ", ".join(parts) or "nothing"


def _open_document(path):
    """Open an FCStd file headless; returns ``(document, opened_here)``."""
    real = os.path.realpath(path)
    for doc in FreeCAD.listDocuments().values():
        if doc.FileName and os.path.realpath(doc.FileName) == real:
            return doc, False
    try:
        try:
            doc = FreeCAD.openDocument(path, hidden=True)
        except TypeError:               # a FreeCAD without the hidden flag
            doc = FreeCAD.openDocument(path)
    except Exception as exc:  # noqa: BLE001 - FreeCAD raises OSError/RuntimeError
        raise not_readable(path, "FCStd", str(exc).strip()) from None
    return doc, True


def _consumed(obj):
    """True when another shape feature uses ``obj`` (a Box under a Fillet).

    Containers do not count.
    """
    for parent in obj.InList:
        if parent.isDerivedFrom("Part::Feature"):
            return True
    return False


def read_fcstd(path):
    """The shapes of an FCStd document as a list of :class:`ShapeObject`.

    Every object with faces is listed in document order; objects used by
    another shape object (the Box below a Fillet) have ``final = False``, so
    ``all`` can pick what the 3D view shows (see :func:`final_objects`).
    """
    name = os.fspath(path)
    check_file(name)
    if not _looks_like("FCStd", _head(name)):
        raise not_readable(name, "FCStd", "it is not a zip archive")
    doc, opened = _open_document(name)
    try:
        out = []
        for obj in doc.Objects:
            # Shape features and links; containers (App::Part) would repeat their children.
            if not (obj.isDerivedFrom("Part::Feature") or obj.isDerivedFrom("App::Link")):
                continue
            try:
                shape = global_shape(obj)
            except Exception:  # noqa: BLE001 - a broken feature: skip it, as the GUI would
                continue
            if shape.isNull() or not shape.Faces:
                continue
            out.append(ShapeObject(obj.Name, obj.Label, shape, obj.TypeId, not _consumed(obj)))
    finally:
        if opened:
            FreeCAD.closeDocument(doc.Name)
    if not out:
        raise MicroPatternError("%s: the document holds no object with faces; add a solid or "
                                "surface (Part or PartDesign) and save it again" % name)
    return out


def final_objects(model):
    """The objects of a model that no other object consumes (what the 3D view shows)."""
    final = [o for o in model.objects if getattr(o, "final", True)]
    return final or list(model.objects)


def load_cad(path):
    """Read any supported CAD file into a :class:`CadModel`."""
    name = os.fspath(path)
    kind = file_kind(name)
    if kind is None or kind == "mesh":
        if kind == "mesh":
            raise MicroPatternError("%s: is a mesh file, not a CAD file; read it with "
                                    "engine.read_mesh" % name)
        raise MicroPatternError("%s: unknown file type %r; supported are %s"
                                % (name, os.path.splitext(name)[1] or "(no extension)", SUPPORTED))
    if kind == "FCStd":
        return CadModel(name, kind, read_fcstd(name))
    shape = read_shape(name, kind)
    return CadModel(name, kind, [ShapeObject("", "", shape, shape.ShapeType)])

"""The CAD layer: load shapes, pick faces, tessellate, project onto exact faces.

Imports the engine and FreeCAD's App-side modules (FreeCAD, Part, Mesh,
MeshPart), never FreeCADGui, PySide or pivy, so it runs headless in a plain
``/usr/bin/python3`` and in ``freecadcmd``.  Importing this package does not
import FreeCAD yet; the first use of a name below does (see
:func:`freecad_env.import_freecad`, which raises a ``MicroPatternError``
with install advice when FreeCAD is missing).

Public API::

    from freecad_micropattern.cad import pattern_file, pattern_faces, describe_file
    result = pattern_file("part.step", Settings(pitch=0.35), faces="Face3,Face7")
    result.points, result.normals, result.face_labels, result.quality["deviation_max"]
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "import_freecad": "freecad_env",
    "load_cad": "loading",
    "read_shape": "loading",
    "CadModel": "loading",
    "ShapeObject": "loading",
    "select_faces": "faces",
    "tessellate_faces": "tessellate",
    "default_deflection": "tessellate",
    "Tessellation": "tessellate",
    "refine_points": "refine",
    "Refinement": "refine",
    "check_points": "verify",
    "pattern_faces": "run",
    "pattern_file": "run",
    "pattern_mesh": "run",
    "describe_file": "run",
    "CadPatternResult": "run",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)

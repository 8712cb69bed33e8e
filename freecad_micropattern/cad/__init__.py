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

#: {submodule: names it exports}, imported on the first use of a name.
_EXPORTS = {
    "freecad_env": ("import_freecad",),
    "loading": ("load_cad", "read_shape", "CadModel", "ShapeObject"),
    "faces": ("select_faces",),
    "tessellate": ("tessellate_faces", "default_deflection", "Tessellation"),
    "refine": ("refine_points", "Refinement"),
    "verify": ("check_points",),
    "run": ("pattern_faces", "pattern_file", "pattern_mesh", "describe_file", "CadPatternResult"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)

"""Which files the CAD layer reads, and finding it (it needs FreeCAD) when a command runs."""

import os

from freecad_micropattern.engine.errors import MicroPatternError

MESH_EXTENSIONS = (".stl", ".wrl", ".vrml", ".wrz")
CAD_EXTENSIONS = (".step", ".stp", ".iges", ".igs", ".brep", ".brp", ".fcstd")


def load_cad_layer():
    """The CAD layer module, or (None, reason).

    The layer is missing (ImportError), or present without FreeCAD (its
    import then raises MicroPatternError with install advice).  The commands
    call this through the module (``cad_layer.load_cad_layer()``) so that a
    test can replace it and keep FreeCAD out of its process.
    """
    try:
        from freecad_micropattern import cad
        cad.pattern_file, cad.describe_file     # resolves the lazy names: imports FreeCAD
    except (ImportError, AttributeError, MicroPatternError) as exc:
        return None, exc
    return cad, None


def is_cad(path):
    """True for a file the CAD layer reads (STEP, IGES, BREP, FCStd), by its extension."""
    return os.path.splitext(path)[1].lower() in CAD_EXTENSIONS


def is_mesh(path):
    """True for a mesh file (STL, VRML), by its extension."""
    return os.path.splitext(path)[1].lower() in MESH_EXTENSIONS


def cad_unavailable(path, reason):
    """The MicroPatternError for a CAD file when the CAD layer cannot be loaded."""
    ext = os.path.splitext(path)[1].lower().lstrip(".").upper() or "this"
    return MicroPatternError(
        "cannot read %s: %s files need the CAD layer (freecad_micropattern.cad with "
        "FreeCAD), which is not available here (%s); convert the part to STL or "
        "VRML, or run with FreeCAD installed" % (path, ext, reason))

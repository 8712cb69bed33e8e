"""The MicroPattern engine: pure numpy/scipy, never imports FreeCAD.

Public API (scripts depend on it)::

    from freecad_micropattern.engine import read_mesh, pattern, Settings
    mesh = read_mesh("part.stl")
    result = pattern(mesh, Settings(pitch=0.35, method="slicing-chain", direction="x"))
    result.points, result.normals, result.quality

Importing this package (or a light module such as ``engine.errors``) loads
neither numpy's heavier users nor scipy: each public name below is imported
from its module on first use, like the CAD layer's table in ``cad/__init__.py``.
No submodule may share a name with an export here: importing a submodule binds
it on the package and would hide the function of the same name.
"""

from .._lazy import lazy_exports

#: {submodule: names it exports}, imported on the first use of a name.
_EXPORTS = {
    "errors": ("MicroPatternError", "MeshReadError", "SettingsError", "TopologyError"),
    "mesh": ("TriMesh",),
    "patterning": ("PatternResult", "pattern"),
    "settings": ("METHODS", "Settings"),
    "topology": ("Topology", "build_topology"),
    "readers": ("read_mesh",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)

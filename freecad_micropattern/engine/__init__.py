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

_EXPORTS = {
    "MicroPatternError": "errors",
    "MeshReadError": "errors",
    "SettingsError": "errors",
    "TopologyError": "errors",
    "TriMesh": "mesh",
    "PatternResult": "patterning",
    "pattern": "patterning",
    "METHODS": "settings",
    "Settings": "settings",
    "Topology": "topology",
    "build_topology": "topology",
    "read_mesh": "readers",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)

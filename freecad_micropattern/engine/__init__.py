"""The MicroPattern engine: pure numpy/scipy, never imports FreeCAD.

Public API (scripts depend on it)::

    from freecad_micropattern.engine import read_mesh, pattern, Settings
    mesh = read_mesh("part.stl")
    result = pattern(mesh, Settings(pitch=0.35, method="slicing-chain", direction="x"))
    result.points, result.normals, result.quality
"""

from .errors import MeshReadError, MicroPatternError, SettingsError, TopologyError
from .mesh import TriMesh
from .pattern import PatternResult, pattern
from .settings import METHODS, Settings
from .topology import Topology, build_topology


def read_mesh(path):
    """Read an STL (ASCII or binary) or VRML 1.0/2.0 file into a :class:`TriMesh`."""
    from .readers import read_mesh as _read

    return _read(path)


__all__ = ["read_mesh", "pattern", "Settings", "PatternResult", "TriMesh", "Topology",
           "build_topology", "METHODS", "MicroPatternError", "MeshReadError",
           "SettingsError", "TopologyError"]

"""Texturing solids: a feature (dimple, hole, cone, bump, user tool) at every pattern point.

Public API (``freecad_micropattern.cad.texture``)::

    from freecad_micropattern.cad.texture import TextureSpec, texture_solid
    spec = TextureSpec(feature="sphere", diameter=0.1, depth=0.01)
    result = texture_solid(solid, points, normals, spec)   # points, normals: (N, 3) mm
    result.shape, result.report["volume"]

The modules, one idea each: :mod:`.spec` (what to make), :mod:`.errors`,
:mod:`.tools` (tool solids, rim equations, volumes), :mod:`.surface` (where
the features sit: faces, (u, v), rims), :mod:`.classify` (direct build or
Boolean), :mod:`.build` (the geometry of tiles, direct faces and Booleans),
:mod:`.construct` (the build phases), :mod:`.checks` (report and volume
check), :mod:`.solid` (``texture_solid``), :mod:`.files` (the command line's
``texture``) and :mod:`.feature` (the parametric Texture feature).

Importing this package imports neither FreeCAD nor a submodule; the first
use of a name below does (the names are looked up lazily, as in
:mod:`freecad_micropattern.cad`).
"""

from ..._lazy import lazy_exports

_EXPORTS = {
    "TextureError": "errors",
    "TextureCancelled": "errors",
    "TextureCheckError": "errors",
    "TextureSpec": "spec",
    "KINDS": "spec",
    "STRATEGIES": "spec",
    "pitch_for": "spec",
    "TextureResult": "solid",
    "texture_solid": "solid",
    "one_solid": "solid",
    "face_index": "solid",
    "texture_file": "files",
    "texture_command": "files",
    "load_tool": "files",
    "export_step": "files",
    "step_roundtrip": "files",
    "find_solid": "files",
    "parse_feature": "files",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)

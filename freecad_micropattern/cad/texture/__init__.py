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

#: {submodule: names it exports}, imported on the first use of a name.
_EXPORTS = {
    "errors": ("TextureError", "TextureCancelled", "TextureCheckError"),
    "spec": ("TextureSpec", "KINDS", "STRATEGIES", "pitch_for"),
    "solid": ("TextureResult", "texture_solid", "one_solid", "face_index"),
    "files": ("texture_file", "texture_command", "load_tool", "export_step", "step_roundtrip",
              "find_solid", "parse_feature"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)

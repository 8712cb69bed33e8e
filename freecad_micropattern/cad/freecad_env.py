"""Making FreeCAD's compiled modules importable from a plain ``/usr/bin/python3``.

Inside ``freecadcmd`` or the GUI, ``FreeCAD`` is already in ``sys.modules``
and is used as it is.  From a plain interpreter the folder holding
``FreeCAD.so`` must be put on ``sys.path`` first, and ``FreeCAD`` must be
imported before ``Part``/``Mesh``/``MeshPart``: importing ``Part`` first
kills the interpreter with a segmentation fault (docs/freecad-notes.md).
"""

import glob
import importlib
import os
import sys

from ..engine.errors import MicroPatternError

#: Folders tried, in order, after the ``FREECAD_LIB`` environment variable.
DEFAULT_LIB_DIRS = ("/usr/lib/freecad-python3/lib", "/usr/lib/freecad/lib")

NOT_FOUND = ("FreeCAD is not installed or not found: install Debian's freecad package "
             "(apt-get install freecad) or set FREECAD_LIB to the folder holding FreeCAD.so")

_MODULES = ("FreeCAD", "Part", "Mesh", "MeshPart")


def candidate_lib_dirs():
    """Folders that may hold ``FreeCAD.so``: ``$FREECAD_LIB`` first, then the Debian ones."""
    out = []
    env = os.environ.get("FREECAD_LIB", "").strip()
    if env:
        out.extend(p for p in env.split(os.pathsep) if p)
    out.extend(DEFAULT_LIB_DIRS)
    return out


def _holds_freecad(folder):
    return bool(glob.glob(os.path.join(folder, "FreeCAD*.so")))


def import_freecad():
    """Import FreeCAD, Part, Mesh and MeshPart (in that order) and return them.

    Returns the tuple ``(FreeCAD, Part, Mesh, MeshPart)`` of modules.  Raises
    :class:`MicroPatternError` with install advice when FreeCAD cannot be found.
    """
    if "FreeCAD" not in sys.modules:
        for folder in candidate_lib_dirs():
            if os.path.isdir(folder) and _holds_freecad(folder) and folder not in sys.path:
                sys.path.append(folder)
        try:
            importlib.import_module("FreeCAD")
        except ImportError as exc:
            raise MicroPatternError("%s (%s)" % (NOT_FOUND, exc)) from None
    mods = []
    for name in _MODULES:
        try:
            mods.append(importlib.import_module(name))
        except ImportError as exc:
            raise MicroPatternError("FreeCAD was found but its %s module cannot be imported (%s); "
                                    "reinstall Debian's freecad package" % (name, exc)) from None
    return tuple(mods)


def QT_TRANSLATE_NOOP(context, text):  # noqa: N802 - the name Qt's lupdate looks for
    """Mark ``text`` for translation in ``context`` and return it unchanged.

    FreeCAD's ``FreeCAD.Qt.QT_TRANSLATE_NOOP`` does the same; this one needs
    no FreeCAD, so property tables can be built before it is imported.  Pass
    string literals only, so lupdate can extract them.
    """
    return text

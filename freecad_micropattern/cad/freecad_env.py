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


#: FreeCAD's Python-only folders (under its resource directory) that its compiled modules
#: import from: ``Mod/Part`` (1.0's ``Part.makeCompound`` imports ``PartEnums``), ``Mod/CAM``
#: (1.0's ``Path`` is a Python package there, over the compiled ``PathApp``; ``Path::Feature``
#: imports it) and ``Ext`` (FreeCAD's ``PySide`` shim, which that package imports).  Those
#: that exist are appended after the compiled modules' folder, as freecadcmd has them.
PYTHON_FOLDERS = (("Mod", "Part"), ("Mod", "CAM"), ("Ext",))


def add_python_folders(app):
    """Put FreeCAD's Python-only folders that exist on ``sys.path`` (docs/freecad-notes.md)."""
    try:
        base = app.getResourceDir()
    except Exception:  # noqa: BLE001 - an unusual build: nothing to add
        return
    for parts in PYTHON_FOLDERS:
        folder = os.path.join(base, *parts)
        if os.path.isdir(folder) and folder not in sys.path:
            sys.path.append(folder)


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
        app = importlib.import_module("FreeCAD")
    except ImportError as exc:
        raise MicroPatternError("%s (%s)" % (NOT_FOUND, exc)) from None
    add_python_folders(app)       # also when someone imported FreeCAD before us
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

"""The MicroPattern workbench: commands, task panel, view provider, preferences.

This package is the only place that imports FreeCADGui, PySide and pivy;
the App side (``cad.feature``) works without it.  Module and class names
stored in documents: ``freecad_micropattern.gui.view_provider.ViewProviderMicroPattern``
(never rename it).

Modules::

    commands       MicroPattern_Create, _ExportCSV, _ExportGCode, _CreateDatums
    task_panel     the Create / Edit pattern task panel (live preview in a worker thread)
    view_provider  Coin drawing of a MicroPattern feature
    coin_pattern   the Coin nodes of points and normal glyphs (feature and preview)
    preferences    Edit > Preferences > MicroPattern and the defaults it stores
    restore        our view providers for documents made without the GUI (FreeCADCmd)
    datums         points as datum points and lines
    exporting      file dialogs and messages of the export commands
    testing        helpers of the GUI test suite (TestMicroPatternGui)
"""

import os

import freecad_micropattern

#: The addon folder (holds InitGui.py and resources/).
ADDON_DIR = os.path.dirname(os.path.dirname(os.path.abspath(freecad_micropattern.__file__)))
ICON_DIR = os.path.join(ADDON_DIR, "resources", "icons")


def icon_path(name):
    """Absolute path of an icon in resources/icons (``"MicroPattern_Create.svg"``)."""
    return os.path.join(ICON_DIR, name)

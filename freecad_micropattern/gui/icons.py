"""Where the workbench's icons are (a leaf module: imports nothing of the package).

The addon folder is found from this file's own place
(``<addon>/freecad_micropattern/gui/icons.py``), so no GUI module has to
import the package root for its ``__file__``.
"""

import os

#: The addon folder (holds InitGui.py and resources/).
ADDON_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ICON_DIR = os.path.join(ADDON_DIR, "resources", "icons")


def icon_path(name):
    """Absolute path of an icon in resources/icons (``"MicroPattern_Create.svg"``)."""
    return os.path.join(ICON_DIR, name)

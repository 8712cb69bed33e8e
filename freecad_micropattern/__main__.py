"""``python3 -m freecad_micropattern ...``: the headless command line (the :mod:`.cli` package).

Also works as ``python3 /path/to/freecad_micropattern ...`` (for example from
FreeCAD's Mod folder), where the package is not on ``sys.path`` yet.
"""

import os
import sys

if not __package__:
    # Run as a folder: sys.path[0] is this package's own folder, whose module
    # names must not shadow others; the folder above makes the package importable.
    _here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _here]
    sys.path.insert(0, os.path.dirname(_here))

from freecad_micropattern.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())

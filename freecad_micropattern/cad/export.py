"""Machine output of a pattern: compatibility names for the CLI, the feature and the GUI.

Nothing here needs FreeCAD: the functions live in the engine,
:mod:`freecad_micropattern.engine.machine_export` (one machine path: the
``thesis`` profile through ``engine.machine.solve``).  This module re-exports
them so ``cli.py``, ``cad/feature.py`` and the GUI keep working until they call
the engine directly; ``machine_profile`` and ``solve_machine`` keep their old
shapes (an object with ``convention()``, and a ``(profile, solution)`` pair).
"""

from ..engine import machine
from ..engine import machine_export
from ..engine.machine_export import (DEFAULT_PROFILE, EXCLUDED_LISTED,
                                     MachineOutput, excluded_report, gcode_module,
                                     machine_output, profile_names, thesis_convention,
                                     thesis_profile, write_gcode, write_machine_csv)


#: Re-exported for the callers of this module (``export.machine`` is cad/feature.py's).
__all__ = ["DEFAULT_PROFILE", "EXCLUDED_LISTED", "MachineOutput", "excluded_report",
           "gcode_module", "machine", "machine_output", "machine_profile", "profile_names",
           "solve_machine", "thesis_convention", "thesis_profile", "write_gcode",
           "write_machine_csv"]


class _ThesisEntry:
    """The thesis machine of a run as the old ``machine.Profile``: only ``convention()``."""

    def __init__(self, max_tilt, signs, offset):
        self.max_tilt, self.signs, self.offset = max_tilt, signs, offset

    def convention(self):
        return thesis_convention(self.max_tilt, self.signs, self.offset)


def machine_profile(max_tilt=None, signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0)):
    """An object whose ``convention()`` is :func:`thesis_convention` of these values."""
    thesis_profile(signs, offset)           # the same checks as before
    return _ThesisEntry(max_tilt, signs, offset)


def solve_machine(points, normals, max_tilt=None, signs=(1.0, 1.0, 1.0),
                  offset=(0.0, 0.0, 0.0)):
    """``(machine_profile(...), engine.machine_export.solve_machine(...))``."""
    return (machine_profile(max_tilt, signs, offset),
            machine_export.solve_machine(points, normals, max_tilt, signs, offset))

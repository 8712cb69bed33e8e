"""The command line that patterns the same faces as a MicroPattern feature (tests, benchmarks).

``command_line(obj, "part.FCStd", "out.csv")`` gives the arguments of
``python3 -m freecad_micropattern`` that produce the feature's CSV from its
saved document: FreeCAD's own suites (``TestMicroPattern*.py``) run it to
compare the workbench's export with the command line's.  Not part of the
shipped package; import it as ``tools.feature_cli`` with the repository on
``sys.path`` (FreeCAD puts ``Mod/MicroPattern`` there).
"""

import dataclasses

from freecad_micropattern.cli.arguments import GCODE_FLAG
from freecad_micropattern.engine import machine_export
from freecad_micropattern.cad.gcode_properties import program_of
from freecad_micropattern.cad.face_links import face_spec
from freecad_micropattern.cad.feature_properties import (SETTING_PROPERTIES, machine_values,
                                                         settings_values)
from freecad_micropattern.engine.settings import FIELDS


def command_line(obj, input_path="part.FCStd", out=None, gcode=None):
    """The command line that patterns the same faces with the same settings.

    Returns a list of arguments for ``python3 -m freecad_micropattern``
    (``pattern INPUT --faces ... --pitch=0.35 ...``): the same CSV as the
    feature's export when INPUT is the saved document; with ``gcode`` (a path)
    also ``--gcode`` and the feature's G-code properties as flags, the same program
    as the feature's G-code export.
    """
    args = ["pattern", str(input_path), "--faces", face_spec(obj.Faces)]
    values = settings_values(obj)
    for p in SETTING_PROPERTIES:
        value = values.get(p.field)
        f = FIELDS[p.field]
        default = None if f.default is dataclasses.MISSING else f.default
        if value is None or value == default:
            continue
        flag = (f.metadata or {}).get("cli") or "--" + p.field.replace("_", "-")
        if p.kind is bool:
            if value:
                args.append(flag)
            continue
        args.append("%s=%s" % (flag, repr(value) if p.kind is float else value))
    m = machine_values(obj)
    if m["profile"] != machine_export.DEFAULT_PROFILE:
        args.append("--machine=%s" % m["profile"])
    if tuple(m["signs"]) != (1.0, 1.0, 1.0):
        args.append("--signs=%s" % ",".join(repr(float(c)) for c in m["signs"]))
    if tuple(m["offset"]) != (0.0, 0.0, 0.0):
        args.append("--offset=%s" % ",".join(repr(float(c)) for c in m["offset"]))
    if not m["header"]:
        args.append("--no-header")
    if out:
        args += ["--out", str(out)]
    if gcode:
        args += ["--gcode", str(gcode)] + gcode_flags(program_of(obj))
    return args


def gcode_flags(program):
    """The command line's flags of a G-code program dict (:mod:`cad.gcode_properties`)."""
    flags = ["--order=%s" % program["order"], "--tolerance=%r" % float(program["tolerance"])]
    for option, value in sorted(program["gcode_options"].items()):
        flags.append("%s=%s" % (GCODE_FLAG[option], repr(value) if isinstance(value, float)
                                else value))
    return flags

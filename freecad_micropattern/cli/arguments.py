"""Argument builders shared by the subcommands, and the argparse types they use.

The pattern options are generated from :data:`engine.settings.FIELDS`, so
each parameter (unit, help, choices) is defined once, for the command line,
the feature's properties and the panel.
"""

import argparse
import dataclasses
import os
import typing

from freecad_micropattern.engine.settings import FIELDS
from freecad_micropattern.engine import gcode

_LENGTH_UNITS = {"mm": 1.0, "um": 1e-3, "µm": 1e-3, "μm": 1e-3, "cm": 10.0, "m": 1000.0}
_ANGLE_UNITS = {"deg": 1.0, "°": 1.0}

#: Options whose value may start with '-' (a direction such as -1,0,0 or -x).
_SIGNED_OPTIONS = ("--direction", "--cut-direction", "--signs", "--offset")


# ---------------------------------------------------------------- argument types

def quantity(unit):
    """argparse type: a number, optionally with a unit ("0.35", "350um", "55deg")."""
    table = _LENGTH_UNITS if unit == "mm" else _ANGLE_UNITS if unit == "deg" else {}

    def parse(text):
        raw = text.strip()
        for suffix in sorted(table, key=len, reverse=True):
            if raw.lower().endswith(suffix.lower()) and len(raw) > len(suffix):
                try:
                    return float(raw[:-len(suffix)].strip()) * table[suffix]
                except ValueError:
                    break
        try:
            return float(raw)
        except ValueError:
            example = {"mm": "0.35 or 350um", "deg": "55"}.get(unit, "1.5")
            raise argparse.ArgumentTypeError(
                "expected a number%s (e.g. %s), got %r"
                % (" in " + unit if unit else "", example, text)) from None

    parse.__name__ = "number in %s" % unit if unit else "number"
    return parse


def triple(kind):
    """argparse type: three comma-separated numbers."""

    def parse(text):
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != 3:
            raise argparse.ArgumentTypeError("expected three numbers %s, got %r" % (kind, text))
        return values

    parse.__name__ = "three numbers"
    return parse


def join_signed_values(argv):
    """``--direction -1,0,0`` -> ``--direction=-1,0,0``.

    argparse would take a value starting with '-' (-1,0,0 or -x) for an option.
    """
    out = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if (arg in _SIGNED_OPTIONS and nxt is not None and nxt.startswith("-")
                and len(nxt) > 1 and (nxt[1].isdigit() or nxt[1] == "." or nxt[1:] in "xyz")):
            out.append(arg + "=" + nxt)
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


# ---------------------------------------------------------------- settings options

def _field_kind(f):
    t = f.type
    if t is bool:
        return bool
    if t is int:
        return int
    if t is float or float in typing.get_args(t):
        return float
    return str


def _settings_option(name, f):
    """(flag, argparse kwargs) of one :class:`Settings` field."""
    meta = f.metadata or {}
    unit = meta.get("unit")
    text = meta.get("help") or name
    required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    kwargs = {"dest": name, "default": argparse.SUPPRESS}
    kind = _field_kind(f)
    if kind is bool:
        kwargs["action"] = "store_true"
    else:
        if kind is float:
            kwargs["type"] = quantity(unit)
        elif kind is int:
            kwargs["type"] = int
        if meta.get("choices"):
            kwargs["choices"] = list(meta["choices"])
            kwargs["metavar"] = "{%s}" % ",".join(meta["choices"])
        else:
            kwargs["metavar"] = {"mm": "MM", "deg": "DEG"}.get(unit, "N" if kind is int else
                                                               "VALUE")
    if unit:
        text += " [%s]" % unit
    if name == "direction" or name == "cut_direction":
        text += "; write --%s=-1,0,0 for a value starting with '-'" % name.replace("_", "-")
    if required:
        kwargs["required"] = True
        text += " (required)"
    elif kind is not bool and "default" not in text:
        default = f.default
        text += " (default: %s)" % ("none" if default is None else default)
    kwargs["help"] = text.replace("%", "%%")
    return meta.get("cli") or "--" + name.replace("_", "-"), kwargs


def add_settings_arguments(parser):
    """Add one option per :class:`Settings` field (from its metadata).

    Options that are not given are absent from the namespace (SUPPRESS), so
    Settings' own defaults apply.  Returns the list of field names added.
    """
    group = parser.add_argument_group("pattern settings")
    names = []
    for name, f in FIELDS.items():
        flag, kwargs = _settings_option(name, f)
        group.add_argument(flag, **kwargs)
        names.append(name)
    return names


def add_input_arguments(parser, input_help, faces_help):
    """INPUT, ``--faces`` and the settings options (``pattern`` and ``texture``)."""
    parser.add_argument("input", metavar="INPUT", help=input_help)
    parser.add_argument("--faces", default="all", metavar="SPEC", help=faces_help)
    return add_settings_arguments(parser)


def settings_values_of(args):
    """The settings given on the command line: {field name: value} (absent ones left out)."""
    return {name: getattr(args, name) for name in FIELDS if hasattr(args, name)}


def common_parser():
    """The options of every subcommand (--quiet, --debug), as a parent parser."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true",
                        help="no progress on stderr and no summary on stdout")
    common.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error")
    return common


# ---------------------------------------------------------------- machine options

#: G-code options of the pattern command: (flag, GcodeOptions field, argparse kwargs).
_GCODE_FLAGS = (
    ("--dialect", "dialect", {"choices": list(gcode.DIALECTS)}),
    ("--cycle", "cycle", {"choices": list(gcode.CYCLES)}),
    ("--drill-depth", "depth", {"type": quantity("mm"), "metavar": "MM"}),
    ("--clearance", "clearance", {"type": quantity("mm"), "metavar": "MM"}),
    ("--feed", "feed", {"type": float, "metavar": "MM/MIN"}),
    ("--dwell", "dwell", {"type": float, "metavar": "S"}),
    ("--peck", "peck", {"type": quantity("mm"), "metavar": "MM"}),
    ("--tool", "tool", {"type": int, "metavar": "N"}),
    ("--spindle", "spindle", {"type": float, "metavar": "RPM"}),
    ("--laser-output", "laser_output", {"type": int, "metavar": "N"}),
    ("--laser-mode", "laser_mode", {"choices": list(gcode.LASER_MODES)}),
)
#: The flag of each G-code option (``tools/feature_cli`` writes a feature's as flags).
GCODE_FLAG = {dest: flag for flag, dest, _ in _GCODE_FLAGS}


def add_machine_arguments(parser, group):
    """--machine, --order, --tolerance, --extended, --gcode and the G-code options."""
    group.add_argument("--machine", metavar="PROFILE|FILE", default=None,
                       help="machine profile: a built-in (thesis, linuxcnc-xyzac-trt, "
                            "linuxcnc-xyzbc-trt, head-bc) or a .json/.toml file "
                            "(default: thesis)")
    group.add_argument("--order", choices=["none", "zigzag", "optimise"], default=None,
                       help=gcode.ORDER_HELP + " (default: optimise with --gcode, else none)")
    group.add_argument("--tolerance", type=quantity("deg"), default=None, metavar="DEG",
                       help=gcode.TOLERANCE_HELP)
    group.add_argument("--extended", action="store_true",
                       help="add CSV columns after the 11 thesis columns: order, point, "
                            "branch, ISO angles")
    gc = parser.add_argument_group("G-code (with --gcode)")
    gc.add_argument("--gcode", metavar="FILE.ngc", default=None,
                    help="write a program for the machine profile (mm, degrees)")
    for flag, dest, kwargs in _GCODE_FLAGS:
        gc.add_argument(flag, dest="gcode_" + dest, default=None, help=gcode.OPTION_HELP[dest],
                        **kwargs)


def machine_options_of(args):
    """The machine options of parsed arguments (a dict for prepare_job)."""
    gopts = {dest: getattr(args, "gcode_" + dest) for _, dest, _ in _GCODE_FLAGS
             if getattr(args, "gcode_" + dest, None) is not None}
    gcode = getattr(args, "gcode", None)
    return {"machine": getattr(args, "machine", None), "order": getattr(args, "order", None),
            "tolerance": getattr(args, "tolerance", None),
            "extended": bool(getattr(args, "extended", False)),
            "gcode": os.path.abspath(gcode) if gcode else None, "gcode_options": gopts}

"""MicroPattern post-processor for FreeCAD's Path workbench (``*_post.py`` form).

Turns the Path objects made by :func:`freecad_micropattern.cad.path.make_path`
(or any Path object, with ``--machine``) into a LinuxCNC program::

    import micropattern_post
    micropattern_post.export([obj], "/path/to/part.ngc", "")

Unlike FreeCAD's ``linuxcnc_post`` it writes rotary words as angles in degrees
(never scaled as lengths), maps the Path's physical axis letters (A about X,
B about Y, C about Z, table sense - what FreeCAD's preview assumes) back to the
machine profile's own letters and rotary sense, keeps canned-cycle P/Q words,
and converts feeds from FreeCAD's mm/s to mm/min.  Units are always mm (G21).

To offer it in FreeCAD's post-processor list, copy or link this file into
FreeCAD's macro folder.

Arguments (argstring): ``--machine NAME|FILE`` (the profile, when the object has
no MachineProfile property), ``--no-header`` (leave out comment lines),
``--precision N`` (decimals, default 4).
"""

import argparse
import json
import shlex

TOOLTIP = ("MicroPattern post-processor: LinuxCNC program for 5-axis machine profiles "
           "(angles in degrees, the profile's rotary letters and sense, canned cycles kept)")

parser = argparse.ArgumentParser(prog="micropattern", add_help=False)
parser.add_argument("--machine", default=None, help="machine profile name or file")
parser.add_argument("--no-header", action="store_true", help="leave out comment lines")
parser.add_argument("--precision", type=int, default=4, help="decimals (default 4)")
TOOLTIP_ARGS = parser.format_help()

#: Word order of an output line.
_ORDER = ("X", "Y", "Z", "A", "B", "C", "U", "V", "W", "I", "J", "K", "R", "Q", "P", "L",
          "H", "T", "S", "D", "E", "F")
_INTEGER = ("T", "H", "D", "L", "E")


def _profile_of(obj, args):
    from freecad_micropattern.engine.profiles import load_profile, profile_from_dict

    if args.machine:
        return load_profile(args.machine)
    text = getattr(obj, "MachineProfile", "") or ""
    if text:
        return profile_from_dict(json.loads(text))
    return load_profile("thesis")


def _number(value, decimals):
    text = "%.*f" % (decimals, value)
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def command_line(cmd, profile, decimals=4):
    """One output line of a Path.Command for ``profile`` (None for a dropped comment)."""
    name = cmd.Name
    if name.startswith("("):
        return name
    params = dict(cmd.Parameters)
    # physical letters (table sense) -> the profile's letters and sense
    tilt_phys = "A" if profile.tilt_axis == "x" else "B"
    s = profile.sense_sign
    words = {}
    for key, value in params.items():
        if key == tilt_phys:
            words[profile.tilt_letter] = s * value
        elif key == "C":
            words[profile.rot_letter] = s * value
        elif key == "F":
            words["F"] = value * 60.0
        else:
            words[key] = value
    parts = []
    if name in ("M6", "M06") and "T" in words:
        parts.append("T%d" % int(round(words.pop("T"))))
    if name in ("M3", "M03", "M4", "M04") and "S" in words:
        parts.append("S" + _number(words.pop("S"), 1))
    parts.append(name)
    for key in _ORDER:
        if key not in words:
            continue
        value = words.pop(key)
        if key in _INTEGER:
            parts.append("%s%d" % (key, int(round(value))))
        elif key == "F" or (key == "P" and name in ("G4", "G04", "G82")):
            parts.append(key + _number(value, 3))
        else:
            parts.append(key + _number(value, decimals))
    for key in sorted(words):
        parts.append(key + _number(words[key], decimals))
    return " ".join(parts)


def _commands(obj):
    if hasattr(obj, "Group"):
        out = []
        for child in obj.Group:
            out.extend(_commands(child))
        return out
    if not hasattr(obj, "Path"):
        return []
    return [(obj, c) for c in obj.Path.Commands]


def export(objectslist, filename, argstring):
    """Write the program of ``objectslist`` to ``filename`` ("-" = do not write);
    returns the program text (None for bad arguments or objects without a Path)."""
    try:
        args = parser.parse_args(shlex.split(argstring or ""))
    except SystemExit:
        return None
    for obj in objectslist:
        if not hasattr(obj, "Path") and not hasattr(obj, "Group"):
            print("the object %s is not a path" % getattr(obj, "Name", obj))
            return None
    lines = []
    metric = False
    for obj in objectslist:
        profile = _profile_of(obj, args)
        for owner, cmd in _commands(obj):
            if cmd.Name.startswith("("):
                if args.no_header:
                    continue
            elif not metric:
                # Units are always mm, first.  FreeCAD keeps G20/G21 as the path's unit
                # setting, not as a command, once a document is saved and opened again.
                lines.append("G21")
                metric = True
            if cmd.Name in ("G21", "G20"):
                continue
            lines.append(command_line(cmd, profile, args.precision))
    text = "\n".join(lines) + "\n"
    if filename != "-":
        from freecad_micropattern.engine.writers import atomic_write

        atomic_write(filename, lambda handle: handle.write(text), mode="w")
    return text

"""The pattern as a FreeCAD Path object, and back to G-code through our post-processor.

``make_path(doc, plan, options)`` adds a ``Path::Feature`` whose ``Path`` holds the
pre-computed 3+2 program of :mod:`..engine.gcode` as ``Path.Command`` objects, with
``Path.Center`` = the profile's pivot.  FreeCAD's Path preview un-rotates A/B/C
moves about ``Path.Center`` in the table sense (``Rotation(-C, -B, -A)``, see
``PathSegmentWalker``), so the commands carry the *physical* table angles under
the letters of their physical axes (A about X, B about Y, C about Z): the preview
then shows every hole at its true CAD position.  (Exactly so when the profile has
no tilt-axis offset, axis signs +1 and no offset; the preview knows one centre
only.)  Feed rates are stored in mm/s, FreeCAD's internal unit.

The object also records the profile (``MachineProfile``, JSON) and the G-code
options (``GcodeOptions``, JSON); :mod:`freecad_micropattern.micropattern_post`
turns the commands back into the profile's letters and sense.  Head machines are
not supported here (the preview models rotary tables only): use the CLI's
``--gcode`` with a TCP dialect.
"""

import dataclasses
import json
import re

from ..engine import gcode
from ..engine.errors import MicroPatternError
from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()
import Path  # noqa: E402  (after FreeCAD)

_TOKEN = re.compile(r"([A-Z])([-+]?[0-9]*\.?[0-9]+)")
_CYCLES = ("G81", "G82", "G83")


def physical_letters(profile):
    """(tilt letter, rot letter) by physical axis: A/B for a tilt about X/Y, C about Z."""
    return ("A" if profile.tilt_axis == "x" else "B"), "C"


def line_to_commands(line, profile, cycle_state):
    """Path.Command objects of one program line.

    Rotary words become physical table angles (letters by axis); F becomes mm/s;
    a canned-cycle continuation line ("X.. Y.. Z.. R..") becomes a full cycle command
    with the cycle's P/Q/F.  cycle_state: dict carried between lines.
    """
    text = line.strip()
    if not text:
        return []
    if text.startswith("("):
        return [Path.Command(text)]
    tl, rl = profile.tilt_letter, profile.rot_letter
    ptl, prl = physical_letters(profile)
    s = profile.sense_sign          # table angle = sense_sign * word
    groups = []                     # [name, params]
    pending = {}
    for letter, value in _TOKEN.findall(text.replace(" ", " ")):
        number = float(value)
        if letter in ("G", "M"):
            name = letter + value
            groups.append([name, pending])
            pending = {}
            continue
        if letter == tl:
            letter, number = ptl, s * number
        elif letter == rl:
            letter, number = prl, s * number
        if letter == "F":
            number = number / 60.0
        target = groups[-1][1] if groups else pending
        target[letter] = number
    if not groups:
        # modal continuation of a canned cycle
        if cycle_state.get("cycle") is None:
            raise MicroPatternError("program line %r has no G or M word and no active cycle"
                                    % line)
        params = dict(cycle_state["sticky"])
        params.update(pending)
        return [Path.Command(cycle_state["cycle"], params)]
    if pending:                      # words before the first G/M word ("T1 M6", "S.. M3")
        groups[0][1].update(pending)
    out = []
    for name, params in groups:
        if name in _CYCLES:
            cycle_state["cycle"] = name
            cycle_state["sticky"] = {k: v for k, v in params.items() if k in ("P", "Q", "F")}
        elif name == "G80":
            cycle_state["cycle"] = None
        out.append(Path.Command(name, params))
    return out


def program_commands(program, profile):
    """Path.Command list of a :class:`~..engine.gcode.Program`."""
    state = {"cycle": None, "sticky": {}}
    cmds = []
    for line in program.lines:
        cmds.extend(line_to_commands(line, profile, state))
    return cmds


def make_path(doc, plan, options=None, name="MicroPatternPath", label=None, title=""):
    """Add a Path::Feature for a MachiningPlan to ``doc``; returns the object.

    options: :class:`~..engine.gcode.GcodeOptions` with the ``linuxcnc`` (3+2) dialect
    (the default).  Properties added: MachineProfile, GcodeOptions (JSON), Holes.
    """
    opt = (options or gcode.GcodeOptions()).validated()
    if opt.is_tcp:
        raise MicroPatternError("the Path object holds the pre-computed 3+2 program (FreeCAD's "
                                "preview un-rotates table angles); use the linuxcnc dialect "
                                "here and write TCP programs with the command line's --gcode")
    prof = plan.solution.profile
    if prof.is_head:
        raise MicroPatternError("FreeCAD's Path preview models rotary tables only; a %s "
                                "profile needs a TCP program: use the command line's --gcode "
                                "with --dialect linuxcnc-tcp" % prof.topology)
    program = gcode.make_program(plan, opt, title=title)
    path = Path.Path(program_commands(program, prof))
    path.Center = FreeCAD.Vector(*prof.pivot)
    obj = doc.addObject("Path::Feature", name)
    obj.Label = label or name
    obj.Path = path
    obj.addProperty("App::PropertyString", "MachineProfile", "MicroPattern",
                    "the machine profile the program is for (JSON)")
    obj.addProperty("App::PropertyString", "GcodeOptions", "MicroPattern",
                    "drilling options of the program (JSON)")
    obj.addProperty("App::PropertyInteger", "Holes", "MicroPattern", "holes in the program")
    obj.MachineProfile = json.dumps(prof.to_dict())
    obj.GcodeOptions = json.dumps(dataclasses.asdict(opt))
    obj.Holes = int(len(program.holes))
    return obj


def export_gcode(objects, filename, argstring=""):
    """Export Path objects through :mod:`freecad_micropattern.micropattern_post`."""
    from .. import micropattern_post

    return micropattern_post.export(objects, filename, argstring)

"""G-code for a machining plan: LinuxCNC 3+2 with canned cycles, or TCP, or laser.

Dialects (docs/kinematics.md, "Output strategies" and "LinuxCNC program rules")::

    linuxcnc       pre-computed 3+2: machine XYZ of the rotated part, G81/G82/G83 along
                   machine Z; trivial kinematics on the controller (table machines only)
    linuxcnc-tcp   part coordinates + angles with LinuxCNC's switchable TCP kinematics on
                   (M68 E3 Q1 + M66 E0 L0, as the xyzac/xyzbc-trt sample configurations'
                   M428 remap; off with Q0); drilling is G1 along -n
    tcp            the same moves with Fanuc-style G43.4 H<tool> (TCP on) and G49 (off)

Every program: header comments (generator, units, profile, kinematics mode, rotary
sense, pivot, tool, counts, order), the safe start block ``G17 G21 G40 G49 G54 G80
G90 G94``, ``G64 P``, ``T M6``, ``G43 H``, spindle on and spin-up dwell; per rotary
setting ``G80``, a retract (3+2: machine Z ``safe_z``; TCP: along the tool axis to
the swing sphere about the pivot), the rotation alone on its line, then the holes;
the end block ``G80``, ``M5``, retract, rotaries back to 0, ``M2``.  Units are always
mm and degrees (G21); numbers have ``decimals`` places (default 4).

Laser mode (``cycle="laser"``) replaces the drilling stroke: at the hole, ``M64 P<n>``
(immediate output on), ``G4 P<dwell>``, ``M65 P<n>``; or with ``laser_mode="M62"``,
``M62 P<n>`` before a short G1 onto the hole (the output switches with that move),
``G4 P<dwell>``, ``M63 P<n>`` (off with the retract that follows).

Machine XYZ are computed from the *rounded* angles that are printed, so the pose the
controller gets puts the tool on the point.
"""

import math
import re
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from .errors import MicroPatternError, check_choice, check_number
from .tolerances import LIMIT_EPS as LIMIT_SLACK
from .gcode_moves import plan_moves, round_words
from .gcode_post import TCP_SWITCH, Post
from .gcode_post import NumberFormat as _Fmt
from .gcode_post import comment as _comment

#: Public names; ``round_words``, ``TCP_SWITCH`` and the number format ``_Fmt`` (the tests
#: format numbers as the program does) live in gcode_moves / gcode_post.
__all__ = ["CYCLES", "DIALECTS", "LASER_MODES", "OPTION_HELP", "TCP_SWITCH", "GcodeOptions",
           "Program",
           "make_program", "round_words", "write_program", "_Fmt", "_comment"]

DIALECTS = ("linuxcnc", "linuxcnc-tcp", "tcp")
CYCLES = ("G81", "G82", "G83", "laser")
LASER_MODES = ("M64", "M62")

#: What each option a user sets does, with its default: the command line's ``--help``, the
#: feature's property tooltips and the task panel's G-code fields all read this.
OPTION_HELP = {
    "dialect": "linuxcnc: pre-computed 3+2 with canned cycles (table machines); linuxcnc-tcp: "
               "TCP kinematics switched on with M68 E3 Q1; tcp: Fanuc-style G43.4 "
               "(default: linuxcnc)",
    "cycle": "drilling cycle, or laser shots with M64/M65 and a dwell (default: G81)",
    "depth": "depth below the surface [mm] (default: 0.05)",
    "clearance": "R plane above the surface [mm] (default: 1)",
    "feed": "drilling feed [mm/min] (default: the profile's)",
    "dwell": "dwell at the bottom / laser shot [s] (default: 0.5 for G82, 0.05 for laser, "
             "else 0)",
    "peck": "G83 peck from the R plane [mm] (default: (clearance + depth)/3)",
    "tool": "tool and offset number (default: 1)",
    "spindle": "spindle speed, 0 for none [rpm] (default: 10000)",
    "laser_output": "digital output of the laser, 0-63 (default: 0)",
    "laser_mode": "M64: immediate on/off around a dwell; M62: switched with the motion onto "
                  "the hole (default: M64)",
}

#: The help of the program's machining order (the command line adds its own default to it)
#: and of the shared-setting tolerance.
ORDER_HELP = ("machining order of the rows: none (the pattern's order, as the thesis), zigzag "
              "by rows, or optimise (shared rotary settings, nearest neighbour + 2-opt on a "
              "time model)")
TOLERANCE_HELP = ("normals within this angle share one rotary setting [deg] (default: 0, "
                  "equal settings only)")

def _number(name, value, unit, positive=False, integer=False, why="", setting=None):
    """``value`` as a float checked to be a finite real number >= 0 (> 0 when ``positive``;
    a whole number when ``integer``); else MicroPatternError with ``setting`` (default
    ``name``: the command line names the option after it)."""
    words = name.replace("_", " ")
    setting = setting or name
    value = check_number(words, value, unit, setting=setting, finite=False)
    bound = "> 0" if positive else ">= 0"
    if not np.isfinite(value) or value < 0 or (positive and value == 0):
        raise MicroPatternError("%s must be %s%s%s and finite, got %r"
                                % (words, bound, " " + unit if unit else "", why, value),
                                setting=setting)
    if integer and value != int(value):
        raise MicroPatternError("%s must be a whole number %s, got %r" % (words, bound, value),
                                setting=setting)
    return value


@dataclass(frozen=True)
class GcodeOptions:
    """How the program drills (mm, mm/min, s, rpm).

    dialect: see :data:`DIALECTS`; cycle: G81 (drill), G82 (drill + dwell), G83 (peck),
    laser; depth below the surface; clearance: the R plane above the surface; feed:
    None = the profile's; dwell: G82 / laser dwell (None: 0.5 s for G82, 0.05 s laser);
    peck: G83 Q, measured from the R plane like LinuxCNC's G83 (None: a third of
    clearance + depth); tool: T/H number; spindle: rpm (0 = no spindle;
    laser programs have none); spinup: s; blend: G64 P tolerance; laser_output: the
    digital output number; laser_mode: "M64" (immediate) or "M62" (with motion).
    """

    dialect: str = "linuxcnc"
    cycle: str = "G81"
    depth: float = 0.05
    clearance: float = 1.0
    feed: Optional[float] = None
    dwell: Optional[float] = None
    peck: Optional[float] = None
    tool: int = 1
    spindle: float = 10000.0
    spinup: float = 1.0
    blend: float = 0.001
    laser_output: int = 0
    laser_mode: str = "M64"
    decimals: int = 4
    title: str = ""

    def validated(self):
        """A copy with defaults resolved, or MicroPatternError naming the option.

        Every number must be a finite real number in its range (``inf`` and
        ``nan`` would be written into the program as ``Finf`` or ``Snan``);
        the error's ``setting`` is the option's name.
        """
        check_choice("G-code dialect", self.dialect, DIALECTS)
        check_choice("cycle", self.cycle, CYCLES)
        if self.laser_mode not in LASER_MODES:
            raise MicroPatternError("laser mode must be M64 (immediate) or M62 (with motion), "
                                    "got %r" % (self.laser_mode,), setting="laser_mode")
        # the pattern command's option is --drill-depth (texture's --depth is the dimple's)
        depth = _number("depth", self.depth, "mm", positive=self.cycle != "laser",
                        setting="drill_depth")
        clearance = _number("clearance", self.clearance, "mm", positive=True,
                            why=" (the R plane above the surface)")
        if self.feed is not None:
            _number("feed", self.feed, "mm/min", positive=True)
        dwell = self.dwell
        if dwell is None:
            dwell = 0.5 if self.cycle == "G82" else 0.05 if self.cycle == "laser" else 0.0
        dwell = _number("dwell", dwell, "s", positive=self.cycle in ("G82", "laser"),
                        why=" for %s" % self.cycle if self.cycle in ("G82", "laser") else "")
        if dwell > 0 and self.cycle in ("G81", "G83") and self.dialect == "linuxcnc":
            # canned G81 and G83 have no P word: the dwell was named in the header, not made
            # (the TCP dialects drill by G1 moves and dwell with G4 after any cycle)
            raise MicroPatternError("a dwell of %g s needs cycle G82 (drill and dwell) in the "
                                    "linuxcnc dialect: its canned %s does not dwell at the "
                                    "bottom" % (dwell, self.cycle), setting="dwell")
        peck = self.peck if self.peck is not None else (clearance + depth) / 3.0
        peck = _number("peck", peck, "mm", positive=self.cycle == "G83")
        # T0 / H0 is "no tool, no length offset" on LinuxCNC (and most controls)
        tool = _number("tool", self.tool, "", positive=True, integer=True,
                       why=" (T0 and H0 mean no tool and no length offset)")
        for name in ("spindle", "spinup", "blend"):
            _number(name, getattr(self, name), {"spindle": "rpm", "spinup": "s",
                                                "blend": "mm"}[name])
        output = _number("laser_output", self.laser_output, "", integer=True)
        if output > 63:
            raise MicroPatternError("laser output must be a digital output number 0..63, got "
                                    "%r" % (self.laser_output,), setting="laser_output")
        decimals = _number("decimals", self.decimals, "", integer=True)
        if not 2 <= decimals <= 8:
            raise MicroPatternError("decimals must be 2..8, got %r" % (self.decimals,),
                                    setting="decimals")
        return replace(self, dwell=float(dwell), peck=float(peck), tool=int(tool),
                       laser_output=int(output), decimals=int(decimals))

    @property
    def is_tcp(self):
        return self.dialect != "linuxcnc"


@dataclass
class Program:
    """A program as lines (text without newline) plus what each hole line did.

    lines: list of str; holes: (k,) int64 point indices in the order they are machined;
    poses: (k, 5) float64 commanded X, Y, Z, tilt, rot of each hole's bottom (machine or
    part coordinates, as in the program); info: the header facts as a dict.
    """

    lines: list
    holes: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def text(self):
        return "\n".join(self.lines) + "\n"


def make_program(plan, options=None, title=""):
    """The program of a :class:`~.ordering.MachiningPlan` as a :class:`Program`.

    Planning (:func:`.gcode_moves.plan_moves`: neutral move records) and printing
    (:class:`.gcode_post.Post`: the dialect) are separate steps.

    Parameters
    ----------
    plan : MachiningPlan
        Holes are machined in ``plan.order``; unreachable points are left out (they
        are in the plan's reasons).
    options : GcodeOptions or None
        Dialect, cycle, depth (mm)...; None: the defaults.
    title : str
        Title comment (overrides ``options.title`` when given).

    Returns
    -------
    Program

    Raises
    ------
    MicroPatternError
        Bad options, or a 3+2 dialect with a head machine or a machine Z against the tool.
    """
    opt = (options or GcodeOptions()).validated()
    if title:
        opt = replace(opt, title=title)
    moves, info, order = plan_moves(plan, opt)
    lines = Post(opt.dialect, opt.decimals, opt.tool).lines(moves)
    check_limits(lines, plan.solution.profile, opt)
    return Program(lines, order.copy(), info)


#: The axis letters a program's words are checked for (R: the canned cycles' R plane).
_AXES = frozenset("XYZRABC")


def _axis_words(line):
    """{letter: value} of the axis words of one program line (comments left out)."""
    if "(" in line:
        line = re.sub(r"\([^)]*\)", " ", line)
    words = {}
    for token in line.split():
        if token[0] in _AXES:
            try:
                words[token[0]] = float(token[1:])
            except ValueError:
                pass                # not an axis word (there are none such: kept safe)
    return words


def check_limits(lines, prof, opt):
    """Refuse a program that commands a position outside the profile's limits.

    Every rotary word (the profile's tilt and rotary letters) against its
    limits; in a 3+2 program (machine coordinates) every X, Y, Z and R word
    against the linear limits, and the rotations' safe Z above every hole's
    R plane.  Raises MicroPatternError naming the line.
    """
    limits = {prof.tilt_letter: prof.tilt_limits, prof.rot_letter: prof.rot_limits}
    if not opt.is_tcp:
        limits.update({"X": prof.linear_limits[0], "Y": prof.linear_limits[1],
                       "Z": prof.linear_limits[2], "R": prof.linear_limits[2]})
    lowest_rotation_z, highest_r = math.inf, -math.inf
    z_now = None
    for number, line in enumerate(lines, 1):
        words = _axis_words(line)
        for letter, value in words.items():
            lo, hi = limits.get(letter, (-math.inf, math.inf))
            if not lo - LIMIT_SLACK <= value <= hi + LIMIT_SLACK:
                raise MicroPatternError(
                    "the program would command %s%g on line %d (%s), outside the %s limits "
                    "[%g, %g] of machine profile %s; nothing was written" % (
                        letter, value, number, line.strip(), letter, lo, hi, prof.name),
                    setting="machine")
        z_now = words.get("Z", z_now)
        if "R" in words:
            highest_r = max(highest_r, words["R"])
        if z_now is not None and (prof.tilt_letter in words or prof.rot_letter in words):
            lowest_rotation_z = min(lowest_rotation_z, z_now)
    if not opt.is_tcp and lowest_rotation_z < highest_r - LIMIT_SLACK:
        raise MicroPatternError(
            "the rotations would run at Z%g, below the holes' R planes (up to Z%g): the tool "
            "would be in the part while it turns; raise safe_z in machine profile %s; "
            "nothing was written" % (lowest_rotation_z, highest_r, prof.name),
            setting="machine")


def write_program(path, program):
    """Write a :class:`Program` atomically; returns the absolute path."""
    from .writers import atomic_write

    def write(handle):
        handle.write(program.text)

    return atomic_write(path, write, mode="w")

"""G-code for a machining plan: LinuxCNC 3+2 with canned cycles, or TCP, or laser.

Dialects (KINEMATICS.md, "Output strategies" and "LinuxCNC program rules")::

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

from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from . import machine
from .errors import MicroPatternError

DIALECTS = ("linuxcnc", "linuxcnc-tcp", "tcp")
CYCLES = ("G81", "G82", "G83", "laser")
LASER_MODES = ("M64", "M62")

#: TCP on/off blocks per TCP dialect.
TCP_SWITCH = {
    "linuxcnc-tcp": (("M68 E3 Q1", "M66 E0 L0"), ("M68 E3 Q0", "M66 E0 L0")),
    "tcp": (("G43.4 H{tool}",), ("G49",)),
}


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
        """A copy with defaults resolved, or MicroPatternError naming the option."""
        if self.dialect not in DIALECTS:
            raise MicroPatternError("G-code dialect must be one of %s, got %r"
                                    % (", ".join(DIALECTS), self.dialect))
        if self.cycle not in CYCLES:
            raise MicroPatternError("cycle must be one of %s, got %r"
                                    % (", ".join(CYCLES), self.cycle))
        if self.laser_mode not in LASER_MODES:
            raise MicroPatternError("laser mode must be M64 (immediate) or M62 (with motion), "
                                    "got %r" % (self.laser_mode,))
        for name in ("depth", "clearance"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise MicroPatternError("%s must be >= 0 mm, got %r" % (name, v))
        if self.clearance <= 0:
            raise MicroPatternError("clearance must be > 0 mm (the R plane above the surface)")
        if self.cycle != "laser" and self.depth <= 0:
            raise MicroPatternError("depth must be > 0 mm for drilling, got %g" % self.depth)
        if self.feed is not None and not self.feed > 0:
            raise MicroPatternError("feed must be > 0 mm/min, got %r" % (self.feed,))
        dwell = self.dwell
        if dwell is None:
            dwell = 0.5 if self.cycle == "G82" else 0.05 if self.cycle == "laser" else 0.0
        if dwell < 0 or (self.cycle in ("G82", "laser") and dwell <= 0):
            raise MicroPatternError("dwell must be > 0 s for %s, got %g" % (self.cycle, dwell))
        peck = self.peck if self.peck is not None else (self.clearance + self.depth) / 3.0
        if self.cycle == "G83" and not peck > 0:
            raise MicroPatternError("peck must be > 0 mm for G83, got %r" % (self.peck,))
        if int(self.tool) != self.tool or self.tool < 0:
            raise MicroPatternError("tool must be a tool number >= 0, got %r" % (self.tool,))
        if self.spindle < 0 or self.spinup < 0 or self.blend < 0:
            raise MicroPatternError("spindle, spinup and blend must be >= 0")
        if not 0 <= int(self.laser_output) <= 63:
            raise MicroPatternError("laser output must be a digital output number 0..63")
        if not 2 <= int(self.decimals) <= 8:
            raise MicroPatternError("decimals must be 2..8, got %r" % (self.decimals,))
        return replace(self, dwell=float(dwell), peck=float(peck), tool=int(self.tool),
                       laser_output=int(self.laser_output), decimals=int(self.decimals))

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


def _comment(text):
    """A LinuxCNC comment: no nested parentheses, no msg/debug/print/log prefixes."""
    clean = str(text).replace("(", "[").replace(")", "]").replace("\n", " ")
    low = clean.strip().lower()
    for word in ("msg,", "debug,", "print,", "log,", "logopen,", "logappend,", "logclose"):
        if low.startswith(word):
            clean = "- " + clean
    return "(" + clean + ")"


class _Fmt:
    def __init__(self, decimals):
        self.d = decimals

    def __call__(self, value):
        text = "%.*f" % (self.d, value)
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        if text in ("-0", ""):
            text = "0"
        return text


def round_words(values, decimals):
    return np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0


def _header(plan, prof, opt, info, counts, mode_text):
    from .._version import __version__

    sol = plan.solution
    tl, rl = prof.tilt_letter, prof.rot_letter
    sense = ("table - %s/%s words are table rotations (LinuxCNC trt default); ISO %s = -%s, "
             "%s = -%s" % (tl, rl, tl, tl, rl, rl) if prof.sense == "table"
             else "ISO 841 - %s/%s words turn the tool relative to the part" % (tl, rl))
    lines = [
        _comment("MicroPattern %s%s" % (__version__, (": " + opt.title) if opt.title else "")),
        _comment("generator: MicroPattern %s, engine/gcode.py, dialect %s"
                 % (__version__, opt.dialect)),
        _comment("units: mm, degrees [G21]; feeds mm/min"),
        _comment("machine profile: %s - %s" % (prof.name, prof.topology)),
        _comment("kinematics mode: %s" % mode_text),
        _comment("rotary sense: %s" % sense),
        _comment("pivot: X%s Y%s Z%s mm [CAD]; tilt-axis offset %s mm; axis signs %s"
                 % (tuple(_Fmt(4)(v) for v in prof.pivot)
                    + (" ".join(_Fmt(4)(v) for v in prof.tilt_offset),
                       " ".join("%+d" % v for v in prof.signs)))),
        _comment("tool: T%d H%d, length %s mm" % (opt.tool, opt.tool, _Fmt(4)(prof.tool_length))),
        _comment("cycle: %s, depth %s mm, clearance %s mm, feed %s mm/min%s"
                 % (opt.cycle, _Fmt(4)(opt.depth), _Fmt(4)(opt.clearance),
                    _Fmt(3)(info["feed"]), (", dwell %s s" % _Fmt(3)(opt.dwell))
                    if opt.dwell else "")),
        _comment("holes: %d in this program, %d unreachable left out [see the report], "
                 "%d rotary settings" % (counts["holes"], counts["unreachable"],
                                         counts["settings"])),
        _comment("order: %s, orientation tolerance %s deg, modelled time %.1f s"
                 % (plan.mode, _Fmt(3)(plan.tolerance),
                    plan.times.get("chosen", {}).get("total_s", float("nan")))),
    ]
    if info.get("safe_text"):
        lines.append(_comment(info["safe_text"]))
    for extra in info.get("comments", ()):
        lines.append(_comment(extra))
    return lines


def _start_block(opt, prof, lines, fmt):
    lines.append("G17 G21 G40 G49 G54 G80 G90 G94")
    if opt.blend > 0:
        lines.append("G64 P%s" % fmt(opt.blend))
    lines.append("T%d M6" % opt.tool)
    lines.append("G43 H%d" % opt.tool)
    if opt.cycle != "laser" and opt.spindle > 0:
        lines.append("S%s M3" % _Fmt(1)(opt.spindle))
        if opt.spinup > 0:
            lines.append("G4 P%s" % _Fmt(3)(opt.spinup))


def make_program(plan, options=None, title=""):
    """The program of a :class:`~.ordering.MachiningPlan` as a :class:`Program`.

    options: :class:`GcodeOptions` (dialect, cycle, depth...).  Holes are machined in
    ``plan.order``; unreachable points are left out (they are in the plan's reasons).
    """
    opt = (options or GcodeOptions()).validated()
    if title:
        opt = replace(opt, title=title)
    sol = plan.solution
    prof = sol.profile
    if not opt.is_tcp:
        if prof.is_head:
            raise MicroPatternError(
                "the linuxcnc 3+2 dialect drills with canned cycles along machine Z, but a %s "
                "machine tilts the tool away from Z; use --dialect linuxcnc-tcp or tcp"
                % prof.topology)
        if prof.signs[2] != 1.0:
            raise MicroPatternError("3+2 canned cycles need the machine Z axis along the tool "
                                    "(profile signs[2] = +1), got %g" % prof.signs[2])
    order = np.asarray(plan.order, dtype=np.int64)
    fmt = _Fmt(opt.decimals)
    feed = float(opt.feed or prof.feed_mm_min)
    tl, rl = prof.tilt_letter, prof.rot_letter

    # words as printed; XYZ from exactly those words
    tilt = round_words(sol.tilt[order], opt.decimals)
    rot = round_words(sol.rot[order], opt.decimals)
    P = sol.points[order]
    K = machine.tool_axes(prof, tilt, rot) if len(order) else np.zeros((0, 3))
    change = np.ones(len(order), dtype=bool)
    change[1:] = (tilt[1:] != tilt[:-1]) | (rot[1:] != rot[:-1])
    run_starts = np.flatnonzero(change).tolist() + [len(order)]
    counts = {"holes": int(len(order)), "unreachable": int(sol.n_excluded),
              "settings": int(len(run_starts) - 1)}
    info = {"feed": feed, "dialect": opt.dialect, "cycle": opt.cycle,
            "profile": prof.name, "runs": counts["settings"]}
    lines = []
    S = np.asarray(prof.signs)
    O = np.asarray(prof.offset)
    r = np.asarray(prof.pivot)

    if not opt.is_tcp:
        safe_z = plan.model.safe_z
        xyz = machine.inverse(prof, P, tilt, rot) if len(order) else np.zeros((0, 3))
        info["safe_z"] = safe_z
        info["safe_text"] = ("rotations at machine Z%s [clears the part's swing about the "
                             "pivot]" % fmt(safe_z))
        from .ordering import swing_height

        wanted = swing_height(prof, P) if len(order) else safe_z
        if prof.safe_z is None and wanted > safe_z + 1e-9:
            info["safe_text"] = ("rotations at machine Z%s, the Z limit" % fmt(safe_z))
            info.setdefault("warnings", []).append(
                "WARNING: clearing the patterned points' swing about the pivot needs Z%s, "
                "above the Z limit %s; check that the part clears at Z%s or set safe_z in "
                "the profile" % (fmt(wanted), fmt(safe_z), fmt(safe_z)))
            info.setdefault("comments", []).extend(info["warnings"])
        lines += _header(plan, prof, opt, info, counts,
                         "pre-computed 3+2 - machine XYZ of the rotated part, trivial "
                         "kinematics on the controller, canned cycles along machine Z")
        _start_block(opt, prof, lines, fmt)
        lines.append("G0 Z%s" % fmt(safe_z))
        for k in range(len(run_starts) - 1):
            a, b = run_starts[k], run_starts[k + 1]
            z_clear = float((xyz[a:b, 2] + opt.clearance).max())
            lines.append(_comment("setting %d/%d: %s%s %s%s, %d hole%s"
                                  % (k + 1, counts["settings"], tl, fmt(tilt[a]), rl,
                                     fmt(rot[a]), b - a, "" if b - a == 1 else "s")))
            lines.append("G80")
            lines.append("G0 Z%s" % fmt(safe_z))
            lines.append("G0 %s%s %s%s" % (tl, fmt(tilt[a]), rl, fmt(rot[a])))
            lines.append("G0 X%s Y%s" % (fmt(xyz[a, 0]), fmt(xyz[a, 1])))
            lines.append("G0 Z%s" % fmt(z_clear))
            for j in range(a, b):
                x, y, z = xyz[j]
                if opt.cycle == "laser":
                    if j > a:
                        lines.append("G0 X%s Y%s" % (fmt(x), fmt(y)))
                    lines += _laser_3p2(opt, fmt, z, z_clear, feed)
                    continue
                words = "X%s Y%s Z%s R%s" % (fmt(x), fmt(y), fmt(z - opt.depth),
                                             fmt(z + opt.clearance))
                if j == a:
                    extra = {"G81": "", "G82": " P%s" % _Fmt(3)(opt.dwell),
                             "G83": " Q%s" % fmt(opt.peck)}[opt.cycle]
                    lines.append("G98 %s %s%s F%s" % (opt.cycle, words, extra, _Fmt(3)(feed)))
                else:
                    lines.append(words)
        lines.append("G80")
        lines.append("G0 Z%s" % fmt(safe_z))
        if opt.cycle != "laser" and opt.spindle > 0:
            lines.append("M5")
        lines.append("G0 %s0 %s0" % (tl, rl))
        lines.append("M2")
    else:
        from .ordering import swing_radius

        radius = (swing_radius(prof, P) if len(order) else 0.0) + prof.swing_margin
        if prof.safe_z is not None:
            radius = max(radius, float(prof.safe_z) - prof.pivot[2])
        info["swing_radius"] = radius
        info["safe_text"] = ("rotations with the tool tip retracted along its axis to %s mm "
                             "from the pivot; moves between settings run inside that sphere"
                             % fmt(radius))
        on, off = TCP_SWITCH[opt.dialect]
        lines += _header(plan, prof, opt, info, counts,
                         "TCP - part coordinates [CAD, axis signs and offset applied] and "
                         "angles; the controller keeps the tool tip on the programmed point; "
                         "drilling G1 along -n")

        def pt(v):
            q = S * v + O
            return "X%s Y%s Z%s" % (fmt(q[0]), fmt(q[1]), fmt(q[2]))

        def sphere_point(base, axis):
            # base + s * axis at distance radius from the pivot (s > 0)
            w = base - r
            bq = float(w @ axis)
            cq = float(w @ w) - radius * radius
            s_ = -bq + np.sqrt(max(bq * bq - cq, 0.0))
            return base + max(s_, 0.0) * axis

        _start_block(opt, prof, lines, fmt)
        z_home = prof.pivot[2] + radius
        lines.append("G0 Z%s" % fmt(prof.signs[2] * z_home + prof.offset[2]))
        for blk in on:
            lines.append(blk.format(tool=opt.tool))
        here = r + np.array([0.0, 0.0, radius])
        axis_now = np.array([0.0, 0.0, 1.0])
        lines.append("G0 %s" % pt(here))
        for k in range(len(run_starts) - 1):
            a, b = run_starts[k], run_starts[k + 1]
            axis = K[a]
            lines.append(_comment("setting %d/%d: %s%s %s%s, %d hole%s"
                                  % (k + 1, counts["settings"], tl, fmt(tilt[a]), rl,
                                     fmt(rot[a]), b - a, "" if b - a == 1 else "s")))
            # retract along the current axis to the sphere, rotate there, then along the new one
            lines.append("G0 %s" % pt(sphere_point(here, axis_now)))
            lines.append("G0 %s%s %s%s" % (tl, fmt(tilt[a]), rl, fmt(rot[a])))
            h = float(((P[a:b] - r) @ axis).max()) + opt.clearance
            first_plane = P[a] + (h - float((P[a] - r) @ axis)) * axis
            lines.append("G0 %s" % pt(sphere_point(first_plane, axis)))
            for j in range(a, b):
                plane = P[j] + (h - float((P[j] - r) @ axis)) * axis
                lines.append("G0 %s" % pt(plane))
                lines.append("G0 %s" % pt(P[j] + opt.clearance * axis))
                if opt.cycle == "laser":
                    lines += _laser_tcp(opt, fmt, pt, P[j], axis, feed)
                else:
                    _tcp_drill(opt, fmt, pt, P[j], axis, feed, lines)
                lines.append("G0 %s" % pt(plane))
                here = plane
            axis_now = axis
        lines.append("G0 %s" % pt(sphere_point(here, axis_now)))
        for blk in off:
            lines.append(blk.format(tool=opt.tool))
        lines.append("G80")
        lines.append("G0 Z%s" % fmt(prof.signs[2] * z_home + prof.offset[2]))
        if opt.cycle != "laser" and opt.spindle > 0:
            lines.append("M5")
        lines.append("G0 %s0 %s0" % (tl, rl))
        lines.append("M2")
    return Program(lines, order.copy(), info)


def _laser_3p2(opt, fmt, z, z_clear, feed):
    n = opt.laser_output
    if opt.laser_mode == "M64":
        return ["G0 Z%s" % fmt(z), "M64 P%d" % n, "G4 P%s" % _Fmt(3)(opt.dwell),
                "M65 P%d" % n, "G0 Z%s" % fmt(z_clear)]
    return ["G0 Z%s" % fmt(z + opt.clearance), "M62 P%d" % n,
            "G1 Z%s F%s" % (fmt(z), _Fmt(3)(feed)), "G4 P%s" % _Fmt(3)(opt.dwell),
            "M63 P%d" % n, "G0 Z%s" % fmt(z_clear)]


def _laser_tcp(opt, fmt, pt, p, axis, feed):
    n = opt.laser_output
    if opt.laser_mode == "M64":
        return ["G0 %s" % pt(p), "M64 P%d" % n, "G4 P%s" % _Fmt(3)(opt.dwell),
                "M65 P%d" % n]
    return ["M62 P%d" % n, "G1 %s F%s" % (pt(p), _Fmt(3)(feed)),
            "G4 P%s" % _Fmt(3)(opt.dwell), "M63 P%d" % n]


def _tcp_drill(opt, fmt, pt, p, axis, feed, lines):
    """One hole along -axis from the R point p + clearance * axis; G83 pecks back to R."""
    bottom = p - opt.depth * axis
    f = _Fmt(3)(feed)
    if opt.cycle == "G83":
        total = opt.clearance + opt.depth
        d = opt.peck
        while d < total - 1e-9:
            lines.append("G1 %s F%s" % (pt(p + (opt.clearance - d) * axis), f))
            lines.append("G0 %s" % pt(p + opt.clearance * axis))
            d += opt.peck
    lines.append("G1 %s F%s" % (pt(bottom), f))
    if opt.dwell:
        lines.append("G4 P%s" % _Fmt(3)(opt.dwell))


def write_program(path, program):
    """Write a :class:`Program` atomically; returns the absolute path."""
    from .writers import atomic_write

    def write(handle):
        handle.write(program.text)

    return atomic_write(path, write, mode="w")

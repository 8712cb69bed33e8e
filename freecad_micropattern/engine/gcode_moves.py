"""Planning a G-code program as neutral move records (the path half of ``gcode``).

:func:`plan_moves` turns a :class:`~.ordering.MachiningPlan` and validated
:class:`~.gcode.GcodeOptions` into move records (see :mod:`.gcode_post` for the
kinds) plus the header facts; :class:`~.gcode_post.Post` prints them in a dialect.
3+2 programs move in machine XYZ of the rotated part with canned cycles along
machine Z; TCP programs move in part coordinates (axis signs and offset applied)
and drill with G1 along -n (docs/kinematics.md, "Output strategies").
"""

import math

import numpy as np

from .errors import MicroPatternError
from .gcode_post import NumberFormat
from .kinematics import inverse, tool_axes
from .tolerances import GEOMETRIC_EPS


def round_words(values, decimals):
    """Angles (deg) rounded to the printed ``decimals``: (N,) float64, -0 turned to 0."""
    return np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0


class _Words:
    """The printed words of a plan: order (k,), tilt/rot (k,) deg rounded, points (k, 3) mm,
    tool axes (k, 3), the runs of equal rotary settings and the counts."""

    def __init__(self, plan, opt):
        sol = plan.solution
        self.prof = prof = sol.profile
        self.order = order = np.asarray(plan.order, dtype=np.int64)
        self.fmt = NumberFormat(opt.decimals)
        self.feed = float(opt.feed or prof.feed_mm_min)
        self.tl, self.rl = prof.tilt_letter, prof.rot_letter
        # words as printed; XYZ from exactly those words
        self.tilt = round_words(sol.tilt[order], opt.decimals)
        self.rot = round_words(sol.rot[order], opt.decimals)
        self.P = sol.points[order]
        self.K = tool_axes(prof, self.tilt, self.rot) if len(order) else np.zeros((0, 3))
        change = np.ones(len(order), dtype=bool)
        change[1:] = (self.tilt[1:] != self.tilt[:-1]) | (self.rot[1:] != self.rot[:-1])
        self.run_starts = np.flatnonzero(change).tolist() + [len(order)]
        self.counts = {"holes": int(len(order)), "unreachable": int(sol.n_excluded),
                       "settings": int(len(self.run_starts) - 1)}
        self.info = {"feed": self.feed, "dialect": opt.dialect, "cycle": opt.cycle,
                     "profile": prof.name, "runs": self.counts["settings"]}

    def runs(self):
        """(k, a, b): the k-th rotary setting covers holes a..b-1."""
        for k in range(len(self.run_starts) - 1):
            yield k, self.run_starts[k], self.run_starts[k + 1]

    def setting_comment(self, k, a, b):
        fmt = self.fmt
        return ("comment", "setting %d/%d: %s%s %s%s, %d hole%s"
                % (k + 1, self.counts["settings"], self.tl, fmt(self.tilt[a]), self.rl,
                   fmt(self.rot[a]), b - a, "" if b - a == 1 else "s"))

    def rotate(self, a):
        return ("rapid", ((self.tl, self.tilt[a]), (self.rl, self.rot[a])))


def check_dialect(prof, opt):
    """MicroPatternError where a 3+2 program cannot drill with this profile."""
    if opt.is_tcp:
        return
    if prof.is_head:
        raise MicroPatternError(
            "the linuxcnc 3+2 dialect drills with canned cycles along machine Z, but a %s "
            "machine tilts the tool away from Z; use dialect=linuxcnc-tcp or tcp"
            % prof.topology, setting="dialect")
    if prof.signs[2] != 1.0:
        raise MicroPatternError("3+2 canned cycles need the machine Z axis along the tool "
                                "(profile signs[2] = +1), got %g" % prof.signs[2])


def plan_moves(plan, opt):
    """(moves, info, order): the move records of ``plan``, the header facts, the hole order.

    opt: validated :class:`~.gcode.GcodeOptions`.  Raises MicroPatternError where the
    dialect cannot machine with the plan's profile.
    """
    check_dialect(plan.solution.profile, opt)
    w = _Words(plan, opt)
    moves = _plan_3p2(plan, opt, w) if not opt.is_tcp else _plan_tcp(plan, opt, w)
    return moves, w.info, w.order


def _header(plan, prof, opt, info, counts, mode_text):
    from .._version import __version__

    f4, f3 = NumberFormat(4), NumberFormat(3)
    tl, rl = prof.tilt_letter, prof.rot_letter
    sense = ("table - %s/%s words are table rotations (LinuxCNC trt default); ISO %s = -%s, "
             "%s = -%s" % (tl, rl, tl, tl, rl, rl) if prof.sense == "table"
             else "ISO 841 - %s/%s words turn the tool relative to the part" % (tl, rl))
    texts = [
        "MicroPattern %s%s" % (__version__, (": " + opt.title) if opt.title else ""),
        "generator: MicroPattern %s, engine/gcode.py, dialect %s" % (__version__, opt.dialect),
        "units: mm, degrees [G21]; feeds mm/min",
        "machine profile: %s - %s" % (prof.name, prof.topology),
        "kinematics mode: %s" % mode_text,
        limits_text(prof, opt),
        "rotary sense: %s" % sense,
        "pivot: X%s Y%s Z%s mm [CAD]; tilt-axis offset %s mm; axis signs %s"
        % (tuple(f4(v) for v in prof.pivot) + (" ".join(f4(v) for v in prof.tilt_offset),
                                               " ".join("%+d" % v for v in prof.signs))),
        "tool: T%d H%d, length %s mm" % (opt.tool, opt.tool, f4(prof.tool_length)),
        "cycle: %s, depth %s mm, clearance %s mm, feed %s mm/min%s"
        % (opt.cycle, f4(opt.depth), f4(opt.clearance), f3(info["feed"]),
           (", dwell %s s" % f3(opt.dwell)) if opt.dwell else ""),
        "holes: %d in this program, %d unreachable left out [see the report], "
        "%d rotary settings" % (counts["holes"], counts["unreachable"], counts["settings"]),
        "order: %s, orientation tolerance %s deg, modelled time %.1f s"
        % (plan.mode, f3(plan.tolerance),
           plan.times.get("chosen", {}).get("total_s", float("nan"))),
    ]
    if info.get("safe_text"):
        texts.append(info["safe_text"])
    texts.extend(info.get("comments", ()))
    return [("comment", t) for t in texts]


def _range(letter, limits):
    lo, hi = limits
    return "%s[%s, %s]" % (letter, NumberFormat(4)(lo) if math.isfinite(lo) else "-inf",
                           NumberFormat(4)(hi) if math.isfinite(hi) else "inf")


def limits_text(prof, opt):
    """The header's ``machine limits: ...`` line: what every word of the program is within.

    3+2 programs command machine X/Y/Z, so the linear limits are listed with the rotary ones;
    under TCP X/Y/Z are part coordinates and only the rotary limits apply to the words.
    """
    rotary = "%s %s deg" % (_range(prof.tilt_letter, prof.tilt_limits),
                            _range(prof.rot_letter, prof.rot_limits))
    if opt.is_tcp:
        return "machine limits: %s; X Y Z are part coordinates [TCP]" % rotary
    linear = " ".join(_range(a, lim) for a, lim in zip("XYZ", prof.linear_limits))
    return "machine limits: %s mm, %s; every word of the program is within them" % (
        linear, rotary)


def _start_block(opt):
    moves = [("start",)]
    if opt.blend > 0:
        moves.append(("blend", opt.blend))
    moves.append(("tool", opt.tool))
    if opt.cycle != "laser" and opt.spindle > 0:
        moves.append(("spindle", opt.spindle))
        if opt.spinup > 0:
            moves.append(("dwell", opt.spinup))
    return moves


def _end_block(opt, w, home_z):
    moves = [("rapid", (("Z", home_z),))]
    if opt.cycle != "laser" and opt.spindle > 0:
        moves.append(("spindle_off",))
    # home the rotaries: 0, or the limit nearest it where a range excludes 0
    home = [min(max(0.0, lo), hi) for lo, hi in (w.prof.tilt_limits, w.prof.rot_limits)]
    moves.append(("rapid", ((w.tl, home[0]), (w.rl, home[1]))))
    moves.append(("end",))
    return moves


def _safe_z_3p2(plan, w):
    """Machine Z of the rotations, with the header text (and a warning at the Z limit)."""
    from .time_model import swing_height

    prof, info, fmt = w.prof, w.info, w.fmt
    safe_z = plan.model.safe_z
    info["safe_z"] = safe_z
    info["safe_text"] = ("rotations at machine Z%s [clears the part's swing about the "
                         "pivot]" % fmt(safe_z))
    wanted = swing_height(prof, w.P) if len(w.order) else safe_z
    if prof.safe_z is None and wanted > safe_z + GEOMETRIC_EPS:
        info["safe_text"] = ("rotations at machine Z%s, the Z limit" % fmt(safe_z))
        info.setdefault("warnings", []).append(
            "WARNING: clearing the patterned points' swing about the pivot needs Z%s, "
            "above the Z limit %s; check that the part clears at Z%s or set safe_z in "
            "the profile" % (fmt(wanted), fmt(safe_z), fmt(safe_z)))
        info.setdefault("comments", []).extend(info["warnings"])
    return safe_z


def _plan_3p2(plan, opt, w):
    """Pre-computed 3+2: machine XYZ of the rotated part, canned cycles along machine Z."""
    prof = w.prof
    xyz = inverse(prof, w.P, w.tilt, w.rot) if len(w.order) else np.zeros((0, 3))
    safe_z = _safe_z_3p2(plan, w)
    moves = _header(plan, prof, opt, w.info, w.counts,
                    "pre-computed 3+2 - machine XYZ of the rotated part, trivial "
                    "kinematics on the controller, canned cycles along machine Z")
    moves += _start_block(opt)
    moves.append(("rapid", (("Z", safe_z),)))
    for k, a, b in w.runs():
        z_clear = float((xyz[a:b, 2] + opt.clearance).max())
        moves += [w.setting_comment(k, a, b), ("cycle_cancel",), ("rapid", (("Z", safe_z),)),
                  w.rotate(a), ("rapid", (("X", xyz[a, 0]), ("Y", xyz[a, 1]))),
                  ("rapid", (("Z", z_clear),))]
        for j in range(a, b):
            x, y, z = xyz[j]
            if opt.cycle == "laser":
                if j > a:
                    moves.append(("rapid", (("X", x), ("Y", y))))
                moves += _laser_3p2(opt, w.feed, z, z_clear)
                continue
            words = (("X", x), ("Y", y), ("Z", z - opt.depth), ("R", z + opt.clearance))
            if j == a:
                moves.append(("cycle", opt.cycle, words, opt.dwell, opt.peck, w.feed))
            else:
                moves.append(("cycle_repeat", words))
    moves.append(("cycle_cancel",))
    return moves + _end_block(opt, w, safe_z)


def _laser_3p2(opt, feed, z, z_clear):
    n = opt.laser_output
    if opt.laser_mode == "M64":
        return [("rapid", (("Z", z),)), ("output", True, False, n), ("dwell", opt.dwell),
                ("output", False, False, n), ("rapid", (("Z", z_clear),))]
    return [("rapid", (("Z", z + opt.clearance),)), ("output", True, True, n),
            ("feed", (("Z", z),), feed), ("dwell", opt.dwell), ("output", False, True, n),
            ("rapid", (("Z", z_clear),))]


class _Tcp:
    """Part coordinates of a TCP program: signs and offset applied, the swing sphere."""

    def __init__(self, prof, radius):
        self.S = np.asarray(prof.signs)
        self.O = np.asarray(prof.offset)
        self.r = np.asarray(prof.pivot)
        self.radius = radius

    def pt(self, v):
        q = self.S * v + self.O
        return (("X", q[0]), ("Y", q[1]), ("Z", q[2]))

    def go(self, v):
        return ("rapid", self.pt(v))

    def sphere_point(self, base, axis):
        """base + s * axis at distance radius from the pivot (s > 0)."""
        w = base - self.r
        bq = float(w @ axis)
        cq = float(w @ w) - self.radius * self.radius
        s_ = -bq + np.sqrt(max(bq * bq - cq, 0.0))
        return base + max(s_, 0.0) * axis


def _swing_radius(w):
    from .time_model import swing_radius

    prof = w.prof
    radius = (swing_radius(prof, w.P) if len(w.order) else 0.0) + prof.swing_margin
    if prof.safe_z is not None:
        radius = max(radius, float(prof.safe_z) - prof.pivot[2])
    w.info["swing_radius"] = radius
    w.info["safe_text"] = ("rotations with the tool tip retracted along its axis to %s mm "
                           "from the pivot; moves between settings run inside that sphere"
                           % w.fmt(radius))
    return radius


def _plan_tcp(plan, opt, w):
    """TCP: part coordinates and angles, retracts to the swing sphere, G1 along -n."""
    prof, P = w.prof, w.P
    radius = _swing_radius(w)
    tcp = _Tcp(prof, radius)
    moves = _header(plan, prof, opt, w.info, w.counts,
                    "TCP - part coordinates [CAD, axis signs and offset applied] and "
                    "angles; the controller keeps the tool tip on the programmed point; "
                    "drilling G1 along -n")
    moves += _start_block(opt)
    home_z = prof.signs[2] * (prof.pivot[2] + radius) + prof.offset[2]
    moves += [("rapid", (("Z", home_z),)), ("tcp", True)]
    here = tcp.r + np.array([0.0, 0.0, radius])
    axis_now = np.array([0.0, 0.0, 1.0])
    moves.append(tcp.go(here))
    for k, a, b in w.runs():
        axis = w.K[a]
        # retract along the current axis to the sphere, rotate there, then along the new one
        moves += [w.setting_comment(k, a, b), tcp.go(tcp.sphere_point(here, axis_now)),
                  w.rotate(a)]
        h = float(((P[a:b] - tcp.r) @ axis).max()) + opt.clearance
        first_plane = P[a] + (h - float((P[a] - tcp.r) @ axis)) * axis
        moves.append(tcp.go(tcp.sphere_point(first_plane, axis)))
        for j in range(a, b):
            plane = P[j] + (h - float((P[j] - tcp.r) @ axis)) * axis
            moves += [tcp.go(plane), tcp.go(P[j] + opt.clearance * axis)]
            if opt.cycle == "laser":
                moves += _laser_tcp(opt, tcp, P[j], w.feed)
            else:
                moves += _tcp_drill(opt, tcp, P[j], axis, w.feed)
            moves.append(tcp.go(plane))
            here = plane
        axis_now = axis
    moves += [tcp.go(tcp.sphere_point(here, axis_now)), ("tcp", False), ("cycle_cancel",)]
    return moves + _end_block(opt, w, home_z)


def _laser_tcp(opt, tcp, p, feed):
    n = opt.laser_output
    if opt.laser_mode == "M64":
        return [tcp.go(p), ("output", True, False, n), ("dwell", opt.dwell),
                ("output", False, False, n)]
    return [("output", True, True, n), ("feed", tcp.pt(p), feed), ("dwell", opt.dwell),
            ("output", False, True, n)]


def _tcp_drill(opt, tcp, p, axis, feed):
    """One hole along -axis from the R point p + clearance * axis; G83 pecks back to R."""
    moves = []
    bottom = p - opt.depth * axis
    if opt.cycle == "G83":
        total = opt.clearance + opt.depth
        d = opt.peck
        while d < total - GEOMETRIC_EPS:
            moves.append(("feed", tcp.pt(p + (opt.clearance - d) * axis), feed))
            moves.append(tcp.go(p + opt.clearance * axis))
            d += opt.peck
    moves.append(("feed", tcp.pt(bottom), feed))
    if opt.dwell:
        moves.append(("dwell", opt.dwell))
    return moves

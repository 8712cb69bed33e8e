"""Reading a program back through LinuxCNC's own interpreter and checking every hole.

``rs274 -g FILE.ngc < /dev/null`` (Debian package ``linuxcnc-uspace``) interprets
a program without a machine and prints the canonical machine calls::

    34 N..... STRAIGHT_FEED(0.0000, 0.0000, 19.9500, 30.0000, 0.0000, 90.0000)

It rejects what a controller rejects (a rotary word in a canned cycle, an unknown
G-code) and expands canned cycles into feeds, rapids and dwells.
:func:`check_program` then replays the calls and proves, for a
:class:`~.ordering.MachiningPlan`:

* every feed is a drilling stroke along the commanded tool axis, towards the part;
* every rotation is a rapid of its own (XYZ unchanged) at the safe height (3+2:
  machine Z >= safe_z; TCP: the tip on the swing sphere about the pivot);
* each stroke (its deepest peck), put back into CAD coordinates with the profile's
  forward kinematics, ends ``depth`` below a planned point along that point's
  rotary-setting normal (within ``tolerance`` degrees of its own normal), starting
  from ``clearance`` above it; laser shots fire at the point with the output on;
* every planned hole is drilled exactly once, in the planned order; none is missed.
"""

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, fields

import numpy as np
from scipy.spatial import cKDTree

from . import machine
from .errors import MicroPatternError
from .tolerances import (CLEARANCE_EPS, GEOMETRIC_EPS, READBACK_ANGLE_TOL,
                         READBACK_POSITION_TOL)

_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z_0-9]+)\((.*)\)\s*$")
_MOVES = ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED")


def rs274_path():
    """The ``rs274`` executable, or None."""
    return shutil.which("rs274")


def parse_calls(text):
    """[(name, args)] of rs274's canonical output; args are floats where they parse."""
    out = []
    for line in text.splitlines():
        m = _CALL.match(line)
        if not m:
            continue
        raw = m.group(2)
        args = []
        for part in raw.split(","):
            part = part.strip()
            try:
                args.append(float(part))
            except ValueError:
                args.append(part)
        out.append((m.group(1), tuple(args)))
    return out


def run_rs274(path, timeout=300, rs274=None):
    """Interpret ``path`` with LinuxCNC's rs274; returns its canonical calls.

    Raises MicroPatternError with the interpreter's message when it rejects the
    program (non-zero exit, or no PROGRAM_END), or when rs274 is not installed.
    """
    exe = rs274 or rs274_path()
    if not exe:
        raise MicroPatternError("rs274 (LinuxCNC's interpreter) is not installed: apt-get "
                                "install linuxcnc-uspace")
    name = os.path.abspath(os.fspath(path))
    with tempfile.TemporaryDirectory(prefix="micropattern-rs274-") as work:
        proc = subprocess.run([exe, "-g", name], stdin=subprocess.DEVNULL, capture_output=True,
                              text=True, timeout=timeout, cwd=work)
    problems = [ln.strip() for ln in proc.stderr.splitlines()
                if ln.strip() and ln.strip() != "executing"]
    calls = parse_calls(proc.stdout)
    ended = any(c[0] == "PROGRAM_END" for c in calls)
    if proc.returncode != 0 or not ended:
        raise MicroPatternError("rs274 rejected %s (exit %d): %s"
                                % (name, proc.returncode, " | ".join(problems) or
                                   "no PROGRAM_END"))
    return calls


@dataclass
class CheckResult:
    """What the read-back found (every field given: :func:`check_program` fills them all).

    holes: (k,) int64 planned point index of each drilled hole, in program order;
    problems: list of str (empty when the program is right); strokes, rotations,
    laser_shots: counts; max_position_error_mm, max_axis_error_deg: the worst deviation
    of a drilled hole from its planned pose; max_normal_error_deg: the largest angle
    between a hole's tool axis and its point's normal (grouped settings tilt it).
    """

    holes: np.ndarray
    problems: list
    strokes: int
    rotations: int
    laser_shots: int
    max_position_error_mm: float
    max_axis_error_deg: float
    max_normal_error_deg: float

    @property
    def ok(self):
        return not self.problems

    def as_dict(self):
        out = {"ok": self.ok, "holes": int(len(self.holes)), "problems": self.problems[:50],
               "n_problems": len(self.problems)}
        # Every field after holes and problems (counts, worst deviations) under its own name.
        out.update((f.name, getattr(self, f.name)) for f in fields(self)[2:])
        return out


def check_program(calls, plan, options, program=None, position_tol=READBACK_POSITION_TOL,
                  angle_tol=READBACK_ANGLE_TOL):
    """Check rs274's canonical calls of a program made by :func:`~.gcode.make_program`.

    calls: from :func:`run_rs274`; plan: the MachiningPlan; options: the GcodeOptions
    used; program: the :class:`~.gcode.Program` (for its safe height / swing radius).
    position_tol (mm) and angle_tol (deg) cover the 4-decimal printout.
    Returns :class:`CheckResult`.
    """
    opt = options.validated()
    replay = _Replay(plan, opt, program, position_tol)
    replay.run(calls)
    problems = replay.problems
    holes = _holes_from_strokes(replay.strokes, position_tol)
    if opt.cycle == "laser":
        found = [(p, ax, k) for p, ax, k in replay.shots]
        if replay.strokes and opt.laser_mode != "M62":
            problems.append("%d drilling feeds in a laser program" % len(replay.strokes))
    else:
        found = [(a1 + opt.depth * ax, ax, k) for a0, a1, ax, k in holes]
        if replay.shots:
            problems.append("%d dwells with the laser output on in a drilling program"
                            % len(replay.shots))
    match = _Match(plan, position_tol, angle_tol, problems)
    match.holes(found)
    if opt.cycle != "laser":
        match.strokes(holes, opt.clearance)
    order, matched, P = match.order, match.matched, match.P
    counts = np.bincount(matched[matched >= 0], minlength=len(P)) if len(P) else np.zeros(0)
    for i in np.flatnonzero(counts > 1).tolist():
        problems.append("hole %d drilled %d times" % (int(order[i]), int(counts[i])))
    missing = np.flatnonzero(counts == 0)
    if len(missing):
        problems.append("%d planned holes not drilled (first: %s)"
                        % (len(missing), order[missing[:5]].tolist()))
    done = matched[matched >= 0]
    if len(done) == len(P) and len(P) and not np.array_equal(done, np.arange(len(P))):
        problems.append("holes drilled in another order than planned")
    return CheckResult(order[done] if len(done) else np.zeros(0, dtype=np.int64), problems,
                       len(replay.strokes), replay.rotations, len(replay.shots),
                       match.max_pos, match.max_ax, match.max_n)


#: Canonical calls that switch the laser output (immediately, or with the next move).
_BITS = ("SET_AUX_OUTPUT_BIT", "CLEAR_AUX_OUTPUT_BIT", "SET_MOTION_OUTPUT_BIT",
         "CLEAR_MOTION_OUTPUT_BIT")


class _Replay:
    """The canonical calls replayed: rotations checked, feeds as strokes, laser shots."""

    def __init__(self, plan, opt, program, position_tol):
        prof = plan.solution.profile
        letters = "abc"
        ti = letters.index(prof.tilt_letter.lower()) if prof.tilt_letter.lower() in letters \
            else None
        ri = letters.index(prof.rot_letter.lower()) if prof.rot_letter.lower() in letters \
            else None
        if ti is None or ri is None:
            raise MicroPatternError("read-back handles rotary letters A, B, C only")
        self.prof, self.opt, self.ti, self.ri = prof, opt, ti, ri
        self.tcp_mode = opt.is_tcp
        self.S = np.asarray(prof.signs)
        self.O = np.asarray(prof.offset)
        self.r = np.asarray(prof.pivot)
        info = program.info if program is not None else {}
        self.safe_z = info.get("safe_z", plan.model.safe_z)
        self.radius = info.get("swing_radius")
        self.position_tol = position_tol
        self.problems = []
        self.strokes = []          # (start_part, end_part, axis, call number)
        self.shots = []            # (point_part, axis, call number)
        self.rotations = 0
        self.tcp_on = not (opt.dialect == "linuxcnc-tcp")   # linuxcnc-tcp: switched by M68 E3
        self.laser_on = False
        self.pending_motion_bit = None

    def to_part(self, pos):
        xyz = np.asarray(pos[:3], dtype=np.float64)
        t, c = pos[3 + self.ti], pos[3 + self.ri]
        if self.tcp_mode:
            return (xyz - self.O) * self.S
        return machine.forward(self.prof, xyz[None, :], [t], [c])[0]

    def axis_of(self, pos):
        return machine.tool_axes(self.prof, [pos[3 + self.ti]], [pos[3 + self.ri]])[0]

    def _switch(self, name, args):
        """Handle an output / dwell call; False when the call is something else."""
        if name == "SET_AUX_OUTPUT_VALUE" and len(args) >= 2 and args[0] == 3.0:
            self.tcp_on = args[1] >= 0.5
            return True
        if name not in _BITS or not (args and int(args[0]) == self.opt.laser_output):
            return False
        if name.endswith("_AUX_OUTPUT_BIT"):
            self.laser_on = name.startswith("SET")
        else:
            self.pending_motion_bit = name.startswith("SET")
        return True

    def run(self, calls):
        pos = None
        for k, (name, args) in enumerate(calls):
            if self._switch(name, args):
                continue
            if name == "DWELL":
                if self.laser_on and pos is not None:
                    self.shots.append((self.to_part(pos), self.axis_of(pos), k))
                continue
            if name not in _MOVES:
                continue
            new = tuple(float(a) for a in args[:6])
            if self.pending_motion_bit is not None:      # M62/M63 switch with the next move
                self.laser_on = self.pending_motion_bit
                self.pending_motion_bit = None
            if pos is not None:
                self._move(k, name, pos, new)
            pos = new

    def _move(self, k, name, pos, new):
        ti, ri, eps = self.ti, self.ri, GEOMETRIC_EPS
        turned = (abs(new[3 + ti] - pos[3 + ti]) > eps or abs(new[3 + ri] - pos[3 + ri]) > eps
                  or any(abs(new[3 + j] - pos[3 + j]) > eps for j in range(3)
                         if j not in (ti, ri)))
        if turned:
            self._rotation(k, name, pos, new)
        elif name == "STRAIGHT_FEED" and not (self.tcp_mode and not self.tcp_on):
            self._feed(k, pos, new)

    def _rotation(self, k, name, pos, new):
        self.rotations += 1
        if name != "STRAIGHT_TRAVERSE":
            self.problems.append("call %d: a feed turns the rotaries" % k)
        if any(abs(new[j] - pos[j]) > GEOMETRIC_EPS for j in range(3)):
            self.problems.append("call %d: a rotation moves X/Y/Z in the same block" % k)
        if self.tcp_mode and self.tcp_on:
            tip = (np.asarray(new[:3]) - self.O) * self.S
            dist = float(np.linalg.norm(tip - self.r))
            if self.radius is not None and dist < self.radius - CLEARANCE_EPS:
                self.problems.append("call %d: rotation with the tip %.4f mm from the pivot, "
                                     "inside the swing sphere of %.4f mm"
                                     % (k, dist, self.radius))
        elif not self.tcp_mode and new[2] < self.safe_z - CLEARANCE_EPS:
            self.problems.append("call %d: rotation at machine Z %.4f, below the safe height "
                                 "%.4f" % (k, new[2], self.safe_z))

    def _feed(self, k, pos, new):
        a0, a1 = self.to_part(pos), self.to_part(new)
        d = a1 - a0
        length = float(np.linalg.norm(d))
        if length > GEOMETRIC_EPS:
            axis = self.axis_of(new)
            along = float(d @ axis)
            off = float(np.linalg.norm(d - along * axis))
            if along > -GEOMETRIC_EPS or off > self.position_tol * 2:
                self.problems.append("call %d: a feed of %.4f mm that is not along -tool axis "
                                     "(%.4f mm off the axis)" % (k, length, off))
            elif not (self.laser_on and self.opt.cycle == "laser"):
                self.strokes.append((a0, a1, axis, k))


def _holes_from_strokes(strokes, position_tol):
    """Strokes -> holes [start, end, axis, call].

    Consecutive strokes on one axis line are one hole when each goes deeper or does not
    start from the hole's R point (G83 pecks, which LinuxCNC restarts 0.254 mm above the
    previous depth, and its last remnant peck); a stroke from the R point that goes no
    deeper drills the hole again.
    """
    holes = []
    for a0, a1, axis, k in strokes:
        if holes and float(holes[-1][2] @ axis) > 1 - GEOMETRIC_EPS:
            w = a0 - holes[-1][0]
            deeper = float((holes[-1][1] - a1) @ axis)
            from_r = float(np.linalg.norm(w)) < position_tol * 2
            if float(np.linalg.norm(w - (w @ axis) * axis)) < position_tol * 2 and \
                    (deeper > position_tol or not from_r):
                if deeper > 0:
                    holes[-1][1] = a1
                continue
        holes.append([a0, a1, axis, k])
    return holes


class _Match:
    """Found holes matched to the planned points (in machining order), with the errors."""

    def __init__(self, plan, position_tol, angle_tol, problems):
        sol = plan.solution
        self.plan, self.position_tol, self.angle_tol = plan, position_tol, angle_tol
        self.problems = problems
        self.order = order = np.asarray(plan.order, dtype=np.int64)
        self.P = sol.points[order]
        orient = np.asarray(sol.orientation, dtype=np.float64)[order]
        self.orient = orient / np.linalg.norm(orient, axis=1)[:, None]
        normals = np.asarray(sol.normals, dtype=np.float64)[order]
        self.normals = normals / np.linalg.norm(normals, axis=1)[:, None]
        self.matched = np.zeros(0, dtype=np.int64)
        self.max_pos = self.max_ax = self.max_n = 0.0
        self.found = []

    def holes(self, found):
        """Match every found hole (point, axis, call) to its nearest planned point."""
        self.found = found
        self.matched = np.full(len(found), -1, dtype=np.int64)
        if not (len(found) and len(self.P)):
            return
        order, problems, tol = self.order, self.problems, self.angle_tol
        pts = np.array([f[0] for f in found])
        dist, nearest = cKDTree(self.P).query(pts)
        for j, (pt, ax, k) in enumerate(found):
            i = int(nearest[j])
            if dist[j] > self.position_tol:
                problems.append("call %d: a hole at %s is %.4f mm from the nearest planned "
                                "point" % (k, np.round(pt, 4).tolist(), dist[j]))
                continue
            self.matched[j] = i
            ang = float(np.degrees(np.arccos(np.clip(ax @ self.orient[i], -1, 1))))
            nerr = float(np.degrees(np.arccos(np.clip(ax @ self.normals[i], -1, 1))))
            self.max_pos = max(self.max_pos, float(dist[j]))
            self.max_ax = max(self.max_ax, ang)
            self.max_n = max(self.max_n, nerr)
            if ang > tol:
                problems.append("call %d: hole %d drilled %.4f° off its planned axis"
                                % (k, int(order[i]), ang))
            if nerr > self.plan.tolerance + tol:
                problems.append("call %d: hole %d drilled %.4f° off its normal (tolerance "
                                "%g°)" % (k, int(order[i]), nerr, self.plan.tolerance))

    def strokes(self, holes, clearance):
        """Every matched drilling stroke starts at the clearance above the surface."""
        if not (len(self.found) and len(self.P)):
            return
        for j, (a0, a1, ax, k) in enumerate(holes):
            i = self.matched[j]
            if i < 0:
                continue
            start = float((a0 - self.P[i]) @ ax)
            if abs(start - clearance) > self.position_tol * 2:
                self.problems.append("call %d: hole %d's stroke starts %.4f mm above the "
                                     "surface, not at the clearance %g"
                                     % (k, int(self.order[i]), start, clearance))


def check_file(path, plan, options, program=None, **kwargs):
    """:func:`run_rs274` then :func:`check_program`."""
    return check_program(run_rs274(path), plan, options, program, **kwargs)

"""Solving a machine profile: program words and machine XYZ of every point, limits applied.

:func:`solve` (points, normals, profile) is the one machine path: the thesis
kinematics is the profile ``thesis`` (docs/kinematics.md), any other machine a
profile file.  :func:`candidates` gives both solutions of every point with their
limit tests; :func:`solve_candidates` picks one along a visiting order (branch,
unwinding, held rots).  The word <-> XYZ formulas live in :mod:`.kinematics`.

Units: mm for points and translations, degrees for angles; nothing here imports
FreeCAD.
"""

import math
from dataclasses import dataclass
from typing import Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from .errors import MicroPatternError
from .kinematics import (PARALLEL_TOLERANCE, as_vectors, atan2_deg, check_offset,
                         check_signs, forward, inverse, inverse_terms, iso_angles,
                         orientation_matrices, table_terms, tool_axes, unit_vectors, wrap180,
                         wrap_into)
from .machine_report import CSV_COLUMNS
from .profiles import MachineProfile, builtin_names
from .profiles import load_profile as _load_profile
from .tolerances import LIMIT_EPS, ROUNDING_EPS

#: Names callers use as ``machine.X``: the solver's and, re-exported, the kinematics'.
__all__ = ["CSV_COLUMNS", "LIMIT_EPS", "PARALLEL_TOLERANCE", "Candidates", "MachineSolution",
           "atan2_deg", "candidates", "check_offset", "check_signs", "forward", "get_profile",
           "inverse", "iso_angles", "load_profile", "orientation_matrices", "profile_names",
           "solve", "solve_candidates", "table_terms", "tool_axes", "wrap_into"]

#: A profile as the solver takes it: a MachineProfile, a built-in name or a file path.
ProfileSpec = Union[MachineProfile, str, dict]


class _Reachability:
    """Shared by the solution types: which points the machine can reach.

    ``reachable``: (N,) bool.
    """

    @property
    def excluded_index(self):
        """(k,) int64 indices of the points the machine cannot reach."""
        return np.flatnonzero(~self.reachable)

    @property
    def n_excluded(self):
        return int(np.count_nonzero(~self.reachable))


@dataclass
class _PointWords:
    """The fields both solution types start with: the profile, the points and their words.

    points, normals: (N, 3) the CAD inputs; orientation: (N, 3) the normals the rotary
    setting was made for (a group's representative when normals were grouped); tilt, rot:
    float64 degrees, the program words ((N,) in a solution, (2, N) in the candidates).
    """

    profile: object
    points: np.ndarray
    normals: np.ndarray
    orientation: np.ndarray
    tilt: np.ndarray
    rot: np.ndarray


@dataclass
class MachineSolution(_PointWords, _Reachability):
    """Program words and machine XYZ of every point for one profile.

    tilt, rot:   (N,) float64 degrees, the program words (unwound along ``sequence``).
    branch:      (N,) int8: 0 = tilt word >= 0 solution, 1 = the other; -1 unreachable.
    machine_xyz: (N, 3) float64 mm (3+2 machine coordinates, see :func:`inverse`).
    reachable:   (N,) bool; ``reasons`` maps the index of every unreachable point to why.
    sequence:    (k,) int64, the reachable points in visiting order (continuity order).
    profile, points, normals, orientation: see :class:`_PointWords`.
    """

    branch: np.ndarray
    machine_xyz: np.ndarray
    reachable: np.ndarray
    reasons: dict
    sequence: np.ndarray
    max_tilt: Optional[float] = None

    @property
    def count(self):
        return len(self.tilt)

    @property
    def iso(self):
        """(iso_tilt, iso_rot) degrees, ISO 841 readout of the words."""
        return iso_angles(self.profile, self.tilt, self.rot)

    def tool_axes(self):
        """(N, 3) tool axes in CAD coordinates of the commanded words."""
        return tool_axes(self.profile, self.tilt, self.rot)

    # The thesis CSV's names for columns 4 and 5: rot (about Z) and tilt words.
    @property
    def b_deg(self):
        return self.rot

    @property
    def a_deg(self):
        return self.tilt

    @property
    def max_a(self):
        """``max_tilt`` under the thesis' name (its CSV and report say "maximum A")."""
        return self.max_tilt

    @property
    def signs(self):
        return tuple(float(c) for c in self.profile.signs)

    @property
    def offset(self):
        return tuple(float(c) for c in self.profile.offset)

    def excluded_points(self, limit=None):
        """The first ``limit`` (all when None) unreachable points as JSON-ready dicts:
        {index, point, normal, <tilt>_deg, <rot>_deg (the branch-0 words), reason}."""
        idx = self.excluded_index
        if limit is not None:
            idx = idx[:limit]
        tl, rl = self.profile.tilt_letter.lower(), self.profile.rot_letter.lower()
        out = []
        for i in idx.tolist():
            out.append({"index": i, "point": self.points[i].tolist(),
                        "normal": self.normals[i].tolist(),
                        tl + "_deg": float(self.tilt[i]), rl + "_deg": float(self.rot[i]),
                        "reason": self.reasons.get(i, "unreachable")})
        return out

    @property
    def excluded(self):
        return self.excluded_points()


def _limit_text(pair, unit="°"):
    lo, hi = pair
    f = lambda v: ("%g" % v) if np.isfinite(v) else ("-inf" if v < 0 else "inf")  # noqa: E731
    return "[%s, %s]%s" % (f(lo), f(hi), unit)


def _rot_options(rb, lo, hi, mode):
    """Feasibility of rot words rb (N,): bool (N,) - some rb + 360 k lies in [lo, hi]."""
    if mode == "wrapped" or not (np.isfinite(lo) and np.isfinite(hi)):
        return np.ones(rb.shape, dtype=bool)
    k = np.ceil((lo - rb) / 360.0 - ROUNDING_EPS)
    return rb + 360.0 * k <= hi + LIMIT_EPS


@dataclass
class Candidates(_PointWords):
    """Both solutions of every point, before a visiting order picks one.

    tilt, rot: (2, N) program words of branch 0 (tilt >= 0) and branch 1, rot in
    (-180, 180]; xyz: (2, N, 3) machine XYZ; feasible: (2, N) bool (tilt, rot and linear
    limits; parallel normals are checked once their rot is known); tilt_ok, rot_ok,
    lin_ok: (2, N) the separate tests; parallel: (N,) normal parallel to Z (rot free).
    """

    xyz: np.ndarray
    terms: list
    feasible: np.ndarray
    tilt_ok: np.ndarray
    rot_ok: np.ndarray
    lin_ok: np.ndarray
    parallel: np.ndarray
    tilt_limits: Tuple[float, float]
    max_tilt: Optional[float] = None

    @property
    def reachable(self):
        """(N,) bool: some solution is inside every limit (parallel normals at rot 0)."""
        return self.feasible[0] | self.feasible[1]

    def preferred_branch(self):
        """(N,) int8: the branch feasible for more of the points where it is feasible,
        else the other; -1 where neither is."""
        counts = self.feasible.sum(axis=1)
        first = 1 if counts[1] > counts[0] else 0
        out = np.where(self.feasible[first], first, np.where(self.feasible[1 - first],
                                                             1 - first, -1))
        return out.astype(np.int8)

    def pick(self, branch):
        """(tilt, rot, xyz) of the given per-point branch (N,) (0 where branch is -1)."""
        b = np.where(np.asarray(branch) == 1, 1, 0)
        idx = np.arange(len(b))
        return self.tilt[b, idx], self.rot[b, idx], self.xyz[b, idx]


def candidates(points, normals, profile="thesis", orientation=None, max_tilt=None):
    """Both solutions of every point with their limit tests (see :class:`Candidates`)."""
    prof = _load_profile(profile)
    p = as_vectors("points", points)
    n = as_vectors("normals", normals)
    if len(p) != len(n):
        raise MicroPatternError("%d points but %d normals" % (len(p), len(n)))
    o = n if orientation is None else as_vectors("orientation normals", orientation)
    if len(o) != len(n):
        raise MicroPatternError("%d orientation normals for %d points" % (len(o), len(n)))
    unit_vectors(n)                    # zero-length normals are an error
    if max_tilt is not None:
        max_tilt = float(max_tilt)
        if not 0.0 <= max_tilt <= 180.0:
            raise MicroPatternError("maximum %s must be between 0 and 180 deg, got %g"
                                    % (prof.tilt_letter, max_tilt))
    s = prof.sense_sign
    t, c, ct, st, cr, sr, parallel = table_terms(o, prof.topology)
    tlo, thi = prof.tilt_limits
    if max_tilt is not None:
        tlo, thi = max(tlo, -max_tilt), min(thi, max_tilt)
    rlo, rhi = prof.rot_limits

    # Table angles (t, c) give words s*(t, c); the other solution is (-t, c + 180).
    # Branch 0 has the tilt word >= 0: in the ISO sense that is the table's second solution.
    flip0 = s < 0
    tilt_w = np.stack([t, -t])
    rot_a = s * c
    rot_b = s * (c + 180.0)
    rot_w = np.stack([rot_b, rot_a]) if flip0 else np.stack([rot_a, rot_b])
    rot_w = wrap180(rot_w)
    if not flip0:
        rot_w[0] = c        # atan2's own value in (-180, 180]: the thesis CSV exactly
    rot_w = np.where(parallel[None, :], 0.0, rot_w) + 0.0
    terms = []
    for b in (0, 1):
        second = (b == 1) != flip0
        terms.append((ct, -st if second else st, -cr if second else cr,
                      -sr if second else sr))
    tilt_ok = (tilt_w >= tlo - LIMIT_EPS) & (tilt_w <= thi + LIMIT_EPS)
    rot_ok = np.stack([_rot_options(rot_w[b], rlo, rhi, prof.rot_mode) | parallel
                       for b in (0, 1)])
    xyz = np.stack([inverse_terms(prof, p, terms[b]) for b in (0, 1)])
    lin_ok = np.ones((2, len(p)), dtype=bool)
    for axis, (lo, hi) in enumerate(prof.linear_limits):
        lin_ok &= (xyz[:, :, axis] >= lo - LIMIT_EPS) & (xyz[:, :, axis] <= hi + LIMIT_EPS)
    feasible = tilt_ok & rot_ok & lin_ok
    return Candidates(prof, p, n, o, tilt_w, rot_w, xyz, terms, feasible, tilt_ok, rot_ok,
                      lin_ok, parallel, (tlo, thi), max_tilt)


def solve(points: ArrayLike, normals: ArrayLike, profile: ProfileSpec = "thesis",
          sequence: Optional[ArrayLike] = None, orientation: Optional[ArrayLike] = None,
          max_tilt: Optional[float] = None, start: Tuple[float, float] = (0.0, 0.0),
          prefer_branch: Optional[int] = None) -> "MachineSolution":
    """Program words and machine XYZ of every point (docs/kinematics.md), limits applied.

    Parameters
    ----------
    points, normals : (N, 3) float64
        mm / directions in CAD coordinates.
    profile : MachineProfile, str or dict
        A profile or a profile name / file / data (``thesis``: the thesis kinematics).
    sequence : (N,) int64 or None
        Visiting order for continuity (default: index order); rot words are unwound
        from the previous point (nearest turn inside the limits), the branch whose rotary
        move from the previous point is shortest is kept (ties: the previous branch),
        and the rot is held where the normal is parallel to Z (profile.parallel_rot ==
        "hold"; "zero" puts 0 there, as the thesis).
    orientation : (N, 3) float64 or None
        Normals to set the rotaries for (a group's shared normal); default ``normals``.
    max_tilt : float or None
        Degrees, |tilt| <= max_tilt as well (the thesis' "maximum A").
    start : (tilt, rot)
        Words (deg) before the first point.
    prefer_branch : 0, 1 or None
        The branch to start from (default: the one more points can use).

    Returns
    -------
    MachineSolution
        Every unreachable point has a reason.

    Raises
    ------
    MicroPatternError
        Bad shapes, non-finite values, zero-length normals, a bad profile, max_tilt
        outside [0, 180] or a sequence that is not a permutation.
    """
    cand = candidates(points, normals, profile, orientation, max_tilt)
    return solve_candidates(cand, sequence, start, prefer_branch)


def solve_candidates(cand, sequence=None, start=(0.0, 0.0), prefer_branch=None):
    """:func:`solve` on precomputed :class:`Candidates`."""
    prof, p = cand.profile, cand.points
    N = len(p)
    seq = np.arange(N) if sequence is None else np.asarray(sequence, dtype=np.int64).reshape(-1)
    if len(seq) != N or (N and not np.array_equal(np.sort(seq), np.arange(N))):
        raise MicroPatternError("sequence must be a permutation of the %d point indices" % N)
    tilt_w, rot_w, xyz, parallel = cand.tilt, cand.rot, cand.xyz, cand.parallel
    # parallel normals: XYZ depends on the rot they get; the walk checks them
    feasible = cand.tilt_ok & cand.rot_ok & (cand.lin_ok | parallel[None, :])
    rlo, rhi = prof.rot_limits
    wrap_lo = rlo if np.isfinite(rlo) else 0.0
    wrap_hi = rhi if np.isfinite(rhi) else np.nextafter(360.0, 0.0)
    if prefer_branch is None:
        counts = feasible.sum(axis=1)
        prefer_branch = 1 if counts[1] > counts[0] else 0

    both = feasible[0] & feasible[1] & ~parallel
    lin_limited = not all(np.isinf(v) for pair in prof.linear_limits for v in pair)
    need_walk = (prof.rot_mode == "unwound" or bool(both.any())
                 or (bool(parallel.any()) and (prof.parallel_rot == "hold" or lin_limited)))
    if not need_walk:
        first = np.where(feasible[0], 0, np.where(feasible[1], 1, -1)).astype(np.int8)
        pick = first == 1
        tilt_out = np.where(pick, tilt_w[1], tilt_w[0])
        rot_out = wrap_into(np.where(pick, rot_w[1], rot_w[0]), wrap_lo, wrap_hi)
        xyz_out = np.where(pick[:, None], xyz[1], xyz[0])
        branch = first
    else:
        tilt_out, rot_out, branch, xyz_out = _walk(
            prof, p, seq, tilt_w, rot_w, feasible, parallel, xyz, start, prefer_branch)

    reachable = branch >= 0
    reasons = {}
    for i in np.flatnonzero(~reachable).tolist():
        reasons[i] = _reason(prof, tilt_w[:, i], rot_w[:, i], xyz[:, i], cand.tilt_ok[:, i],
                             cand.rot_ok[:, i], cand.lin_ok[:, i], cand.max_tilt,
                             cand.tilt_limits, parallel[i])
        tilt_out[i] = tilt_w[0, i]
        rot_out[i] = rot_w[0, i]
        xyz_out[i] = xyz[0, i]
    visit = seq[reachable[seq]]
    return MachineSolution(prof, p, cand.normals, cand.orientation, tilt_out + 0.0,
                           rot_out + 0.0, branch, xyz_out + 0.0, reachable, reasons, visit,
                           cand.max_tilt)


def _walk(prof, p, seq, tilt_w, rot_w, feasible, parallel, xyz, start, prefer_branch):
    """The sequential pass: branch choice, unwinding and held rots along ``seq``.

    Plain Python floats in a tight loop (about 4 µs a point): the choice at each point
    depends on the words chosen for the previous one.  Returns (tilt (N,), rot (N,),
    branch (N,) int8, machine XYZ (N, 3) mm).
    """
    walker = _Walker(prof, p, tilt_w, rot_w, feasible, parallel)
    B, TO, RO = walker.run(seq, start, prefer_branch)
    branch = np.asarray(B, dtype=np.int8)
    tilt_out = np.asarray(TO, dtype=np.float64)
    rot_out = np.asarray(RO, dtype=np.float64)
    # XYZ from the exact component terms; held rots from their angle
    xyz_out = np.where((branch == 1)[:, None], xyz[1], xyz[0])
    held = parallel & (branch >= 0)
    if held.any():
        xyz_out[held] = inverse(prof, p[held], tilt_out[held], rot_out[held])
    return tilt_out, rot_out, branch, xyz_out


class _Walker:
    """The state of :func:`_walk`: the profile's limits as plain floats, words as lists."""

    def __init__(self, prof, p, tilt_w, rot_w, feasible, parallel):
        self.prof, self.p = prof, p
        rlo, rhi = prof.rot_limits
        self.rlo, self.rhi = rlo, rhi
        self.wrapped = prof.rot_mode == "wrapped"
        self.wlo = rlo if math.isfinite(rlo) else 0.0
        self.whi = rhi if math.isfinite(rhi) else math.nextafter(360.0, 0.0)
        self.inv_vt, self.inv_vr = 1.0 / prof.tilt_speed, 1.0 / prof.rot_speed
        self.hold = prof.parallel_rot == "hold"
        self.lin = prof.linear_limits
        self.lin_check = not all(math.isinf(v) for pair in self.lin for v in pair)
        self.finite_r = math.isfinite(rlo) and math.isfinite(rhi)
        self.T = (tilt_w[0].tolist(), tilt_w[1].tolist())
        self.R = (rot_w[0].tolist(), rot_w[1].tolist())
        self.F = (feasible[0].tolist(), feasible[1].tolist())
        self.P = parallel.tolist()
        self.n = p.shape[0]

    def run(self, seq, start, prefer_branch):
        """(branch, tilt, rot) lists along ``seq`` from the words ``start``."""
        B = [-1] * self.n
        TO = list(self.T[0])
        RO = list(self.R[0])
        prev_t, prev_r = float(start[0]), float(start[1])
        prev_b = int(prefer_branch)
        inv_vt, inv_vr = self.inv_vt, self.inv_vr
        for i in seq.tolist():
            best_cost = None
            for b in (prev_b, 1 - prev_b):          # the previous branch wins ties
                if not self.F[b][i]:
                    continue
                tw = self.T[b][i]
                if self.P[i]:
                    r = self._held_rot(i, tw, prev_r)
                    if r is None:
                        continue
                    dr = abs(r - prev_r)
                else:
                    r, dr = self._rot_move(self.R[b][i], prev_r)
                cost = max(abs(tw - prev_t) * inv_vt, dr * inv_vr)
                if best_cost is None or cost < best_cost - ROUNDING_EPS:
                    best_cost, best_b, best_t, best_r = cost, b, tw, r
            if best_cost is None:
                continue
            B[i] = best_b
            TO[i] = best_t
            RO[i] = best_r
            prev_t, prev_r, prev_b = best_t, best_r, best_b
        return B, TO, RO

    def _wrap(self, r):
        wlo = self.wlo
        if not wlo <= r <= self.whi:
            r -= 360.0 * math.floor((r - wlo) / 360.0)
            if r >= wlo + 360.0:
                r -= 360.0
        return r

    def _held_rot(self, i, tw, prev_r):
        """The rot of a normal parallel to Z (held or 0), or None where XYZ leaves the limits."""
        r = prev_r if self.hold else 0.0
        if self.wrapped:
            r = self._wrap(r)
        elif self.finite_r:
            r = min(max(r, self.rlo), self.rhi)
        if self.lin_check:
            eps = LIMIT_EPS
            q = inverse(self.prof, self.p[i:i + 1], [tw], [r])[0]
            if not all(lo - eps <= q[a] <= hi + eps for a, (lo, hi) in enumerate(self.lin)):
                return None
        return r

    def _rot_move(self, target, prev_r):
        """(rot word, rot travel) reaching ``target`` from ``prev_r``: wrapped or unwound."""
        if self.wrapped:
            r = self._wrap(target)
            dr = abs(r - prev_r) % 360.0
            return r, min(dr, 360.0 - dr)
        r = target + 360.0 * math.floor((prev_r - target) / 360.0 + 0.5)
        if self.finite_r:
            eps = LIMIT_EPS
            if r > self.rhi + eps:
                r -= 360.0 * math.ceil((r - self.rhi - eps) / 360.0)
            if r < self.rlo - eps:
                r += 360.0 * math.ceil((self.rlo - eps - r) / 360.0)
        return r, abs(r - prev_r)


def _reason(prof, tw, rw, xyz, tilt_ok, rot_ok, lin_ok, max_tilt, tilt_limits, parallel):
    tl, rl = prof.tilt_letter, prof.rot_letter
    t = abs(float(tw[0]))
    if max_tilt is not None and t > max_tilt + LIMIT_EPS:
        return "%s = %.1f° exceeds the maximum %s of %g°" % (tl, t, tl, max_tilt)
    parts = []
    for b in (0, 1):
        head = "%s %.3f°, %s %.3f°" % (tl, tw[b], rl, rw[b])
        if not tilt_ok[b]:
            parts.append("%s: %s outside the %s limits %s"
                         % (head, tl, tl, _limit_text(tilt_limits)))
        elif not rot_ok[b]:
            parts.append("%s: no turn of %s inside the %s limits %s"
                         % (head, rl, rl, _limit_text(prof.rot_limits)))
        elif not lin_ok[b] or parallel:
            bad = []
            for a, (lo, hi) in enumerate(prof.linear_limits):
                v = float(xyz[b][a])
                if not (lo - LIMIT_EPS <= v <= hi + LIMIT_EPS):
                    bad.append("%s = %.3f mm outside %s" % ("XYZ"[a], v,
                                                          _limit_text((lo, hi), " mm")))
            parts.append("%s: %s" % (head, ", ".join(bad) or "machine XYZ outside the limits"))
    if parallel and len(parts) == 2 and abs(tw[0]) in (0.0, 180.0):
        parts = parts[:1]           # both solutions are the same pose
    return "no solution inside the limits: " + "; ".join(parts)


def profile_names():
    """Names of the built-in machine profiles, ``thesis`` first."""
    names = builtin_names()
    return ["thesis"] + [n for n in names if n != "thesis"]


def load_profile(spec="thesis"):
    """A :class:`~.profiles.MachineProfile` by built-in name, file, dict (see
    :func:`~.profiles.load_profile`)."""
    return _load_profile(spec)



get_profile = load_profile

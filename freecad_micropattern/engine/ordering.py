"""Machining order: shared rotary settings, nearest neighbour + 2-opt, a time model.

Every rotation of a 3+2 program forces a retract to a height that clears the
part's swing, so the order is built in two levels (docs/kinematics.md, "Ordering"):

1. **Groups.** Points whose normals agree within ``tolerance`` degrees share
   one rotary setting (0 = equal settings only, to 1e-9).  A group's setting
   is its members' mean normal when every member is within the tolerance of
   it, else the normal of the point that founded the group.
2. **Within a group** the holes are joined by nearest neighbour on the
   machine XY rapid time, then improved by 2-opt.
3. **Between groups** the groups are ordered by nearest neighbour on rotary
   time + XY time between group centres, improved by 2-opt; each group's path
   is entered from its nearer end.
4. A final **windowed 2-opt** runs over the whole hole sequence with the
   pair cost of the time model (a move between groups pays retract, rotation,
   XY and descent; inside a group only XY).

2-opt is *windowed*: a move reverses at most ``window`` consecutive positions
(default 40), all moves of one length are evaluated at once (numpy) and the
non-overlapping improving ones applied together; passes repeat until nothing
improves by more than 1e-5 of the path's cost, or the *time box*
(``time_budget`` seconds for the whole optimisation, default 4 s) runs out.
The zig-zag order is a seed too: the final 2-opt starts from whichever of
the grouped tour and the zig-zag costs less, so "optimise" is never worse
than "zigzag" in the pair cost.

The costs are seconds of the time model (:class:`TimeModel`, :func:`modelled_time`);
:mod:`.time_model` says what it counts.  It is the 3+2 program's model, and a TCP
program's order is planned with it too.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import machine
from .errors import MicroPatternError, check_choice
from .profiles import load_profile
from .time_model import (TimeModel, _rot_distance, modelled_time, safe_height, swing_height,
                         swing_radius, time_model)
from .tours import (DEFAULT_WINDOW, _typical_step, nearest_neighbour, serpentine, two_opt,
                    zigzag_order)
from .tolerances import ROUNDING_EPS

#: Public names, with the time model's (:mod:`.time_model`) and the tours' (:mod:`.tours`).
__all__ = ["BIG_GROUP", "DEFAULT_TIME_BUDGET", "DEFAULT_WINDOW", "ORDERS", "MachiningPlan",
           "TimeModel", "group_normals", "modelled_time", "nearest_neighbour", "optimise_order",
           "plan_machining", "safe_height", "serpentine", "swing_height", "swing_radius",
           "time_model", "two_opt", "zigzag_order"]

ORDERS = ("none", "zigzag", "optimise")

#: Normals this close (after rounding to 1e-12) count as one setting at tolerance 0.
_EXACT_DECIMALS = 12

DEFAULT_TIME_BUDGET = 4.0
#: Groups with this many holes get nearest neighbour + 2-opt of their own; smaller ones a
#: serpentine, which the final 2-opt over the whole sequence then improves.
BIG_GROUP = 64


# ---------------------------------------------------------------- groups

def group_normals(normals, tolerance=0.0):
    """Groups of normals that can share one rotary setting.

    normals: (N, 3) float64.  tolerance: degrees; 0 groups equal normals only (rounded
    to 1e-12).  Returns (group (N,) int64 in 0..G-1, representative (G, 3) unit normals)
    with every member within ``tolerance`` of its representative.
    """
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    N = len(n)
    if N == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    u = n / np.linalg.norm(n, axis=1)[:, None]
    tol = float(tolerance or 0.0)
    if tol < 0 or tol >= 90:
        raise MicroPatternError("orientation tolerance must be in [0, 90) deg, got %g" % tol)
    if tol == 0.0:
        key = np.round(u, _EXACT_DECIMALS) + 0.0
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
        group = group.reshape(-1).astype(np.int64)
        return group, u[first]
    chord = 2.0 * np.sin(np.radians(tol) / 2.0)
    tree = cKDTree(u)
    group = np.full(N, -1, dtype=np.int64)
    leaders = []
    # leaders in order of their position along a sorted sweep: neighbouring groups
    # then get neighbouring numbers (a better start for the group tour)
    sweep = np.lexsort((u[:, 2], u[:, 1], u[:, 0]))
    for i in sweep.tolist():
        if group[i] >= 0:
            continue
        g = len(leaders)
        leaders.append(i)
        members = np.asarray(tree.query_ball_point(u[i], chord * (1 + ROUNDING_EPS)),
                             dtype=np.int64)
        members = members[group[members] < 0]
        group[members] = g
    leaders = np.asarray(leaders, dtype=np.int64)
    G = len(leaders)
    mean = np.zeros((G, 3))
    np.add.at(mean, group, u)
    mean /= np.linalg.norm(mean, axis=1)[:, None]
    cos_tol = np.cos(np.radians(tol)) - ROUNDING_EPS
    worst = np.full(G, 1.0)
    np.minimum.at(worst, group, np.einsum("ij,ij->i", u, mean[group]))
    rep = np.where((worst >= cos_tol)[:, None], mean, u[leaders])
    return group, rep


# ---------------------------------------------------------------- the optimiser

@dataclass
class _Costs:
    """Per-hole data of the pair cost (seconds)."""

    x: np.ndarray
    y: np.ndarray
    group: np.ndarray
    kz: np.ndarray            # per group: (safe_z - clearance plane) / vz, retract one way
    gt: np.ndarray            # per group tilt word
    gr: np.ndarray            # per group rot word
    vx: float
    vy: float
    vt: float
    vr: float
    wrapped_all: bool = True

    def xy(self, a, b):
        return np.maximum(np.abs(self.x[a] - self.x[b]) / self.vx,
                          np.abs(self.y[a] - self.y[b]) / self.vy)

    def rot(self, ga, gb):
        dt = np.abs(self.gt[ga] - self.gt[gb]) / self.vt
        dr = _rot_distance(self.gr[ga], self.gr[gb], True) / self.vr
        return np.maximum(dt, dr)

    def pair(self, a, b):
        ga, gb = self.group[a], self.group[b]
        between = self.kz[ga] + self.kz[gb] + self.rot(ga, gb)
        return self.xy(a, b) + np.where(ga == gb, 0.0, between)


def optimise_order(xyz, group, tilt, rot, model, time_budget=DEFAULT_TIME_BUDGET,
                   window=DEFAULT_WINDOW, seeds=()):
    """An order of the holes for the time model (see the module docstring).

    xyz: (N, 3) machine XYZ of each hole at its group's setting; group: (N,) int64;
    tilt, rot: (N,) the group's words (equal within a group); model: TimeModel;
    time_budget: seconds for the whole optimisation (the 2-opt passes stop when it is
    spent); seeds: other orders (e.g. the zig-zag) - the cheapest of them and the
    grouped tour gets the final 2-opt.  Returns (N,) int64.
    """
    t0 = time.perf_counter()
    deadline = t0 + float(time_budget) if time_budget else None
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    N = len(xyz)
    if N == 0:
        return np.zeros(0, dtype=np.int64)
    group = np.asarray(group, dtype=np.int64)
    G = int(group.max()) + 1
    first = np.full(G, -1, dtype=np.int64)
    first[group[::-1]] = np.arange(N)[::-1]
    gt = np.asarray(tilt, dtype=np.float64)[first]
    gr = np.asarray(rot, dtype=np.float64)[first]
    vx, vy, vz = (v / 60.0 for v in model.rapid)
    top = xyz[:, 2] + model.clearance
    zc = np.full(G, -np.inf)
    np.maximum.at(zc, group, top)
    kz = np.abs(model.safe_z - zc) / vz
    costs = _Costs(xyz[:, 0], xyz[:, 1], group, kz, gt, gr, vx, vy,
                   model.tilt_speed / 60.0, model.rot_speed / 60.0)

    paths = _group_paths(costs, group, G, t0, deadline, time_budget, window)
    gorder = _group_tour(costs, group, G, gt, gr, kz, t0, deadline, time_budget, window)
    tour = _concatenate(costs, paths, gorder)
    return _final_two_opt(costs, tour, seeds, N, deadline, window)


def _group_paths(costs, group, G, t0, deadline, time_budget, window):
    """1. Paths inside the groups: a serpentine for all of them at once (in XY time
    units), nearest neighbour + 2-opt for the big ones.  Returns G arrays of holes."""
    vx, vy = costs.vx, costs.vy
    sizes = np.bincount(group, minlength=G)
    step = _typical_step(costs.x / vx, costs.y / vy)
    base = serpentine(costs.x / vx, costs.y / vy, group, step)
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    paths = [base[bounds[g]:bounds[g + 1]] for g in range(G)]
    inner_deadline = None if deadline is None else t0 + time_budget / 3.0
    for g in np.flatnonzero(sizes >= BIG_GROUP).tolist():
        members = paths[g]
        feats = np.stack([costs.x[members] / vx, costs.y[members] / vy], axis=1)
        local = nearest_neighbour(feats, lambda a, b: costs.xy(members[a], members[b]),
                                  start=int(np.argmin(feats[:, 0] + feats[:, 1])))
        members = members[local]
        members = two_opt(members, costs.xy, window=window, deadline=inner_deadline,
                          max_passes=20)
        paths[g] = members
    return paths


def _group_tour(costs, group, G, gt, gr, kz, t0, deadline, time_budget, window):
    """2. The tour of the groups: rotary time + XY time between group centres."""
    if G <= 1:
        return np.zeros(1, dtype=np.int64)
    vx, vy = costs.vx, costs.vy
    cx = np.bincount(group, weights=costs.x, minlength=G) / np.bincount(group, minlength=G)
    cy = np.bincount(group, weights=costs.y, minlength=G) / np.bincount(group, minlength=G)

    def gcost(a, b):
        return (costs.rot(a, b) + kz[a] + kz[b]
                + np.maximum(np.abs(cx[a] - cx[b]) / vx, np.abs(cy[a] - cy[b]) / vy))

    rad = np.radians(gr)
    scale = 180.0 / np.pi / costs.vr
    feats = np.stack([gt / costs.vt, scale * np.cos(rad), scale * np.sin(rad),
                      cx / vx, cy / vy], axis=1)
    gstart = int(np.argmin(np.abs(gt) / costs.vt + _rot_distance(gr, 0.0, True) / costs.vr))
    gorder = nearest_neighbour(feats, gcost, start=gstart)
    gdeadline = None if deadline is None else t0 + 2.0 * time_budget / 3.0
    return two_opt(gorder, gcost, window=window, deadline=gdeadline)


def _concatenate(costs, paths, gorder):
    """3. The group paths in tour order, each entered from its nearer end."""
    out = []
    cur = None
    for g in gorder.tolist():
        path = paths[g]
        if cur is not None and len(path) > 1:
            d0 = costs.xy(np.array([cur]), path[:1])[0]
            d1 = costs.xy(np.array([cur]), path[-1:])[0]
            if d1 < d0:
                path = path[::-1]
        out.append(path)
        cur = int(path[-1])
    return np.concatenate(out)


def _final_two_opt(costs, tour, seeds, N, deadline, window):
    """4. The cheapest start (the grouped tour or a seed), then a windowed 2-opt over the
    holes with the full pair cost, in what is left of the box."""
    def total(t):
        return float(costs.pair(t[:-1], t[1:]).sum()) if len(t) > 1 else 0.0

    best = total(tour)
    for seed in seeds:
        seed = np.asarray(seed, dtype=np.int64)
        if len(seed) == N and total(seed) < best:
            tour, best = seed, total(seed)
    if deadline is None or time.perf_counter() < deadline:
        tour = two_opt(tour, costs.pair, window=window, deadline=deadline)
    return tour


# ---------------------------------------------------------------- the plan

@dataclass
class MachiningPlan:
    """A reachable, ordered pattern for one machine.

    solution: :class:`~.machine.MachineSolution` solved along ``order``; order: (k,) int64
    reachable point indices in machining order; group: (N,) int64 shared-setting group
    of every point (-1 unreachable); orientation: (N, 3) the normal each point's rotary
    setting is made for; times: modelled seconds for "raw" (pattern order), "zigzag"
    and "chosen" (see :func:`modelled_time`); model: the TimeModel.
    """

    solution: object
    order: np.ndarray
    group: np.ndarray
    orientation: np.ndarray
    mode: str
    tolerance: float
    model: TimeModel
    times: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def n_groups(self):
        g = self.group[self.group >= 0]
        return int(len(np.unique(g))) if len(g) else 0

    def report(self):
        """JSON-ready summary: mode, tolerance, groups, modelled times and speed-ups."""
        out = {"mode": self.mode, "tolerance_deg": self.tolerance, "groups": self.n_groups,
               "holes": int(len(self.order)), "model": self.model.as_dict(),
               "modelled_time_s": {k: v["total_s"] for k, v in self.times.items()},
               "rotations": {k: v["rotations"] for k, v in self.times.items()},
               "detail": self.times, "timings_s": self.timings}
        z = self.times.get("zigzag", {}).get("total_s")
        c = self.times.get("chosen", {}).get("total_s")
        if z and c:
            out["zigzag_over_chosen"] = z / c
        return out


def plan_machining(points, normals, profile="thesis", mode="optimise", tolerance=0.0,
                   rows=None, max_tilt=None, clearance=1.0, depth=0.05, dwell=0.0,
                   feed=None, time_budget=DEFAULT_TIME_BUDGET, window=DEFAULT_WINDOW,
                   compare=True):
    """Solve the machine, group the settings and order the holes.

    points, normals: (N, 3) CAD; profile: MachineProfile or name; mode: "none" (pattern
    order), "zigzag" or "optimise"; tolerance: degrees for shared settings; rows: (N,)
    pattern rows for the zig-zag; max_tilt: the thesis' maximum A; clearance, depth,
    dwell, feed: the cycle of the time model; compare: also model the raw and zig-zag
    orders.  Returns :class:`MachiningPlan`.
    """
    check_choice("order", mode, ORDERS)
    t0 = time.perf_counter()
    prof = load_profile(profile)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    N = len(p)
    ok = machine.candidates(p, n, prof, max_tilt=max_tilt).reachable
    idx = np.flatnonzero(ok)
    group, orient = _shared_settings(p, n, prof, idx, tolerance, max_tilt)
    cand = machine.candidates(p, n, prof, orientation=orient, max_tilt=max_tilt)
    pref = cand.preferred_branch()
    tilt0, rot0, xyz0 = cand.pick(pref)
    model = time_model(prof, p[ok] if ok.any() else p, clearance, depth, dwell, feed)
    timings = {"prepare": time.perf_counter() - t0}

    def full(seq):
        seq = np.asarray(seq, dtype=np.int64)
        seq = seq[ok[seq]]
        rest = np.flatnonzero(~ok)
        return seq, np.concatenate([seq, rest])

    orders = {}
    orders["raw"] = idx
    if mode in ("zigzag", "optimise") or compare:
        orders["zigzag"] = full(zigzag_order(p, rows))[0]
    if mode == "optimise":
        t1 = time.perf_counter()
        pos = np.full(N, -1, dtype=np.int64)
        pos[idx] = np.arange(len(idx))
        seeds = [pos[orders["zigzag"]]] if "zigzag" in orders else []
        sub = optimise_order(xyz0[idx], group[idx], tilt0[idx], rot0[idx], model,
                             time_budget=time_budget, window=window, seeds=seeds)
        orders["optimise"] = idx[sub]
        timings["optimise"] = time.perf_counter() - t1
    chosen_key = {"none": "raw", "zigzag": "zigzag", "optimise": "optimise"}[mode]
    solution, times = _solve_orders(cand, orders, full, pref, model, mode, chosen_key,
                                    compare, timings)
    timings["total"] = time.perf_counter() - t0
    return MachiningPlan(solution, solution.sequence, group, orient, mode, float(tolerance or 0),
                         model, times, timings)


def _shared_settings(p, n, prof, idx, tolerance, max_tilt):
    """(group (N,) int64, -1 unreachable; orientation (N, 3)): the shared rotary settings of
    the reachable points ``idx``."""
    N = len(p)
    orient = n.copy()
    group = np.full(N, -1, dtype=np.int64)
    if len(idx):
        g, rep = group_normals(n[idx], tolerance)
        if tolerance:
            # a representative outside the limits falls back to a member's own normal
            rep_c = machine.candidates(p[idx], rep[g], prof, max_tilt=max_tilt)
            bad = ~rep_c.reachable
            if bad.any():
                bad_groups = np.unique(g[bad])
                for bg in bad_groups.tolist():
                    members = np.flatnonzero(g == bg)
                    rep[bg] = n[idx[members[0]]] / np.linalg.norm(n[idx[members[0]]])
        group[idx] = g
        orient[idx] = rep[g]
    return group, orient


def _solve_orders(cand, orders, full, pref, model, mode, chosen_key, compare, timings):
    """(solution, times): every order asked for solved and modelled; the chosen one kept
    (with "optimise", the zig-zag when it models faster)."""
    times = {}
    prefer = int(np.bincount(pref[pref >= 0], minlength=2).argmax()) if (pref >= 0).any() else 0
    solutions = {}
    for key, seq in orders.items():
        # the zig-zag is always modelled with "optimise": the better of the two is kept
        if key != chosen_key and not compare and not (mode == "optimise" and key == "zigzag"):
            continue
        t1 = time.perf_counter()
        seq_ok, perm = full(seq)
        sol = machine.solve_candidates(cand, perm, prefer_branch=prefer)
        times[key] = modelled_time(sol.machine_xyz, sol.tilt, sol.rot, sol.sequence, model)
        timings["solve_" + key] = time.perf_counter() - t1
        solutions[key] = sol
    used = chosen_key
    if mode == "optimise" and times["zigzag"]["total_s"] < times["optimise"]["total_s"]:
        used = "zigzag"         # the optimiser's start is picked by an approximate cost
    solution = solutions[used]
    times["chosen"] = dict(times[used])
    times["chosen"]["order"] = mode if used == chosen_key else "optimise (kept the zig-zag)"
    if not compare:
        times = {k: v for k, v in times.items() if k in (chosen_key, "chosen")}
    return solution, times

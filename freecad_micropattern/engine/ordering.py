"""Machining order: shared rotary settings, nearest neighbour + 2-opt, a time model.

Every rotation of a 3+2 program forces a retract to a height that clears the
part's swing, so the order is built in two levels (KINEMATICS.md, "Ordering"):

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

The time model (:class:`TimeModel`, :func:`modelled_time`) counts coordinated
rapids (the slowest axis decides), rotations at ``safe_z`` with both
rotaries moving at once, the per-hole canned cycle (rapid to R, feed to
depth, dwell, rapid back) and the run's clearance plane (the G98 level: the
highest R plane of the holes sharing one setting in a row).  Times are in
seconds; speeds in the profile are mm/min and deg/min.  The model is the 3+2
program's: a TCP program makes the same joint moves (its retracts run along the
tool axis), so its order is planned with the same model.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import machine
from .errors import MicroPatternError
from .profiles import load_profile

ORDERS = ("none", "zigzag", "optimise")

#: Normals this close (after rounding to 1e-12) count as one setting at tolerance 0.
_EXACT_DECIMALS = 12

DEFAULT_WINDOW = 40
DEFAULT_TIME_BUDGET = 4.0
#: Groups with this many holes get nearest neighbour + 2-opt of their own; smaller ones a
#: serpentine, which the final 2-opt over the whole sequence then improves.
BIG_GROUP = 64


def _typical_step(x, y):
    """Median nearest-neighbour spacing of points (x, y), for serpentine rows."""
    pts = np.stack([x, y], axis=1)
    if len(pts) < 2:
        return 1.0
    sample = pts[:: max(1, len(pts) // 5000)]
    d, _ = cKDTree(pts).query(sample, k=2)
    step = float(np.median(d[:, 1]))
    return step if step > 0 else 1.0


# ---------------------------------------------------------------- time model

@dataclass(frozen=True)
class TimeModel:
    """Speeds and heights of the modelled machining time.

    rapid: (vx, vy, vz) mm/min; tilt_speed, rot_speed: deg/min; feed: mm/min;
    safe_z: machine Z for rotations (mm); clearance: R plane above each hole (mm);
    depth: below the surface (mm); dwell: s per hole; wrapped: the rot takes the short
    way (a wrapped rotary).
    """

    rapid: tuple = (1200.0, 1200.0, 1200.0)
    tilt_speed: float = 1800.0
    rot_speed: float = 1800.0
    feed: float = 100.0
    safe_z: float = 100.0
    clearance: float = 1.0
    depth: float = 0.05
    dwell: float = 0.0
    wrapped: bool = False

    def as_dict(self):
        return {"rapid_mm_min": list(self.rapid), "tilt_deg_min": self.tilt_speed,
                "rot_deg_min": self.rot_speed, "feed_mm_min": self.feed,
                "safe_z_mm": self.safe_z, "clearance_mm": self.clearance,
                "depth_mm": self.depth, "dwell_s": self.dwell}


def swing_radius(profile, points):
    """Radius about the pivot that clears the patterned points in every pose (mm):
    farthest point + twice the tilt-axis offset (tables) or the head's reach (heads)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(profile.pivot)
    far = float(np.linalg.norm(p - r, axis=1).max()) if len(p) else 0.0
    d = float(np.linalg.norm(profile.tilt_offset))
    if profile.is_head:
        return far
    return far + 2.0 * d


def swing_height(profile, points):
    """Machine Z that clears the patterned points' swing about the pivot (not clamped)."""
    sz = profile.signs[2]
    return float(sz * (profile.pivot[2] + swing_radius(profile, points) + profile.swing_margin)
                 + profile.offset[2])


def safe_height(profile, points):
    """Machine Z for rotations: the profile's ``safe_z``, else :func:`swing_height`, at
    most the machine's Z limit (the program then says so in a warning comment)."""
    if profile.safe_z is not None:
        return float(profile.safe_z)
    z = swing_height(profile, points)
    z_max = profile.linear_limits[2][1]
    return float(min(z, z_max)) if np.isfinite(z_max) else z


def time_model(profile, points, clearance=1.0, depth=0.05, dwell=0.0, feed=None):
    """The :class:`TimeModel` of ``profile`` for a pattern (safe_z from the points)."""
    return TimeModel(tuple(profile.rapid_mm_min), profile.tilt_speed, profile.rot_speed,
                     float(feed or profile.feed_mm_min), safe_height(profile, points),
                     float(clearance), float(depth), float(dwell),
                     profile.rot_mode == "wrapped")


def _rot_distance(a, b, wrapped):
    d = np.abs(np.asarray(a) - np.asarray(b))
    if wrapped:
        d = np.mod(d, 360.0)
        d = np.minimum(d, 360.0 - d)
    return d


def modelled_time(xyz, tilt, rot, sequence, model, start=(0.0, 0.0, 0.0, 0.0)):
    """Modelled machining time (s) of visiting ``sequence`` (indices into the arrays).

    xyz: (N, 3) machine XYZ mm; tilt, rot: (N,) program words deg (as the controller gets
    them: unwound along the sequence); model: :class:`TimeModel`; start: (x, y, tilt,
    rot) before the first hole (the tool at safe_z).  Returns a dict of seconds:
    total, rotations (count), rotate, retract (up to safe_z and back down), xy, cycle
    (per-hole vertical moves, feeds and dwells), runs, holes.
    """
    seq = np.asarray(sequence, dtype=np.int64)
    if len(seq) == 0:
        return {"total_s": 0.0, "rotations": 0, "rotate_s": 0.0, "retract_s": 0.0,
                "xy_s": 0.0, "cycle_s": 0.0, "runs": 0, "holes": 0}
    vx, vy, vz = (v / 60.0 for v in model.rapid)
    vt, vr = model.tilt_speed / 60.0, model.rot_speed / 60.0
    feed = model.feed / 60.0
    X = np.asarray(xyz, dtype=np.float64)[seq]
    T = np.asarray(tilt, dtype=np.float64)[seq]
    R = np.asarray(rot, dtype=np.float64)[seq]
    change = np.ones(len(seq), dtype=bool)
    change[1:] = (np.abs(np.diff(T)) > 1e-9) | (np.abs(np.diff(R)) > 1e-9)
    run_start = np.flatnonzero(change)
    run_id = np.cumsum(change) - 1
    top = X[:, 2] + model.clearance
    z_clear = np.maximum.reduceat(top, run_start)          # the run's G98 level
    zc = z_clear[run_id]
    # per hole: rapid down to R, feed to depth, dwell, rapid back to the clearance plane
    cycle = (2.0 * (zc - top) / vz + (model.clearance + model.depth) / feed
             + (model.clearance + model.depth) / vz + model.dwell)
    # XY moves: within a run at the clearance plane, between runs at safe_z
    prev_xy = np.vstack([np.asarray(start[:2], dtype=np.float64)[None, :], X[:-1, :2]])
    dxy = np.abs(X[:, :2] - prev_xy)
    xy = np.maximum(dxy[:, 0] / vx, dxy[:, 1] / vy)
    # rotations (at run starts) with the retract before and the descent after
    prev_t = np.concatenate([[start[2]], T[:-1]])
    prev_r = np.concatenate([[start[3]], R[:-1]])
    rot_t = np.maximum(np.abs(T - prev_t) / vt,
                       _rot_distance(R, prev_r, model.wrapped) / vr)[run_start]
    up_from = np.concatenate([[model.safe_z], z_clear[:-1]])
    retract = (np.abs(model.safe_z - up_from) + np.abs(model.safe_z - z_clear)) / vz
    # the end: retract from the last run, return the rotaries to the start
    end = (abs(model.safe_z - z_clear[-1]) / vz
           + max(abs(T[-1] - start[2]) / vt,
                 float(_rot_distance(R[-1], start[3], model.wrapped)) / vr))
    total = float(cycle.sum() + xy.sum() + rot_t.sum() + retract.sum() + end)
    return {"total_s": total, "rotations": int(len(run_start)), "rotate_s": float(rot_t.sum()),
            "retract_s": float(retract.sum()), "xy_s": float(xy.sum()),
            "cycle_s": float(cycle.sum()), "end_s": float(end), "runs": int(len(run_start)),
            "holes": int(len(seq))}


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
        members = np.asarray(tree.query_ball_point(u[i], chord * (1 + 1e-12)), dtype=np.int64)
        members = members[group[members] < 0]
        group[members] = g
    leaders = np.asarray(leaders, dtype=np.int64)
    G = len(leaders)
    mean = np.zeros((G, 3))
    np.add.at(mean, group, u)
    mean /= np.linalg.norm(mean, axis=1)[:, None]
    cos_tol = np.cos(np.radians(tol)) - 1e-12
    worst = np.full(G, 1.0)
    np.minimum.at(worst, group, np.einsum("ij,ij->i", u, mean[group]))
    rep = np.where((worst >= cos_tol)[:, None], mean, u[leaders])
    return group, rep


# ---------------------------------------------------------------- zig-zag

def zigzag_order(points, rows=None):
    """Zig-zag by rows: rows in order, every other row reversed.

    points: (N, 3); rows: (N,) row number of each point (the pattern's slicing
    level; points of a row keep their order along the row).  Without rows, the points
    are rastered along their two longest principal directions at the median spacing.
    Returns (N,) int64 indices.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = len(p)
    if N == 0:
        return np.zeros(0, dtype=np.int64)
    if rows is None or len(rows) != N:
        centred = p - p.mean(axis=0)
        _, _, vt = np.linalg.svd(centred[:: max(1, N // 20000)], full_matrices=False)
        along, across = centred @ vt[0], centred @ vt[1]
        if N > 1:
            d, _ = cKDTree(p).query(p[:: max(1, N // 5000)], k=2)
            step = float(np.median(d[:, 1])) or 1.0
        else:
            step = 1.0
        rows = np.floor((across - across.min()) / step + 0.5).astype(np.int64)
        within = along
    else:
        rows = np.asarray(rows).reshape(-1)
        within = np.arange(N, dtype=np.float64)
    _, rank = np.unique(rows, return_inverse=True)
    rank = rank.reshape(-1)
    key = np.where(rank % 2 == 1, -within, within)
    return np.lexsort((key, rank)).astype(np.int64)


# ---------------------------------------------------------------- 2-opt

def two_opt(tour, cost, window=DEFAULT_WINDOW, deadline=None, max_passes=100, min_gain=1e-5):
    """Windowed 2-opt of an open path.

    tour: (n,) int64 node ids; cost(a, b): vectorised symmetric pair cost of node id
    arrays (node id -1 is a free end: cost 0).  A move reverses tour[i+1 .. i+k] for
    k <= window; all moves of one k are evaluated at once and the non-overlapping
    improving ones applied together.  Stops when a pass gains less than ``min_gain`` of
    the path's cost, after ``max_passes`` or at ``deadline`` (a time.perf_counter()
    value).  Returns the tour.
    """
    tour = np.asarray(tour, dtype=np.int64).copy()
    n = len(tour)
    if n < 3:
        return tour
    ext = np.concatenate([[-1], tour, [-1]])           # free ends

    def c(a, b):
        out = cost(np.maximum(a, 0), np.maximum(b, 0))
        return np.where((a < 0) | (b < 0), 0.0, out)

    for _ in range(max_passes):
        improved = False
        edge = c(ext[:-1], ext[1:])                      # edge[i] = cost(ext[i], ext[i+1])
        before = float(edge.sum())
        for k in range(2, min(window, n) + 1):
            # move at i: edges (i, i+1) and (i+k, i+k+1) -> (i, i+k) and (i+1, i+k+1)
            m = len(ext) - k - 1
            if m <= 0:
                break
            i = np.arange(m)
            gain = edge[i] + edge[i + k] - c(ext[i], ext[i + k]) - c(ext[i + 1], ext[i + k + 1])
            cand = np.flatnonzero(gain > 1e-9)
            if cand.size == 0:
                continue
            chosen = []
            last = -1
            for j in cand.tolist():
                if j > last:
                    chosen.append(j)
                    last = j + k
            sel = np.asarray(chosen, dtype=np.int64)
            pos = sel[:, None] + 1 + np.arange(k)[None, :]
            src = sel[:, None] + k - np.arange(k)[None, :]
            ext[pos] = ext[src].copy()
            improved = True
            edge = c(ext[:-1], ext[1:])
            if deadline is not None and time.perf_counter() > deadline:
                return ext[1:-1]
        if not improved or (deadline is not None and time.perf_counter() > deadline):
            break
        if before - float(edge.sum()) <= min_gain * before:
            break
    return ext[1:-1]


# ---------------------------------------------------------------- nearest neighbour

def nearest_neighbour(features, cost, start=0, k=10):
    """Nearest-neighbour path through every row of ``features``.

    features: (n, d) embedding in which Euclidean distance roughly follows ``cost``;
    cost: vectorised pair cost of index arrays, which decides among the candidates.
    Each point's ``k`` nearest rows (KD-tree, one batch query) are ranked by ``cost``
    once; the walk takes the first unvisited one and asks the tree again (then all
    unvisited points) only when those are used up.  Returns (n,) int64.
    """
    f = np.asarray(features, dtype=np.float64)
    n = len(f)
    if n <= 2:
        return np.roll(np.arange(n, dtype=np.int64), -int(start) if n else 0)
    tree = cKDTree(f)
    kk = min(k + 1, n)
    _, knn = tree.query(f, k=kk)
    knn = np.asarray(knn, dtype=np.int64).reshape(n, kk)
    rows = np.repeat(np.arange(n), kk)
    cc = cost(rows, knn.reshape(-1)).reshape(n, kk)
    cc[knn == np.arange(n)[:, None]] = np.inf
    knn = np.take_along_axis(knn, np.argsort(cc, axis=1, kind="stable"), axis=1)
    lists = knn[:, :-1].tolist() if kk > 1 else [[] for _ in range(n)]
    visited = bytearray(n)
    seen = np.zeros(n, dtype=bool)          # the same, for array look-ups
    out = np.empty(n, dtype=np.int64)
    unvisited = np.arange(n, dtype=np.int64)
    live = n
    cur = int(start)
    for step in range(n):
        out[step] = cur
        visited[cur] = 1
        seen[cur] = True
        live -= 1
        if live == 0:
            break
        nxt = -1
        for j in lists[cur]:
            if not visited[j]:
                nxt = j
                break
        if nxt < 0:
            q = min(n, 64)
            while nxt < 0 and q <= min(n, 1024):
                _, idx = tree.query(f[cur], k=q)
                idx = np.asarray(idx, dtype=np.int64).reshape(-1)
                idx = idx[idx < n]
                free = idx[~seen[idx]]
                if free.size:
                    nxt = int(free[np.argmin(cost(np.full(free.size, cur), free))])
                elif q == n:
                    break
                q = min(n, q * 8) if q < min(n, 1024) else q + 1
            if nxt < 0:
                unvisited = unvisited[~seen[unvisited]]
                nxt = int(unvisited[np.argmin(cost(np.full(unvisited.size, cur), unvisited))])
        cur = nxt
    return out


def serpentine(x, y, group, step):
    """Inside every group at once: rows of height ``step`` along y, alternately along
    +x and -x.  Returns (N,) int64, grouped by group (groups in increasing order)."""
    row = np.floor(y / step).astype(np.int64)
    row -= row.min() if len(row) else 0
    key = np.where(row % 2 == 1, -x, x)
    return np.lexsort((key, row, group)).astype(np.int64)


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

    # 1. paths inside the groups: a serpentine for all of them at once (in XY time units),
    #    nearest neighbour + 2-opt for the big ones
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

    # 2. the tour of the groups: rotary time + XY time between group centres
    if G > 1:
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
        gorder = two_opt(gorder, gcost, window=window, deadline=gdeadline)
    else:
        gorder = np.zeros(1, dtype=np.int64)

    # 3. concatenate, entering each group's path from its nearer end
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
    tour = np.concatenate(out)

    # 4. the cheapest start (the grouped tour or a seed), then a windowed 2-opt over the
    #    holes with the full pair cost, in what is left of the box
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
    if mode not in ORDERS:
        raise MicroPatternError("order must be one of %s, got %r" % (", ".join(ORDERS), mode))
    t0 = time.perf_counter()
    prof = load_profile(profile)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    N = len(p)
    own = machine.candidates(p, n, prof, max_tilt=max_tilt)
    ok = own.reachable
    orient = n.copy()
    group = np.full(N, -1, dtype=np.int64)
    idx = np.flatnonzero(ok)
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
    times = {}
    solution = None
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
    timings["total"] = time.perf_counter() - t0
    return MachiningPlan(solution, solution.sequence, group, orient, mode, float(tolerance or 0),
                         model, times, timings)

"""The modelled machining time of a 3+2 program, and the heights that clear the swing.

The time model (:class:`TimeModel`, :func:`modelled_time`) counts coordinated
rapids (the slowest axis decides), rotations at ``safe_z`` with both
rotaries moving at once, the per-hole canned cycle (rapid to R, feed to
depth, dwell, rapid back) and the run's clearance plane (the G98 level: the
highest R plane of the holes sharing one setting in a row).  Times are in
seconds; speeds in the profile are mm/min and deg/min.  The model is the 3+2
program's: a TCP program makes the same joint moves (its retracts run along the
tool axis), so its order is planned with the same model (docs/kinematics.md).
"""

from dataclasses import dataclass

import numpy as np

from .tolerances import GEOMETRIC_EPS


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
    change[1:] = (np.abs(np.diff(T)) > GEOMETRIC_EPS) | (np.abs(np.diff(R)) > GEOMETRIC_EPS)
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

"""Closest points on a whole surface of revolution, found in its meridian plane.

The point of a surface of revolution nearest to p lies in the half-plane through the axis
and p: the distance from p to the circle swept by a profile point C(v) is least at p's own
angle, and there it is the plane distance between (ρ, z) of p and (ρ(v), z(v)) of the
profile (ρ the distance from the axis, z the height along it).  So the foot point is a
one-parameter problem, v by Gauss-Newton on the profile, and u follows in closed form
(p's angle less the profile point's).  Exact wherever u is free, that is on a face that
goes all the way round (:func:`whole_turn`); a face cut short in u, a point on the axis or
a profile point on it is left to :func:`.refine.project`'s two-parameter steps.
"""

import numpy as np

from ..engine.tolerances import DIVISION_GUARD
from . import meridian_steps

#: Points and profile points nearer the axis than this (mm) are left to the 2-D steps: their
#: angle is rounding noise.
AXIS_GAP = 1e-6


def _frame(d):
    """(3, 3) rows e1, e2, d: unit, right-handed, d the axis."""
    world = np.eye(3)[int(np.argmin(np.abs(d)))]
    e1 = world - (world @ d) * d
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(d, e1), d])


def _profile(ev, frame, v):
    """The basis curve at v (n,) in the axis frame: (x, y, z, ρ, ρ', z') (n,) each, x and y
    across the axis, z along it, ρ = |(x, y)| (mm, mm per unit of v)."""
    c, dc = ev.curve.eval(v)
    q = (c - ev.loc) @ frame.T
    dq = dc @ frame.T
    x, y = q[:, 0], q[:, 1]
    rho = np.hypot(x, y)
    d_rho = (x * dq[:, 0] + y * dq[:, 1]) / np.maximum(rho, DIVISION_GUARD)
    return x, y, q[:, 2], rho, d_rho, dq[:, 2]


def whole_turn(bounds):
    """True when the clamp box (u0, u1, v0, v1) leaves u free: the face goes all the way
    round (:func:`.refine.clamp_bounds` makes u infinite then)."""
    return not (np.isfinite(bounds[0]) or np.isfinite(bounds[1]))


def project(ev, points, uv, bounds, max_iterations, tolerance):
    """Closest points of a surface of revolution going all the way round to ``points``.

    ev: the face's :class:`.surface_eval.RevolutionEvaluator`; points (n, 3) mm; uv (n, 2)
    the starts; bounds (u0, u1, v0, v1) the clamp box (u0, u1 infinite: the face is whole
    in u); a point stops once its step along the profile is at most ``tolerance`` mm, at
    most ``max_iterations`` steps.  Returns :func:`.refine.project`'s ``(uv, s, normal,
    iterations, converged)`` and ``handled`` (n,) bool, False where the 2-D steps must
    answer (near the axis, or where the profile has no tangent).  Raises ValueError when
    the face is cut short in u (:func:`whole_turn`).  The foot point and its normal come
    from the profile (S = ρ(v) along p's direction from the axis at height z(v); the normal,
    Su × Sv made unit, is (z' r̂ - ρ' d) / |(ρ', z')|), not from evaluating the surface
    again.
    """
    if not whole_turn(bounds):
        raise ValueError("the face does not go all the way round: u is bounded")
    frame = _frame(ev.d)
    pf = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - ev.loc) @ frame.T
    rp = np.hypot(pf[:, 0], pf[:, 1])
    zp = pf[:, 2]
    uv = np.array(uv, dtype=np.float64).reshape(-1, 2)
    v = np.clip(uv[:, 1], bounds[2], bounds[3])
    if meridian_steps.usable(ev.curve):
        # the same steps, a point at a time in a compiled loop without the GIL
        v, iters, converged, prof = meridian_steps.newton(ev, frame, rp, zp, v, bounds,
                                                          max_iterations, tolerance, AXIS_GAP)
        x, y, z, rho, d_rho, dz = prof.T
    else:
        v, iters, converged = _steps(ev, frame, rp, zp, v, bounds, max_iterations, tolerance)
        x, y, z, rho, d_rho, dz = _profile(ev, frame, v)
    tangent = np.hypot(d_rho, dz)
    handled = (rp > AXIS_GAP) & (rho > AXIS_GAP) & (tangent > 0) & np.isfinite(v)
    # u: p's angle less the profile point's, on the turn nearest the start
    u = np.arctan2(pf[:, 1], pf[:, 0]) - np.arctan2(y, x)
    u = uv[:, 0] + np.mod(u - uv[:, 0] + np.pi, 2.0 * np.pi) - np.pi
    out = np.column_stack([np.where(handled, u, uv[:, 0]), v])
    radial = pf[:, :2] / np.maximum(rp, DIVISION_GUARD)[:, None]       # r̂ of p, frame x, y
    s = np.column_stack([rho[:, None] * radial, z]) @ frame + ev.loc
    normal = np.column_stack([dz[:, None] * radial, -d_rho]) / \
        np.maximum(tangent, DIVISION_GUARD)[:, None] @ frame
    return out, s, normal, iters, converged & handled, handled


def _steps(ev, frame, rp, zp, v, bounds, max_iterations, tolerance):
    """numpy's steps of :func:`project` (where :func:`.meridian_steps.usable` is False):
    ``(v (n,), iterations (n,) int64, converged (n,) bool)``, v changed in place."""
    n = len(v)
    iters = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=bool)
    active = np.flatnonzero(rp > AXIS_GAP)
    for _ in range(max_iterations):
        if len(active) == 0:
            break
        _, _, z, rho, d_rho, dz = _profile(ev, frame, v[active])
        e_rho, e_z = rp[active] - rho, zp[active] - z
        den = d_rho * d_rho + dz * dz
        ok = den > 0
        dv = np.where(ok, (e_rho * d_rho + e_z * dz) / np.where(ok, den, 1.0), 0.0)
        step = np.abs(dv) * np.sqrt(den)
        # a step longer than the distance itself is no projection step: shorten it
        limit = 1.5 * np.hypot(e_rho, e_z) + tolerance
        dv = np.where(step > limit, dv * limit / np.maximum(step, DIVISION_GUARD), dv)
        iters[active] += 1
        moved = np.clip(v[active] + dv, bounds[2], bounds[3])
        done = (step <= tolerance) | ~ok | (moved == v[active])     # or held at a bound
        converged[active[done]] = True
        active = active[~done]
        v[active] = moved[~done]
    return v, iters, converged

"""The meridian's Gauss-Newton steps (:func:`.meridian.project`) as one compiled loop a point.

numpy's steps evaluate the profile of every point still moving by scipy's B-spline (and a
dozen array passes a step); the CLI glass' 1.2 M points took 0.22-0.25 s a share of them
alone, 0.4-0.6 s beside the other share.  Here every point takes its own steps (the same
step, the same shortening, the same stopping rules as numpy's), the profile evaluated from
the spline's Taylor coefficients at each span's start
(:meth:`.surface_eval.CurveEvaluator.span_polynomials`, made once a curve by scipy) by
Horner's rule, without the GIL: 0.10 s a share alone, measured once (not in make bench,
whose *whole call* times the CLI).  The polynomial is the spline on its span; the sums
differ from scipy's in rounding only (1e-13 mm on the glass), so a point whose step is
within rounding of the tolerance may stop a step sooner or later: the foot points agree
within the step tolerance.  numba is optional: :func:`usable` is False without it, and
numpy's steps run.
"""

import numpy as np

from ..engine.compiled import nb as _nb
from ..engine.tolerances import DIVISION_GUARD
from .surface_eval import CurveEvaluator


def usable(curve):
    """True when the compiled steps can follow ``curve`` (a :class:`CurveEvaluator`, numba
    imported)."""
    return _nb is not None and isinstance(curve, CurveEvaluator)


def newton(ev, frame, rp, zp, v, bounds, max_iterations, tolerance, axis_gap):
    """The steps of :func:`.meridian.project` along the profile of ``ev`` (a
    :class:`.surface_eval.RevolutionEvaluator` whose curve is :func:`usable`).

    frame: (3, 3) rows e1, e2, d (the axis); rp, zp: (n,) mm, each point's distance from the
    axis and height along it; v: (n,) the starts, clamped to ``bounds`` (u0, u1, v0, v1);
    points nearer the axis than ``axis_gap`` mm take no step.  Returns ``(v (n,), iterations
    (n,) int64, converged (n,) bool, profile (n, 6))``: the profile (x, y, z, ρ, ρ', z') at
    the final v, as :func:`.meridian._profile` gives it.
    """
    curve = ev.curve
    spline = curve.spline
    first, length = (np.nan, np.nan) if curve.period is None else curve.period
    v = np.array(v, dtype=np.float64)
    n = len(v)
    iters = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=np.bool_)
    profile = np.empty((n, 6))
    f64 = np.float64
    _steps(np.ascontiguousarray(spline.t, dtype=f64), int(spline.k), curve.span_polynomials(),
           bool(curve.rational), float(first), float(length),
           np.ascontiguousarray(ev.loc, dtype=f64), np.ascontiguousarray(frame, dtype=f64),
           np.ascontiguousarray(rp, dtype=f64), np.ascontiguousarray(zp, dtype=f64), v,
           float(bounds[2]), float(bounds[3]), int(max_iterations), float(tolerance),
           float(axis_gap), float(DIVISION_GUARD), iters, converged, profile)
    return v, iters, converged, profile


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _span(t, k, x):
        """The knot span of x: the last l in k..n-1 with t[l] <= x (n = len(t) - k - 1; the
        end spans stretch past the ends), as scipy's and basis_with_derivatives' search."""
        lo = k + 1
        hi = len(t) - k - 1
        while lo < hi:
            mid = (lo + hi) >> 1
            if t[mid] > x:
                hi = mid
            else:
                lo = mid + 1
        return lo - 1

    @_nb.njit(cache=True, nogil=True)
    def _curve(t, k, power, rational, first, length, x, out):
        """C(x) and C'(x) into out[0:3], out[3:6] from the span's Taylor coefficients
        ``power`` (spans, k + 1, dim) by Horner's rule (the homogeneous sums divided out
        where ``rational``)."""
        if length == length:                      # periodic: wrapped into one period
            x = first + (x - first) % length
        ls = _span(t, k, x)
        h = x - t[ls]
        dim = power.shape[2]
        w = 1.0
        dw = 0.0
        for e in range(dim - 1, -1, -1):          # the weight first, where rational
            value = power[ls, k, e]
            slope = 0.0
            for j in range(k - 1, -1, -1):
                slope = slope * h + value
                value = value * h + power[ls, j, e]
            if rational and e == 3:
                w = value
                dw = slope
            elif rational:
                out[e] = value / w
                out[3 + e] = (slope - dw * out[e]) / w
            else:
                out[e] = value
                out[3 + e] = slope

    @_nb.njit(cache=True, nogil=True)
    def _profile_at(t, k, power, rational, first, length, loc, frame, x, guard, cd, prof):
        """(x, y, z, ρ, ρ', z') of the profile at parameter x in the axis frame, into prof."""
        _curve(t, k, power, rational, first, length, x, cd)
        for a in range(3):
            q = 0.0
            dq = 0.0
            for e in range(3):
                q += (cd[e] - loc[e]) * frame[a, e]
                dq += cd[3 + e] * frame[a, e]
            prof[a] = q
            prof[3 + a] = dq
        rho = np.hypot(prof[0], prof[1])
        d_rho = (prof[0] * prof[3] + prof[1] * prof[4]) / max(rho, guard)
        return rho, d_rho

    @_nb.njit(cache=True, nogil=True)
    def _steps(t, k, power, rational, first, length, loc, frame, rp, zp, v, v0, v1, max_iter,
               tol, axis_gap, guard, iters, converged, profile):
        cd = np.zeros(6)
        prof = np.zeros(6)
        for i in range(len(v)):
            vi = v[i]
            if rp[i] > axis_gap:
                for _ in range(max_iter):
                    rho, d_rho = _profile_at(t, k, power, rational, first, length, loc, frame,
                                             vi, guard, cd, prof)
                    dz = prof[5]
                    e_rho = rp[i] - rho
                    e_z = zp[i] - prof[2]
                    den = d_rho * d_rho + dz * dz
                    ok = den > 0
                    dv = (e_rho * d_rho + e_z * dz) / den if ok else 0.0
                    step = abs(dv) * np.sqrt(den)
                    limit = 1.5 * np.hypot(e_rho, e_z) + tol
                    if step > limit:
                        dv = dv * limit / max(step, guard)
                    iters[i] += 1
                    moved = min(max(vi + dv, v0), v1)
                    if step <= tol or not ok or moved == vi:
                        converged[i] = True
                        break
                    vi = moved
                v[i] = vi
            rho, d_rho = _profile_at(t, k, power, rational, first, length, loc, frame, vi,
                                     guard, cd, prof)
            profile[i, 0] = prof[0]
            profile[i, 1] = prof[1]
            profile[i, 2] = prof[2]
            profile[i, 3] = rho
            profile[i, 4] = d_rho
            profile[i, 5] = prof[5]

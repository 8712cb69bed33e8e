"""Surface evaluation for many parameters at once: S(u, v), dS/du, dS/dv, unit normal.

OpenCASCADE evaluates one point a call (``Surface.value`` ~0.6 µs,
``getDN`` ~1.1 µs, ``normal`` ~1 µs), and the exact refinement needs about
eight calls a point: 10-16 s for the million points of the glass at
d = 0.1 mm.  :func:`evaluator` returns, for the surfaces CAD parts are mostly
made of, an evaluator that does the same in numpy (and scipy's B-splines):

- ``Plane``, ``Cylinder``, ``Cone``, ``Sphere``, ``Toroid`` (axis and radii
  from the surface, the direction of u = 0 from OCC's own dS/du at (0, 0));
- ``SurfaceOfRevolution`` and ``SurfaceOfExtrusion`` whose basis curve is a
  B-spline or Bézier curve (rational or not, periodic or not);
- ``BSplineSurface`` (rational or not, periodic or not: the NURBS Book's
  basis functions, vectorised over the points);

and for every other surface :class:`OccEvaluator`, the one-call-a-point
loop.  A vectorised evaluator is used only after it has matched OCC on a
7 × 7 grid over the face's parameter range (value and both derivatives to
1e-9 of their size, the unit normal to 1e-8); otherwise OCC's is used.
Normals where S_u × S_v vanishes (a pole, an apex) are asked of OCC point by point, as
before, and are NaN where OCC has none either.

Arrays: uv (n, 2) float64; value, derivatives, normal: (n, 3) float64 mm
(normal unit, NaN rows where undefined).
"""

from itertools import chain, starmap

import numpy as np

from ..engine.tolerances import DEGENERATE_NORMAL_EPS, MATCH_TOLERANCE, NORMAL_MATCH_TOLERANCE

#: Grid (per direction) of the check against OCC.
CHECK_GRID = 7
#: Points evaluated at a time by the numpy evaluators.
CHUNK = 1 << 14


def _fromiter(items, n):
    return np.fromiter(chain.from_iterable(items), dtype=np.float64, count=3 * n).reshape(n, 3)


def occ_values(surface, uv):
    """(n, 3) ``surface.value(u, v)`` at (n, 2) parameters, one OCC call each."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return _fromiter(starmap(surface.value, uv.tolist()), len(uv))


def occ_dn(surface, uv, du, dv):
    """(n, 3) ``surface.getDN(u, v, du, dv)`` (a derivative of any order), one call each."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return _fromiter(starmap(surface.getDN, ((u, v, du, dv) for u, v in uv.tolist())), len(uv))


def occ_normals(surface, uv):
    """(n, 3) ``surface.normal(u, v)``; NaN rows where OCC has none (a pole)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)

    def one(u, v):
        try:
            return tuple(surface.normal(u, v))
        except Exception:  # noqa: BLE001 - singular point
            return (np.nan, np.nan, np.nan)

    return _fromiter(starmap(one, uv.tolist()), len(uv))


class OccEvaluator:
    """OCC's own evaluation, one C call per point (any surface)."""

    kind = "occ"

    def __init__(self, surface):
        self.surface = surface

    def value(self, uv):
        return occ_values(self.surface, uv)

    def derivatives(self, uv):
        """(du (n, 3), dv (n, 3))."""
        return occ_dn(self.surface, uv, 1, 0), occ_dn(self.surface, uv, 0, 1)

    def normal(self, uv):
        return occ_normals(self.surface, uv)

    def evaluate(self, uv, derivatives=True):
        """(S, unit normal, Su, Sv) at uv; Su and Sv are None unless ``derivatives``."""
        du, dv = self.derivatives(uv) if derivatives else (None, None)
        return self.value(uv), self.normal(uv), du, dv


class _Vectorised(OccEvaluator):
    """Base of the numpy evaluators: subclasses give ``_eval(u, v) -> (S, Su, Sv)``.

    Work goes in chunks of :data:`CHUNK` points, so the temporaries stay in cache.
    """

    def _all(self, uv):
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        n = len(uv)
        s, su, sv = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for a in range(0, n, CHUNK):
            b = min(n, a + CHUNK)
            s[a:b], su[a:b], sv[a:b] = self._eval(uv[a:b, 0], uv[a:b, 1])
        return uv, s, su, sv

    def value(self, uv):
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        s = np.empty((len(uv), 3))
        for a in range(0, len(uv), CHUNK):
            b = min(len(uv), a + CHUNK)
            s[a:b] = self._point(uv[a:b, 0], uv[a:b, 1])
        return s

    def _point(self, u, v):
        """S (n, 3) alone; a subclass that can skip the derivatives says how."""
        return self._eval(u, v)[0]

    def derivatives(self, uv):
        return self._all(uv)[2:]

    def normal(self, uv):
        return self.evaluate(uv)[1]

    def evaluate(self, uv, derivatives=True):
        uv, s, su, sv = self._all(uv)
        c = _cross(su, sv)
        length = np.sqrt(np.einsum("ij,ij->i", c, c))
        # Degenerate where one derivative (nearly) vanishes against the other: at a pole
        # |S_u| is rounding noise, and so would be the direction of S_u × S_v.
        scale = np.maximum(np.einsum("ij,ij->i", su, su), np.einsum("ij,ij->i", sv, sv))
        weak = ~(length > DEGENERATE_NORMAL_EPS * scale)
        c /= np.where(weak, 1.0, length)[:, None]
        if np.any(weak):                      # poles and apexes: OCC decides, as before
            c[weak] = OccEvaluator.normal(self, uv[weak])
        return s, c, su, sv


def first_form(su, sv):
    """(E, F, G), each (n,) float64: the first fundamental form ``Su·Su, Su·Sv, Sv·Sv``
    of (n, 3) derivatives (mm² per unit parameter²)."""
    return (np.einsum("ij,ij->i", su, su), np.einsum("ij,ij->i", su, sv),
            np.einsum("ij,ij->i", sv, sv))


def _cross(a, b):
    """Row-wise a × b of two (n, 3) arrays (numpy's cross is several times slower)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _skew(d):
    """(3, 3) K with q @ K = d × q for rows q."""
    return np.array([[0.0, d[2], -d[1]], [-d[2], 0.0, d[0]], [d[1], -d[0], 0.0]])


def _vec(v):
    return np.array([v.x, v.y, v.z], dtype=np.float64)


class PlaneEvaluator(_Vectorised):
    kind = "plane"

    def __init__(self, surface):
        super().__init__(surface)
        self.o = _vec(surface.value(0.0, 0.0))
        self.x = _vec(surface.getDN(0.0, 0.0, 1, 0))
        self.y = _vec(surface.getDN(0.0, 0.0, 0, 1))

    def _eval(self, u, v):
        s = self.o + u[:, None] * self.x + v[:, None] * self.y
        n = len(u)
        return s, np.broadcast_to(self.x, (n, 3)).copy(), np.broadcast_to(self.y, (n, 3)).copy()


class _Elementary(_Vectorised):
    """Cylinder, cone, sphere, torus: S = C + ρ(v) (cos u X + sin u Y) + h(v) Z.

    Subclasses give ``_profile(v) -> (ρ, h, dρ/dv, dh/dv)`` and the centre C.
    X, Y, Z: unit axes, Z the surface's axis and Y along OCC's dS/du at (0, 0).
    """

    def __init__(self, surface):
        super().__init__(surface)
        z = _vec(surface.Axis)
        self.z = z / np.linalg.norm(z)
        du = _vec(surface.getDN(0.0, 0.0, 1, 0))          # = ρ(0) · Y
        self.y = du / np.linalg.norm(du)
        self.x = np.cross(self.y, self.z)

    def _eval(self, u, v):
        cu, su_ = np.cos(u)[:, None], np.sin(u)[:, None]
        radial = cu * self.x + su_ * self.y
        rho, h, drho, dh = (np.broadcast_to(a, v.shape)[:, None] for a in self._profile(v))
        s = self.c + rho * radial + h * self.z
        return s, rho * (cu * self.y - su_ * self.x), drho * radial + dh * self.z


class ConeEvaluator(_Elementary):
    """OCC: ρ = R + v sin a, h = v cos a (a: the semi-angle)."""

    kind = "cone"

    def __init__(self, surface):
        super().__init__(surface)
        self.r = float(surface.Radius)
        self.sa, self.ca = self._sin_cos(surface)
        self.c = _vec(surface.value(0.0, 0.0)) - self.r * self.x

    @staticmethod
    def _sin_cos(surface):
        a = float(surface.SemiAngle)
        return np.sin(a), np.cos(a)

    def _profile(self, v):
        return self.r + v * self.sa, v * self.ca, self.sa, self.ca


class CylinderEvaluator(ConeEvaluator):
    """OCC: ρ = R, h = v: the cone of semi-angle 0 (R + v·0 and v·1 are R and v exactly)."""

    kind = "cylinder"

    @staticmethod
    def _sin_cos(surface):
        return 0.0, 1.0


class ToroidEvaluator(_Elementary):
    """OCC: ρ = R + r cos v, h = r sin v."""

    kind = "toroid"

    def __init__(self, surface):
        super().__init__(surface)
        self.big, self.small = self._radii(surface)
        self.c = _vec(surface.Center)

    @staticmethod
    def _radii(surface):
        return float(surface.MajorRadius), float(surface.MinorRadius)

    def _profile(self, v):
        cv, sv = np.cos(v), np.sin(v)
        return self.big + self.small * cv, self.small * sv, -self.small * sv, self.small * cv


class SphereEvaluator(ToroidEvaluator):
    """OCC: ρ = R cos v, h = R sin v: the torus of major radius 0 (0 + R cos v is R cos v)."""

    kind = "sphere"

    @staticmethod
    def _radii(surface):
        return 0.0, float(surface.Radius)


class CurveEvaluator:
    """A B-spline or Bézier curve (rational or not) as scipy B-splines: C(t), C'(t)."""

    def __init__(self, curve):
        from scipy.interpolate import BSpline

        kind = type(curve).__name__
        if kind == "BezierCurve":
            c = curve.copy()
            poles, weights = c.getPoles(), c.getWeights()
            degree = c.Degree
            knots = np.concatenate([np.zeros(degree + 1), np.ones(degree + 1)])
        elif kind == "BSplineCurve":
            c = curve.copy()
            if c.isPeriodic():
                # Parameters outside the period wrap round, as OCC's do; the clamped
                # (non-periodic) form has the same geometry and parameters within it.
                self.period = (float(c.FirstParameter), float(c.period()))
                c.setNotPeriodic()
            poles, weights, degree = c.getPoles(), c.getWeights(), c.Degree
            knots = np.repeat(np.array(c.getKnots(), dtype=np.float64),
                              np.array(c.getMultiplicities(), dtype=np.int64))
        else:
            raise TypeError("not a B-spline or Bézier curve: %s" % kind)
        p = np.array([[q.x, q.y, q.z] for q in poles], dtype=np.float64)
        w = np.array(weights, dtype=np.float64).reshape(-1)
        self.rational = bool(np.ptp(w) > 0)
        coef = np.column_stack([p * w[:, None], w]) if self.rational else p
        self.spline = BSpline(knots, coef, degree, extrapolate=True)
        self.d1 = self.spline.derivative(1)

    period = None
    _polynomials = None

    def span_polynomials(self):
        """(spans, k + 1, dim) float64, made once: the Taylor coefficients of the spline
        (dim 3, or 4 homogeneous where rational) at the start t[l] of every span l, from the
        right (S^(j)(t[l]) / j!), rows for spans 0..n-1 (those before k and the empty ones
        are never read).  On its span the polynomial is the spline."""
        if self._polynomials is None:
            spline = self.spline
            t, k = np.asarray(spline.t, dtype=np.float64), int(spline.k)
            n = len(t) - k - 1
            out = np.empty((n, k + 1, spline.c.shape[1]))
            factorial = 1.0
            for j in range(k + 1):
                factorial *= max(j, 1)
                # the derivative of the span's own piece (spline.derivative(j) fails where an
                # inner knot is repeated: the spline as a whole is not j times differentiable)
                out[:, j, :] = spline(t[:n], nu=j) / factorial
            self._polynomials = out
        return self._polynomials

    def _wrapped(self, t):
        if self.period is not None:
            first, length = self.period
            t = first + np.mod(np.asarray(t, dtype=np.float64) - first, length)
        return t

    def value(self, t):
        """C (n, 3) at (n,) parameters: :meth:`eval`'s, without the derivative."""
        a = self.spline(self._wrapped(t))
        return a if not self.rational else a[:, :3] / a[:, 3:]

    def eval(self, t):
        """(C (n, 3), C' (n, 3)) at (n,) parameters."""
        t = self._wrapped(t)
        a, da = self.spline(t), self.d1(t)
        if not self.rational:
            return a, da
        w, dw = a[:, 3:], da[:, 3:]
        c = a[:, :3] / w
        return c, (da[:, :3] - dw * c) / w


class _Swept(_Vectorised):
    """Base of the surfaces a basis curve sweeps: ``curve`` (:class:`CurveEvaluator`) and
    ``dir`` (3,), the surface's ``Direction``."""

    def __init__(self, surface):
        super().__init__(surface)
        self.curve = CurveEvaluator(surface.BasisCurve)
        self.dir = _vec(surface.Direction)


class RevolutionEvaluator(_Swept):
    """OCC: S(u, v) = the basis curve C(v) turned by u about the axis (Location, Direction)."""

    kind = "revolution"

    def __init__(self, surface):
        super().__init__(surface)
        self.loc = _vec(surface.Location)
        self.d = self.dir / np.linalg.norm(self.dir)
        self.k = _skew(self.d)

    def _point(self, u, v):
        """S (n, 3): :meth:`_eval`'s, without the derivatives (the refinement's start
        distances: half the time)."""
        return self._turned(self.curve.value(v), u)[0]

    def _turned(self, c, u):
        """(S, the parts of it :meth:`_eval` reads again): the curve points c (n, 3) turned
        by u (n,) about the axis."""
        q = c - self.loc
        cu, su_ = np.cos(u)[:, None], np.sin(u)[:, None]
        d, k = self.d, self.k
        along = (q @ d)[:, None] * d
        perp = q - along
        turn = q @ k                                   # d × q
        return self.loc + along + cu * perp + su_ * turn, cu, su_, perp, turn

    def _eval(self, u, v):
        c, dc = self.curve.eval(v)
        s, cu, su_, perp, turn = self._turned(c, u)
        d, k = self.d, self.k
        d_u = cu * turn - su_ * perp
        dalong = (dc @ d)[:, None] * d
        d_v = dalong + cu * (dc - dalong) + su_ * (dc @ k)
        return s, d_u, d_v


class ExtrusionEvaluator(_Swept):
    """OCC: S(u, v) = C(u) + v D."""

    kind = "extrusion"

    def _eval(self, u, v):
        c, dc = self.curve.eval(u)
        s = c + v[:, None] * self.dir
        return s, dc, np.broadcast_to(self.dir, s.shape).copy()


def basis_with_derivatives(knots, degree, t):
    """Non-zero B-spline basis functions and their first derivatives at (n,) parameters.

    knots: the full (clamped) knot vector; Returns (span (n,) int64, N (n, p+1),
    dN (n, p+1)): N[:, r] is the value of basis function span - p + r (the
    NURBS Book's BasisFuns, vectorised over the points, with the derivative
    from the degree p - 1 functions).
    """
    T = np.asarray(knots, dtype=np.float64)
    p = int(degree)
    n_basis = len(T) - p - 1
    t = np.asarray(t, dtype=np.float64)
    span = np.clip(np.searchsorted(T, t, side="right") - 1, p, n_basis - 1)
    N = np.zeros((len(t), p + 1))
    N[:, 0] = 1.0
    left = np.zeros((len(t), p + 1))
    right = np.zeros((len(t), p + 1))
    lower = None
    for j in range(1, p + 1):
        left[:, j] = t - T[span + 1 - j]
        right[:, j] = T[span + j] - t
        if j == p:
            lower = N[:, :p].copy()           # the degree p - 1 functions, for dN
        saved = np.zeros(len(t))
        for r in range(j):
            den = right[:, r + 1] + left[:, j - r]
            temp = np.divide(N[:, r], den, out=np.zeros(len(t)), where=den != 0)
            N[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        N[:, j] = saved
    dN = np.zeros_like(N)
    if p >= 1:
        for r in range(p + 1):
            if r >= 1:
                den = T[span + r] - T[span - p + r]
                dN[:, r] += np.divide(p * lower[:, r - 1], den, out=np.zeros(len(t)),
                                      where=den != 0)
            if r <= p - 1:
                den = T[span + r + 1] - T[span - p + r + 1]
                dN[:, r] -= np.divide(p * lower[:, r], den, out=np.zeros(len(t)),
                                      where=den != 0)
    return span, N, dN


class BSplineSurfaceEvaluator(_Vectorised):
    """Tensor-product (rational) B-spline: S = Σ Nu_i Nv_j w_ij P_ij / Σ Nu_i Nv_j w_ij."""

    kind = "bspline"

    def __init__(self, surface):
        super().__init__(surface)
        c = surface.copy()
        self.periods = [None, None]
        if c.isUPeriodic():
            u0, u1, _, _ = c.bounds()
            self.periods[0] = (float(u0), float(c.UPeriod()))
            c.setUNotPeriodic()
        if c.isVPeriodic():
            _, _, v0, v1 = c.bounds()
            self.periods[1] = (float(v0), float(c.VPeriod()))
            c.setVNotPeriodic()
        self.p, self.q = int(c.UDegree), int(c.VDegree)
        self.tu = np.repeat(np.array(c.getUKnots(), dtype=np.float64),
                            np.array(c.getUMultiplicities(), dtype=np.int64))
        self.tv = np.repeat(np.array(c.getVKnots(), dtype=np.float64),
                            np.array(c.getVMultiplicities(), dtype=np.int64))
        poles = np.array([[[q.x, q.y, q.z] for q in row] for row in c.getPoles()], dtype=np.float64)
        w = np.array(c.getWeights(), dtype=np.float64)
        self.rational = bool(np.ptp(w) > 0)
        self.pw = np.concatenate([poles * w[..., None], w[..., None]], axis=2) if self.rational \
            else poles

    def _wrap(self, x, k):
        if self.periods[k] is None:
            return x
        first, length = self.periods[k]
        return first + np.mod(x - first, length)

    def _eval(self, u, v):
        iu, nu, dnu = basis_with_derivatives(self.tu, self.p, self._wrap(u, 0))
        iv, nv, dnv = basis_with_derivatives(self.tv, self.q, self._wrap(v, 1))
        a = iu[:, None] - self.p + np.arange(self.p + 1)
        b = iv[:, None] - self.q + np.arange(self.q + 1)
        g = self.pw[a[:, :, None], b[:, None, :]]                # (n, p+1, q+1, k)
        s = np.einsum("na,nb,nabk->nk", nu, nv, g, optimize=True)
        su = np.einsum("na,nb,nabk->nk", dnu, nv, g, optimize=True)
        sv = np.einsum("na,nb,nabk->nk", nu, dnv, g, optimize=True)
        if not self.rational:
            return s, su, sv
        w, wu, wv = s[:, 3:], su[:, 3:], sv[:, 3:]
        pt = s[:, :3] / w
        return pt, (su[:, :3] - wu * pt) / w, (sv[:, :3] - wv * pt) / w


VECTORISED = {"Plane": PlaneEvaluator, "Cylinder": CylinderEvaluator, "Cone": ConeEvaluator,
              "Sphere": SphereEvaluator, "Toroid": ToroidEvaluator,
              "SurfaceOfRevolution": RevolutionEvaluator, "SurfaceOfExtrusion": ExtrusionEvaluator,
              "BSplineSurface": BSplineSurfaceEvaluator}


def _check_grid(bounds):
    u0, u1, v0, v1 = bounds
    lo = [u0 if np.isfinite(u0) else 0.0, v0 if np.isfinite(v0) else 0.0]
    hi = [u1 if np.isfinite(u1) else 2.0 * np.pi, v1 if np.isfinite(v1) else 2.0 * np.pi]
    g = np.linspace(0.0, 1.0, CHECK_GRID)
    uu, vv = np.meshgrid(lo[0] + g * (hi[0] - lo[0]), lo[1] + g * (hi[1] - lo[1]))
    return np.column_stack([uu.ravel(), vv.ravel()])


def matches_occ(ev, bounds):
    """True when ``ev`` agrees with OCC on a grid over ``bounds`` (u0, u1, v0, v1)."""
    occ = OccEvaluator(ev.surface)
    uv = _check_grid(bounds)
    s_occ, s_ev = occ.value(uv), ev.value(uv)
    size = max(1.0, float(np.ptp(s_occ, axis=0).max()), float(np.abs(s_occ).max()))
    if not np.all(np.abs(s_occ - s_ev) <= MATCH_TOLERANCE * size):
        return False
    for a, b in zip(occ.derivatives(uv), ev.derivatives(uv)):
        scale = max(1.0, float(np.abs(a).max()))
        if not np.all(np.abs(a - b) <= MATCH_TOLERANCE * scale):
            return False
    n_occ, n_ev = occ.normal(uv), ev.normal(uv)
    both = np.all(np.isfinite(n_occ), axis=1) & np.all(np.isfinite(n_ev), axis=1)
    return bool(np.all(np.abs(n_occ[both] - n_ev[both]) <= NORMAL_MATCH_TOLERANCE))


def evaluator(surface, bounds=None):
    """The fastest evaluator of ``surface`` that matches OCC over ``bounds``.

    bounds: (u0, u1, v0, v1) of the face (±inf for a periodic direction the
    face wraps); default the surface's own ``bounds()``.
    """
    cls = VECTORISED.get(type(surface).__name__)
    if cls is None:
        return OccEvaluator(surface)
    if bounds is None:
        bounds = surface.bounds()
    bounds = [float(b) if abs(float(b)) < 1e50 else float(np.sign(b)) * np.inf for b in bounds]
    try:
        ev = cls(surface)
        if matches_occ(ev, bounds):
            return ev
    except Exception:  # noqa: BLE001 - anything unexpected: OCC's own evaluation
        pass
    return OccEvaluator(surface)

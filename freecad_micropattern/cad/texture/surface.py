"""Where the texture features sit: faces, (u, v), normals, curvature and rims.

Everything here is evaluated through one Python surface object per face
(:class:`FaceInfo.surface`).  That matters: ``face.Surface`` returns a new
copy of the geometry on every access, and an edge made with
``curve2d.toShape(surface)`` carries its pcurve on that very copy, so a face
only finds the pcurve when it is built on the same object (see
:mod:`.build`).

The rim of a feature (where the tool's side wall meets the surface) is
found in the surface's own parameters: for M directions θ in the tangent
plane, the (u, v) ray u0 + ρ·w(θ) (w maps θ into (u, v) through the first
derivatives) is followed until the rim equation of the tool is zero
(secant steps in ρ, all rims at once, one C call per point and step).
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ...engine.tolerances import (DIVISION_GUARD, LENGTH_FLOOR, ON_FACE_TOLERANCE, RELATIVE_EPS,
                                  RIM_FLOOR, RIM_TOLERANCE, UNIT_NORM_EPS)
from ..freecad_env import import_freecad
from ..surface_eval import first_form, occ_dn, occ_normals, occ_values
from .errors import TextureError
from .tools import rim_function

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Tangent directions sampled around each feature (rims, curvature, volume).
RIM_SAMPLES = 32


@dataclass
class FaceInfo:
    """One face of the solid that carries features.

    index: position in ``solid.Faces``; face: the ``Part.Face``; surface: the
    one geometry object used for every evaluation and construction on it;
    sign: +1 when the face is Forward (``surface.normal`` is outward), −1
    when Reversed; bounds: (u0, u1, v0, v1) of the face; periods: (pu, pv),
    0 where not periodic; planar: the surface is a plane; polygons: (outer,
    [inners]) of the face domain in (u, v), each (m, 2).
    """

    index: int
    face: object
    surface: object
    sign: float
    bounds: tuple
    periods: tuple
    planar: bool
    polygons: tuple = None
    kind: str = ""

    @classmethod
    def of(cls, index, face):
        surface = face.Surface
        kind = type(surface).__name__
        sign = -1.0 if face.Orientation == "Reversed" else 1.0
        pu = surface.UPeriod() if surface.isUPeriodic() else 0.0
        pv = surface.VPeriod() if surface.isVPeriodic() else 0.0
        info = cls(index, face, surface, sign, tuple(face.ParameterRange), (pu, pv),
                   kind == "Plane", kind=kind)
        info.polygons = domain_polygons(face)
        return info

    def normals(self, uv):
        """(n, 3) outward unit normals (NaN rows at singular points)."""
        return self.sign * occ_normals(self.surface, uv)

    def inside(self, uv, slack=0.0):
        """(n,) bool: (u, v) inside the face domain (outer polygon, outside every inner one).

        slack > 0 (in (u, v) units) also accepts points that far outside the
        boundary (points on an edge the face shares with another face).
        """
        from matplotlib.path import Path

        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        outer, inners = self.polygons
        path = Path(outer)
        ok = path.contains_points(uv)
        if slack > 0:           # the sign of radius that grows a path depends on its winding
            ok |= path.contains_points(uv, radius=slack) | path.contains_points(uv, radius=-slack)
        for poly in inners:
            hole = Path(poly)
            inside_hole = hole.contains_points(uv)
            if slack > 0:
                inside_hole &= hole.contains_points(uv, radius=slack) & \
                    hole.contains_points(uv, radius=-slack)
            ok &= ~inside_hole
        return ok

    def wrap(self, uv):
        """(n, 2) ``uv`` with periodic parameters moved by whole periods towards the face.

        A point just below a cylinder's seam has u = 2π − ε or −ε depending on where its
        search started; each periodic parameter is put in the period centred on the face's
        range, so the inside test and everything after it see the face's own values.
        """
        uv = np.array(uv, dtype=np.float64).reshape(-1, 2)
        for k, period in enumerate(self.periods):
            if period:
                lo, hi = self.bounds[2 * k], self.bounds[2 * k + 1]
                start = lo - 0.5 * max(period - (hi - lo), 0.0)
                uv[:, k] = start + np.mod(uv[:, k] - start, period)
        return uv

    def uv_scale(self):
        """mm per unit of (u, v) near the middle of the face (the larger of the two)."""
        u0, u1, v0, v1 = self.bounds
        uv = np.array([[0.5 * (u0 + u1), 0.5 * (v0 + v1)]])
        su = np.linalg.norm(occ_dn(self.surface, uv, 1, 0))
        sv = np.linalg.norm(occ_dn(self.surface, uv, 0, 1))
        return max(su, sv, UNIT_NORM_EPS)


def domain_polygons(face, per_edge=48):
    """(outer (m, 2), [inner (m, 2), ...]) polygons of a face's (u, v) domain."""
    outer_wire = face.OuterWire
    outer, inners = None, []
    for wire in face.Wires:
        pts = []
        for edge in wire.OrderedEdges:
            got = face.curveOnSurface(edge)
            if got is None:
                raise TextureError("face has an edge without a curve on its surface; "
                                   "check the part with Part > Check geometry")
            c2d, first, last = got[0], got[1], got[2]
            ts = np.linspace(first, last, per_edge if not _is_line(c2d) else 2)
            seg = [(lambda q: (q.x, q.y))(c2d.value(t)) for t in ts]
            if edge.Orientation == "Reversed":
                seg = seg[::-1]
            pts.extend(seg[:-1])
        poly = np.array(pts, dtype=np.float64).reshape(-1, 2)
        if wire.isSame(outer_wire):
            outer = poly
        else:
            inners.append(poly)
    if outer is None:
        outer = np.zeros((0, 2))
    return outer, inners


def _is_line(c2d):
    return type(c2d).__name__ in ("Line2d", "Line2dSegment")


# ---------------------------------------------------------------- locating points

@dataclass
class Located:
    """Pattern points on the solid's faces.

    face: (N,) int64 index into ``infos``; uv: (N, 2); points: (N, 3) foot
    points on the exact faces; normals: (N, 3) outward unit normals there;
    offset: (N,) distance from the given point to its foot point (mm);
    normal_dot: (N,) dot of the given normal with the outward one.
    """

    face: np.ndarray
    uv: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    offset: np.ndarray
    normal_dot: np.ndarray


def _project_on(info, points, grid=48, tolerance=ON_FACE_TOLERANCE):
    """(uv (n, 2), foot (n, 3), distance (n,), inside (n,)) of points on one face."""
    from ..refine import clamp_bounds, project

    u0, u1, v0, v1 = info.bounds
    us = np.linspace(u0, u1, grid)
    vs = np.linspace(v0, v1, grid)
    gu, gv = np.meshgrid(us, vs, indexing="ij")
    guv = np.column_stack([gu.ravel(), gv.ravel()])
    gpts = occ_values(info.surface, guv)
    _, nearest = cKDTree(gpts).query(points)
    # The search may cross a periodic seam (clamp_bounds leaves it open, as refinement does);
    # the foot's parameters are then wrapped back before the inside test.
    uv, foot, _, _, _ = project(info.surface, np.asarray(points, float), guv[nearest],
                                clamp_bounds(info.face, info.surface))
    uv = info.wrap(uv)
    dist = np.linalg.norm(foot - points, axis=1)
    inside = info.inside(uv, slack=tolerance / info.uv_scale())
    return uv, foot, dist, inside


def locate(infos, points, normals, face_of=None, tolerance=ON_FACE_TOLERANCE):
    """Put every pattern point on one of ``infos``' faces.

    face_of: optional (N,) index into ``infos`` (the pattern knows its faces);
    else every point goes to the nearest face whose domain holds its foot
    point.  Raises :class:`TextureError` when points lie farther than
    ``tolerance`` mm from every face, or their normals point into the solid.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    face = np.full(n, -1, dtype=np.int64)
    uv = np.zeros((n, 2))
    foot = np.zeros((n, 3))
    dist = np.full(n, np.inf)
    if face_of is not None:
        face_of = np.asarray(face_of, dtype=np.int64).reshape(-1)
        if len(face_of) != n:
            raise TextureError("the pattern has %d points but %d face ids" % (n, len(face_of)))
    for k, info in enumerate(infos):
        sel = np.arange(n) if face_of is None else np.flatnonzero(face_of == k)
        if len(sel) == 0:
            continue
        fuv, ffoot, fdist, fin = _project_on(info, points[sel], tolerance=tolerance)
        fdist = np.where(fin, fdist, np.inf)
        better = fdist < dist[sel]
        idx = sel[better]
        face[idx], uv[idx], foot[idx], dist[idx] = k, fuv[better], ffoot[better], fdist[better]
    off = ~(dist <= tolerance)
    if np.any(off):
        worst = np.flatnonzero(off)
        shown = ", ".join("(%.4g, %.4g, %.4g)" % tuple(points[i]) for i in worst[:3])
        far = dist[worst]
        far_text = ("%.3g mm" % np.max(far[np.isfinite(far)])) if np.any(np.isfinite(far)) else \
            "outside every face"
        raise TextureError(
            "%d of %d pattern points are not on the faces of the solid (farthest: %s; e.g. %s): "
            "the pattern was made on other faces or another part; pattern the faces of this "
            "solid" % (len(worst), n, far_text, shown))
    out_n = np.zeros((n, 3))
    for k, info in enumerate(infos):
        sel = np.flatnonzero(face == k)
        if len(sel):
            out_n[sel] = info.normals(uv[sel])
    bad = ~np.all(np.isfinite(out_n), axis=1)
    if np.any(bad):
        raise TextureError("%d pattern points sit on singular points of their face (a pole or "
                           "an apex, e.g. (%.4g, %.4g, %.4g)), where a feature has no direction"
                           % ((int(bad.sum()),) + tuple(points[np.flatnonzero(bad)[0]])))
    given = normals / np.maximum(np.linalg.norm(normals, axis=1), DIVISION_GUARD)[:, None]
    dot = np.einsum("ij,ij->i", given, out_n)
    inward = dot < 0.0
    if np.any(inward):
        raise TextureError("%d of %d pattern normals point into the solid; the features follow "
                           "the outward normal: make the pattern without invert_normals"
                           % (int(inward.sum()), n))
    return Located(face, uv, foot, out_n, dist, dot)


# ---------------------------------------------------------------- local differential geometry

@dataclass
class LocalFrames:
    """Per-point tangent frames and curvature.

    su, sv: (k, 3) first derivatives; e1, e2: (k, 3) orthonormal tangent
    frame with e1 × e2 = n; wu, wv: (k, M) (u, v) direction of each tangent
    direction θ (for unit 3D length, first order); kappa: (k, M) normal
    curvature in each direction (1/mm, negative where the surface falls
    away from the outward normal); theta: (M,).
    """

    su: np.ndarray
    sv: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    wu: np.ndarray
    wv: np.ndarray
    kappa: np.ndarray
    theta: np.ndarray


def local_frames(info, uv, normals, samples=RIM_SAMPLES, curvature=True):
    """:class:`LocalFrames` at (k, 2) parameters of one face (normals: outward, (k, 3))."""
    su = occ_dn(info.surface, uv, 1, 0)
    sv = occ_dn(info.surface, uv, 0, 1)
    n = normals
    e1 = su - np.einsum("ij,ij->i", su, n)[:, None] * n
    length = np.linalg.norm(e1, axis=1)
    weak = length < UNIT_NORM_EPS
    if np.any(weak):                      # degenerate u direction: use v
        alt = sv[weak] - np.einsum("ij,ij->i", sv[weak], n[weak])[:, None] * n[weak]
        e1[weak] = alt
        length[weak] = np.linalg.norm(alt, axis=1)
    e1 = e1 / np.maximum(length, DIVISION_GUARD)[:, None]
    e2 = np.cross(n, e1)
    theta = 2.0 * np.pi * np.arange(samples) / samples
    c, s = np.cos(theta), np.sin(theta)
    t3 = c[None, :, None] * e1[:, None, :] + s[None, :, None] * e2[:, None, :]       # (k, M, 3)
    E, F, G = first_form(su, sv)
    a = np.einsum("kmj,kj->km", t3, su)
    b = np.einsum("kmj,kj->km", t3, sv)
    det = E * G - F * F
    det = np.where(np.abs(det) > DIVISION_GUARD, det, DIVISION_GUARD)
    wu = (G[:, None] * a - F[:, None] * b) / det[:, None]
    wv = (E[:, None] * b - F[:, None] * a) / det[:, None]
    if curvature and not info.planar:
        suu = occ_dn(info.surface, uv, 2, 0)
        suv = occ_dn(info.surface, uv, 1, 1)
        svv = occ_dn(info.surface, uv, 0, 2)
        L = np.einsum("ij,ij->i", suu, n)
        M = np.einsum("ij,ij->i", suv, n)
        N = np.einsum("ij,ij->i", svv, n)
        num = L[:, None] * wu * wu + 2.0 * M[:, None] * wu * wv + N[:, None] * wv * wv
        den = E[:, None] * wu * wu + 2.0 * F[:, None] * wu * wv + G[:, None] * wv * wv
        kappa = num / np.maximum(den, DIVISION_GUARD)
    else:
        kappa = np.zeros((len(uv), samples))
    return LocalFrames(su, sv, e1, e2, wu, wv, kappa, theta)


# ---------------------------------------------------------------- rims

def rim_guess(spec, kappa):
    """(k, M) rim radius of each feature on its osculating quadric (the secant's start, mm)."""
    k = spec.sign * np.asarray(kappa, dtype=np.float64)
    a = spec.radius
    if spec.feature == "sphere":
        R = spec.sphere_radius
        c = R - spec.depth
        q = R * R - c * c
        b = 1.0 - c * k
        return np.sqrt(2.0 * q / (b + np.sqrt(b * b + k * k * q)))
    if spec.feature == "cone":
        h = spec.depth
        return 2.0 * h / (h / a + np.sqrt(np.maximum((h / a) ** 2 - 2.0 * k * h, 0.0)))
    return np.full(k.shape, a if spec.feature != "tool" else max(a, LENGTH_FLOOR))


def solve_rims(info, spec, uv, points, normals, frames, iterations=40,
               tolerance=RIM_TOLERANCE):
    """(u, v) of every feature's rim: (k, M, 2), the rim points (k, M, 3) and ok (k,) bool.

    The rim in direction θ is the (u, v) ray from the feature's point on
    which the tool's rim equation changes sign; the secant method in ρ
    (3D length to first order) finds it to ``tolerance`` mm.  ok is False
    where a ray leaves the surface's parameter range or does not converge
    (the feature then goes to the Boolean path).
    """
    k = len(uv)
    M = frames.theta.shape[0]
    if k == 0:
        return (np.zeros((0, M, 2)), np.zeros((0, M, 3)), np.zeros(0, dtype=bool),
                np.zeros(0, dtype=bool))
    s = spec.sign
    p = points[:, None, :]
    nn = normals[:, None, :]
    surface = info.surface
    u0, u1, v0, v1 = info.bounds
    pu, pv = info.periods
    # (u, v) clamp: periodic directions may run over the seam; others stop at the bounds
    big = 1e300
    lo = np.array([-big if pu else u0 - RELATIVE_EPS * max(1.0, abs(u0)),
                   -big if pv else v0 - RELATIVE_EPS * max(1.0, abs(v0))])
    hi = np.array([big if pu else u1 + RELATIVE_EPS * max(1.0, abs(u1)),
                   big if pv else v1 + RELATIVE_EPS * max(1.0, abs(v1))])
    wu, wv = frames.wu, frames.wv

    def evaluate(rho):
        q_uv = np.stack([uv[:, None, 0] + rho * wu, uv[:, None, 1] + rho * wv], axis=-1)
        clamped = np.clip(q_uv, lo, hi)
        out = np.any(clamped != q_uv, axis=-1)
        q = occ_values(surface, clamped.reshape(-1, 2)).reshape(k, M, 3)
        d = q - p
        z = s * np.einsum("kmj,kmj->km", d, nn)
        r2 = np.einsum("kmj,kmj->km", d, d) - z * z
        return rim_function(spec, r2, z), clamped, q, out

    a = spec.radius
    start = rim_guess(spec, frames.kappa)
    r_prev = start
    f_prev, _, _, _ = evaluate(r_prev)
    # Not a tolerance: the secant's second start point, 0.01 % beyond the first.
    r_cur = start * (1.0 + 1e-4)
    f_cur, quv, q, out = evaluate(r_cur)
    done = np.zeros((k, M), dtype=bool)
    for _ in range(iterations):
        den = f_cur - f_prev
        safe = np.abs(den) > DIVISION_GUARD
        step = np.where(safe, f_cur * (r_cur - r_prev) / np.where(safe, den, 1.0), 0.0)
        step = np.clip(step, -0.5 * np.maximum(r_cur, a), 0.5 * np.maximum(r_cur, a))
        r_new = np.maximum(r_cur - step, RIM_FLOOR * a)
        r_prev, f_prev = r_cur, f_cur
        r_cur = r_new
        f_cur, quv, q, out = evaluate(r_cur)
        done = np.abs(step) <= tolerance
        if np.all(done):
            break
    converged = np.all(done, axis=1) & np.all(np.isfinite(q), axis=(1, 2))
    return quv, q, converged, np.any(out, axis=1)


def seam_clear_directions(infos, loc, idx):
    """(k, 3) unit tangent directions at the features ``idx``, halfway between the face's u
    and v directions: where a tool of revolution turns its own seam (its local x-z
    half-plane).  A face's seams are u or v iso-lines; the shortest rotation from +Z to the
    normal kept the tool's seam in the plane of the normal and the world z axis, which is a
    cone's or cylinder's seam plane in the usual placement, and OpenCASCADE's cut silently
    left out the dimple on that seam (a fixed turn of 37° then met a seam turned by the part).
    Zero rows where the face has no tangent frame there (the tool is placed as before)."""
    out = np.zeros((len(idx), 3))
    for k in np.unique(loc.face[idx]):
        sel = np.flatnonzero(loc.face[idx] == k)
        uv = loc.uv[idx[sel]]
        su = occ_dn(infos[k].surface, uv, 1, 0)
        sv = occ_dn(infos[k].surface, uv, 0, 1)
        lu = np.linalg.norm(su, axis=1, keepdims=True)
        lv = np.linalg.norm(sv, axis=1, keepdims=True)
        d = su / np.maximum(lu, DIVISION_GUARD) + sv / np.maximum(lv, DIVISION_GUARD)
        ok = (lu[:, 0] > UNIT_NORM_EPS) & (lv[:, 0] > UNIT_NORM_EPS)
        out[sel] = np.where(ok[:, None], d, 0.0)
    return out

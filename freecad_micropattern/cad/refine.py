"""Exact refinement: project engine points from the mesh onto the B-rep faces.

For a point in triangle t with barycentric b, the (u, v) of the triangle's
corners interpolated by b is a start within the chord error of the point's
projection.  A few Gauss-Newton steps on |S(u, v) - p|² then find the
closest point of the face's surface to the mesh point p; the refined point
is ``S(u, v)`` itself, so it lies on the surface up to rounding, and its
normal is the surface normal there (signed like ``face.normalAt``).  Each
step uses the part of the residual in the current tangent plane, so the
answer is the true foot point even though the derivatives of the start
are reused.

Cost: the surface is evaluated through :mod:`.surface_eval`: in numpy for
planes, cylinders, cones, spheres, tori and surfaces of revolution or
extrusion of B-spline curves (checked against OCC on the face first), else
one OCC call per point (``Surface.value`` 0.6 µs, ``Surface.getDN`` 1.1 µs,
``Surface.normal`` 1 µs; about 8 calls a point).  ``Surface.parameter``
(OCC's own projection, 0.4 ms on a B-spline) is used only for the few points
whose start is far off, and by :mod:`.verify` to check a sample
independently.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from ..engine.compiled import in_threads
from ..engine.errors import SettingsError
from ..engine.tolerances import (DIVISION_GUARD, RELATIVE_EPS, SINGULAR_DET_EPS,
                                 STEP_TOLERANCE)
from . import meridian
from .freecad_env import import_freecad
from .surface_eval import evaluator, first_form

FreeCAD, Part, Mesh, MeshPart = import_freecad()

MAX_ITERATIONS = 10
#: Iteration at which points still moving get fresh derivatives.
REFRESH_AT = 4


@dataclass
class Refinement:
    """Points on the exact faces and what was measured on the way.

    points:  (N, 3) float64 mm: on the exact faces (``exact``) or the engine's
             mesh points unchanged (``smooth``/``facet``).
    normals: (N, 3) float64 unit: exact normals or the engine's.
    uv:      (N, 2) float64 (u, v) of the projection on the point's face.
    projected: (N, 3) float64 closest points on the exact surfaces.
    exact_normals: (N, 3) float64 exact unit normals at ``projected``, signed
             like the output normals are meant to be (face orientation,
             mesh consistency, ``invert_normals``).
    face:    (N,) int64 face index of each point.
    offset:  (N,) float64 mm, distance from the engine's mesh point to its
             projection (the chord error the refinement removed).
    deviation: (N,) float64 mm, distance of the output points to ``projected``.
    normal_error_deg: (N,) float64, angle between output and exact normals.
    orientation: (N,) float64 ±1, factor from ``face.normalAt`` to the
             intended normal (−1 where the mesh or ``invert_normals`` flips it).
    info:    dict of counts (iterations, fallbacks) and seconds.
    """

    points: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    projected: np.ndarray
    exact_normals: np.ndarray
    face: np.ndarray
    offset: np.ndarray
    deviation: np.ndarray
    normal_error_deg: np.ndarray
    orientation: np.ndarray
    info: dict = field(default_factory=dict)


def topology_corner_uv(tess, topology):
    """(m, 3, 2) corner (u, v) and (m,) bool "flipped" of the topology's triangles.

    The engine welds vertices, drops triangles and may reverse some to make
    the winding consistent; corners are matched back to the input triangle
    through ``vertex_map``/``kept_triangles`` rather than assumed in place.
    """
    kept = topology.kept_triangles
    welded = topology.vertex_map[tess.mesh.triangles[kept]]          # (m, 3) input corners, welded
    corners = topology.mesh.triangles                                 # (m, 3)
    match = welded[:, None, :] == corners[:, :, None]                 # [t, k, j]: topo k == input j
    if not np.all(match.any(axis=2)):
        raise RuntimeError("internal error: a topology triangle does not match its input triangle")
    perm = np.argmax(match, axis=2)                                   # (m, 3)
    cuv = tess.corner_uv[kept[:, None], perm]
    flipped = perm[:, 1] != (perm[:, 0] + 1) % 3
    return cuv, flipped


def clamp_bounds(face, surface):
    """(u0, u1, v0, v1) to clamp to, with ±inf where the face wraps a periodic direction."""
    u0, u1, v0, v1 = face.ParameterRange
    out = [u0, u1, v0, v1]
    for k, (lo, hi), per in ((0, (u0, u1), "isUPeriodic"), (2, (v0, v1), "isVPeriodic")):
        try:
            periodic = getattr(surface, per)()
            period = surface.UPeriod() if k == 0 else surface.VPeriod()
        except Exception:  # noqa: BLE001 - not periodic
            periodic, period = False, None
        if periodic and period and hi - lo >= period * (1 - RELATIVE_EPS):
            out[k], out[k + 1] = -np.inf, np.inf
    return out


def project(surface, points, uv, bounds, max_iterations=MAX_ITERATIONS, tolerance=STEP_TOLERANCE,
            ev=None):
    """Closest points of ``surface`` to ``points`` by Gauss-Newton from ``uv``.

    points: (n, 3) mm; uv: (n, 2) start; bounds: (u0, u1, v0, v1) clamp box.
    Each step solves for the part of the residual that lies in the tangent
    plane at the current point (the current ``Surface.normal`` removes the
    rest), so the fixed point is the true foot point, while the first
    derivatives are those of the start, reused (a simplified Newton
    method): the starts are within the chord error of the answer, so the
    Jacobian hardly changes, and a step costs two C calls per point instead
    of four.  Points still moving after :data:`REFRESH_AT` steps get fresh
    derivatives.  A point stops at the last evaluated (u, v) once the step
    it would take is below ``tolerance``, so ``S(u, v)`` and the normal need
    no further evaluation.
    ev: the surface's :func:`surface_eval.evaluator` (made here if None).
    Returns ``(uv (n, 2), s (n, 3) = S(uv), normal (n, 3) surface.normal at
    uv (NaN rows where undefined), iterations (n,) int64, converged (n,) bool)``.
    """
    if ev is None:
        ev = evaluator(surface, bounds)
    uv = np.array(uv, dtype=np.float64).reshape(-1, 2)
    lo = np.array([bounds[0], bounds[2]])
    hi = np.array([bounds[1], bounds[3]])
    n = len(uv)
    out_s = np.zeros((n, 3))
    out_n = np.zeros((n, 3))
    iters = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=bool)
    su = np.zeros((n, 3))
    sv = np.zeros((n, 3))
    active = np.arange(n)
    for it in range(max_iterations):
        if len(active) == 0:
            break
        q = uv[active]
        # Fresh derivatives cost nothing extra when the evaluation is vectorised.
        fresh = it == 0 or it == REFRESH_AT or ev.kind != "occ"
        s, nrm, d_u_, d_v_ = ev.evaluate(q, derivatives=fresh)
        out_s[active], out_n[active] = s, nrm
        if fresh:
            su[active], sv[active] = d_u_, d_v_
        a_u, a_v = su[active], sv[active]
        r = points[active] - s
        good = np.all(np.isfinite(nrm), axis=1)
        nn = np.where(good[:, None], nrm, 0.0)
        r_t = r - np.einsum("ij,ij->i", r, nn)[:, None] * nn
        a11, a12, a22 = first_form(a_u, a_v)
        b1 = np.einsum("ij,ij->i", a_u, r_t)
        b2 = np.einsum("ij,ij->i", a_v, r_t)
        det = a11 * a22 - a12 * a12
        ok = det > SINGULAR_DET_EPS * np.maximum(a11 * a22, DIVISION_GUARD)
        safe = np.where(ok, det, 1.0)
        d_u = np.where(ok, (a22 * b1 - a12 * b2) / safe, 0.0)
        d_v = np.where(ok, (a11 * b2 - a12 * b1) / safe, 0.0)
        step = np.linalg.norm(a_u * d_u[:, None] + a_v * d_v[:, None], axis=1)
        iters[active] += 1
        done = (step <= tolerance) | ~ok
        converged[active[done]] = True
        # A step longer than the distance itself is not a projection step
        # (a singular point nearby): shorten it.
        limit = np.linalg.norm(r, axis=1) * 1.5 + tolerance
        shrink = np.where(step > limit, limit / np.maximum(step, DIVISION_GUARD), 1.0)
        move = ~done
        q = q[move] + np.stack([d_u[move], d_v[move]], axis=1) * shrink[move, None]
        active = active[move]
        uv[active] = np.clip(q, lo, hi)
    if len(active):                      # out of iterations: evaluate where they ended
        out_s[active] = ev.value(uv[active])
        out_n[active] = ev.normal(uv[active])
    return uv, out_s, out_n, iters, converged


#: A face with at least this many points evaluated in numpy is projected in one thread a
#: core, a share of the points each: every point's iteration is its own, so the answer is
#: the same, and numpy's large operations run without the GIL (1.2 M points on the glass:
#: 3.5 s in one thread, see make bench's *whole call*, the CLI's refine).  OCC's own
#: evaluation holds the GIL: those faces stay in one thread.
SPLIT_FROM = 100_000


def _in_shares(work, count):
    """``work(a, b)`` over 0..count, in one thread a core where :data:`SPLIT_FROM` says, the
    shares' arrays (or tuples of arrays) joined in order: the same as one call."""
    parts = in_threads(work, count, SPLIT_FROM)
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(column) for column in zip(*parts))
    return np.concatenate(parts)


def _project_split(surface, p, start, bounds, ev):
    """:func:`project` of ``p`` from ``start`` with ``ev``, the points shared among threads
    where :data:`SPLIT_FROM` says (the same result); on a surface of revolution that goes
    all the way round, by its meridian (:mod:`.meridian`; 1.2 M points of the glass:
    refinement 2.1-3.2 -> 1.3-2.0 s), the two-parameter steps where it leaves points."""
    if ev.kind == "occ":
        return project(surface, p, start, bounds, ev=ev)
    if ev.kind != "revolution" or not meridian.whole_turn(bounds):
        return _in_shares(lambda a, b: project(surface, p[a:b], start[a:b], bounds, ev=ev),
                          len(p))
    out = list(_in_shares(lambda a, b: meridian.project(ev, p[a:b], start[a:b], bounds,
                                                        MAX_ITERATIONS, STEP_TOLERANCE),
                          len(p)))
    rest = np.flatnonzero(~out[5])
    if len(rest):
        for j, value in enumerate(project(surface, p[rest], start[rest], bounds, ev=ev)):
            out[j][rest] = value
    return tuple(out[:5])


def _values_split(ev, uv):
    """(n, 3) S(uv) of (n, 2) parameters, shared among threads like :func:`project` where the
    evaluation is numpy's (the same values)."""
    if ev.kind == "occ":
        return ev.value(uv)
    return _in_shares(lambda a, b: ev.value(uv[a:b]), len(uv))


def _angle_deg(a, b):
    dot = np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    return np.degrees(np.arctan2(cross, dot))


def _refine_face(tess, k, p, start, far_limit, fallback, counts):
    """Project the points ``p`` ((m, 3) mm) of face ``k`` from their start (u, v) ((m, 2)).

    A start farther than ``far_limit`` mm from its point is replaced by OCC's
    projection; a projection that ends farther than its start is undone; where
    the exact normal is undefined (a pole or apex) ``fallback`` ((m, 3), the
    mesh's normals in the face's sense) is kept.  ``counts`` (restarts,
    reverted, singular) is added to.  Returns ``(kind, uv (m, 2), points (m, 3),
    normals (m, 3), iterations (m,), converged (m,))``.
    """
    surface = tess.surfaces[k]
    bounds = clamp_bounds(tess.faces[k], surface)
    ev = evaluator(surface, bounds)
    start = start.copy()
    s0 = _values_split(ev, start)
    d0 = np.linalg.norm(p - s0, axis=1)
    far = np.nonzero(d0 > far_limit)[0]
    if len(far):
        counts["restarts"] += len(far)
        start[far] = [surface.parameter(FreeCAD.Vector(*q)) for q in p[far].tolist()]
        s0[far] = ev.value(start[far])
        d0[far] = np.linalg.norm(p[far] - s0[far], axis=1)
    fuv, s, nrm, it, ok = _project_split(surface, p, start, bounds, ev)
    d = np.linalg.norm(p - s, axis=1)
    worse = d > d0 * (1 + RELATIVE_EPS) + STEP_TOLERANCE
    if np.any(worse):                   # never end farther than the start
        counts["reverted"] += int(np.count_nonzero(worse))
        fuv[worse], s[worse] = start[worse], s0[worse]
        nrm[worse] = ev.normal(start[worse])
    nrm = nrm * tess.normal_sign[k]
    bad = ~np.all(np.isfinite(nrm), axis=1)
    if np.any(bad):
        # Exactly on a pole or apex the normal is undefined (and
        # face.normalAt can point either way there): keep the mesh's.
        counts["singular"] += int(np.count_nonzero(bad))
        nrm[bad] = fallback[bad]
    return ev.kind, fuv, s, nrm, it, ok


def refine_points(tess, topology, tri, bary, points, normals, mode="exact", invert=False,
           start_tolerance=None):
    """Project engine points onto the exact faces.

    tess: :class:`~.tessellate.Tessellation`; topology: the engine's
    :class:`Topology` of ``tess.mesh``; tri (N,), bary (N, 3), points (N, 3),
    normals (N, 3): from the engine's PatternResult.  mode: ``exact`` moves
    points and normals onto the faces; ``smooth``/``facet`` keep the
    engine's and only measure them.  start_tolerance: mm; a start (u, v)
    farther than this from its point is replaced by OCC's projection
    (default: 20 × the deflection).
    Returns :class:`Refinement`.
    """
    if mode not in ("exact", "smooth", "facet"):
        raise SettingsError("normals must be exact, smooth or facet, got %r" % (mode,),
                            setting="normals")
    t0 = time.perf_counter()
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(tri, dtype=np.int64).reshape(-1)
    bary = np.asarray(bary, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    cuv, flipped = topology_corner_uv(tess, topology)
    face = topology.mesh.face_ids[tri] if n else np.zeros(0, dtype=np.int64)
    uv0 = np.einsum("ik,ikj->ij", bary, cuv[tri]) if n else np.zeros((0, 2))
    far_limit = 20.0 * tess.deflection if start_tolerance is None else float(start_tolerance)

    orientation = np.where(flipped[tri], -1.0, 1.0) if n else np.zeros(0)
    if invert:
        orientation = -orientation
    uv = np.empty((n, 2))
    proj = np.empty((n, 3))
    exact_n = np.empty((n, 3))
    iters = np.zeros(n, dtype=np.int64)
    conv = np.zeros(n, dtype=bool)
    counts = {"restarts": 0, "reverted": 0, "singular": 0}
    kinds = {}
    for k in np.unique(face):
        idx = np.nonzero(face == k)[0]
        kind, fuv, s, nrm, it, ok = _refine_face(tess, k, points[idx], uv0[idx], far_limit,
                                                 normals[idx] * orientation[idx, None], counts)
        kinds[kind] = kinds.get(kind, 0) + len(idx)
        uv[idx], proj[idx], exact_n[idx], iters[idx], conv[idx] = fuv, s, nrm, it, ok
    restarts, reverted, singular = counts["restarts"], counts["reverted"], counts["singular"]

    exact_n = exact_n * orientation[:, None]
    exact_n /= np.maximum(np.linalg.norm(exact_n, axis=1), DIVISION_GUARD)[:, None]
    offset = np.linalg.norm(points - proj, axis=1)
    if mode == "exact":
        out_p, out_n = proj.copy(), exact_n.copy()
        # the output is the projection: its distance and angle to it are 0 to the bit (the
        # norm of p - p, the angle of n to itself, n × n being 0), not worth 0.07 s to
        # compute at 1.2 M points
        deviation, error = np.zeros(n), np.zeros(n)
    else:
        out_p, out_n = points.copy(), normals.copy()
        deviation = np.linalg.norm(out_p - proj, axis=1)
        error = _angle_deg(out_n, exact_n) if n else np.zeros(0)
    info = {
        "mode": mode,
        "points": int(n),
        "iterations_max": int(iters.max()) if n else 0,
        "iterations_mean": float(iters.mean()) if n else 0.0,
        "not_converged": int(np.count_nonzero(~conv)),
        "restarted_by_projection": int(restarts),
        "reverted_to_start": int(reverted),
        "singular_normals": int(singular),
        "flipped_by_mesh_orientation":
            int(np.count_nonzero(orientation * (-1 if invert else 1) < 0)),
        "offset_max_mm": float(offset.max()) if n else 0.0,
        "evaluation": kinds,
        "seconds": time.perf_counter() - t0,
    }
    return Refinement(out_p, out_n, uv, proj, exact_n, face, offset, deviation,
                      error, orientation, info)

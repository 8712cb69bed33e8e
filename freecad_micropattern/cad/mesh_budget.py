"""How many triangles a tessellation will make, known before OpenCASCADE makes them.

BRepMesh makes an edge no longer than what keeps the chord within the linear deflection δ
(ℓ ≤ √(8δ/κ) on a curvature κ) and the turn of the normal within the angular deflection θ
(ℓ ≤ θ/κ).  A wavy freeform face (a terrain of 312 × 323 poles) at θ = 0.1 rad needs more
than half a million triangles and minutes to mesh, for a pattern of a few thousand points.
So the faces are sampled first (:data:`GRID` cells a face, the principal curvatures and the
area of each), the triangle count is estimated as

    2 · Σ over cells of  area / (ℓ₁ ℓ₂ / 2),   ℓᵢ = min(θ/κᵢ, √(8δ/κᵢ), the face's size)

(κ₁, κ₂ the principal curvatures: a cylinder is meshed in long strips)
plus two per boundary node, and the angular deflection is coarsened, in
:data:`COARSER` steps, until the estimate fits the budget (a pattern's points need far fewer
triangles than a terrain's waves: θ = 0.4 rad keeps the chord of an arc within 0.7 % of its
length, θ²/24).  A run the budget cannot hold even so stops with the estimate, before any
meshing.  The estimate is within a factor of four (or a thousand triangles) of OCC's count on
a terrain, the glass, the seal ring, a R 1 cylinder and a sphere (``tests/test_mesh_budget.py``).
"""

import math

import numpy as np

from ..engine.errors import SettingsError
from .tessellate import DEFAULT_ANGULAR_DEFLECTION

#: Angular deflections (rad) tried in turn when the default's estimate exceeds the budget.
COARSER = (DEFAULT_ANGULAR_DEFLECTION, 0.15, 0.25, 0.4, 0.6)
#: Triangles a run may make: at least this many, or 4 per expected point.
MIN_BUDGET = 300_000
PER_POINT = 4
#: A run estimated above this many triangles stops, whatever its settings.
MAX_TRIANGLES = 6_000_000
#: Sample cells per parameter direction: analytic faces have smooth curvature.
GRID = {"BSplineSurface": 48, "BezierSurface": 32, "SurfaceOfRevolution": 48,
        "SurfaceOfExtrusion": 48, "OffsetSurface": 48}
DEFAULT_GRID = 8
#: BRepMesh makes about twice the ideal count (its edges are shorter than both bounds
#: allow); measured on a glass of revolution, a terrain, a seal ring and a cylinder.
OCC_FACTOR = 2.0


def budget(points):
    """Triangles a run of about ``points`` points may make."""
    return int(max(MIN_BUDGET, PER_POINT * points))


def _grid(face):
    return GRID.get(type(face.Surface).__name__, DEFAULT_GRID)


def sample_face(face):
    """(area (k,) mm², curvatures (k, 2) 1/mm, the larger first, size mm): the cells of a
    ``GRID`` × ``GRID`` grid over the face's parameter range (cells outside a trimmed face
    count by their share of its area: the areas are scaled to ``face.Area``) and the face's
    size (the diagonal of its bounding box: no edge is longer)."""
    s = face.Surface
    u0, u1, v0, v1 = face.ParameterRange
    g = _grid(face)
    uc = u0 + (np.arange(g) + 0.5) * (u1 - u0) / g
    vc = v0 + (np.arange(g) + 0.5) * (v1 - v0) / g
    area = np.zeros(g * g)
    kappa = np.zeros((g * g, 2))
    du, dv = (u1 - u0) / g, (v1 - v0) / g
    k = 0
    for u in uc.tolist():
        for v in vc.tolist():
            try:
                a = s.getDN(u, v, 1, 0).cross(s.getDN(u, v, 0, 1)).Length * du * dv
                c = sorted((abs(s.curvature(u, v, "Max")), abs(s.curvature(u, v, "Min"))),
                           reverse=True)
            except Exception:  # noqa: BLE001 - a singular point (a pole): no curvature here
                a, c = 0.0, (0.0, 0.0)
            area[k], kappa[k] = a, c
            k += 1
    total = float(area.sum())
    if total > 0:
        area *= float(face.Area) / total
    return area, kappa, float(face.BoundBox.DiagonalLength)


def _boundary_nodes(face, deflection, angle):
    """Nodes BRepMesh puts on the face's edges: each edge by the same two bounds."""
    n = 0
    for e in face.Edges:
        length = float(e.Length)
        if length <= 0:
            continue
        try:
            c = e.Curve
            r = getattr(c, "Radius", None)
            kappa = 1.0 / r if r else 0.0
        except Exception:  # noqa: BLE001 - no curve: a degenerated edge
            kappa = 0.0
        if kappa > 0:
            step = min(angle / kappa, math.sqrt(8.0 * deflection / kappa))
            n += max(2, int(math.ceil(length / step)))
        else:
            n += 2
    return n


def estimate(samples, deflection, angle):
    """Estimated triangles of faces sampled by :func:`face_samples` at linear deflection
    ``deflection`` mm and angular deflection ``angle`` rad."""
    total = 0.0
    for area, kappa, size, nodes in samples:
        with np.errstate(divide="ignore"):
            ell = np.minimum(angle / kappa, np.sqrt(8.0 * deflection / kappa))
        ell = np.minimum(ell, size)               # along a straight direction: the face's size
        total += OCC_FACTOR * float(np.sum(area / (0.5 * ell[:, 0] * ell[:, 1]))) + 2 * nodes
    return int(total)


def face_samples(faces, deflection, angle):
    """What :func:`estimate` needs of each face: (areas, curvatures, size, boundary nodes at
    the finest angle tried)."""
    return [sample_face(f) + (_boundary_nodes(f, deflection, angle),) for f in faces]


def choose(faces, deflection, points, user_angle=None):
    """(angular deflection rad, report dict) for meshing ``faces`` at ``deflection`` mm.

    The default (``user_angle`` None) is the finest of :data:`COARSER` whose estimate fits
    :func:`budget` of ``points``; when none does, the run stops with the estimate (the linear
    deflection then sets the count: a coarser one, or a finer pitch, is the user's call).  A
    user's ``user_angle`` (rad) is kept; such a run stops only above :data:`MAX_TRIANGLES`.
    Raises :class:`SettingsError` with the estimate, before any meshing.
    """
    limit = budget(points)
    first = COARSER[0] if user_angle is None else float(user_angle)
    samples = face_samples(faces, deflection, first)
    tried = []
    for angle in ([first] if user_angle is not None else COARSER):
        n = estimate(samples, deflection, angle)
        tried.append({"angular_deflection_rad": angle, "estimated_triangles": n})
        if n <= (MAX_TRIANGLES if user_angle is not None else limit):
            source = "user" if user_angle is not None else (
                "default" if angle == COARSER[0] else "coarsened to fit %d triangles" % limit)
            return angle, {"angular_deflection_source": source, "estimated_triangles": n,
                           "triangle_budget": limit, "estimates": tried}
    last = tried[-1]
    if user_angle is not None:
        raise SettingsError(
            "tessellating these faces at deflection %g mm and angular deflection %.3g° would "
            "make about %.3g triangles, more than %.3g; give a coarser deflection or angular "
            "deflection" % (deflection, math.degrees(user_angle), last["estimated_triangles"],
                            MAX_TRIANGLES), setting="angular_deflection")
    raise SettingsError(
        "tessellating these faces would make about %.3g triangles even at an angular deflection "
        "of %.3g°, for a pattern of about %d points (a budget of %d); give an angular "
        "deflection to mesh them anyway (up to %.3g triangles), or a coarser deflection"
        % (last["estimated_triangles"], math.degrees(COARSER[-1]), points, limit,
           MAX_TRIANGLES), setting="angular_deflection")

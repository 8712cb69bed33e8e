"""The faces of one directly built feature, and the rim curve they share with the tile.

A rim is a periodic B-spline p-curve of degree :data:`RIM_DEGREE` on
:data:`RIM_POLES` poles on the textured face (:func:`rim_edge`, fitted by
:func:`rim_fit_matrix` to the rim samples solved in the face's (u, v)).  On
it stand the feature's own faces: a patch of the tool's sphere split by the
rim (:func:`curved_sphere_feature`), the tool's cone bounded by the rim
(:func:`curved_cone_feature`), or on a plane the primitive tool's faces
(:class:`PlanarTool`).  :mod:`.build` puts them into the tiles.
"""

import math

import numpy as np

from ...engine.tolerances import OCC_CONFUSION
from ..freecad_env import import_freecad
from .errors import TextureError
from .tools import cap_face_index, local_tool, placed

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Rim fit: periodic B-spline degree and pole count (see :mod:`.build`'s docstring).
RIM_DEGREE = 7
RIM_POLES = 16

V = FreeCAD.Vector
V2 = FreeCAD.Base.Vector2d


# ---------------------------------------------------------------- rims

def _cardinal(x, p):
    from math import comb, factorial

    out = np.zeros_like(x, dtype=np.float64)
    for k in range(p + 2):
        out += (-1) ** k * comb(p + 1, k) * np.clip(x - k, 0.0, None) ** p
    out /= factorial(p)
    out[(x < 0) | (x > p + 1)] = 0.0
    return out


def periodic_basis(theta, poles=RIM_POLES, degree=RIM_DEGREE):
    """(len(theta), poles) uniform periodic B-spline basis on [0, 2π)."""
    step = 2.0 * math.pi / poles
    x = (np.asarray(theta)[:, None] / step - np.arange(poles)[None, :]) % poles
    return _cardinal(x, degree)


def rim_fit_matrix(theta):
    """Least-squares map from rim samples (M, ·) to periodic B-spline poles."""
    return np.linalg.pinv(periodic_basis(theta))


def rim_edge(surface, poles_uv):
    """A closed edge on ``surface`` from (RIM_POLES, 2) periodic pcurve poles."""
    curve = Part.Geom2d.BSplineCurve2d()
    count = len(poles_uv)
    knots = [2.0 * math.pi * i / count for i in range(count + 1)]
    curve.buildFromPolesMultsKnots([V2(float(u), float(v)) for u, v in poles_uv], [1] * (count + 1),
                                   knots, True, RIM_DEGREE)
    return curve.toShape(surface)


# ---------------------------------------------------------------- feature faces

def sphere_for(spec, centre, n):
    """The tool's sphere, framed so the feature sits at (u, v) = (π, 0), far from poles and seam."""
    n = np.asarray(n, dtype=np.float64)
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    axis = np.cross(n, ref)
    axis /= np.linalg.norm(axis)
    x = spec.sign * n                 # the feature is at -x from the centre
    y = np.cross(axis, x)
    sphere = Part.Sphere()
    sphere.Radius = spec.sphere_radius
    rot = FreeCAD.Rotation(V(*x), V(*y), V(*axis), "ZXY")
    sphere.transform(FreeCAD.Placement(V(*map(float, centre)), rot).toMatrix())
    return sphere


def sphere_feature_face(spec, edge, centre, n, alpha):
    """The part of the tool sphere inside the rim ``edge``, oriented for the solid."""
    sphere = sphere_for(spec, centre, n)
    patch = sphere.toShape(math.pi - alpha, math.pi + alpha, -alpha, alpha)
    cut_edge = edge.reversed() if spec.sign > 0 else edge
    left, right = Part.makeSplitShape(patch, [(cut_edge, patch)])
    inner = None
    for face in list(left) + list(right):
        if face.isPartOfDomain(math.pi, 0.0):
            inner = face
            break
    if inner is None:
        raise TextureError("internal: the dimple face could not be cut from its sphere")
    return inner.reversed() if spec.sign > 0 else inner


def rim_alpha(spec):
    """Half-width (rad) of the sphere patch that holds a rim, with room to spare."""
    R = spec.sphere_radius
    half = math.asin(min(1.0, spec.radius / R))
    if spec.sphere_radius - spec.depth < 0:
        half = math.pi - half
    return min(1.45, 1.25 * half + 0.05)


def curved_sphere_feature(info, spec, rim_uv, fit, point, normal, alpha):
    """(rim edge, [face]) of one spherical feature built directly on a curved face."""
    edge = rim_edge(info.surface, fit @ rim_uv)
    centre = point + spec.sign * (spec.sphere_radius - spec.depth) * normal
    return edge, [sphere_feature_face(spec, edge, centre, normal, alpha)]


def curved_cone_feature(info, spec, rim_uv, fit, point, normal):
    """(rim edge, [face]) of one conical feature built directly on a curved face.

    The face lies on the tool's own cone (apex ``depth`` below the point, base
    radius D/2 at it), bounded by the rim on the textured face: OpenCASCADE
    makes it from the surface and the rim wire, and ShapeFix adds the rim's
    p-curve on the cone, its seam and the degenerate edge at the apex.  The
    fixed face holds a copy of the rim, so that copy is the edge the tile's
    hole is cut with (it keeps the p-curve on the textured face).  No
    cone/face intersection is computed: on OpenCASCADE 7.8 those take seconds
    each (IntPatch_ALineToWLine).
    """
    edge = rim_edge(info.surface, fit @ rim_uv)
    n = V(*map(float, normal))
    apex = V(*map(float, point)) - n * (spec.sign * spec.depth)
    cone = Part.Cone(apex, apex + n * (spec.sign * spec.depth), 0.0, spec.radius)
    face = Part.Face(cone, Part.Wire([edge]))
    face.fix(OCC_CONFUSION, OCC_CONFUSION, OCC_CONFUSION)
    rims = [e for e in face.Edges if e.isClosed() and not e.Degenerated]
    if len(rims) != 1 or not face.isValid() or not face.Area > 0.0:
        raise TextureError("internal: the cone face could not be bounded by its rim")
    return rims[0], [face.reversed() if spec.sign > 0 else face]


class PlanarTool:
    """The primitive of a feature on a planar face: its cap lies in the face's plane."""

    def __init__(self, spec):
        self.spec = spec
        self.proto = local_tool(spec, None)
        self.cap = cap_face_index(self.proto)
        if self.cap is None:
            raise TextureError("internal: the %s tool has no cap in its base plane" % spec.feature)

    def feature(self, point, normal):
        """(rim edge, faces) of one feature at point with axis normal."""
        tool = placed(self.proto, point, normal)
        tf = tool.Faces
        rim = tf[self.cap].OuterWire
        if len(rim.Edges) != 1:
            raise TextureError("internal: the %s tool's rim is not one edge" % self.spec.feature)
        own = [f for j, f in enumerate(tf) if j != self.cap]
        return rim.Edges[0], ([f.reversed() for f in own] if self.spec.sign > 0 else own)

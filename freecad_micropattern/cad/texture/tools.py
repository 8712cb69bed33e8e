"""The texture features as tools: sizes, rim equations, solids and volumes.

Every feature is a tool solid placed at a pattern point p with its axis
along the outward unit normal n there; in the tool's local frame the origin
is p and +z is n (outside the material), all lengths in mm:

- ``sphere``: a spherical dimple of diameter D (on a plane) and depth h, the
  laser-texturing shape: sphere radius R = (D²/4 + h²)/(2h), centre at
  z = R − h (a bump with ``fuse``: centre at z = −(R − h)).  h ≤ D/2 (at
  most a hemisphere: deeper would undercut).
- ``hole``: a cylinder of diameter D, ``depth`` deep to the end of the full
  diameter, with a 118° drill point below it (or a flat bottom); a pin with
  ``fuse``.
- ``cone``: a cone of base diameter D at the surface and apex ``depth``
  below it (a conical pin with ``fuse``).
- ``tool``: any solid given in its own frame; it is placed with its z axis
  along n and its origin at p (``Rotation(Z, n)``, the shortest turn).

A bump (``fuse``) is the mirror image of a dimple through the tangent
plane, so every formula below is written for a cut and used for a fuse with
z → −z (and the surface curvature negated).

Volumes are exact on a plane.  On a curved face the surface near p is its
osculating quadric z = ½·κ(θ)·r², κ(θ) the normal curvature in the tangent
direction θ (negative where the surface falls away from n, as outside a
cylinder); the removed (or added) volume is integrated exactly in r and by
the trapezoid rule in θ (periodic, so it converges geometrically).  The
neglected terms are of order (D·κ)² relative, below 1e-4 for dimples much
smaller than the radius of curvature (:func:`closed_form_error` bounds them;
the texture check measures a feature whose bound passes its tolerance by
its own Boolean instead).
"""

import math

import numpy as np

from ...engine.tolerances import GEOMETRIC_EPS, ROUNDING_EPS, UNIT_NORM_EPS
from ..freecad_env import import_freecad
from .spec import tool_radius

FreeCAD, Part, Mesh, MeshPart = import_freecad()


# ---------------------------------------------------------------- rim equation

def rim_function(spec, r2, z):
    """f(r², z) in the tool frame (cut convention): < 0 inside the tool's side wall, 0 on it.

    r2, z: arrays of squared distance from the axis and height along n (mm²,
    mm); for a fuse pass −z.  The rim of a feature is where the surface
    meets f = 0.
    """
    a = spec.radius
    if spec.feature == "sphere":
        c = spec.sphere_radius - spec.depth
        return r2 + (z - c) ** 2 - spec.sphere_radius ** 2
    if spec.feature == "cone":
        return np.sqrt(np.maximum(r2, 0.0)) - a * (1.0 + z / spec.depth)
    if spec.feature == "tool":
        a = tool_radius(spec.tool_shape)
    return r2 - a * a


# ---------------------------------------------------------------- volumes

def feature_volumes(spec, kappa):
    """Volume (mm³) each feature removes (cut) or adds (fuse).

    kappa: (k, M) normal curvatures of the surface at each feature's point in
    M equally spaced tangent directions (1/mm, negative where the surface
    falls away from the outward normal), or None for a plane.  Returns (k,)
    float64; NaN for a user tool on a curved face (no closed form).
    """
    if kappa is None:
        kappa = np.zeros((1, 1))
        single = True
    else:
        kappa = np.asarray(kappa, dtype=np.float64)
        single = False
    k = spec.sign * kappa          # a bump is a dimple on the mirrored surface
    a, h = spec.radius, spec.depth
    if spec.feature == "sphere":
        R = spec.sphere_radius
        c = R - h
        q = R * R - c * c            # = D²/4
        b = 1.0 - c * k
        s = 2.0 * q / (b + np.sqrt(b * b + k * k * q))      # r*² of the rim, stable as k -> 0
        inner = k * s * s / 8.0 - c * s / 2.0 + (R ** 3 - np.maximum(R * R - s, 0.0) ** 1.5) / 3.0
    elif spec.feature == "cone":
        disc = np.maximum((h / a) ** 2 - 2.0 * k * h, 0.0)
        r = 2.0 * h / (h / a + np.sqrt(disc))
        inner = k * r ** 4 / 8.0 + h * r * r / 2.0 - h * r ** 3 / (3.0 * a)
    elif spec.feature == "hole":
        bottom = a * a * (h + spec.tip / 3.0) / 2.0          # ∫ -z_b r dr, flat part and point
        inner = k * a ** 4 / 8.0 + bottom
    else:
        vol = tool_volume_on_plane(spec)
        return np.where(np.all(k == 0, axis=1), vol, np.nan)
    vol = 2.0 * math.pi * inner.mean(axis=1)
    return vol[:1] if single else vol


#: The closed forms take the surface as its quadric at the feature's point; their relative
#: error grows as (a κ)², a the feature's radius and κ the largest normal curvature there.
#: Measured against each feature's own Boolean on a torus (a κ = 0.32: up to 0.034 (a κ)²)
#: and a B-spline ellipsoid; about three times that is taken as the bound.
CLOSED_FORM_ERROR = 0.1


def closed_form_error(spec, kappa):
    """(k,) bound of :func:`feature_volumes`' relative error at features with normal
    curvatures kappa (k, M) 1/mm: :data:`CLOSED_FORM_ERROR` × (radius × largest |κ|)²."""
    return CLOSED_FORM_ERROR * (spec.radius * np.max(np.abs(kappa), axis=1)) ** 2


def planar_volume(spec):
    """Volume of one feature on a plane (mm³)."""
    return float(feature_volumes(spec, None)[0])


_TOOL_VOLUME_CACHE = {}


def tool_volume_on_plane(spec):
    """Volume of a user tool below (cut) or above (fuse) its z = 0 plane, by one Boolean."""
    key = (id(spec.tool_shape), spec.fuse)
    if key not in _TOOL_VOLUME_CACHE:
        bb = spec.tool_shape.BoundBox
        size = 4.0 * max(bb.DiagonalLength, 1.0)
        z0 = 0.0 if spec.fuse else -size
        half = Part.makeBox(size, size, size, FreeCAD.Vector(-size / 2, -size / 2, z0))
        _TOOL_VOLUME_CACHE[key] = float(spec.tool_shape.common(half).Volume)
    return _TOOL_VOLUME_CACHE[key]


# ---------------------------------------------------------------- solids

def rotation_to(n):
    """The shortest rotation taking +Z to the unit vector n (FreeCAD.Rotation)."""
    return FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), FreeCAD.Vector(*[float(c) for c in n]))


def placement(p, n):
    """Placement of a tool frame at point p with z along n."""
    return FreeCAD.Placement(FreeCAD.Vector(*[float(c) for c in p]), rotation_to(n))


def _profile_solid(points):
    """Revolve a closed profile [(r, z), ...] in the xz plane about the z axis (a solid)."""
    pts = [FreeCAD.Vector(r, 0.0, z) for r, z in points]
    wire = Part.makePolygon(pts + [pts[0]])
    return Part.Face(wire).revolve(FreeCAD.Vector(), FreeCAD.Vector(0, 0, 1), 360)


def local_tool(spec, above=None):
    """The tool solid in its local frame, reaching ``above`` mm beyond the surface.

    For a cut the tool starts at z = +above (outside the material) and goes
    down; for a fuse it starts at z = −above (inside) and goes up.  ``above``
    None gives a tool whose cap lies exactly in the plane z = 0 (used on
    planar faces: its rim is then the exact circle of radius D/2).
    """
    s = spec.sign
    top = 0.0 if above is None else float(above)
    a = spec.radius
    if spec.feature == "tool":
        return spec.tool_shape.copy()
    if spec.feature == "sphere":
        R = spec.sphere_radius
        c = R - spec.depth
        # the cap plane's latitude seen from the centre (z axis +z)
        if s > 0:                       # centre at +c, cap plane at z = +top
            ratio = (top - c) / R
            if ratio >= 1.0 - ROUNDING_EPS:
                return Part.makeSphere(R, FreeCAD.Vector(0, 0, c))
            lat = math.degrees(math.asin(max(-1.0, ratio)))
            return Part.makeSphere(R, FreeCAD.Vector(0, 0, c), FreeCAD.Vector(0, 0, 1), -90, lat)
        ratio = (c - top) / R            # centre at -c, cap plane at z = -top
        if ratio <= -1.0 + ROUNDING_EPS:
            return Part.makeSphere(R, FreeCAD.Vector(0, 0, -c))
        lat = math.degrees(math.asin(min(1.0, ratio)))
        return Part.makeSphere(R, FreeCAD.Vector(0, 0, -c), FreeCAD.Vector(0, 0, 1), lat, 90)
    d = spec.depth
    if spec.feature == "hole":
        prof = [(0.0, top), (a, top), (a, -d)]
        prof.append((0.0, -d - spec.tip) if spec.tip > 0 else (0.0, -d))
    else:  # cone
        if top > 0:
            # continue the cone's flank above the surface
            prof = [(0.0, top), (a * (1.0 + top / d), top), (0.0, -d)]
        else:
            prof = [(0.0, 0.0), (a, 0.0), (0.0, -d)]
    if s < 0:
        prof = [(r, -z) for r, z in prof]
    return _profile_solid(prof)


def cap_face_index(tool_local):
    """Index of the face of a local tool that lies in the plane z = 0 (its cap), or None."""
    for i, f in enumerate(tool_local.Faces):
        bb = f.BoundBox
        if abs(bb.ZMin) < GEOMETRIC_EPS and abs(bb.ZMax) < GEOMETRIC_EPS:
            return i
    return None


def placed(tool_local, p, n, across=None):
    """A copy of a local tool placed at p with z along n; ``across``: optional (3,) direction
    its local x axis is turned to (see :func:`seam_clear_directions`), for a tool of
    revolution about z (it does not change it)."""
    where = placement(p, n)
    if across is not None:
        z = np.asarray(n, dtype=float) / np.linalg.norm(n)
        x = np.asarray(across, dtype=float)
        x = x - (x @ z) * z
        if np.linalg.norm(x) > UNIT_NORM_EPS:
            x /= np.linalg.norm(x)
            y = np.cross(z, x)
            m = FreeCAD.Matrix(x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
                               0, 0, 0, 1)
            where = FreeCAD.Placement(FreeCAD.Vector(*[float(c) for c in p]),
                                      FreeCAD.Rotation(m))
    return tool_local.transformed(where.toMatrix(), True)

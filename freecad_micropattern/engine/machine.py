"""Machine kinematics: from points and normals to machine translations and B/A angles.

The thesis kinematics (DESIGN.md, "Conventions") is the default profile.  The
tool is vertical (+Z).  For a unit normal n = (nx, ny, nz) and a point p::

    B = atan2(nx, ny)                rotation about +Z bringing n into the YZ plane (y >= 0)
    A = atan2(hypot(nx, ny), nz)     rotation about +X bringing it onto +Z; 0 <= A <= 180
    Rz(B) = [[cB, -sB, 0], [sB, cB, 0], [0, 0, 1]]
    Rx(A) = [[1, 0, 0], [0, cA, -sA], [0, sA, cA]]
    R = Rx(A) · Rz(B),  R · n = (0, 0, 1)
    machine_xyz = S · (R · p) + offset,  S = diag(signs), signs of ±1

B is undefined when n is parallel to Z (A = 0 or 180°).  Here it is then 0:
normals whose XY part is shorter than :data:`PARALLEL_TOLERANCE` (relative
to |n|) get B = 0, so tessellation noise (nx = 1e-17) does not swing the B
axis at random.  (A machine profile that issues moves may instead keep the
previous point's B there; that belongs to the later machine-profile work.)

Units: mm for points and translations, degrees for angles.  Everything is
vectorised over the points; nothing here imports FreeCAD.
"""

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from .errors import MicroPatternError

#: |(nx, ny)| / |n| below this counts as parallel to Z (then B = 0).
PARALLEL_TOLERANCE = 1e-12

#: Column names of the machine CSV (thesis appendix D), in order.
CSV_COLUMNS = ("machine_x", "machine_y", "machine_z", "b_deg", "a_deg",
               "x", "y", "z", "nx", "ny", "nz")

THESIS_KINEMATICS = ("B = atan2(nx, ny), A = atan2(hypot(nx, ny), nz); "
                     "R = Rx(A) * Rz(B) brings the normal onto +Z; "
                     "machine_xyz = S * (R * p) + offset; B = 0 when the normal is parallel to Z")


def _as_vectors(name, values):
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MicroPatternError("%s must be an (N, 3) array, got shape %s" % (name, arr.shape))
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise MicroPatternError("%s %d is not finite: %r" % (name[:-1], bad, arr[bad].tolist()))
    return arr


def _rotation_terms(normals):
    """cos/sin of B and A straight from the normal's components.

    normals: (N, 3) float64, not necessarily unit.  Returns cB, sB, cA, sA as
    (N,) float64; raises for a zero-length normal.
    """
    length = np.linalg.norm(normals, axis=1)
    if np.any(length == 0):
        bad = int(np.flatnonzero(length == 0)[0])
        raise MicroPatternError("normal %d has zero length" % bad)
    r = np.hypot(normals[:, 0], normals[:, 1])
    parallel = r <= PARALLEL_TOLERANCE * length
    safe_r = np.where(parallel, 1.0, r)
    cB = np.where(parallel, 1.0, normals[:, 1] / safe_r)
    sB = np.where(parallel, 0.0, normals[:, 0] / safe_r)
    cA = normals[:, 2] / length
    sA = np.where(parallel, 0.0, r / length)
    return cB, sB, cA, sA


def thesis_angles(normals):
    """B and A of the thesis kinematics for each normal.

    normals: (N, 3) float64 (unit or not; only the direction matters).
    Returns (b_deg, a_deg), each (N,) float64 degrees: B in (-180, 180],
    A in [0, 180].  B = 0 where the normal is parallel to Z.
    """
    n = _as_vectors("normals", normals)
    length = np.linalg.norm(n, axis=1)
    r = np.hypot(n[:, 0], n[:, 1])
    parallel = r <= PARALLEL_TOLERANCE * length
    b = np.where(parallel, 0.0, np.degrees(np.arctan2(n[:, 0], n[:, 1])))
    a = np.degrees(np.arctan2(np.where(parallel, 0.0, r), n[:, 2]))
    return b + 0.0, a + 0.0          # + 0.0 turns -0.0 into 0.0


def rotation_matrices(b_deg, a_deg):
    """R = Rx(A) · Rz(B) for each pair of angles.

    b_deg, a_deg: (N,) degrees.  Returns (N, 3, 3) float64; ``R @ p`` turns
    a CAD point into machine orientation, and ``R @ n = +Z`` for the normal
    the angles came from.
    """
    b = np.radians(np.atleast_1d(np.asarray(b_deg, dtype=np.float64)))
    a = np.radians(np.atleast_1d(np.asarray(a_deg, dtype=np.float64)))
    if b.shape != a.shape:
        raise MicroPatternError("b_deg and a_deg differ in shape: %s and %s" % (b.shape, a.shape))
    cB, sB, cA, sA = np.cos(b), np.sin(b), np.cos(a), np.sin(a)
    out = np.zeros(b.shape + (3, 3))
    # Rx(A) · Rz(B), multiplied out.
    out[..., 0, 0] = cB
    out[..., 0, 1] = -sB
    out[..., 1, 0] = cA * sB
    out[..., 1, 1] = cA * cB
    out[..., 1, 2] = -sA
    out[..., 2, 0] = sA * sB
    out[..., 2, 1] = sA * cB
    out[..., 2, 2] = cA
    return out


@dataclass
class MachineResult:
    """Machine coordinates of a pattern.

    machine_xyz: (N, 3) float64 mm, S · (R · p) + offset.
    b_deg, a_deg: (N,) float64 degrees.
    reachable:   (N,) bool, False where A exceeds ``max_a``.
    points, normals: (N, 3) float64, the CAD inputs (mm, unit vectors).
    max_a:       the limit used (degrees) or None.
    signs, offset: the machine axis signs (±1) and offset (mm) used.
    """

    machine_xyz: np.ndarray
    b_deg: np.ndarray
    a_deg: np.ndarray
    reachable: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    max_a: Optional[float] = None
    signs: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def count(self):
        return len(self.b_deg)

    @property
    def excluded_index(self):
        """(k,) int64 indices of the points the machine cannot reach."""
        return np.flatnonzero(~self.reachable)

    @property
    def n_excluded(self):
        return int(np.count_nonzero(~self.reachable))

    def excluded_points(self, limit=None):
        """The first ``limit`` (all when None) excluded points, as JSON-ready dicts.

        Each: {index, point [mm], normal, a_deg, b_deg, reason}.
        """
        idx = self.excluded_index
        if limit is not None:
            idx = idx[:limit]
        out = []
        for i in idx.tolist():
            a = float(self.a_deg[i])
            out.append({
                "index": i,
                "point": self.points[i].tolist(),
                "normal": self.normals[i].tolist(),
                "a_deg": a,
                "b_deg": float(self.b_deg[i]),
                "reason": "A = %.1f° exceeds the maximum A of %g°" % (a, self.max_a),
            })
        return out

    @property
    def excluded(self):
        """Every excluded point as a dict (see :meth:`excluded_points`)."""
        return self.excluded_points()


def check_signs(signs):
    """(3,) float64 of ±1, or MicroPatternError."""
    try:
        s = np.asarray(signs, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        s = np.zeros(0)
    if s.shape != (3,) or not np.all(np.abs(s) == 1.0):
        raise MicroPatternError("machine axis signs must be three values of +1 or -1, got %r"
                                % (signs,))
    return s


def check_offset(offset):
    """(3,) float64 mm, or MicroPatternError."""
    try:
        o = np.asarray(offset, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        o = np.zeros(0)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise MicroPatternError("machine offset must be three finite numbers in mm, got %r"
                                % (offset,))
    return o


def solve_thesis(points, normals, signs=(1, 1, 1), offset=(0, 0, 0), max_a=None):
    """Machine translations and angles by the thesis kinematics.

    points:  (N, 3) float64 mm, CAD coordinates.
    normals: (N, 3) float64 unit normals, CAD coordinates.
    signs:   3 values of ±1, the machine axis directions against CAD (S).
    offset:  (3,) mm added after the sign flip.
    max_a:   degrees; points with A > max_a are marked unreachable.
    Returns :class:`MachineResult`.
    """
    p = _as_vectors("points", points)
    n = _as_vectors("normals", normals)
    if len(p) != len(n):
        raise MicroPatternError("%d points but %d normals" % (len(p), len(n)))
    s = check_signs(signs)
    o = check_offset(offset)
    if max_a is not None:
        max_a = float(max_a)
        if not 0.0 <= max_a <= 180.0:
            raise MicroPatternError("max_a must be between 0 and 180 deg, got %g" % max_a)
    b_deg, a_deg = thesis_angles(n)
    cB, sB, cA, sA = _rotation_terms(n)
    # R · p without building (N, 3, 3) matrices.
    x1 = cB * p[:, 0] - sB * p[:, 1]
    y1 = sB * p[:, 0] + cB * p[:, 1]
    z1 = p[:, 2]
    xyz = np.stack([x1, cA * y1 - sA * z1, sA * y1 + cA * z1], axis=1)
    xyz = xyz * s + o
    reachable = np.ones(len(p), dtype=bool) if max_a is None else a_deg <= max_a
    return MachineResult(xyz + 0.0, b_deg, a_deg, reachable, p, n, max_a,
                         tuple(float(c) for c in s), tuple(float(c) for c in o))


@dataclass(frozen=True)
class Profile:
    """A machine profile: how points and normals become machine moves.

    Only the thesis kinematics exists so far; ``signs`` (±1 per axis),
    ``offset`` (mm) and ``max_a`` (deg) parameterise it.
    """

    name: str = "thesis"
    signs: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_a: Optional[float] = None
    description: str = field(default=THESIS_KINEMATICS, compare=False)

    def solve(self, points, normals):
        """:func:`solve_thesis` with this profile's parameters."""
        if self.name != "thesis":
            raise MicroPatternError("unknown machine profile %r; known: thesis" % self.name)
        return solve_thesis(points, normals, self.signs, self.offset, self.max_a)

    def convention(self):
        """JSON-ready description for reports."""
        return {
            "profile": self.name,
            "kinematics": self.description,
            "tool_axis": "+Z",
            "signs": [float(c) for c in self.signs],
            "offset_mm": [float(c) for c in self.offset],
            "max_a_deg": self.max_a,
            "units": {"length": "mm", "angle": "deg"},
            "columns": list(CSV_COLUMNS),
        }


#: The default profile: thesis kinematics, machine axes along the CAD axes.
THESIS = Profile()

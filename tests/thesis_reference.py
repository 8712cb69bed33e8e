"""The thesis kinematics written out on its own: the tests' reference implementation.

The product has one machine path, ``machine.solve`` with the ``thesis`` profile
(``resources/machines/thesis.json``, docs/kinematics.md).  This module keeps the
thesis' own formulas (B = atan2(nx, ny), A = atan2(hypot(nx, ny), nz),
machine_xyz = S · (Rx(A) · Rz(B) · p) + offset) so the tests can check the
profile path against them to the bit.  ``Profile`` / ``THESIS`` give the old
parameter bundle's interface on top of the profile path.

Units: mm for points and translations, degrees for angles.
"""

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from freecad_micropattern.engine import machine, machine_export
from freecad_micropattern.engine.errors import MicroPatternError
# The reachable/excluded counting is the product's own: the reference checks the angles and XYZ.
from freecad_micropattern.engine.machine import _Reachability
from freecad_micropattern.engine.kinematics import (PARALLEL_TOLERANCE, as_vectors, atan2_deg,
                                                    check_offset, check_signs,
                                                    matrices_from_terms)
from freecad_micropattern.engine.machine_report import THESIS_KINEMATICS
from freecad_micropattern.engine.profiles import resolve_profile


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
    n = as_vectors("normals", normals)
    length = np.linalg.norm(n, axis=1)
    r = np.hypot(n[:, 0], n[:, 1])
    parallel = r <= PARALLEL_TOLERANCE * length
    b = np.where(parallel, 0.0, atan2_deg(n[:, 0], n[:, 1]))
    a = atan2_deg(np.where(parallel, 0.0, r), n[:, 2])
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
    return matrices_from_terms("x", np.cos(a), np.sin(a), np.cos(b), np.sin(b))


@dataclass
class MachineResult(_Reachability):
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



def solve_thesis(points, normals, signs=(1, 1, 1), offset=(0, 0, 0), max_a=None):
    """Machine translations and angles by the thesis kinematics.

    points:  (N, 3) float64 mm, CAD coordinates.
    normals: (N, 3) float64 unit normals, CAD coordinates.
    signs:   3 values of ±1, the machine axis directions against CAD (S).
    offset:  (3,) mm added after the sign flip.
    max_a:   degrees; points with A > max_a are marked unreachable.
    Returns :class:`MachineResult`.
    """
    p = as_vectors("points", points)
    n = as_vectors("normals", normals)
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
    """The thesis machine of a run: axis signs (±1), offset (mm) and maximum A (deg).

    ``solve`` goes through the product's one machine path: the profile ``name``
    (``thesis``) with these signs and offset, solved by ``machine.solve`` with
    ``max_tilt = max_a``; ``convention`` is the report's "machine" entry.
    """

    name: str = "thesis"
    signs: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_a: Optional[float] = None
    description: str = field(default=THESIS_KINEMATICS, compare=False)

    def solve(self, points, normals):
        """``machine.solve`` with this profile: a MachineSolution."""
        prof = resolve_profile(self.name, self.signs, self.offset)
        return machine.solve(points, normals, prof, max_tilt=self.max_a)

    def convention(self):
        """JSON-ready description for reports."""
        return machine_export.thesis_convention(self.max_a, self.signs, self.offset)


#: The default profile: thesis kinematics, machine axes along the CAD axes.
THESIS = Profile()

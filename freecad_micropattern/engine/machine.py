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


def atan2_deg(y, x):
    """Degrees of arctan2(y, x) on contiguous copies of (N,) arrays.

    numpy picks a vectorised arctan2 kernel or the scalar one by the layout of
    its inputs, and the two differ in the last bit for about a quarter of the
    values; a strided column of an (N, 3) array took one or the other with
    the alignment of the temporaries.  Contiguous inputs always take the same
    kernel, so the same normal gives the same angle to the bit wherever it is
    computed (the thesis CSV and the machine profiles agree exactly).
    """
    return np.degrees(np.arctan2(np.ascontiguousarray(y, dtype=np.float64),
                                 np.ascontiguousarray(x, dtype=np.float64)))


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
    return _matrices_from_terms("x", np.cos(a), np.sin(a), np.cos(b), np.sin(b))


class _Reachability:
    """Shared by the solution types: which points the machine can reach (``reachable`` (N,) bool)."""

    @property
    def excluded_index(self):
        """(k,) int64 indices of the points the machine cannot reach."""
        return np.flatnonzero(~self.reachable)

    @property
    def n_excluded(self):
        return int(np.count_nonzero(~self.reachable))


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
        return convention_entry(self.name, self.description, self.signs, self.offset,
                                self.max_a)


def convention_entry(name, description, signs, offset, max_a):
    """The report's "machine" entry every profile starts from (JSON-ready)."""
    return {
        "profile": name,
        "kinematics": description,
        "tool_axis": "+Z",
        "signs": [float(c) for c in signs],
        "offset_mm": [float(c) for c in offset],
        "max_a_deg": max_a,
        "units": {"length": "mm", "angle": "deg"},
        "columns": list(CSV_COLUMNS),
    }


#: The default profile: thesis kinematics, machine axes along the CAD axes.
THESIS = Profile()


# ================================================================ machine profiles
#
# Everything below works for any :class:`~.profiles.MachineProfile` (KINEMATICS.md).
# Internally the orientation is carried as *table angles* (t, c): the rotation
# M = R_tilt(t) · Rz(c) turns the part so that the normal lies along +Z, with
# R_tilt = Rx (table-AC) or Ry (table-BC, head-BC).  Program words are
# ``sense_sign · (t, c)``: the table angles themselves in the "table" sense
# (LinuxCNC's trt default, the thesis), their negatives (= ISO 841 angles) in
# the "iso" sense.  Every normal has two solutions, (t, c) and (-t, c + 180),
# plus c + 360·k; "branch 0" is the one whose tilt word is >= 0.

#: Slack on limit comparisons (degrees / mm): a value printed at a limit is inside it.
LIMIT_EPS = 1e-9


def _unit(normals):
    length = np.linalg.norm(normals, axis=1)
    if np.any(length == 0):
        bad = int(np.flatnonzero(length == 0)[0])
        raise MicroPatternError("normal %d has zero length" % bad)
    return normals / length[:, None], length


def table_terms(normals, topology):
    """Primary table angles of each normal and their cosines/sines from its components.

    normals: (N, 3) float64 (any length > 0).  topology: "table-AC", "table-BC" or
    "head-BC".  Returns (t_deg, c_deg, ct, st, cr, sr, parallel), each (N,): t in
    [0, 180] (tilt), c in (-180, 180] (rot about Z), parallel True where the normal is
    parallel to Z (then c = 0 and free).  ``R_tilt(t) · Rz(c) · n = +Z``.
    """
    n, length = _unit(np.asarray(normals, dtype=np.float64))
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    # hypot of the *raw* components keeps thesis_angles' exact values.
    raw = np.asarray(normals, dtype=np.float64)
    rho_raw = np.hypot(raw[:, 0], raw[:, 1])
    parallel = rho_raw <= PARALLEL_TOLERANCE * length
    rho = np.where(parallel, 0.0, rho_raw / length)
    safe = np.where(parallel, 1.0, rho_raw)
    if topology == "table-AC":
        # Rz(c) brings n into the YZ plane (y >= 0), Rx(t) onto +Z.
        c = np.where(parallel, 0.0, atan2_deg(raw[:, 0], raw[:, 1]))
        cr = np.where(parallel, 1.0, raw[:, 1] / safe)
        sr = np.where(parallel, 0.0, raw[:, 0] / safe)
    else:
        # Rz(c) brings n into the XZ plane (x <= 0), Ry(t) onto +Z.
        c = np.where(parallel, 0.0, atan2_deg(raw[:, 1], -raw[:, 0]))
        cr = np.where(parallel, 1.0, -raw[:, 0] / safe)
        sr = np.where(parallel, 0.0, raw[:, 1] / safe)
    t = atan2_deg(np.where(parallel, 0.0, rho_raw), raw[:, 2])
    ct = nz
    st = rho
    return t + 0.0, c + 0.0, ct, st, cr, sr, parallel


def _matrices_from_terms(tilt_axis, ct, st, cr, sr):
    """(N, 3, 3) M = R_tilt(t) · Rz(c) from cos/sin arrays."""
    ct, st, cr, sr = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (ct, st, cr, sr))
    out = np.zeros(ct.shape + (3, 3))
    if tilt_axis == "x":
        out[..., 0, 0] = cr
        out[..., 0, 1] = -sr
        out[..., 1, 0] = ct * sr
        out[..., 1, 1] = ct * cr
        out[..., 1, 2] = -st
        out[..., 2, 0] = st * sr
        out[..., 2, 1] = st * cr
        out[..., 2, 2] = ct
    else:
        # Ry(t) = [[ct, 0, st], [0, 1, 0], [-st, 0, ct]]
        out[..., 0, 0] = ct * cr
        out[..., 0, 1] = -ct * sr
        out[..., 0, 2] = st
        out[..., 1, 0] = sr
        out[..., 1, 1] = cr
        out[..., 2, 0] = -st * cr
        out[..., 2, 1] = st * sr
        out[..., 2, 2] = ct
    return out


def _tilt_matrices(tilt_axis, ct, st):
    ct, st = np.atleast_1d(ct), np.atleast_1d(st)
    out = np.zeros(ct.shape + (3, 3))
    if tilt_axis == "x":
        out[..., 0, 0] = 1.0
        out[..., 1, 1] = ct
        out[..., 1, 2] = -st
        out[..., 2, 1] = st
        out[..., 2, 2] = ct
    else:
        out[..., 0, 0] = ct
        out[..., 0, 2] = st
        out[..., 1, 1] = 1.0
        out[..., 2, 0] = -st
        out[..., 2, 2] = ct
    return out


def _terms_of_words(profile, tilt_words, rot_words):
    s = profile.sense_sign
    t = np.radians(s * np.atleast_1d(np.asarray(tilt_words, dtype=np.float64)))
    c = np.radians(s * np.atleast_1d(np.asarray(rot_words, dtype=np.float64)))
    if t.shape != c.shape:
        raise MicroPatternError("tilt and rot words differ in shape: %s and %s"
                                % (t.shape, c.shape))
    return np.cos(t), np.sin(t), np.cos(c), np.sin(c)


def _profile(profile):
    from .profiles import load_profile

    return load_profile(profile)


def orientation_matrices(profile, tilt_words, rot_words):
    """M for program words of ``profile``: (N, 3, 3) float64 with ``M · n = +Z``.

    ``M · (p - pivot)`` is the part point in the machine's orientation; the tool
    axis in part coordinates is ``M.T · Z`` (see :func:`tool_axes`).
    """
    prof = _profile(profile)
    return _matrices_from_terms(prof.tilt_axis, *_terms_of_words(prof, tilt_words, rot_words))


def tool_axes(profile, tilt_words, rot_words):
    """(N, 3) unit tool axes (tip towards spindle) in CAD coordinates for the words."""
    return orientation_matrices(profile, tilt_words, rot_words)[:, 2, :]


def iso_angles(profile, tilt_words, rot_words):
    """ISO 841 readout (tool relative to the part) of program words: (tilt, rot) degrees."""
    prof = _profile(profile)
    s = -prof.sense_sign        # ISO = -table angles = -sense_sign * words
    return (s * np.asarray(tilt_words, dtype=np.float64) + 0.0,
            s * np.asarray(rot_words, dtype=np.float64) + 0.0)


def _rotate_z(cr, sr, x, y):
    return cr * x - sr * y, sr * x + cr * y


def _rotate_tilt(axis, ct, st, x, y, z):
    if axis == "x":
        return x, ct * y - st * z, st * y + ct * z
    return ct * x + st * z, y, -st * x + ct * z


def _inverse_terms(prof, points, terms):
    """Machine XYZ of CAD points for rotation terms (ct, st, cr, sr), each (N,).

    Written out component by component (no matrix products), in the same order of
    operations as :func:`solve_thesis`, so the thesis profile gives its CSV to the bit.
    """
    p = np.asarray(points, dtype=np.float64)
    ct, st, cr, sr = terms
    r = prof.pivot
    d = prof.tilt_offset
    if prof.is_head:
        q0 = (d[0], d[1], d[2] - prof.tool_length)
        # centre = tip - M.T q0; XYZ = centre + q0 (the tool tip at the zero pose).
        # M.T = Rz(-c) Ry(-t): undo the tilt, then the rot.
        x, y, z = _rotate_tilt(prof.tilt_axis, ct, -st, q0[0], q0[1], q0[2])
        x, y = _rotate_z(cr, -sr, x, y)
        raw = np.stack([p[:, 0] - x + q0[0], p[:, 1] - y + q0[1], p[:, 2] - z + q0[2]], axis=1)
    else:
        x, y = _rotate_z(cr, sr, p[:, 0] - r[0], p[:, 1] - r[1])
        z = p[:, 2] - r[2]
        x, y, z = _rotate_tilt(prof.tilt_axis, ct, st, x - d[0], y - d[1], z - d[2])
        raw = np.stack([x + d[0] + r[0], y + d[1] + r[1], z + d[2] + r[2]], axis=1)
    return raw * np.asarray(prof.signs) + np.asarray(prof.offset)


def inverse(profile, points, tilt_words, rot_words):
    """Machine XYZ (N, 3) mm of CAD points (N, 3) at the program words (N,) of ``profile``.

    Tables: ``XYZ = S · (R_tilt · (Rz · (p - pivot) - d) + d + pivot) + offset``
    (LinuxCNC xyzac/xyzbc-trt with d = tilt_offset).  Heads:
    ``XYZ = S · (p - M.T · q0 + q0) + offset``, q0 = tilt_offset - tool_length · Z.
    """
    prof = _profile(profile)
    return _inverse_terms(prof, points, _terms_of_words(prof, tilt_words, rot_words)) + 0.0


def forward(profile, machine_xyz, tilt_words, rot_words):
    """CAD point (N, 3) mm under the tool for machine XYZ and program words: the inverse
    of :func:`inverse`."""
    prof = _profile(profile)
    terms = _terms_of_words(prof, tilt_words, rot_words)
    m = _matrices_from_terms(prof.tilt_axis, *terms)
    raw = (np.asarray(machine_xyz, dtype=np.float64) - np.asarray(prof.offset)) \
        * np.asarray(prof.signs)
    r = np.asarray(prof.pivot)
    d = np.asarray(prof.tilt_offset)
    if prof.is_head:
        q0 = d - np.array([0.0, 0.0, prof.tool_length])
        return raw - q0 + np.einsum("nji,j->ni", m, q0) + 0.0
    rt = _tilt_matrices(prof.tilt_axis, terms[0], terms[1])
    inner = raw - r - d + np.einsum("nij,j->ni", rt, d)
    return np.einsum("nji,nj->ni", m, inner) + r + 0.0


def wrap_into(values, lo, hi):
    """Values moved by whole turns into [lo, lo + 360); values already in [lo, hi] stay
    (hi = lo + 360 is kept as it is: the thesis' B = 180)."""
    v = np.asarray(values, dtype=np.float64)
    inside = (v >= lo) & (v <= hi)
    w = v - 360.0 * np.floor((v - lo) / 360.0)
    w = np.where(w >= lo + 360.0, w - 360.0, w)         # rounding of tiny negatives
    return np.where(inside, v, w) + 0.0


def _wrap180(x):
    return (x + 180.0) % 360.0 - 180.0


@dataclass
class MachineSolution(_Reachability):
    """Program words and machine XYZ of every point for one profile.

    tilt, rot:   (N,) float64 degrees, the program words (unwound along ``sequence``).
    branch:      (N,) int8: 0 = tilt word >= 0 solution, 1 = the other; -1 unreachable.
    machine_xyz: (N, 3) float64 mm (3+2 machine coordinates, see :func:`inverse`).
    reachable:   (N,) bool; ``reasons`` maps the index of every unreachable point to why.
    sequence:    (k,) int64, the reachable points in visiting order (continuity order).
    points, normals: (N, 3) the CAD inputs; orientation: (N, 3) the normals the rotary
    setting was made for (a group's representative when normals were grouped).
    """

    profile: object
    points: np.ndarray
    normals: np.ndarray
    orientation: np.ndarray
    tilt: np.ndarray
    rot: np.ndarray
    branch: np.ndarray
    machine_xyz: np.ndarray
    reachable: np.ndarray
    reasons: dict
    sequence: np.ndarray
    max_tilt: Optional[float] = None

    @property
    def count(self):
        return len(self.tilt)

    @property
    def iso(self):
        """(iso_tilt, iso_rot) degrees, ISO 841 readout of the words."""
        return iso_angles(self.profile, self.tilt, self.rot)

    def tool_axes(self):
        """(N, 3) tool axes in CAD coordinates of the commanded words."""
        return tool_axes(self.profile, self.tilt, self.rot)

    # The thesis CSV's names for columns 4 and 5: rot (about Z) and tilt words.
    @property
    def b_deg(self):
        return self.rot

    @property
    def a_deg(self):
        return self.tilt

    @property
    def max_a(self):
        return self.max_tilt

    @property
    def signs(self):
        return tuple(float(c) for c in self.profile.signs)

    @property
    def offset(self):
        return tuple(float(c) for c in self.profile.offset)

    def excluded_points(self, limit=None):
        """The first ``limit`` (all when None) unreachable points as JSON-ready dicts:
        {index, point, normal, <tilt>_deg, <rot>_deg (the branch-0 words), reason}."""
        idx = self.excluded_index
        if limit is not None:
            idx = idx[:limit]
        tl, rl = self.profile.tilt_letter.lower(), self.profile.rot_letter.lower()
        out = []
        for i in idx.tolist():
            out.append({"index": i, "point": self.points[i].tolist(),
                        "normal": self.normals[i].tolist(),
                        tl + "_deg": float(self.tilt[i]), rl + "_deg": float(self.rot[i]),
                        "reason": self.reasons.get(i, "unreachable")})
        return out

    @property
    def excluded(self):
        return self.excluded_points()


def _limit_text(pair, unit="°"):
    lo, hi = pair
    f = lambda v: ("%g" % v) if np.isfinite(v) else ("-inf" if v < 0 else "inf")  # noqa: E731
    return "[%s, %s]%s" % (f(lo), f(hi), unit)


def _rot_options(rb, lo, hi, mode):
    """Feasibility of rot words rb (N,): bool (N,) - some rb + 360 k lies in [lo, hi]."""
    if mode == "wrapped" or not (np.isfinite(lo) and np.isfinite(hi)):
        return np.ones(rb.shape, dtype=bool)
    k = np.ceil((lo - rb) / 360.0 - 1e-12)
    return rb + 360.0 * k <= hi + LIMIT_EPS


@dataclass
class Candidates:
    """Both solutions of every point, before a visiting order picks one.

    tilt, rot: (2, N) program words of branch 0 (tilt >= 0) and branch 1, rot in
    (-180, 180]; xyz: (2, N, 3) machine XYZ; feasible: (2, N) bool (tilt, rot and linear
    limits; parallel normals are checked once their rot is known); tilt_ok, rot_ok,
    lin_ok: (2, N) the separate tests; parallel: (N,) normal parallel to Z (rot free).
    """

    profile: object
    points: np.ndarray
    normals: np.ndarray
    orientation: np.ndarray
    tilt: np.ndarray
    rot: np.ndarray
    xyz: np.ndarray
    terms: list
    feasible: np.ndarray
    tilt_ok: np.ndarray
    rot_ok: np.ndarray
    lin_ok: np.ndarray
    parallel: np.ndarray
    tilt_limits: Tuple[float, float]
    max_tilt: Optional[float] = None

    @property
    def reachable(self):
        """(N,) bool: some solution is inside every limit (parallel normals at rot 0)."""
        return self.feasible[0] | self.feasible[1]

    def preferred_branch(self):
        """(N,) int8: the branch feasible for more of the points where it is feasible,
        else the other; -1 where neither is."""
        counts = self.feasible.sum(axis=1)
        first = 1 if counts[1] > counts[0] else 0
        out = np.where(self.feasible[first], first, np.where(self.feasible[1 - first],
                                                             1 - first, -1))
        return out.astype(np.int8)

    def pick(self, branch):
        """(tilt, rot, xyz) of the given per-point branch (N,) (0 where branch is -1)."""
        b = np.where(np.asarray(branch) == 1, 1, 0)
        idx = np.arange(len(b))
        return self.tilt[b, idx], self.rot[b, idx], self.xyz[b, idx]


def candidates(points, normals, profile="thesis", orientation=None, max_tilt=None):
    """Both solutions of every point with their limit tests (see :class:`Candidates`)."""
    prof = _profile(profile)
    p = _as_vectors("points", points)
    n = _as_vectors("normals", normals)
    if len(p) != len(n):
        raise MicroPatternError("%d points but %d normals" % (len(p), len(n)))
    o = n if orientation is None else _as_vectors("orientation normals", orientation)
    if len(o) != len(n):
        raise MicroPatternError("%d orientation normals for %d points" % (len(o), len(n)))
    _unit(n)                    # zero-length normals are an error
    if max_tilt is not None:
        max_tilt = float(max_tilt)
        if not 0.0 <= max_tilt <= 180.0:
            raise MicroPatternError("maximum %s must be between 0 and 180 deg, got %g"
                                    % (prof.tilt_letter, max_tilt))
    s = prof.sense_sign
    t, c, ct, st, cr, sr, parallel = table_terms(o, prof.topology)
    tlo, thi = prof.tilt_limits
    if max_tilt is not None:
        tlo, thi = max(tlo, -max_tilt), min(thi, max_tilt)
    rlo, rhi = prof.rot_limits

    # Table angles (t, c) give words s*(t, c); the other solution is (-t, c + 180).
    # Branch 0 has the tilt word >= 0: in the ISO sense that is the table's second solution.
    flip0 = s < 0
    tilt_w = np.stack([t, -t])
    rot_a = s * c
    rot_b = s * (c + 180.0)
    rot_w = np.stack([rot_b, rot_a]) if flip0 else np.stack([rot_a, rot_b])
    rot_w = _wrap180(rot_w)
    if not flip0:
        rot_w[0] = c        # atan2's own value in (-180, 180]: the thesis CSV exactly
    rot_w = np.where(parallel[None, :], 0.0, rot_w) + 0.0
    terms = []
    for b in (0, 1):
        second = (b == 1) != flip0
        terms.append((ct, -st if second else st, -cr if second else cr,
                      -sr if second else sr))
    tilt_ok = (tilt_w >= tlo - LIMIT_EPS) & (tilt_w <= thi + LIMIT_EPS)
    rot_ok = np.stack([_rot_options(rot_w[b], rlo, rhi, prof.rot_mode) | parallel
                       for b in (0, 1)])
    xyz = np.stack([_inverse_terms(prof, p, terms[b]) for b in (0, 1)])
    lin_ok = np.ones((2, len(p)), dtype=bool)
    for axis, (lo, hi) in enumerate(prof.linear_limits):
        lin_ok &= (xyz[:, :, axis] >= lo - LIMIT_EPS) & (xyz[:, :, axis] <= hi + LIMIT_EPS)
    feasible = tilt_ok & rot_ok & lin_ok
    return Candidates(prof, p, n, o, tilt_w, rot_w, xyz, terms, feasible, tilt_ok, rot_ok,
                      lin_ok, parallel, (tlo, thi), max_tilt)


def solve(points, normals, profile="thesis", sequence=None, orientation=None, max_tilt=None,
          start=(0.0, 0.0), prefer_branch=None):
    """Program words and machine XYZ of every point (KINEMATICS.md), limits applied.

    points, normals: (N, 3) float64 mm / directions in CAD coordinates.
    profile:  a :class:`~.profiles.MachineProfile` or a profile name / file.
    sequence: (N,) visiting order for continuity (default: index order); rot words are
              unwound from the previous point (nearest turn inside the limits), the branch
              whose rotary move from the previous point is shortest is kept (ties: the
              previous branch), and the rot is held where the normal is parallel to Z
              (profile.parallel_rot == "hold"; "zero" puts 0 there, as the thesis).
    orientation: (N, 3) normals to set the rotaries for (a group's shared normal);
              default ``normals``.
    max_tilt: degrees, |tilt| <= max_tilt as well (the thesis' "maximum A").
    start:    (tilt, rot) words before the first point.
    prefer_branch: 0 or 1, the branch to start from (default: the one more points can use).
    Returns :class:`MachineSolution`; every unreachable point has a reason.
    """
    cand = candidates(points, normals, profile, orientation, max_tilt)
    return solve_candidates(cand, sequence, start, prefer_branch)


def solve_candidates(cand, sequence=None, start=(0.0, 0.0), prefer_branch=None):
    """:func:`solve` on precomputed :class:`Candidates`."""
    prof, p = cand.profile, cand.points
    N = len(p)
    seq = np.arange(N) if sequence is None else np.asarray(sequence, dtype=np.int64).reshape(-1)
    if len(seq) != N or (N and not np.array_equal(np.sort(seq), np.arange(N))):
        raise MicroPatternError("sequence must be a permutation of the %d point indices" % N)
    tilt_w, rot_w, xyz, parallel = cand.tilt, cand.rot, cand.xyz, cand.parallel
    # parallel normals: XYZ depends on the rot they get; the walk checks them
    feasible = cand.tilt_ok & cand.rot_ok & (cand.lin_ok | parallel[None, :])
    rlo, rhi = prof.rot_limits
    wrap_lo = rlo if np.isfinite(rlo) else 0.0
    wrap_hi = rhi if np.isfinite(rhi) else np.nextafter(360.0, 0.0)
    if prefer_branch is None:
        counts = feasible.sum(axis=1)
        prefer_branch = 1 if counts[1] > counts[0] else 0

    both = feasible[0] & feasible[1] & ~parallel
    lin_limited = not all(np.isinf(v) for pair in prof.linear_limits for v in pair)
    need_walk = (prof.rot_mode == "unwound" or bool(both.any())
                 or (bool(parallel.any()) and (prof.parallel_rot == "hold" or lin_limited)))
    if not need_walk:
        first = np.where(feasible[0], 0, np.where(feasible[1], 1, -1)).astype(np.int8)
        pick = first == 1
        tilt_out = np.where(pick, tilt_w[1], tilt_w[0])
        rot_out = wrap_into(np.where(pick, rot_w[1], rot_w[0]), wrap_lo, wrap_hi)
        xyz_out = np.where(pick[:, None], xyz[1], xyz[0])
        branch = first
    else:
        tilt_out, rot_out, branch, xyz_out = _walk(
            prof, p, seq, tilt_w, rot_w, feasible, parallel, xyz, start, prefer_branch)

    reachable = branch >= 0
    reasons = {}
    for i in np.flatnonzero(~reachable).tolist():
        reasons[i] = _reason(prof, tilt_w[:, i], rot_w[:, i], xyz[:, i], cand.tilt_ok[:, i],
                             cand.rot_ok[:, i], cand.lin_ok[:, i], cand.max_tilt,
                             cand.tilt_limits, parallel[i])
        tilt_out[i] = tilt_w[0, i]
        rot_out[i] = rot_w[0, i]
        xyz_out[i] = xyz[0, i]
    visit = seq[reachable[seq]]
    return MachineSolution(prof, p, cand.normals, cand.orientation, tilt_out + 0.0,
                           rot_out + 0.0, branch, xyz_out + 0.0, reachable, reasons, visit,
                           cand.max_tilt)


def _walk(prof, p, seq, tilt_w, rot_w, feasible, parallel, xyz, start, prefer_branch):
    """The sequential pass: branch choice, unwinding and held rots along ``seq``.

    Plain Python floats in a tight loop (about 4 µs a point): the choice at each point
    depends on the words chosen for the previous one.
    """
    import math

    N = p.shape[0]
    tilt_out = tilt_w[0].copy()
    rot_out = rot_w[0].copy()
    branch = np.full(N, -1, dtype=np.int8)
    rlo, rhi = prof.rot_limits
    wrapped = prof.rot_mode == "wrapped"
    wlo = rlo if math.isfinite(rlo) else 0.0
    whi = rhi if math.isfinite(rhi) else math.nextafter(360.0, 0.0)
    inv_vt, inv_vr = 1.0 / prof.tilt_speed, 1.0 / prof.rot_speed
    hold = prof.parallel_rot == "hold"
    lin = prof.linear_limits
    lin_check = not all(math.isinf(v) for pair in lin for v in pair)
    finite_r = math.isfinite(rlo) and math.isfinite(rhi)
    floor = math.floor

    T0, T1 = tilt_w[0].tolist(), tilt_w[1].tolist()
    R0, R1 = rot_w[0].tolist(), rot_w[1].tolist()
    F0, F1 = feasible[0].tolist(), feasible[1].tolist()
    P = parallel.tolist()
    B = branch.tolist()
    TO = tilt_out.tolist()
    RO = rot_out.tolist()
    prev_t, prev_r = float(start[0]), float(start[1])
    prev_b = int(prefer_branch)
    eps = LIMIT_EPS

    for i in seq.tolist():
        best_cost = None
        for b in (prev_b, 1 - prev_b):          # the previous branch wins ties
            if not (F1[i] if b else F0[i]):
                continue
            tw = T1[i] if b else T0[i]
            if P[i]:
                r = prev_r if hold else 0.0
                if wrapped:
                    if not wlo <= r <= whi:
                        r -= 360.0 * floor((r - wlo) / 360.0)
                        if r >= wlo + 360.0:
                            r -= 360.0
                elif finite_r:
                    r = min(max(r, rlo), rhi)
                if lin_check:
                    q = inverse(prof, p[i:i + 1], [tw], [r])[0]
                    if not all(lo - eps <= q[a] <= hi + eps for a, (lo, hi) in enumerate(lin)):
                        continue
                dr = abs(r - prev_r)
            else:
                target = R1[i] if b else R0[i]
                if wrapped:
                    r = target
                    if not wlo <= r <= whi:
                        r -= 360.0 * floor((r - wlo) / 360.0)
                        if r >= wlo + 360.0:
                            r -= 360.0
                    dr = abs(r - prev_r) % 360.0
                    dr = min(dr, 360.0 - dr)
                else:
                    r = target + 360.0 * floor((prev_r - target) / 360.0 + 0.5)
                    if finite_r:
                        if r > rhi + eps:
                            r -= 360.0 * math.ceil((r - rhi - eps) / 360.0)
                        if r < rlo - eps:
                            r += 360.0 * math.ceil((rlo - eps - r) / 360.0)
                    dr = abs(r - prev_r)
            cost = max(abs(tw - prev_t) * inv_vt, dr * inv_vr)
            if best_cost is None or cost < best_cost - 1e-12:
                best_cost, best_b, best_t, best_r = cost, b, tw, r
        if best_cost is None:
            continue
        B[i] = best_b
        TO[i] = best_t
        RO[i] = best_r
        prev_t, prev_r, prev_b = best_t, best_r, best_b
    branch = np.asarray(B, dtype=np.int8)
    tilt_out = np.asarray(TO, dtype=np.float64)
    rot_out = np.asarray(RO, dtype=np.float64)
    # XYZ from the exact component terms; held rots from their angle
    xyz_out = np.where((branch == 1)[:, None], xyz[1], xyz[0])
    held = parallel & (branch >= 0)
    if held.any():
        xyz_out[held] = inverse(prof, p[held], tilt_out[held], rot_out[held])
    return tilt_out, rot_out, branch, xyz_out


def _reason(prof, tw, rw, xyz, tilt_ok, rot_ok, lin_ok, max_tilt, tilt_limits, parallel):
    tl, rl = prof.tilt_letter, prof.rot_letter
    t = abs(float(tw[0]))
    if max_tilt is not None and t > max_tilt + LIMIT_EPS:
        return "%s = %.1f° exceeds the maximum %s of %g°" % (tl, t, tl, max_tilt)
    parts = []
    for b in (0, 1):
        head = "%s %.3f°, %s %.3f°" % (tl, tw[b], rl, rw[b])
        if not tilt_ok[b]:
            parts.append("%s: %s outside the %s limits %s"
                         % (head, tl, tl, _limit_text(tilt_limits)))
        elif not rot_ok[b]:
            parts.append("%s: no turn of %s inside the %s limits %s"
                         % (head, rl, rl, _limit_text(prof.rot_limits)))
        elif not lin_ok[b] or parallel:
            bad = []
            for a, (lo, hi) in enumerate(prof.linear_limits):
                v = float(xyz[b][a])
                if not (lo - LIMIT_EPS <= v <= hi + LIMIT_EPS):
                    bad.append("%s = %.3f mm outside %s" % ("XYZ"[a], v,
                                                          _limit_text((lo, hi), " mm")))
            parts.append("%s: %s" % (head, ", ".join(bad) or "machine XYZ outside the limits"))
    if parallel and len(parts) == 2 and abs(tw[0]) in (0.0, 180.0):
        parts = parts[:1]           # both solutions are the same pose
    return "no solution inside the limits: " + "; ".join(parts)


def profile_names():
    """Names of the built-in machine profiles, ``thesis`` first."""
    from .profiles import builtin_names

    names = builtin_names()
    return ["thesis"] + [n for n in names if n != "thesis"]


def load_profile(spec="thesis"):
    """A :class:`~.profiles.MachineProfile` by built-in name, file, dict (see
    :func:`~.profiles.load_profile`)."""
    return _profile(spec)


get_profile = load_profile

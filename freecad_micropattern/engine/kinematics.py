"""Machine kinematics of a profile: program words <-> machine XYZ, tool axes, ISO readout.

Everything here works for any :class:`~.profiles.MachineProfile` (docs/kinematics.md).
Internally the orientation is carried as *table angles* (t, c): the rotation
M = R_tilt(t) · Rz(c) turns the part so that the normal lies along +Z, with
R_tilt = Rx (table-AC) or Ry (table-BC, head-BC).  Program words are
``sense_sign · (t, c)``: the table angles themselves in the "table" sense
(LinuxCNC's trt default, the thesis), their negatives (= ISO 841 angles) in
the "iso" sense.  Every normal has two solutions, (t, c) and (-t, c + 180),
plus c + 360·k; "branch 0" is the one whose tilt word is >= 0.

The thesis kinematics is the profile ``thesis`` (``resources/machines/thesis.json``):
B = atan2(nx, ny), A = atan2(hypot(nx, ny), nz), machine_xyz = S · (Rx(A) · Rz(B) · p)
+ offset.  B (the rot) is undefined when n is parallel to Z; normals whose XY part
is shorter than :data:`PARALLEL_TOLERANCE` (relative to |n|) get rot 0 there, so
tessellation noise (nx = 1e-17) does not swing the axis at random.

Units: mm for points and translations, degrees for angles.  Everything is
vectorised over the points; nothing here imports FreeCAD.
"""

import numpy as np

from .errors import MicroPatternError
from .profiles import load_profile
from .tolerances import PARALLEL_TOLERANCE

__all__ = ["PARALLEL_TOLERANCE", "as_vectors", "atan2_deg", "check_offset", "check_signs",
           "forward", "inverse", "inverse_terms", "iso_angles", "matrices_from_terms",
           "orientation_matrices", "table_terms", "terms_of_words", "tool_axes",
           "unit_vectors", "wrap180", "wrap_into"]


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


def as_vectors(name, values):
    """(N, 3) float64 of finite values (one 3-vector becomes (1, 3)), or MicroPatternError."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MicroPatternError("%s must be an (N, 3) array, got shape %s" % (name, arr.shape))
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise MicroPatternError("%s %d is not finite: %r" % (name[:-1], bad, arr[bad].tolist()))
    return arr


def _three(values, valid, what):
    """(3,) float64 of ``values`` if it is three numbers that pass ``valid``, else
    MicroPatternError "machine <what>, got <values>"."""
    try:
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not valid(arr):
        raise MicroPatternError("machine %s, got %r" % (what, values))
    return arr


def check_signs(signs):
    """(3,) float64 of ±1, or MicroPatternError."""
    return _three(signs, lambda s: np.all(np.abs(s) == 1.0),
                  "axis signs must be three values of +1 or -1")


def check_offset(offset):
    """(3,) float64 mm, or MicroPatternError."""
    return _three(offset, lambda o: np.all(np.isfinite(o)),
                  "offset must be three finite numbers in mm")


def unit_vectors(normals):
    """(unit (N, 3), length (N,)) of non-zero vectors, or MicroPatternError."""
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
    n, length = unit_vectors(np.asarray(normals, dtype=np.float64))
    nz = n[:, 2]
    # hypot of the *raw* components keeps the thesis formula's exact values.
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


def matrices_from_terms(tilt_axis, ct, st, cr, sr):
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


def terms_of_words(profile, tilt_words, rot_words):
    """(ct, st, cr, sr), each (N,): cos/sin of the table angles of program words."""
    s = profile.sense_sign
    t = np.radians(s * np.atleast_1d(np.asarray(tilt_words, dtype=np.float64)))
    c = np.radians(s * np.atleast_1d(np.asarray(rot_words, dtype=np.float64)))
    if t.shape != c.shape:
        raise MicroPatternError("tilt and rot words differ in shape: %s and %s"
                                % (t.shape, c.shape))
    return np.cos(t), np.sin(t), np.cos(c), np.sin(c)


def orientation_matrices(profile, tilt_words, rot_words):
    """M for program words of ``profile``: (N, 3, 3) float64 with ``M · n = +Z``.

    ``M · (p - pivot)`` is the part point in the machine's orientation; the tool
    axis in part coordinates is ``M.T · Z`` (see :func:`tool_axes`).
    """
    prof = load_profile(profile)
    return matrices_from_terms(prof.tilt_axis, *terms_of_words(prof, tilt_words, rot_words))


def tool_axes(profile, tilt_words, rot_words):
    """(N, 3) unit tool axes (tip towards spindle) in CAD coordinates for the words."""
    return orientation_matrices(profile, tilt_words, rot_words)[:, 2, :]


def iso_angles(profile, tilt_words, rot_words):
    """ISO 841 readout (tool relative to the part) of program words: (tilt, rot) degrees."""
    prof = load_profile(profile)
    s = -prof.sense_sign        # ISO = -table angles = -sense_sign * words
    return (s * np.asarray(tilt_words, dtype=np.float64) + 0.0,
            s * np.asarray(rot_words, dtype=np.float64) + 0.0)


def _rotate_z(cr, sr, x, y):
    return cr * x - sr * y, sr * x + cr * y


def _rotate_tilt(axis, ct, st, x, y, z):
    if axis == "x":
        return x, ct * y - st * z, st * y + ct * z
    return ct * x + st * z, y, -st * x + ct * z


def inverse_terms(prof, points, terms):
    """Machine XYZ of CAD points for rotation terms (ct, st, cr, sr), each (N,).

    Written out component by component (no matrix products), in the same order of
    operations as the thesis' own formula (tests/thesis_reference.py), so the thesis profile gives
    its CSV to the bit.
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
    prof = load_profile(profile)
    return inverse_terms(prof, points, terms_of_words(prof, tilt_words, rot_words)) + 0.0


def forward(profile, machine_xyz, tilt_words, rot_words):
    """CAD point (N, 3) mm under the tool for machine XYZ and program words: the inverse
    of :func:`inverse`."""
    prof = load_profile(profile)
    terms = terms_of_words(prof, tilt_words, rot_words)
    m = matrices_from_terms(prof.tilt_axis, *terms)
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


def wrap180(x):
    """Angles (deg) wrapped into [-180, 180)."""
    return (x + 180.0) % 360.0 - 180.0


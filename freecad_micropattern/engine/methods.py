"""The placement methods, by the thesis' names.

Each method returns :class:`Samples`: where the points are on the mesh
(triangle + barycentric coordinates), their position, and the row (level) and
chain they belong to.  Normals and quality are added by ``pattern``.

- ``direct`` (thesis 2.3): points interpolated inside every triangle on its
  own; fails where triangles are smaller than the pitch.
- ``slicing`` (2.4): parallel planes d apart; each plane/triangle segment is
  patterned on its own (first point d/2 from its start).
- ``slicing-chain`` (2.5): the same planes, segments chained by topology and
  points placed by arc length along the chains, so remainders carry over.
- ``slicing-chain-modified`` (2.5.5): a perpendicular plane cuts a direction
  curve; points d apart along it fix the plane positions, so the rows are d
  apart along that curve instead of d apart in space.
"""

import numpy as np

from . import chains as chains_mod
from . import levelset
from .layouts import anchor_plane, perpendicular_axes
from .placement import place_along_chains
from .samples import Samples, samples_from_placed
from .tolerances import GEOMETRIC_EPS, RELATIVE_EPS

_EPS = RELATIVE_EPS


def plane_levels(field_values, pitch, margin, mode="centred"):
    """(L,) float64 level values d apart spanning ``field_values``' range.

    ``thesis``: first level at ``min + margin``, then every d while the
    margin is kept below the maximum (thesis 2.4.1: the first plane d/2 above
    the lowest point).  ``centred``: the same count, centred in the range.
    """
    lo = float(np.min(field_values))
    hi = float(np.max(field_values))
    d = float(pitch)
    usable = hi - lo - 2.0 * margin
    tol = _EPS * max(d, 1.0)
    if usable < -tol:
        return np.zeros(0)
    n = int(np.floor((usable + tol) / d)) + 1
    if mode == "thesis":
        start = lo + margin
    else:
        start = lo + (hi - lo - (n - 1) * d) / 2.0
    return start + d * np.arange(n)


def slice_and_place(topology, field_values, levels, pitch, margin, mode, alone=False, phase=None):
    """Cut the mesh at ``levels`` of a field, chain, and place points.

    Returns ``(samples, segs, chains)``.  ``alone`` patterns every segment on
    its own (the plain ``slicing`` method).
    """
    segs = levelset.level_segments(topology, field_values, levels)
    ch = chains_mod.chain_segments(segs, topology, each_segment_alone=alone)
    placed = place_along_chains(segs, ch, pitch, margin, mode, phase=phase)
    samples = samples_from_placed(topology, segs, placed)
    samples.info.update(ch.report)
    samples.info["levels"] = int(len(levels))
    return samples, segs, ch


def slicing_chain(topology, direction, pitch, margin, mode="centred", layout="rows"):
    """Thesis 2.5 (and the improved default): planes d apart, chained rows.

    layout ``rows`` places each row on its own (the thesis); ``square`` and
    ``hex`` align the rows' phases (``layouts``), hex with planes d·√3/2 apart.
    """
    from . import layouts

    f = levelset.plane_field(topology.mesh.vertices, direction)
    if layout == "rows":
        levels = plane_levels(f, pitch, margin, mode)
        samples, _, _ = slice_and_place(topology, f, levels, pitch, margin, mode)
        return samples
    spacing = layouts.row_spacing(pitch, layout)
    levels = plane_levels(f, spacing, margin, mode)
    segs = levelset.level_segments(topology, f, levels)
    ch = chains_mod.chain_segments(segs, topology)
    lay = layouts.layout_for_chains(segs, ch, pitch, margin, layout, ch.chain_level,
                                    anchor_plane(topology, direction, segs, ch), min_length=0.0)
    placed = place_along_chains(segs, ch, pitch, margin, layout=lay)
    samples = samples_from_placed(topology, segs, placed)
    samples.info.update(ch.report)
    samples.info["levels"] = int(len(levels))
    return samples


def slicing(topology, direction, pitch, margin, mode="thesis"):
    """Thesis 2.4: planes d apart, every segment patterned on its own."""
    f = levelset.plane_field(topology.mesh.vertices, direction)
    levels = plane_levels(f, pitch, margin, mode)
    samples, _, _ = slice_and_place(topology, f, levels, pitch, margin, "thesis", alone=True)
    return samples


def direction_curve(topology, direction, cut_normal=None):
    """The thesis' direction curve (2.5.5) as an ordered polyline.

    The mesh is cut by the plane through its bounding-box centre with normal
    ``cut_normal`` (perpendicular to ``direction``; when None both world-axis
    candidates are tried and the one giving the longer curve is kept).
    Returns ``(polyline (p, 3) float64, cut_normal (3,))``; the polyline is
    the longest chain of that cut, or None if the plane misses the mesh.
    """
    mesh = topology.mesh
    centre = mesh.bounds().mean(axis=0)
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    candidates = ([np.asarray(cut_normal, float)] if cut_normal is not None
                  else perpendicular_axes(u))
    best = (None, None, -1.0)
    for w in candidates:
        w = w - (w @ u) * u
        if np.linalg.norm(w) < GEOMETRIC_EPS:
            continue
        w = w / np.linalg.norm(w)
        f = mesh.vertices @ w
        segs = levelset.level_segments(topology, f, np.array([centre @ w]))
        if segs.n_segments == 0:
            continue
        ch = chains_mod.chain_segments(segs, topology)
        c = int(np.argmax(ch.chain_length))
        if ch.chain_length[c] > best[2]:
            poly = chains_mod.chain_polylines(segs, ch)[c]
            best = (poly, w, float(ch.chain_length[c]))
    return best[0], best[1]


def points_along_polyline(poly, pitch, margin, mode="centred"):
    """(k, 3) float64 points every ``pitch`` mm of arc length along a polyline."""
    seg = np.diff(poly, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
    length = s[-1]
    closed = bool(np.allclose(poly[0], poly[-1]) and len(poly) > 2)
    from .placement import chain_layout

    first, step, count = chain_layout(np.array([length]), np.array([closed]), pitch, margin, mode)
    pos = first[0] + step[0] * np.arange(count[0])
    out = np.empty((len(pos), 3))
    for j in range(3):
        out[:, j] = np.interp(pos, s, poly[:, j])
    return out


def monotone_levels(values):
    """Keep the values that rise above every earlier one, in curve order.

    values: (k,) float64 direction coordinates of the points on the direction
    curve, in arc-length order.  Where the curve turns back (a loop, an S
    bend) the returning part would put planes between planes already placed,
    so only the rising envelope is kept.  Returns (j,) float64, increasing.
    """
    if len(values) == 0:
        return values
    running = np.maximum.accumulate(values)
    rising = np.concatenate([[True], values[1:] > running[:-1]])
    return values[rising]


def slicing_chain_modified(topology, direction, pitch, margin, mode="centred", cut_normal=None):
    """Thesis 2.5.5: slicing planes through points d apart on a direction curve.

    Level values are the direction coordinates of those points.  A closed
    direction curve is started at its lowest point; where the curve turns
    back, only its rising part sets levels (:func:`monotone_levels`), and the
    curve is walked in whichever sense keeps more levels.
    """
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    poly, w = direction_curve(topology, u, cut_normal)
    f = levelset.plane_field(topology.mesh.vertices, u)
    if poly is None:
        levels = plane_levels(f, pitch, margin, mode)
    else:
        closed = len(poly) > 2 and np.allclose(poly[0], poly[-1])
        if closed:
            start = int(np.argmin(poly[:-1] @ u))
            poly = np.concatenate([poly[start:-1], poly[:start + 1]])
        best = np.zeros(0)
        for p in (poly, poly[::-1]):
            lv = monotone_levels(points_along_polyline(p, pitch, margin, mode) @ u)
            if len(lv) > len(best):
                best = lv
        levels = best
    samples, _, _ = slice_and_place(topology, f, levels, pitch, margin, mode)
    samples.info["cut_normal"] = None if w is None else [float(c) for c in w]
    samples.info["direction_curve_length"] = (
        None if poly is None else float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum()))
    return samples


def direct(topology, pitch, margin):
    """Thesis 2.3: points interpolated inside every triangle on its own.

    In each triangle O is the corner shared by its two longest sides OA
    (longest) and OB.  Lines parallel to AB cross OA every d, starting
    ``margin`` from O and keeping ``margin`` from A; on each line points are
    placed every d with the same margins.  Vectorised with ``np.repeat``.
    """
    mesh = topology.mesh
    c = mesh.corners()                                   # (m, 3, 3)
    side = np.linalg.norm(c[:, [1, 2, 0]] - c, axis=2)   # side k: corner k -> k+1
    longest = np.argmax(side, axis=1)
    # the second-longest side sharing a corner with the longest: the larger
    # of its two neighbours (every pair of sides shares a corner)
    nb_prev = (longest + 2) % 3
    nb_next = (longest + 1) % 3
    m = len(c)
    rows = np.arange(m)
    second = np.where(side[rows, nb_prev] >= side[rows, nb_next], nb_prev, nb_next)
    # corner shared by sides `longest` (k -> k+1) and `second`
    o_idx = np.where(second == nb_prev, longest, (longest + 1) % 3)
    a_idx = np.where(second == nb_prev, (longest + 1) % 3, longest)
    b_idx = 3 - o_idx - a_idx
    A, B = c[rows, a_idx], c[rows, b_idx]
    len_oa = side[rows, longest]
    len_ab = np.linalg.norm(B - A, axis=1)
    d = float(pitch)
    tol = _EPS * max(d, 1.0)
    n_lines = np.where(len_oa - 2 * margin >= -tol,
                       np.floor((len_oa - 2 * margin + tol) / d).astype(np.int64) + 1, 0)
    n_lines = np.maximum(n_lines, 0)
    lt = np.repeat(rows, n_lines)
    li = np.arange(int(n_lines.sum())) - np.repeat(np.cumsum(n_lines) - n_lines, n_lines)
    s = (margin + li * d) / np.where(len_oa[lt] > 0, len_oa[lt], 1.0)
    line_len = s * len_ab[lt]
    n_pts = np.where(line_len - 2 * margin >= -tol,
                     np.floor((line_len - 2 * margin + tol) / d).astype(np.int64) + 1, 0)
    n_pts = np.maximum(n_pts, 0)
    pl = np.repeat(np.arange(len(lt)), n_pts)
    pj = np.arange(int(n_pts.sum())) - np.repeat(np.cumsum(n_pts) - n_pts, n_pts)
    t = lt[pl]
    sp = s[pl]
    fp = (margin + pj * d) / np.where(line_len[pl] > 0, line_len[pl], 1.0)
    w_o = 1.0 - sp
    w_a = sp * (1.0 - fp)
    w_b = sp * fp
    bary = np.zeros((len(t), 3))
    bary[np.arange(len(t)), o_idx[t]] = w_o
    bary[np.arange(len(t)), a_idx[t]] += w_a
    bary[np.arange(len(t)), b_idx[t]] += w_b
    points = np.einsum("ik,ikj->ij", bary, c[t])
    return Samples(t, bary, points, t.copy(), t.copy(), {"levels": 0})

"""Placing points at equal arc length along chains.

Two rules, chosen by ``mode``:

``"centred"`` (default)
    Open chains get ``n = floor((L - 2m) / d) + 1`` points d apart, the group
    centred on the chain, so both ends keep at least the margin m (d/2 by
    default) and the left-over length is shared equally.  Closed loops get
    ``n = round(L / d)`` points exactly L/n apart, so the seam is neither a gap
    nor a crowd.

``"thesis"``
    The thesis' section 2.5 rule: the first point at the margin (d/2) from the
    chain start, then every d, as long as the margin is left at the end (the
    remainder of each segment is carried into the next, which is what arc
    length along the chain means).  Loops are treated as open chains cut at
    an arbitrary seam, as the thesis does.
"""

from dataclasses import dataclass

import numpy as np

from .compiled import nb as _nb
from .tolerances import RELATIVE_EPS

_EPS = RELATIVE_EPS


@dataclass
class Placed:
    """Points placed on level-set segments.

    seg:    (N,) int64, segment each point lies on.
    frac:   (N,) float64, position along that segment, 0 at its start node.
    points: (N, 3) float64, mm.
    chain:  (N,) int64, chain of each point.
    index:  (N,) int64, position of the point along its chain (0, 1, ...).
    """

    seg: np.ndarray
    frac: np.ndarray
    points: np.ndarray
    chain: np.ndarray
    index: np.ndarray


def chain_layout(length, closed, pitch, margin, mode="centred"):
    """First position, step and count of the points on each chain.

    length: (C,) float64 mm; closed: (C,) bool; pitch, margin: mm.
    Returns ``(first (C,) float64, step (C,) float64, count (C,) int64)``:
    point k of chain c sits at arc length ``first[c] + k * step[c]``.
    """
    length = np.asarray(length, dtype=np.float64)
    closed = np.asarray(closed, dtype=bool)
    d = float(pitch)
    m = float(margin)
    tol = _EPS * max(d, 1.0)
    first = np.zeros(len(length))
    step = np.full(len(length), d)
    usable = length - 2.0 * m
    count = np.where(usable >= -tol, np.floor((usable + tol) / d).astype(np.int64) + 1, 0)
    count = np.maximum(count, 0)
    if mode == "thesis":
        first[:] = m
    elif mode == "centred":
        first = (length - (count - 1) * d) / 2.0
        loops = closed
        n_loop = np.rint(length[loops] / d).astype(np.int64)
        count[loops] = n_loop
        with np.errstate(divide="ignore", invalid="ignore"):
            step[loops] = np.where(n_loop > 0, length[loops] / np.maximum(n_loop, 1), d)
        first[loops] = 0.0
    else:
        raise ValueError("unknown placement mode %r" % (mode,))
    return first, step, count


def anchored_layout(length, closed, pitch, margin, anchor, shift, min_length=None):
    """Like :func:`chain_layout`, but with points at fixed phases.

    anchor: (C,) float64 arc length (mm) of each chain's reference point (NaN:
    none, then the chain is centred); shift: (C,) float64 in units of the
    step, added to the phase (½ on every other row gives a hexagonal layout).
    Open chains get every position ``anchor + (k + shift) d`` that keeps the
    margin; loops get ``n = round(L / d)`` points ``L / n`` apart through the
    anchor.  Chains shorter than ``min_length`` (default: the pitch) get no
    points: rows shrinking to a singular point are dropped, not crowded.
    """
    length = np.asarray(length, dtype=np.float64)
    closed = np.asarray(closed, dtype=bool)
    d = float(pitch)
    m = float(margin)
    tol = _EPS * max(d, 1.0)
    first, step, count = chain_layout(length, closed, d, m, "centred")
    anchor = np.asarray(anchor, dtype=np.float64)
    shift = np.asarray(shift, dtype=np.float64)
    has = np.isfinite(anchor)
    op = has & ~closed
    # One phase for all open rows, chosen so that rows are centred on average
    # (a plane's rows then keep the centred count) while staying aligned.
    centred_first = (length[op] - (count[op] - 1) * d) / 2.0
    ang = 2 * np.pi * np.mod(centred_first - anchor[op], d) / d
    wts = np.maximum(length[op], 0)
    phase = 0.0
    if len(ang) and wts.sum() > 0:
        phase = d * np.mod(np.arctan2((wts * np.sin(ang)).sum(), (wts * np.cos(ang)).sum()),
                           2 * np.pi) / (2 * np.pi)
    target = anchor[op] + phase + shift[op] * d
    f = target - np.floor((target - m + tol) / d) * d       # smallest position >= margin
    n = np.where(length[op] - m - f >= -tol, np.floor((length[op] - m - f + tol) / d) + 1, 0)
    first[op] = f
    count[op] = n.astype(np.int64)
    lp = has & closed
    first[lp] = np.mod(anchor[lp] + shift[lp] * step[lp], np.where(step[lp] > 0, step[lp], 1.0))
    short = length < (d if min_length is None else float(min_length)) - tol
    count[short] = 0
    return first, step, count


def place_along_chains(segs, chains, pitch, margin=None, mode="centred", phase=None,
                       layout=None):
    """Points every ``pitch`` mm of arc length along every chain.

    segs: :class:`~.levelset.LevelSegments`; chains: :class:`~.chains.Chains`.
    margin: mm kept free at open chain ends (default pitch / 2).
    phase:  optional (C,) float64 shift (mm) of the loop seam per chain.
    layout: optional ``(first, step, count)`` per chain (from
            :func:`anchored_layout`), replacing the rule given by ``mode``.
    Returns :class:`Placed`.  Vectorised: each segment computes the range of
    point indices that fall on it, then ``np.repeat`` expands them.
    """
    d = float(pitch)
    m = d / 2.0 if margin is None else float(margin)
    if layout is not None:
        first, step, count = layout
    else:
        first, step, count = chain_layout(chains.chain_length, chains.chain_closed, d, m, mode)
    if phase is not None:
        first = first + np.where(chains.chain_closed, np.mod(phase, step), 0.0)
    c = chains.seg_chain
    spread = _spread_compiled(segs, chains, first, step, count) if _nb is not None else None
    if spread is not None:
        seg, frac, points, k = spread
    else:
        seg, frac, points, k = _spread(segs, chains, first, step, count)
    keep = _not_coincident(segs, seg, points, d)
    if keep is not None:
        seg, frac, points, k = seg[keep], frac[keep], points[keep], k[keep]
    return Placed(seg, frac, points, c[seg], k)


def _spread(segs, chains, first, step, count):
    """(seg, frac, points, k) of the points of every chain's layout ``first, step, count``
    (C,), sorted by chain and along it: each segment computes the range of point indices
    that fall on it, then ``np.repeat`` expands them."""
    c = chains.seg_chain
    a = first[c]
    h = step[c]
    n = count[c]
    s0 = chains.seg_s0
    s1 = chains.seg_s1
    tail = chains.seg_next < 0
    # Half-open [s0, s1) per segment; the last segment of a chain includes s1.
    k_lo = np.ceil((s0 - a) / h - _EPS)
    k_hi = np.where(tail, np.floor((s1 - a) / h + _EPS) + 1, np.ceil((s1 - a) / h - _EPS))
    k_lo = np.clip(k_lo, 0, n).astype(np.int64)
    k_hi = np.clip(k_hi, 0, n).astype(np.int64)
    per = np.maximum(k_hi - k_lo, 0)
    total = int(per.sum())
    # frac = (a + k h - s0) / span = alpha + k beta, per segment
    span = s1 - s0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(span > 0, 1.0 / span, 0.0)
    alpha = (a - s0) * inv
    beta = h * inv
    seg = np.repeat(np.arange(len(per), dtype=np.int64), per)
    k = np.repeat(k_lo - (np.cumsum(per) - per), per) + np.arange(total, dtype=np.int64)
    frac = alpha[seg] + k * beta[seg]
    np.clip(frac, 0.0, 1.0, out=frac)
    # Output sorted by chain, then along it: point k of chain c goes to
    # offset[c] + k, a scatter instead of a sort.
    offset = np.cumsum(count) - count
    dest = offset[c][seg] + k
    if total != int(count.sum()) or np.bincount(dest, minlength=total).max(initial=0) > 1:
        order = np.lexsort((k, c[seg]))          # defensive: never seen
    else:
        order = np.empty(total, dtype=np.int64)
        order[dest] = np.arange(total, dtype=np.int64)
    seg, frac, k = seg[order], frac[order], k[order]
    pa = segs.node_points[segs.seg_start[seg]]
    pb = segs.node_points[segs.seg_end[seg]]
    return seg, frac, pa + frac[:, None] * (pb - pa), k


def _spread_compiled(segs, chains, first, step, count):
    """:func:`_spread` by one compiled pass (the same arithmetic, so the same numbers: 1.1 M
    points 0.24-0.34 -> 0.08-0.10 s, measured once, not in make bench), or None where its
    scatter would put two points in one place, or a chain has no step (then :func:`_spread`
    decides, its defensive sort included)."""
    total = int(count.sum())
    offset = (np.cumsum(count) - count).astype(np.int64)
    seg = np.full(total, -1, dtype=np.int64)
    frac = np.empty(total)
    points = np.empty((total, 3))
    k = np.empty(total, dtype=np.int64)
    ok = _spread_kernel(chains.seg_chain, chains.seg_s0, chains.seg_s1, chains.seg_next,
                        np.asarray(first, np.float64), np.asarray(step, np.float64),
                        np.asarray(count, np.int64), offset, segs.node_points, segs.seg_start,
                        segs.seg_end, _EPS, seg, frac, points, k)
    return (seg, frac, points, k) if ok and (total == 0 or seg.min() >= 0) else None


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _spread_kernel(chain, s0, s1, nxt, first, step, count, offset, node_points, seg_start,
                       seg_end, eps, seg, frac, points, k_out):
        """:func:`_spread`'s per-segment ranges and its scatter in one loop; False when a
        place is filled twice or a point falls outside the layout."""
        for i in range(len(chain)):
            c = chain[i]
            a = first[c]
            h = step[c]
            n = count[c]
            if n <= 0:
                continue
            if not h > 0:                   # no layout to spread: numpy's path decides
                return False
            k_lo = np.ceil((s0[i] - a) / h - eps)
            if nxt[i] < 0:
                k_hi = np.floor((s1[i] - a) / h + eps) + 1
            else:
                k_hi = np.ceil((s1[i] - a) / h - eps)
            lo = int(min(max(k_lo, 0.0), float(n)))
            hi = int(min(max(k_hi, 0.0), float(n)))
            if hi <= lo:
                continue
            span = s1[i] - s0[i]
            inv = 1.0 / span if span > 0 else 0.0
            alpha = (a - s0[i]) * inv
            beta = h * inv
            p = node_points[seg_start[i]]
            q = node_points[seg_end[i]]
            for kk in range(lo, hi):
                dest = offset[c] + kk
                if seg[dest] >= 0:
                    return False
                f = min(max(alpha + kk * beta, 0.0), 1.0)
                seg[dest] = i
                frac[dest] = f
                k_out[dest] = kk
                for j in range(3):
                    points[dest, j] = p[j] + f * (q[j] - p[j])
        return True


def _not_coincident(segs, seg, points, pitch):
    """(N,) bool keeping the first of points that coincide in space, or None if none do.

    A level through a ridge of vertices (vertices exactly on the level with
    both neighbours below) is a zero-width loop round the ridge: its two sides
    are the same curve, and a layout symmetric about the fold puts a point on
    both.  Such points can only lie on segments whose two nodes sit exactly on
    mesh vertices (t = 0 or 1), so only those are compared.
    """
    at_vertex = (segs.node_t <= 0.0) | (segs.node_t >= 1.0)
    cand = np.flatnonzero(at_vertex[segs.seg_start[seg]] & at_vertex[segs.seg_end[seg]])
    if len(cand) < 2:
        return None
    from scipy.spatial import cKDTree

    pairs = cKDTree(points[cand]).query_pairs(RELATIVE_EPS * max(1.0, pitch), output_type="ndarray")
    if len(pairs) == 0:
        return None
    keep = np.ones(len(points), dtype=bool)
    keep[cand[pairs.max(axis=1)]] = False
    return keep

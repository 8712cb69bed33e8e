"""Square and hexagonal layouts: where along each row its points start.

Rows alone fix one spacing; the other comes from the phase of every row.
A *square* layout gives neighbouring rows the same phase, measured from one
reference curve that crosses all rows (the cut of the surface by the anchor
plane, which contains the slicing direction), so points of neighbouring rows
line up instead of forming a brick wall of random phases.  A *hexagonal*
layout puts rows d·√3/2 apart and shifts every other row by d/2, so all six
neighbours are d away.
"""

import numpy as np

from .placement import anchored_layout
from .tolerances import DIRECTION_EPS

LAYOUTS = ("rows", "square", "hex")


def row_spacing(pitch, layout):
    """Distance between neighbouring rows (mm) for a layout."""
    return pitch * np.sqrt(3.0) / 2.0 if layout == "hex" else float(pitch)


def coverage_layout(layout):
    """The layout name the quality report uses for its coverage formula."""
    return "hex" if layout == "hex" else "square"


def anchor_positions(segs, chains, normal, offset, side_axis):
    """(C,) float64 arc length where each chain crosses the anchor plane (NaN: never).

    The anchor plane is ``normal · p = offset``.  Where a chain crosses it more
    than once (a loop crosses twice), the crossing farthest along
    ``side_axis`` is used, so every row takes the same side of the surface.
    """
    g = segs.node_points @ np.asarray(normal, float) - float(offset)
    g0 = g[segs.seg_start]
    g1 = g[segs.seg_end]
    crosses = ((g0 < 0) & (g1 >= 0)) | ((g0 >= 0) & (g1 < 0))
    idx = np.nonzero(crosses)[0]
    out = np.full(chains.n_chains, np.nan)
    if len(idx) == 0:
        return out
    t = g0[idx] / (g0[idx] - g1[idx])
    s = chains.seg_s0[idx] + t * (chains.seg_s1[idx] - chains.seg_s0[idx])
    p = (segs.node_points[segs.seg_start[idx]] * (1 - t[:, None])
         + segs.node_points[segs.seg_end[idx]] * t[:, None])
    side = p @ np.asarray(side_axis, float)
    c = chains.seg_chain[idx]
    order = np.lexsort((-side, c))
    first = np.r_[True, c[order][1:] != c[order][:-1]]
    pick = order[first]
    out[c[pick]] = s[pick]
    return out


def layout_for_chains(segs, chains, pitch, margin, layout, row_index, anchor_plane,
                      min_length=None):
    """Per-chain ``(first, step, count)`` for :func:`~.placement.place_along_chains`.

    row_index: (C,) int64 signed row number of each chain (its parity sets the
    hexagonal shift); anchor_plane: ``(normal, offset, side_axis)``.
    """
    normal, offset, side_axis = anchor_plane
    if layout == "rows":
        anchor = np.full(chains.n_chains, np.nan)
    else:
        anchor = anchor_positions(segs, chains, normal, offset, side_axis)
    shift = np.where((np.asarray(row_index) % 2 == 1) & (layout == "hex"), 0.5, 0.0)
    return anchored_layout(chains.chain_length, chains.chain_closed, pitch, margin, anchor, shift,
                           min_length)


def perpendicular_axes(direction):
    """Two unit vectors perpendicular to ``direction`` and to each other.

    Built from the world axes least aligned with the direction, so for an
    axis-aligned direction they are world axes (the thesis cuts its glass with
    the YZ plane when slicing along Y).
    """
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    order = np.argsort(np.abs(u))
    out = []
    for i in order[:2]:
        e = np.zeros(3)
        e[i] = 1.0
        for v in [u] + out:
            e = e - (e @ v) * v
        out.append(e / np.linalg.norm(e))
    return out


def anchor_plane(topology, direction, segs=None, chains=None):
    """``(normal, offset, side_axis)`` of the plane whose cut sets every row's phase.

    The plane contains the slicing direction and crosses the rows: its normal
    is the main direction of the longest row (made perpendicular to the
    slicing direction) and it passes through that row's middle; without rows,
    the world axis along which the surface extends most.  ``side_axis`` picks
    one of a loop's two crossings.
    """
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    a = None
    centre = topology.mesh.bounds().mean(axis=0)
    if segs is not None and chains is not None and chains.n_chains:
        c = int(np.argmax(chains.chain_length))
        pts = segs.node_points[segs.seg_start[chains.seg_chain == c]]
        if len(pts) >= 2:
            centre = pts.mean(axis=0)
            _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
            t = vt[0] - (vt[0] @ u) * u
            if np.linalg.norm(t) > DIRECTION_EPS:
                a = t / np.linalg.norm(t)
    if a is None:
        a, b = perpendicular_axes(u)
        verts = topology.mesh.vertices
        if np.ptp(verts @ b) > np.ptp(verts @ a):
            a = b
    side = np.cross(u, a)
    return a, float(centre @ a), side

"""The mesh flipped towards its intrinsic Delaunay triangulation: the triangles the surface
distance is solved on (:mod:`.geodesic`, :mod:`.marching`).

The fast march's planar update is ill-posed on caps (a triangle with an angle near 180°):
around them a vertex is lowered by ever smaller steps and the march's settling rounds creep
(a lofted part's refined copy, 15 % of its triangles above 170°: 20 000 rounds, 34 s for one
candidate direction, still up to 0.66 mm short of the fixed point; measured once, not in
make bench).
CAD tessellations have such caps (a planar disc meshed as a fan of its rim; slivers along a
B-spline face's edge), and so does any copy cut from them.

Lawson's flips on edge lengths alone (Bobenko & Springborn 2007; Sharp, Soliman & Crane
2019) turn any triangulation of a surface into its intrinsic Delaunay triangulation: the
same vertices, the same surface (every triangle is laid flat from its three side lengths, so
a flipped edge is the straight line across its two triangles as unfolded into a plane, which
lies on the surface), no edge whose two opposite angles sum to more than 180°.  Every such
edge is flippable (the quad's other two angles then sum to less than 180°: it is convex once
unfolded).  Here only the caps and the pairs far from Delaunay are flipped
(:data:`ANGLE_MARGIN`, :data:`CAP_ANGLE`): near-Delaunay triangles stay as the mesh has
them.  Nothing is moved or resampled: the distance is solved at the mesh's own vertices,
only through better-shaped triangles, and where the mesh has no caps nothing changes.
"""

import math

import numpy as np

from .compiled import nb as _nb
from .edge_table import checked_edge_table
from .mesh import TriMesh
from .subdivision import side_lengths

#: A pair of triangles that is not Delaunay (its angles opposite the shared edge sum past
#: 180°) is flipped when they sum past 180° and this (rad) ...
ANGLE_MARGIN = math.radians(45.0)
#: ... or one of them is a cap: its angle there above this (rad).  So the caps go and the
#: near-Delaunay triangles stay as the mesh has them.  Flipping every non-Delaunay pair
#: settled the march as well, but also re-triangulated the bisected planes around holes,
#: and the corpus' plate with three holes lost 1.5 points of its within ±5 % (0.964 ->
#: 0.949 at 300 k points, 0.967 so; a margin alone left caps against thin triangles, and a
#: lofted part's march took 1 700 rounds instead of 1; measured once, not in make bench).
CAP_ANGLE = math.radians(170.0)
#: ... past 180° by this much at least (rad; four points on a circle, a regular polygon's
#: fan, sum to 180° but for rounding).
CAP_MARGIN = 1e-6
#: At most this many flips a triangle (the flips end long before on any mesh; this only
#: bounds the time).
MAX_FLIPS_PER_TRIANGLE = 64


def intrinsic_delaunay(vertices, triangles, margin=ANGLE_MARGIN, cap=CAP_ANGLE):
    """``(triangles (m, 3) int64, lengths (m, 3) float64 mm, flips int)``: the mesh
    (vertices (n, 3) mm, triangles (m, 3), consistently wound) flipped until no interior
    edge's opposite angles sum past 180° + ``margin`` rad, nor past 180° with one of them
    above ``cap`` rad (margin near 0: the intrinsic Delaunay triangulation), side k of
    triangle t (from corner k to k + 1) ``lengths[t, k]`` long.  Boundary and non-manifold
    edges are never flipped, nor an edge whose quad has one vertex twice."""
    tris = np.array(triangles, dtype=np.int64, copy=True).reshape(-1, 3)
    lengths = side_lengths(TriMesh(np.ascontiguousarray(vertices, dtype=np.float64), tris))
    flips = lawson(tris, lengths, None, margin, cap)
    return tris, lengths, int(flips)


def lawson(tris, lengths, parent=None, margin=ANGLE_MARGIN, cap=CAP_ANGLE):
    """Flip ``tris`` (m, 3) int64 and their side ``lengths`` (m, 3) mm in place (see
    :func:`intrinsic_delaunay`); parent: (m,) int64, only edges between two triangles of one
    parent are flipped, or None: any.  Returns the number of flips."""
    if len(tris) < 2:
        return 0
    nbr, side = _neighbours(tris)
    parent = np.zeros(0, np.int64) if parent is None else np.ascontiguousarray(parent, np.int64)
    return int(_lawson(tris, lengths, nbr, side, parent, float(margin), float(cap),
                       MAX_FLIPS_PER_TRIANGLE * len(tris)))


def _neighbours(tris):
    """(nbr (m, 3), side (m, 3)) int64: the triangle across side k of each triangle (side k
    joins corners k and k + 1) and that side's number in it; -1 where the edge is a boundary
    or non-manifold one, or its neighbour runs it the same way (no consistent flip)."""
    tri_edges, _, count, edge_tris, _ = checked_edge_table(tris)
    m = len(tris)
    nbr = np.full((m, 3), -1, dtype=np.int64)
    side = np.full((m, 3), -1, dtype=np.int64)
    if _nb is not None:
        _link_sides(tris, tri_edges, count, edge_tris, nbr, side)
        return nbr, side
    ok = (count == 2) & (edge_tris[:, 1] >= 0)
    t = np.repeat(np.arange(m, dtype=np.int64), 3)
    k = np.tile(np.arange(3, dtype=np.int64), m)
    e = tri_edges.reshape(-1)
    use = ok[e]
    t, k, e = t[use], k[use], e[use]
    other = np.where(edge_tris[e, 0] == t, edge_tris[e, 1], edge_tris[e, 0])
    # the side of ``other`` on the same edge: the one that runs it the other way
    start = tris[t, k]
    back = np.full(len(t), -1, dtype=np.int64)
    for s in range(3):
        hit = (tri_edges[other, s] == e) & (tris[other, (s + 1) % 3] == start)
        back[hit] = s
    good = back >= 0
    nbr[t[good], k[good]] = other[good]
    side[t[good], k[good]] = back[good]
    return nbr, side


def _link_sides(tris, tri_edges, count, edge_tris, nbr, side):
    """:func:`_neighbours`' numpy expressions as one loop (the same arrays; _neighbours
    0.22-0.27 -> 0.09-0.10 s at 467 k triangles, most of it now the edge table; measured
    once, not in make bench)."""
    for t in range(len(tris)):
        for k in range(3):
            e = tri_edges[t, k]
            if count[e] != 2 or edge_tris[e, 1] < 0:
                continue
            other = edge_tris[e, 1] if edge_tris[e, 0] == t else edge_tris[e, 0]
            for s in range(3):
                if tri_edges[other, s] == e and tris[other, (s + 1) % 3] == tris[t, k]:
                    nbr[t, k] = other
                    side[t, k] = s


def slot_geometry_from_lengths(lengths):
    """The planar update's geometry of every corner slot (slot 3t + k: corner k of triangle
    t is the target c, with a and b the next two corners) from the side lengths (m, 3):
    ``(E, W, WW, X, wa, wb)`` (3m,) as :func:`.marching.slot_geometry` gives them from
    coordinates: |b - a|², (c - a)·(b - a), |c - a|², |(b - a) × (c - a)|, |c - a|,
    |c - b| (mm², mm², mm², mm², mm, mm)."""
    lengths = np.asarray(lengths, dtype=np.float64).reshape(-1, 3)
    # corner k = c: a = corner k + 1, b = corner k + 2; side k joins c-a, k + 1 joins a-b,
    # k + 2 joins b-c
    ca = lengths.reshape(-1)
    ab = lengths[:, [1, 2, 0]].reshape(-1)
    bc = lengths[:, [2, 0, 1]].reshape(-1)
    E = ab * ab
    WW = ca * ca
    W = 0.5 * (WW + E - bc * bc)
    X = 2.0 * _heron(ab, bc, ca)
    return E, W, WW, X, ca.copy(), bc.copy()


def _heron(a, b, c):
    """Areas of triangles with sides a, b, c (arrays), by Kahan's stable form of Heron's
    formula (0 for a degenerate or impossible triangle)."""
    s = np.sort(np.stack([a, b, c]), axis=0)[::-1]          # s[0] >= s[1] >= s[2]
    x, y, z = s
    prod = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))
    return 0.25 * np.sqrt(np.maximum(prod, 0.0))


def _area(a, b, c):
    """:func:`_heron` of one triangle (scalars)."""
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
    if a < b:
        a, b = b, a
    prod = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.25 * np.sqrt(prod) if prod > 0.0 else 0.0


def _link(nbr, side, t, k, u, s):
    """Make side k of t and side s of u neighbours (u < 0: no neighbour)."""
    nbr[t, k] = u
    side[t, k] = s
    if u >= 0:
        nbr[u, s] = t
        side[u, s] = k


def _should_flip(lengths, nbr, side, tris, parent, t, k, margin, cap):
    """True when side k of triangle t is an interior edge (between two triangles of one
    ``parent``, when it is not empty) whose opposite angles sum past 180° + margin, or past
    180° with one of them above cap (a degenerate triangle's angle on the edge counts as
    180°)."""
    u = nbr[t, k]
    if u < 0 or (len(parent) and parent[u] != parent[t]):
        return False
    s = side[t, k]
    if tris[t, (k + 2) % 3] == tris[u, (s + 2) % 3]:
        return False
    e = lengths[t, k]
    qc = lengths[t, (k + 1) % 3]
    cp = lengths[t, (k + 2) % 3]
    pd = lengths[u, (s + 1) % 3]
    dq = lengths[u, (s + 2) % 3]
    area_t = _area(e, qc, cp)
    area_u = _area(e, pd, dq)
    if area_t <= 0.0 and area_u <= 0.0:
        return False
    # the angle opposite e: atan2(4 area, sum of the adjacent sides' squares - e²)
    alpha = np.arctan2(4.0 * area_t, qc * qc + cp * cp - e * e)
    beta = np.arctan2(4.0 * area_u, pd * pd + dq * dq - e * e)
    total = alpha + beta
    return total > np.pi + margin or (total > np.pi + CAP_MARGIN and max(alpha, beta) > cap)


def _diagonal(e, qc, cp, pd, dq):
    """Length of c-d across the quad p-d-q-c unfolded flat: p at 0, q at e along x, c above
    and d below."""
    cx = (cp * cp - qc * qc + e * e) / (2.0 * e)
    cy = np.sqrt(max(cp * cp - cx * cx, 0.0))
    dx = (pd * pd - dq * dq + e * e) / (2.0 * e)
    dy = -np.sqrt(max(pd * pd - dx * dx, 0.0))
    return np.sqrt((cx - dx) * (cx - dx) + (cy - dy) * (cy - dy))


def _lawson(tris, lengths, nbr, side, parent, margin, cap, max_flips):
    """Lawson's flips over a stack of sides, every side once to start with; ``tris``,
    ``lengths``, ``nbr`` and ``side`` are changed in place.  Returns the number of flips."""
    m = len(tris)
    stack = np.empty(6 * m + 16, np.int64)
    top = 0
    for t in range(m - 1, -1, -1):
        for k in range(2, -1, -1):
            stack[top] = 3 * t + k
            top += 1
    flips = 0
    while top > 0 and flips < max_flips:
        top -= 1
        t = stack[top] // 3
        k = stack[top] % 3
        if not _should_flip(lengths, nbr, side, tris, parent, t, k, margin, cap):
            continue
        u = nbr[t, k]
        s = side[t, k]
        p = tris[t, k]
        q = tris[t, (k + 1) % 3]
        c = tris[t, (k + 2) % 3]
        d = tris[u, (s + 2) % 3]
        e = lengths[t, k]
        qc = lengths[t, (k + 1) % 3]
        cp = lengths[t, (k + 2) % 3]
        pd = lengths[u, (s + 1) % 3]
        dq = lengths[u, (s + 2) % 3]
        cd = _diagonal(e, qc, cp, pd, dq)
        a_t, a_s = nbr[t, (k + 2) % 3], side[t, (k + 2) % 3]
        b_t, b_s = nbr[t, (k + 1) % 3], side[t, (k + 1) % 3]
        c_t, c_s = nbr[u, (s + 1) % 3], side[u, (s + 1) % 3]
        d_t, d_s = nbr[u, (s + 2) % 3], side[u, (s + 2) % 3]
        # t becomes (c, p, d), u becomes (d, q, c); side k from corner k to k + 1
        tris[t, 0], tris[t, 1], tris[t, 2] = c, p, d
        tris[u, 0], tris[u, 1], tris[u, 2] = d, q, c
        lengths[t, 0], lengths[t, 1], lengths[t, 2] = cp, pd, cd
        lengths[u, 0], lengths[u, 1], lengths[u, 2] = dq, qc, cd
        _link(nbr, side, t, 0, a_t, a_s)
        _link(nbr, side, t, 1, c_t, c_s)
        _link(nbr, side, u, 0, d_t, d_s)
        _link(nbr, side, u, 1, b_t, b_s)
        _link(nbr, side, t, 2, u, 2)
        flips += 1
        if top + 4 > len(stack):
            grown = np.empty(2 * len(stack), np.int64)
            grown[:top] = stack[:top]
            stack = grown
        for tt, kk in ((t, 0), (t, 1), (u, 0), (u, 1)):
            stack[top] = 3 * tt + kk
            top += 1
    return flips


if _nb is not None:
    _link_sides = _nb.njit(cache=True, nogil=True)(_link_sides)
    _link = _nb.njit(cache=True, nogil=True)(_link)
    _area = _nb.njit(cache=True, nogil=True)(_area)
    _should_flip = _nb.njit(cache=True, nogil=True)(_should_flip)
    _diagonal = _nb.njit(cache=True, nogil=True)(_diagonal)
    _lawson = _nb.njit(cache=True, nogil=True)(_lawson)

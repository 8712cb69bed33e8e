"""Delaunay edge flips inside the refined copy's parent triangles (no vertex moves).

:func:`.surface_rows.refined` splits a CAD tessellation's long edges so a distance can vary
inside a face.  Where a planar face's edge is bisected round after round, the curved
triangle on the other side of it is halved through its opposite corner each time: a fan of
ever thinner triangles, their long sides then cut into strips, so needles and caps (angles
of 179.9°) make up a quarter of the copy (a 40 mm filleted box with a hole, rotated: 45 000
of its 195 000 triangles above 170°).  The planar update of the fast march is ill-posed on
such caps, and the march's settling rounds crept there for 12 000 rounds (82 s for one
candidate direction, measured once, not in make bench).

:func:`flip_within_parents` re-triangulates the points each parent triangle holds by
Lawson's flips towards the Delaunay triangulation: an edge whose two triangles have the same
parent (so lie in one plane) and whose opposite angles sum to more than 180° is replaced by
the other diagonal of their quad.  The vertices, the surface, the triangle count and each
triangle's parent stay as they were; only the edges inside a parent change.  Edges between
two parents, boundary and non-manifold edges are never flipped.
"""

import numpy as np

from .compiled import nb as _nb
from .edge_table import checked_edge_table
from .mesh import TriMesh

#: An edge is flipped when the cotangents of its two opposite angles sum below minus this
#: (a little below 0 so that four points on a circle, or rounding, never flip back and
#: forth).
COT_MARGIN = 1e-9
#: At most this many flips a triangle (Lawson's flips end long before on any mesh; the cap
#: only bounds the time on input no planar argument covers).
MAX_FLIPS_PER_TRIANGLE = 64


def _neighbours(tris):
    """(nbr (m, 3), side (m, 3)) int64: the triangle across side k of each triangle (side k
    joins corners k and k + 1) and that side's number in it; -1 where the edge is a boundary
    or non-manifold one, or its neighbour runs it the same way (no consistent flip)."""
    tri_edges, edge_verts, count, edge_tris, _ = checked_edge_table(tris)
    m = len(tris)
    nbr = np.full((m, 3), -1, dtype=np.int64)
    side = np.full((m, 3), -1, dtype=np.int64)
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


def flip_within_parents(mesh, parent):
    """``(TriMesh, flips int)``: ``mesh`` with the edges inside each parent triangle flipped
    towards the Delaunay triangulation of the parent's points (see the module).

    mesh: :class:`TriMesh` (vertices (n, 3) mm, triangles (m, 3) int64, consistently
    wound); parent: (m,) int64, the input triangle each lies in.  The result has the same
    vertices, the same number of triangles, each the parent ``parent[i]`` (so the same
    ``face_ids``), wound as its parent."""
    tris = np.array(mesh.triangles, dtype=np.int64, copy=True)
    parent = np.ascontiguousarray(parent, dtype=np.int64)
    if len(tris) < 2:
        return mesh, 0
    nbr, side = _neighbours(tris)
    verts = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    flips = _lawson(verts, tris, parent, nbr, side, COT_MARGIN,
                    MAX_FLIPS_PER_TRIANGLE * len(tris))
    if flips == 0:
        return mesh, 0
    return (TriMesh(mesh.vertices, tris, face_ids=mesh.face_ids, source=mesh.source,
                    meta=dict(mesh.meta)), int(flips))


def _cot(verts, c, p, q):
    """(cot, |cross|) of the angle at vertex c between c→p and c→q."""
    ux = verts[p, 0] - verts[c, 0]
    uy = verts[p, 1] - verts[c, 1]
    uz = verts[p, 2] - verts[c, 2]
    wx = verts[q, 0] - verts[c, 0]
    wy = verts[q, 1] - verts[c, 1]
    wz = verts[q, 2] - verts[c, 2]
    dot = ux * wx + uy * wy + uz * wz
    cx = uy * wz - uz * wy
    cy = uz * wx - ux * wz
    cz = ux * wy - uy * wx
    cross = np.sqrt(cx * cx + cy * cy + cz * cz)
    return dot, cross


def _turns(verts, a, b, c, nx, ny, nz):
    """(b - a) × (c - a) · n: positive when a, b, c wind counter-clockwise about n."""
    ux = verts[b, 0] - verts[a, 0]
    uy = verts[b, 1] - verts[a, 1]
    uz = verts[b, 2] - verts[a, 2]
    wx = verts[c, 0] - verts[a, 0]
    wy = verts[c, 1] - verts[a, 1]
    wz = verts[c, 2] - verts[a, 2]
    return (uy * wz - uz * wy) * nx + (uz * wx - ux * wz) * ny + (ux * wy - uy * wx) * nz


def _should_flip(verts, tris, parent, nbr, side, t, k, margin):
    """True when side k of triangle t is an edge inside one parent whose opposite angles
    sum to more than 180° and whose quad's other diagonal makes two triangles wound as
    these (a degenerate triangle, its corner on the edge, counts as an angle of 180°)."""
    u = nbr[t, k]
    if u < 0 or parent[u] != parent[t]:
        return False
    s = side[t, k]
    p = tris[t, k]
    q = tris[t, (k + 1) % 3]
    c = tris[t, (k + 2) % 3]
    d = tris[u, (s + 2) % 3]
    if c == d:
        return False
    dot_c, cross_c = _cot(verts, c, p, q)
    dot_d, cross_d = _cot(verts, d, q, p)
    if cross_c <= 0.0 and cross_d <= 0.0:
        return False
    # cot_c + cot_d < -margin, without dividing by a zero cross product
    lhs = dot_c * cross_d + dot_d * cross_c
    if not lhs < -margin * cross_c * cross_d:
        return False
    # the new triangles (c, p, d) and (d, q, c) must turn the way the pair does
    nx = ny = nz = 0.0
    for a, b, e in ((p, q, c), (q, p, d)):
        ux = verts[b, 0] - verts[a, 0]
        uy = verts[b, 1] - verts[a, 1]
        uz = verts[b, 2] - verts[a, 2]
        wx = verts[e, 0] - verts[a, 0]
        wy = verts[e, 1] - verts[a, 1]
        wz = verts[e, 2] - verts[a, 2]
        nx += uy * wz - uz * wy
        ny += uz * wx - ux * wz
        nz += ux * wy - uy * wx
    return _turns(verts, c, p, d, nx, ny, nz) > 0.0 and _turns(verts, d, q, c, nx, ny, nz) > 0.0


def _link(nbr, side, t, k, u, s):
    """Make side k of t and side s of u neighbours (u < 0: no neighbour)."""
    nbr[t, k] = u
    side[t, k] = s
    if u >= 0:
        nbr[u, s] = t
        side[u, s] = k


def _lawson(verts, tris, parent, nbr, side, margin, max_flips):
    """Lawson's flips over a stack of sides, every side once to start with; ``tris``,
    ``nbr`` and ``side`` are changed in place.  Returns the number of flips."""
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
        if not _should_flip(verts, tris, parent, nbr, side, t, k, margin):
            continue
        u = nbr[t, k]
        s = side[t, k]
        p = tris[t, k]
        q = tris[t, (k + 1) % 3]
        c = tris[t, (k + 2) % 3]
        d = tris[u, (s + 2) % 3]
        # outer neighbours: c→p and q→c of t, p→d and d→q of u
        a_t, a_s = nbr[t, (k + 2) % 3], side[t, (k + 2) % 3]
        b_t, b_s = nbr[t, (k + 1) % 3], side[t, (k + 1) % 3]
        c_t, c_s = nbr[u, (s + 1) % 3], side[u, (s + 1) % 3]
        d_t, d_s = nbr[u, (s + 2) % 3], side[u, (s + 2) % 3]
        tris[t, 0], tris[t, 1], tris[t, 2] = c, p, d
        tris[u, 0], tris[u, 1], tris[u, 2] = d, q, c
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
    _cot = _nb.njit(cache=True, nogil=True)(_cot)
    _turns = _nb.njit(cache=True, nogil=True)(_turns)
    _should_flip = _nb.njit(cache=True, nogil=True)(_should_flip)
    _link = _nb.njit(cache=True, nogil=True)(_link)
    _lawson = _nb.njit(cache=True, nogil=True)(_lawson)

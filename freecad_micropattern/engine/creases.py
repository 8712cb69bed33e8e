"""Distances along the surface across sharp edges, for the quality figures.

Two points on either side of a sharp edge (the top and a side of a box) are closer in space
than along the surface: a nearest-neighbour distance measured in space reads them as crowded
although a tool moving over the part sees them a full pitch apart.  Here the surface is cut
into *regions* at its creases (mesh edges where the two triangles' normals differ by more
than :data:`CREASE_DEG` and, where the mesh names its CAD faces, the faces differ); within a
region the straight distance stands (the chord; at the pitch scale the arc differs from it by
far less than the ±5 % the figures resolve), and between two regions the distance is the
shortest path through a crease: min over e on the crease of |p − e| + |e − q|, exact on each
straight crease piece (the two half-planes unfolded into one).  A path that crosses two
creases (over a narrow chamfer) is bounded below by the one-crease value.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .compiled import nb as _nb

#: Two triangles meet at a crease when their normals differ by more than this (degrees).  A
#: CAD tessellation's facets on one smooth face differ by its angular deflection (~6°).
CREASE_DEG = 20.0
#: The compiled check that no edge is sharp counts edges within this of the limit's cosine as
#: possibly sharp (it sums in another order than numpy's einsum; numpy then decides).
NEAR_SHARP = 1e-9
#: Neighbours examined around a point whose nearest neighbour lies across a crease.
NEIGHBOURS = 16
#: Crease pieces examined for one pair of points.
PIECES = 12


@dataclass
class Creases:
    """The creases of a surface, cut into pieces no longer than half a pitch.

    region: (m,) int64, the region of each triangle (triangles joined by non-crease edges);
    a, b: (k, 3) float64 mm, the ends of each piece; sides: (k, 2) int64, the regions the
    piece separates; tree: a k-d tree over the pieces' midpoints.
    """

    region: np.ndarray
    a: np.ndarray
    b: np.ndarray
    sides: np.ndarray
    tree: cKDTree


def find(topology, pitch, angle_deg=CREASE_DEG):
    """The :class:`Creases` of ``topology`` for pitch ``pitch`` mm, or None when it has none;
    kept on the topology per (pitch, angle): the thinning, the filling and the quality report
    of every candidate ask for the same ones."""
    cache = topology.__dict__.setdefault("_creases", {})
    key = (round(float(pitch), 12), float(angle_deg))
    if key not in cache:
        cache[key] = _find(topology, pitch, angle_deg)
    return cache[key]


def _find(topology, pitch, angle_deg):
    mesh = topology.mesh
    t0, t1 = topology.edge_tris[:, 0], topology.edge_tris[:, 1]
    inner = (topology.edge_count == 2) & (t0 >= 0) & (t1 >= 0)
    e = np.flatnonzero(inner)
    if len(e) == 0:
        return None
    n = mesh.facet_normals()
    limit = math.cos(math.radians(angle_deg))
    if _nb is not None and not _any_near_sharp(n, t0, t1, e, limit + NEAR_SHARP):
        return None                         # a smooth surface (most curved faces) at once
    cos = np.einsum("ij,ij->i", n[t0[e]], n[t1[e]])
    sharp = cos < limit
    if mesh.face_ids is not None:
        sharp &= mesh.face_ids[t0[e]] != mesh.face_ids[t1[e]]
    if not sharp.any():
        return None
    smooth = e[~sharp]
    m = len(mesh.triangles)
    graph = coo_matrix((np.ones(len(smooth)), (t0[smooth], t1[smooth])), shape=(m, m))
    _, region = connected_components(graph, directed=False)
    region = region.astype(np.int64)
    crease = e[sharp]
    ends = mesh.vertices[topology.edge_verts[crease]]
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    count = np.maximum(1, np.ceil(length / (0.5 * pitch))).astype(np.int64)
    owner = np.repeat(np.arange(len(crease)), count)
    step = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    f0 = (step / count[owner])[:, None]
    f1 = ((step + 1) / count[owner])[:, None]
    a = ends[owner, 0] + f0 * (ends[owner, 1] - ends[owner, 0])
    b = ends[owner, 0] + f1 * (ends[owner, 1] - ends[owner, 0])
    sides = np.stack([region[t0[crease]], region[t1[crease]]], axis=1)[owner]
    return Creases(region, a, b, sides, cKDTree(0.5 * (a + b)))


def _through_pieces(p, q, a, b):
    """min over e on the segment a–b of |p − e| + |e − q|; all (..., 3) arrays, result (...)."""
    ab = b - a
    length = np.linalg.norm(ab, axis=-1)
    u = ab / np.maximum(length, 1e-300)[..., None]
    sp = np.einsum("...i,...i->...", p - a, u)
    sq = np.einsum("...i,...i->...", q - a, u)
    rp = np.linalg.norm(p - a - sp[..., None] * u, axis=-1)
    rq = np.linalg.norm(q - a - sq[..., None] * u, axis=-1)
    total = rp + rq
    t = np.where(total > 0, sp + (sq - sp) * rp / np.where(total > 0, total, 1.0), sp)
    t = np.clip(t, 0.0, length)
    e = a + t[..., None] * u
    return np.linalg.norm(p - e, axis=-1) + np.linalg.norm(e - q, axis=-1)


def surface_distances(creases, p, rp, q, rq):
    """Along-surface distance of pairs: p, q (n, 3) mm in regions rp, rq (n,) int64.

    Same region: |p − q|.  Different regions: the shortest path through one crease piece
    that separates the two (through any of the :data:`PIECES` nearest when none of those
    does, a lower bound), never below |p − q|.  Returns (n,) float64 mm.
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
    out = np.linalg.norm(p - q, axis=1)
    cross = np.flatnonzero(rp != rq)
    if len(cross) == 0:
        return out
    k = min(PIECES, len(creases.a))
    _, piece = creases.tree.query(0.5 * (p[cross] + q[cross]), k=k, workers=-1)
    piece = piece.reshape(len(cross), k)
    via = _through_pieces(p[cross, None], q[cross, None], creases.a[piece], creases.b[piece])
    s = creases.sides[piece]
    a_, b_ = rp[cross, None], rq[cross, None]
    joins = ((s[..., 0] == a_) & (s[..., 1] == b_)) | ((s[..., 0] == b_) & (s[..., 1] == a_))
    best_join = np.where(joins, via, np.inf).min(axis=1)
    best = np.where(np.isfinite(best_join), best_join, via.min(axis=1))
    out[cross] = np.maximum(out[cross], best)
    return out


def nearest_within(creases, queries, q_tri, points, p_tri, tree, upper, grid=None):
    """(s,) distance from each query to its nearest point, inf beyond ``upper`` mm: in space,
    or along the surface where ``creases`` (None: in space) and the nearest lies across one.
    q_tri, p_tri: the triangle of each query and point; tree: a k-d tree of the points;
    grid: optionally a :class:`~.grid_search.Grid` of them, which answers the nearest in space
    (the same distances, faster)."""
    if grid is not None:
        dist, idx = grid.nearest(queries, upper)
    else:
        dist, idx = tree.query(queries, k=1, distance_upper_bound=upper, workers=-1)
    if creases is None:
        return dist
    return nearest(creases, queries, creases.region[q_tri], points, creases.region[p_tri], tree,
                   dist, idx, upper=upper)


def covered(creases, queries, q_tri, points, p_tri, tree, upper, grid=None, where=None):
    """(s,) bool: a point within ``upper`` mm of each query (along the surface where
    ``creases``), as a finite :func:`nearest_within`; without creases the grid's search stops
    at the first point it finds (2 M samples 0.35 -> 0.15 s, measured once).  where: (s,)
    bool, the queries to look for (False for the others), or None: all."""
    if creases is None and grid is not None:
        return grid.any_within(queries, upper, where)
    if where is None:
        return np.isfinite(nearest_within(creases, queries, q_tri, points, p_tri, tree, upper,
                                          grid))
    out = np.zeros(len(queries), dtype=bool)
    out[where] = covered(creases, queries[where], q_tri[where], points, p_tri, tree, upper,
                         grid)
    return out


def nearest(creases, queries, q_region, points, p_region, tree, dist, idx, upper=np.inf,
            skip_self=False):
    """Along-surface nearest-point distances, correcting a nearest-in-space query.

    queries: (s, 3) mm in regions q_region (s,); points: (n, 3) mm in regions p_region (n,)
    with ``tree`` over them; dist, idx: (s,) the nearest point in space of each query (idx
    == n and dist inf when none within ``upper``).  Where that point lies in another region,
    the :data:`NEIGHBOURS` nearest within ``upper`` are measured along the surface and the
    least kept (inf when none is within ``upper``).  skip_self: the queries are the points
    themselves (query i never matches point i).  Returns (s,) float64 mm.
    """
    out = np.array(dist, dtype=np.float64)
    found = idx < len(points)
    redo = np.flatnonzero(found & (p_region[np.minimum(idx, len(points) - 1)] != q_region))
    if len(redo) == 0:
        return out
    k = min(NEIGHBOURS + int(skip_self), len(points))
    dd, ii = tree.query(queries[redo], k=k, distance_upper_bound=upper, workers=-1)
    dd, ii = dd.reshape(len(redo), k), ii.reshape(len(redo), k)
    valid = ii < len(points)
    if skip_self:
        valid &= ii != redo[:, None]
    safe = np.where(valid, ii, 0)
    same = valid & (p_region[safe] == q_region[redo][:, None])
    # a point of the query's own region bounds the answer; a point across a crease is
    # never nearer along the surface than in space, so only those nearer in space count
    best = np.where(same, dd, np.inf).min(axis=1)
    test = valid & ~same & (dd < best[:, None])
    r, c = np.nonzero(test)
    if len(r):
        rows = redo[r]
        along = surface_distances(creases, queries[rows], q_region[rows], points[safe[r, c]],
                                  p_region[safe[r, c]])
        np.minimum.at(best, r, along)
    out[redo] = np.where(best <= upper, best, np.inf)
    return out


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _any_near_sharp(n, t0, t1, edges, limit):
        """True when some edge of ``edges`` has triangles t0, t1 whose unit normals ``n``
        (m, 3) have a cosine below ``limit``: one pass, no gathered copies (0.05 s -> 0.01 s
        for the 700 k edges of 467 k triangles, measured once)."""
        for e in edges:
            a, b = t0[e], t1[e]
            if n[a, 0] * n[b, 0] + n[a, 1] * n[b, 1] + n[a, 2] * n[b, 2] < limit:
                return True
        return False

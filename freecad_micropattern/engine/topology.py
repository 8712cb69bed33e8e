"""Mesh topology: welding, degenerate triangles, the edge table, orientation.

Everything the slicer and the chainer need is computed once here and kept in
a :class:`Topology`.  Chaining is topological: two level-set segments join
where their triangles share a mesh edge, so the edge table is the single
source of truth for adjacency.
"""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from .compiled import nb as _nb
from .edge_table import checked_edge_table
from .edge_table import run_starts as _run_starts
from .errors import TopologyError
from .mesh import TriMesh
from .tolerances import RELATIVE_EPS


@dataclass
class Topology:
    """A welded, cleaned, consistently oriented mesh and its edge table.

    mesh:         the cleaned :class:`TriMesh` (welded vertices, no degenerate
                  or duplicate triangles, winding made consistent where the
                  surface is orientable).
    tri_edges:    (m, 3) int64, edge id of each triangle side; side k joins
                  corners k and (k + 1) % 3.
    edge_verts:   (E, 2) int64, the two vertices of each edge, lower index first.
    edge_tris:    (E, 2) int64, the (first two) triangles of each edge, -1 if none.
    edge_count:   (E,) int64, how many triangles use each edge (1 boundary,
                  2 interior, more: non-manifold).
    vertex_map:   (n_input,) int64, input vertex -> welded vertex.
    kept_triangles: (m,) int64, index of each kept triangle in the input mesh.
    report:       dict of what was found and done (counts), JSON-serialisable.
    """

    mesh: TriMesh
    tri_edges: np.ndarray
    edge_verts: np.ndarray
    edge_tris: np.ndarray
    edge_count: np.ndarray
    vertex_map: np.ndarray
    kept_triangles: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def boundary_edges(self):
        """(k, 2) int64 vertex pairs of the edges used by exactly one triangle."""
        return self.edge_verts[self.edge_count == 1]

    @property
    def nonmanifold_edges(self):
        """(k, 2) int64 vertex pairs of the edges used by three or more triangles."""
        return self.edge_verts[self.edge_count > 2]

    def boundary_segments(self):
        """(k, 2, 3) float64: the end points of every boundary edge, mm."""
        return self.mesh.vertices[self.boundary_edges]


def unique_rows(a):
    """Unique rows of a 2-D array, sorted, and the inverse index.

    a: (n, k).  Returns ``(unique (u, k), inverse (n,) int64)``.  Uses one
    lexsort, which is several times faster than ``np.unique(axis=0)``, or for many float
    rows a compiled hash table (:func:`_unique_by_hash`, the same arrays).
    """
    a = np.asarray(a)
    if len(a) == 0:
        return a.copy(), np.zeros(0, dtype=np.int64)
    if _nb is not None and len(a) >= HASHED_FROM and a.dtype == np.float64 and a.ndim == 2:
        found = _unique_by_hash(a)
        if found is not None:
            return found
    order = lex_order(a)
    s = a[order]
    new = _run_starts(s)
    group = np.cumsum(new) - 1
    inverse = np.empty(len(a), dtype=np.int64)
    inverse[order] = group
    return s[new], inverse


#: Rows from which :func:`unique_rows` finds equal rows in a hash table where numba is (the
#: distinct rows alone are then sorted by their columns; an STL's 1.4 M repeated vertices of
#: 467 k triangles: 0.60 -> 0.18 s, the prep 0.71 -> 0.24-0.33 s, measured once; the whole
#: prep is timed in make bench, *whole call*).
HASHED_FROM = 10_000


def _unique_by_hash(a):
    """:func:`unique_rows` of a (n, k) float64 array, the same arrays: rows grouped by a
    compiled hash table of their bits (-0.0 read as 0.0, which compares equal), each group
    standing for its earliest row (the one the stable lexsort keeps), and only the distinct
    rows sorted.  None where a value is not finite (NaN equals nothing, so no row with one
    is a repeat): the caller sorts all the rows."""
    if not np.isfinite(a).all():
        return None
    group, first = _first_seen_groups(np.ascontiguousarray(a + 0.0).view(np.uint64))
    distinct = a[first]
    lex = lex_order(distinct)
    rank = np.empty(len(distinct), dtype=np.int64)
    rank[lex] = np.arange(len(distinct), dtype=np.int64)
    return distinct[lex], rank[group]


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _first_seen_groups(bits):
        """(group (n,) int64 of each row, first (g,) int64 row of each group in the order
        they first occur) of the rows of (n, k) uint64 ``bits`` equal bit for bit: an open
        addressing table (twice the rows, linear probing) keyed by a splitmix64-like mix of
        the columns."""
        n, k = bits.shape
        shift = 64
        size = 1
        while size < 2 * n:
            size *= 2
            shift -= 1
        mask = size - 1
        table = np.full(size, -1, np.int32)       # group numbers: fewer than 2^31 rows
        group = np.empty(n, np.int64)
        first = np.empty(n, np.int64)
        count = 0
        for i in range(n):
            h = np.uint64(0)
            for c in range(k):
                h ^= bits[i, c]
                h *= np.uint64(0xBF58476D1CE4E5B9)
                h ^= h >> np.uint64(31)
            h *= np.uint64(0x94D049BB133111EB)
            slot = np.int64(h >> np.uint64(shift)) if shift < 64 else np.int64(0)
            while True:
                g = table[slot]
                if g < 0:
                    table[slot] = count
                    first[count] = i
                    group[i] = count
                    count += 1
                    break
                r = first[g]
                same = True
                for c in range(k):
                    if bits[r, c] != bits[i, c]:
                        same = False
                        break
                if same:
                    group[i] = g
                    break
                slot = (slot + 1) & mask
        return group, first[:count]


#: Rows sharing their first column beyond this share: one lexsort of all columns instead.
_TIED_SHARE = 0.25


def lex_order(a):
    """``np.lexsort(a.T[::-1])``: the stable order of the rows of a (n, k) by column 0, then
    1, ...; by one sort of column 0 and a lexsort of the rows that tie there (an indexed
    mesh's vertices rarely share x, STL's repeated vertices all do and get the one lexsort;
    the whole prep is timed in make bench, *whole call*)."""
    order = np.argsort(a[:, 0], kind="stable")
    if a.shape[1] == 1 or len(a) < 2:
        return order
    first = a[order, 0]
    same = first[1:] == first[:-1]
    if np.count_nonzero(same) > _TIED_SHARE * len(a):
        return np.lexsort(a.T[::-1])
    if not same.any():
        return order
    tie = np.zeros(len(a), dtype=bool)
    tie[1:] |= same
    tie[:-1] |= same
    idx = np.flatnonzero(tie)
    run = np.cumsum(np.concatenate([[True], ~same]))[idx]      # the tied run of each row
    sub = order[idx]
    order[idx] = sub[np.lexsort([a[sub, c] for c in range(a.shape[1] - 1, 0, -1)] + [run])]
    return order


def weld_vertices(vertices, tolerance):
    """Merge vertices closer than ``tolerance`` (mm).

    vertices: (n, 3) float64.  Returns ``(unique (u, 3) float64, index (n,) int64)``
    with ``unique[index] ~= vertices``.  Exact duplicates (what STL repeats) are
    merged by one sort of the rows (:func:`unique_rows`); near duplicates by a pair
    search (:func:`near_pairs`) and connected components, so two points straddling a
    rounding boundary are still merged.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    if len(vertices) == 0:
        return vertices.reshape(0, 3), np.zeros(0, dtype=np.int64)
    unique, index = unique_rows(vertices)
    if tolerance > 0 and len(unique) > 1:
        pairs = near_pairs(unique, tolerance)
        if len(pairs):
            n = len(unique)
            graph = sparse.coo_matrix(
                (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
            _, labels = csgraph.connected_components(graph, directed=False)
            # Representative of each cluster: its lowest member (deterministic).
            first = np.full(labels.max() + 1, n, dtype=np.int64)
            np.minimum.at(first, labels, np.arange(n))
            merged = unique[first]
            index = labels[index]
            unique = merged
    return unique, index.astype(np.int64)


#: The direction near duplicates are first looked for along (unit; no CAD axis or diagonal,
#: so distinct vertices of a plane or a grid rarely share a projection).
_PROBE = np.array([0.5773, 0.6181, 0.5335]) / np.linalg.norm([0.5773, 0.6181, 0.5335])
#: More candidate pairs along the probe than this many per vertex: a k-d tree instead.
_PROBE_PAIRS_PER_VERTEX = 4


def near_pairs(points, tolerance):
    """(k, 2) int64 pairs i < j of points (n, 3) at most ``tolerance`` mm apart.

    Two such points project onto :data:`_PROBE` at most ``tolerance`` apart, so the
    candidates are neighbours in one sort of the projections (a few per vertex where
    there are near duplicates, none in a clean mesh) and only they are measured; a
    k-d tree's pair search (the same pairs) where the projections crowd.
    """
    proj = points @ _PROBE
    order = np.argsort(proj, kind="stable")
    ordered = proj[order]
    slack = tolerance + 8.0 * np.finfo(np.float64).eps * float(np.max(np.abs(points)))
    reach = np.searchsorted(ordered, ordered + slack, side="right") - np.arange(len(points)) - 1
    total = int(reach.sum())
    if total > _PROBE_PAIRS_PER_VERTEX * len(points):
        from scipy.spatial import cKDTree

        return cKDTree(points).query_pairs(tolerance, output_type="ndarray").astype(np.int64)
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64)
    first = np.repeat(np.arange(len(points)), reach)
    step = np.arange(total) - np.repeat(np.cumsum(reach) - reach, reach) + 1
    i, j = order[first], order[first + step]
    d2 = np.sum((points[i] - points[j]) ** 2, axis=1)
    keep = d2 <= tolerance * tolerance
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)[keep]


def build_edges(triangles):
    """Edge table of a triangle list.

    triangles: (m, 3) int64.  Returns ``(tri_edges (m, 3), edge_verts (E, 2),
    edge_count (E,))``; side k of triangle t is edge ``tri_edges[t, k]`` and
    joins corners k and (k + 1) % 3.
    """
    return edge_table(triangles)[:3]


def edge_table(triangles):
    """:func:`build_edges` and the first two triangles of each edge, from one sort.

    Returns ``(tri_edges (m, 3), edge_verts (E, 2), edge_count (E,), edge_tris (E, 2))``;
    ``edge_tris`` holds -1 where an edge has fewer triangles (a boundary edge), and the two
    lowest-numbered triangles of a non-manifold one.
    """
    return checked_edge_table(triangles)[:4]


def _side_direction(triangles, tri_edges, edge_verts):
    """(m, 3) bool: True where side k runs from the edge's lower to higher vertex."""
    return triangles == edge_verts[tri_edges, 0]


def orient_consistently(triangles, tri_edges, edge_verts, edge_tris, edge_count):
    """Flip triangles so that neighbours across every manifold edge agree.

    Works per connected patch: a breadth-first tree over the triangles, and
    the parity of flips along the tree path from the patch's root (pointer
    doubling, so no Python loop over triangles).  Within each patch the
    orientation of the majority of the area is kept, so a mostly correct file
    keeps its normals.  Returns ``(triangles, flipped (m,) bool,
    n_inconsistent_after)``; a non-orientable patch (a Möbius band) leaves
    some edges inconsistent, and they are counted.
    """
    m = len(triangles)
    if m == 0:
        return triangles, np.zeros(0, bool), 0
    forward = _side_direction(triangles, tri_edges, edge_verts)
    interior = np.nonzero(edge_count == 2)[0]
    t0, t1 = edge_tris[interior, 0], edge_tris[interior, 1]

    def side_forward(tris, edges):
        # which side of triangle `tris` is edge `edges`, and its direction
        k = np.argmax(tri_edges[tris] == edges[:, None], axis=1)
        return forward[tris, k]

    f0 = side_forward(t0, interior)
    f1 = side_forward(t1, interior)
    # Consistent neighbours traverse their shared edge in opposite directions.
    disagree = (f0 == f1).astype(np.int8)
    graph = sparse.coo_matrix((disagree + 1, (t0, t1)), shape=(m, m)).tocsr()
    graph = graph + graph.T
    n_comp, labels = csgraph.connected_components(graph, directed=False)

    # One breadth-first tree over all patches: a virtual root (index m) is
    # joined to the first triangle of every patch, so one scipy call suffices
    # however many patches there are.
    first = np.full(n_comp, m, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(m))
    link = sparse.coo_matrix((np.ones(n_comp), (np.full(n_comp, m), first)), shape=(m + 1, m + 1))
    big = sparse.bmat([[graph, None], [None, sparse.csr_matrix((1, 1))]]).tocsr() + link + link.T
    _, pred = csgraph.breadth_first_order(big, m, directed=False, return_predecessors=True)
    parent = pred[:m].astype(np.int64)
    parent[(parent == m) | (parent < 0)] = -1
    # Parity bit of the tree edge (t, parent[t]).
    has_parent = parent >= 0
    child = np.nonzero(has_parent)[0]
    g = graph.tocsr()
    bit = np.zeros(m, dtype=np.int8)
    if len(child):
        vals = np.asarray(g[child, parent[child]]).reshape(-1)
        bit[child] = (vals - 1).astype(np.int8)
    # Pointer doubling: parity of the path to the root.
    ptr = np.where(has_parent, parent, np.arange(m))
    parity = bit.copy()
    while True:
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            break
        parity ^= parity[ptr]
        ptr = nxt
    # parity[t] now XORs the bits along the path t -> root (root has 0).
    flip = parity.astype(bool)
    # Keep the orientation of the larger area of each patch.
    tri = triangles
    flipped_area = np.bincount(labels, weights=flip.astype(float), minlength=n_comp)
    total = np.bincount(labels, minlength=n_comp)
    invert_comp = flipped_area > total / 2.0
    flip = flip ^ invert_comp[labels]
    out = tri.copy()
    out[flip] = out[flip][:, ::-1]
    # Count what is still inconsistent (non-orientable patches).
    fwd_new = forward.copy()
    fwd_new[flip] = ~forward[flip]
    # Reversing corner order changes which side index holds which edge.
    new_tri_edges = tri_edges.copy()
    new_tri_edges[flip] = tri_edges[flip][:, [1, 0, 2]]
    fwd_after = _side_direction(out, new_tri_edges, edge_verts)
    k0 = np.argmax(new_tri_edges[t0] == interior[:, None], axis=1)
    k1 = np.argmax(new_tri_edges[t1] == interior[:, None], axis=1)
    bad = int(np.count_nonzero(fwd_after[t0, k0] == fwd_after[t1, k1]))
    return out, flip, bad


def build_topology(mesh: TriMesh, weld_tolerance: Optional[float] = None) -> "Topology":
    """Clean a raw mesh and build its edge table.

    Parameters
    ----------
    mesh : TriMesh, as read (STL repeats every vertex); vertices in mm
    weld_tolerance : float or None, mm
        ``None`` means 1e-9 of the bounding-box diagonal.

    Returns
    -------
    Topology
        The welded mesh with its edges, boundary edges and a cleaning report.

    Raises
    ------
    TopologyError
        No triangles, indices out of range, or no triangle left after cleaning.
    """
    verts = mesh.vertices
    tris = mesh.triangles
    report = {"input_vertices": int(len(verts)), "input_triangles": int(len(tris))}
    if len(tris) == 0:
        raise TopologyError("%s: the mesh has no triangles" % (mesh.source or "mesh"))
    if tris.min() < 0 or tris.max() >= len(verts):
        raise TopologyError("%s: a triangle refers to a vertex that does not exist"
                            % (mesh.source or "mesh"))
    # Weld only the vertices that triangles use.
    used = np.flatnonzero(np.bincount(tris.reshape(-1), minlength=len(verts)))  # sorted
    sub, tol = _to_weld(verts, used, weld_tolerance)
    unique, index = weld_vertices(sub, tol)
    vertex_map = np.full(len(verts), -1, dtype=np.int64)
    vertex_map[used] = index
    tris = vertex_map[tris]
    # Degenerate: two corners welded together.  Zero-area triangles with three
    # distinct corners are kept: removing them would cut the edge adjacency.
    degenerate = np.any(tris == np.roll(tris, 1, axis=1), axis=1)
    keep = np.arange(len(tris))
    if degenerate.any():
        keep = np.flatnonzero(~degenerate)
        tris = tris[keep]
    if len(tris) == 0:
        raise TopologyError("%s: every triangle is degenerate" % (mesh.source or "mesh"))
    # compacted first (a duplicate's twin keeps its vertices: the numbering stays)
    tris, unique, vertex_map = _in_first_use_order(*_compact(tris, unique, vertex_map))
    table = checked_edge_table(tris)
    # Duplicate triangles (same three vertices) would make non-manifold edges.
    n_dup = 0
    if _may_have_duplicates(tris, table):
        first_idx = _first_of_each_triangle(tris, len(unique))
        n_dup = len(tris) - len(first_idx)
        if n_dup:
            tris = tris[first_idx]
            keep = keep[first_idx]
            table = checked_edge_table(tris)
    report["degenerate_triangles"] = int(np.count_nonzero(degenerate))
    report["duplicate_triangles"] = int(n_dup)
    tri_edges, edge_verts, edge_count, edge_tris, n_inconsistent_before = table
    flipped, n_bad = np.zeros(len(tris), dtype=bool), 0
    if n_inconsistent_before:            # a consistent mesh (most files) is left as it is
        tris2, flipped, n_bad = orient_consistently(tris, tri_edges, edge_verts, edge_tris,
                                                    edge_count)
    if np.any(flipped):
        tris = tris2
        tri_edges, edge_verts, edge_count, edge_tris = edge_table(tris)
    face_ids = mesh.face_ids[keep] if mesh.face_ids is not None else None
    clean = TriMesh(unique, tris, face_ids=face_ids, source=mesh.source, meta=dict(mesh.meta))
    report.update({
        "vertices": int(len(unique)),
        "triangles": int(len(tris)),
        "edges": int(len(edge_verts)),
        "boundary_edges": int(np.count_nonzero(edge_count == 1)),
        "nonmanifold_edges": int(np.count_nonzero(edge_count > 2)),
        "inconsistent_edges_found": int(n_inconsistent_before),
        "triangles_flipped": int(np.count_nonzero(flipped)),
        "inconsistent_edges_left": int(n_bad),
        "weld_tolerance_mm": tol,
    })
    return Topology(clean, tri_edges, edge_verts, edge_tris, edge_count, vertex_map, keep, report)


def _compact(tris, unique, vertex_map):
    """Drop the vertices no triangle uses, unless every vertex is used (a clean mesh):
    ``(tris (m, 3), unique (u, 3), vertex_map (n_input,))`` renumbered."""
    if np.all(np.bincount(tris.reshape(-1), minlength=len(unique))):
        return tris, unique, vertex_map
    used, tris_c = np.unique(tris, return_inverse=True)
    remap = np.full(len(used) and (int(used.max()) + 1), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    # an input vertex whose welded vertex was dropped maps to -1 (it was clipped onto the
    # last kept vertex when it lay past every used one)
    known = (vertex_map >= 0) & (vertex_map < len(remap))
    vertex_map = np.where(known, remap[np.where(known, vertex_map, 0)], -1)
    return tris_c.reshape(-1, 3).astype(np.int64), unique[used], vertex_map


def _to_weld(verts, used, weld_tolerance):
    """(the used vertices (u, 3), the weld tolerance mm: ``weld_tolerance``, or None for
    :data:`RELATIVE_EPS` of their bounding box's diagonal)."""
    sub = verts if len(used) == len(verts) else verts[used]     # an STL uses every vertex
    if weld_tolerance is not None:
        return sub, float(weld_tolerance)
    # column by column: numpy's reduction along axis 0 of (n, 3) is several times slower
    diag = float(np.linalg.norm([np.ptp(sub[:, c]) for c in range(3)])) if len(used) else 0.0
    return sub, diag * RELATIVE_EPS


def _in_first_use_order(tris, unique, vertex_map):
    """The welded vertices renumbered in the order the triangles first use them: the weld
    numbers them by their coordinates (sorted by x), which scatters a triangle's corners and
    a march front's vertices over the whole array; in the triangles' order they stay near
    each other, and every later pass reads them from cache (467 k triangles: the default
    call 3.6 -> 3.1 s, slicing-chain 0.64 -> 0.57 s, measured once, not in make bench).
    The same mesh: ``(tris (m, 3), unique (u, 3), vertex_map (n_input,))`` renumbered; every
    vertex is used (after :func:`_compact`)."""
    flat = tris.reshape(-1)
    if _nb is not None:
        new = _first_use(flat, len(unique))
    else:
        first = np.full(len(unique), len(flat), dtype=np.int64)
        np.minimum.at(first, flat, np.arange(len(flat), dtype=np.int64))
        new = np.empty(len(unique), dtype=np.int64)
        new[np.argsort(first, kind="stable")] = np.arange(len(unique), dtype=np.int64)
    old = np.empty(len(unique), dtype=np.int64)
    old[new] = np.arange(len(unique), dtype=np.int64)
    vertex_map = np.where(vertex_map >= 0, new[np.maximum(vertex_map, 0)], -1)
    return new[tris], unique[old], vertex_map


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _first_use(flat, n):
        """(n,) int64: each vertex's rank among the vertices by first use in ``flat``."""
        new = np.full(n, -1, np.int64)
        rank = 0
        for v in flat:
            if new[v] < 0:
                new[v] = rank
                rank += 1
        return new


def _may_have_duplicates(tris, table):
    """False when no two triangles of ``tris`` (m, 3) have the same three vertices, from
    their :func:`checked_edge_table`: twins share each edge, so it has three triangles or
    more, or exactly the two of them, whose third vertices (their index sums minus the
    edge's) are then equal."""
    count, edge_tris = table[2], table[3]
    if np.any(count > 2):
        return True
    two = count == 2
    total = tris.sum(axis=1)
    return bool(np.any(total[edge_tris[two, 0]] == total[edge_tris[two, 1]]))


def _first_of_each_triangle(tris, n_vertices):
    """Indices (ascending) of the first of each set of triangles with the same three
    vertices: one int64 key a triangle and one stable sort (three-column rows when the key
    would not fit)."""
    key = np.sort(tris, axis=1)
    n = max(int(n_vertices), 1)
    if n ** 3 < 2 ** 62:
        key = (key[:, 0] * n + key[:, 1]) * n + key[:, 2]
        order = np.argsort(key, kind="stable")
    else:
        order = np.lexsort(key.T[::-1])           # stable too
    starts = _run_starts(key[order])
    if starts.all():                              # no duplicate (most files)
        return np.arange(len(tris))
    return np.sort(order[starts])

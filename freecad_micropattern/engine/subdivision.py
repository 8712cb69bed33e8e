"""Splitting a mesh's long edges, so a field sampled at its vertices can vary inside a face.

A CAD tessellation meshes a plane as two triangles.  A distance field known
only at their corners is linear inside each one, so rows of a surface
distance miss a face whose corners are equidistant from the seed (the top of
a box seen from its sides).  Splitting the planar faces' edges longer than a
length ``L`` (at their midpoints, on the triangle itself: the surface does
not move) lets the field vary there; the pattern found on the finer mesh is
mapped back to the original triangles (``barycentric``).  Curved faces'
slivers (a fillet's strip of triangles as long as the face) are not bisected:
that makes fans of ever thinner ones (a fillet of 64 triangles became 46 656)
on which the distance converges slowly; :func:`split_slivers` cuts their long
sides into equal pieces and each sliver into a strip of short triangles.
"""

import numpy as np

from .compiled import in_threads, nb as _nb
from .mesh import TriMesh
from .tolerances import RELATIVE_EPS
from .topology import build_edges


def _split_round(verts, tris, parent, drive, max_edge):
    """One round of bisections among ``tris`` (k, 3): ``(vertices, kept (k,) bool, new
    triangles, their parents, their drive flags)``, or None when no driving triangle has an
    edge longer than ``max_edge``.  ``kept`` marks the triangles left whole; the new ones
    replace the others, in the order of the triangles they were cut from.

    The edges split are terminal edges of longest-edge propagation (Rivara's LEPP) among
    the driving triangles (``drive`` (k,) bool): longer than ``max_edge`` and the longest
    side of every driving triangle next to them (ties broken by edge id, the same on both
    sides).  A driving triangle so has at most its longest side split and is halved through
    the opposite corner (a sliver is halved along its length, never cut thinner); a
    triangle next to it that does not drive is cut along the one, two or three of its sides
    that were split, so neighbours share the new vertices and the mesh stays conforming.

    ``tris`` may be part of a mesh: the round is the same on the whole mesh as long as it
    holds every triangle with a side longer than ``max_edge`` (only those can have a side
    split or decide whether one is; edge ids, ordered by their vertices, rank a subset's
    edges as the whole mesh ranks them, and its longest edge is among them).
    """
    n = len(verts)
    tri_edges, edge_verts, _ = build_edges(tris)
    length = np.linalg.norm(verts[edge_verts[:, 0]] - verts[edge_verts[:, 1]], axis=1)
    n_edges = len(length)
    rank = np.empty(n_edges, dtype=np.int64)
    # ties by edge id; lengths equal but for rounding tie too (quantised to 1e-9 of the
    # longest), so that their order does not hang on the last bits of the coordinates
    quantum = RELATIVE_EPS * float(length.max()) if n_edges else 1.0
    rank[np.argsort(np.round(length / quantum) if quantum > 0 else length,
                    kind="stable")] = np.arange(n_edges)
    longest = tri_edges[np.arange(len(tris)), np.argmax(rank[tri_edges], axis=1)]
    driving = np.bincount(tri_edges[drive].reshape(-1), minlength=n_edges)
    terminal = ((driving > 0) & (np.bincount(longest[drive], minlength=n_edges) == driving)
                & (length > max_edge * (1.0 + RELATIVE_EPS)))
    if not terminal.any():
        return None
    mid = np.full(n_edges, -1, dtype=np.int64)
    mid[terminal] = n + np.arange(np.count_nonzero(terminal))
    all_verts = np.concatenate([verts, 0.5 * (verts[edge_verts[terminal, 0]]
                                              + verts[edge_verts[terminal, 1]])])
    split = terminal[tri_edges]                                    # (m, 3)
    count = split.sum(axis=1)
    # turn each triangle so its split sides are in a canonical place (the turn keeps the
    # winding): one split: side 0 (a-b); two: sides 0 and 2 (side 1, b-c, whole)
    shift = np.zeros(len(tris), dtype=np.int64)
    shift[count == 1] = np.argmax(split[count == 1], axis=1)
    shift[count == 2] = (np.argmin(split[count == 2], axis=1) - 1) % 3
    cols = (np.arange(3)[None, :] + shift[:, None]) % 3
    t = np.take_along_axis(tris, cols, axis=1)
    m = mid[np.take_along_axis(tri_edges, cols, axis=1)]           # midpoint of side k, or -1
    a, b, c, m01, m12, m20 = t[:, 0], t[:, 1], t[:, 2], m[:, 0], m[:, 1], m[:, 2]
    pieces = [(count == 1, [np.stack([a, m01, c], 1), np.stack([m01, b, c], 1)])]
    # two sides: the corner at a, then the quad m01-b-c-m20 along its shorter diagonal
    via_c = (np.linalg.norm(all_verts[np.maximum(m01, 0)] - all_verts[c], axis=1)
             <= np.linalg.norm(all_verts[b] - all_verts[np.maximum(m20, 0)], axis=1))[:, None]
    pieces.append((count == 2, [np.stack([a, m01, m20], 1),
                                np.where(via_c, np.stack([m01, b, c], 1),
                                         np.stack([m01, b, m20], 1)),
                                np.where(via_c, np.stack([m01, c, m20], 1),
                                         np.stack([b, c, m20], 1))]))
    pieces.append((count == 3, [np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                                np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)]))
    out, owner, drives = [], [], []
    for which, made in pieces:
        for tri in made:
            out.append(tri[which])
            owner.append(parent[which])
            drives.append(drive[which])
    return (all_verts, count == 0, np.concatenate(out), np.concatenate(owner),
            np.concatenate(drives))


def _bent(mesh, groups, n_groups, angle):
    """(n_groups,) bool: the groups ((m,) int64 per triangle) whose facets do not all share
    one normal within ``angle`` rad (zero-area facets ignored)."""
    normals = mesh.facet_normals()
    ok = np.linalg.norm(normals, axis=1) > 0
    total = np.zeros((n_groups, 3))
    np.add.at(total, groups[ok], normals[ok])
    mean = total / np.maximum(np.linalg.norm(total, axis=1), 1e-300)[:, None]
    cos = np.einsum("ij,ij->i", normals, mean[groups])
    return np.bincount(groups[ok & (cos < np.cos(angle))], minlength=n_groups) > 0


def planar_faces(mesh, angle=1e-6):
    """(m,) bool: the triangles of CAD faces (``face_ids``) whose facets all share one normal
    (within ``angle`` rad): planes, the faces a CAD tessellation meshes with the fewest and
    largest triangles.  All False without face ids."""
    if mesh.face_ids is None or mesh.n_triangles == 0:
        return np.zeros(mesh.n_triangles, dtype=bool)
    fid = mesh.face_ids
    return ~_bent(mesh, fid, int(fid.max()) + 1, angle)[fid]


#: Facets :func:`_surely_bent` looks at.
BENT_PROBES = 64


def _surely_bent(mesh, angle):
    """True when a few facets spread evenly through the mesh already differ by more than
    2 ``angle`` (+ 1e-6 rad for rounding): then some facet is more than ``angle`` from the
    mean normal, and :func:`_bent` would say so after averaging every facet normal (0.23 s
    for 467 k triangles before the facet normals were compiled and kept, ~0.07 s after;
    this answers a curved mesh at once).  False: look at them all."""
    pick = np.unique(np.linspace(0, mesh.n_triangles - 1, BENT_PROBES).astype(np.int64))
    n = mesh.facet_normals()[pick]                  # made once per mesh, _bent reads them too
    n = n[np.linalg.norm(n, axis=1) > 0]
    return len(n) >= 2 and bool(np.any(n @ n[0] < np.cos(2.0 * angle + 1e-6)))


def plane_normal(mesh, angle=1e-6):
    """(3,) unit normal of a mesh whose facets all share it within ``angle`` rad (one plane,
    or parallel ones), else None.  Needs a consistently oriented mesh (a Topology's)."""
    if mesh.n_triangles == 0 or _surely_bent(mesh, angle) or \
            _bent(mesh, np.zeros(mesh.n_triangles, np.int64), 1, angle)[0]:
        return None
    total = mesh.facet_normals().sum(axis=0)
    length = np.linalg.norm(total)
    return total / length if length > 0 else None


def split_long_edges(mesh, max_edge, max_triangles, drive=None):
    """The mesh with the long edges of the ``drive`` (m,) bool triangles split (all
    triangles when None), and each new triangle's parent.

    Rounds of longest-edge bisection (:func:`_split_round`) until no driving triangle has
    an edge longer than ``max_edge`` (mm), or until the next round would pass
    ``max_triangles`` (then some edges stay longer: the cost stays bounded).  Every new
    vertex lies on its parent triangle: the surface does not move.

    Returns
    -------
    (TriMesh, parent (m',) int64, rounds int)
        ``face_ids`` follow the parents; ``parent[i]`` is the input triangle that new
        triangle ``i`` lies in.
    """
    return _bisect(mesh, max_edge, max_triangles, drive)


def _long_sides(verts, tris, max_edge):
    """(k,) bool: the triangles (k, 3) with a side longer than ``max_edge`` (mm); a few more
    than :func:`_split_round` would split (it splits past ``max_edge`` (1 + 1e-9)), never
    fewer, whatever the last bit of a length."""
    return side_lengths(TriMesh(verts, tris)).max(axis=1, initial=0.0) > max_edge


def _bisect(mesh, max_edge, max_triangles, drive=None, whole=False):
    """:func:`split_long_edges`.  Each round looks only at the triangles with a side still
    longer than ``max_edge`` (the new ones among those of the last round): the same
    triangles in the same order as rounds over the whole mesh (``whole``, for the tests),
    whose late rounds, splitting a few edges along a long propagation path, cost as much
    as the first (a loft's two planar fans: 78 rounds over 100 k triangles took 4.4 s of its
    12 s CLI run, and 1.0 s looking at the long triangles only; measured once each, beside
    the test suite)."""
    verts, tris = mesh.vertices, mesh.triangles
    parent = np.arange(len(tris), dtype=np.int64)
    drive = np.ones(len(tris), dtype=bool) if drive is None else np.asarray(drive, bool)
    look = np.ones(len(tris), bool) if whole else _long_sides(verts, tris, max_edge)
    rounds = 0
    while len(tris) < max_triangles and look.any():
        at = np.flatnonzero(look)
        step = _split_round(verts, tris[at], parent[at], drive[at], max_edge)
        if step is None:
            break
        kept, new_tris, new_parent, new_drive = step[1:]
        if len(tris) - len(at) + np.count_nonzero(kept) + len(new_tris) > max_triangles:
            break
        verts = step[0]
        whole_ones = np.ones(len(tris), bool)
        whole_ones[at[~kept]] = False
        tris = np.concatenate([tris[whole_ones], new_tris])
        parent = np.concatenate([parent[whole_ones], new_parent])
        drive = np.concatenate([drive[whole_ones], new_drive])
        look = np.concatenate([look[whole_ones], np.ones(len(new_tris), bool) if whole
                               else _long_sides(verts, new_tris, max_edge)])
        rounds += 1
    face_ids = None if mesh.face_ids is None else mesh.face_ids[parent]
    return (TriMesh(verts, tris, face_ids=face_ids, source=mesh.source, meta=dict(mesh.meta)),
            parent, rounds)


def side_lengths(mesh):
    """(m, 3) float64 mm, the length of each triangle's sides (side k from corner k to
    corner k + 1); by one compiled pass where numba imports (the same numbers)."""
    if mesh.compiled_reads():
        out = np.empty((mesh.n_triangles, 3))
        _side_lengths(np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                      np.ascontiguousarray(mesh.triangles, dtype=np.int64), out)
        return out
    c = mesh.vertices[mesh.triangles]
    return np.linalg.norm(c[:, [1, 2, 0]] - c, axis=2)


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _side_lengths(verts, tris, out):
        """:func:`side_lengths`' numpy expression, operation for operation."""
        for t in range(tris.shape[0]):
            for k in range(3):
                a, b = tris[t, k], tris[t, (k + 1) % 3]
                x = verts[b, 0] - verts[a, 0]
                y = verts[b, 1] - verts[a, 1]
                z = verts[b, 2] - verts[a, 2]
                out[t, k] = np.sqrt(x * x + y * y + z * z)


def barycentric_on(mesh, points, tri):
    """(N, 3) float64 barycentric coordinates of ``points`` (N, 3) mm in the triangles ``tri``
    (N,) int64 of ``mesh`` (:class:`TriMesh`): :func:`barycentric`, compiled (one pass, in
    threads, without the (N, 3, 3) table of corners; to rounding, see the kernel) where numba
    imports."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(tri, dtype=np.int64).reshape(-1)
    if not mesh.compiled_reads(tri):
        return barycentric(points, mesh.vertices[mesh.triangles[tri]])
    out = np.empty((len(points), 3))
    verts = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    tris = np.ascontiguousarray(mesh.triangles, dtype=np.int64)
    points = np.ascontiguousarray(points)
    in_threads(lambda a, b: _barycentric_kernel(points, verts, tris, tri, out, a, b),
               len(points), BARYCENTRIC_PARALLEL_FROM)
    return out


#: Points from which :func:`barycentric_on` splits its work between threads.
BARYCENTRIC_PARALLEL_FROM = 200_000


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _barycentric_kernel(points, verts, tris, tri, out, start, stop):
        """Rows start..stop of :func:`barycentric_on`: :func:`barycentric`'s formulas, its
        three-term dot products summed in plain order (numpy's einsum sums them (x0 + x2) +
        x1 here), so within 2e-12 of it on the tested meshes, not to the bit."""
        for i in range(start, stop):
            t = tri[i]
            a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
            e1x, e1y, e1z = verts[b, 0] - verts[a, 0], verts[b, 1] - verts[a, 1], \
                verts[b, 2] - verts[a, 2]
            e2x, e2y, e2z = verts[c, 0] - verts[a, 0], verts[c, 1] - verts[a, 1], \
                verts[c, 2] - verts[a, 2]
            wx, wy, wz = points[i, 0] - verts[a, 0], points[i, 1] - verts[a, 1], \
                points[i, 2] - verts[a, 2]
            d11 = e1x * e1x + e1y * e1y + e1z * e1z
            d12 = e1x * e2x + e1y * e2y + e1z * e2z
            d22 = e2x * e2x + e2y * e2y + e2z * e2z
            w1 = wx * e1x + wy * e1y + wz * e1z
            w2 = wx * e2x + wy * e2y + wz * e2z
            det = d11 * d22 - d12 * d12
            if det > 0:
                u = (d22 * w1 - d12 * w2) / det
                v = (d11 * w2 - d12 * w1) / det
            else:
                u = v = 1.0 / 3.0
            l0 = min(max(1.0 - u - v, 0.0), 1.0)
            l1 = min(max(u, 0.0), 1.0)
            l2 = min(max(v, 0.0), 1.0)
            total = l0 + l1 + l2
            out[i, 0], out[i, 1], out[i, 2] = l0 / total, l1 / total, l2 / total


def barycentric(points, corners):
    """(N, 3) float64 barycentric coordinates of ``points`` (N, 3) in triangles ``corners``
    (N, 3, 3), in each triangle's plane (least squares for points off it)."""
    e1 = corners[:, 1] - corners[:, 0]
    e2 = corners[:, 2] - corners[:, 0]
    w = points - corners[:, 0]
    d11 = np.einsum("ij,ij->i", e1, e1)
    d12 = np.einsum("ij,ij->i", e1, e2)
    d22 = np.einsum("ij,ij->i", e2, e2)
    w1 = np.einsum("ij,ij->i", w, e1)
    w2 = np.einsum("ij,ij->i", w, e2)
    det = d11 * d22 - d12 * d12
    safe = np.where(det > 0, det, 1.0)
    u = np.where(det > 0, (d22 * w1 - d12 * w2) / safe, 1.0 / 3.0)
    v = np.where(det > 0, (d11 * w2 - d12 * w1) / safe, 1.0 / 3.0)
    out = np.stack([1.0 - u - v, u, v], axis=1)
    return np.clip(out, 0.0, 1.0) / np.clip(out, 0.0, 1.0).sum(axis=1, keepdims=True)


def _zipper(side_ab, side_ac, base):
    """Triangles (list of (3,) vertex ids) filling a triangle A-B-C from the vertex lists of
    its sides A..B and A..C (both starting at A) and its base B..C: a strip advancing on the
    side that is behind by parameter (a fan when one side is whole), the last triangle (the
    one on B-C) fanned over the base's points.  The winding is that of (A, B, C)."""
    n, k = len(side_ab) - 1, len(side_ac) - 1
    out = [(side_ab[0], side_ab[1], side_ac[1])]
    i = j = 1
    while i < n or j < k:
        if j == k or (i < n and (i + 1) * k <= (j + 1) * n):
            out.append((side_ab[i], side_ab[i + 1], side_ac[j]))
            i += 1
        else:
            out.append((side_ab[i], side_ac[j + 1], side_ac[j]))
            j += 1
    if len(base) > 2:
        last = out.pop()
        apex = [v for v in last if v != base[0] and v != base[-1]][0]
        out += [(apex, base[t], base[t + 1]) for t in range(len(base) - 1)]
    return out


def split_slivers(mesh, max_edge, drive):
    """The mesh with its driving slivers cut into pieces no longer than ``max_edge`` mm.

    A CAD tessellation of a fillet or a cylinder is a strip of triangles as long as the face
    and a facet wide; longest-edge bisection halves them into fans of ever thinner ones (a
    fillet's 64 became 46 656).  Here every edge of a driving triangle (``drive`` (m,)
    bool) longer than ``max_edge`` is cut into equal pieces (neighbours share them: the mesh
    stays conforming), and each triangle with a cut side becomes a strip between the two sides
    that meet opposite its shortest one (:func:`_zipper`): on a sliver, pieces about
    ``max_edge`` long and as wide as the facet.  New vertices lie on the triangles: the
    surface does not move.

    Returns ``(TriMesh, parent (m',) int64)``, or None when nothing is cut.
    """
    verts, tris = mesh.vertices, mesh.triangles
    drive = np.asarray(drive, dtype=bool)
    tri_edges, edge_verts, _ = build_edges(tris)
    length = np.linalg.norm(verts[edge_verts[:, 1]] - verts[edge_verts[:, 0]], axis=1)
    touched = np.zeros(len(length), dtype=bool)
    touched[tri_edges[drive].reshape(-1)] = True
    # a side of exactly k pieces stays k pieces whatever its last bits (a 10 mm edge at 1 mm
    # made 10 or 11 by how the part was placed, and the pattern differed in its last digits)
    count = np.where(touched, np.maximum(1, np.ceil(length / max_edge * (1.0 - RELATIVE_EPS))),
                     1).astype(np.int64)
    if (count == 1).all():
        return None
    extra = count - 1
    first = len(verts) + np.concatenate([[0], np.cumsum(extra)[:-1]])
    owner = np.repeat(np.arange(len(count)), extra)
    step = np.arange(len(owner)) - np.repeat(first - len(verts), extra) + 1
    t = (step / count[owner])[:, None]
    ends = verts[edge_verts[owner]]
    new_verts = np.concatenate([verts, ends[:, 0] + t * (ends[:, 1] - ends[:, 0])])

    cut = np.flatnonzero((count[tri_edges] > 1).any(axis=1))
    keep = np.ones(len(tris), dtype=bool)
    keep[cut] = False
    if _nb is not None:
        # the strips by a compiled loop (the same triangles in the same order; the glass'
        # refined copy at 0.1 mm 0.80 -> 0.60 s, measured once, not in make bench)
        made, parent = _strips(cut, np.asarray(tris, np.int64), np.asarray(tri_edges, np.int64),
                               np.asarray(edge_verts, np.int64), length,
                               first.astype(np.int64), extra.astype(np.int64))
    else:
        made, parent = _strips_python(cut, tris, tri_edges, edge_verts, length, first, extra)
    tris_out = np.concatenate([tris[keep], made])
    parent_out = np.concatenate([np.flatnonzero(keep), parent])
    face_ids = None if mesh.face_ids is None else mesh.face_ids[parent_out]
    return (TriMesh(new_verts, tris_out, face_ids=face_ids, source=mesh.source,
                    meta=dict(mesh.meta)), parent_out)


def _strips_python(cut, tris, tri_edges, edge_verts, length, first, extra):
    """((k, 3) int64 triangles, (k,) int64 parents): every cut triangle as :func:`_zipper`'s
    strip between the two sides opposite its shortest one."""
    def side(e, start):
        inner = list(range(first[e], first[e] + extra[e]))
        a, b = int(edge_verts[e, 0]), int(edge_verts[e, 1])
        chain = [a] + inner + [b]
        return chain if start == a else chain[::-1]

    out, parent = [], []
    for ti in cut.tolist():
        c = [int(v) for v in tris[ti]]
        e = tri_edges[ti]
        s = int(np.argmin(length[e]))                 # shortest side: corners s, s+1
        a, b = c[(s + 2) % 3], c[s]
        ab, ac, bc = side(e[(s + 2) % 3], a), side(e[(s + 1) % 3], a), side(e[s], b)
        made = _zipper(ab, ac, bc)
        out += made
        parent += [ti] * len(made)
    return np.array(out, dtype=np.int64).reshape(-1, 3), np.array(parent, dtype=np.int64)


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _on_side(e, forward, i, edge_verts, first, extra):
        """Vertex i of edge e's chain (its ends and the pieces' points between), from its
        first end (forward) or its second."""
        n = extra[e] + 1
        if not forward:
            i = n - i
        if i == 0:
            return edge_verts[e, 0]
        if i == n:
            return edge_verts[e, 1]
        return first[e] + i - 1

    @_nb.njit(cache=True, nogil=True)
    def _strips(cut, tris, tri_edges, edge_verts, length, first, extra):
        """:func:`_strips_python` compiled: the same triangles in the same order."""
        total = 0
        for ti in cut:
            e = tri_edges[ti]
            s = np.argmin(length[e])
            n, k, m = extra[e[(s + 2) % 3]] + 1, extra[e[(s + 1) % 3]] + 1, extra[e[s]] + 1
            total += n + k - 1 + (m - 1 if m > 1 else 0)
        out = np.empty((total, 3), np.int64)
        parent = np.empty(total, np.int64)
        at = 0
        for ti in cut:
            e = tri_edges[ti]
            s = np.argmin(length[e])
            a, b = tris[ti, (s + 2) % 3], tris[ti, s]
            eab, eac, ebc = e[(s + 2) % 3], e[(s + 1) % 3], e[s]
            fab, fac, fbc = edge_verts[eab, 0] == a, edge_verts[eac, 0] == a, \
                edge_verts[ebc, 0] == b
            n, k, m = extra[eab] + 1, extra[eac] + 1, extra[ebc] + 1
            start = at
            out[at, 0] = _on_side(eab, fab, 0, edge_verts, first, extra)
            out[at, 1] = _on_side(eab, fab, 1, edge_verts, first, extra)
            out[at, 2] = _on_side(eac, fac, 1, edge_verts, first, extra)
            at += 1
            i = j = 1
            while i < n or j < k:
                if j == k or (i < n and (i + 1) * k <= (j + 1) * n):
                    out[at, 0] = _on_side(eab, fab, i, edge_verts, first, extra)
                    out[at, 1] = _on_side(eab, fab, i + 1, edge_verts, first, extra)
                    out[at, 2] = _on_side(eac, fac, j, edge_verts, first, extra)
                    i += 1
                else:
                    out[at, 0] = _on_side(eab, fab, i, edge_verts, first, extra)
                    out[at, 1] = _on_side(eac, fac, j + 1, edge_verts, first, extra)
                    out[at, 2] = _on_side(eac, fac, j, edge_verts, first, extra)
                    j += 1
                at += 1
            if m > 1:                           # the last triangle fanned over the base
                at -= 1
                b0 = _on_side(ebc, fbc, 0, edge_verts, first, extra)
                b1 = _on_side(ebc, fbc, m, edge_verts, first, extra)
                apex = out[at, 0]
                for c in range(3):
                    if out[at, c] != b0 and out[at, c] != b1:
                        apex = out[at, c]
                        break
                for t in range(m):
                    out[at, 0] = apex
                    out[at, 1] = _on_side(ebc, fbc, t, edge_verts, first, extra)
                    out[at, 2] = _on_side(ebc, fbc, t + 1, edge_verts, first, extra)
                    at += 1
            parent[start:at] = ti
        return out, parent


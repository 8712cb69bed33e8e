"""Surface normals at pattern points.

``facet``: the normal of the triangle the point lies in (the thesis' choice;
it jumps at every triangle edge).  ``smooth``: angle-weighted vertex normals
interpolated with the point's barycentric coordinates, so the normal varies
continuously and agrees on both sides of an edge.  Both follow the mesh
winding (made consistent by ``topology``); ``invert`` flips them.
"""

import numpy as np

from .compiled import in_threads
from .compiled import nb as _nb
from .tolerances import DIVISION_GUARD

#: Rows (nodes, points) from which :func:`normals_on_segments` splits its work between the
#: cores.
SPLIT_FROM = 200_000


def vertex_normals(mesh):
    """(n, 3) float64 unit vertex normals, weighted by the corner angles.

    Angle weights (Thürmer & Wüthrich) make the result independent of how a
    fan of triangles is split, so a regular grid's boundary vertices and
    vertices with unequal fans still get the true normal of a smooth surface;
    area weights would tilt them toward the side with more triangles.
    """
    if _nb is not None and mesh.n_triangles:
        # the same numbers by compiled loops round numpy's arccos, with the mesh's facet
        # normals (made once per mesh; 0.10-0.12 -> 0.08 s at 467 k triangles, measured
        # once, not in make bench)
        tris = np.ascontiguousarray(mesh.triangles, dtype=np.int64)
        vt = np.ascontiguousarray(mesh.vertices.T, dtype=np.float64)
        cosang = _corner_cosines(vt, tris, DIVISION_GUARD)
        facet = np.ascontiguousarray(mesh.facet_normals().T)
        weight = np.arccos(np.clip(cosang, -1.0, 1.0))
        return _unit_rows(_weighted_sums(tris, weight, facet, mesh.n_vertices)).T.copy()
    return _vertex_normals_numpy(mesh)


def _vertex_normals_numpy(mesh):
    """:func:`vertex_normals` by numpy alone."""
    # coordinates as rows (3, m): every array below is contiguous (0.14 s instead of
    # 0.18 s at 467 k triangles, measured once on numpy 1.24, not in make bench)
    corner = [np.ascontiguousarray(mesh.triangles[:, k]) for k in range(3)]
    vt = np.ascontiguousarray(mesh.vertices.T)
    p = [vt.take(c, axis=1) for c in corner]
    side = (p[1] - p[0], p[2] - p[1], p[0] - p[2])     # side k runs from corner k to k + 1
    length = [_row_norm(s) for s in side]
    facet = _unit_rows(_cross_rows(side[0], p[2] - p[0]))
    n = mesh.n_vertices
    acc = np.zeros((3, n))
    for k in range(3):
        # corner k's angle: between side k and side k + 2 reversed
        e1, e2 = side[k], side[(k + 2) % 3]
        cosang = -(e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / np.maximum(
            length[k] * length[(k + 2) % 3], DIVISION_GUARD)
        w = np.arccos(np.clip(cosang, -1.0, 1.0))
        for j in range(3):
            acc[j] += np.bincount(corner[k], weights=w * facet[j], minlength=n)
    return _unit_rows(acc).T.copy()


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _corner_cosines(vt, tris, guard):
        """(3, m) cosines of the corner angles (the arccos of which are the weights):
        :func:`_vertex_normals_numpy`'s arithmetic, operation for operation (vt: (3, n)
        coordinates as rows)."""
        m = tris.shape[0]
        cosang = np.empty((3, m))
        p = np.empty((3, 3))
        side = np.empty((3, 3))
        length = np.empty(3)
        for t in range(m):
            for k in range(3):
                for j in range(3):
                    p[k, j] = vt[j, tris[t, k]]
            for k in range(3):
                for j in range(3):
                    side[k, j] = p[(k + 1) % 3, j] - p[k, j]
                length[k] = np.sqrt(side[k, 0] * side[k, 0] + side[k, 1] * side[k, 1]
                                    + side[k, 2] * side[k, 2])
            for k in range(3):
                q = (k + 2) % 3
                dot = side[k, 0] * side[q, 0] + side[k, 1] * side[q, 1] + side[k, 2] * side[q, 2]
                den = length[k] * length[q]
                if not den >= guard and den == den:  # np.maximum: NaN wins
                    den = guard
                cosang[k, t] = -dot / den
        return cosang

    @_nb.njit(cache=True, nogil=True)
    def _smooth_kernel(tris, vn, facet, tri, bary, sign, out, start, stop):
        """Rows start..stop of :func:`_smooth_compiled`, times ``sign`` (+1 or -1)."""
        for i in range(start, stop):
            t = tri[i]
            a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
            wa, wb, wc = bary[i, 0], bary[i, 1], bary[i, 2]
            x = wa * vn[a, 0] + wb * vn[b, 0] + wc * vn[c, 0]
            y = wa * vn[a, 1] + wb * vn[b, 1] + wc * vn[c, 1]
            z = wa * vn[a, 2] + wb * vn[b, 2] + wc * vn[c, 2]
            length = np.sqrt(x * x + y * y + z * z)
            if length > 0:                      # NaN is not: the facet's normal, as numpy's
                out[i, 0], out[i, 1], out[i, 2] = sign * (x / length), sign * (y / length), \
                    sign * (z / length)
            else:
                out[i, 0], out[i, 1], out[i, 2] = sign * facet[t, 0], sign * facet[t, 1], \
                    sign * facet[t, 2]

    @_nb.njit(cache=True, nogil=True)
    def _weighted_sums(tris, weight, facet, n):
        """(3, n) sums at each vertex of its corners' weight times facet normal, in
        ``np.bincount``'s order: corner 0 of every triangle, then 1, then 2."""
        acc = np.zeros((3, n))
        part = np.empty((3, n))
        for k in range(3):
            part[:] = 0.0
            for t in range(tris.shape[0]):
                v = tris[t, k]
                w = weight[k, t]
                for j in range(3):
                    part[j, v] += w * facet[j, t]
            acc += part
        return acc


def _row_norm(v):
    """(n,) lengths of the columns of v (3, n)."""
    return np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _cross_rows(a, b):
    """(3, n) cross products of the columns of a and b (3, n)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _unit_rows(v):
    """(3, n) columns of v scaled to unit length; zero columns stay zero."""
    length = _row_norm(v)
    ok = length > 0
    out = v / np.where(ok, length, 1.0)
    out[:, ~ok] = 0.0
    return out


def _unit(v):
    """(n, 3) rows of v scaled to unit length; zero rows stay zero."""
    length = np.linalg.norm(v, axis=1)
    ok = length > 0
    out = v / np.where(ok, length, 1.0)[:, None]
    out[~ok] = 0.0
    return out


def normals_at(mesh, tri, bary, mode="smooth", invert=False, vnormals=None):
    """(N, 3) float64 unit normals at points given by triangle and barycentrics.

    mesh: :class:`~.mesh.TriMesh`; tri: (N,) int64; bary: (N, 3) float64.
    mode: ``"facet"`` or ``"smooth"``; vnormals: optional precomputed
    :func:`vertex_normals` (reuse it across calls on one mesh).
    """
    if mode == "facet":
        n = mesh.facet_normals()[tri]
    elif mode == "smooth":
        vn = vertex_normals(mesh) if vnormals is None else vnormals
        if mesh.compiled_reads(tri) and np.shape(vn) == (mesh.n_vertices, 3) and \
                np.shape(bary) == (np.size(tri), 3):
            return _smooth_compiled(mesh, tri, bary, vn, invert)
        corners = mesh.triangles[tri]                               # (N, 3)
        n = np.einsum("ik,ikj->ij", bary, vn[corners])
        n = _unit(n)
        bad = ~np.any(n != 0, axis=1)
        if np.any(bad):
            n[bad] = mesh.facet_normals()[tri[bad]]
    else:
        raise ValueError("unknown normal mode %r" % (mode,))
    return -n if invert else n


def _smooth_compiled(mesh, tri, bary, vn, invert):
    """:func:`normals_at`'s smooth normals by one compiled pass (in threads from
    :data:`SPLIT_FROM` points): the vertex normals weighted by the barycentrics, made unit, the
    facet's normal where that has no length; (N, 3)."""
    tri = np.ascontiguousarray(tri, dtype=np.int64).reshape(-1)
    bary = np.ascontiguousarray(bary, dtype=np.float64).reshape(-1, 3)
    vn = np.ascontiguousarray(vn, dtype=np.float64)
    tris = np.ascontiguousarray(mesh.triangles, dtype=np.int64)
    facet = mesh.facet_normals()
    out = np.empty((len(tri), 3))
    sign = -1.0 if invert else 1.0
    in_threads(lambda a, b: _smooth_kernel(tris, vn, facet, tri, bary, sign, out, a, b),
               len(tri), SPLIT_FROM)
    return out


def normals_on_segments(topology, segs, seg, frac, vnormals, invert=False):
    """(N, 3) smooth normals of points on level-set segments.

    Normals are interpolated at the crossing nodes first (one per node, along
    its edge) and then along each segment, which is the same as barycentric
    interpolation of the vertex normals but touches fewer arrays.
    seg: (N,) int64; frac: (N,) float64; vnormals: (n, 3) from :func:`vertex_normals`.
    Both steps are split between the cores from :data:`SPLIT_FROM` rows (numpy's gathers
    and arithmetic run without the GIL; each row is computed alone, so the same numbers).
    """
    ev = topology.edge_verts.take(segs.node_edge, axis=0)
    node_n = np.empty((len(ev), 3))

    def nodes(a, b):
        t = segs.node_t[a:b, None]
        # take: row gathers 2-3x faster than [ ] (the same rows; measured once on numpy
        # 1.24, not in make bench)
        node_n[a:b] = vnormals.take(ev[a:b, 0], axis=0) * (1.0 - t) + \
            vnormals.take(ev[a:b, 1], axis=0) * t

    out = np.empty((len(seg), 3))

    def points(a, b):
        s = seg[a:b]
        na = node_n.take(segs.seg_start.take(s), axis=0)
        nb = node_n.take(segs.seg_end.take(s), axis=0)
        na += frac[a:b, None] * (nb - na)
        length = np.sqrt(np.einsum("ij,ij->i", na, na))
        bad = length == 0
        if np.any(bad):
            na[bad] = topology.mesh.facet_normals()[segs.seg_tri[s[bad]]]
            length[bad] = 1.0
        np.divide(na, length[:, None], out=out[a:b])

    in_threads(nodes, len(ev), SPLIT_FROM)
    in_threads(points, len(seg), SPLIT_FROM)
    return np.negative(out, out=out) if invert else out

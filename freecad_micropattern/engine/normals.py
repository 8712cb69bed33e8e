"""Surface normals at pattern points.

``facet``: the normal of the triangle the point lies in (the thesis' choice;
it jumps at every triangle edge).  ``smooth``: angle-weighted vertex normals
interpolated with the point's barycentric coordinates, so the normal varies
continuously and agrees on both sides of an edge.  Both follow the mesh
winding (made consistent by ``topology``); ``invert`` flips them.
"""

import numpy as np

from .tolerances import DIVISION_GUARD


def vertex_normals(mesh):
    """(n, 3) float64 unit vertex normals, weighted by the corner angles.

    Angle weights (Thürmer & Wüthrich) make the result independent of how a
    fan of triangles is split, so a regular grid's boundary vertices and
    vertices with unequal fans still get the true normal of a smooth surface;
    area weights would tilt them toward the side with more triangles.
    """
    v, t = mesh.vertices, mesh.triangles
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    side = (p1 - p0, p2 - p1, p0 - p2)                 # side k runs from corner k to k + 1
    length = [np.linalg.norm(s, axis=1) for s in side]
    facet = _unit(np.cross(side[0], p2 - p0)).T.copy()   # (3, m), a row per coordinate
    acc = np.zeros((mesh.n_vertices, 3))
    for k in range(3):
        # corner k's angle between side k and side k + 2 reversed (bit for bit the same as
        # from the corners: a negation is exact)
        e1, e2 = side[k], side[(k + 2) % 3]
        cosang = -np.einsum("ij,ij->i", e1, e2) / np.maximum(
            length[k] * length[(k + 2) % 3], DIVISION_GUARD)
        w = np.arccos(np.clip(cosang, -1.0, 1.0))
        corner = np.ascontiguousarray(t[:, k])
        for j in range(3):
            acc[:, j] += np.bincount(corner, weights=w * facet[j], minlength=mesh.n_vertices)
    return _unit(acc)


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
        corners = mesh.triangles[tri]                               # (N, 3)
        n = np.einsum("ik,ikj->ij", bary, vn[corners])
        n = _unit(n)
        bad = ~np.any(n != 0, axis=1)
        if np.any(bad):
            n[bad] = mesh.facet_normals()[tri[bad]]
    else:
        raise ValueError("unknown normal mode %r" % (mode,))
    return -n if invert else n


def normals_on_segments(topology, segs, seg, frac, vnormals, invert=False):
    """(N, 3) smooth normals of points on level-set segments.

    Normals are interpolated at the crossing nodes first (one per node, along
    its edge) and then along each segment, which is the same as barycentric
    interpolation of the vertex normals but touches fewer arrays.
    seg: (N,) int64; frac: (N,) float64; vnormals: (n, 3) from :func:`vertex_normals`.
    """
    ev = topology.edge_verts[segs.node_edge]
    t = segs.node_t[:, None]
    node_n = vnormals[ev[:, 0]] * (1.0 - t) + vnormals[ev[:, 1]] * t
    na = node_n[segs.seg_start[seg]]
    nb = node_n[segs.seg_end[seg]]
    na += frac[:, None] * (nb - na)
    length = np.sqrt(np.einsum("ij,ij->i", na, na))
    bad = length == 0
    if np.any(bad):
        na[bad] = topology.mesh.facet_normals()[segs.seg_tri[seg[bad]]]
        length[bad] = 1.0
    na /= length[:, None]
    return -na if invert else na

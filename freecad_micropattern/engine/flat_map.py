"""Each face of a pattern laid flat, for the uniformity map (:mod:`.plot`).

A :class:`Panel` holds one face's points, hole samples, margin samples and boundary in 2D
millimetres.  How a face is laid flat is the caller's: the CAD layer unrolls it along its
own (u, v) parameters by arc length (``cad/flat_faces.py``); a mesh, which has no
parameters, is projected on the principal plane of each of its faces (the mesh's face ids
where it names them, else the regions between its sharp edges: :mod:`.creases`) by
:class:`Projection` here.  Everything drawn comes from the quality computation's own
:class:`~.quality.QualityDetail`.
"""

from dataclasses import dataclass

import numpy as np

from . import creases
from .subdivision import barycentric_on


@dataclass
class Panel:
    """One face laid flat.

    label: its name; face: its index; area: mm²; kind: ``"surface"`` (arc length along the
    face's parameters) or ``"projected"`` (on its principal plane); index: (n,) int64 the
    pattern points on it; points: (n, 2) mm; holes: (h, 2) mm the hole samples on it,
    hole_region: (h,) int64 their regions (numbered as in the report, largest first);
    margin: (k, 2) mm samples of the excluded boundary band; edges: (e, 2, 2) mm its
    boundary (and the edges it shares with the other faces).
    """

    label: str
    face: int
    area: float
    kind: str
    index: np.ndarray
    points: np.ndarray
    holes: np.ndarray
    hole_region: np.ndarray
    margin: np.ndarray
    edges: np.ndarray


def triangle_faces(topology, pitch):
    """(m,) int64 face of every triangle of ``topology.mesh``: the mesh's own face ids, else
    the regions between its creases (:func:`.creases.find`), else all 0."""
    mesh = topology.mesh
    if mesh.face_ids is not None:
        return np.asarray(mesh.face_ids, dtype=np.int64)
    found = creases.find(topology, pitch)
    return found.region if found is not None else np.zeros(mesh.n_triangles, dtype=np.int64)


def face_edges(topology, faces):
    """{face: (edge ids (e,), triangle (e,))}: the edges bounding each face (one triangle
    only, or a triangle of another face on the other side), with the triangle on its side."""
    t0, t1 = topology.edge_tris[:, 0], topology.edge_tris[:, 1]
    manifold = topology.edge_count <= 2
    other = np.where(t1 >= 0, t1, t0)
    cut = manifold & ((t1 < 0) | (faces[t0] != faces[other]))
    e = np.flatnonzero(cut)
    sides = [(e, t0[e])]
    both = e[t1[e] >= 0]
    sides.append((both, t1[both]))
    edges = np.concatenate([s[0] for s in sides])
    tris = np.concatenate([s[1] for s in sides])
    owner = faces[tris]
    return {int(f): (edges[owner == f], tris[owner == f]) for f in np.unique(owner)}


class Projection:
    """Lays a mesh face flat on its principal plane: (x − c)·e1, (x − c)·e2, mm, e1 the
    direction of largest extent.  faces: (m,) face of every triangle."""

    kind = "projected"

    def __init__(self, topology, faces):
        self.topology = topology
        self.faces = faces
        self._frames = {}

    def frame(self, face):
        """(centre (3,), e1 (3,), e2 (3,)) of ``face``."""
        if face not in self._frames:
            mesh = self.topology.mesh
            corners = mesh.vertices[mesh.triangles[self.faces == face]].reshape(-1, 3)
            c = corners.mean(axis=0)
            _, _, vt = np.linalg.svd(corners - c, full_matrices=False)
            self._frames[face] = (c, vt[0], vt[1] if len(vt) > 1 else np.zeros(3))
        return self._frames[face]

    def __call__(self, face, xyz, tri):
        """(n, 2) mm of points ``xyz`` (n, 3) on triangles ``tri`` (n,) of ``face``."""
        c, e1, e2 = self.frame(face)
        rel = np.asarray(xyz, dtype=np.float64).reshape(-1, 3) - c
        return np.stack([rel @ e1, rel @ e2], axis=1)


def corner_weights(topology, xyz, tri):
    """(n, 3) barycentric coordinates of ``xyz`` (n, 3) in triangles ``tri`` (n,)."""
    return barycentric_on(topology.mesh, xyz, tri)


def panels(topology, pitch, points, tri, detail, labels=None, flatten=None, areas=None):
    """The :class:`Panel` of every face holding points, hole samples or area, largest first.

    points: (N, 3) mm; tri: (N,) int64 their triangles of ``topology.mesh``; detail: the
    :class:`~.quality.QualityDetail`; labels: face names (default ``face k``/``mesh``);
    flatten: ``flatten(face, xyz (n, 3), tri (n,)) -> (n, 2)`` mm with a ``kind`` attribute
    (default :class:`Projection`); areas: {face: mm²} (default the mesh's).
    """
    faces = triangle_faces(topology, pitch)
    flatten = Projection(topology, faces) if flatten is None else flatten
    mesh = topology.mesh
    if areas is None:
        tri_area = mesh.triangle_areas()
        areas = {int(f): float(a) for f, a in enumerate(np.bincount(faces, tri_area))
                 if a > 0}
    tri = np.asarray(tri, dtype=np.int64).reshape(-1)
    pf = faces[tri]
    hf = faces[detail.hole_tri]
    mf = faces[detail.margin_tri]
    bounds = face_edges(topology, faces)
    out = []
    for f in sorted(areas, key=lambda k: -areas[k]):
        idx = np.flatnonzero(pf == f)
        hs = np.flatnonzero(hf == f)
        ms = np.flatnonzero(mf == f)
        e, et = bounds.get(f, (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)))
        ends = mesh.vertices[topology.edge_verts[e]].reshape(-1, 3)
        flat_edges = flatten(f, ends, np.repeat(et, 2)).reshape(-1, 2, 2)
        if labels is not None and f < len(labels):
            label = labels[f]
        else:
            label = "mesh" if len(areas) == 1 else "face %d" % (f + 1)
        out.append(Panel(label, int(f), float(areas[f]), flatten.kind, idx,
                         flatten(f, points[idx], tri[idx]),
                         flatten(f, detail.holes[hs], detail.hole_tri[hs]),
                         detail.regions.label[hs], flatten(f, detail.margin[ms],
                                                           detail.margin_tri[ms]),
                         flat_edges))
    return out

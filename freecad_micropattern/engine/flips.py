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
Lawson's flips (:func:`.intrinsic.lawson`) into their Delaunay triangulation: an edge whose
two triangles have the same parent (so lie in one plane, where the lengths of the flips
are those in space) and whose opposite angles sum to more than 180° is replaced by the
other diagonal of their quad.  The vertices, the surface, the triangle count and each
triangle's parent stay as they were; only the edges inside a parent change.  Edges between
two parents, boundary and non-manifold edges are never flipped.
"""

import math

import numpy as np

from .intrinsic import lawson
from .mesh import TriMesh
from .subdivision import side_lengths

#: An edge is flipped when its opposite angles sum past 180° and this (rad): a little, so
#: that four points on a circle, or rounding, never flip back and forth.
ANGLE_MARGIN = 1e-9


def flip_within_parents(mesh, parent):
    """``(TriMesh, flips int)``: ``mesh`` with the edges inside each parent triangle flipped
    into the Delaunay triangulation of the parent's points (see the module).

    mesh: :class:`TriMesh` (vertices (n, 3) mm, triangles (m, 3) int64, consistently
    wound); parent: (m,) int64, the input triangle each lies in.  The result has the same
    vertices, the same number of triangles, each the parent ``parent[i]`` (so the same
    ``face_ids``), wound as its parent; ``mesh`` itself when nothing was flipped."""
    tris = np.array(mesh.triangles, dtype=np.int64, copy=True).reshape(-1, 3)
    lengths = side_lengths(mesh)
    flips = lawson(tris, lengths, parent, ANGLE_MARGIN, math.pi)
    if flips == 0:
        return mesh, 0
    return (TriMesh(mesh.vertices, tris, face_ids=mesh.face_ids, source=mesh.source,
                    meta=dict(mesh.meta)), int(flips))

"""A Mesh feature (an imported STL, OBJ, PLY or VRML) as the input of a pattern.

A pattern's ``Faces`` link a Mesh feature with the sub-name ``"Mesh"``: its
whole triangle mesh, in the document's coordinates, is patterned by the
engine through :func:`cad.run.pattern_mesh`, as the command line patterns a
mesh file (no exact surface behind it: ``normals`` exact means smooth, facet
gives the triangles' own).  :class:`MeshInput` stands where a resolved Part
face stands in the feature and the task panel (label, ``Area``, ``BoundBox``,
``copy()``, ``tessellate()``), so both run unchanged.
"""

import hashlib
from itertools import chain

import numpy as np

from ..engine.errors import MicroPatternError
from ..engine.mesh import TriMesh
from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: The sub-element name a ``Faces`` link gives a whole Mesh feature.
MESH_SUB = "Mesh"


def is_mesh_object(obj):
    """True for a Mesh feature (``Mesh::Feature`` and what derives from it)."""
    try:
        return bool(obj.isDerivedFrom("Mesh::Feature"))
    except (AttributeError, ReferenceError, RuntimeError):
        return False


class MeshInput:
    """The triangles of one or more Mesh features, merged, in the document's frame.

    mesh: the :class:`engine.TriMesh` (mm); Area: its area (mm²); BoundBox: a
    ``FreeCAD.BoundBox``; labels: ``Name.Mesh`` of each feature.
    """

    def __init__(self, mesh, labels):
        self.mesh = mesh
        self.labels = list(labels)
        self.Area = float(mesh.area())
        lo, hi = mesh.bounds()
        self.BoundBox = FreeCAD.BoundBox(*(float(c) for c in np.concatenate([lo, hi])))

    def copy(self):
        """Itself: the arrays are never changed in place (the preview thread reads them)."""
        return self

    def tessellate(self, tolerance=None):
        """``(points (n, 3), triangles (m, 3))`` as ``Part.Face.tessellate`` gives them."""
        return self.mesh.vertices, self.mesh.triangles

    def digest(self):
        """A fingerprint of the triangles (the feature's run key)."""
        h = hashlib.sha1(self.mesh.vertices.tobytes())
        h.update(self.mesh.triangles.tobytes())
        return h.hexdigest()


def mesh_of(obj):
    """The :class:`engine.TriMesh` of a Mesh feature in the document's frame (its global
    placement applied: inside App::Part containers too), mm."""
    kernel = obj.Mesh
    if kernel.CountFacets == 0:
        raise MicroPatternError("%s is an empty mesh: it has no triangles to pattern"
                                % obj.Label)
    if hasattr(obj, "getGlobalPlacement"):
        kernel = kernel.copy()
        kernel.Placement = obj.getGlobalPlacement()
    points, facets = kernel.Topology              # the points with the mesh's placement
    # flat iterators, not a tuple per point: 0.13 s instead of 0.36 s at 467 k triangles
    # (measured once on FreeCAD 0.20, not in make bench)
    vertices = np.fromiter(chain.from_iterable(points), dtype=np.float64,
                           count=3 * len(points)).reshape(-1, 3)
    triangles = np.fromiter(chain.from_iterable(facets), dtype=np.int64,
                            count=3 * len(facets)).reshape(-1, 3)
    if not np.all(np.isfinite(vertices)):
        raise MicroPatternError("%s has points that are not finite numbers" % obj.Label)
    return TriMesh(vertices, triangles, source=obj.Label,
                   meta={"format": "FreeCAD mesh", "object": obj.Name})


def merged_input(objects):
    """One :class:`MeshInput` of the Mesh features ``objects`` (their triangles together)."""
    meshes = [mesh_of(obj) for obj in objects]
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
    mesh = meshes[0] if len(meshes) == 1 else TriMesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.triangles + k for m, k in zip(meshes, offsets)]),
        source=", ".join(m.source for m in meshes), meta={"format": "FreeCAD mesh"})
    return MeshInput(mesh, ["%s.%s" % (obj.Name, MESH_SUB) for obj in objects])


def split_inputs(faces):
    """``(mesh_input or None, part_faces)`` of resolved faces; a pattern is either one
    mesh input or Part faces (MicroPatternError when both are given)."""
    meshes = [f for _, f in faces if isinstance(f, MeshInput)]
    parts = [(label, f) for label, f in faces if not isinstance(f, MeshInput)]
    if meshes and parts:
        raise MicroPatternError("a pattern is made on CAD faces or on meshes, not on both: "
                                "%s is a mesh; make a second pattern for it"
                                % meshes[0].labels[0].split(".")[0])
    return (meshes[0] if meshes else None), parts

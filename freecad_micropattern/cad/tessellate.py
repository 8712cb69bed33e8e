"""Tessellating several CAD faces as ONE surface, keeping face ids and (u, v).

How FreeCAD 0.20.2 / OpenCASCADE 7.6 behave (checked on this machine; the
tests in ``tests/test_cad_tessellate.py`` keep checking it):

- BRepMesh stores one ``Poly_Triangulation`` on each ``TopoDS_Face`` and one
  discretisation per ``TopoDS_Edge``.  Meshing the faces together (one
  compound, one ``MeshPart.meshFromShape`` call) gives both faces of a shared
  edge the same edge nodes, bit for bit.
- ``face.tessellate(tol)`` re-uses a triangulation that is already fine
  enough (it does not mesh again), so per-face calls after the compound was
  meshed return the compound's triangles.  Its winding follows the face
  orientation (``Reversed`` faces come out flipped), so facet normals agree
  with ``face.normalAt``.
- ``face.getUVNodes()`` lists the (u, v) of the triangulation's nodes in the
  triangulation's own order, but ``face.tessellate`` does NOT return nodes in
  that order: it merges coincident nodes (the two copies of every node on a
  cylinder's seam, four at a torus' seam corner) and sorts them.  So the
  two lists cannot be zipped.  Each (u, v) node is matched to its
  tessellated point instead (``Surface.value(u, v)`` lies within the edge
  tolerance of the node), and where one point has several (u, v) nodes each
  triangle takes the combination with the smallest (u, v) perimeter.
- A sphere's pole is one node with an arbitrary u; a triangle touching it
  takes the u of its other corners there, so (u, v) interpolated inside
  the triangle stays close to the surface point.

The faces are copied first (``copy()`` keeps the sharing of edges between
them), so the triangulation of the caller's shapes is never touched.
"""

import math
import time
from dataclasses import dataclass, field
from itertools import chain, product
from typing import List

import numpy as np
from scipy.spatial import cKDTree

from ..engine import TriMesh
from ..engine.errors import MicroPatternError
from ..engine.tolerances import C_FLOAT_SLACK, OCC_CONFUSION, RELATIVE_EPS, SURFACE_CHECK_EPS
from ..engine.settings import DEFAULT_DEFLECTION_FLOOR
from .freecad_env import import_freecad
from .sewing import share_edges
from .surface_eval import occ_values

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Angular deflection (rad) of the tessellation.  0.1 rad keeps the chord of
#: an arc within 0.04 % of its length (θ²/24), so spacing measured along the
#: mesh is right on tight fillets too; on large radii the linear deflection
#: is the finer bound and this one costs nothing.
DEFAULT_ANGULAR_DEFLECTION = 0.1


MIN_DEFAULT_DEFLECTION = DEFAULT_DEFLECTION_FLOOR   # mm (a --deflection up to it is allowed)


def default_deflection(pitch, area):
    """Default linear deflection (mm): ``min(max(pitch / 20, 0.01), 0.01 · sqrt(area))``.

    pitch/20 keeps the chord error of the mesh at 5 % of the pitch, so the
    points the engine spaces along the mesh move by at most that when they
    are projected onto the exact faces, and their spacing changes by much
    less (both neighbours move nearly the same way: the spacing error is of
    the order of (deflection / triangle size)², 1e-4 at 0.01 mm).  Below
    0.01 mm a finer mesh no longer changes the refined pattern but costs
    seconds (the glass at pitch 0.1: 8 s to mesh at 0.005 mm), hence the
    floor.  The second bound keeps small faces patterned at a coarse pitch
    from being meshed coarsely relative to their own size.  ``area`` is the
    total area of the faces, mm².
    """
    d = max(float(pitch) / 20.0, MIN_DEFAULT_DEFLECTION)
    if area > 0:
        d = min(d, 0.01 * math.sqrt(float(area)))
    return d


@dataclass
class Tessellation:
    """The mesh of a set of faces, with what refinement needs to go back to them.

    mesh:       :class:`TriMesh`; vertices of each face in turn (shared-edge
                nodes repeated, bit-identical, so the engine welds them);
                ``face_ids`` (m,) index into ``faces``; winding follows each
                face's orientation.
    corner_uv:  (m, 3, 2) float64, the (u, v) on its face of every triangle corner.
    faces:      list of ``Part.Face`` (the meshed copies, in selection order).
    surfaces:   list of each face's ``Surface`` (evaluation in world coordinates).
    normal_sign: (k,) float64, +1 or -1: ``face.normalAt == sign · Surface.normal``.
    labels:     list of k face labels.
    deflection: linear deflection used, mm; ``angular_deflection`` rad.
    user_set:   True when the deflection came from the settings.
    report:     JSON-serialisable dict of counts and checks.
    """

    mesh: TriMesh
    corner_uv: np.ndarray
    faces: list
    surfaces: list
    normal_sign: np.ndarray
    labels: List[str]
    deflection: float
    angular_deflection: float
    user_set: bool = False
    report: dict = field(default_factory=dict)

    def summary(self):
        """The ``tessellation`` dict of a result."""
        return {
            "deflection_mm": self.deflection,
            "angular_deflection_rad": self.angular_deflection,
            "deflection_source": "user" if self.user_set else "default",
            "default_rule": "min(pitch/20, 0.01*sqrt(area))",
            "triangles": int(self.mesh.n_triangles),
            "vertices": int(self.mesh.n_vertices),
            "faces": len(self.faces),
            **{k: v for k, v in self.report.items() if k != "per_face"},
        }


def _vectors(items):
    n = len(items)
    return np.fromiter(chain.from_iterable(items), dtype=np.float64, count=3 * n).reshape(n, 3)


def normal_sign(face, surface, uv, free=None):
    """+1 when ``face.normalAt`` equals ``surface.normal`` (Forward faces), -1 when opposite.

    A majority vote over up to 25 nodes, singular ones (``free`` >= 0: a
    pole, a cone's apex, where the two normals may disagree) left out.
    """
    n = len(uv)
    votes = 0
    for i in np.unique(np.linspace(0, n - 1, min(n, 25)).astype(int)):
        if free is not None and free[i] >= 0:
            continue
        u, v = float(uv[i, 0]), float(uv[i, 1])
        try:
            a = np.array(tuple(face.normalAt(u, v)))
            b = np.array(tuple(surface.normal(u, v)))
        except Exception:  # noqa: BLE001 - singular point: try another node
            continue
        d = float(a @ b)
        if abs(d) > 0.5:
            votes += 1 if d > 0 else -1
    if votes == 0:
        return -1.0 if face.Orientation == "Reversed" else 1.0
    return 1.0 if votes > 0 else -1.0


def _check_surface(face, surface, uv):
    """Raise when ``face.Surface`` does not evaluate like the face (an unsupported type)."""
    u, v = float(uv[0, 0]), float(uv[0, 1])
    a = np.array(tuple(face.valueAt(u, v)))
    b = np.array(tuple(surface.value(u, v)))
    if np.linalg.norm(a - b) > SURFACE_CHECK_EPS * (1.0 + np.linalg.norm(a)):
        raise MicroPatternError(
            "face with surface %s: its Surface does not evaluate like the face (%.3g mm apart); "
            "convert the part to B-spline faces (Part > Convert to NURBS) and try again"
            % (type(surface).__name__, np.linalg.norm(a - b)))


def match_nodes(points, uv_points):
    """Match every (u, v) node to its tessellated point.

    points: (k, 3) merged points of ``face.tessellate``; uv_points: (n, 3)
    ``Surface.value`` of the (u, v) nodes.  Returns ``(index (n,) int64,
    distance (n,) float64, ok bool)``; ok is False when a match is not clearly
    nearer than the next point or some point got no node.
    """
    tree = cKDTree(points)
    k = 2 if len(points) > 1 else 1
    dist, idx = tree.query(uv_points, k=k)
    if k == 1:
        dist, idx = dist[:, None], idx[:, None]
    first, second = dist[:, 0], dist[:, -1] if k == 2 else np.full(len(dist), np.inf)
    clear = (first <= 0.25 * second) | (first == 0)
    hit = np.bincount(idx[:, 0], minlength=len(points)) > 0
    return idx[:, 0].astype(np.int64), first, bool(np.all(clear) and np.all(hit))


def singular_axes(face, surface, points, node_of_point, uv):
    """(n,) int8 per (u, v) node: the parameter that is free there (0 u, 1 v), -1 for none.

    A node on a degenerated edge (a sphere's pole, a cone's apex) is one 3D
    point for a whole range of one parameter; OCC stores it with an
    arbitrary value of that parameter, which must not be interpolated.
    """
    free = np.full(len(uv), -1, dtype=np.int8)
    poles = [tuple(e.Vertexes[0].Point) for e in face.Edges if getattr(e, "Degenerated", False)]
    if not poles:
        return free
    node_xyz = points[node_of_point]
    scale = RELATIVE_EPS * (1.0 + float(np.abs(points).max()))
    for pole in poles:
        near = np.linalg.norm(node_xyz - np.array(pole), axis=1) <= max(scale, OCC_CONFUSION)
        at = np.nonzero(near)[0]
        for i in at:
            u, v = float(uv[i, 0]), float(uv[i, 1])
            du = surface.getDN(u, v, 1, 0).Length
            dv = surface.getDN(u, v, 0, 1).Length
            free[i] = 0 if du <= dv else 1
    return free


def _combo_cost(suv, free, combo):
    cost = 0.0
    for a in range(3):
        for b in range(a + 1, 3):
            d = suv[combo[a]] - suv[combo[b]]
            for axis in (0, 1):
                if free[combo[a]] != axis and free[combo[b]] != axis:
                    cost += d[axis] * d[axis]
    return cost


def corner_nodes(triangles, node_of_point, uv, free=None):
    """For each triangle corner (a merged point) pick the (u, v) node to use.

    triangles: (t, 3) merged point indices; node_of_point: (n,) merged point
    of every (u, v) node; uv: (n, 2); free: optional (n,) from
    :func:`singular_axes`.  Returns (t, 3) node indices.  Points with one
    node are direct; where a point has several (on a seam; four at the
    corner of a torus), the triangle takes the combination of nodes with the
    smallest (u, v) perimeter (parameters scaled by the face's range, free
    parameters of singular nodes ignored).
    """
    n_pts = int(node_of_point.max()) + 1 if len(node_of_point) else 0
    count = np.bincount(node_of_point, minlength=n_pts)
    first = np.full(n_pts, -1, dtype=np.int64)
    order = np.argsort(node_of_point, kind="stable")
    starts = np.searchsorted(node_of_point[order], np.arange(n_pts))
    first[count > 0] = order[starts[count > 0]]
    nodes = first[triangles]
    amb = count[triangles] > 1
    if not np.any(amb):
        return nodes
    free = np.full(len(uv), -1, dtype=np.int8) if free is None else free
    span = np.ptp(uv, axis=0)
    suv = uv / np.where(span > 0, span, 1.0)
    for t in np.nonzero(np.any(amb, axis=1))[0]:
        options = [order[starts[p]:starts[p] + count[p]] if amb[t, k] else [nodes[t, k]]
                   for k, p in enumerate(triangles[t])]
        best = min(product(*options), key=lambda combo: _combo_cost(suv, free, combo))
        nodes[t] = best
    return nodes


def fix_singular_corners(corner_uv, corner_free):
    """Give singular corners the free parameter of their triangle's other corners (in place).

    corner_uv: (t, 3, 2); corner_free: (t, 3) int8 from :func:`singular_axes`.
    """
    for axis in (0, 1):
        is_free = corner_free == axis
        rows = np.nonzero(is_free.any(axis=1))[0]
        if len(rows) == 0:
            continue
        fixed = ~is_free[rows]
        vals = corner_uv[rows, :, axis]
        n_fixed = fixed.sum(axis=1)
        mean = np.where(n_fixed > 0, (vals * fixed).sum(axis=1) / np.maximum(n_fixed, 1),
                        vals[:, 0])
        sub = corner_uv[rows]
        sub[..., axis] = np.where(is_free[rows], mean[:, None], vals)
        corner_uv[rows] = sub
    return corner_uv


def _parameters_by_projection(surface, points):
    """(k, 2) (u, v) of points by OCC projection: slow (0.4 ms a point), the fallback only."""
    return np.array([surface.parameter(FreeCAD.Vector(*p)) for p in points.tolist()], dtype=float)


def _orient(face_tris, corner, sign, surface, pts, uv):
    """Flip a face's triangles if their winding disagrees with the face normal (a safeguard)."""
    c = pts[face_tris]
    raw = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    area = np.linalg.norm(raw, axis=1)
    probe = np.argsort(area)[::-1][:16]
    votes = 0.0
    for t in probe:
        if area[t] <= 0:
            continue
        u, v = uv[corner[t]].mean(axis=0)
        try:
            n = np.array(tuple(surface.normal(float(u), float(v)))) * sign
        except Exception:  # noqa: BLE001 - singular point
            continue
        votes += np.sign(raw[t] @ n)
    return votes < 0


def _face_mesh(face, label, deflection):
    """The triangles of one meshed face with the (u, v) of their corners.

    Returns a dict: points (m, 3) mm, triangles (t, 3) int64 (outward
    winding), corner_uv (t, 3, 2), surface, sign (+1/−1, :func:`normal_sign`),
    uv_nodes (count), reused (the mesh just made was re-used), match (mm,
    largest distance of a node to its (u, v) point), by_projection and
    flipped (0 or 1).  Raises :class:`MicroPatternError` when the face gave
    no triangles.
    """
    try:
        uv_before = face.getUVNodes()
    except RuntimeError:            # BRepMesh left this face without a triangulation
        uv_before = None
    # A hair coarser than the mesh just made, so tessellate re-uses it
    # (its tolerance argument passes through a C float).
    pts, tri = face.tessellate(deflection * (1.0 + C_FLOAT_SLACK))
    uv_list = face.getUVNodes()
    reused = uv_before is not None and uv_list == uv_before
    pts = _vectors(pts)
    tri = np.asarray(tri, dtype=np.int64).reshape(-1, 3)
    if len(tri) == 0:
        raise MicroPatternError("%s: the face gave no triangles at deflection %g mm; "
                                "it may be degenerate (zero area)" % (label, deflection))
    surface = face.Surface
    uv = np.asarray(uv_list, dtype=np.float64).reshape(-1, 2)
    match, by_projection, flipped = 0.0, 0, 0
    if len(uv):
        _check_surface(face, surface, uv)
        node_pt, dist, ok = match_nodes(pts, occ_values(surface, uv))
    else:
        ok = False
    if ok:
        free = singular_axes(face, surface, pts, node_pt, uv)
        corner = corner_nodes(tri, node_pt, uv, free)
        match = float(dist.max())
    else:
        # No usable (u, v) list: project the merged points (slow, rare).
        by_projection = 1
        uv = _parameters_by_projection(surface, pts)
        corner = tri.copy()
        free = np.full(len(uv), -1, dtype=np.int8)
    sign = normal_sign(face, surface, uv, free)
    if _orient(tri, corner, sign, surface, pts, uv):
        tri = tri[:, ::-1].copy()
        corner = corner[:, ::-1].copy()
        flipped = 1
    return {"points": pts, "triangles": tri, "corner_uv": fix_singular_corners(uv[corner],
                                                                               free[corner]),
            "surface": surface, "sign": sign, "uv_nodes": int(len(uv_list)),
            "reused": bool(reused), "match": match, "by_projection": by_projection,
            "flipped": flipped}


def tessellate_faces(faces, deflection, angular_deflection=DEFAULT_ANGULAR_DEFLECTION,
                     labels=None, user_set=False, sew=True):
    """Mesh faces as one surface.

    faces: list of ``Part.Face``; deflection: linear deflection, mm (> 0);
    angular_deflection: rad; labels: optional list of names; sew: close
    seams between faces that touch without sharing edges (:mod:`.sewing`).
    Returns :class:`Tessellation`.  Raises :class:`MicroPatternError` when a
    face yields no triangles.
    """
    t0 = time.perf_counter()
    faces = list(faces)
    if not faces:
        raise MicroPatternError("no faces to tessellate")
    labels = list(labels) if labels is not None else ["Face%d" % (i + 1) for i in range(len(faces))]
    deflection = float(deflection)
    sewing = {"unshared_seams": 0, "sewn": False, "unshared_seams_left": 0}
    if sew:
        faces, sewing = share_edges(faces)
    # A private copy that keeps the edges the faces share, and has no mesh yet.
    work = Part.Compound(faces).copy()
    copies = work.childShapes()
    if len(copies) != len(faces):
        raise MicroPatternError("internal error: copying %d faces gave %d"
                                % (len(faces), len(copies)))
    MeshPart.meshFromShape(Shape=work, LinearDeflection=deflection,
                           AngularDeflection=float(angular_deflection), Relative=False)
    t_mesh = time.perf_counter() - t0

    verts, tris, fids, cuv = [], [], [], []
    surfaces, signs, per_face = [], [], []
    offset = 0
    fallback = 0
    flipped_faces = 0
    max_match = 0.0
    for i, face in enumerate(copies):
        one = _face_mesh(face, labels[i], deflection)
        max_match = max(max_match, one["match"])
        fallback += one["by_projection"]
        flipped_faces += one["flipped"]
        pts, tri = one["points"], one["triangles"]
        verts.append(pts)
        tris.append(tri + offset)
        fids.append(np.full(len(tri), i, dtype=np.int64))
        cuv.append(one["corner_uv"])
        surfaces.append(one["surface"])
        signs.append(one["sign"])
        per_face.append({"label": labels[i], "area_mm2": float(face.Area),
                         "triangles": int(len(tri)), "points": int(len(pts)),
                         "uv_nodes": one["uv_nodes"], "reused_triangulation": one["reused"]})
        offset += len(pts)

    mesh = TriMesh(np.concatenate(verts), np.concatenate(tris), face_ids=np.concatenate(fids),
                   source=", ".join(labels), meta={"face_labels": labels})
    report = {
        "mesh_seconds": t_mesh,
        "seconds": time.perf_counter() - t0,
        "uv_match_max_mm": max_match,
        "uv_by_projection_faces": fallback,
        "winding_flipped_faces": flipped_faces,
        "all_triangulations_reused": all(f["reused_triangulation"] for f in per_face),
        "sewing": sewing,
        "per_face": per_face,
    }
    return Tessellation(mesh, np.concatenate(cuv), copies, surfaces, np.array(signs), labels,
                        deflection, float(angular_deflection), user_set, report)

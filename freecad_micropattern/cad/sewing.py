"""Making neighbouring faces share their edges, so they mesh as one surface.

Faces of one solid (STEP, BREP, FCStd) share their ``TopoDS_Edge`` s, and
meshing them together gives both sides of an edge the same nodes.  Faces
that merely touch do not: an IGES file written in faces mode (FreeCAD's
default), or two FCStd objects side by side.  Their edges are meshed
separately, the nodes differ, and the engine would see a slit along every
seam.  Such seams are found here (free edges of different faces with the
same arc-length midpoint) and closed by ``sewShape`` (OCC's
BRepBuilderAPI_Sewing, tolerance 1e-6 mm) on a copy; the sewn faces are
matched back to the selection by area and centre of mass.
"""

import numpy as np
from scipy.spatial import cKDTree

from ..engine.tolerances import SAME_FACE_EPS, SEAM_DISTANCE
from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()


def free_edges(faces):
    """[(face index, edge)] of the edges that only one of ``faces`` uses."""
    owners = {}
    for i, f in enumerate(faces):
        for e in f.Edges:
            owners.setdefault(e.hashCode(), []).append((i, e))
    return [v[0] for v in owners.values() if len({i for i, _ in v}) == 1 and len(v) == 1]


def unshared_seams(faces, distance=None):
    """Number of pairs of free edges of different faces that lie on one another."""
    if len(faces) < 2:
        return 0
    if distance is None:
        tol = max(float(f.getTolerance(1)) for f in faces)
        distance = max(SEAM_DISTANCE, 10.0 * tol)
    mids, owner = [], []
    for i, e in free_edges(faces):
        if getattr(e, "Degenerated", False) or e.Length <= distance:
            continue
        try:
            mids.append(tuple(e.discretize(3)[1]))
        except Exception:  # noqa: BLE001 - an edge OCC cannot discretise: not a seam candidate
            continue
        owner.append(i)
    if len(mids) < 2:
        return 0
    owner = np.array(owner)
    pairs = cKDTree(np.array(mids)).query_pairs(distance, output_type="ndarray")
    return int(np.count_nonzero(owner[pairs[:, 0]] != owner[pairs[:, 1]])) if len(pairs) else 0


def _match(originals, sewn):
    """Index into ``sewn`` of each original face by area and centre of mass, or None."""
    key = np.array([[f.Area] + list(f.CenterOfMass) for f in sewn])
    scale = max(1.0, float(np.abs(key).max()))
    out = []
    for f in originals:
        k = np.array([f.Area] + list(f.CenterOfMass))
        d = np.abs(key - k).max(axis=1)
        j = int(np.argmin(d))
        if d[j] > SAME_FACE_EPS * scale or j in out:
            return None
        out.append(j)
    return out


def _orientation_kept(originals, sewn_faces):
    """Area share of the faces whose normal sewing did not reverse."""
    kept = total = 0.0
    for a, b in zip(originals, sewn_faces):
        u0, u1, v0, v1 = a.ParameterRange
        u, v = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        try:
            same = a.normalAt(u, v).dot(b.normalAt(u, v)) > 0
        except Exception:  # noqa: BLE001 - a pole at the mid parameter: count it as kept
            same = True
        total += a.Area
        kept += a.Area if same else 0.0
    return kept / total if total else 1.0


def share_edges(faces):
    """Faces that share the edges they touch along, and a report.

    faces: list of ``Part.Face``.  Returns ``(faces, report)``: the input
    list itself when no unshared seam is found, else sewn copies in the same
    order (the orientation of the majority of the area is kept; sewing
    makes the rest agree with it).  report: ``unshared_seams`` found,
    ``sewn`` (bool), ``unshared_seams_left``.
    """
    found = unshared_seams(faces)
    report = {"unshared_seams": found, "sewn": False, "unshared_seams_left": found}
    if not found:
        return faces, report
    work = Part.Compound(list(faces)).copy()
    work.sewShape()
    sewn = work.Faces
    order = _match(faces, sewn) if len(sewn) == len(faces) else None
    if order is None:
        report["sew_failed"] = "sewing changed the faces (%d in, %d out)" % (len(faces), len(sewn))
        return faces, report
    out = [sewn[j] for j in order]
    if _orientation_kept(faces, out) < 0.5:
        out = [f.reversed() for f in out]
    report["sewn"] = True
    report["unshared_seams_left"] = unshared_seams(out)
    return out, report

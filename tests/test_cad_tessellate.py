"""Tessellating selected faces as one surface, with face ids and per-corner (u, v)."""

import math
import os

import numpy as np
import pytest

from cad_support import HERE, MAKE, FreeCAD, MeshPart, Part, data  # noqa: E402,F401
from freecad_micropattern.cad import load_cad, select_faces  # noqa: E402
from freecad_micropattern.cad.surface_eval import occ_values as values  # noqa: E402
from freecad_micropattern.cad.tessellate import default_deflection, tessellate_faces  # noqa: E402
from freecad_micropattern.engine import build_topology  # noqa: E402





def tray_selection(solid):
    top, fillets = MAKE.tray_face_numbers(solid)
    return [solid.Faces[k - 1] for k in [top] + fillets]


# --- what FreeCAD does (the facts the tessellation relies on) -----------------------------

def test_face_tessellate_does_not_follow_uv_node_order():
    """getUVNodes lists the triangulation's nodes; tessellate merges and reorders them."""
    face = Part.makeCylinder(5, 10).Faces[0].copy()
    pts, _ = face.tessellate(0.01)
    uv = face.getUVNodes()
    assert len(uv) > len(pts)                         # the seam nodes are merged
    box_face = Part.makeBox(10, 10, 10).Faces[1].copy()
    pts, _ = box_face.tessellate(0.1)
    uv = np.array(box_face.getUVNodes())
    p = np.array([tuple(v) for v in pts])
    q = values(box_face.Surface, uv)
    assert len(p) == len(q) and np.abs(p - q).max() > 1.0  # same nodes, another order


def test_face_tessellate_reuses_the_compound_mesh():
    faces = tray_selection(MAKE.tray_solid())
    work = Part.Compound(faces).copy()
    MeshPart.meshFromShape(Shape=work, LinearDeflection=0.02, AngularDeflection=0.1, Relative=False)
    before = [f.getUVNodes() for f in work.childShapes()]
    for f in work.childShapes():
        f.tessellate(0.02 * (1 + 1e-6))
    assert [f.getUVNodes() for f in work.childShapes()] == before


# --- tessellate_faces ------------------------------------------------------------------

def test_shared_edges_get_identical_nodes_and_weld():
    solid = MAKE.tray_solid()
    tess = tessellate_faces(tray_selection(solid), 0.02)
    assert tess.report["all_triangulations_reused"]
    assert tess.report["sewing"]["unshared_seams"] == 0
    v = tess.mesh.vertices
    fid = np.repeat(tess.mesh.face_ids, 3)
    corner_v = v[tess.mesh.triangles.reshape(-1)]
    # Nodes on an edge two selected faces share are bit-identical in both faces.
    _, inverse = np.unique(corner_v, axis=0, return_inverse=True)
    seen = {}
    for k, f in zip(inverse.tolist(), fid.tolist()):
        seen.setdefault(k, set()).add(f)
    assert sum(1 for s in seen.values() if len(s) > 1) > 50
    topo = build_topology(tess.mesh)
    # One surface: the only boundary left is the outer rim (the fillets' lower edges).
    bnd = topo.boundary_segments()
    assert np.allclose(bnd[:, :, 2], 10.0 - MAKE.TRAY_FILLET, atol=1e-6)
    assert topo.report["nonmanifold_edges"] == 0 and topo.report["triangles_flipped"] == 0


@pytest.mark.parametrize("name, face", [
    ("bspline", lambda: MAKE.wavy_face()),
    ("cylinder", lambda: Part.makeCylinder(4, 6).Faces[0]),
    ("sphere", lambda: Part.makeSphere(5).Faces[0]),
    ("torus", lambda: Part.makeTorus(6, 2).Faces[0]),
    ("fillet_reversed", lambda: [f for f in MAKE.tray_solid().Faces if f.Orientation == "Reversed"
                                 and type(f.Surface).__name__ == "Cylinder"][0]),
])
def test_corner_uv_map_to_the_corners_and_winding_follows_the_face(name, face):
    f = face()
    tess = tessellate_faces([f], 0.01)
    mesh = tess.mesh
    s = tess.surfaces[0]
    corners = mesh.vertices[mesh.triangles]                              # (m, 3, 3)
    at_uv = values(s, tess.corner_uv.reshape(-1, 2)).reshape(-1, 3, 3)
    assert np.abs(corners - at_uv).max() < 1e-6                          # within edge tolerance
    # No triangle jumps across a seam in (u, v), nor takes a pole's arbitrary u.
    span = np.ptp(tess.corner_uv, axis=1).max(axis=0)
    for axis, periodic in enumerate((s.isUPeriodic(), s.isVPeriodic())):
        if periodic:
            assert span[axis] < 0.25 * math.pi, (name, axis, span)
    # Facet normals agree with face.normalAt (Reversed faces included).
    raw = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = np.linalg.norm(raw, axis=1)
    ok = area > 1e-10
    cuv = tess.corner_uv.mean(axis=1)
    exact = np.array([tuple(tess.faces[0].normalAt(u, v)) for u, v in cuv[ok]])
    dots = np.einsum("ij,ij->i", raw[ok] / area[ok, None], exact)
    assert dots.min() > 0.9, name
    assert tess.report["winding_flipped_faces"] == 0


def test_iges_faces_are_sewn_into_one_surface(data):
    model = load_cad(os.path.join(data, "tray.iges"))
    top, fillets = MAKE.tray_face_numbers(MAKE.tray_solid())
    faces = [f for _, f in select_faces(model, ",".join(map(str, [top] + fillets)))]
    unsewn = tessellate_faces(faces, 0.05, sew=False)
    sewn = tessellate_faces(faces, 0.05)
    assert sewn.report["sewing"]["sewn"] and sewn.report["sewing"]["unshared_seams"] >= 8
    assert sewn.report["sewing"]["unshared_seams_left"] == 0
    assert build_topology(unsewn.mesh).report["boundary_edges"] > \
        5 * build_topology(sewn.mesh).report["boundary_edges"]
    bnd = build_topology(sewn.mesh).boundary_segments()
    assert np.allclose(bnd[:, :, 2], 10.0 - MAKE.TRAY_FILLET, atol=1e-6)


def test_callers_shapes_keep_no_mesh_of_ours():
    f = Part.makeCylinder(3, 3).Faces[0]
    tessellate_faces([f], 0.01)
    with pytest.raises(RuntimeError):
        f.getUVNodes()                               # the copy was meshed, not the caller's face


def test_default_deflection_rule():
    assert default_deflection(0.35, 1e6) == pytest.approx(0.35 / 20)
    assert default_deflection(1.0, 4.0) == pytest.approx(0.02)      # small face: 0.01·sqrt(area)
    assert default_deflection(0.1, 12075.0) == pytest.approx(0.01)  # floor: finer changes nothing
    tess = tessellate_faces([MAKE.wavy_face()], default_deflection(0.5, 3000.0))
    s = tess.summary()
    assert s["deflection_mm"] == pytest.approx(0.025) and s["deflection_source"] == "default"
    assert s["triangles"] == tess.mesh.n_triangles and s["vertices"] == tess.mesh.n_vertices
    finer = tessellate_faces([MAKE.wavy_face()], 0.005, user_set=True)
    assert finer.summary()["deflection_source"] == "user"
    assert finer.mesh.n_triangles > 2 * tess.mesh.n_triangles

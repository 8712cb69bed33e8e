"""Splitting the long edges of planar faces for the geodesic rows (engine/subdivision.py)."""

import os
import sys

import numpy as np
import pytest

import meshes
from freecad_micropattern.engine import Settings, TriMesh, build_topology, pattern
from freecad_micropattern.engine import subdivision, surface_rows
from freecad_micropattern.engine.subdivision import barycentric, planar_faces, split_long_edges

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _box_top_and_sides(a=100.0, b=60.0, h=20.0):
    """A box's top and four sides as a CAD tessellation makes them: two triangles a face,
    face ids 0 (top) to 4, shared corners repeated as in a tessellation."""
    c = {"000": (0, 0, 0), "a00": (a, 0, 0), "ab0": (a, b, 0), "0b0": (0, b, 0),
         "00h": (0, 0, h), "a0h": (a, 0, h), "abh": (a, b, h), "0bh": (0, b, h)}
    quads = [("00h", "a0h", "abh", "0bh"),                       # top, normal +z
             ("000", "a00", "a0h", "00h"), ("a00", "ab0", "abh", "a0h"),
             ("ab0", "0b0", "0bh", "abh"), ("0b0", "000", "00h", "0bh")]
    verts, tris, fids = [], [], []
    for k, q in enumerate(quads):
        base = len(verts)
        verts += [c[n] for n in q]
        tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
        fids += [k, k]
    return TriMesh(np.array(verts, float), np.array(tris), face_ids=np.array(fids))


def test_split_long_edges_keeps_the_surface_and_its_winding():
    mesh = build_topology(_box_top_and_sides()).mesh
    fine, parent, rounds = split_long_edges(mesh, 3.0, 10 ** 6)
    assert rounds > 0 and fine.n_triangles > 100 * mesh.n_triangles
    corners = fine.corners()
    longest = np.linalg.norm(corners[:, [1, 2, 0]] - corners, axis=2).max(axis=1)
    assert longest.max() <= 3.0
    np.testing.assert_allclose(np.bincount(parent, weights=fine.triangle_areas()),
                               mesh.triangle_areas(), rtol=1e-12)
    np.testing.assert_allclose(fine.facet_normals(), mesh.facet_normals()[parent], atol=1e-12)
    assert np.array_equal(fine.face_ids, mesh.face_ids[parent])
    # conforming: only the open rim (the bottom edges) is used by one triangle
    fine_topo = build_topology(fine, weld_tolerance=0.0)
    rim = fine_topo.boundary_segments()
    assert abs(np.linalg.norm(rim[:, 1] - rim[:, 0], axis=1).sum() - 2 * (100 + 60)) < 1e-9
    assert fine_topo.report["nonmanifold_edges"] == 0
    # every corner of a child lies in its parent
    for k in range(3):
        w = barycentric(corners[:, k], mesh.corners()[parent])
        np.testing.assert_allclose(np.einsum("ij,ijk->ik", w, mesh.corners()[parent]),
                                   corners[:, k], atol=1e-9)


def _plate_and_bend(radius=3.0, n_arc=16):
    """A 40 x 30 plate (two triangles, face 1) and, along its y = 30 edge, a bend of radius
    3 mm meshed as slivers 40 mm long (face 0), as a CAD tessellation of a bent sheet."""
    theta = np.linspace(0.0, 0.5 * np.pi, n_arc)
    arc = np.stack([30.0 + radius * np.sin(theta), -radius * (1 - np.cos(theta))], 1)
    strip = np.array([(x, y, z) for y, z in arc for x in (0.0, 40.0)])
    strip_tris = meshes.grid_triangles(2, n_arc)
    plate = np.array([(0.0, 0.0, 0.0), (40.0, 0.0, 0.0), (40.0, 30.0, 0.0), (0.0, 30.0, 0.0)])
    verts = np.concatenate([strip, plate])
    k = len(strip)
    tris = np.concatenate([strip_tris, [(k, k + 1, k + 2), (k, k + 2, k + 3)]])
    fids = np.r_[np.zeros(len(strip_tris), int), [1, 1]]
    topo = build_topology(TriMesh(verts, tris, face_ids=fids))
    return topo.mesh


def test_only_the_driving_triangles_are_refined_and_their_neighbours_stay_conforming():
    """The plate's edges are split; the bend's slivers only where the plate's new vertices
    lie on their shared edge (the mesh stays watertight), never across their width."""
    mesh = _plate_and_bend()
    drive = planar_faces(mesh)
    assert np.array_equal(drive, mesh.face_ids == 1)
    fine, parent, rounds = split_long_edges(mesh, 2.0, 10 ** 6, drive)
    assert rounds > 0
    on_plate = fine.face_ids == 1
    c = fine.corners()[on_plate]
    assert np.linalg.norm(c[:, [1, 2, 0]] - c, axis=2).max() <= 2.0
    assert np.count_nonzero(on_plate) < 4 * (40 * 30) / (0.5 * 2.0 * 1.0)   # not over-split
    bend = fine.face_ids == 0
    first = mesh.face_ids == 0
    # the bend keeps its slivers but the row next to the plate: they are fanned there
    assert np.count_nonzero(bend) < np.count_nonzero(first) + 2 * 40 / 1.0
    before = build_topology(mesh, weld_tolerance=0.0).boundary_segments()
    after = build_topology(fine, weld_tolerance=0.0).boundary_segments()
    length = lambda seg: np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum()  # noqa: E731
    assert abs(length(after) - length(before)) < 1e-9            # no crack opened
    np.testing.assert_allclose(np.bincount(parent, weights=fine.triangle_areas(),
                                           minlength=mesh.n_triangles),
                               mesh.triangle_areas(), rtol=1e-12)


def _loft_through_ellipses(pitch=0.25):
    """The corpus' loft through three ellipses, tessellated as the CLI does at ``pitch``: its
    two planar ends are OpenCASCADE fans of their rims, whose longest-edge paths are long."""
    sys.path.insert(0, os.path.join(ROOT, "tests", "data"))
    import corpus
    from cad_support import tessellated

    return build_topology(tessellated(corpus.loft_ellipses().Faces, pitch)).mesh


def _same_split(mesh, max_edge, budget, drive):
    """The rounds looking only at the triangles with a side still too long give what rounds
    over the whole mesh give: the same vertices, triangles (in order) and parents."""
    fast = split_long_edges(mesh, max_edge, budget, drive)
    whole = subdivision._bisect(mesh, max_edge, budget, drive, whole=True)
    assert fast[2] == whole[2]
    np.testing.assert_array_equal(fast[0].vertices, whole[0].vertices)
    np.testing.assert_array_equal(fast[0].triangles, whole[0].triangles)
    np.testing.assert_array_equal(fast[1], whole[1])
    return fast


def test_rounds_over_the_long_triangles_only_split_as_rounds_over_the_whole_mesh():
    box = build_topology(_box_top_and_sides()).mesh
    for max_edge, budget in ((3.0, 10 ** 6), (0.01, 5000), (25.0, 10 ** 6)):
        _same_split(box, max_edge, budget, None)
    bend = _plate_and_bend()
    _same_split(bend, 2.0, 10 ** 6, planar_faces(bend))
    loft = _loft_through_ellipses()
    planar = planar_faces(loft)
    assert planar.any() and not planar.all()
    # driven as the refined copy drives it: its planes and its large curved triangles
    drive = surface_rows.bisected(loft, 1.0, planar)
    assert (drive & ~planar).any()
    fine, parent, rounds = _same_split(loft, 1.0, 10 ** 6, drive)
    assert rounds > 20 and fine.n_triangles > 2 * loft.n_triangles
    # a budget reached in the middle stops both at the same round
    _same_split(loft, 1.0, (loft.n_triangles + fine.n_triangles) // 2, drive)


def test_a_budget_bounds_the_refinement():
    mesh = build_topology(_box_top_and_sides()).mesh
    fine, _, rounds = split_long_edges(mesh, 0.01, 5000)
    assert fine.n_triangles <= 5000 and rounds > 0


def test_planar_faces_needs_face_ids_and_tells_planes_from_curved_faces():
    cyl = meshes.cylinder(10, 20, 60, 4)
    assert not planar_faces(cyl).any()                      # no face ids: nothing refined
    cyl.face_ids = np.zeros(cyl.n_triangles, int)
    assert not planar_faces(cyl).any()
    assert planar_faces(_box_top_and_sides()).all()


def test_the_top_of_a_box_gets_its_rows_from_the_sides():
    """The engine alone, from a raw TriMesh with face ids: rows along z reach the top face
    through the sides (its corners are all 10 mm from the seed; it got no points before)."""
    mesh = _box_top_and_sides()
    res = pattern(mesh, Settings(pitch=2.03, direction="z"))
    on_top = np.abs(res.points[:, 2] - 20.0) < 1e-9
    expected = 100 * 60 / 2.03 ** 2
    assert 0.9 * expected < np.count_nonzero(on_top) < 1.1 * expected
    assert res.quality["holes"] < 0.005
    assert res.info["refined_mesh"]["from_triangles"] == 10
    # the same mesh without face ids (as an STL is read) is refined as a curved face is, and
    # patterned as well (within ±5 % 0.68 when it was not: the top's two triangles held the
    # distance of their corners, all 10 mm)
    plain = pattern(TriMesh(mesh.vertices, mesh.triangles), Settings(pitch=2.03, direction="z"))
    assert plain.info["refined_mesh"]["from_triangles"] == 10
    on_top = np.abs(plain.points[:, 2] - 20.0) < 1e-9
    assert 0.9 * expected < np.count_nonzero(on_top) < 1.1 * expected
    assert plain.quality["within5"] > 0.95 and plain.quality["holes"] < 0.005, plain.quality


def test_curved_slivers_become_strips_on_a_real_fillet():
    """FreeCAD's tessellation of a fillet is a strip of triangles as long as the face (8 mm)
    and a facet wide; split_slivers cuts it into pieces about L long without moving the
    surface or its boundary, with a conforming, consistently wound mesh and about the
    fewest triangles that do it (bisection made 46 656 of these 64); the product's pattern
    on that face then has its rows spaced d along the arc (within ±5 %: 0.76 before)."""
    import math

    from cad_support import Part  # noqa: F401  (FreeCAD first)
    from freecad_micropattern.cad import pattern_faces
    from freecad_micropattern.cad.tessellate import default_deflection, tessellate_faces
    from freecad_micropattern.engine.subdivision import split_slivers

    block = Part.makeBox(40, 30, 8)
    block = block.makeFillet(2.0, [e for e in block.Edges if abs(e.BoundBox.XMin) < 1e-6
                                   and abs(e.BoundBox.XMax) < 1e-6 and e.BoundBox.ZLength > 7])
    k, face = next((i, f) for i, f in enumerate(block.Faces)
                   if type(f.Surface).__name__ == "Cylinder")
    d = math.sqrt(face.Area / 3000)
    tess = tessellate_faces([face], default_deflection(d, face.Area), 0.1, ["F"], False)
    mesh = build_topology(tess.mesh).mesh
    sides = np.linalg.norm(mesh.vertices[mesh.triangles[:, [1, 2, 0]]]
                           - mesh.vertices[mesh.triangles], axis=2)
    assert sides.max() > 7.9 and sides.min(axis=1).max() < 2 * d      # slivers
    L = 2 * d
    fine, parent = split_slivers(mesh, L, np.ones(mesh.n_triangles, dtype=bool))
    topo = build_topology(fine, weld_tolerance=0.0)
    assert topo.report["nonmanifold_edges"] == 0 and topo.report["inconsistent_edges_left"] == 0
    assert topo.report["triangles_flipped"] == 0
    assert fine.area() == pytest.approx(mesh.area(), rel=1e-12)
    corners = mesh.vertices[mesh.triangles[parent]]
    for j in range(3):                      # every new corner lies in its parent triangle
        p = fine.vertices[fine.triangles[:, j]]
        b = barycentric(p, corners)
        assert np.abs(np.einsum("ij,ijk->ik", b, corners) - p).max() < 1e-9
    def rim(t):
        seg = t.boundary_segments()
        return np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum()
    assert rim(topo) == pytest.approx(rim(build_topology(mesh)), rel=1e-12)
    fs = np.linalg.norm(fine.vertices[fine.triangles[:, [1, 2, 0]]]
                        - fine.vertices[fine.triangles], axis=2)
    assert fs.max() <= math.hypot(L, sides.min(axis=1).max()) + 1e-9
    pieces = np.ceil(sides / L).sum()
    assert fine.n_triangles <= pieces
    r = pattern_faces([("Face%d" % (k + 1), face)], Settings(pitch=d))
    assert r.quality["within5"] > 0.95 and r.quality["crowded"] < 0.005, r.quality
    assert r.quality["holes"] < 0.005


@pytest.mark.parametrize("part", ["seal", "filleted box", "torus"])
def test_compiled_strips_are_the_python_strips(part, monkeypatch):
    """split_slivers' compiled strips against its Python loop, on real tessellations whose
    slivers are cut at three lengths: the same vertices, triangles (order and winding) and
    parents."""
    from cad_support import Part
    from freecad_micropattern.cad.tessellate import tessellate_faces

    if subdivision._nb is None:
        pytest.skip("numba is not installed")
    if part == "seal":
        shape = Part.read(os.path.join(ROOT, "resources", "samples", "seal.step"))
    elif part == "filleted box":
        box = Part.makeBox(20, 10, 5)
        shape = box.makeFillet(2.0, box.Edges)
    else:
        shape = Part.makeTorus(10, 2)
    mesh = build_topology(tessellate_faces(shape.Faces, 0.01).mesh).mesh
    drive = np.ones(mesh.n_triangles, dtype=bool)
    cut = 0
    for length in (0.3, 1.0, 3.0):
        compiled = subdivision.split_slivers(mesh, length, drive)
        with monkeypatch.context() as m:
            m.setattr(subdivision, "_nb", None)
            plain = subdivision.split_slivers(mesh, length, drive)
        if plain is None:                       # nothing as long as that to cut
            assert compiled is None
            continue
        cut += 1
        assert compiled[0].n_triangles == plain[0].n_triangles > mesh.n_triangles
        np.testing.assert_array_equal(compiled[0].triangles, plain[0].triangles)
        np.testing.assert_array_equal(compiled[0].vertices, plain[0].vertices)
        np.testing.assert_array_equal(compiled[1], plain[1])
    assert cut >= 1


@pytest.mark.parametrize("tilt", [0.0, 1e-7, 2.5e-6, 1e-3])
def test_the_quick_bent_check_gives_the_full_checks_answer(tilt):
    """plane_normal's early answer from a few facets is the answer of the check of every
    facet: a plane, planes tilted inside and just outside the angle and far outside it."""
    from freecad_micropattern.engine import subdivision as sd

    m = meshes.saddle(size=10.0, k=0.0, n=40)          # a plane
    rng = np.random.default_rng(8)
    m.vertices[:, 2] = tilt * rng.normal(size=len(m.vertices)) * 10.0
    quick = sd._surely_bent(m, 1e-6)
    full = bool(sd._bent(m, np.zeros(m.n_triangles, np.int64), 1, 1e-6)[0])
    assert not quick or full                  # never bent where the full check says flat
    assert (sd.plane_normal(m) is None) == full
    if tilt >= 1e-3:
        assert quick                          # a curved mesh is told at once


@pytest.mark.parametrize("threads", [False, True])
def test_compiled_barycentric_coordinates_are_numpys(threads, monkeypatch):
    """barycentric_on (compiled, one pass, in threads from a size) against barycentric's numpy
    expressions on a default pattern's own points on the bundled glass, the same points lifted
    off their triangles and pushed out of them, and a triangle with no area (its centre)."""
    import os

    from freecad_micropattern.engine import read_mesh, subdivision

    if subdivision._nb is None:
        pytest.skip("numba is not installed")
    if threads:
        monkeypatch.setattr(subdivision, "BARYCENTRIC_PARALLEL_FROM", 100)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    res = pattern(read_mesh(os.path.join(root, "resources", "samples", "glass.stl")),
                  Settings(pitch=1.5), quality=False)
    mesh = res.topology.mesh
    rng = np.random.default_rng(3)
    lifted = res.points + rng.normal(0.0, 0.05, res.points.shape)
    outside = res.points + 2.0 * (res.points - mesh.corners()[res.tri].mean(axis=1))
    flat = TriMesh(np.array([[0.0, 0, 0], [1, 1, 1], [2, 2, 2]]), np.array([[0, 1, 2]]))
    cases = [(mesh, res.points, res.tri), (mesh, lifted, res.tri), (mesh, outside, res.tri),
             (flat, np.array([[5.0, 0, 0]]), np.array([0]))]
    for m, pts, tri in cases:
        compiled = subdivision.barycentric_on(m, pts, tri)
        numpy_ = barycentric(pts, m.vertices[m.triangles[tri]])
        np.testing.assert_allclose(compiled, numpy_, rtol=0, atol=1e-12)
        assert np.allclose(compiled.sum(axis=1), 1.0) and compiled.min() >= 0.0
    on = subdivision.barycentric_on(mesh, res.points, res.tri)
    assert np.abs(np.einsum("ij,ijk->ik", on, mesh.corners()[res.tri]) - res.points).max() < 1e-9
    np.testing.assert_allclose(subdivision.barycentric_on(flat, [[5.0, 0, 0]], [0]),
                               [[1 / 3, 1 / 3, 1 / 3]], rtol=0, atol=1e-15)


def test_compiled_side_lengths_are_numpys(monkeypatch):
    """side_lengths by its compiled pass equals the numpy expression to the last bit: on the
    bundled glass and on a mesh far from the origin with repeated corners."""
    import os

    from freecad_micropattern.engine import read_mesh, subdivision

    if subdivision._nb is None:
        pytest.skip("numba is not installed")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rng = np.random.default_rng(6)
    odd = TriMesh(rng.normal(size=(50, 3)) * 1e-3 + 1e4, rng.integers(0, 50, size=(400, 3)))
    odd.triangles[:40, 2] = odd.triangles[:40, 0]
    for mesh in (read_mesh(os.path.join(root, "resources", "samples", "glass.stl")), odd):
        got = subdivision.side_lengths(mesh)
        with monkeypatch.context() as m:
            m.setattr(TriMesh, "_indices_valid", lambda self: False)
            expected = subdivision.side_lengths(mesh)
        assert np.array_equal(got, expected) and got.shape == (mesh.n_triangles, 3)
    assert (subdivision.side_lengths(odd)[:40, 2] == 0).all()

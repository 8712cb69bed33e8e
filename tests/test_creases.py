"""Spacing along the surface across sharp edges (engine/creases.py) and the thinning where
rows meet (engine/ridges.py), on FreeCAD's own tessellation of real parts."""

import math
import os

import numpy as np
import pytest

from cad_support import Part  # noqa: F401  (FreeCAD first)
from cli_support import SAMPLES
from freecad_micropattern.cad import pattern_faces
from freecad_micropattern.engine import Settings, creases, quality
from freecad_micropattern.engine.ridges import crowded_pairs, keep_mask

A, B, H = 100.0, 60.0, 20.0


def _box_faces(shape):
    """The top and the four sides of a box (not its bottom), labelled as FreeCAD does."""
    return [("Face%d" % (i + 1), f) for i, f in enumerate(shape.Faces)
            if not f.CenterOfMass.z < 1e-9]


@pytest.fixture(scope="module")
def box():
    return Part.makeBox(A, B, H)


def _unfolded(p, q):
    """Exact along-surface distance between a point on the top (z = H) and one on a side
    of the box, or two points on one face: the two faces unfolded about their edge."""
    def side(x):
        if abs(x[2] - H) < 1e-6:
            return "top"
        for name, axis, value in (("y0", 1, 0.0), ("yB", 1, B), ("x0", 0, 0.0), ("xA", 0, A)):
            if abs(x[axis] - value) < 1e-6:
                return name
        raise AssertionError(x)
    sp, sq = side(p), side(q)
    if sp == sq:
        return float(np.linalg.norm(p - q))
    if sq == "top":
        p, q, sp, sq = q, p, sq, sp
    planes = {"y0": (1, 0.0), "yB": (1, B), "x0": (0, 0.0), "xA": (0, A)}
    axis, value = planes[sq]
    if sp == "top":                      # over a top edge
        other = 1 - axis
        return math.hypot(p[other] - q[other], abs(p[axis] - value) + (H - q[2]))
    axis_p, value_p = planes[sp]
    if axis_p == axis:
        return None                      # opposite sides: far apart, not measured here
    # round a vertical edge at (x, y) = the two sides' values
    return math.hypot(p[2] - q[2], abs(p[axis] - value) + abs(q[axis_p] - value_p))


def test_distance_through_an_edge_is_the_unfolded_one(box):
    r = pattern_faces(_box_faces(box), Settings(pitch=2.0, direction="x"))
    found = creases.find(r.engine.topology, 2.0)
    assert found is not None
    mesh = r.engine.topology.mesh
    tri_top = int(np.flatnonzero(mesh.facet_normals()[:, 2] > 0.99)[0])
    tri_side = int(np.flatnonzero(mesh.facet_normals()[:, 1] < -0.99)[0])
    p = np.array([[50.0, 1.0, H], [50.0, 3.0, H], [10.0, 0.5, H]])
    q = np.array([[50.0, 0.0, H - 1.0], [52.0, 0.0, H - 4.0], [10.0, 0.0, H - 0.5]])
    rp = np.full(3, found.region[tri_top])
    rq = np.full(3, found.region[tri_side])
    got = creases.surface_distances(found, p, rp, q, rq)
    assert got == pytest.approx([2.0, math.sqrt(53.0), 1.0], abs=1e-9)
    # same region: the straight distance
    assert creases.surface_distances(found, p, rp, p[::-1], rp) == pytest.approx(
        np.linalg.norm(p - p[::-1], axis=1))


@pytest.mark.parametrize("direction", ["x", "z", "auto"])
def test_box_pattern_is_not_crowded_along_the_surface(box, direction):
    """The product's own pattern on a box's top and sides: the report measures across the
    edges along the surface, and no two points are closer than 0.9 d there, checked against
    the exact unfolded distance of every close pair in space."""
    d = 2.03
    r = pattern_faces(_box_faces(box), Settings(pitch=d, direction=direction))
    q = r.quality
    assert q["distance"] == "surface"
    assert q["crowded"] == 0.0 and q["holes"] < 0.005 and q["within5"] > 0.95, q
    pts = r.points
    close = quality.point_tree(pts).query_pairs(0.9 * d, output_type="ndarray")
    assert len(close) > 0                           # there are pairs close in space ...
    exact = [_unfolded(pts[i], pts[j]) for i, j in close]
    measured = [e for e in exact if e is not None]
    assert len(measured) == len(close)
    assert min(measured) >= 0.9 * d - 1e-6          # ... none close along the surface
    # the report's nearest neighbours agree with the unfolded distances to 1e-9 mm
    found = creases.find(r.engine.topology, d)
    regions = found.region[r.engine.tri]
    nn, near = quality.nearest_other(pts)
    along = creases.nearest(found, pts, regions, pts, regions, quality.point_tree(pts), nn,
                            near, skip_self=True)
    moved = np.flatnonzero(along > nn + 1e-9)
    assert len(moved) > 0
    for i in moved[:200]:
        others = np.flatnonzero(np.linalg.norm(pts - pts[i], axis=1) < 1.5 * d)
        truth = [_unfolded(pts[i], pts[j]) for j in others if j != i]
        truth = [t for t in truth if t is not None]
        assert along[i] == pytest.approx(min(truth), abs=1e-9)


def test_smooth_joins_are_measured_in_space():
    """A block's top with the fillet of one of its edges: the two faces join tangentially,
    no crease, the figures are those of the distances in space, as before.  With all four
    top edges filleted the fillets meet in mitres at the corners (sharp, up to 90°): the
    report measures along the surface there."""
    def top_faces(edges):
        block = Part.makeBox(40, 30, 10)
        top = [e for e in block.Edges if abs(e.BoundBox.ZMin - 10) < 1e-6
               and abs(e.BoundBox.ZMax - 10) < 1e-6]
        block = block.makeFillet(3.0, top[:edges])
        return [("Face%d" % (i + 1), f) for i, f in enumerate(block.Faces)
                if f.CenterOfMass.z > 8.5]

    one = top_faces(1)
    assert len(one) == 2
    r = pattern_faces(one, Settings(pitch=0.5))
    assert r.quality["distance"] == "space"
    assert creases.find(r.engine.topology, 0.5) is None
    r = pattern_faces(top_faces(4), Settings(pitch=0.5))
    assert r.quality["distance"] == "surface" and r.quality["crowded"] == 0.0


def test_thinning_keeps_the_points_nearest_the_seed():
    """keep_mask: no two kept points crowd, every removed point crowds a kept point that
    comes before it; on a row of points 0.5 apart every other one goes."""
    rng = np.random.default_rng(3)
    pts = rng.random((3000, 3)) * [40, 40, 0]
    priority = rng.random(3000)
    pairs = crowded_pairs(pts, 1.0)
    keep = keep_mask(len(pts), pairs, priority)
    assert 0 < keep.sum() < len(pts)
    assert len(crowded_pairs(pts[keep], 1.0)) == 0
    kept = np.flatnonzero(keep)
    tree = quality.point_tree(pts[kept])
    for i in np.flatnonzero(~keep):
        near = [kept[j] for j in tree.query_ball_point(pts[i], 0.9 - 1e-12)]
        assert near and min(priority[j] for j in near) <= priority[i]
    line = np.c_[np.arange(11) * 0.5, np.zeros(11), np.zeros(11)]
    keep = keep_mask(11, crowded_pairs(line, 1.0), np.arange(11.0))
    assert keep.tolist() == [True, False] * 5 + [True]


def test_hex_coverage_counts_hex_cells():
    """The CAD run's coverage uses the hexagonal cell for a hex pattern (it used d², so a
    perfect hex pattern read 115 %)."""
    plate = Part.makeBox(20, 20, 5)
    top = [("Face6", plate.Faces[5])]
    sq = pattern_faces(top, Settings(pitch=0.5, layout="square")).quality
    hx = pattern_faces(top, Settings(pitch=0.5, layout="hex")).quality
    assert hx["layout"] == "hex" and sq["layout"] == "square"
    assert 0.95 < hx["coverage"] <= 1.01 and 0.95 < sq["coverage"] <= 1.01
    assert hx["points"] > 1.1 * sq["points"]


def test_a_hole_cut_into_a_pattern_is_filled_and_nothing_else_moves():
    """The product's own pattern on a plate, with every point within 2.2 d of the middle
    taken out: fill_holes puts points back inside that disc only, none closer than 0.9 d to
    another, each in the row of its nearest point right after it, and the holes figure
    drops back to what it was."""
    from freecad_micropattern.engine.ridges import fill_holes
    from freecad_micropattern.engine.samples import subset

    plate = Part.makeBox(30, 20, 2)
    d = 0.5
    r = pattern_faces([("Face6", plate.Faces[5])], Settings(pitch=d))
    topo, samples = r.engine.topology, r.engine.samples
    full = quality.measure(samples.points, d, topo, tri=samples.tri)
    centre = np.array([15.0, 10.0, 2.0])
    out = np.linalg.norm(samples.points - centre, axis=1) < 2.2 * d
    cut = subset(samples, ~out)
    holed = quality.measure(cut.points, d, topo, tri=cut.tri)
    assert holed["holes"] > 5 * max(full["holes"], 1e-4)
    filled, added = fill_holes(cut, topo, d, margin=0.5 * d)
    assert 0 < added <= out.sum() + 2 and len(filled.points) == len(cut.points) + added
    old_set = {tuple(p) for p in cut.points}
    new = np.array([tuple(p) not in old_set for p in filled.points])
    assert new.sum() == added
    assert np.all(np.linalg.norm(filled.points[new] - centre, axis=1) < 2.2 * d + 0.5 * d)
    assert len(crowded_pairs(filled.points, d)) == 0
    # the added points are on the plate's triangles (barycentric inside, point reproduced)
    corners = topo.mesh.vertices[topo.mesh.triangles[filled.tri]]
    assert np.allclose(np.einsum("ij,ijk->ik", filled.bary, corners), filled.points, atol=1e-9)
    assert filled.bary.min() > -1e-9
    # each added point follows a point of the same row (after other added ones)
    for i in np.flatnonzero(new):
        j = i
        while new[j]:
            j -= 1
        assert j >= 0 and filled.row[i] == filled.row[j] and filled.chain[i] == filled.chain[j]
    again = quality.measure(filled.points, d, topo, tri=filled.tri)
    assert again["holes"] < holed["holes"] / 3 and again["crowded"] == 0.0


@pytest.mark.parametrize("part", ["box", "glass", "filleted top"])
def test_the_compiled_smoothness_check_keeps_the_creases(part, box, monkeypatch):
    """The compiled check that no edge is sharp (a smooth mesh answered at once) leaves the
    creases as numpy finds them: none on the glass' freeform face or a tangent fillet, the
    same regions and pieces on a box."""
    from freecad_micropattern.cad.tessellate import tessellate_faces
    from freecad_micropattern.engine import build_topology

    if creases._nb is None:
        pytest.skip("numba is not installed")
    if part == "box":
        faces = [f for _, f in _box_faces(box)]
    elif part == "glass":
        faces = Part.read(os.path.join(SAMPLES, "glass.step")).Faces
    else:
        block = Part.makeBox(40, 30, 10)
        top = [e for e in block.Edges if abs(e.BoundBox.ZMin - 10) < 1e-6
               and abs(e.BoundBox.ZMax - 10) < 1e-6]
        faces = [f for f in block.makeFillet(3.0, top[:1]).Faces if f.CenterOfMass.z > 8.5]
    topo = build_topology(tessellate_faces(faces, 0.05).mesh)
    quick = creases._find(topo, 0.5, creases.CREASE_DEG)
    monkeypatch.setattr(creases, "_nb", None)
    plain = creases._find(topo, 0.5, creases.CREASE_DEG)
    assert (quick is None) == (plain is None) == (part != "box")
    if part == "box":
        for name in ("region", "a", "b", "sides"):
            assert np.array_equal(getattr(quick, name), getattr(plain, name))


def test_covered_asks_only_the_queries_it_is_told_to(box):
    """creases.covered with ``where``: the answers of the queries asked (copied out as the
    report did before) and False for the others, along the surface across the box's edges
    and, without creases, by the grid's first-point search; on the box pattern's own quality
    samples (its report's surface samples and points)."""
    from freecad_micropattern.engine import grid_search

    d = 2.0
    r = pattern_faces(_box_faces(box), Settings(pitch=d, direction="x"))
    topo = r.engine.topology
    found = creases.find(topo, d)
    samples, sample_tri, interior = quality.hole_samples_of(d, topo).arrays()
    tree = quality.point_tree(r.engine.points)
    grid = grid_search.grid_for(r.engine.points, quality.GRID_CELL * d)
    radius = 0.5 * d                       # some samples covered, some not
    for crease_set in (found, None):
        asked = creases.covered(crease_set, samples, sample_tri, r.engine.points, r.engine.tri,
                                tree, radius, grid, where=interior)
        inner = creases.covered(crease_set, samples[interior], sample_tri[interior],
                                r.engine.points, r.engine.tri, tree, radius, grid)
        np.testing.assert_array_equal(asked[interior], inner)
        assert not asked[~interior].any() and inner.any() and not inner.all()

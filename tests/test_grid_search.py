"""The hashed grid's nearest-point search (engine/grid_search.py) against scipy's k-d tree it
stands in for: the same distances to the last bit, on clouds at micron and metre scale, far
from the origin, with coincident points, far and non-finite queries; and the quality report
and the holes filled where rows meet the same with the grid as without it, on the patterns the
product makes from real STEP tessellations (with creases) and the bundled STL."""

import os

import numpy as np
import pytest
from cad_support import Part
from scipy.spatial import cKDTree

from freecad_micropattern.cad.tessellate import tessellate_faces
from freecad_micropattern.engine import Settings, build_topology, pattern, quality, read_mesh
from freecad_micropattern.engine import grid_search

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLES = os.path.join(ROOT, "resources", "samples")

pytestmark = pytest.mark.skipif(not grid_search.available(), reason="numba is not installed")


def _surface_cloud(n, scale, offset, rng, spread=1.0):
    """n points on a wavy sheet ``scale`` mm wide (``spread`` times that, about the same
    middle), moved ``offset`` mm off the origin."""
    uv = (rng.random((n, 2)) * spread - 0.5 * (spread - 1.0)) * scale
    z = 0.1 * scale * np.sin(6.0 * uv[:, 0] / scale) * np.cos(4.0 * uv[:, 1] / scale)
    return np.column_stack([uv, z]) + offset


def _same_as_tree(points, queries, radius, cell):
    grid = grid_search.grid_for(points, cell)
    dist, idx = grid.nearest(queries, radius)
    ref, ref_idx = cKDTree(points).query(queries, k=1, distance_upper_bound=radius)
    np.testing.assert_array_equal(dist, ref)
    found = np.isfinite(ref)
    np.testing.assert_array_equal(idx[~found], len(points))
    # ties aside the same point; at a tie a point at that same distance
    again = np.sqrt(((queries[found] - points[idx[found]]) ** 2).sum(axis=1))
    np.testing.assert_array_equal(again, dist[found])
    assert found.any() and (~found).any()
    return dist, idx


@pytest.mark.parametrize("scale, offset, radius_share, cell_share", [
    (0.05, 0.0, 0.8, 3.2),             # a 50 micron patch at sub-micron spacing
    (80.0, 0.0, 2.0, 3.2),
    (2000.0, -3.0e4, 0.8, 6.0),        # metre scale, far from the origin
    (80.0, 123.456, 2.0, 0.7),         # a search wider than the cubes (3-4 a side)
])
def test_the_same_nearest_points_as_the_k_d_tree(scale, offset, radius_share, cell_share):
    rng = np.random.default_rng(7)
    pts = _surface_cloud(20_000, scale, offset, rng)
    spacing = scale / np.sqrt(20_000)
    queries = _surface_cloud(60_000, scale, offset, rng, spread=1.1)
    _same_as_tree(pts, queries, radius_share * spacing, cell_share * spacing)


def test_nearest_other_point_with_coincident_points_and_the_fallback():
    rng = np.random.default_rng(3)
    pts = _surface_cloud(30_000, 40.0, 5.0, rng)
    pts[100:110] = pts[5]                           # ten copies of one point
    pts[-1] = [500.0, 500.0, 500.0]                 # one far from all: the tree's job
    d = 40.0 / np.sqrt(30_000)
    grid = grid_search.grid_for(pts, quality.GRID_CELL * d)
    tree = cKDTree(pts)
    dist, near = quality.nearest_other(pts, tree, within=2.0 * d, grid=grid)
    ref, ref_near = quality.nearest_other(pts, tree, within=2.0 * d)
    np.testing.assert_array_equal(dist, ref)
    assert np.all(near != np.arange(len(pts)))
    assert dist[5] == 0.0 and np.all(dist[100:110] == 0.0)
    assert np.isfinite(dist[-1]) and dist[-1] > 400.0
    np.testing.assert_array_equal(
        np.sqrt(((pts - pts[near]) ** 2).sum(axis=1)), dist)


def test_queries_outside_the_grid_and_not_finite():
    rng = np.random.default_rng(5)
    pts = _surface_cloud(5_000, 10.0, 0.0, rng)
    grid = grid_search.grid_for(pts, 1.0)
    far = np.array([[1e300, 0.0, 0.0], [-1e300, 5.0, 0.0], [np.nan, 1.0, 1.0],
                    [np.inf, 0.0, 0.0], [5.0, 5.0, 1e200], [2.0 ** 21 * 1.0 + 0.5, 0.5, 0.0]])
    dist, idx = grid.nearest(far, 0.5)
    assert np.all(np.isinf(dist)) and np.all(idx == len(pts))
    # a query just past the grid's edge still finds the point on the edge
    corner = pts[np.argmin(pts[:, 0])] - [0.3, 0.0, 0.0]
    dist, idx = grid.nearest(corner[None], 0.5)
    assert dist[0] == pytest.approx(0.3) and idx[0] == np.argmin(pts[:, 0])


def test_one_thread_and_many_give_the_same_answer(monkeypatch):
    rng = np.random.default_rng(11)
    pts = _surface_cloud(10_000, 20.0, 0.0, rng)
    queries = _surface_cloud(80_000, 20.0, 0.0, rng, spread=1.2)
    grid = grid_search.grid_for(pts, 0.6)
    many = grid.nearest(queries, 0.2)
    monkeypatch.setattr(grid_search, "PARALLEL_FROM", 10 ** 9)
    one = grid.nearest(queries, 0.2)
    for a, b in zip(many, one):
        np.testing.assert_array_equal(a, b)


def test_no_grid_where_it_cannot_serve(monkeypatch):
    rng = np.random.default_rng(2)
    pts = _surface_cloud(100, 1000.0, 0.0, rng)
    assert grid_search.grid_for(np.zeros((0, 3)), 1.0) is None
    assert grid_search.grid_for(pts, 0.0) is None
    assert grid_search.grid_for(pts, float("nan")) is None
    bad = pts.copy()
    bad[7, 1] = np.nan                               # a point nowhere: no cube for it
    assert grid_search.grid_for(bad, 10.0) is None
    bad[7, 1] = np.inf
    assert grid_search.grid_for(bad, 10.0) is None
    # a metre-wide cloud in cubes of a nanometre: more cubes than the key holds
    assert grid_search.grid_for(pts, 1e-6) is None
    monkeypatch.setattr(grid_search, "available", lambda: False)
    assert grid_search.grid_for(pts, 10.0) is None


def _step_pattern(name, deflection, pitch, rotate):
    shape = Part.read(os.path.join(SAMPLES, name))
    shape.rotate(*rotate)
    topo = build_topology(tessellate_faces(shape.Faces, deflection).mesh)
    return topo, pattern(topo, Settings(pitch=pitch), quality=False)


@pytest.mark.parametrize("source", ["seal.step", "arc.stl"])
def test_the_quality_report_is_the_same_without_the_grid(source, monkeypatch):
    if source.endswith(".step"):
        # four faces meeting at sharp edges: distances measured along the surface
        topo, r = _step_pattern(source, 0.01, 0.35, ((0, 0, 0), (1, 2, 3), 37.0))
    else:
        topo = build_topology(read_mesh(os.path.join(SAMPLES, source)))
        r = pattern(topo, Settings(pitch=0.3, method="slicing-chain"), quality=False)
    pts = np.delete(r.points, np.arange(0, len(r.points), 17), axis=0)   # holes to find
    tri = np.delete(r.tri, np.arange(0, len(r.tri), 17))
    with_grid, detail = quality.measure_detailed(pts, r.settings.pitch, topo, tri=tri)
    assert with_grid["holes"] > 0.005
    if source.endswith(".step"):
        assert with_grid["distance"] == "surface"
    monkeypatch.setattr(grid_search, "available", lambda: False)
    without, detail_ref = quality.measure_detailed(pts, r.settings.pitch, topo, tri=tri)
    assert with_grid == without
    np.testing.assert_array_equal(detail.nn, detail_ref.nn)
    np.testing.assert_array_equal(detail.holes, detail_ref.holes)


def test_the_default_pattern_is_the_same_without_the_grid(monkeypatch):
    # the geodesic rows fill the holes where rows meet by the same nearest-point search
    topo, r = _step_pattern("seal.step", 0.01, 0.5, ((0, 0, 0), (0.3, 1, 0.2), 23.0))
    monkeypatch.setattr(grid_search, "available", lambda: False)
    ref = pattern(topo, Settings(pitch=0.5))
    np.testing.assert_array_equal(r.points, ref.points)
    assert r.info["method"] == "geodesic"


@pytest.mark.parametrize("scale, offset, radius_share, cell_share", [
    (0.05, 0.0, 0.9, 3.2), (2000.0, -3.0e4, 0.9, 3.2), (80.0, 7.0, 2.5, 0.8)])
def test_the_same_close_pairs_as_the_k_d_tree(scale, offset, radius_share, cell_share):
    rng = np.random.default_rng(13)
    pts = _surface_cloud(60_000, scale, offset, rng)
    pts[:40] = pts[40]                               # coincident points pair up too
    spacing = scale / np.sqrt(60_000)
    grid = grid_search.grid_for(pts, cell_share * spacing)
    pairs = grid.pairs(radius_share * spacing)
    ref = cKDTree(pts).query_pairs(radius_share * spacing, output_type="ndarray")
    assert len(ref) > 1000 and np.all(pairs[:, 0] < pairs[:, 1])
    np.testing.assert_array_equal(np.unique(pairs, axis=0), np.unique(ref, axis=0))
    assert len(grid_search.grid_for(pts[:1], 1.0).pairs(1.0)) == 0


def test_nearest_other_point_in_each_of_its_searches():
    """Points with a neighbour within 1.25 d (the first search), within 2 d (the second) and
    farther (the tree): a lattice of pitch 1 with a point left alone in a hole."""
    g = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), axis=-1).reshape(-1, 2)
    hole = (np.abs(g[:, 0] - 5.5) < 2) & (np.abs(g[:, 1] - 5.5) < 2)        # 4 x 4 gone
    far = (np.abs(g[:, 0] - 5.5) < 4) & (np.abs(g[:, 1] - 5.5) < 4) & (g[:, 0] > 8)
    pts = np.column_stack([g[~hole & ~far], np.zeros(np.count_nonzero(~hole & ~far))])
    pts = np.vstack([pts, [[5.5, 5.5, 0.0], [5.5, 7.1, 0.0], [20.0, 20.0, 3.0]]])
    tree = cKDTree(pts)
    grid = grid_search.grid_for(pts, quality.GRID_CELL)
    dist, near = quality.nearest_other(pts, tree, within=2.0, grid=grid)
    ref, _ = quality.nearest_other(pts, tree, within=2.0)
    np.testing.assert_array_equal(dist, ref)
    assert dist[-3] == pytest.approx(1.6)           # the second search's
    assert dist[-1] > 10.0                          # the tree's
    assert np.count_nonzero(dist == 1.0) > 100      # the first search's


def test_any_point_within_is_a_finite_nearest():
    rng = np.random.default_rng(17)
    pts = _surface_cloud(20_000, 30.0, -4.0, rng)
    pts[:50] = pts[50]
    queries = np.vstack([_surface_cloud(70_000, 30.0, -4.0, rng, spread=1.3),
                         [[np.nan, 0.0, 0.0], [1e300, 0.0, 0.0]]])
    for cell, radius in ((0.7, 0.17), (0.2, 0.3), (3.0, 0.05)):
        grid = grid_search.grid_for(pts, cell)
        dist, _ = grid.nearest(queries, radius)
        hit = grid.any_within(queries, radius)
        np.testing.assert_array_equal(hit, np.isfinite(dist))
        assert hit.any() and (~hit).any()
        # only the queries asked for: the answers of those, False for the rest
        where = rng.random(len(queries)) < 0.6
        asked = grid.any_within(queries, radius, where=where)
        np.testing.assert_array_equal(asked, hit & where)
        np.testing.assert_array_equal(grid.any_within(queries[where], radius), hit[where])
        # in a spatial order (as the surface samples come), where most queries are answered
        # by the point found for the one before: the same answers
        order = cKDTree(queries[:-2], balanced_tree=False).indices
        np.testing.assert_array_equal(grid.any_within(queries[order], radius), hit[order])


def test_nearest_point_by_the_grid_then_the_tree():
    """The hole filling's nearest point of a gap: the grid's within a bound, the tree's past
    it (queries far off the cloud, inside it, none at all): the k-d tree's distances, and
    the tree is not built when the grid answers every query."""
    rng = np.random.default_rng(5)
    pts = _surface_cloud(30_000, 20.0, 1.0, rng)
    queries = np.vstack([_surface_cloud(5_000, 20.0, 1.0, rng, spread=1.5),
                         [[300.0, -40.0, 2.0]]])
    grid = grid_search.grid_for(pts, 0.4)
    ref_d, ref_i = cKDTree(pts).query(queries)
    tree = quality.LazyTree(pts)
    dist, idx = quality.nearest_point(queries, tree, grid, 0.3)
    np.testing.assert_array_equal(dist, ref_d)
    np.testing.assert_array_equal(idx, ref_i)
    assert tree._tree is not None and np.count_nonzero(ref_d > 0.3) > 10
    near = queries[ref_d < 0.3]
    tree = quality.LazyTree(pts)
    np.testing.assert_array_equal(quality.nearest_point(near, tree, grid, 0.3)[0],
                                  ref_d[ref_d < 0.3])
    assert tree._tree is None
    np.testing.assert_array_equal(quality.nearest_point(queries, tree, None)[0], ref_d)
    assert len(quality.nearest_point(queries[:0], tree, grid, 0.3)[0]) == 0


def test_any_point_within_the_reports_own_samples():
    """The holes figure's question on what the product makes: a pattern's points and the
    surface samples of its report (spatially sorted, most answered by the point found for
    the sample before), with a strip of points taken away so that some have none."""
    res = pattern(read_mesh(os.path.join(SAMPLES, "glass.stl")),
                  Settings(pitch=1.0, method="slicing-chain", direction="y"), quality=False)
    pts = res.points[np.abs(res.points[:, 0] - np.median(res.points[:, 0])) > 2.0]
    samples, _, interior = quality.hole_samples_of(1.0, res.topology).arrays()
    radius = quality.HOLE_RADIUS * 1.0
    grid = grid_search.grid_for(pts, quality.GRID_CELL * 1.0)
    hit = grid.any_within(samples, radius)
    dist, _ = cKDTree(pts).query(samples, distance_upper_bound=radius)
    np.testing.assert_array_equal(hit, np.isfinite(dist) & (dist < radius))
    assert 0.01 < 1.0 - hit.mean() < 0.5
    np.testing.assert_array_equal(grid.any_within(samples, radius, where=interior),
                                  hit & interior)


@pytest.mark.parametrize("scale, offset, cell_share", [
    (0.05, 0.0, 3.2), (80.0, 123.456, 3.2), (2000.0, -3.0e4, 6.0), (80.0, 0.0, 0.7)])
def test_hints_change_no_nearest_point(scale, offset, cell_share):
    """Hinted searches (the points' neighbours in their own order, random points, hints
    beyond the radius, coincident and equidistant points, no hint) give the unhinted
    answers: the same distances and indices, ties to the lowest index."""
    rng = np.random.default_rng(11)
    n = 20_000
    pts = _surface_cloud(n, scale, offset, rng)
    pts[100:110] = pts[99]                                     # coincident points
    grid_pts = np.round(pts / (scale / 50.0)) * (scale / 50.0)   # many equal distances
    spacing = scale / np.sqrt(n)
    for cloud in (pts, grid_pts):
        grid = grid_search.grid_for(cloud, cell_share * spacing)
        own = np.arange(n)
        for hint in (np.stack([own - 1, np.where(own + 1 < n, own + 1, -1)], axis=1),
                     rng.integers(-1, n, size=(n, 3)), np.full((n, 1), -1)):
            for radius in (0.8 * spacing, 2.0 * spacing):
                plain = grid.nearest(cloud, radius, skip=own)
                hinted = grid.nearest(cloud, radius, skip=own, hint=hint)
                np.testing.assert_array_equal(hinted[0], plain[0])
                np.testing.assert_array_equal(hinted[1], plain[1])
    with pytest.raises(ValueError):
        grid.nearest(cloud[:2], spacing, hint=np.array([[0], [n]]))


def test_a_runs_grid_is_kept_per_points_array():
    """grid_kept hands the grid of the same points array (or a view of it) back from the
    run's cache, makes a new one for other points (even equal ones elsewhere), and keeps
    nothing without a cache."""
    rng = np.random.default_rng(3)
    pts = _surface_cloud(5000, 10.0, 0.0, rng)
    cache = {}
    grid = grid_search.grid_kept(pts, 0.5, cache)
    assert grid_search.grid_kept(pts.reshape(-1, 3), 0.5, cache) is grid
    assert grid_search.grid_kept(pts.copy(), 0.5, cache) is not grid
    assert grid_search.grid_kept(pts, 0.7, cache) is not grid
    assert grid_search.grid_kept(pts, 0.5, None) is not grid
    d, i = grid_search.grid_kept(pts, 0.5, cache).nearest(pts[:10], 0.2)
    np.testing.assert_array_equal(i, np.arange(10))


def test_a_far_querys_cubes_are_clipped_before_they_are_integers():
    """A query at 1e300 mm: its cube bounds are clipped to the grid as floats (int() of a
    float past int64 is no number; the searches once relied on range() of that being empty)."""
    lo = np.zeros(3)
    a0, a1, a2, b0, b1, b2 = grid_search._cubes(1e300, -1e300, 0.0, 0.1, lo, 0.5)
    top = grid_search.MAX_CELLS_PER_AXIS
    assert (a0, b0) == (top, top) and (a1, b1) == (0, -1) and (a2, b2) == (0, 0)

"""The holes figure's samples placed only where needed (engine/hole_scan.py) and the compiled
distance to the boundary within a reach (engine/boundary_distance.py): the same figures,
samples and distances as placing every sample and asking the k-d tree, on what the product
makes (its patterns of the bundled STL files, with points taken out so that there are holes)
and on FreeCAD's tessellation of real parts (a seal face with its seam, a filleted box)."""

import json
import os

import numpy as np
import pytest

from cad_support import Part  # noqa: F401  (FreeCAD first)
from cli_support import SAMPLES
from freecad_micropattern.cad import pattern_faces, select_faces
from freecad_micropattern.engine import (Settings, boundary_distance, grid_search, hole_scan,
                                         pattern, quality, read_mesh, surface_sampling)

pytestmark = pytest.mark.skipif(not grid_search.available(), reason="numba is not installed")


def _holed(points, share, seed):
    """The points with a random ``share`` of them taken out (holes of one and more cells)."""
    keep = np.random.default_rng(seed).random(len(points)) >= share
    return points[keep], keep


def _by_every_sample(pts, d, topology, made):
    """The holes figures and detail as before hole_scan: every sample placed, asked of the
    points' k-d tree (no grid)."""
    tree = quality.point_tree(pts) if len(pts) else None
    return quality._holes(tree, d, topology, topology.mesh.area(), made, None, pts, None, None)


def _same_report(a, b):
    assert json.dumps(a[0], sort_keys=True) == json.dumps(b[0], sort_keys=True)
    for key in ("holes", "hole_tri", "margin", "margin_tri"):
        np.testing.assert_array_equal(getattr(a[1], key), getattr(b[1], key))
    np.testing.assert_array_equal(a[1].regions.label, b[1].regions.label)


@pytest.mark.parametrize("name, d, share", [
    ("glass.stl", 0.5, 0.05), ("glass.stl", 2.0, 0.0), ("arc.stl", 0.4, 0.2),
    ("arc.stl", 3.0, 0.5), ("plane.stl", 0.5, 0.1)])
def test_the_scan_gives_the_figures_of_every_sample_placed(name, d, share):
    """The report of a pattern the engine made, with points taken out: its holes figures,
    hole samples, margin samples and regions are those of every sample placed and asked of
    the k-d tree (the plane's two CAD triangles hold hundreds of thousands of samples each,
    the glass' 47 k real facets a few dozen)."""
    res = pattern(read_mesh(os.path.join(SAMPLES, name)),
                  Settings(pitch=d, method="slicing-chain", direction="x"), quality=False)
    pts, _ = _holed(res.points, share, 7)
    topo = res.topology
    made = quality.hole_samples_of(d, topo)
    grid = grid_search.grid_for(pts, quality.GRID_CELL * d)
    assert grid is not None and len(pts) > 10          # the scan's path, not the fallback
    scan = quality._holes(quality.LazyTree(pts), d, topo, topo.mesh.area(), made, None, pts,
                          None, grid)
    _same_report(scan, _by_every_sample(pts, d, topo, made))
    assert scan[0]["surface_samples"] == made.n > 10_000
    if share:
        assert scan[0]["hole_samples"] > 0 and len(scan[1].regions) > 0
    # and in the whole report as measure_detailed makes it (the grid and the scan there)
    whole = quality.measure(pts, d, topo)
    assert {k: whole[k] for k in scan[0]} == scan[0]


def test_uncovered_samples_are_those_the_grid_finds_no_point_for():
    """hole_scan.uncovered: the samples (in and out of the margin) farther than the radius
    from every point, with their coordinates and triangles, as the grid's any_within says of
    every sample placed; at radii where none, some and most are covered."""
    res = pattern(read_mesh(os.path.join(SAMPLES, "glass.stl")),
                  Settings(pitch=1.0, method="slicing-chain", direction="y"), quality=False)
    pts, _ = _holed(res.points, 0.1, 3)
    made = quality.hole_samples_of(1.0, res.topology)
    samples, tri, _ = made.arrays()
    grid = grid_search.grid_for(pts, quality.GRID_CELL)
    for radius in (0.05, 0.8, 3.0):
        want = np.flatnonzero(~grid.any_within(samples, radius))
        index, at, on = hole_scan.uncovered(made, grid, radius)
        np.testing.assert_array_equal(index, want)
        np.testing.assert_array_equal(at, samples[want])
        np.testing.assert_array_equal(on, tri[want])
    assert 0 < len(hole_scan.uncovered(made, grid, 0.8)[0]) < made.n


def test_samples_placed_for_some_triangles_are_those_placed_for_all(monkeypatch):
    """place_some: the samples of a few visited triangles (in any order, with repeats and
    none), with their indices, the same numbers place puts at those indices; in threads, in
    one and by numpy without numba; the plan placed again and again is not changed."""
    mesh = read_mesh(os.path.join(SAMPLES, "glass.stl"))
    plan = surface_sampling.plan_samples(mesh, 0.1, max_samples=500_000, seed=4)
    every, every_tri = surface_sampling.place(mesh, plan)
    rng = np.random.default_rng(5)
    for vs, share_from, nb in ((rng.choice(len(plan.counts), 4000), 1, surface_sampling._nb),
                               (np.arange(len(plan.counts))[::-1], 10 ** 9,
                                surface_sampling._nb),
                               (np.zeros(0), 1, surface_sampling._nb),
                               (rng.choice(len(plan.counts), 4000), 1, None),
                               (np.arange(len(plan.counts)), 1, None)):
        monkeypatch.setattr(surface_sampling, "PARALLEL_FROM", share_from)
        monkeypatch.setattr(surface_sampling, "_nb", nb)
        pts, tri, index = surface_sampling.place_some(mesh, plan, vs)
        assert len(index) == plan.counts[vs.astype(np.int64)].sum()
        np.testing.assert_array_equal(pts, every[index])
        np.testing.assert_array_equal(tri, every_tri[index])
    again = surface_sampling.place(mesh, plan)             # numpy, after all the above
    np.testing.assert_array_equal(again[0], every)


def test_hole_samples_without_numba_are_the_same(monkeypatch):
    """Without numba every sample is placed and asked as before: the same samples, margin
    and figures as the compiled path's (which places only the margin's)."""
    res = pattern(read_mesh(os.path.join(SAMPLES, "arc.stl")),
                  Settings(pitch=0.5, method="slicing-chain", direction="y"), quality=False)
    compiled = quality._make_hole_samples(0.5, res.topology, 0, None)
    with monkeypatch.context() as m:
        m.setattr(hole_scan, "_nb", None)
        m.setattr(surface_sampling, "_nb", None)
        m.setattr(grid_search, "available", lambda: False)
        plain = quality._make_hole_samples(0.5, res.topology, 0, None)
        figures = quality.measure(res.points, 0.5, res.topology)
    for a, b in zip(compiled.arrays(), plain.arrays()):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(compiled.margin, plain.margin)
    np.testing.assert_array_equal(compiled.margin_points, plain.margin_points)
    assert json.dumps(figures, sort_keys=True) == json.dumps(
        quality.measure(res.points, 0.5, res.topology), sort_keys=True)


def _tree_distances(samples, seg, resolution, reach, monkeypatch):
    """distance_to_segments by the k-d tree path (the grid refused)."""
    with monkeypatch.context() as m:
        m.setattr(grid_search, "grid_for", lambda *a: None)
        return boundary_distance.distance_to_segments(samples, seg, resolution, reach)


@pytest.mark.parametrize("name, d", [("glass.stl", 0.05), ("glass.stl", 3.0),
                                     ("arc.stl", 0.5), ("plane.stl", 2.0)])
def test_distances_within_a_reach_by_the_grid_are_the_trees(name, d, monkeypatch):
    """Within a reach the compiled loop measures the same distances as the k-d tree's
    widening queries (to rounding: the sums in another order), and the same samples are
    beyond it; on the report's own samples of the bundled parts, at reaches from a tenth of
    the pitch to five pitches."""
    from freecad_micropattern.engine.topology import build_topology

    topo = build_topology(read_mesh(os.path.join(SAMPLES, name)))
    seg = topo.boundary_segments()
    samples, _ = surface_sampling.sample_surface(topo.mesh, d / 4, max_samples=300_000, seed=2)
    resolution = boundary_distance.boundary_resolution(topo, d)
    for reach in (0.1 * d, 0.75 * d, 5.0 * d):
        got = boundary_distance.distance_to_segments(samples, seg, resolution, reach)
        want = _tree_distances(samples, seg, resolution, reach, monkeypatch)
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
        near = np.isfinite(want)
        assert near.any() and not near.all() or reach == 5.0 * d
        np.testing.assert_allclose(got[near], want[near], rtol=0, atol=1e-12)
        assert np.all(got[near] <= reach)


def test_distances_within_a_reach_of_a_skew_polyline(monkeypatch):
    """Samples around a random 3-D polyline (segments of every direction, a boundary no mesh
    made): the compiled loop against the exact point-to-segment distances, at a fine and a
    coarse resolution."""
    rng = np.random.default_rng(12)
    corners = np.cumsum(rng.normal(0, 1, (60, 3)), axis=0)
    seg = np.stack([corners[:-1], corners[1:]], axis=1)
    samples = corners.mean(axis=0) + rng.normal(0, 3, (20_000, 3))
    ab = seg[:, 1] - seg[:, 0]
    ap = samples[:, None, :] - seg[None, :, 0]
    t = np.clip(np.einsum("ijk,jk->ij", ap, ab) / np.einsum("jk,jk->j", ab, ab), 0, 1)
    exact = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    for resolution, reach in ((0.01, 0.5), (2.0, 1.5)):
        got = boundary_distance.distance_to_segments(samples, seg, resolution, reach)
        inside = exact <= reach
        np.testing.assert_allclose(got[inside], exact[inside], rtol=0, atol=1e-12)
        # beyond the reach: inf (a sample within rounding of the reach may go either way)
        assert np.all(np.isinf(got[exact > reach + 1e-12]))


def test_real_parts_report_as_before():
    """FreeCAD's tessellation of real parts through pattern_faces: a seal's cylinder face
    (its seam inside the face) and a filleted box's top with its fillets (creases: the
    report measures along the surface there, every sample placed); the scan's report, from
    the run's own points with a few taken out, is every sample's."""
    seal = select_faces(Part.read(os.path.join(SAMPLES, "seal.step")), "Face1")
    block = Part.makeBox(30, 20, 10)
    top_edges = [e for e in block.Edges if min(v.Point.z for v in e.Vertexes) > 9.9]
    box = block.makeFillet(2.0, top_edges)
    faces = [("Face%d" % (i + 1), f) for i, f in enumerate(box.Faces)
             if f.CenterOfMass.z > 7.0]
    for chosen, d in ((seal, 0.5), (faces, 0.8)):
        r = pattern_faces(chosen, Settings(pitch=d))
        topo = r.engine.topology
        pts, keep = _holed(r.engine.points, 0.03, 11)
        tri = r.engine.tri[keep]
        made = quality.hole_samples_of(d, topo)
        found = quality.creases.find(topo, d)
        grid = grid_search.grid_for(pts, quality.GRID_CELL * d)
        tree = quality.point_tree(pts)
        scan = quality._holes(tree, d, topo, topo.mesh.area(), made, found, pts,
                              tri if found is not None else None, grid)
        if found is None:
            _same_report(scan, _by_every_sample(pts, d, topo, made))
        else:
            ref = quality._holes(tree, d, topo, topo.mesh.area(), made, found, pts, tri, None)
            _same_report(scan, ref)
        assert scan[0]["hole_samples"] > 0
        assert (found is None) == (chosen is seal)      # both paths of the report tried

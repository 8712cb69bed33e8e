"""Tests of engine.quality: the uniformity figures of docs/architecture.md."""

import json
import math
import os

import numpy as np
import pytest

from freecad_micropattern.engine.mesh import TriMesh
from freecad_micropattern.engine.quality import (
    boundary_resolution, distance_to_boundary, hole_sample_target, measure,
    nearest_neighbour_distances, sample_surface)
from freecad_micropattern.engine.topology import build_topology


def rect_mesh(width, height, nx=2, ny=2):
    """Flat rectangle [0, width] x [0, height] at z = 0 as 2·nx·ny triangles."""
    xs = np.linspace(0.0, width, nx + 1)
    ys = np.linspace(0.0, height, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    verts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    vid = np.arange(gx.size).reshape(nx + 1, ny + 1)
    a, b = vid[:-1, :-1].ravel(), vid[1:, :-1].ravel()
    c, e = vid[1:, 1:].ravel(), vid[:-1, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)])
    return TriMesh(verts, tris)


def square_grid(nx, ny, d):
    """nx x ny points at pitch d with margin d/2 inside [0, nx d] x [0, ny d]."""
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * d, (np.arange(ny) + 0.5) * d, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)


def hex_grid(nx, ny, d):
    """Hexagonal lattice, rows (√3/2) d apart, filling [0, nx d] x [0, ny (√3/2) d] exactly."""
    h = math.sqrt(3.0) / 2.0 * d
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    x = (i + 0.25 + 0.5 * (j % 2)) * d
    y = (j + 0.5) * h
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)


#: The report's entries that name places (dicts and lists of plain values).
NESTED = ("worst_region", "hole_regions_largest")


def _plain(value):
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or type(value) in (int, float, str)


def assert_plain_json(result):
    json.dumps(result)
    for key, value in result.items():
        if key in NESTED:
            assert _plain(value), (key, value)
        else:
            assert value is None or type(value) in (int, float, str), (key, type(value))


# --- nearest neighbours ------------------------------------------------------

def test_nearest_neighbour_distances():
    pts = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [3, 4, 0.0]])
    assert np.allclose(nearest_neighbour_distances(pts), [1, 1, 2, 4])
    assert np.all(np.isinf(nearest_neighbour_distances(pts[:1])))
    assert nearest_neighbour_distances(np.zeros((0, 3))).shape == (0,)


# --- the perfect square grid -------------------------------------------------

D = 1.0
NX, NY = 100, 80


@pytest.fixture(scope="module")
def plate():
    return build_topology(rect_mesh(NX * D, NY * D))


def test_perfect_square_grid(plate):
    pts = square_grid(NX, NY, D)
    r = measure(pts, D, plate)
    assert_plain_json(r)
    area = NX * NY * D * D
    assert r["points"] == NX * NY
    assert r["area_mm2"] == pytest.approx(area, rel=1e-12)
    assert r["coverage"] == pytest.approx(len(pts) * D * D / area, rel=1e-12)
    assert r["coverage"] == pytest.approx(1.0, rel=1e-12)
    assert r["expected_points"] == pytest.approx(NX * NY, rel=1e-12)
    assert r["within5"] == 1.0
    assert r["crowded"] == 0.0
    assert r["duplicates"] == 0
    assert r["nn_min"] == pytest.approx(D, rel=1e-12)
    assert r["nn_max"] == pytest.approx(D, rel=1e-12)
    assert r["nn_median_rel"] == pytest.approx(1.0, rel=1e-12)
    assert r["holes"] == 0.0
    assert r["hole_samples"] == 0
    # interior = the plate shrunk by 0.75 d on every side
    interior = (NX - 1.5) * (NY - 1.5) * D * D
    assert r["interior_area_mm2"] == pytest.approx(interior, rel=2e-3)
    assert r["surface_samples"] >= 0.99 * hole_sample_target(area, D)   # ~30 per point
    assert r["interior_samples"] / r["surface_samples"] == pytest.approx(interior / area, rel=2e-3)
    assert r["hole_sample_spacing_mm"] <= D / 3


def test_block_removed_gives_matching_holes(plate):
    pts = square_grid(NX, NY, D)
    b = 40                                    # b x b points removed in the middle
    i0, j0 = 30, 20
    ij = np.round(pts[:, :2] / D - 0.5).astype(int)
    gone = (ij[:, 0] >= i0) & (ij[:, 0] < i0 + b) & (ij[:, 1] >= j0) & (ij[:, 1] < j0 + b)
    r = measure(pts[~gone], D, plate)
    removed = b * b * D * D
    assert r["points"] == NX * NY - b * b
    assert r["holes"] == pytest.approx(removed / r["interior_area_mm2"], rel=0.03)
    # The hole is the block minus the 0.8 d disks of the points around it: per
    # side 0.2 d in from the block edge, plus the bulge between two disks,
    # ∫(0.8 - √(0.64 - y²)) dy over |y| ≤ 1/2 = 0.0557 d.
    bulge = 0.8 - (0.5 * math.sqrt(0.64 - 0.25) + 0.64 * math.asin(0.625))
    side = (b - 0.6 + 2 * bulge) * D
    assert r["holes_area_mm2"] == pytest.approx(side * side, rel=3e-3)
    assert r["holes"] == pytest.approx(r["hole_samples"] / r["interior_samples"], rel=1e-12)
    assert r["within5"] == 1.0 and r["crowded"] == 0.0


def test_hex_lattice():
    nx, ny = 90, 100
    h = math.sqrt(3.0) / 2.0 * D
    topo = build_topology(rect_mesh(nx * D, ny * h, 3, 2))
    pts = hex_grid(nx, ny, D)
    r = measure(pts, D, topo, layout="hex")
    assert r["layout"] == "hex"
    assert r["coverage"] == pytest.approx(1.0, rel=1e-12)
    assert r["expected_points"] == pytest.approx(nx * ny, rel=1e-12)
    assert r["nn_min"] == pytest.approx(D, rel=1e-9)
    assert r["nn_max"] == pytest.approx(D, rel=1e-9)
    assert r["within5"] == 1.0 and r["crowded"] == 0.0
    assert r["holes"] == 0.0
    # The same points read as a square lattice: cell d² instead of (√3/2) d².
    sq = measure(pts, D, topo, layout="square", hole_samples=10_000)
    assert sq["coverage"] == pytest.approx(2.0 / math.sqrt(3.0), rel=1e-12)


def test_hex_lattice_with_margin_loses_a_boundary_strip():
    # Lattice 2 d inside a bigger plate: coverage drops by the strip area.
    nx, ny = 60, 70
    h = math.sqrt(3.0) / 2.0 * D
    w, hh = nx * D + 4 * D, ny * h + 4 * D
    topo = build_topology(rect_mesh(w, hh))
    pts = hex_grid(nx, ny, D) + [2 * D, 2 * D, 0]
    r = measure(pts, D, topo, layout="hex", hole_samples=50_000)
    assert r["coverage"] == pytest.approx(nx * ny * h * D / (w * hh), rel=1e-12)
    assert r["coverage"] < 0.95
    assert r["holes"] > 0.0


def test_crowding_and_duplicates(plate):
    pts = square_grid(NX, NY, D)
    doubled = np.concatenate([pts, pts])
    r = measure(doubled, D, plate, hole_samples=10_000)
    assert r["duplicates"] == 2 * len(pts)
    assert r["crowded"] == 1.0
    assert r["within5"] == 0.0
    assert r["nn_min"] == 0.0
    assert r["coverage"] == pytest.approx(2.0, rel=1e-12)
    assert r["holes"] == 0.0

    # Shift column 10 by 0.2 d towards column 11: both columns crowded at 0.8 d.
    jit = pts.copy()
    col = np.isclose(jit[:, 0], 10.5 * D)
    jit[col, 0] += 0.2 * D
    r = measure(jit, D, plate, hole_samples=10_000)
    assert r["duplicates"] == 0
    assert r["crowded"] == pytest.approx(2 * NY / len(pts), rel=1e-12)
    assert r["within5"] == pytest.approx(1 - 2 * NY / len(pts), rel=1e-12)
    assert r["nn_min"] == pytest.approx(0.8 * D, rel=1e-9)

    # A near-duplicate (1e-12 mm apart) counts; 1e-6 mm apart does not.
    near = np.concatenate([pts[:5], pts[:1] + [1e-12, 0, 0], pts[1:2] + [1e-6, 0, 0]])
    assert measure(near, D, plate, hole_samples=1000)["duplicates"] == 2


def test_empty_and_single_point(plate):
    r = measure(np.zeros((0, 3)), D, plate, hole_samples=20_000)
    assert_plain_json(r)
    assert r["points"] == 0 and r["coverage"] == 0.0
    assert r["nn_min"] is None and r["nn_median"] is None and r["within5"] is None
    assert r["crowded"] is None and r["duplicates"] == 0
    assert r["holes"] == 1.0
    assert r["holes_area_mm2"] == pytest.approx(r["interior_area_mm2"])

    one = measure(np.array([[50.0, 40.0, 0.0]]), D, plate, hole_samples=20_000)
    assert_plain_json(one)
    assert one["points"] == 1
    assert one["coverage"] == pytest.approx(D * D / (NX * NY * D * D))
    assert one["nn_max"] is None and one["within5"] is None
    assert 0.99 < one["holes"] < 1.0


def test_bad_settings(plate):
    with pytest.raises(ValueError):
        measure(square_grid(2, 2, D), D, plate, layout="triangle")
    with pytest.raises(ValueError):
        measure(square_grid(2, 2, D), 0.0, plate)


def test_exact_figures(plate):
    pts = square_grid(10, 10, D)
    dev = np.linspace(0.0, 2e-6, len(pts))
    ang = np.full(len(pts), 0.004)
    ang[7] = 0.03
    r = measure(pts, D, plate, exact={"deviation": dev, "normal_error_deg": ang},
                hole_samples=5000)
    assert_plain_json(r)
    assert r["deviation_max"] == pytest.approx(2e-6)
    assert r["deviation_mean"] == pytest.approx(1e-6)
    assert r["normal_error_max_deg"] == pytest.approx(0.03)
    assert r["normal_error_mean_deg"] == pytest.approx((99 * 0.004 + 0.03) / 100)
    only = measure(pts, D, plate, exact={"deviation": dev}, hole_samples=5000)
    assert "deviation_max" in only and "normal_error_max_deg" not in only
    assert "deviation_max" not in measure(pts, D, plate, hole_samples=5000)


# --- distance to the boundary ------------------------------------------------

def square_border_distance(p):
    """Analytic distance from points (n, 3) to the border of the unit square at z = 0."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    inside = (x >= 0) & (x <= 1) & (y >= 0) & (y <= 1)
    d_in = np.minimum.reduce([x, 1 - x, y, 1 - y])
    dx = np.maximum.reduce([-x, x - 1, np.zeros_like(x)])
    dy = np.maximum.reduce([-y, y - 1, np.zeros_like(y)])
    planar = np.where(inside, d_in, np.hypot(dx, dy))
    return np.hypot(planar, z)


@pytest.mark.parametrize("resolution", [1e-300, 0.01, 0.3, 5.0])
def test_distance_to_boundary_unit_square(resolution):
    topo = build_topology(rect_mesh(1.0, 1.0, 4, 3))
    rng = np.random.default_rng(3)
    inside = np.column_stack([rng.random((2000, 2)), np.zeros(2000)])
    lifted = np.column_stack([rng.random((500, 2)), rng.normal(0, 0.5, 500)])
    outside = np.column_stack([rng.uniform(-2, 3, (2000, 2)), rng.normal(0, 0.1, 2000)])
    p = np.concatenate([inside, lifted, outside, [[0.5, 0.5, 0.0], [0.0, 0.0, 0.0]]])
    got = distance_to_boundary(p, topo, resolution)
    assert np.allclose(got, square_border_distance(p), rtol=0, atol=1e-12)
    assert got[-2] == pytest.approx(0.5) and got[-1] == 0.0


def test_boundary_resolution_is_never_coarser_than_the_boundary_edges():
    """Half the pitch, or the boundary edges' median length when shorter (a coarse pitch
    widened the exact query again and again); the distances are exact at any resolution
    (the test above)."""
    topo = build_topology(rect_mesh(1.0, 1.0, 4, 3))
    edges = np.linalg.norm(np.diff(topo.boundary_segments(), axis=1)[:, 0], axis=1)
    assert boundary_resolution(topo, 0.2) == pytest.approx(0.1)
    assert boundary_resolution(topo, 5.0) == pytest.approx(float(np.median(edges)))


def test_distance_to_boundary_max_distance():
    topo = build_topology(rect_mesh(1.0, 1.0, 4, 3))
    rng = np.random.default_rng(4)
    p = np.column_stack([rng.random((5000, 2)), np.zeros(5000)])
    exact = square_border_distance(p)
    got = distance_to_boundary(p, topo, 0.1, max_distance=0.2)
    near = exact <= 0.2
    assert np.allclose(got[near], exact[near], rtol=0, atol=1e-12)
    assert np.all(np.isinf(got[~near]))


@pytest.mark.parametrize("name", ["glass.stl", "arc.stl", "plane.stl"])
def test_triangles_far_from_the_boundary_hold_nothing_within_the_reach(name):
    """A triangle called far from the boundary (what the report's margin skips) holds no
    surface sample and no pattern point within the reach: the distances of what lies on far
    triangles are all beyond it, for the report's surface samples and a pattern's points, at
    reaches below, near and above the triangles' size (the plane's two long CAD triangles
    span the whole face); the margin hole_scan makes from the near triangles alone is the
    one every sample's distance gives."""
    from freecad_micropattern.engine import Settings, hole_scan, pattern, read_mesh
    from freecad_micropattern.engine.boundary_distance import near_boundary_triangles

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    topo = build_topology(read_mesh(os.path.join(root, "resources", "samples", name)))
    samples, tri = sample_surface(topo.mesh, 0.2, seed=3)
    res = pattern(topo, Settings(pitch=0.4, method="slicing-chain", direction="y"),
                  quality=False)
    skipped = 0
    for reach in (0.3, 0.05, 2.0, 25.0, 0.3):          # the last one kept from the first
        for p, t in ((samples, tri), (res.points, res.tri)):
            far = ~near_boundary_triangles(topo, reach)[t]
            assert not np.any(distance_to_boundary(p[far], topo, 0.1, max_distance=reach)
                              <= reach)
            skipped += int(np.count_nonzero(far))
        made = hole_scan.make(topo, 0.2, None, 3, reach, 0.1)
        want = np.flatnonzero(distance_to_boundary(samples, topo, 0.1, max_distance=reach)
                              <= reach)
        np.testing.assert_array_equal(made.margin, want)
        np.testing.assert_array_equal(made.margin_points, samples[want])
    if name == "glass.stl":                    # the arc's and plane's triangles reach across
        assert skipped > 0                      # the shortcut was taken


def test_distance_to_boundary_closed_meshes():
    tet = TriMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                  [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    topo = build_topology(tet)
    assert len(topo.boundary_edges) == 0
    d = distance_to_boundary(np.random.default_rng(0).random((100, 3)), topo, 0.1)
    assert d.shape == (100,) and np.all(np.isinf(d))
    r = measure(np.array([[0.2, 0.2, 0.0], [0.25, 0.25, 0.5]]), 0.1, topo, hole_samples=4000)
    assert r["interior_samples"] == r["surface_samples"]     # no boundary: all interior
    assert r["interior_area_mm2"] == pytest.approx(tet.area())


# --- surface sampling --------------------------------------------------------

def two_triangles():
    """A small and a 100x larger right triangle, disjoint."""
    verts = [[0, 0, 0], [1, 0, 0], [0, 1, 0],
             [5, 0, 0], [15, 0, 0], [5, 10, 0]]
    return TriMesh(np.array(verts, float), [[0, 1, 2], [3, 4, 5]])


def test_sample_surface_area_uniform():
    mesh = two_triangles()
    areas = mesh.triangle_areas()                       # 0.5 and 50
    spacing = math.sqrt(mesh.area() / 101_000)
    s, tri = sample_surface(mesh, spacing, seed=1)
    assert s.shape == (101_000, 3) and tri.shape == (101_000,)
    counts = np.bincount(tri, minlength=2)
    assert np.all(np.abs(counts - 101_000 * areas / areas.sum()) <= 1)

    # every sample lies in its triangle
    c = mesh.corners()[tri]
    m = np.stack([c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]], axis=2)[:, :2]
    st = np.linalg.solve(m, (s - c[:, 0])[:, :2, None])[:, :, 0]
    assert np.all(st >= -1e-12) and np.all(st.sum(axis=1) <= 1 + 1e-12)
    assert np.allclose(s[:, 2], 0.0)

    # chi-square over 10 strips parallel to the hypotenuse (shares (1-i/10)² - ...)
    for k in range(2):
        lam = 1.0 - st[tri == k].sum(axis=1)           # barycentric weight of corner 0
        observed = np.histogram(lam, bins=10, range=(0, 1))[0]
        edges = np.linspace(0, 1, 11)
        share = (1 - edges[:-1]) ** 2 - (1 - edges[1:]) ** 2
        expected = share * observed.sum()
        chi2 = float(((observed - expected) ** 2 / expected).sum())
        assert chi2 < 27.9                              # p = 0.001 at 9 degrees of freedom
        # and a 2-D check: a 10 x 10 grid of cells over the leg square
        h2 = np.histogram2d(st[tri == k, 0], st[tri == k, 1], bins=10, range=[[0, 1], [0, 1]])[0]
        below = np.add.outer(np.arange(10), np.arange(10)) <= 8     # cells wholly inside
        full = h2[below]
        exp_full = observed.sum() * 2 * 0.01
        assert np.all(np.abs(full - exp_full) < 5 * math.sqrt(exp_full))


def test_sample_surface_deterministic_and_capped():
    mesh = two_triangles()
    a, ta = sample_surface(mesh, 0.1, seed=7)
    b, tb = sample_surface(mesh, 0.1, seed=7)
    c, _ = sample_surface(mesh, 0.1, seed=8)
    assert np.array_equal(a, b) and np.array_equal(ta, tb)
    assert a.shape == c.shape and not np.array_equal(a, c)
    assert len(a) == round(mesh.area() / 0.01)
    capped, _ = sample_surface(mesh, 0.001, max_samples=12_345, seed=0)
    assert len(capped) == 12_345


def test_distance_to_segments_is_exact_far_from_a_finely_divided_boundary(monkeypatch):
    """Samples far from a boundary divided much finer than their distance (the k-nearest
    query certifies none of them: the ball query does): the exact distances, by brute force."""
    from freecad_micropattern.engine import boundary_distance as q

    rng = np.random.default_rng(11)
    corners = np.cumsum(rng.normal(0, 1, (40, 3)), axis=0)          # a skew polyline
    seg = np.stack([corners[:-1], corners[1:]], axis=1)
    samples = corners.mean(axis=0) + rng.normal(0, 3, (3000, 3))
    got = q.distance_to_segments(samples, seg, 1e-300)
    ab = seg[:, 1] - seg[:, 0]
    ap = samples[:, None, :] - seg[None, :, 0]
    t = np.clip(np.einsum("ijk,jk->ij", ap, ab) / np.einsum("jk,jk->j", ab, ab), 0, 1)
    exact = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-12)
    calls = []
    real = q._by_ball
    monkeypatch.setattr(q, "_by_ball", lambda *a: (calls.append(len(a[1])), real(*a)))
    q.distance_to_segments(samples, seg, 1e-300)
    assert calls and calls[0] > 100             # the ball query certified those


def test_sample_surface_the_same_with_numba_or_without(monkeypatch):
    """The compiled placement of the samples (by shares in threads, or in one) against the
    numpy expressions it stands in for, on the bundled STL (a real tessellation: triangles
    with 0 to hundreds of samples)."""
    from freecad_micropattern.engine import read_mesh, surface_sampling

    if surface_sampling._nb is None:
        pytest.skip("numba is not installed")
    mesh = read_mesh(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                  "resources", "samples", "glass.stl"))
    for (spacing, seed), share_from in zip(((0.05, 0), (0.4, 3), (3.0, 9)), (1, 10 ** 9, 1)):
        monkeypatch.setattr(surface_sampling, "PARALLEL_FROM", share_from)  # threads or not
        compiled = sample_surface(mesh, spacing, max_samples=3_000_000, seed=seed)
        with monkeypatch.context() as m:
            m.setattr(surface_sampling, "_nb", None)
            plain = sample_surface(mesh, spacing, max_samples=3_000_000, seed=seed)
        np.testing.assert_array_equal(compiled[0], plain[0])
        np.testing.assert_array_equal(compiled[1], plain[1])
        assert len(plain[0]) > 0


def test_surface_samples_made_ahead_are_the_reports_own():
    """A run makes the report's surface samples (and the hole filling's) before its points
    and keeps them in its cache: the report from them is the report made from scratch, and
    they are read-only (nothing may change what the next reader gets)."""
    from freecad_micropattern.engine import Settings, pattern, read_mesh, ridges
    from freecad_micropattern.engine import quality as q

    res = pattern(read_mesh(os.path.join(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), "resources", "samples", "arc.stl")), Settings(pitch=0.4),
        quality=False)
    topo, pts = res.topology, res.points
    cache = {}
    made = q.hole_samples_of(0.4, topo, cache=cache)
    assert q.hole_samples_of(0.4, topo, cache=cache) is made
    assert not any(a.flags.writeable for a in made.arrays() + (made.margin, made.margin_points))
    ahead = q.measure_detailed(pts, 0.4, topo, tri=res.tri, cache=cache)[0]
    fresh = q.measure_detailed(pts, 0.4, topo, tri=res.tri)[0]
    assert json.dumps(ahead, sort_keys=True) == json.dumps(fresh, sort_keys=True)
    fill = ridges.fill_samples(topo, 0.4, cache=cache)
    assert ridges.fill_samples(topo, 0.4, cache=cache) is fill
    again = ridges.fill_samples(topo, 0.4)
    assert np.array_equal(fill[0], again[0]) and np.array_equal(fill[1], again[1])
    assert len(fill[0]) > 1000 and not fill[0].flags.writeable


def test_a_runs_values_are_made_once_and_waited_for():
    """run_cache: kept() makes a value once per key, ahead() starts it in a thread that
    kept() then waits for (not made twice), an exception reaches the reader, and without a
    cache nothing is kept."""
    from freecad_micropattern.engine import run_cache

    calls = []

    def make(value=7):
        calls.append(value)
        return value

    cache = {}
    assert run_cache.kept(cache, "a", make) == 7 and run_cache.kept(cache, "a", make) == 7
    assert len(calls) == 1
    started = run_cache.ahead(cache, "b", lambda: make(8))
    assert run_cache.kept(cache, "b", make) == 8 and run_cache.ready(started) == 8
    assert calls == [7, 8]
    assert run_cache.ahead(cache, "a", make) == 7                 # kept already: not started
    failing = run_cache.ahead(cache, "c", lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        run_cache.ready(failing)
    assert run_cache.kept(None, "a", make) == 7 and len(calls) == 3

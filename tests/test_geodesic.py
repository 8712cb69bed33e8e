"""Rows at equal distance along the surface: distance accuracy, layouts, singular points."""

import os

import numpy as np
import pytest

import meshes
from freecad_micropattern.engine import Settings, TriMesh, build_topology, pattern, read_mesh
from freecad_micropattern.engine.geodesic import distance_from_seeds
from freecad_micropattern.engine.quality import nearest_neighbour_distances

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cone(radius=20.0, height=30.0, n_around=240, n_len=120):
    """Cone about Y, apex cut off, base rim at y = 0."""
    s = np.linspace(0.0, 0.9, n_len)
    return meshes.revolution(radius * (1 - s), height * s, n_around)


def test_distance_exact_on_a_cylinder_from_its_rim():
    topo = build_topology(meshes.cylinder(10, 20, 120, 40))
    m = topo.mesh
    seeds = np.nonzero(np.abs(m.vertices[:, 1]) < 1e-9)[0]
    phi, info = distance_from_seeds(m, seeds)
    np.testing.assert_allclose(phi, m.vertices[:, 1], atol=1e-9)
    assert info["unreached_vertices"] == 0


def test_distance_on_a_cone_follows_the_slant():
    topo = build_topology(cone())
    m = topo.mesh
    seeds = np.nonzero(np.abs(m.vertices[:, 1]) < 1e-9)[0]
    phi, _ = distance_from_seeds(m, seeds)
    slant = m.vertices[:, 1] * np.hypot(20.0, 30.0) / 30.0
    assert np.abs(phi - slant).max() < 0.01 * slant.max() / 10   # 0.1 % of the slant


def test_distance_on_a_sphere_cap_from_its_rim():
    R, polar = 20.0, 1.0
    topo = build_topology(meshes.sphere_cap(R, polar, 120, 360))
    m = topo.mesh
    y = m.vertices[:, 1]
    seeds = np.nonzero(np.abs(y - R * np.cos(polar)) < 1e-9)[0]
    phi, _ = distance_from_seeds(m, seeds)
    exact = R * (polar - np.arccos(np.clip(y / np.linalg.norm(m.vertices, axis=1), -1, 1)))
    err = np.abs(phi - exact)
    assert np.percentile(err, 99) < 0.01 * R * polar * 0.2    # well under 1 % of the reach


def test_distance_on_irregular_slivers_is_still_accurate():
    """CAD tessellations have long thin triangles; the eikonal pass must not care."""
    rng = np.random.default_rng(5)
    nu, nv = 30, 400                                  # 30 x 400 grid on 30 x 20 mm: slivers
    x, z = np.meshgrid(np.linspace(0, 30, nu), np.linspace(0, 20, nv))
    x = x + rng.uniform(-0.2, 0.2, x.shape) * (0 < x) * (x < 30)
    verts = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], 1)
    topo = build_topology(TriMesh(verts, meshes.grid_triangles(nu, nv)))
    m = topo.mesh
    seeds = np.nonzero(m.vertices[:, 0] <= 1e-9)[0]
    phi, _ = distance_from_seeds(m, seeds)
    err = np.abs(phi - m.vertices[:, 0])
    assert err.max() < 0.01 * 30


def row_spacing_along_surface(result):
    """Distance from each point of a row to the next row's curve (mm).

    The next row is taken as the polyline through its points (densified 20×),
    so the figure does not depend on how the two rows' points line up.
    """
    from scipy.spatial import cKDTree

    rows = np.unique(result.row)
    out = []
    for a, b in zip(rows[:-1], rows[1:]):
        pa = result.points[result.row == a]
        sel = result.row == b
        curves = []
        for c in np.unique(result.chain[sel]):
            pts = result.points[sel & (result.chain == c)]
            if (len(pts) > 2
                    and np.linalg.norm(pts[0] - pts[-1]) < 2 * np.linalg.norm(pts[1] - pts[0])):
                pts = np.vstack([pts, pts[:1]])          # a loop: close it
            t = np.linspace(0, 1, 20, endpoint=False)
            seg = pts[:-1, None, :] + t[None, :, None] * (pts[1:] - pts[:-1])[:, None, :]
            curves.append(np.vstack([seg.reshape(-1, 3), pts[-1:]]))
        if len(pa) and curves:
            out.append(cKDTree(np.vstack(curves)).query(pa)[0])
    return np.concatenate(out)


@pytest.mark.parametrize("make, direction", [
    (lambda: meshes.glass(300, 240), "y"),
    (lambda: cone(), "y"),
    (lambda: meshes.cylinder(10, 20, 200, 60), "y"),
])
def test_rows_are_one_pitch_apart_along_the_surface(make, direction):
    d = 0.5
    r = pattern(make(), Settings(pitch=d, method="geodesic", direction=direction))
    gaps = row_spacing_along_surface(r)
    # neighbouring rows: the closest point of the next row is d away within ±2 %
    assert np.percentile(np.abs(gaps / d - 1), 95) < 0.02
    assert r.quality["holes"] < 0.005 and r.quality["crowded"] < 0.005


def test_plain_slicing_leaves_holes_where_geodesic_rows_do_not():
    """The thesis' limit: planes d apart in space are d/sin(beta) apart on a tilted surface."""
    m = build_topology(read_mesh(os.path.join(ROOT, "resources", "samples", "glass.stl")))
    plain = pattern(m, Settings(pitch=0.5, method="slicing-chain", direction="y"))
    rows = pattern(m, Settings(pitch=0.5, method="geodesic", direction="y"))
    assert plain.quality["holes"] > 0.002
    assert rows.quality["holes"] < 0.0005
    assert rows.quality["coverage"] > plain.quality["coverage"] + 0.05


def test_square_layout_aligns_neighbouring_rows():
    m = meshes.plane(50, 20, 26, 11)
    r = pattern(m, Settings(pitch=0.5, method="geodesic", direction="x", layout="square"))
    nn = nearest_neighbour_distances(r.points)
    np.testing.assert_allclose(nn, 0.5, rtol=1e-6)
    # a grid: the z positions of every row are the same
    rows = np.unique(r.row)
    zs = [np.sort(r.points[r.row == k, 2]) for k in rows]
    for z in zs[1:]:
        np.testing.assert_allclose(z, zs[0], atol=1e-9)
    assert r.count == 100 * 40


def test_hex_layout_has_six_neighbours_at_one_pitch():
    from scipy.spatial import cKDTree

    d = 0.5
    r = pattern(meshes.plane(50, 20, 26, 11), Settings(pitch=d, method="geodesic", direction="x",
                                                       layout="hex"))
    dist, _ = cKDTree(r.points).query(r.points, k=7)
    inner = (np.abs(r.points[:, 0]) < 20) & (np.abs(r.points[:, 2]) < 7)
    np.testing.assert_allclose(dist[inner, 1:], d, rtol=1e-6)
    assert r.quality["layout"] == "hex"
    assert 0.97 < r.quality["coverage"] < 1.01          # N (√3/2) d² / A
    xs = np.unique(np.round(r.points[:, 0], 9))
    np.testing.assert_allclose(np.diff(xs), d * np.sqrt(3) / 2, rtol=1e-6)


def test_torus_rows_close_up_evenly():
    m = meshes.torus(20, 6, 240, 80)
    r = pattern(m, Settings(pitch=0.5, method="geodesic", direction="y"))
    q = r.quality
    assert q["crowded"] < 0.005 and q["within5"] > 0.95 and q["holes"] < 0.005
    spacing = r.info["row_spacing_mm"]
    assert spacing != 0.5 and abs(spacing - 0.5) < 0.5 * 0.5 / 10   # adjusted to close up


def test_rows_shrinking_to_a_pole_are_reported_not_crowded():
    m = meshes.sphere_cap(20.0, 1.0, 80, 240)
    r = pattern(m, Settings(pitch=0.5, method="geodesic", seed="boundary", direction="y"))
    assert r.info["seed"] == "boundary"
    far = r.info["farthest_point"]
    assert not far["on_boundary"]
    np.testing.assert_allclose(far["at"], [0.0, 20.0, 0.0], atol=1e-9)   # the pole
    assert abs(far["distance_mm"] - 20.0) < 0.02                        # R x polar angle
    assert r.quality["crowded"] < 0.005 and r.quality["holes"] < 0.005
    assert r.quality["coverage"] > 0.97
    # a ring shorter than the pitch is dropped and reported
    from freecad_micropattern.engine.surface_rows import geodesic_rows

    topo = build_topology(m)
    s = geodesic_rows(topo, (0, 1, 0), 0.5, 0.25, seed="boundary")
    reach = s.info["farthest_point"]["distance_mm"]
    # choose a margin that puts the last ring ~0.05 mm from the pole (circumference < d)
    margin = 0.25 + (reach - 0.25 - 0.05) % 0.5
    s = geodesic_rows(topo, (0, 1, 0), 0.5, margin, seed="boundary")
    assert s.info["singular_rows"]["count"] == 1
    np.testing.assert_allclose(s.info["singular_rows"]["at"][0], [0, 20, 0], atol=0.1)


def test_density_gives_the_pitch_and_the_area_share():
    D, rho = 0.2, 0.15
    m = meshes.plane(50, 20, 26, 11)
    r = pattern(m, Settings(dimple_diameter=D, density=rho, method="geodesic", direction="x"))
    share = r.count * np.pi * D ** 2 / 4 / m.area()
    assert abs(share - rho) < 0.01
    h = pattern(m, Settings(dimple_diameter=D, density=rho, method="geodesic", direction="x",
                            layout="hex"))
    assert abs(h.count * np.pi * D ** 2 / 4 / m.area() - rho) < 0.01


def test_auto_method_picks_per_surface():
    r = pattern(meshes.glass(200, 160), Settings(pitch=0.5, method="auto"))
    methods = {c["method"] for c in r.info["candidates"]}
    assert methods == {"geodesic", "slicing-chain", "slicing-chain-modified"}
    best = max(r.info["candidates"], key=lambda c: c["score"])
    assert r.info["method"] == best["method"]

"""Welding, degenerate triangles, the edge table and orientation repair."""

import os

import numpy as np
import pytest

import meshes
from cli_support import SAMPLES
from freecad_micropattern.engine import TopologyError, TriMesh, build_topology
from freecad_micropattern.engine.topology import unique_rows, weld_vertices


def soup(mesh):
    """The mesh as an STL would store it: three fresh vertices per triangle."""
    return TriMesh(mesh.corners().reshape(-1, 3), np.arange(3 * mesh.n_triangles).reshape(-1, 3))


def test_welding_restores_shared_vertices():
    m = meshes.glass(40, 30)
    topo = build_topology(soup(m))
    assert topo.report["vertices"] == m.n_vertices
    assert topo.report["boundary_edges"] == 2 * 30      # the two rims
    assert topo.report["nonmanifold_edges"] == 0
    np.testing.assert_allclose(topo.mesh.area(), m.area())


def test_near_duplicates_are_welded_across_rounding_boundaries():
    v = np.array([[0.0, 0, 0], [1e-13, 0, 0], [1, 0, 0], [0, 1, 0]])
    u, idx = weld_vertices(v, 1e-9)
    assert len(u) == 3 and idx[0] == idx[1]


def test_unique_rows_matches_numpy():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 4, size=(500, 3)).astype(float)
    u, inv = unique_rows(a)
    u2, inv2 = np.unique(a, axis=0, return_inverse=True)
    np.testing.assert_array_equal(u, u2)
    np.testing.assert_array_equal(u[inv], a)


@pytest.mark.parametrize("case", ["STL repeats", "signed zeros", "a NaN", "all one row"])
def test_unique_rows_by_hash_is_the_lexsorted_weld(case, monkeypatch):
    """Many float rows are grouped by a hash table: the same unique rows, in the same order,
    and the same inverse as the lexsort gives (a row's group stands for its earliest copy:
    of 0.0 and -0.0, the one that came first); a NaN sends the rows to the lexsort."""
    from freecad_micropattern.engine import compiled
    from freecad_micropattern.engine import topology as topology_mod

    rng = np.random.default_rng(11)
    base = rng.random((6000, 3)) * 100.0 - 50.0
    a = {"STL repeats": base[rng.integers(0, len(base), 40000)],
         "signed zeros": np.where(rng.random((30000, 3)) < 0.5, 0.0, -0.0) +
         np.repeat(rng.integers(0, 3, (30000, 1)), 3, axis=1) * 0.0,
         "a NaN": np.concatenate([base[rng.integers(0, len(base), 20000)], [[np.nan, 1, 2]]]),
         "all one row": np.tile([1.5, -2.0, 0.0], (20000, 1))}[case]
    assert len(a) >= topology_mod.HASHED_FROM
    if case == "signed zeros":
        a[:, 1] = rng.integers(0, 4, len(a)).astype(float)
    u, inv = unique_rows(a)
    if compiled.available() and case != "a NaN":
        assert topology_mod._unique_by_hash(a) is not None      # the hashed path ran
    monkeypatch.setattr(topology_mod, "HASHED_FROM", 10 ** 12)
    u_sorted, inv_sorted = unique_rows(a)
    assert u.tobytes() == u_sorted.tobytes()    # bit for bit: which of 0.0 and -0.0 is kept
    np.testing.assert_array_equal(inv, inv_sorted)
    assert np.array_equal(u[inv], a, equal_nan=True)


def test_degenerate_and_duplicate_triangles_are_dropped_and_counted():
    m = meshes.plane(10, 10, 4, 4)
    tris = np.vstack([m.triangles, [[0, 0, 1]], m.triangles[:1]])
    topo = build_topology(TriMesh(m.vertices, tris))
    assert topo.report["degenerate_triangles"] == 1
    assert topo.report["duplicate_triangles"] == 1
    assert topo.mesh.n_triangles == m.n_triangles


def test_inconsistent_orientation_is_repaired_and_reported():
    m = meshes.saddle(10, 0.05, 20)
    rng = np.random.default_rng(3)
    flip = rng.random(m.n_triangles) < 0.4
    tris = m.triangles.copy()
    tris[flip] = tris[flip][:, ::-1]
    topo = build_topology(TriMesh(m.vertices, tris))
    assert topo.report["inconsistent_edges_found"] > 0
    assert topo.report["inconsistent_edges_left"] == 0
    assert topo.report["triangles_flipped"] == int(flip.sum())     # the majority kept
    assert np.all(topo.mesh.facet_normals()[:, 2] > 0)


def test_nonmanifold_edges_are_reported():
    m = meshes.plane(10, 10, 2, 2)                 # two triangles sharing a diagonal
    fin = np.vstack([m.vertices, [[0.0, 5.0, 0.0]]])
    # a third triangle (a fin) on the shared diagonal makes it non-manifold
    diag = np.intersect1d(m.triangles[0], m.triangles[1])
    tris = np.vstack([m.triangles, [[diag[0], diag[1], 4]]])
    topo = build_topology(TriMesh(fin, tris))
    assert topo.report["nonmanifold_edges"] == 1
    assert len(topo.nonmanifold_edges) == 1


def test_mobius_band_is_reported_as_non_orientable():
    n = 60
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    verts = []
    for w in (-1.0, 1.0):
        verts.append(np.stack([(5 + w * np.cos(t / 2)) * np.cos(t),
                               (5 + w * np.cos(t / 2)) * np.sin(t),
                               w * np.sin(t / 2)], 1))
    v = np.vstack(verts)
    i = np.arange(n)
    j = (i + 1) % n
    inner, outer = i, i + n
    inner_j = np.where(j == 0, n, j)              # the twist swaps the sides at the seam
    outer_j = np.where(j == 0, 0, j + n)
    tris = np.vstack([np.stack([inner, inner_j, outer_j], 1), np.stack([inner, outer_j, outer], 1)])
    topo = build_topology(TriMesh(v, tris))
    assert topo.report["inconsistent_edges_left"] >= 1


def test_empty_and_all_degenerate_meshes_raise_a_clear_error():
    with pytest.raises(TopologyError, match="no triangles"):
        build_topology(TriMesh(np.zeros((0, 3)), np.zeros((0, 3), int), source="x.stl"))
    with pytest.raises(TopologyError, match="degenerate"):
        build_topology(TriMesh(np.zeros((3, 3)), [[0, 1, 2]], source="x.stl"))


def test_a_vertex_only_a_dropped_triangle_used_maps_to_none():
    """An input vertex used only by a degenerate triangle is dropped and maps to -1 (it was
    mapped onto the last kept vertex when its welded index lay past every used one)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], dtype=float)
    t = np.array([[0, 1, 2], [3, 3, 0]])
    top = build_topology(TriMesh(v, t))
    assert len(top.mesh.vertices) == 3
    assert top.vertex_map[3] == -1
    assert np.array_equal(top.mesh.vertices[top.vertex_map[:3]], v[:3])


def _pairs(p):
    p = np.asarray(p, np.int64).reshape(-1, 2)
    return p[np.lexsort(p.T[::-1])] if len(p) else p


@pytest.mark.parametrize("case", ["random", "plane grid", "grid with near copies", "one column"])
def test_near_pairs_are_the_k_d_trees(case):
    """The weld's near-duplicate search (one sort along a probe direction) finds the same pairs
    as scipy's k-d tree, also on an axis-aligned grid and where every projection crowds."""
    from scipy.spatial import cKDTree

    from freecad_micropattern.engine.topology import near_pairs

    rng = np.random.default_rng(3)
    grid = np.stack(np.meshgrid(np.arange(60.0), np.arange(60.0), [0.0]), -1).reshape(-1, 3)
    pts = {"random": np.concatenate([x := rng.random((5000, 3)) * 10,
                                     x[:800] + rng.normal(scale=3e-7, size=(800, 3))]),
           "plane grid": grid,
           "grid with near copies": np.concatenate([grid, grid[:300] + 5e-7]),
           "one column": np.c_[np.zeros(400), np.zeros(400), np.arange(400) * 4e-7]}[case]
    tol = 1e-6
    expected = _pairs(cKDTree(pts).query_pairs(tol, output_type="ndarray"))
    got = _pairs(near_pairs(pts, tol))
    assert np.array_equal(got, expected) and (case == "plane grid" or len(expected))


def test_the_winding_check_counts_every_inconsistent_edge():
    """checked_edge_table's count, from its one sort, against a count edge by edge."""
    from freecad_micropattern.engine.topology import checked_edge_table

    tris = build_topology(meshes.extruded_arc(nu=40, nv=8)).mesh.triangles.copy()
    flip = np.random.default_rng(5).random(len(tris)) < 0.3
    tris[flip] = tris[flip][:, ::-1]
    ways = {}
    for t in tris:
        for a, b in zip(t, np.roll(t, -1)):
            ways.setdefault((min(a, b), max(a, b)), []).append(a < b)
    expected = sum(1 for w in ways.values() if len(w) == 2 and w[0] == w[1])
    assert expected > 0
    assert checked_edge_table(tris)[4] == expected


@pytest.mark.parametrize("neighbour", [False, True])
@pytest.mark.parametrize("twin", ["same", "reversed", "rotated"])
def test_a_lone_duplicated_triangle_is_found(twin, neighbour):
    """Twins whose shared edges have just the two of them (count-2 edges, no third
    triangle), or a neighbour on one edge: the edge table's check finds them, in any
    winding or corner order."""
    verts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    other = {"same": [0, 1, 2], "reversed": [2, 1, 0], "rotated": [1, 2, 0]}[twin]
    tris = [[0, 1, 2], other] + ([[1, 3, 2]] if neighbour else [])
    topo = build_topology(TriMesh(verts, np.array(tris)))
    assert topo.report["duplicate_triangles"] == 1
    assert topo.mesh.n_triangles == len(tris) - 1
    assert topo.report["nonmanifold_edges"] == 0


@pytest.mark.parametrize("case", ["few ties", "grid", "every row repeated", "signed zeros"])
def test_lex_order_is_lexsorts(case):
    """The weld's row order (a sort of the first column, a lexsort of the ties) is exactly
    ``np.lexsort``'s, whatever the ties."""
    from freecad_micropattern.engine.topology import lex_order

    rng = np.random.default_rng(7)
    grid = np.stack(np.meshgrid(np.arange(30.0), np.arange(20.0), np.arange(3.0)),
                    -1).reshape(-1, 3)
    a = {"few ties": np.concatenate([x := rng.random((3000, 3)), x[:40]]),
         "grid": grid,
         "every row repeated": np.repeat(rng.random((500, 3)), 6, axis=0),
         "signed zeros": np.array([[0.0, 1, 2], [-0.0, 1, 2], [0.0, -0.0, 1], [-0.0, 0.0, 1],
                                   [1, 1, 1], [-0.0, 1, 2]])}[case]
    a = a[rng.permutation(len(a))]
    assert np.array_equal(lex_order(a), np.lexsort(a.T[::-1]))


def _same_table(a, b):
    assert a[4] == b[4]
    for x, y in zip(a[:4], b[:4]):
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


@pytest.mark.parametrize("seed", range(40))
def test_compiled_edge_table_is_the_sorted_one(seed):
    """The counting sort's table is the stable sort's, array for array, on random triangle
    lists (repeated sides, non-manifold edges, degenerate triangles, unused vertices)."""
    from freecad_micropattern.engine import compiled, edge_table

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy table is the only one")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 80))
    tris = rng.integers(0, n, size=(int(rng.integers(1, 400)), 3))
    _same_table(edge_table.checked_edge_table(tris), edge_table._table_numpy(tris))


@pytest.mark.parametrize("case", ["glass sample", "fan of 5000", "flipped arc"])
def test_compiled_edge_table_on_real_meshes(case):
    """The glass as its STL gives it, a cone-like fan whose apex has thousands of sides
    (sorted by merge sort, not by insertion), an arc with a third of its triangles flipped."""
    from freecad_micropattern.engine import compiled, edge_table
    from freecad_micropattern.engine.readers import read_mesh

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy table is the only one")
    if case == "glass sample":
        m = read_mesh(os.path.join(SAMPLES, "glass.stl"))
        _, index = unique_rows(m.vertices)
        tris = index[m.triangles]
    elif case == "fan of 5000":
        k = 5000
        tris = np.stack([np.zeros(k, int), np.arange(1, k + 1), np.r_[np.arange(2, k + 1), 1]],
                        axis=1)
        np.random.default_rng(2).shuffle(tris)
    else:
        tris = build_topology(meshes.extruded_arc(nu=40, nv=8)).mesh.triangles.copy()
        flip = np.random.default_rng(5).random(len(tris)) < 0.3
        tris[flip] = tris[flip][:, ::-1]
    _same_table(edge_table.checked_edge_table(tris), edge_table._table_numpy(tris))


@pytest.mark.parametrize("case", ["glass sample", "torus", "slivers and zero triangles"])
def test_compiled_vertex_normals_are_numpys(case):
    """The compiled vertex normals are the numpy expressions' to the last bit: on the glass,
    a torus, and a mesh with zero-area triangles, repeated corners and needles."""
    from freecad_micropattern.engine import compiled, normals
    from freecad_micropattern.engine.readers import read_mesh

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy normals are the only ones")
    if case == "glass sample":
        mesh = build_topology(read_mesh(os.path.join(SAMPLES, "glass.stl"))).mesh
    elif case == "torus":
        mesh = meshes.torus(R=7.0, r=2.5, n_major=37, n_minor=13)
    else:
        rng = np.random.default_rng(3)
        verts = rng.normal(size=(60, 3))
        verts[10:20] = verts[0]                          # coincident vertices
        verts[20:30, 2] = 1e-300 * rng.normal(size=10)     # needles and tiny sides
        tris = rng.integers(0, 60, size=(300, 3))
        tris[:20, 1] = tris[:20, 0]                      # repeated corners
        mesh = TriMesh(verts, tris)
    got, expected = normals.vertex_normals(mesh), normals._vertex_normals_numpy(mesh)
    assert got.dtype == expected.dtype and np.array_equal(got, expected, equal_nan=True)


@pytest.mark.parametrize("threads", [False, True])
def test_compiled_smooth_normals_are_numpys(threads, monkeypatch):
    """normals_at's compiled smooth normals equal its numpy expressions to the last bit, both
    ways round: at the points of a default pattern of the bundled glass (its own output), and
    on a mesh with zero-area triangles and repeated corners, where a vertex normal can be zero
    and the facet's stands in; an index past the triangles raises numpy's IndexError."""
    from freecad_micropattern.engine import Settings, compiled, normals, pattern
    from freecad_micropattern.engine.readers import read_mesh

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy normals are the only ones")
    if threads:
        monkeypatch.setattr(normals, "SPLIT_FROM", 50)
    res = pattern(read_mesh(os.path.join(SAMPLES, "glass.stl")), Settings(pitch=1.5),
                  quality=False)
    rng = np.random.default_rng(8)
    verts = rng.normal(size=(40, 3))
    verts[10:20] = verts[0]
    tris = rng.integers(0, 40, size=(200, 3))
    tris[:30, 1] = tris[:30, 0]
    tris[np.isin(tris, [36, 37, 38])] = 0
    tris[-2:] = [[36, 37, 38], [36, 38, 37]]        # a two-sided flap: its vertex normals are 0
    odd = TriMesh(verts, tris)
    odd_tri = rng.integers(0, 200, size=500)
    odd_tri[:20] = 198 + np.arange(20) % 2
    odd_bary = rng.dirichlet(np.ones(3), size=500)
    odd_bary[20:50] = [1.0, 0.0, 0.0]
    assert not normals.vertex_normals(odd)[36:39].any()
    for mesh, tri, bary in ((res.topology.mesh, res.tri, res.bary), (odd, odd_tri, odd_bary)):
        for invert in (False, True):
            got = normals.normals_at(mesh, tri, bary, invert=invert)
            with monkeypatch.context() as m:
                m.setattr(TriMesh, "compiled_reads", lambda self, tri=None: False)
                expected = normals.normals_at(mesh, tri, bary, invert=invert)
            assert np.array_equal(got, expected, equal_nan=True)
            if mesh is odd:                         # the flap's points: its facet's normals
                flap = odd.facet_normals()[odd_tri[:20]]
                assert np.array_equal(got[:20], -flap if invert else flap)
    with pytest.raises(IndexError):
        normals.normals_at(odd, np.array([0, 200]), odd_bary[:2])


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_compiled_triangle_areas_are_numpys(scale):
    """Triangle areas and facet normals by the compiled loops equal numpy's cross-product
    ones to the last bit, at micron and kilometre scale, far from the origin, with repeated
    corners and zero-area triangles."""
    from freecad_micropattern.engine import compiled

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy areas are the only ones")
    rng = np.random.default_rng(4)
    mesh = TriMesh(rng.normal(size=(200, 3)) * scale + 1e3 * scale,
                   rng.integers(0, 200, size=(3000, 3)))
    mesh.vertices[:5] = mesh.vertices[5]                 # zero-area triangles among them
    assert np.array_equal(mesh.triangle_areas(), mesh._areas_numpy())
    assert np.array_equal(mesh.facet_normals(), mesh._facet_normals_numpy())
    glass = TriMesh(*unique_rows(meshes.glass(120, 90).corners().reshape(-1, 3)))
    glass.triangles = glass.triangles.reshape(-1, 3)
    assert np.array_equal(glass.triangle_areas(), glass._areas_numpy())
    assert np.array_equal(glass.facet_normals(), glass._facet_normals_numpy())


def test_compiled_area_covariance_is_numpys_to_rounding():
    """The candidate directions' area covariance by its compiled passes is numpy's einsum
    to rounding, on a glass turned by odd angles and far from the origin (where the
    centroid's subtraction matters) and on a mesh with zero-area triangles."""
    from scipy.spatial.transform import Rotation

    from freecad_micropattern.engine import area_moments, compiled

    if not compiled.available():
        pytest.skip("numba is not installed: the numpy covariance is the only one")
    glass = meshes.glass(120, 90)
    turn = Rotation.from_euler("xyz", [23.7, -41.3, 67.9], degrees=True).as_matrix()
    rng = np.random.default_rng(5)
    junk = TriMesh(rng.normal(size=(200, 3)), rng.integers(0, 200, size=(3000, 3)))
    junk.vertices[:5] = junk.vertices[5]
    for mesh in (glass, TriMesh(glass.vertices @ turn.T + 2500.0, glass.triangles), junk):
        w = mesh.triangle_areas()
        fast = area_moments.area_covariance(mesh)
        slow = area_moments._area_covariance_numpy(mesh, w, float(w.sum()))
        assert np.allclose(fast, slow, rtol=0, atol=1e-12 * np.abs(slow).max())
        assert np.array_equal(fast, fast.T)
    flat = TriMesh(np.zeros((3, 3)), np.array([[0, 1, 2]]))
    assert np.isnan(area_moments.area_covariance(flat)).all()


@pytest.mark.parametrize("invert", [False, True])
def test_segment_normals_split_between_cores_are_the_same(monkeypatch, invert):
    """normals_on_segments split between threads (tiny shares) gives the normals of one
    unsplit pass, to the last bit."""
    from freecad_micropattern.engine import Settings, normals, pattern

    res = pattern(meshes.glass(60, 40), Settings(pitch=0.7, method="slicing-chain",
                                                 direction="y"), quality=False)
    topo, s = res.topology, res.samples
    vn = normals.vertex_normals(topo.mesh)
    monkeypatch.setattr(normals, "SPLIT_FROM", 10 ** 12)
    whole = normals.normals_on_segments(topo, s.segs, s.seg, s.frac, vn, invert)
    monkeypatch.setattr(normals, "SPLIT_FROM", 1)
    split = normals.normals_on_segments(topo, s.segs, s.seg, s.frac, vn, invert)
    assert len(whole) > 1000 and np.array_equal(whole, split)


@pytest.mark.parametrize("numba_too", [True, False])
def test_welded_vertices_come_in_the_order_the_triangles_use_them(numba_too, monkeypatch):
    """The weld sorts vertices by coordinates; the topology renumbers them by first use in
    the triangles (memory locality), with numba or without: the same numbering, and every
    input vertex still maps onto its welded place."""
    from freecad_micropattern.engine import topology as topo_mod
    from freecad_micropattern.engine.readers import read_mesh

    if not numba_too:
        monkeypatch.setattr(topo_mod, "_nb", None)
    elif topo_mod._nb is None:
        pytest.skip("numba is not installed")
    raw = read_mesh(os.path.join(SAMPLES, "glass.stl"))      # every vertex repeated
    topo = build_topology(raw)
    flat = topo.mesh.triangles.reshape(-1)
    _, first = np.unique(flat, return_index=True)
    assert np.array_equal(np.argsort(first, kind="stable"), np.arange(topo.mesh.n_vertices))
    np.testing.assert_allclose(topo.mesh.vertices[topo.vertex_map], raw.vertices, atol=1e-9)
    assert topo.report["vertices"] == topo.mesh.n_vertices < raw.n_vertices

"""Delaunay flips inside the refined copy's parents (engine/flips.py): the surface, the
parents and the winding kept, no edge inside a parent left non-Delaunay, edges between
parents never flipped, the same flips without numba; on a real part (a filleted box with a
hole, turned by an odd angle) the caps of the refined copy gone and the default's distance
settled in a few rounds where it crept for 12 000 (86 s through the CLI at 0.1 mm)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from freecad_micropattern.engine import Settings, TriMesh, build_topology, pattern
from freecad_micropattern.engine import surface_rows
from freecad_micropattern.engine.edge_table import checked_edge_table
from freecad_micropattern.engine.flips import flip_within_parents

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _scrambled(seed=0, n=40):
    """Two parent triangles sharing the long diagonal of a rhombus, each holding ``n`` random points
    triangulated by scipy's Delaunay and then scrambled by random flips (each leaves a
    valid triangulation: its quad is convex).  Returns (mesh, parent, the Delaunay
    triangles of each parent as sets of sorted vertex triples)."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    corners = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, np.sqrt(3.0) / 3.0],
                        [1.0, -np.sqrt(3.0) / 3.0]])
    parents = [(0, 1, 2), (1, 0, 3)]
    pts = [corners]
    for tri in parents:
        w = rng.dirichlet([1.0, 1.0, 1.0], size=n)
        w = w[(w > 0.02).all(axis=1)]
        pts.append(w @ corners[list(tri)])
    xy = np.concatenate(pts)
    first = np.cumsum([len(p) for p in pts])
    tris, parent, reference = [], [], []
    for k, tri in enumerate(parents):
        ids = np.r_[list(tri), np.arange(first[k], first[k + 1])]
        dt = Delaunay(xy[ids])
        made = ids[dt.simplices]
        # counter-clockwise, as the parent
        p = xy[made]
        turn = _cross2(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        made[turn < 0] = made[turn < 0][:, [0, 2, 1]]
        reference.append({tuple(sorted(t)) for t in made.tolist()})
        tris.append(made)
        parent += [k] * len(made)
    tris = np.concatenate(tris)
    parent = np.array(parent)
    verts = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
    tris = _scramble(verts, tris, parent, rng)
    return TriMesh(verts, tris), parent, reference


def _cross2(a, b):
    """The z of the cross product of 2-D vectors a, b (..., 2): numpy 2 deprecates
    ``np.cross`` of 2-D vectors (14 000 warnings a run on FreeCAD 1.0's numpy 2.2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _scramble(verts, tris, parent, rng, rounds=400):
    """Random valid flips of edges inside one parent (the quad strictly convex)."""
    tris = tris.copy()
    for _ in range(rounds):
        tri_edges, edge_verts, count, edge_tris, _ = checked_edge_table(tris)
        inner = np.flatnonzero((count == 2) & (edge_tris[:, 1] >= 0))
        e = rng.choice(inner)
        t, u = edge_tris[e]
        if parent[t] != parent[u]:
            continue
        i, j = edge_verts[e]
        c = [v for v in tris[t] if v not in (i, j)][0]
        d = [v for v in tris[u] if v not in (i, j)][0]
        xy = verts[:, :2]
        side = lambda a, b, p: _cross2(xy[b] - xy[a], xy[p] - xy[a])  # noqa: E731
        # convex: i and j on either side of c-d, c and d on either side of i-j
        if side(c, d, i) * side(c, d, j) >= 0 or side(i, j, c) * side(i, j, d) >= 0:
            continue
        new = np.array([[c, d, i], [d, c, j]])
        for row in range(2):
            a, b, p = new[row]
            if side(a, b, p) < 0:
                new[row] = [a, p, b]
        tris[t], tris[u] = new
    return tris


def _angles(mesh):
    """(m, 3) degrees, the angle at each corner."""
    p = mesh.vertices[mesh.triangles]
    out = []
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        w = p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) *
                                             np.linalg.norm(w, axis=1))
        out.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.stack(out, axis=1)


def _non_delaunay_inside_parents(mesh, parent, slack_deg=1e-6):
    """How many edges with both triangles in one parent see opposite angles summing to
    more than 180° (+ slack)."""
    tri_edges, _, count, edge_tris, _ = checked_edge_table(mesh.triangles)
    ang = _angles(mesh)
    inner = np.flatnonzero((count == 2) & (edge_tris[:, 1] >= 0))
    t0, t1 = edge_tris[inner, 0], edge_tris[inner, 1]
    inner, t0, t1 = inner[parent[t0] == parent[t1]], t0[parent[t0] == parent[t1]], \
        t1[parent[t0] == parent[t1]]

    def opposite(t):
        # side k joins corners k and k + 1: the corner opposite is k + 2
        k = np.argmax(tri_edges[t] == inner[:, None], axis=1)
        return ang[t, (k + 2) % 3]

    return int(np.count_nonzero(opposite(t0) + opposite(t1) > 180.0 + slack_deg))


def _check_same_surface(before, after, parent):
    assert after.vertices is before.vertices or np.array_equal(after.vertices, before.vertices)
    assert after.n_triangles == before.n_triangles
    np.testing.assert_allclose(
        np.bincount(parent, weights=after.triangle_areas()),
        np.bincount(parent, weights=before.triangle_areas()), rtol=1e-12, atol=1e-12)
    # every triangle wound as its parent's triangles were (no facet turned over)
    total = np.zeros((parent.max() + 1, 3))
    np.add.at(total, parent, np.cross(*np.swapaxes(before.corners()[:, 1:] -
                                                   before.corners()[:, :1], 0, 1)))
    n_after = np.cross(*np.swapaxes(after.corners()[:, 1:] - after.corners()[:, :1], 0, 1))
    assert np.all(np.einsum("ij,ij->i", n_after, total[parent]) >= 0)
    # conforming and consistently wound, the same boundary
    _, verts_b, count_b, _, bad_b = checked_edge_table(before.triangles)
    _, verts_a, count_a, _, bad_a = checked_edge_table(after.triangles)
    assert bad_a == bad_b == 0 and count_a.max() <= 2
    rim = lambda v, c: {tuple(e) for e in v[c == 1]}  # noqa: E731
    assert rim(verts_a, count_a) == rim(verts_b, count_b)


def test_each_parent_becomes_its_delaunay_triangulation_and_no_edge_between_them_flips():
    for seed in range(5):
        mesh, parent, reference = _scrambled(seed)
        assert _non_delaunay_inside_parents(mesh, parent) > 10
        out, flips = flip_within_parents(mesh, parent)
        assert flips > 10
        _check_same_surface(mesh, out, parent)
        assert _non_delaunay_inside_parents(out, parent) == 0
        for k in range(2):
            # points in general position: one Delaunay triangulation, scipy's
            assert {tuple(sorted(t)) for t in out.triangles[parent == k].tolist()} == \
                reference[k]
        # the shared diagonal 0-1 stays in both parents (flipping it would move the
        # surface where the parents are not in one plane), Delaunay or not
        for k in range(2):
            assert any({0, 1} <= set(t) for t in out.triangles[parent == k].tolist())


def test_a_delaunay_mesh_is_given_back_as_it_is():
    nu = nv = 6
    g = np.stack(np.meshgrid(np.arange(nu, dtype=float), np.arange(nv, dtype=float)), -1)
    verts = np.concatenate([g.reshape(-1, 2), np.zeros((nu * nv, 1))], axis=1)
    i, j = np.meshgrid(np.arange(nv - 1), np.arange(nu - 1), indexing="ij")
    a = (i * nu + j).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + nu + 1], 1),
                           np.stack([a, a + nu + 1, a + nu], 1)])
    mesh = TriMesh(verts, tris)
    out, flips = flip_within_parents(mesh, np.zeros(len(tris), np.int64))
    assert flips == 0 and out is mesh


def without_numba(body):
    """What the Python lines ``body`` print, a value a line (read back by eval), run in a new
    interpreter where numba cannot be imported, after ``mesh, parent, _ = _scrambled()``."""
    code = ("import sys; sys.modules['numba'] = None\n"
            "sys.path.insert(0, %r); sys.path.insert(0, %r)\n"
            "from test_flips import _scrambled\n"
            "from freecad_micropattern.engine import flips, intrinsic\n"
            "assert intrinsic._nb is None\n"
            "mesh, parent, _ = _scrambled()\n" % (ROOT, os.path.join(ROOT, "tests"))) + body
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    return [eval(line) for line in run.stdout.strip().splitlines()]


def test_without_numba_the_same_flips():
    mesh, parent, _ = _scrambled()
    out, flips = flip_within_parents(mesh, parent)
    n, tris = without_numba("out, n = flips.flip_within_parents(mesh, parent)\n"
                            "print(n); print(out.triangles.tolist())\n")
    assert n == flips
    assert np.array_equal(np.array(tris), out.triangles)


@pytest.fixture(scope="module")
def turned_box():
    """A 40 x 30 x 10 box with a 10 mm hole through it, its long edges filleted r 2, turned
    37.3° about (1, 2, 3), tessellated as the CLI does at d = 0.1 mm: planes in two
    triangles, fillets in strips."""
    from cad_support import FreeCAD, Part, tessellated

    box = Part.makeBox(40, 30, 10).cut(
        Part.makeCylinder(5, 20, FreeCAD.Vector(20, 15, -5)))
    box = box.makeFillet(2.0, [e for e in box.Edges if abs(e.Length - 40) < 1e-6
                               or abs(e.Length - 30) < 1e-6])
    box.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(1, 2, 3), 37.3)
    return tessellated(box.Faces, 0.1)


def test_the_refined_copy_of_a_real_part_loses_its_caps(turned_box, monkeypatch):
    seen = []

    def spy(mesh, parent):
        out = flip_within_parents(mesh, parent)
        seen.append((mesh, out[0], np.asarray(parent)))
        return out

    monkeypatch.setattr(surface_rows, "flip_within_parents", spy)
    topo = build_topology(turned_box)
    fine = surface_rows.refined(topo, 0.6)
    assert fine is not None and seen
    before, after, parent = seen[0]
    assert fine[0].report["edges_flipped"] > 0
    _check_same_surface(before, after, parent)
    assert _non_delaunay_inside_parents(after, parent) == 0
    caps_before = (_angles(before).max(axis=1) > 170).mean()
    caps_after = (_angles(after).max(axis=1) > 170).mean()
    # measured: 23 % of the triangles before, 6 % after
    assert caps_before > 0.15 and caps_after < caps_before / 3


def pattern_with_distances(mesh, settings):
    """(the default call's result, its distance fields: ``[(mesh, seeds, values, phi,
    info)]`` as :func:`.geodesic.distance_from_seeds` gave them to the rows)."""
    calls = []
    orig = surface_rows.distance_from_seeds

    def spy(on, seeds, values=None, cache=None):
        phi, info = orig(on, seeds, values, cache)
        calls.append((on, np.asarray(seeds), values, phi, info))
        return phi, info

    mp = pytest.MonkeyPatch()
    mp.setattr(surface_rows, "distance_from_seeds", spy)
    try:
        return pattern(mesh, settings), calls
    finally:
        mp.undo()


def test_the_default_on_the_turned_box_settles_its_distance_in_a_few_rounds(turned_box):
    """The default call from the tessellation (every candidate direction, the final run at
    0.1 mm): each distance field settles in far fewer rounds and visits, and the pattern
    meets the spacing targets."""
    r, calls = pattern_with_distances(turned_box, Settings(pitch=0.1))
    assert r.info["method"] == "geodesic" and r.info["refined_mesh"]["triangles"] > 100_000
    assert len(calls) >= 2
    for mesh, _, _, _, info in calls:
        n = mesh.n_vertices
        assert info["unsettled_vertices"] == 0 and info["unreached_vertices"] == 0
        # before the flips: 9 980 and 12 622 rounds, 6-12 % of the vertices at the heap's
        # visit limit, 5-10 visits a vertex; with the flips inside parents alone at most
        # 1 237 rounds, 0.2 %, 1.5; through the intrinsic flips too, 1-15 rounds
        assert info["settling_rounds"] < 300, info
        assert info["vertices_at_visit_limit"] < 0.001 * n, info
        assert info["vertices_handed_out"] < 1.5 * n, info
    q = r.quality
    assert q["within5"] >= 0.95 and q["crowded"] <= 0.005 and q["holes"] <= 0.005
    assert q["coverage"] >= 0.97

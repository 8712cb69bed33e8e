"""The intrinsic Delaunay triangulation the surface distance is solved through
(engine/intrinsic.py): the same surface (areas, boundary, lengths seen from both sides), no
interior edge left non-Delaunay, a plane's the planar Delaunay triangulation, the same flips
without numba; on a real part whose refined copy is full of caps (a loft from a circle to a
square: its disc end meshed as a fan of the rim) the march through it settles at once where
on the mesh's own triangles it crept for thousands of rounds without settling."""

import os
import sys

import numpy as np
import pytest

from freecad_micropattern.engine import Settings, geodesic, marching
from freecad_micropattern.engine import surface_rows
from freecad_micropattern.engine.edge_table import checked_edge_table
from freecad_micropattern.engine.intrinsic import (ANGLE_MARGIN, CAP_ANGLE, _heron,
                                                   intrinsic_delaunay, slot_geometry_from_lengths)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests"))

from test_flips import (_angles, _scrambled, pattern_with_distances,  # noqa: E402
                        without_numba)


def _left(tris, lengths, margin=ANGLE_MARGIN, cap=CAP_ANGLE, slack=1e-9):
    """Interior edges the flips should not have left: their opposite angles (from the side
    lengths) summing past 180° + margin, or past 180° with one of them above cap."""
    tri_edges, _, count, edge_tris, _ = checked_edge_table(tris)
    inner = np.flatnonzero((count == 2) & (edge_tris[:, 1] >= 0))
    angles = []
    for t in (edge_tris[inner, 0], edge_tris[inner, 1]):
        k = np.argmax(tri_edges[t] == inner[:, None], axis=1)
        e = lengths[t, k]
        x, y = lengths[t, (k + 1) % 3], lengths[t, (k + 2) % 3]
        angles.append(np.arccos(np.clip((x * x + y * y - e * e) / (2 * x * y), -1, 1)))
    total = angles[0] + angles[1]
    bad = (total > np.pi + margin + slack) | (
        (total > np.pi + slack) & (np.maximum(*angles) > cap + slack))
    return int(np.count_nonzero(bad))


def _check_same_surface(mesh, tris, lengths):
    tri_edges, verts, count, _, bad = checked_edge_table(tris)
    assert bad == 0 and count.max() <= 2 and len(tris) == mesh.n_triangles
    # every edge as long from either side
    seen = np.full(len(count), np.nan)
    for t, k in np.ndindex(*tris.shape):
        e = tri_edges[t, k]
        if np.isnan(seen[e]):
            seen[e] = lengths[t, k]
        else:
            assert seen[e] == lengths[t, k]
    # the same area, the same boundary, every vertex still in a triangle
    a, b, c = lengths.T
    assert _heron(a, b, c).sum() == pytest.approx(mesh.area(), rel=1e-9)
    _, verts0, count0, _, _ = checked_edge_table(mesh.triangles)
    rim = lambda v, n: {tuple(e) for e in v[n == 1]}  # noqa: E731
    assert rim(verts, count) == rim(verts0, count0)
    assert set(np.unique(tris)) == set(np.unique(mesh.triangles))
    # an edge the flips kept is as long as in space
    p = mesh.vertices
    straight = np.linalg.norm(p[tris[:, [1, 2, 0]]] - p[tris], axis=2)
    same = {tuple(sorted(e)) for e in np.stack([mesh.triangles, np.roll(mesh.triangles, -1, 1)],
                                               -1).reshape(-1, 2).tolist()}
    kept = np.array([[tuple(sorted((tris[t, k], tris[t, (k + 1) % 3]))) in same
                      for k in range(3)] for t in range(len(tris))])
    np.testing.assert_allclose(lengths[kept], straight[kept], rtol=1e-12)


def test_a_plane_keeps_its_own_lengths_and_with_no_margin_gets_its_delaunay_triangulation():
    mesh, parent, reference = _scrambled(n=60)
    p = mesh.vertices
    for margin, cap in ((ANGLE_MARGIN, CAP_ANGLE), (1e-9, np.pi)):
        tris, lengths, flips = intrinsic_delaunay(p, mesh.triangles, margin, cap)
        assert flips > 10
        _check_same_surface(mesh, tris, lengths)
        assert _left(tris, lengths, margin, cap) == 0
        # laid flat in its plane, every side is the straight line between its corners
        np.testing.assert_allclose(lengths,
                                   np.linalg.norm(p[tris[:, [1, 2, 0]]] - p[tris], axis=2),
                                   rtol=1e-9, atol=1e-12)
    # one plane, no parents to keep: scipy's Delaunay triangulation of the rhombus' points
    from scipy.spatial import Delaunay

    dt = Delaunay(p[:, :2])
    assert {tuple(sorted(t)) for t in tris.tolist()} == \
        {tuple(sorted(t)) for t in dt.simplices.tolist()}


def test_the_slot_geometry_from_lengths_is_the_one_from_coordinates():
    mesh, _, _ = _scrambled()
    bent = mesh.vertices.copy()
    bent[:, 2] = 0.3 * np.sin(3 * bent[:, 0]) * bent[:, 1]
    c = bent[mesh.triangles]
    lengths = np.linalg.norm(c[:, [1, 2, 0]] - c, axis=2)
    mine = slot_geometry_from_lengths(lengths)
    theirs = marching.slot_geometry(bent, np.ascontiguousarray(mesh.triangles, np.int64))
    for x, y in zip(mine, theirs):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)


def test_without_numba_the_same_triangulation():
    mesh, _, _ = _scrambled()
    tris, lengths, flips = intrinsic_delaunay(mesh.vertices, mesh.triangles)
    n, t, L = without_numba("t, L, n = intrinsic.intrinsic_delaunay(mesh.vertices, "
                            "mesh.triangles)\nprint(n); print(t.tolist()); print(L.tolist())\n")
    assert n == flips
    assert np.array_equal(np.array(t), tris)
    np.testing.assert_array_equal(np.array(L), lengths)


@pytest.fixture(scope="module")
def loft():
    """The corpus' loft from a circle to a square, tessellated as the CLI does at 0.25 mm."""
    sys.path.insert(0, os.path.join(ROOT, "tests", "data"))
    import corpus
    from cad_support import tessellated

    return tessellated(corpus.loft_round_square().Faces, 0.25)


def test_the_march_through_it_settles_where_the_mesh_own_triangles_did_not(loft):
    r, calls = pattern_with_distances(loft, Settings(pitch=0.25))
    q = r.quality
    assert q["within5"] >= 0.95 and q["crowded"] <= 0.005 and q["holes"] <= 0.005
    assert len(calls) >= 2
    crept = 0
    for mesh, seeds, values, phi, info in calls:
        assert info["intrinsic_flips"] > 0.1 * mesh.n_triangles, info
        assert info["unsettled_vertices"] == 0 and info["unreached_vertices"] == 0
        assert info["settling_rounds"] < 20 and info["vertices_at_visit_limit"] == 0
        assert info["vertices_handed_out"] < 1.5 * mesh.n_vertices
        tris, lengths, _ = geodesic.intrinsic_of(mesh)
        if mesh is calls[0][0]:
            _check_same_surface(mesh, tris, lengths)
            assert _left(tris, lengths) == 0
            # the refined copy: 17 % of its triangles above 170°
            assert np.mean(_angles(mesh).max(axis=1) > 170) > 0.1
        # the same seeds on the mesh's own triangles: thousands of rounds, not settled
        own = marching.MarchMesh(mesh)
        again = np.full(mesh.n_vertices, np.inf)
        again[seeds] = values
        fixed = np.zeros(mesh.n_vertices, dtype=bool)
        fixed[seeds] = True
        work = marching.march(own, again, fixed, 1e-9 * float(np.mean(np.sqrt(own.E))),
                              max_rounds=2000)
        crept += work["unsettled_vertices"] > 0
    assert crept >= 1


def test_the_compiled_and_vectorised_solvers_agree_through_it(loft):
    """The march and the vectorised sweeps (run to convergence, not stopped at their usual
    200) find the same fixed point through the flipped triangles."""
    from freecad_micropattern.engine import build_topology

    fine = surface_rows.refined(build_topology(loft), 0.5)[0]
    f = fine.mesh.vertices @ np.array([0.3, 0.2, 0.93])
    seeds, values = surface_rows.plane_cut_seeds(fine, f, 0.5 * (f.min() + f.max()))
    phi, info = geodesic.distance_from_seeds(fine.mesh, seeds, values)
    assert info["unsettled_vertices"] == 0 and info["intrinsic_flips"] > 0
    start = geodesic.edge_graph_distance(fine.mesh, seeds, values)
    ref, used, left = geodesic.eikonal_refine(fine.mesh, start, seeds, values, max_sweeps=5000,
                                              triangulation=geodesic.intrinsic_of(fine.mesh)[:2])
    assert used < 5000 and left == 0
    assert np.abs(phi - ref).max() < 1e-7 * ref.max()

"""The engine's methods against the thesis' own cases and figures."""

import os

import numpy as np
import pytest

import meshes
from freecad_micropattern.engine import (METHODS, Settings, SettingsError, TriMesh, build_topology,
                                         pattern, read_mesh)
from freecad_micropattern.engine.quality import nearest_neighbour_distances

HERE = os.path.dirname(__file__)
ROOT = os.path.dirname(HERE)
SAMPLES = os.path.join(ROOT, "resources", "samples")


def thesis_plane():
    return read_mesh(os.path.join(HERE, "data", "thesis_appendix_a.stl"))


@pytest.mark.parametrize("placement", ["thesis", "centred"])
@pytest.mark.parametrize("direction", ["x", "z"])
def test_thesis_planar_case_gives_57_by_142(placement, direction):
    """Thesis 4.1: 50 x 20 mm at 0.35 mm -> 57 x 142 = 8094 points, all 0.35 apart."""
    r = pattern(thesis_plane(), Settings(pitch=0.35, method="slicing-chain", direction=direction,
                                         placement=placement))
    assert r.count == 8094
    nn = nearest_neighbour_distances(r.points)
    np.testing.assert_allclose(nn, 0.35, rtol=1e-9)
    assert r.quality["within5"] == 1.0
    assert r.quality["crowded"] == 0.0
    assert r.quality["holes"] == 0.0
    # every point on the plane, normals along the winding (+Y) and unit
    np.testing.assert_allclose(r.points[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.normals, np.tile([0.0, 1.0, 0.0], (r.count, 1)), atol=1e-12)
    # 57 rows of 142 or 142 rows of 57, with d/2 margins (thesis) or centred
    rows = np.unique(r.row)
    assert len(rows) in (57, 142)
    assert abs(r.points[:, 0].min() + 25 - (0.175 if placement == "thesis" else 0.325)) < 1e-9 \
        or abs(r.points[:, 2].min() + 10 - (0.175 if placement == "thesis" else 0.25)) < 1e-9


def test_thesis_plane_slicing_chain_beats_plain_slicing_across_the_diagonal():
    """Plain slicing restarts at the shared diagonal; chaining carries the remainder."""
    m = thesis_plane()
    chained = pattern(m, Settings(pitch=0.35, method="slicing-chain", direction="x"))
    plain = pattern(m, Settings(pitch=0.35, method="slicing", direction="x"))
    assert chained.count == 8094
    assert plain.count < chained.count


def test_invert_normals_flips_every_normal():
    m = thesis_plane()
    a = pattern(m, Settings(pitch=1.0, direction="x"), quality=False)
    b = pattern(m, Settings(pitch=1.0, direction="x", invert_normals=True), quality=False)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_allclose(a.normals, -b.normals)


def test_facet_and_smooth_normals_on_curved_surface():
    m = meshes.extruded_arc(radius=50.0, angle=1.0, nu=60, nv=5)
    topo = build_topology(m)
    facet = pattern(topo, Settings(pitch=0.5, direction="z", normals="facet"), quality=False)
    smooth = pattern(topo, Settings(pitch=0.5, direction="z", normals="smooth"), quality=False)
    # exact normal of the cylinder: radial in XY (sign per winding)
    radial = smooth.points * np.array([1, 1, 0])
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    sign = np.sign(np.sum(radial * smooth.normals, axis=1))
    assert np.all(sign == sign[0])
    err_s = np.degrees(np.arccos(np.clip(np.abs(np.sum(radial * smooth.normals, 1)), 0, 1)))
    err_f = np.degrees(np.arccos(np.clip(np.abs(np.sum(radial * facet.normals, 1)), 0, 1)))
    # away from the arc's two end columns (where a vertex sees one facet only)
    inner = np.abs(np.arctan2(smooth.points[:, 0], -smooth.points[:, 1])) < 0.5 - 1.0 / 59
    assert err_s[inner].max() < 1e-5      # interpolated normals are exact on a cylinder
    assert err_f.max() > 0.4              # facet normals are off by up to half a facet angle
    np.testing.assert_allclose(np.linalg.norm(smooth.normals, axis=1), 1.0)


def test_barycentric_coordinates_reproduce_points():
    m = meshes.glass(120, 90)
    r = pattern(m, Settings(pitch=1.0, direction="y"), quality=False)
    corners = r.topology.mesh.corners()[r.tri]
    np.testing.assert_allclose(np.einsum("ik,ikj->ij", r.bary, corners), r.points, atol=1e-9)
    assert np.all(r.bary >= -1e-12) and np.allclose(r.bary.sum(axis=1), 1.0)


@pytest.mark.parametrize("sample", ["glass.stl", "arc.stl"])
def test_compiled_segment_weights_are_the_numpy_ones_to_the_bit(sample):
    """A slicing run's barycentric coordinates, made in one compiled pass, are the numpy
    blend of its segments' start and end weights exactly, on the bundled STLs as read (the
    seeded default's rows and a fixed direction's slices)."""
    from freecad_micropattern.engine import levelset, read_mesh

    mesh = read_mesh(os.path.join(SAMPLES, sample))
    for settings in (Settings(pitch=0.5), Settings(pitch=0.7, direction="x",
                                                   method="slicing-chain")):
        s = pattern(mesh, settings, quality=False).samples
        if s.segs is None:
            continue
        b0 = levelset.segment_end_weights(s.topology, s.segs, s.seg, at_end=False)
        b1 = levelset.segment_end_weights(s.topology, s.segs, s.seg, at_end=True)
        f = s.frac[:, None]
        assert len(s.seg) > 100
        assert np.array_equal(levelset.segment_weights(s.topology, s.segs, s.seg, s.frac),
                              (1.0 - f) * b0 + f * b1)


def test_closed_loops_are_divided_evenly():
    """A cylinder cut across its axis: every row is a loop split into equal steps."""
    radius, d = 10.0, 0.7
    m = meshes.cylinder(radius=radius, length=20.0, n_around=300, n_len=30)
    r = pattern(m, Settings(pitch=d, direction="y", method="slicing-chain"), quality=False)
    assert r.info["closed_chains"] == r.info["chains"] > 0
    perimeter = 300 * 2 * radius * np.sin(np.pi / 300)   # polygon perimeter
    n = int(round(perimeter / d))
    for row in np.unique(r.row):
        pts = r.points[r.row == row]
        assert len(pts) == n
        gaps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
        # equal arc length; chords differ only where a point sits near a polygon corner
        assert gaps.max() - gaps.min() < 0.01 * d
    # thesis placement leaves a seam gap instead
    t = pattern(m, Settings(pitch=d, direction="y", placement="thesis", method="slicing-chain"),
                quality=False)
    assert len(t.points[t.row == t.row[0]]) == int(np.floor((perimeter - d) / d)) + 1


def test_rows_and_chains_are_ordered_for_output():
    r = pattern(thesis_plane(), Settings(pitch=1.0, direction="x", method="slicing-chain"),
                quality=False)
    assert np.all(np.diff(r.chain) >= 0)
    assert np.all(np.diff(r.row) >= 0)


def test_direction_vector_and_auto():
    m = read_mesh(os.path.join(SAMPLES, "arc.stl"))
    auto = pattern(m, Settings(pitch=0.35, direction="auto", method="slicing-chain"))
    z = pattern(m, Settings(pitch=0.35, direction="z", method="slicing-chain"))
    assert auto.count == z.count
    np.testing.assert_allclose(auto.direction, [0, 0, 1])
    # the candidates are the surface's own axes (its extrusion axis is exactly z; the arc's
    # chord and sagitta directions are oblique in x-y), not the world's x and y
    cands = np.array([c["direction"] for c in auto.info["candidates"]])
    assert (0.0, 0.0, 1.0) in {tuple(np.round(c, 12)) for c in cands}
    assert np.allclose(np.linalg.norm(cands, axis=1), 1.0)
    assert np.allclose(np.abs(cands @ cands.T), np.eye(len(cands)), atol=0.02)  # z snapped
    tilted = pattern(m, Settings(pitch=0.35, direction=(0.0, 0.2, 1.0), method="slicing-chain"),
                     quality=False)
    np.testing.assert_allclose(tilted.direction, np.array([0, 0.2, 1.0]) / np.hypot(0.2, 1.0))


def test_candidates_are_compared_at_a_coarser_pitch_only_where_it_saves_work():
    """40 000 points' worth is the budget; a pitch up to √1.5 times finer than that keeps its
    own (three candidates and the result made again would cost more than three at it)."""
    from freecad_micropattern.engine import patterning

    area = 40_000.0                                 # 1 mm gives the budget's points
    assert patterning.evaluation_pitch(area, 2.0) == 2.0
    assert patterning.evaluation_pitch(area, 1.0) == 1.0
    assert patterning.evaluation_pitch(area, 0.9) == 0.9
    assert patterning.evaluation_pitch(area, 0.82) == 0.82           # 1 / 0.82 < √1.5
    assert patterning.evaluation_pitch(area, 0.8) == pytest.approx(1.0)
    assert patterning.evaluation_pitch(area, 0.1) == pytest.approx(1.0)
    assert patterning.budget_pitch(area, 0.9) == pytest.approx(1.0)  # the refined copy's


@pytest.mark.parametrize("pitch", [1.2, 0.35])
def test_default_report_samples_the_surface_as_a_report_on_its_own_does(pitch):
    """The default method's report is the one quality.measure makes of its points, with
    about 30 surface samples a point, whether its candidates were ranked at the run's pitch
    (1.2 mm: ~8 000 points, the winner's points kept) or at a coarser one (0.35 mm); the
    candidates' ranking report (at most 100 000 samples) is not handed on as the run's."""
    from freecad_micropattern.engine import patterning, quality, run_start

    r = pattern(meshes.glass(120, 90), Settings(pitch=pitch))
    area = r.topology.mesh.area()
    assert (patterning.evaluation_pitch(area, pitch) == pitch) == (pitch == 1.2)
    alone = quality.measure(r.points, pitch, r.topology, layout="square", tri=r.tri)
    assert r.quality == alone
    assert r.quality["surface_samples"] == pytest.approx(quality.hole_sample_target(area, pitch),
                                                         abs=1)
    assert r.quality["surface_samples"] > 2 * run_start.RANKING_SAMPLES


@pytest.mark.parametrize("method", ["slicing-chain", "geodesic", "slicing-chain-modified"])
def test_a_fixed_direction_runs_report_is_the_report_of_its_points(method):
    """With the direction fixed (no candidates) the report's surface samples are made in a
    thread while the points are placed; the report is still the one quality.measure makes
    of the points afterwards."""
    from freecad_micropattern.engine import quality

    r = pattern(meshes.glass(120, 90), Settings(pitch=0.9, method=method, direction="y"))
    assert r.count > 1000 and "candidates" not in r.info
    assert r.quality == quality.measure(r.points, 0.9, r.topology, layout="square", tri=r.tri)


def test_uniform_curved_surface_extrusion_direction_is_best():
    """Thesis 4.2: slicing along the extrusion (Z) gives the most points."""
    m = build_topology(read_mesh(os.path.join(SAMPLES, "arc.stl")))
    counts = {d: pattern(m, Settings(pitch=0.35, direction=d, method="slicing-chain")).count
              for d in "xyz"}
    assert counts["z"] > counts["x"] > counts["y"]
    # and the thesis' own X and Z figures (3976, 4480) are reproduced exactly
    assert counts["x"] == 3976 and counts["z"] == 4480


def test_modified_method_beats_plain_slicing_chain_on_the_glass():
    """Thesis 4.3: planes through points d apart along the profile beat planes d apart in space."""
    m = build_topology(read_mesh(os.path.join(SAMPLES, "glass.stl")))
    plain = pattern(m, Settings(pitch=0.5, direction="y", method="slicing-chain"))
    modified = pattern(m, Settings(pitch=0.5, direction="y", method="slicing-chain-modified"))
    assert modified.quality["coverage"] > plain.quality["coverage"] + 0.05
    assert modified.quality["holes"] < plain.quality["holes"]
    assert modified.quality["crowded"] < 0.005
    assert modified.quality["coverage"] > 0.97


@pytest.mark.parametrize("method", METHODS)
def test_every_method_runs_and_stays_on_the_mesh(method):
    m = meshes.saddle(size=10.0, n=8)     # triangles larger than the pitch: every method works
    r = pattern(m, Settings(pitch=0.4, method=method, direction="x"))
    assert r.count > 0
    corners = r.topology.mesh.corners()[r.tri]
    np.testing.assert_allclose(np.einsum("ik,ikj->ij", r.bary, corners), r.points, atol=1e-9)
    assert r.quality["duplicates"] == 0


def test_direct_method_fails_on_fine_triangles_as_the_thesis_says():
    """Thesis 2.3.4: triangles smaller than the pitch get no points."""
    fine = meshes.plane(20.0, 10.0, nu=80, nv=40)          # triangles ~0.25 mm
    r = pattern(fine, Settings(pitch=0.5, method="direct"))
    assert r.count == 0
    coarse = meshes.plane(20.0, 10.0)
    assert pattern(coarse, Settings(pitch=0.5, method="direct")).count > 0


def test_too_many_points_refused_before_work():
    m = thesis_plane()
    with pytest.raises(SettingsError, match=r"about 1e\+07 points.*limit of 1000000"):
        pattern(m, Settings(pitch=0.01, max_points=1_000_000))


def test_face_ids_follow_points():
    a = meshes.plane(10.0, 10.0, 3, 3)
    b = meshes.plane(10.0, 10.0, 3, 3)
    b.vertices[:, 0] += 10.0
    verts = np.vstack([a.vertices, b.vertices])
    tris = np.vstack([a.triangles, b.triangles + len(a.vertices)])
    ids = np.repeat([0, 1], [len(a.triangles), len(b.triangles)])
    r = pattern(TriMesh(verts, tris, face_ids=ids),
                Settings(pitch=0.5, direction="z", method="slicing-chain"), quality=False)
    assert set(np.unique(r.face_ids)) == {0, 1}
    np.testing.assert_array_equal(r.face_ids == 1, r.points[:, 0] > 5.0)
    # the shared edge at x = 5 is welded: rows run across it without a seam
    row = r.points[r.row == r.row[0]]
    gaps = np.diff(np.sort(row[:, 0]))
    np.testing.assert_allclose(gaps, 0.5, rtol=1e-9)

"""pattern_faces / pattern_file / describe_file: several faces as one surface, files, results."""

import json
import os

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cad_support import HERE, MAKE, FreeCAD, MeshPart, Part, data  # noqa: E402,F401
from freecad_micropattern.cad import pattern_faces, pattern_file, select_faces  # noqa: E402
from freecad_micropattern.engine import MicroPatternError, Settings, SettingsError  # noqa: E402


PITCH = 0.5



@pytest.fixture(scope="module")
def tray():
    solid = MAKE.tray_solid()
    top, fillets = MAKE.tray_face_numbers(solid)
    spec = ",".join(str(k) for k in [top] + fillets)
    return solid, top, select_faces(solid, spec)


def seam_samples(solid, top, d):
    """Points along the edges the top face shares with the fillets, away from the corners."""
    face = solid.Faces[top - 1]
    samples = np.array([tuple(p) for e in face.Edges for p in e.discretize(Distance=d / 5)])
    corners = np.array([tuple(v.Point) for v in face.Vertexes])
    return samples[cKDTree(corners).query(samples)[0] > 2 * d]


def seam_figures(points, samples, d):
    tree = cKDTree(points)
    gap = tree.query(samples)[0]
    nn = tree.query(points, k=2)[0][:, 1]
    near = cKDTree(samples).query(points)[0] < d
    return {"holes": float(np.mean(gap > 0.8 * d)), "gap_max": float(gap.max() / d),
            "crowded": float(np.mean(nn[near] < 0.9 * d)), "near": int(near.sum())}


@pytest.mark.parametrize("method", ["slicing-chain", "geodesic"])
def test_top_and_fillets_patterned_as_one_surface_have_no_seam(tray, method):
    solid, top, chosen = tray
    s = Settings(pitch=PITCH, direction="x", method=method)
    merged = pattern_faces(chosen, s, check=200)
    samples = seam_samples(solid, top, PITCH)
    one = seam_figures(merged.points, samples, PITCH)
    # Patterning each face on its own leaves a margin on both sides of every shared edge.
    separate = np.concatenate([pattern_faces([f], s, check=0).points for f in chosen])
    apart = seam_figures(separate, samples, PITCH)
    print("\nseam along the top/fillet edges, one surface: %s; faces separately: %s" % (one, apart))
    assert one["near"] > 100
    assert one["crowded"] == 0.0 and one["holes"] == 0.0
    if method == "slicing-chain":
        # each face's planes restart with their own margins: a visible seam
        assert apart["holes"] > 0.05 and apart["gap_max"] > one["gap_max"] + 0.1
    q = merged.quality
    assert q["crowded"] < 0.01 and q["holes"] < 0.06
    assert q["deviation_max"] <= 1e-6 and q["normal_error_max_deg"] <= 0.01
    # Every point lies on one of the selected faces and its normal points out of the solid.
    assert set(np.unique(merged.face_ids)) == set(range(len(chosen)))
    assert merged.face_labels == [label for label, _ in chosen]
    idx = np.arange(0, merged.count, 7)
    assert not any(solid.isInside(FreeCAD.Vector(*(merged.points[i] + 0.01 * merged.normals[i])),
                                  1e-9, True) for i in idx)


def test_result_fields(tray):
    _, _, chosen = tray
    r = pattern_faces(chosen, Settings(pitch=1.0, direction="y"), check=50)
    n = r.count
    assert r.points.shape == (n, 3) and r.normals.shape == (n, 3)
    assert r.face_ids.shape == (n,) and r.row.shape == (n,) and r.chain.shape == (n,)
    assert set(r.timings) >= {"load", "tessellate", "pattern", "refine", "quality", "total"}
    assert r.timings["total"] >= r.timings["refine"] > 0
    t = r.tessellation
    assert t["deflection_source"] == "default" and t["deflection_mm"] == pytest.approx(1.0 / 20)
    assert t["triangles"] > 0 and t["vertices"] > 0 and t["faces"] == len(chosen)
    for key in ("coverage", "crowded", "holes", "deviation_max", "deviation_mean",
                "normal_error_max_deg", "normal_error_mean_deg", "exact_check"):
        assert key in r.quality
    assert r.engine.count == n and r.settings.pitch == 1.0
    json.dumps({"q": r.quality, "t": r.timings, "tess": r.tessellation, "ref": r.refinement})


def test_user_deflection_overrides_the_default(tray):
    _, _, chosen = tray
    r = pattern_faces(chosen, Settings(pitch=1.0, direction="y", deflection=0.2), check=0)
    assert r.tessellation["deflection_mm"] == 0.2 and r.tessellation["deflection_source"] == "user"
    assert r.quality["deviation_max"] <= 1e-6          # still exact after refinement


def test_too_many_points_refused_before_meshing(tray):
    _, _, chosen = tray
    with pytest.raises(SettingsError, match="max_points"):
        pattern_faces(chosen, Settings(pitch=0.001, max_points=1000))


def test_bad_face_input():
    with pytest.raises(MicroPatternError, match="no faces selected"):
        pattern_faces([], Settings(pitch=1.0))
    with pytest.raises(MicroPatternError, match="not a FreeCAD face"):
        pattern_faces(["Face1"], Settings(pitch=1.0))


def test_solid_stands_for_all_its_faces():
    r = pattern_faces(Part.makeCylinder(3, 4), Settings(pitch=0.6, direction="z"), check=50)
    assert r.face_labels == ["Face1", "Face2", "Face3"]
    assert r.quality["exact_check"]["deviation_max_mm"] <= 1e-6


@pytest.mark.parametrize("name", ["tray.step", "tray.iges", "tray.brep"])
def test_pattern_file_cad(data, name):
    top, fillets = MAKE.tray_face_numbers(MAKE.tray_solid())
    spec = ",".join(str(k) for k in [top] + fillets)
    r = pattern_file(os.path.join(data, name), Settings(pitch=1.0, direction="x"), faces=spec)
    assert r.source.endswith(name) and r.timings["load"] > 0
    assert r.face_labels == ["Face%d" % k for k in sorted([top] + fillets)]
    assert r.quality["deviation_max"] <= 1e-6 and r.quality["normal_error_max_deg"] <= 0.01
    # One surface in every format (the IGES faces are sewn): only the outer rim is boundary.
    assert r.engine.topology.report["boundary_edges"] < 200
    assert r.quality["holes"] < 0.06


def test_pattern_file_fcstd(data):
    path = os.path.join(data, "parts.FCStd")
    r = pattern_file(path, Settings(pitch=0.5, direction="z"), faces="Pin.Face1")
    assert r.face_labels == ["Cylinder.Face1"]
    # Holder placement
    assert r.points[:, 1].min() >= 45 - 1e-9 and r.points[:, 1].max() <= 55 + 1e-9
    radial = np.c_[r.points[:, 0], r.points[:, 1] - 50.0]
    assert np.allclose(np.linalg.norm(radial, axis=1), 5.0, atol=1e-9)
    out = np.einsum("ij,ij->i", r.normals[:, :2], radial / 5.0)
    assert np.all(out > 0.999)
    assert FreeCAD.listDocuments() == {}


def test_pattern_file_mesh():
    path = os.path.join(HERE, "data", "thesis_appendix_a.stl")
    r = pattern_file(path, Settings(pitch=0.35, direction="z"))
    assert r.face_labels == ["mesh"] and np.all(r.face_ids == 0)
    assert r.refinement is None and r.tessellation["deflection_mm"] is None
    assert r.count > 1000 and r.quality["coverage"] > 0.9
    with pytest.raises(MicroPatternError, match="a mesh file has no faces to select"):
        pattern_file(path, Settings(pitch=0.35), faces="Face1")


def test_pattern_file_errors(data):
    with pytest.raises(MicroPatternError, match="not_a_step.step: is not a readable STEP file"):
        pattern_file(os.path.join(data, "not_a_step.step"), Settings(pitch=1.0))
    with pytest.raises(MicroPatternError, match="10 faces"):
        pattern_file(os.path.join(data, "tray.step"), Settings(pitch=1.0), faces="Face42")


def test_every_face_of_a_box_gets_its_share_and_a_face_the_rows_miss_is_named(tmp_path):
    """A box's top and four sides.  The default (geodesic) rows reach every face in every
    direction, the top too, whose two triangles had corners all at one surface distance
    from the seed when the rows were along z (it got none of its ~1 456 points: issue 13);
    the planar faces are split finer for the distance now.  The thesis' planes normal to z
    cannot cross the top: the report lists every face with its area and expected share,
    names the empty one, and the command line warns; along x the two end faces."""
    import subprocess

    src = str(tmp_path / "box.step")
    Part.makeBox(100, 60, 20).exportStep(src)
    faces = "Face1,Face2,Face3,Face4,Face6"

    def run(direction, *more, faces=faces):
        report = tmp_path / ("box-%s.json" % direction)
        proc = subprocess.run(
            ["/usr/bin/python3", "-m", "freecad_micropattern", "pattern", src, "--faces", faces,
             "--pitch", "2.03", "--direction", direction, "--out", str(tmp_path / "box.csv"),
             "--report", str(report), *more], capture_output=True, text=True, timeout=300,
            env=dict(os.environ, PYTHONPATH=os.path.dirname(HERE)))
        assert proc.returncode == 0, proc.stderr
        return json.loads(report.read_text()), proc.stderr

    for direction in ("z", "x", "y", "auto"):
        rep, err = run(direction)
        assert "faces_without_points" not in rep and "got no points" not in err
        shares = [e["points"] / e["expected_points"] for e in rep["faces_patterned"]]
        assert len(shares) == 5 and min(shares) > 0.85 and max(shares) < 1.1, (direction, shares)
        assert rep["quality"]["holes"] < 0.005, (direction, rep["quality"])
    rep, err = run("z", "--method", "slicing-chain")
    shares = {e["label"]: e for e in rep["faces_patterned"]}
    assert sorted(shares) == sorted(faces.split(","))            # every face, also the empty one
    assert shares["Face6"]["points"] == 0
    assert shares["Face6"]["area_mm2"] == pytest.approx(6000.0)
    assert shares["Face6"]["expected_points"] == pytest.approx(6000.0 / 2.03 ** 2, rel=1e-9)
    assert rep["faces_without_points"] == ["Face6"]
    assert "warning: Face6 (6000 mm², about 1456 points expected) got no points" in err
    rep, err = run("x", "--method", "slicing-chain")
    assert rep["faces_without_points"] == ["Face1", "Face2"]
    assert err.count("got no points") == 2
    rep, err = run("x", faces="Face6")
    assert "faces_without_points" not in rep and "warning" not in err
    assert rep["faces_patterned"][0]["points"] > 0.9 * rep["faces_patterned"][0]["expected_points"]


@pytest.mark.parametrize("direction", ["x", "y", "auto", "0.6,0.8,0"])
def test_a_plate_with_holes_gets_a_straight_grid(tmp_path, direction):
    """Issue 13: on a flat face the default rows are straight lines d apart, also around
    its holes (the marched distance bent around a hole, and rows met in a cusp behind it:
    30 % of the points crowded with direction x), read from STEP and turned 17° about z."""
    plate = Part.makeBox(40, 40, 5).cut(Part.makeCylinder(8, 5, FreeCAD.Vector(20, 20, 0)))
    plate = plate.cut(Part.makeCylinder(3, 5, FreeCAD.Vector(7, 31, 0)))
    plate.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0, 0, 1), 17.0)
    path = str(tmp_path / "plate.step")
    plate.exportStep(path)
    top = [i + 1 for i, f in enumerate(Part.read(path).Faces)
           if abs(f.CenterOfMass.z - 5) < 1e-9][0]
    r = pattern_file(path, Settings(pitch=0.5, direction=direction), faces="Face%d" % top)
    q = r.quality
    assert q["within5"] >= 0.99 and q["crowded"] <= 0.005 and q["holes"] <= 0.001, q
    assert r.info["engine"]["distance"]["field"].startswith("plane")
    # the rows: their levels along the slicing direction are d apart (to 1e-6 mm)
    u = np.asarray(r.direction, float)
    u = (u - u[2] * np.array([0, 0, 1.0])) / np.linalg.norm(u[:2])
    level = r.points @ u / 0.5
    steps = level - level.min()
    assert np.abs(steps - np.round(steps)).max() < 2e-6


def test_rows_from_the_boundary_of_a_flat_ring_are_circles():
    """The seal ring's sealing face (a flat annulus) with the rows along its normal: rows
    run from one rim at the exact in-plane distance to it, so they are circles d apart
    (marched across the triangulation they bent), and every point is on one of them."""
    path = os.path.join(HERE, "..", "resources", "samples", "seal.step")
    r = pattern_file(path, Settings(pitch=0.5, direction="z"), faces="Face2")
    assert r.info["engine"]["distance"]["field"].startswith("plane: exact distance")
    radius = np.linalg.norm(r.points[:, :2], axis=1)
    face = Part.read(path).Faces[1]
    rims = sorted({round(float(np.hypot(e.Curve.Center.x, e.Curve.Center.y) + e.Curve.Radius), 6)
                   for e in face.Edges})
    d = r.engine.info["row_spacing_mm"]
    steps = np.minimum(np.abs(rims[-1] - radius), np.abs(radius - rims[0])) / d
    off = np.abs((steps - 0.5) - np.round(steps - 0.5))      # margin d/2, then d apart
    # to the tessellation's chord sag (its deflection, d/20 by default: the rim is a polygon)
    assert off.max() < 0.05 and np.median(off) < 0.01 and r.quality["crowded"] == 0.0


def test_the_coarsest_deflection_allowed_keeps_the_points_out_of_the_holes(tmp_path):
    """A plate with a Ø6 and a Ø1.6 through hole, meshed as coarsely as allowed (the margin,
    d / 2): every point lies on the plate's top face, none in a hole (at 50 mm, now refused,
    points were placed inside the holes, and the report called them exact)."""
    plate = Part.makeBox(30, 20, 4).cut(Part.makeCylinder(3, 4, FreeCAD.Vector(10, 10, 0)))
    plate = plate.cut(Part.makeCylinder(0.8, 4, FreeCAD.Vector(22, 6, 0)))
    top = next(f for f in plate.Faces if abs(f.CenterOfMass.z - 4) < 1e-9)
    with pytest.raises(SettingsError, match="coarser than the 0.5 mm margin"):
        pattern_faces([("Face1", top)], Settings(pitch=1.0, deflection=50.0))
    r = pattern_faces([("Face1", top)], Settings(pitch=1.0, deflection=0.5))
    assert r.tessellation["deflection_mm"] == 0.5 and r.count > 400
    off = [top.distToShape(Part.Vertex(FreeCAD.Vector(*p)))[0] for p in r.points]
    assert max(off) < 1e-6
    for centre, radius in (((10, 10), 3.0), ((22, 6), 0.8)):
        assert np.hypot(r.points[:, 0] - centre[0], r.points[:, 1] - centre[1]).min() > radius


def test_a_strip_narrower_than_two_rows_gets_one_along_its_middle(tmp_path):
    """A 2 mm wide, 30 mm long face at d = 1.2 mm with the rows across its width: rows at
    ±d/2 from its middle are both nearer its edges than the margin, so one row runs along the
    middle (it got no points)."""
    strip = Part.makeBox(2, 30, 5).Faces[5]                 # the top, 2 x 30
    r = pattern_faces([("Face6", strip)], Settings(pitch=1.2, direction="x"))
    assert 22 <= r.count <= 25
    np.testing.assert_allclose(r.points[:, 0], 1.0, atol=1e-9)


@pytest.mark.parametrize("pitch", [3.5, 4.0, 4.4])
def test_a_fillet_band_narrower_than_two_rows_gets_one_closed_ring(pitch):
    """The 3 mm fillet round the top of a Ø40 cylinder, alone, with the default settings: a
    band 4.71 mm wide along the surface that the middle plane in space cuts 1.57 mm from one
    edge and 3.14 mm from the other.  The rows at ±d/2 from that cut were both too near an
    edge (no points upright; the auto direction took x: 26 points with two gaps of 2 d); one
    closed ring along the band's middle, divided evenly, is what fits."""
    cyl = Part.makeCylinder(20.0, 30.0)
    cyl = cyl.makeFillet(3.0, [e for e in cyl.Edges if abs(e.BoundBox.ZMin - 30.0) < 1e-9])
    band = next(f for f in cyl.Faces if type(f.Surface).__name__ == "Toroid")
    r = pattern_faces([("Face2", band)], Settings(pitch=pitch))
    q = r.quality
    middle = 2 * np.pi * (17.0 + 3.0 * np.cos(np.pi / 4))   # the ring's length, its middle
    assert r.count == int(np.floor(middle / pitch + 1e-9)), (r.count, middle / pitch)
    assert q["within5"] == 1.0 and q["crowded"] == 0.0, q
    assert q["nn_max"] - q["nn_min"] < 0.01 * pitch, q                  # divided evenly
    # on the band's middle: 3 mm from the fillet's axis circle, 45° round it
    rho = np.hypot(r.points[:, 0], r.points[:, 1])
    np.testing.assert_allclose(np.hypot(rho - 17.0, r.points[:, 2] - 27.0), 3.0, atol=1e-6)
    np.testing.assert_allclose(np.arctan2(r.points[:, 2] - 27.0, rho - 17.0), np.pi / 4,
                               atol=0.02)


def test_a_coarse_stl_of_a_cylinder_is_patterned_as_well_as_its_step(tmp_path):
    """A closed Ø20 × 20 cylinder exported as a coarse STL (MeshPart at 0.1 rad: 500 triangles,
    the caps strips of slivers from rim to rim with no vertex inside): its caps held one
    distance value, no row crossed them and the points there were holes filled at random
    (within ±5 % 0.80 against the STEP's 1.00).  A coarse mesh file is refined as a curved
    CAD face is, and patterned as the STEP is; a fine one is left as it is."""
    cyl = Part.makeCylinder(10.0, 20.0)
    step, stl = str(tmp_path / "cyl.step"), str(tmp_path / "cyl.stl")
    cyl.exportStep(step)
    mesh = MeshPart.meshFromShape(Shape=cyl, LinearDeflection=0.01, AngularDeflection=0.1)
    mesh.write(stl)
    assert mesh.CountFacets == 500
    from_step = pattern_file(step, Settings(pitch=0.5))
    from_stl = pattern_file(stl, Settings(pitch=0.5))
    q = from_stl.quality
    assert q["within5"] > 0.99 and q["holes"] < 0.001 and q["crowded"] == 0.0, q
    assert abs(from_stl.count - from_step.count) < 0.01 * from_step.count
    assert from_stl.info["engine"]["refined_mesh"]["from_triangles"] == 500
    # the bundled glass STL (MeshPart at 0.012 mm: 47 k triangles) needs no copy
    glass = os.path.join(HERE, "..", "resources", "samples", "glass.stl")
    again = pattern_file(glass, Settings(pitch=0.5))
    assert again.info["engine"].get("refined_mesh") is None and again.count > 10000


def test_a_cone_keeps_its_rings_whole_in_square_and_drifts_in_hex():
    """What the README says of hex on a cone: its rings change length row to row, so square
    (each ring divided evenly) stays uniform while hex's half-pitch shift cannot hold."""
    cone = Part.makeCone(10.0, 3.0, 15.0)
    side = next(f for f in cone.Faces if type(f.Surface).__name__ == "Cone")
    square = pattern_faces([("Face1", side)], Settings(pitch=0.5)).quality
    hex_ = pattern_faces([("Face1", side)], Settings(pitch=0.5, layout="hex")).quality
    assert square["within5"] > 0.99 and square["holes"] < 0.001, square
    assert hex_["within5"] < 0.8 and hex_["holes"] > 0.01, hex_


def test_micro_pitch_on_a_small_radius_follows_the_arc():
    """A quarter cylinder of R = 1 mm at d = 0.021 mm with the default settings (issue 13:
    within ±5 % was 0.524, 0.912 with --deflection 0.001): FreeCAD meshes it as 64 slivers
    3 mm long, which are cut into strips, not fanned by bisection (140 032 triangles and a
    minute; the strips are 9 216)."""
    cyl = Part.makeCylinder(1.0, 3.0, FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0, 0, 1), 90)
    face = next(f for f in cyl.Faces if type(f.Surface).__name__ == "Cylinder")
    r = pattern_faces([("Face1", face)], Settings(pitch=0.021))
    q = r.quality
    assert q["within5"] > 0.98 and q["crowded"] == 0.0 and q["holes"] < 0.001, q
    assert q["coverage"] > 0.95 and q["deviation_max"] < 1e-6
    fine = r.engine.info["refined_mesh"]
    assert fine["triangles"] < 20_000, fine


def test_a_report_made_beside_the_callers_work_is_the_report_made_at_once():
    """pattern_faces(quality_beside=True) returns before its quality report, which finish()
    waits for: the same points and, after it, the same figures as the report made at once,
    on the bundled seal's faces; finish() twice is once."""
    faces = select_faces(Part.read(os.path.join(HERE, "..", "resources", "samples", "seal.step")),
                         "all")
    settings = Settings(pitch=0.5)
    at_once = pattern_faces(faces, settings)
    beside = pattern_faces(faces, settings, quality_beside=True)
    np.testing.assert_array_equal(beside.points, at_once.points)
    assert beside.quality is None and beside.quality_detail is None and beside.pending
    assert beside.finish() is beside and beside.pending is None
    assert beside.finish() is beside
    timed = {"exact_check"}                 # its points checked within a time budget
    assert {k: v for k, v in beside.quality.items() if k not in timed} == \
        {k: v for k, v in at_once.quality.items() if k not in timed}
    assert beside.quality["exact_check"]["points"] == at_once.quality["exact_check"]["points"]
    assert beside.area == at_once.area and beside.timings["quality"] > 0
    assert beside.timings["total"] == pytest.approx(sum(
        beside.timings[k] for k in ("load", "tessellate", "pattern", "refine", "quality")))
    np.testing.assert_array_equal(beside.quality_detail.holes, at_once.quality_detail.holes)
    np.testing.assert_array_equal(beside.quality_detail.margin, at_once.quality_detail.margin)


def test_a_command_line_run_whose_report_fails_writes_nothing(tmp_path, monkeypatch, capsys):
    """The command line solves the machine and writes its CSV while the report is made in a
    thread: a report that fails then leaves no CSV and no report (the run's transaction), and
    says what failed."""
    import shutil

    from freecad_micropattern import cli
    from freecad_micropattern.cad import run as cad_run

    def broken(*args, **kwargs):
        raise MicroPatternError("the report broke")

    step = tmp_path / "seal.step"
    shutil.copy(os.path.join(HERE, "..", "resources", "samples", "seal.step"), step)
    monkeypatch.setattr(cad_run, "_measure", broken)
    assert cli.main(["pattern", str(step), "--pitch", "0.5", "--quiet"]) != 0
    assert "the report broke" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["seal.step"]
    monkeypatch.undo()                      # and the same run whole writes both
    assert cli.main(["pattern", str(step), "--pitch", "0.5", "--quiet"]) == 0
    assert sorted(os.listdir(tmp_path)) == ["seal.step", "seal_Results.csv", "seal_Results.json"]

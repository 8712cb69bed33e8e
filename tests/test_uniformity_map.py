"""The uniformity map and the hole regions the report names (issue 17).

Every pattern here is the product's own output (the CLI's or the CAD layer's), with rows taken
out where a hole is wanted: the hole region the report names, and the one the map draws, must
be where the rows were removed, within a pitch, also across a full cylinder's seam.
"""

import json
import math
import os

import numpy as np
import pytest

from cad_support import Part
from cli_support import ARC_STL, SAMPLES, bad, ok, run_cli

from freecad_micropattern.cad.flat_faces import name_regions, unwrap
from freecad_micropattern.cad.run import pattern_faces
from freecad_micropattern.engine import Settings, flat_map, pattern, quality, read_mesh
from freecad_micropattern.engine.plot import (COLOURS, render, result_map, uniformity_map,
                                              write_uniformity_map)
from freecad_micropattern.engine.plot_summary import write_summary

D = 0.5


def _side(solid):
    return [f for f in solid.Faces if type(f.Surface).__name__ in ("Cylinder", "Cone")][0]


def _with_hole(result, remove):
    """The figures and detail of ``result``'s pattern without the points ``remove`` (N,) bool,
    with the CAD layer's face names and boxes."""
    keep = ~remove
    eng = result.engine
    q, det = quality.measure_detailed(result.points[keep], result.settings.pitch, eng.topology,
                                      tri=eng.tri[keep])
    if result.flatten is not None:
        name_regions(result.flatten, q, det, result.face_labels)
    return q, det, keep


def _hole_pixels(png):
    import matplotlib.image as mpimg
    import io

    rgb = (mpimg.imread(io.BytesIO(png), format="png")[..., :3] * 255).round().astype(int)
    hole = np.array([int(COLOURS["hole"][i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.count_nonzero(np.all(np.abs(rgb - hole) <= 6, axis=-1)))


def test_mesh_pattern_with_rows_removed_names_the_band():
    """The CLI's engine on a mesh file (the bundled arc STL): a band three rows wide taken
    out across the surface is the worst (and only large) hole region; its box in space holds
    the band within a pitch; the map draws its samples in the band and boxes it."""
    res = pattern(read_mesh(ARC_STL), Settings(pitch=D))
    p = res.points
    lo, hi = np.percentile(p[:, 2], [40, 40]) + np.array([0.0, 3 * D])
    band = (p[:, 2] > lo) & (p[:, 2] < hi)
    keep = ~band
    q, det = quality.measure_detailed(p[keep], D, res.topology, tri=res.tri[keep])
    worst = q["worst_region"]
    assert q["holes"] > 0.01 and worst["share_of_holes"] > 0.9
    z_lo, z_hi = worst["box_mm"][0][2], worst["box_mm"][1][2]
    assert lo - D <= z_lo and z_hi <= hi + D, (z_lo, z_hi, lo, hi)
    assert z_hi - z_lo > D                     # the band, not a speck of it
    assert all(lo - D <= z <= hi + D for z in det.holes[det.regions.label == 0][:, 2])
    panels = flat_map.panels(res.topology, D, p[keep], res.tri[keep], det)
    assert [pn.kind for pn in panels] == ["projected"]
    assert len(panels[0].holes) == len(det.holes)
    png = render(uniformity_map(panels, D, q, det.nn), "png")
    assert _hole_pixels(png) > 200


def test_hole_across_a_cylinder_seam_is_one_region_carried_over_the_seam():
    """A full cylinder (its seam at angle 0) with the points within ±0.3 rad of the seam
    removed over 5 < z < 12: one hole region, named on the face, its u box centred on the
    seam (π R from the map's middle) and as wide as the band within a pitch."""
    R = 5.0
    result = pattern_faces([("Side", _side(Part.makeCylinder(R, 20)))], Settings(pitch=D))
    p = result.points
    theta = np.arctan2(p[:, 1], p[:, 0])
    q, det, _ = _with_hole(result, (np.abs(theta) < 0.3) & (p[:, 2] > 5) & (p[:, 2] < 12))
    worst = q["worst_region"]
    assert q["hole_regions"] == 1
    assert worst["face"] == "Side" and worst["across_seam"] is True
    u_lo, u_hi = worst["u_mm"]
    seam = math.pi * R
    assert abs(0.5 * (u_lo + u_hi) - seam) < D
    assert 0.6 * R - 2 * D < u_hi - u_lo <= 0.6 * R + D
    v_lo, v_hi = worst["v_mm"]                 # z from the face's middle (z = 10)
    assert -5 - D <= v_lo < -5 + D and 2 - D < v_hi <= 2 + D


def test_unwrap_moves_only_a_region_split_by_the_seam():
    period = 2 * math.pi
    assert np.array_equal(unwrap(np.array([1.0, 1.2, 1.4]), period), [1.0, 1.2, 1.4])
    out = unwrap(np.array([0.1, 6.2, 0.2]), period)
    assert np.allclose(out, [0.1 + period, 6.2, 0.2 + period])
    assert np.array_equal(unwrap(np.array([0.1, 6.2]), None), [0.1, 6.2])


def test_arc_length_map_unrolls_a_cylinder_and_a_cone_to_their_true_size():
    """The panels' boundaries: a full cylinder R 5 × 20 unrolls to 2πR × 20, a cone frustum
    (radii 6 and 3, height 9) to its two circle lengths and its slant height."""
    result = pattern_faces([("Side", _side(Part.makeCylinder(5, 20)))], Settings(pitch=D))
    (panel,) = result.map_panels()
    ends = panel.edges.reshape(-1, 2)
    assert panel.kind == "surface"
    assert np.ptp(ends[:, 0]) == pytest.approx(2 * math.pi * 5, rel=2e-3)
    assert np.ptp(ends[:, 1]) == pytest.approx(20, rel=1e-6)
    cone = pattern_faces([("Cone", _side(Part.makeCone(6, 3, 9)))], Settings(pitch=D))
    (panel,) = cone.map_panels()
    ends = panel.edges.reshape(-1, 2)
    slant = math.hypot(9, 3)
    bottom = ends[np.isclose(ends[:, 1], ends[:, 1].min(), atol=1e-6)]
    top = ends[np.isclose(ends[:, 1], ends[:, 1].max(), atol=1e-6)]
    assert np.ptp(ends[:, 1]) == pytest.approx(slant, rel=1e-6)
    assert np.ptp(bottom[:, 0]) == pytest.approx(2 * math.pi * 6, rel=2e-3)
    assert np.ptp(top[:, 0]) == pytest.approx(2 * math.pi * 3, rel=2e-3)


def test_running_trapezoid_is_scipys_to_the_bit():
    """The arc-length map integrates |S_u| and |S_v| with its own running trapezoid (scipy's
    integrate module costs a new process 50 ms to import): scipy's numbers exactly, along
    either axis, on uneven nodes."""
    from scipy.integrate import cumulative_trapezoid

    from freecad_micropattern.cad.flat_faces import GRID, _running_trapezoid

    rng = np.random.default_rng(7)
    for _ in range(3):
        y = rng.random((GRID, GRID)) * 40.0
        x = np.cumsum(rng.random(GRID)) - 3.0
        for axis in (0, 1):
            assert np.array_equal(_running_trapezoid(y, x, axis),
                                  cumulative_trapezoid(y, x, axis=axis, initial=0.0))


def test_filleted_block_top_strip_is_named_and_drawn():
    """The top of a 40 × 30 block with filleted top edges, patterned by slicing-chain with
    planes across x: the fillets along y are cut along their length, so their rows are a
    pitch apart in plan, not along the arc.  The worst hole region is a strip on one of those
    fillets, named by its face, narrow in u and as long as the fillet in v; the map draws it
    in black (hundreds of pixels)."""
    box = Part.makeBox(40, 30, 10)
    top = [e for e in box.Edges if e.BoundBox.ZMin > 9.99]
    solid = box.makeFillet(3, top)
    faces = [("Face%d" % (i + 1), f) for i, f in enumerate(solid.Faces)
             if f.BoundBox.ZMin > 6.99]
    result = pattern_faces(faces, Settings(pitch=D, method="slicing-chain", direction="x"))
    q = result.quality
    worst = q["worst_region"]
    face = dict(faces)[worst["face"]]
    assert type(face.Surface).__name__ == "Cylinder"
    assert abs(face.Surface.Axis.y) > 0.99              # a fillet along y
    assert worst["u_mm"][1] - worst["u_mm"][0] < 2 * D
    assert worst["v_mm"][1] - worst["v_mm"][0] > 0.8 * 30
    png = render(result_map(result), "png")
    assert _hole_pixels(png) > 300


def test_map_formats_and_points_denser_than_pixels(tmp_path):
    """PNG, SVG and PDF by the extension (magic bytes); anything else refused, nothing
    written.  Points farther apart than 2.5 pixels are dots (a scatter), closer ones an image
    of their mean spacing per pixel (how a million points draw in a second): both show."""
    from matplotlib.collections import PathCollection
    from matplotlib.image import AxesImage

    result = pattern_faces([("Top", Part.makePlane(20, 10))], Settings(pitch=D))
    det = result.quality_detail
    panels = result.map_panels()
    for dpi, kind in ((110, PathCollection), (8, AxesImage)):
        fig = uniformity_map(panels, D, result.quality, det.nn, dpi=dpi, compact=True)
        drawn = [c for c in fig.axes[0].get_children() if isinstance(c, (PathCollection,
                                                                        AxesImage))]
        assert any(isinstance(c, kind) and c.get_array() is not None and
                   c.get_array().size > 0 for c in drawn), (dpi, drawn)
    for ext, magic in (("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")):
        path = write_uniformity_map(str(tmp_path / ("m." + ext)), panels, D, result.quality,
                                    det.nn, "plane", det.spacing)
        assert open(path, "rb").read(5).startswith(magic)
    with pytest.raises(Exception, match="must end in .png, .svg or .pdf"):
        write_uniformity_map(str(tmp_path / "m.txt"), panels, D, result.quality, det.nn)
    assert not os.path.exists(tmp_path / "m.txt")


def test_histogram_counts_every_point_of_the_report_and_reads_plainly():
    """The histogram beside the map is one step outline of the report's own nearest-neighbour
    distances (200 bins over 0..2 d, every point counted, the bins' counts those of the
    report's nn), on a log axis labelled 1, 10, 100, 1000, 10⁴…; the panel's extent holds
    every point, boundary edge and hole sample.  The pattern: the CLI's sample part with rows
    taken out, so the histogram has a tail."""
    from matplotlib.patches import StepPatch

    from freecad_micropattern.engine.plot import _extent, _power_of_ten

    result = pattern(read_mesh(ARC_STL), Settings(pitch=D))
    remove = np.zeros(result.count, dtype=bool)
    remove[result.count // 3: result.count // 3 + 40] = True
    keep = ~remove
    q, det = quality.measure_detailed(result.points[keep], D, result.topology,
                                      tri=result.tri[keep])
    panels = flat_map.panels(result.topology, D, result.points[keep], result.tri[keep], det)
    fig = uniformity_map(panels, D, q, det.nn, "arc")
    hist = fig.axes[len(panels)]
    steps = [c for c in hist.get_children() if isinstance(c, StepPatch)]
    assert len(steps) == 1 and len(hist.patches) == 2       # the outline and the ±5 % span
    counts, edges = steps[0].get_data()[:2]
    expect, _ = np.histogram(np.clip(det.nn / D, 0, 2), bins=200, range=(0.0, 2.0))
    assert np.array_equal(counts, expect) and counts.sum() == keep.sum()
    assert np.allclose(edges, np.linspace(0.0, 2.0, 201))
    assert hist.get_yscale() == "log" and hist.get_ylim()[1] > counts.max()
    assert [_power_of_ten(v) for v in (1, 10, 100, 1000, 1e4, 1e6, 0.1)] == [
        "1", "10", "100", "1000", "10⁴", "10⁶", "10⁻¹"]
    assert render(fig, "png").startswith(b"\x89PNG")
    for panel in panels:
        lo, hi = _extent(panel)
        for xy in (panel.points, panel.edges.reshape(-1, 2), panel.holes):
            if len(xy):
                assert np.all(xy >= lo) and np.all(xy <= hi)


def test_cli_plot_svg_and_report_names_the_worst_region(tmp_path):
    out = tmp_path / "s.csv"
    proc = run_cli("pattern", os.path.join(SAMPLES, "seal.step"), "--faces", "Face1",
                   "--pitch", "0.5", "--out", out, "--plot", tmp_path / "s.svg", "--quiet")
    ok(proc)
    report = json.loads((tmp_path / "s.json").read_text())
    q = report["quality"]
    assert report["outputs"]["plot"] == str(tmp_path / "s.svg")
    assert (tmp_path / "s.svg").read_bytes().startswith(b"<?xml")
    assert "hole_regions" in q and "worst_region" in q
    if q["worst_region"]:
        assert q["worst_region"]["face"] == "Face1"
    bad(run_cli("pattern", os.path.join(SAMPLES, "seal.step"), "--pitch", "0.5",
                "--out", tmp_path / "t.csv", "--plot", tmp_path / "t.jpg"),
        "must end in .png, .svg or .pdf")
    assert not os.path.exists(tmp_path / "t.csv")


def test_batch_writes_a_map_per_job_and_a_one_page_summary(tmp_path):
    """``"plot": true`` in the defaults: each job's map beside its CSV, the summary (every
    job, the failed one too) named in the combined report; a summary that would overwrite a
    job's CSV is refused before any job runs."""
    import shutil

    shutil.copy(ARC_STL, tmp_path / "arc.stl")
    shutil.copy(os.path.join(SAMPLES, "plane.step"), tmp_path / "plane.step")
    spec = {"defaults": {"pitch": 1.0, "plot": True},
            "jobs": [{"input": "arc.stl"}, {"input": "plane.step", "pitch": 2.0},
                     {"input": "missing.step"}]}
    (tmp_path / "jobs.json").write_text(json.dumps(spec))
    proc = run_cli("batch", tmp_path / "jobs.json", "--quiet")
    assert proc.returncode == 2, proc.stderr           # one job failed
    combined = json.loads((tmp_path / "jobs_report.json").read_text())
    assert combined["summary"] == str(tmp_path / "jobs_summary.png")
    assert (tmp_path / "jobs_summary.png").read_bytes().startswith(b"\x89PNG")
    for stem in ("arc_Results", "plane_Results"):
        assert (tmp_path / (stem + "_map.png")).read_bytes().startswith(b"\x89PNG")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for name, text in (("arc_Results.csv", "would overwrite the CSV"),
                       ("plane_Results_map.png", "would overwrite the map"),
                       ("summary.txt", "must end in .png, .svg or .pdf")):
        spec["summary"] = name
        (tmp_path / "jobs.json").write_text(json.dumps(spec))
        before["jobs.json"] = (tmp_path / "jobs.json").read_bytes()
        bad(run_cli("batch", tmp_path / "jobs.json"), text)
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_summary_rows_and_flags(tmp_path):
    rows = [{"index": 1, "input": "/a/part.step", "status": "ok", "points": 10,
             "figures": {"pitch_mm": 0.5, "coverage": 0.9, "within5": 0.5, "crowded": 0.0,
                         "holes": 0.1, "worst_region": {"area_mm2": 2.0, "face": "Face2"}},
             "thumbnail": None},
            {"index": 2, "input": "/a/b.stl", "status": "failed", "error": "boom"}]
    path = write_summary(str(tmp_path / "s.pdf"), rows, "jobs")
    assert open(path, "rb").read(4) == b"%PDF"

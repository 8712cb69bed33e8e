#!/usr/bin/python3
"""MicroPattern benchmarks (``make bench``): measured here, written to docs/benchmarks.md.

Every figure is measured by the project's own code in one run on this machine;
speed is compared with FreeCAD's own C++ ``Mesh.crossSections`` on the same
mesh and the same planes.  Usage::

    /usr/bin/python3 tools/bench.py [--only NAME[,NAME]] [--quick] [--no-write]

Sections: ``engine`` (slicing vs crossSections, thesis-sized case, memory) and the others of
``SECTIONS`` (``corpus``: the parts of tests/data/corpus.py).
Tessellations of the glass sample are cached in ``build/bench/``.
"""

import argparse
import gc
import os
import platform
import sys
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.append("/usr/lib/freecad-python3/lib")

import numpy as np  # noqa: E402

import FreeCAD  # noqa: E402,F401  (before Part/Mesh, or plain python3 segfaults)
import Mesh  # noqa: E402
import MeshPart  # noqa: E402
import Part  # noqa: E402

from freecad_micropattern.engine import Settings, TriMesh, build_topology, pattern  # noqa: E402
from freecad_micropattern.engine.methods import plane_levels  # noqa: E402
from freecad_micropattern.engine.patterning import topology_vertex_normals  # noqa: E402

CACHE = os.path.join(ROOT, "build", "bench")
SAMPLES = os.path.join(ROOT, "resources", "samples")


def machine_description():
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    import scipy

    return ("%s, %d cores, %.0f GiB RAM; %s; Python %s, numpy %s, scipy %s, FreeCAD %s"
            % (cpu, os.cpu_count(), mem, platform.platform(), platform.python_version(),
               np.__version__, scipy.__version__, ".".join(FreeCAD.Version()[:3])))


def glass_mesh(deflection):
    """FreeCAD Mesh of the glass sample at a linear deflection (cached as binary STL)."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, "glass_%g.stl" % deflection)
    if os.path.exists(path):
        return Mesh.Mesh(path), path, None
    shape = Part.read(os.path.join(SAMPLES, "glass.step"))
    t = time.perf_counter()
    mesh = MeshPart.meshFromShape(Shape=shape, LinearDeflection=deflection,
                                  AngularDeflection=0.5, Relative=False)
    dt = time.perf_counter() - t
    mesh.write(path)
    return mesh, path, dt


def to_trimesh(fc_mesh, source):
    points, facets = fc_mesh.Topology
    verts = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64)
    return TriMesh(verts, np.array(facets, dtype=np.int64), source=source)


def median_of(fn, repeat):
    """(the ``repeat`` times sorted, the output of the median run)."""
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        runs.append((time.perf_counter() - t, out))
    runs.sort(key=lambda run: run[0])
    return [t for t, _ in runs], runs[len(runs) // 2][1]


def best_of(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def bench_engine(quick=False):
    """Engine slice+chain+place+normals against Mesh.crossSections."""
    rows = []
    cases = ([(0.012, 0.5), (0.012, 0.1)] if quick
             else [(0.012, 0.5), (0.012, 0.1), (0.001, 0.5), (0.001, 0.1)])
    for deflection, pitch in cases:
        fc, path, tess_time = glass_mesh(deflection)
        mesh = to_trimesh(fc, path)
        t = time.perf_counter()
        topo = build_topology(mesh)
        topology_vertex_normals(topo)
        prep = time.perf_counter() - t
        settings = Settings(pitch=pitch, direction="y", method="slicing-chain")
        levels = plane_levels(topo.mesh.vertices[:, 1], pitch, settings.margin_mm)
        planes = [(FreeCAD.Vector(0, float(y), 0), FreeCAD.Vector(0, 1, 0)) for y in levels]
        t_cs, sections = best_of(lambda: fc.crossSections(planes, 1e-6),
                                 1 if len(levels) > 400 else 3)
        t_engine, result = best_of(lambda: pattern(topo, settings, quality=False), 3)
        tracemalloc.start()
        pattern(topo, settings, quality=False)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows.append({
            "triangles": mesh.n_triangles, "deflection": deflection, "pitch": pitch,
            "planes": len(levels), "points": result.count,
            "crosssections_s": t_cs, "engine_s": t_engine, "ratio": t_cs / t_engine,
            "prep_s": prep, "tessellate_s": tess_time, "peak_mb": peak / 2**20,
            "polylines": sum(len(s) for s in sections), "chains": result.info["chains"],
        })
        print("engine: %7d triangles, d=%.2f mm, %4d planes, %8d points: crossSections %.3f s, "
              "engine %.3f s, ratio %.1f x, peak %.0f MB (prep %.2f s)"
              % (mesh.n_triangles, pitch, len(levels), result.count, t_cs, t_engine,
                 t_cs / t_engine, peak / 2**20, prep), flush=True)
    md = ["## Engine against FreeCAD's Mesh.crossSections", "",
          "Glass sample (`resources/samples/glass.step`, 12 075 mm², surface of revolution about "
          "Y) tessellated by MeshPart; planes normal to Y at the engine's own plane positions. "
          "*crossSections* slices and chains only; *engine* is `pattern(..., quality=False)`: "
          "levels, slicing, chaining, placement and smooth normals. *prep* (welding, edge table, "
          "orientation, vertex normals) is done once per mesh and shown separately. Peak memory is "
          "what numpy allocates during one engine run (tracemalloc).", "",
          "| triangles | pitch mm | planes | points | crossSections s | engine s | ratio | prep s "
          "| engine peak MB |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append("| %d | %.2f | %d | %d | %.3f | %.3f | **%.1f×** | %.2f | %.0f |" % (
            r["triangles"], r["pitch"], r["planes"], r["points"], r["crosssections_s"],
            r["engine_s"], r["ratio"], r["prep_s"], r["peak_mb"]))
    md += ["", "Targets (issue 2): ratio ≥ 10× at ~500 k triangles and d = 0.1 mm; the "
           "thesis-sized case (~47 k triangles, d = 0.5 mm; thesis: 122–221 s in MATLAB) under "
           "0.15 s; 1 M points under 1.5 GB.", ""]
    return "\n".join(md), rows


def uniformity_surfaces():
    """(name, description, TriMesh) of the surfaces the uniformity targets are measured on."""
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    import meshes

    from freecad_micropattern.engine import read_mesh

    out = []
    for name, text in (("plane", "thesis plane 50 × 20 mm"),
                       ("arc", "thesis extruded arc, 562 mm²"),
                       ("glass", "glass-like surface of revolution, 12 075 mm²")):
        out.append((name, text, read_mesh(os.path.join(SAMPLES, name + ".stl"))))
    out += [("cylinder", "full cylinder r 10, length 20", meshes.cylinder(10, 20, 200, 60)),
            ("sphere cap", "sphere cap R 20 to 57°, with its pole",
             meshes.sphere_cap(20, 1.0, 80, 240)),
            ("saddle", "saddle z = 0.02 (x² − y²), 20 × 20", meshes.saddle(20, 0.02, 120)),
            ("torus", "torus R 20, r 6 (closed)", meshes.torus(20, 6, 240, 80))]
    return out


UNIFORMITY_RUNS = [
    ("geodesic (default)", dict(method="geodesic", layout="square")),
    ("geodesic hex", dict(method="geodesic", layout="hex")),
    ("slicing-chain", dict(method="slicing-chain")),
    ("slicing-chain thesis", dict(method="slicing-chain", placement="thesis")),
    ("slicing-chain-modified", dict(method="slicing-chain-modified")),
    ("slicing", dict(method="slicing", placement="thesis")),
    ("direct", dict(method="direct")),
]

# the thesis' own "% points obtained" for its versions of the three samples
THESIS_COVERAGE = {"plane": "99 % (4.1)", "arc": "98 % Z, 87 % X, 61 % Y (4.2)",
                   "glass": "74–87 % slicing-chain, 98 % modified (4.4, 4.7)"}


def bench_uniformity(quick=False):
    """Every method on every target surface at 0.5 and 0.1 mm (quality report figures)."""
    pitches = (0.5,) if quick else (0.5, 0.1)
    rows = []
    for name, text, mesh in uniformity_surfaces():
        topo = build_topology(mesh)
        for pitch in pitches:
            for label, kw in UNIFORMITY_RUNS:
                if pitch < 0.5 and label in ("slicing", "direct"):
                    continue           # thesis baselines: their failure is already clear at 0.5
                t = time.perf_counter()
                r = pattern(topo, Settings(pitch=pitch, **kw))
                dt = time.perf_counter() - t
                q = r.quality
                ok = (q["coverage"] >= 0.97 and (q["within5"] or 0) >= 0.95
                      and (q["crowded"] or 0) <= 0.005 and (q["holes"] or 0) <= 0.005)
                rows.append(dict(surface=name, text=text, pitch=pitch, method=label, points=r.count,
                                 coverage=q["coverage"], within5=q["within5"], crowded=q["crowded"],
                                 holes=q["holes"], time=dt, ok=ok))
                print("uniformity: %-10s d=%.1f %-24s %8d points cov %.3f w5 %s crowd %s holes %s "
                      "%.2f s %s"
                      % (name, pitch, label, r.count, q["coverage"], q["within5"], q["crowded"],
                         q["holes"], dt, "OK" if ok else "-"), flush=True)

    def pct(v, digits=1):
        return "–" if v is None else ("%." + str(digits) + "f") % (100 * v)

    md = ["## Uniformity: every method on every surface", "",
          "Quality report figures (`engine/quality.py`): coverage N·d²/A (N·(√3/2)·d²/A for hex), "
          "share of points whose nearest neighbour is within ±5 % of d, share crowded below 0.9 d, "
          "share of the surface in holes (farther than 0.8 d from every point, 0.75 d away from "
          "the boundary). Targets (issue 6) for the default: coverage ≥ 97 %, within ±5 % ≥ 95 %, "
          "crowded ≤ 0.5 %, holes ≤ 0.5 %. ✓ marks a run that meets all four. Direction `auto` "
          "unless the method fixes it; time is the whole `pattern()` call with the quality "
          "report.", ""]
    for name, text, _ in uniformity_surfaces():
        md += ["### %s — %s" % (name, text), ""]
        if name in THESIS_COVERAGE:
            md += ["Thesis, on its own version of this surface: %s." % THESIS_COVERAGE[name], ""]
        md += ["| d mm | method | points | coverage % | within ±5 % | crowded % | holes % "
               "| time s | targets |",
               "|---:|---|---:|---:|---:|---:|---:|---:|:-:|"]
        for r in rows:
            if r["surface"] != name:
                continue
            md.append("| %.1f | %s | %d | %s | %s | %s | %s | %.2f | %s |" % (
                r["pitch"], r["method"], r["points"], pct(r["coverage"]), pct(r["within5"]),
                pct(r["crowded"], 2), pct(r["holes"], 2), r["time"], "✓" if r["ok"] else ""))
        md.append("")
    return "\n".join(md), rows


def bench_speed_revolution(quick=False):
    """The glass (~12 000 mm²) at d = 0.1 mm, about a million points, end to end."""
    import subprocess
    import tempfile

    rows = []
    out = tempfile.mkdtemp(prefix="mp_bench_")
    for inp in ("glass.stl", "glass.step"):
        cmd = [sys.executable, "-m", "freecad_micropattern", "pattern", os.path.join(SAMPLES, inp),
               "--pitch", "0.1", "--out", os.path.join(out, "g.csv"), "--report",
               os.path.join(out, "g.json"), "--quiet"]
        t = time.perf_counter()
        done = subprocess.run(cmd, cwd=ROOT)
        dt = time.perf_counter() - t
        import json

        with open(os.path.join(out, "g.json")) as fh:
            rep = json.load(fh)
        rows.append(dict(input=inp, seconds=dt, points=rep["counts"]["points"], rc=done.returncode,
                         timings=rep["timings"], coverage=rep["quality"]["coverage"]))
        print("speed: %s d=0.1: %d points in %.1f s end to end (%s)" % (
            inp, rep["counts"]["points"], dt,
            ", ".join("%s %.1f" % (k, v) for k, v in rep["timings"].items())), flush=True)
    md = ["## Speed: the surface of revolution at d = 0.1 mm", "",
          "`python3 -m freecad_micropattern pattern glass.{stl,step} --pitch 0.1` as a new process "
          "(FreeCAD start-up, reading, tessellation for STEP, pattern with `auto` direction, exact "
          "refinement for STEP, quality report, machine angles, CSV and JSON). Target (issue 6): "
          "under 15 s.", "",
          "| input | points | coverage % | seconds end to end | stages (s) |",
          "|---|---:|---:|---:|---|"]
    for r in rows:
        md.append("| %s | %d | %.1f | %.1f | %s |" % (
            r["input"], r["points"], 100 * r["coverage"], r["seconds"],
            ", ".join("%s %.1f" % (k, v) for k, v in r["timings"].items()
                      if k not in ("read", "cad_total", "run_total"))))
    md.append("")
    return "\n".join(md), rows


def bench_refine(quick=False):
    """Exact refinement onto B-rep faces: speed and accuracy (issue 3 targets)."""
    import importlib.util

    from freecad_micropattern.cad import pattern_faces

    spec = importlib.util.spec_from_file_location(
        "make_cad_data", os.path.join(ROOT, "tests", "data", "cad", "make_cad_data.py"))
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    cases = [("B-spline (wavy) face", mk.wavy_face(), 0.25)]
    glass = Part.read(os.path.join(SAMPLES, "glass.step")).Faces[0]
    cases.append(("glass (B-spline surface of revolution)", glass, 0.5))
    cyl = Part.makeCylinder(10, 20).Faces[0]
    cases.append(("cylinder r 10", cyl, 0.1))
    rows = []
    for name, face, pitch in cases:
        r = pattern_faces([face], Settings(pitch=pitch), check=None)
        t = r.timings
        rows.append(dict(name=name, pitch=pitch, points=r.count, refine=t["refine"],
                         us=1e6 * t["refine"] / max(r.count, 1), dev=r.quality["deviation_max"],
                         nerr=r.quality["normal_error_max_deg"], tess=t["tessellate"],
                         triangles=r.tessellation["triangles"],
                         deflection=r.tessellation["deflection_mm"]))
        print("refine: %s d=%g: %d points refined in %.2f s (%.1f us/point), "
              "deviation max %.2g mm, "
              "normal error max %.2g deg" % (name, pitch, r.count, t["refine"], rows[-1]["us"],
                                             rows[-1]["dev"], rows[-1]["nerr"]), flush=True)
    md = ["## Exact refinement onto the B-rep faces", "",
          "`cad.pattern_faces` with the default (exact) normals: each engine point is moved to the "
          "closest point of its exact face (Gauss-Newton from the triangle's interpolated (u, v)) "
          "and takes `face.normalAt` there. Deviation and normal error are measured independently "
          "by OpenCASCADE on **every** point (`check=None`). Targets (issue 3): deviation ≤ 1e-6 "
          "mm, normal error ≤ 0.01°, 50 k points refined in under 3 s.", "",
          "| face | pitch mm | points | tessellation | refine s | µs / point | deviation max mm "
          "| normal error max ° |",
          "|---|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        md.append("| %s | %g | %d | %d triangles at %.3g mm, %.2f s | %.2f | %.1f | %.1e | %.1e |"
                  % (
            r["name"], r["pitch"], r["points"], r["triangles"], r["deflection"], r["tess"],
            r["refine"], r["us"], r["dev"], r["nerr"]))
    md.append("")
    return "\n".join(md), rows


def bench_machine(quick=False):
    """Machining order (issue 4): modelled time raw / zig-zag / optimised on the curved
    samples for every built-in profile, 100 k-point ordering time, rs274 read-backs."""
    from freecad_micropattern.cad import pattern_file
    from freecad_micropattern.engine import gcode, ordering, readback

    profiles = ["thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt", "head-bc"]
    tolerances = [0.0, 2.0] if quick else [0.0, 1.0, 2.0]
    cases = [("arc", 0.35, "auto"), ("arc", 0.35, "z"), ("glass", 1.0, "auto")]
    if not quick:
        cases.append(("glass", 0.5, "auto"))
    rows, patterns = [], {}
    for sample, pitch, direction in cases:
        res = pattern_file(os.path.join(SAMPLES, sample + ".step"),
                           Settings(pitch=pitch, direction=direction), check=0)
        patterns[sample, pitch, direction] = res
        for prof in profiles:
            for tol in tolerances:
                t = time.perf_counter()
                plan = ordering.plan_machining(res.points, res.normals, prof, mode="optimise",
                                               tolerance=tol, rows=res.row)
                took = time.perf_counter() - t
                times = plan.times
                rows.append({
                    "sample": sample, "pitch": pitch, "direction": direction,
                    "points": len(res.points), "profile": prof, "tolerance": tol,
                    "holes": len(plan.order), "groups": plan.n_groups,
                    "raw_s": times["raw"]["total_s"], "zigzag_s": times["zigzag"]["total_s"],
                    "optimised_s": times["chosen"]["total_s"],
                    "rot_zigzag": times["zigzag"]["rotations"],
                    "rot_optimised": times["chosen"]["rotations"],
                    "ratio": times["zigzag"]["total_s"] / times["chosen"]["total_s"],
                    "seconds": took})
                r = rows[-1]
                print("machine: %s %.2f %s %s tol %g: %d holes, %d groups, raw %.0f s, zig-zag "
                      "%.0f s, optimised %.0f s (%.2fx), ordered in %.2f s"
                      % (sample, pitch, direction, prof, tol, r["holes"], r["groups"],
                         r["raw_s"], r["zigzag_s"], r["optimised_s"], r["ratio"], took),
                      flush=True)

    # 100 k points: the glass sample at 0.345 mm (synthetic cap of normals with --quick)
    big = []
    if quick:
        rng = np.random.default_rng(7)
        v = rng.normal(size=(100_000, 3))
        v[:, 2] = np.abs(v[:, 2]) + 1.0
        v /= np.linalg.norm(v, axis=1)[:, None]
        big_p, big_n, big_rows, big_name = 40.0 * v, v, None, "synthetic cap, 100 000 points"
    else:
        res = pattern_file(os.path.join(SAMPLES, "glass.step"),
                           Settings(pitch=0.345, direction="auto"), check=0)
        big_p, big_n, big_rows = res.points, res.normals, res.row
        big_name = "glass.step at 0.345 mm, %d points" % len(res.points)
    for prof in ("thesis", "linuxcnc-xyzac-trt"):
        for tol in (0.0, 1.0):
            t = time.perf_counter()
            plan = ordering.plan_machining(big_p, big_n, prof, mode="optimise", tolerance=tol,
                                           rows=big_rows, compare=False)
            took = time.perf_counter() - t
            big.append({"profile": prof, "tolerance": tol, "points": len(big_p),
                        "holes": len(plan.order), "groups": plan.n_groups, "seconds": took,
                        "optimise_s": plan.timings.get("optimise"),
                        "optimised_s": plan.times["chosen"]["total_s"]})
            print("machine: 100k %s tol %g: %d holes ordered in %.2f s"
                  % (prof, tol, len(plan.order), took), flush=True)

    # every built-in profile's program through LinuxCNC's interpreter
    checks = []
    if readback.rs274_path():
        import tempfile

        res = patterns["glass", 1.0, "auto"]
        with tempfile.TemporaryDirectory() as work:
            for prof in profiles:
                plan = ordering.plan_machining(res.points, res.normals, prof, tolerance=1.0,
                                               rows=res.row, compare=False)
                for dialect in ("linuxcnc", "linuxcnc-tcp"):
                    if prof == "head-bc" and dialect == "linuxcnc":
                        continue
                    opt = gcode.GcodeOptions(dialect=dialect, cycle="G83")
                    prog = gcode.make_program(plan, opt)
                    path = os.path.join(work, "%s-%s.ngc" % (prof, dialect))
                    gcode.write_program(path, prog)
                    t = time.perf_counter()
                    chk = readback.check_program(readback.run_rs274(path), plan, opt, prog)
                    checks.append({"profile": prof, "dialect": dialect, "holes": len(plan.order),
                                   "lines": len(prog.lines), "ok": chk.ok,
                                   "problems": len(chk.problems),
                                   "pos_err": chk.max_position_error_mm,
                                   "axis_err": chk.max_axis_error_deg,
                                   "seconds": time.perf_counter() - t})

    md = ["## Machining order (modelled time)", "",
          "`engine/ordering.py` on the bundled curved samples, patterned through the CAD layer "
          "(`pattern_file`, default method). *raw* is the pattern's own order, *zig-zag* the rows "
          "of the pattern with every other row reversed, *optimised* the default `--order "
          "optimise`: normals within the tolerance share one rotary setting, holes of a setting "
          "are joined by nearest neighbour + 2-opt, the settings are toured by nearest neighbour "
          "+ 2-opt on rotary + XY time, then a windowed 2-opt (40 positions, time-boxed to 4 s) "
          "runs over the whole sequence. Zig-zag and optimised orders use the same shared "
          "settings, so the ratio is the order alone. Time model: the profile's rapid speed per "
          "axis (coordinated: the slowest axis decides) and rotary speeds (LinuxCNC sim values: "
          "20 mm/s, 30°/s; head-bc 200 mm/s, 60°/s), a retract to the swing-clearing safe height "
          "before every rotation and back down, G98 canned cycle per hole (R 1 mm above, 0.05 mm "
          "deep, 100 mm/min). Unreachable points (beyond the profile's limits) are left out.",
          "",
          "| sample | pitch mm | rows | profile | tol ° | holes | settings | raw s | zig-zag s "
          "| optimised s | zig-zag / optimised | rotations zz → opt | order s |",
          "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append("| %s | %.2f | %s | %s | %g | %d | %d | %.0f | %.0f | %.0f | **%.2f×** | "
                  "%d → %d | %.2f |" % (
                      r["sample"], r["pitch"], r["direction"], r["profile"], r["tolerance"],
                      r["holes"], r["groups"], r["raw_s"], r["zigzag_s"], r["optimised_s"],
                      r["ratio"], r["rot_zigzag"], r["rot_optimised"], r["seconds"]))
    md += ["", "Reading the table: with tolerance 0 every distinct normal is its own rotary "
           "setting. On the arc with `--direction auto` the pattern's rows run along the "
           "cylinder's axis, so each row already shares one normal and the zig-zag is as good "
           "as any order (1.0×); with rows along the arc (`--direction z`) the zig-zag rotates "
           "at every hole and the optimised order is several times faster. On the glass every "
           "point has its own normal, so at tolerance 0 each hole costs a retract and a rotation "
           "in any order (≈1.0×); sharing settings within 1–2° is what makes the optimised "
           "order ≥ 2× faster than the zig-zag.", "",
           "### Ordering 100 000 points", "", "Input: %s." % big_name, "",
           "| profile | tol ° | holes | settings | plan s (solve + group + order + solve) "
           "| of which ordering s | modelled s |", "|---|---:|---:|---:|---:|---:|---:|"]
    for b in big:
        md.append("| %s | %g | %d | %d | **%.2f** | %.2f | %.0f |" % (
            b["profile"], b["tolerance"], b["holes"], b["groups"], b["seconds"],
            b["optimise_s"] or 0.0, b["optimised_s"]))
    md += ["", "Target (issue 4): 100 k points ordered in < 10 s. The 2-opt passes are "
           "windowed (a move reverses at most 40 positions; all moves of one length are "
           "evaluated at once) and time-boxed (4 s for the whole optimisation).", ""]
    if checks:
        md += ["### Programs read back by LinuxCNC's interpreter", "",
               "glass.step at 1 mm, tolerance 1°, G83; `rs274 -g` then "
               "`engine.readback.check_program`: every hole drilled once, in order, tool on the "
               "point along its setting's normal, rotations alone at the safe height.", "",
               "| profile | dialect | holes | lines | check | max position error mm "
               "| max axis error ° | rs274 + check s |", "|---|---|---:|---:|---|---:|---:|---:|"]
        for c in checks:
            md.append("| %s | %s | %d | %d | %s | %.1e | %.1e | %.2f |" % (
                c["profile"], c["dialect"], c["holes"], c["lines"],
                "ok" if c["ok"] else "%d problems" % c["problems"], c["pos_err"],
                c["axis_err"], c["seconds"]))
        md.append("")
    return "\n".join(md), {"orders": rows, "hundred_k": big, "rs274": checks}


def bench_gui(quick=False):
    """The workbench's 200 k-point recompute and draw, from the GUI suite under Xvfb."""
    import re
    import shutil
    import subprocess
    import tempfile

    home = tempfile.mkdtemp(prefix="mp_gui_")
    os.makedirs(os.path.join(home, "Mod"))
    os.symlink(ROOT, os.path.join(home, "Mod", "MicroPattern"))
    env = dict(os.environ, FREECAD_USER_HOME=home, QTWEBENGINE_DISABLE_SANDBOX="1")
    env.pop("PYTHONPATH", None)
    cmd = [shutil.which("xvfb-run") or "xvfb-run", "-a", shutil.which("freecad") or "freecad",
           "-t", "TestMicroPatternGui"]
    done = subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=600)
    out = done.stdout.decode("utf-8", "replace")
    line = next((ln for ln in out.splitlines() if "MICROPATTERN_TIMING points=" in ln), "")
    fig = dict(re.findall(r"(\w+)=([\d.]+)", line))
    cpu = re.search(r"feature_recompute_and_draw_s=[\d.]+ \(cpu ([\d.]+)\)", line)
    fig["cpu"] = cpu.group(1) if cpu else "–"
    gap = re.search(r"preview_longest_event_gap_s=([\d.]+)", out)
    print("gui: %s (suite exit %d)" % (line.strip(), done.returncode), flush=True)
    md = ["## Workbench: 200 k points", "",
          "From the GUI suite (`xvfb-run -a freecad -t TestMicroPatternGui`, test 14): a 100 × 100 "
          "mm plate patterned at 0.2236 mm. *Feature recompute and draw* is the feature's own work "
          "(machine angles, properties, vertex compound, view providers) plus the redraw, with the "
          "engine's result handed over (best of three); the engine's share is shown beside it. "
          "Target (issue 5): 200 k points draw and recompute in under 2 s. The live preview runs "
          "in a worker thread; the longest gap between 20 ms timer beats while it ran is the "
          "freeze a designer would feel (test 2: a cylinder face at 0.5 mm, the session's first "
          "preview, whose worker also loads the engine's compiled code and matplotlib for the "
          "map).", "",
          "| points | engine s | feature recompute + draw s (CPU s) | redraw only s "
          "| longest GUI event gap s |",
          "|---:|---:|---:|---:|---:|",
          "| %s | %s | %s (%s) | %s | %s |" % (
              fig.get("points", "–"), fig.get("engine_s", "–"),
              fig.get("feature_recompute_and_draw_s", "–"), fig.get("cpu", "–"),
              fig.get("redraw_only_s", "–"), gap.group(1) if gap else "–"), ""]
    return "\n".join(md), [fig]


def bench_texture(quick=False):
    """Issue 7: spherical dimples built directly against Booleans; the 10 k and 100 k targets.

    Each case runs in its own process (``tools/texture_bench.py``)
    with a time limit, so a strategy that does not finish is reported as
    stopped instead of holding the machine.
    """
    import json
    import subprocess

    def case(timeout, **kw):
        cmd = [sys.executable, os.path.join(ROOT, "tools", "texture_bench.py"), json.dumps(kw)]
        t = time.perf_counter()
        try:
            done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            out = {"case": kw, "status": "stopped after %d s" % timeout}
            err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
            progress = [line.split() for line in err.splitlines() if line.startswith("booleans ")]
            if progress:                 # how far it got before one Boolean did not return
                done, seconds = int(progress[-1][1]), float(progress[-1][2])
                out.update({"status": "stopped after %d s: %d Booleans done in %.0f s, the "
                                      "next one had not returned" % (timeout, done, seconds),
                            "booleans_done": done, "texture_s": seconds,
                            "ms_per_boolean": 1e3 * seconds / max(1, done)})
        else:
            lines = done.stdout.strip().splitlines()
            if done.returncode != 0 or not lines:
                tail = (done.stderr.strip().splitlines() or ["?"])[-1]
                out = {"case": kw, "status": "exit %d: %s" % (done.returncode, tail)}
            else:
                out = json.loads(lines[-1])
        out["wall_s"] = time.perf_counter() - t
        t_tex = out.get("texture_s")
        print("texture: %-8s %6s points %-9s %s: %s s%s, valid %s, volume error %s (%s)" % (
            kw["surface"], out.get("points", kw.get("features")), kw.get("strategy", "auto"),
            "first %d" % kw["first"] if kw.get("first") else "", "%.1f" % t_tex if t_tex else "–",
            "", out.get("valid"), out.get("measured_error"), out.get("status")), flush=True)
        return out

    n_cmp = 500 if quick else 1000
    n_big = 2000 if quick else 10000
    first = 100 if quick else 500
    strategies = []
    for surface in ("cylinder", "bspline"):
        for strategy in ("auto", "boolean", "single"):
            strategies.append(case(900, surface=surface, features=n_cmp, strategy=strategy))
    targets = []
    for surface in ("plane", "cylinder", "bspline"):
        targets.append(case(900, surface=surface, features=n_big))
    cap = 120 if quick else 600
    baseline = [case(cap + 120, surface=s, features=n_big, strategy="onebyone", first=first,
                     time_cap=cap)
                for s in ("cylinder", "bspline")]
    hundred = None if quick else case(1800, surface="cylinder", features=100000)

    def cell(r, key, fmt):
        v = r.get(key)
        return fmt % v if isinstance(v, (int, float)) and v == v else "–"

    def per_feature_ms(r):
        if r.get("ms_per_boolean"):
            return r["ms_per_boolean"]          # stopped at the time cap
        if r.get("texture_s") and r.get("points"):
            return 1e3 * r["texture_s"] / r["points"]
        return None

    md = ["## Texture: spherical dimples at every pattern point (issue 7)", "",
          "Each case patterns one face (`pattern_faces`, geodesic square layout, pitch from the "
          "face area and the count), then `texture_solid` cuts a spherical dimple of D = pitch/2, "
          "depth D/10 at every point, and checks the result: `isValid()`, one solid, volume "
          "change against the sum of the dimples' volumes (1e-6 relative on planes, 1e-3 on "
          "curved faces). *s* is the texture alone (pattern time beside it); the check (isValid "
          "and volumes) is part of it. Faces: plane = top of a 100 × 100 × 10 box; cylinder = "
          "lateral face r 10 × 20 mm; B-spline = the 55 × 55 mm wavy interpolated face "
          "(tests/data/cad) on a 10 mm slab. Every case runs in its own process.", "",
          "### Strategies on the same %d dimples" % n_cmp, "",
          "*auto* (the default) builds the textured faces directly: rims solved in the face's "
          "(u, v), tiles along Voronoi borders (one `generalFuse`), holes cut in the tiles, dimple "
          "faces cut from their spheres, one `replaceShape`; no Boolean. *boolean*: the same "
          "tiles, then multi-tool `Shape.cut` of 200 tools at a time (FreeCAD runs a multi-tool "
          "`cut` in OpenCASCADE's parallel mode, `SetRunParallel(true)`). *single*: one multi-tool "
          "`Shape.cut` with every tool on the untiled face (what the issue measured: 2 492 "
          "dimples 46 s + 37 s `isValid`).", "",
          "| face | strategy | dimples | texture s | ms / dimple | valid | volume error "
          "| checked by | status |",
          "|---|---|---:|---:|---:|:-:|---:|---|---|"]
    for r in strategies:
        c = r["case"]
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            c["surface"], c["strategy"], r.get("points", c["features"]),
            cell(r, "texture_s", "%.1f"),
            "%.2f" % per_feature_ms(r) if per_feature_ms(r) else "–", r.get("valid", "–"),
            cell(r, "measured_error", "%.1e"), r.get("checked_by", "–"), r.get("status")))
    md += ["", "### Targets", "",
           "Targets (issue 7): 10 000 dimples on a cylinder face and on a B-spline face in "
           "under 60 s each, 100 000 in under 15 minutes; the one-by-one Boolean approach on the "
           "first %d features of the same pattern (stopped after %d s, per-feature time from "
           "the Booleans done; when one Boolean does not return at all, the run is ended by a "
           "time limit and the figures are those of the Booleans before it), as a ratio "
           "(one-by-one ms per feature over the direct build's)." % (first, cap), "",
           "| face | dimples | pattern s | texture s | ms / dimple | valid | volume error "
           "| checked by | peak MB | stages s |",
           "|---|---:|---:|---:|---:|:-:|---:|---|---:|---|"]
    for r in targets + ([hundred] if hundred else []):
        c = r["case"]
        stages = ", ".join("%s %.1f" % (k, v) for k, v in (r.get("timings") or {}).items()
                           if k not in ("total", "check_input") and v >= 0.05)
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            c["surface"], r.get("points", c["features"]), cell(r, "pattern_s", "%.1f"),
            cell(r, "texture_s", "%.1f"),
            "%.2f" % per_feature_ms(r) if per_feature_ms(r) else "–", r.get("valid", "–"),
            cell(r, "measured_error", "%.1e"), r.get("checked_by", "–"),
            cell(r, "peak_rss_mb", "%.0f"), stages or r.get("status")))
    md += ["", "| face | one-by-one, first %d | s | ms / feature | direct build ms / feature "
           "| ratio |" % first,
           "|---|---|---:|---:|---:|---:|"]
    for r, t in zip(baseline, targets[1:]):
        a, b = per_feature_ms(r), per_feature_ms(t)
        done = r.get("booleans_done")
        md.append("| %s | %s | %s | %s | %s | %s |" % (
            r["case"]["surface"], ("%d done, stopped" % done) if done is not None else
            ("valid" if r.get("valid") else r.get("status")), cell(r, "texture_s", "%.1f"),
            "%.1f" % a if a else "–", "%.2f" % b if b else "–",
            "**%.0f×**" % (a / b) if a and b else "–"))
    md.append("")
    return "\n".join(md), {"strategies": strategies, "targets": targets, "baseline": baseline,
                           "hundred_k": hundred}


def bench_corpus(quick=False):
    """Issue 13: the repository's corpus, every face and every face with its neighbours."""
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    import corpus_runs as C
    from corpus import build

    points = 500 if quick else 3000
    folder = os.path.join(CACHE, "corpus")
    parts = build(folder)
    rows, textures, errors = [], [], []
    t_all = time.perf_counter()
    for name, path, _ in parts:
        shape = C.read(path)
        for kind, idx in C.selections(shape):
            try:
                m = C.pattern_selection(shape, idx, points)
            except Exception as exc:  # noqa: BLE001 - counted and listed, the run goes on
                errors.append("%s %s: %s" % (name, idx, exc))
                continue
            rows.append(dict(part=name, kind=kind, ok=C.meets_targets(m["quality"]),
                             empty=bool(m["empty"]), deviation=m["deviation"],
                             seconds=m["seconds"], q=m["quality"]))
        try:
            t = C.texture_part(shape, points // 3)
        except Exception as exc:  # noqa: BLE001
            textures.append((name, "failed: %s" % str(exc).splitlines()[0][:120]))
            continue
        if t is not None:
            rep = t["report"]
            vol = rep["volume"]
            textures.append((name, "%s %s, %d features, valid %s, volume check %s by %s "
                             "(error %.1e)" % (t["face"], t["surface"], t["points"],
                                               rep["valid"], vol.get("ok"), vol.get("checked_by"),
                                               vol.get("measured_relative_error") or 0.0)))
        print("corpus: %-22s done (%.0f s so far)" % (name, time.perf_counter() - t_all),
              flush=True)
    md = ["## Corpus: %d parts, every face and every face with its neighbours" % len(parts), "",
          "The parts of `tests/data/corpus.py` read back from STEP; each selection patterned "
          "with the default settings at the pitch that gives about %d points. Targets "
          "(issue 13): within ±5 %% ≥ 95 %%, crowded ≤ 0.5 %%, holes ≤ 0.5 %% (quality report; "
          "nearest neighbours along the surface across sharp edges, `engine/creases.py`). "
          "*tangent*: a face and its "
          "neighbours, all joins smooth (normals within 2°); *sharp*: some join is an edge."
          % points, "",
          "| selection | runs | targets met | share | faces left empty | max deviation mm "
          "| median time s |", "|---|---:|---:|---:|---:|---:|---:|"]
    for kind in ("single", "tangent", "sharp"):
        sel = [r for r in rows if r["kind"] == kind]
        if not sel:
            continue
        met = sum(r["ok"] for r in sel)
        md.append("| %s | %d | %d | %.0f %% | %d | %.1e | %.2f |" % (
            kind, len(sel), met, 100.0 * met / len(sel), sum(r["empty"] for r in sel),
            max(r["deviation"] for r in sel), float(np.median([r["seconds"] for r in sel]))))
    md += ["", "Errors: %s" % ("; ".join(errors) if errors else "none"), "",
           "Texture (spherical dimples D = 0.4 d on the largest curved face, from the product's "
           "own pattern):", ""]
    md += ["- %s: %s" % (name, text) for name, text in textures]
    missed = {}
    for r in rows:
        if not r["ok"]:
            missed.setdefault(r["part"], []).append(r["kind"])
    md += ["", "Selections missing a target, by part: " + (", ".join(
        "%s %d" % (k, len(v)) for k, v in sorted(missed.items())) or "none"), ""]
    return "\n".join(md), rows


def bench_map(quick=False):
    """Issue 17: the uniformity map's cost against the quality report's, at a million points,
    as the CLI writes it; and the README's map of the bundled seal ring."""
    import json
    import subprocess
    import tempfile

    from freecad_micropattern.cad import pattern_faces
    from freecad_micropattern.engine import plot

    rows = []
    out = tempfile.mkdtemp(prefix="mp_bench_map_")
    for inp, pitch in (("glass.step", 0.1), ("glass.stl", 0.1), ("seal.step", 0.35)):
        png = os.path.join(out, "m.png")
        cmd = [sys.executable, "-m", "freecad_micropattern", "pattern", os.path.join(SAMPLES, inp),
               "--pitch", str(pitch), "--out", os.path.join(out, "m.csv"), "--plot", png,
               "--quiet"]
        subprocess.run(cmd, cwd=ROOT, check=True)
        with open(os.path.join(out, "m.json")) as fh:
            rep = json.load(fh)
        t = rep["timings"]
        worst = rep["quality"].get("worst_region")
        rows.append(dict(input=inp, pitch=pitch, points=rep["counts"]["points"],
                         quality=t["quality"], map=t["map"], size=os.path.getsize(png),
                         worst=worst, regions=rep["quality"].get("hole_regions")))
        print("map: %s d=%g: %d points, quality %.2f s, map %.2f s, %d bytes" % (
            inp, pitch, rows[-1]["points"], t["quality"], t["map"], rows[-1]["size"]), flush=True)
        if inp == "seal.step":
            image = os.path.join(ROOT, "docs", "images", "uniformity_map.png")
            os.replace(png, image)
    # the other formats, in process, on the million points of the glass
    r = pattern_faces([Part.read(os.path.join(SAMPLES, "glass.step")).Faces[0]],
                      Settings(pitch=0.1))
    formats = {}
    for fmt in ("png", "svg", "pdf"):
        t0 = time.perf_counter()
        data = plot.render(plot.result_map(r, title="glass.step"), fmt)
        formats[fmt] = (time.perf_counter() - t0, len(data))
    md = ["## Uniformity map", "",
          "`pattern … --plot FILE` as a new process; the map's seconds (faces laid flat, drawn, "
          "written) against the quality report's, which it reuses (issue 17: under 3 s at a "
          "million points, no more than the report). The seal ring's map is the README's "
          "(`docs/images/uniformity_map.png`).", "",
          "| input | d mm | points | quality report s | map s | PNG bytes | hole regions | "
          "worst region |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    from freecad_micropattern.engine.hole_regions import describe

    for r_ in rows:
        md.append("| %s | %g | %d | %.2f | %.2f | %d | %s | %s |" % (
            r_["input"], r_["pitch"], r_["points"], r_["quality"], r_["map"], r_["size"],
            r_["regions"], describe(r_["worst"])))
    md += ["", "The glass at d = 0.1 mm (%d points), in process: %s." % (r.count, ", ".join(
        "%s %.2f s (%d kB)" % (k, v[0], v[1] // 1000) for k, v in formats.items())), ""]
    return "\n".join(md), rows


def _end_to_end_with_memory(args):
    """(seconds, peak resident MB, report dict) of one CLI run as a new process."""
    import json
    import subprocess
    import tempfile

    out = tempfile.mkdtemp(prefix="mp_bench_call_")
    cmd = [sys.executable, "-m", "freecad_micropattern", "pattern"] + args + [
        "--out", os.path.join(out, "g.csv"), "--quiet"]
    # A small launcher forks the run: Linux keeps a process's peak resident size across
    # exec, so a run forked from this bench (gigabytes of meshes by now) would report the
    # bench's own size as its peak (2.3 GB where the run alone peaks at 1.5).
    launcher = ("import os, sys, time\n"
                "t = time.perf_counter()\n"
                "pid = os.fork()\n"
                "if pid == 0:\n"
                "    os.execv(sys.argv[1], sys.argv[1:])\n"
                "_, status, usage = os.wait4(pid, 0)\n"
                "print(os.waitstatus_to_exitcode(status), time.perf_counter() - t,"
                " usage.ru_maxrss)\n")
    done = subprocess.run([sys.executable, "-c", launcher] + cmd, cwd=ROOT, check=True,
                          stdout=subprocess.PIPE, text=True)
    code, dt, peak_kb = done.stdout.split()
    if int(code):
        raise RuntimeError("%s exited %s" % (" ".join(cmd), code))
    with open(os.path.join(out, "g.json")) as fh:
        return float(dt), float(peak_kb) / 1024.0, json.load(fh)


def _first_runs_with_an_empty_cache(mesh_path):
    """Seconds of one small default run and one slicing-chain run of the mesh at
    ``mesh_path`` in a new process whose numba cache (NUMBA_CACHE_DIR) is empty."""
    import subprocess
    import tempfile

    code = ("import sys, time\n"
            "from freecad_micropattern.engine import Settings, pattern, read_mesh\n"
            "mesh = read_mesh(sys.argv[1])\n"
            "t = time.perf_counter()\n"
            "for kw in ({}, {'method': 'slicing-chain', 'direction': 'y'}):\n"
            "    pattern(mesh, Settings(pitch=2.0, **kw))\n"
            "print(time.perf_counter() - t)\n")
    with tempfile.TemporaryDirectory(prefix="mp_bench_numba_") as cache:
        done = subprocess.run([sys.executable, "-c", code, mesh_path], cwd=ROOT, check=True,
                              env=dict(os.environ, NUMBA_CACHE_DIR=cache),
                              stdout=subprocess.PIPE, text=True)
    return float(done.stdout.split()[-1])


#: The corpus through the CLI: every part at the pitch that gives about this many points ...
CORPUS_CLI_POINTS = 300_000
#: ... each run under this many seconds (the glass' target at four times the points).
CORPUS_CLI_SECONDS = 8.0


#: The slowest parts of the first pass are run this many times more, their median kept: one
#: run of a part varies by up to 1.8x on this machine (the loft through ellipses 6.6-12.6 s in
#: six runs of one commit by hand, the slow ones waiting: wall time above CPU time).
CORPUS_CLI_REPEATS = 2
#: ... the parts within this share of the slowest, or over the target.
CORPUS_CLI_CLOSE = 0.8


def _corpus_through_the_cli():
    """``[(part, d mm, seconds, points, quality dict, runs)]``: the default CLI end to end on
    every part of tests/data/corpus.py (read back from STEP) at the pitch that gives about
    :data:`CORPUS_CLI_POINTS` points, each run a new process (:func:`_end_to_end_with_memory`);
    the slowest parts run :data:`CORPUS_CLI_REPEATS` times more and their median kept (the
    figures and ``runs``, their seconds, of the median run).
    Before the fixes this row was made for (flips of the refined copy, the distance through
    the mesh flipped away from its caps) a filleted block took 55-67 s and a loft 44 s
    (measured by hand, one run each, not by this row)."""
    import math

    sys.path.insert(0, os.path.join(ROOT, "tests", "data"))
    from corpus import build

    def run(path, d):
        dt, _, rep = _end_to_end_with_memory([path, "--pitch", repr(d)])
        return dt, rep

    out = []
    for name, path, _ in build(os.path.join(CACHE, "corpus")):
        area = sum(f.Area for f in Part.read(path).Faces)
        d = float("%.3g" % math.sqrt(area / CORPUS_CLI_POINTS))
        dt, rep = run(path, d)
        out.append([name, d, dt, rep["counts"]["points"], rep["quality"], [dt], path])
        print("whole call: corpus %-22s d=%g %.1f s" % (name, d, dt), flush=True)
    slowest = max(row[2] for row in out)
    for row in out:
        if row[2] >= min(CORPUS_CLI_CLOSE * slowest, CORPUS_CLI_SECONDS):
            runs = [(row[2], row[3], row[4])]
            for _ in range(CORPUS_CLI_REPEATS):
                dt, rep = run(row[6], row[1])
                runs.append((dt, rep["counts"]["points"], rep["quality"]))
            runs.sort(key=lambda r: r[0])
            row[2:6] = list(runs[len(runs) // 2]) + [[r[0] for r in runs]]
            print("whole call: corpus %-22s again: %s s" % (
                row[0], " / ".join("%.1f" % t for t in row[5])), flush=True)
    return [tuple(row[:6]) for row in out]


def _corpus_row(runs):
    """The whole-call table's row of :func:`_corpus_through_the_cli`'s runs."""
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    from corpus_runs import meets_targets

    seconds = np.array([run[2] for run in runs])
    worst = runs[int(np.argmax(seconds))]
    met = sum(meets_targets(run[4]) for run in runs)
    missed = ", ".join("%s (within ±5 %% %.3f, holes %.2f %%)" % (
        run[0], run[4].get("within5") or 0, 100 * (run[4].get("holes") or 0))
        for run in runs if not meets_targets(run[4])) or "none"
    again = [run for run in runs if len(run[5]) > 1]
    return ("| corpus | ~%.0f k points | the default CLI end to end on each of the %d parts of "
            "`tests/data/corpus.py` (STEP), CSV and report written, each a new process: median "
            "%.1f s, slowest %s (%.1f s at d = %g mm, %d points); the %d parts within %.0f %% of "
            "the first pass' slowest or over the target run %d times more, their median kept "
            "(%s); spacing targets met on %d of %d (missed: %s) | %.1f | each < %.0f s | %s |" % (
                CORPUS_CLI_POINTS / 1000, len(runs), float(np.median(seconds)), worst[0],
                worst[2], worst[1], worst[3], len(again), 100 * CORPUS_CLI_CLOSE,
                CORPUS_CLI_REPEATS, "; ".join("%s %s s" % (run[0], " / ".join(
                    "%.1f" % t for t in run[5])) for run in again), met, len(runs), missed,
                worst[2], CORPUS_CLI_SECONDS,
                "met" if worst[2] < CORPUS_CLI_SECONDS else "**not met**"))


#: Section *whole call* times the 47 k slicing-chain call without and with its report in
#: this many rounds, each the best of SMALL_CALL_RUNS calls; the medians are reported.
SMALL_ROUNDS = 5
SMALL_CALL_RUNS = 9


def _report_rounds(raw, settings):
    """``([(without s, with s), ...], a result with the report)``: :data:`SMALL_ROUNDS`
    rounds of the best of :data:`SMALL_CALL_RUNS` calls of ``pattern(raw, settings)``
    without its quality report, then as many with it.  The calls take a tenth of a second,
    and this machine's speed drifts by a third within minutes (its CPU steal reaches 50 %):
    side by side in rounds, a slow stretch raises both sides of one round, not the
    difference."""
    rounds, res = [], None
    for _ in range(SMALL_ROUNDS):
        without = best_of(lambda: pattern(raw, settings, quality=False), SMALL_CALL_RUNS)[0]
        with_it, res = best_of(lambda: pattern(raw, settings), SMALL_CALL_RUNS)
        rounds.append((without, with_it))
    return rounds, res


def bench_whole_call(quick=False):
    """Issue 16: what a user waits for, from the mesh or file they have, with the defaults."""
    def verdict(ok):
        return "met" if ok else "**not met**"

    from freecad_micropattern.engine import read_mesh

    rows = []
    cases = [(0.012, 0.5)] if quick else [(0.012, 0.5), (0.001, 0.1)]
    # numba compiles the engine's functions on the first call after an install (then loads
    # them from its cache): one small run of each kind first, timed apart, and the same in a
    # new process with an empty cache
    small_path = glass_mesh(0.012)[1]
    small = read_mesh(small_path)
    t_cold = _first_runs_with_an_empty_cache(small_path)
    t_first, _ = best_of(lambda: [pattern(small, Settings(pitch=2.0, **kw)) for kw in (
        {}, {"method": "slicing-chain", "direction": "y"})], 1)
    for deflection, pitch in cases:
        fc, path, _ = glass_mesh(deflection)
        raw = read_mesh(path)             # as a user reads the STL: every vertex repeated
        t_prep, topo = best_of(lambda: build_topology(raw), 1 if pitch < 0.5 else 3)
        t_vn, _ = best_of(lambda: topology_vertex_normals(build_topology(raw)), 1)
        sc = Settings(pitch=pitch, direction="y", method="slicing-chain")
        levels = plane_levels(topo.mesh.vertices[:, 1], pitch, sc.margin_mm)
        planes = [(FreeCAD.Vector(0, float(y), 0), FreeCAD.Vector(0, 1, 0)) for y in levels]
        t_cs, _ = best_of(lambda: fc.crossSections(planes, 1e-6), 1 if len(levels) > 400 else 3)
        if pitch < 0.5:
            t_sc = best_of(lambda: pattern(raw, sc, quality=False), 1)[0]
            # the first large call of a process pays for its memory pages; a second one
            # does not
            t_sc_again = best_of(lambda: pattern(raw, sc, quality=False), 1)[0]
            # timed as the call without the report was, so that the difference is the
            # report's and not one run's noise
            t_scq, res_q = best_of(lambda: pattern(raw, sc), 1)
            rounds = None
        else:
            rounds, res_q = _report_rounds(raw, sc)
            t_sc = t_sc_again = float(np.median([r[0] for r in rounds]))
            t_scq = t_sc + float(np.median([r[1] - r[0] for r in rounds]))
        t_defs, res = median_of(lambda: pattern(raw, Settings(pitch=pitch)), 3)
        t_def = t_defs[1]
        # the same call with the distance solved by the vectorised numpy passes (the solver
        # before the compiled march, and the one used where numba cannot be imported)
        os.environ["MICROPATTERN_SOLVER"] = "vectorised"
        try:
            t_vec, res_vec = best_of(lambda: pattern(raw, Settings(pitch=pitch)), 1)
        finally:
            del os.environ["MICROPATTERN_SOLVER"]
        rows.append(dict(triangles=raw.n_triangles, pitch=pitch, planes=len(levels),
                         cs=t_cs, sc=t_sc, sc_again=t_sc_again if pitch < 0.5 else None,
                         rounds=rounds,
                         # what the report adds to the whole call, against the call
                         # without it (both warm): work the run does for the report while
                         # it places the points counts where it makes the user wait
                         sc_quality=t_scq - (t_sc if t_sc_again is None else t_sc_again),
                         sc_quality_stage=res_q.timings["quality"],
                         sc_engine=t_sc if t_sc_again is None else t_sc_again, default=t_def,
                         default_runs=t_defs,
                         default_timings=res.timings, default_points=res.count,
                         default_method=res.info.get("method"), prep=t_prep, prep_vn=t_vn,
                         vectorised=t_vec, same_points=bool(res_vec.count == res.count),
                         candidates=len(res.info.get("candidates") or [])))
        print("whole call: %d triangles d=%g: crossSections %.2f s, slicing-chain %.2f s "
              "(%.1fx), default %.2f s (%.2fx), prep %.2f s (+ vertex normals %.2f s)"
              % (raw.n_triangles, pitch, t_cs, t_sc, t_cs / t_sc, t_def, t_cs / t_def, t_prep,
                 t_vn), flush=True)
    # three runs as new processes, the median reported (one run varied by ±0.8 s); first the
    # meshes of this process let go (the runs should not share the machine with its
    # gigabytes) and one untimed small run, which compiles what only the CAD layer runs on a
    # new checkout (the engine's first runs are timed above)
    raw = topo = res = res_q = res_vec = fc = None
    gc.collect()
    if not quick:
        _end_to_end_with_memory([os.path.join(SAMPLES, "glass.step"), "--pitch", "2"])
    e2e = None if quick else sorted(
        (_end_to_end_with_memory([os.path.join(SAMPLES, "glass.step"), "--pitch", "0.1"])
         for _ in range(3)), key=lambda run: run[0])
    corpus = None if quick else _corpus_through_the_cli()
    md = ["## Whole call: what a user waits for", "",
          "From a raw `TriMesh` as `read_mesh` gives it (the glass sample meshed by MeshPart "
          "and written as binary STL: every vertex repeated, so the topology prep welds them) "
          "with the default settings unless named: the whole `pattern()` call (topology, "
          "direction choice, placement, normals and, where said, the quality report), against "
          "FreeCAD's `Mesh.crossSections` alone on the same mesh and the same planes, in the "
          "same run (issue 16's targets; *met* or **not met**). The default and the CLI are "
          "the median of three runs (all three given; the CLI's after one untimed run at "
          "d = 2 mm). Before any of it, one small run of the default and one of slicing-chain "
          "took %.2f s; the same two in a new process whose "
          "numba cache is empty, as on the first run after an install, %.1f s (numba compiles "
          "the engine's functions then; later processes load them from its cache)."
          % (t_first, t_cold), "",
          "| triangles | d mm | what | seconds | target | |", "|---:|---:|---|---:|---|---|"]
    for r in rows:
        big = r["pitch"] < 0.5
        t = r["default_timings"]
        stages = ", ".join("%s %.2f" % (k, v) for k, v in t.items() if k != "total")
        md.append("| %d | %g | crossSections alone (%d planes) | %.2f | the yardstick | |"
                  % (r["triangles"], r["pitch"], r["planes"], r["cs"]))
        target = ("≥ 3× crossSections (%.2f×)" % (r["cs"] / r["default"])) if big else "< 0.5 s"
        met = r["cs"] / r["default"] >= 3 if big else r["default"] < 0.5
        md.append("| | | default (%s, %d candidates tried), with quality: %d points; %s; "
                  "runs %s s | %.2f | %s | %s |" % (
                      r["default_method"], r["candidates"], r["default_points"], stages,
                      " / ".join("%.2f" % x for x in r["default_runs"]), r["default"], target,
                      verdict(met)))
        md.append("| | | the same default call, the distance by the vectorised numpy solver "
                  "(before the compiled march; where numba is missing) | %.2f | %s | |" % (
                      r["vectorised"], "compiled march %.1f× faster%s" % (
                          r["vectorised"] / r["default"],
                          "" if r["same_points"] else " (point counts differ)")))
        if r.get("sc_again") is None:
            again = " (the median of %d rounds' best of %d)" % (SMALL_ROUNDS, SMALL_CALL_RUNS)
        else:
            again = (" (the first call of the process; called again in it: %.2f s, %.1f×)"
                     % (r["sc_again"], r["cs"] / r["sc_again"]))
        md.append("| | | slicing-chain, no quality%s | %.2f | %s | %s |" % (
            again, r["sc"],
            "≥ 10× crossSections (%.1f×)" % (r["cs"] / r["sc"]) if big else "< 0.15 s",
            verdict(r["cs"] / r["sc"] >= 10 if big else r["sc"] < 0.15)))
        md.append("| | | slicing-chain: what its quality report adds to the whole call (the "
                  "call with it less the call without%s; its own stage %.2f s) against the call "
                  "without it | %.2f vs %.2f | report ≤ engine | %s |" % (
                      "" if big else ", in %d rounds of the best of %d calls each: %s s" % (
                          SMALL_ROUNDS, SMALL_CALL_RUNS, " / ".join(
                              "%.3f vs %.3f" % (b - a, a) for a, b in r["rounds"])),
                      r["sc_quality_stage"], r["sc_quality"], r["sc_engine"],
                      verdict(r["sc_quality"] <= r["sc_engine"])))
        md.append("| | | topology prep (weld, edges, orientation; + vertex normals) | %.2f (%.2f) "
                  "| %s | %s |" % (r["prep"], r["prep_vn"], "< 0.5 s" if big else "",
                                   verdict(r["prep_vn"] < 0.5) if big else ""))
    if e2e is not None:
        dt, peak, rep = e2e[1]
        stages = ", ".join("%s %.1f" % (k, v) for k, v in rep["timings"].items()
                           if k not in ("read", "cad_total", "run_total", "total"))
        peak = max(run[1] for run in e2e)
        md.append("| glass.step | 0.1 | CLI end to end, CSV and report written: %d points; %s "
                  "(the median run; the quality report in a thread beside machine and "
                  "write_csv); runs %s s | %.1f | < 8 s, < 2 GB (peak %.0f MB) | %s |" % (
                      rep["counts"]["points"], stages, " / ".join("%.1f" % run[0] for run in e2e),
                      dt, peak, verdict(dt < 8 and peak < 2048)))
    if corpus is not None:
        md.append(_corpus_row(corpus))
    md += ["", "Row spacing and the uniformity targets of the default: section *uniformity*.", ""]
    return "\n".join(md), rows


def bench_versions(quick=False):
    """Issue 12: the texture and end-to-end cases on FreeCAD 0.20.2 and on 1.0."""
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from bench_versions import bench_versions as run

    return run(quick)


def bench_coarse(quick=False):
    """Issue 15: a coarse pitch is not slower than a fine one (tools/bench_coarse.py)."""
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from bench_coarse import bench_coarse as run

    return run(quick)


def bench_holes_samples(quick=False):
    """Issue 16: the holes figure's cost and what it sees at fewer samples a point
    (tools/bench_holes.py), on the whole-call section's 47 k mesh."""
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from bench_holes import bench_holes as run

    return run(glass_mesh(0.012)[1], best_of, quick)


SECTIONS = {"engine": bench_engine, "refine": bench_refine, "uniformity": bench_uniformity,
            "speed": bench_speed_revolution, "machine": bench_machine, "gui": bench_gui,
            "texture": bench_texture, "versions": bench_versions, "corpus": bench_corpus,
            "map": bench_map, "whole call": bench_whole_call, "holes samples": bench_holes_samples,
            "coarse pitch": bench_coarse}


MARK = "<!-- bench section: %s -->"


def _existing_sections(path):
    """{name: markdown} of the sections already in docs/benchmarks.md (kept by --only runs)."""
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError:
        return {}
    out = {}
    pieces = text.split("<!-- bench section: ")
    for piece in pieces[1:]:
        name, _, body = piece.partition(" -->")
        out[name.strip()] = body.strip("\n")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated sections: " + ", ".join(SECTIONS))
    ap.add_argument("--quick", action="store_true", help="small cases only")
    ap.add_argument("--no-write", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        ap.error("unknown section(s) %s; known: %s" % (", ".join(unknown), ", ".join(SECTIONS)))
    out = os.path.join(ROOT, "docs", "benchmarks.md")
    # An --only run replaces its sections and keeps the others as they were.
    sections = _existing_sections(out)
    for name in names:
        load = os.getloadavg()[0]
        md, _ = SECTIONS[name](quick=args.quick)
        sections[name] = ("%s\n\n_Measured %s; 1-minute load average %.1f when it started "
                          "(2 cores: above ~1 other work was running)._\n" % (
                              md.strip("\n"), time.strftime("%Y-%m-%d %H:%M"), load))
    parts = ["# Benchmarks", "",
             "Written by `make bench` (`tools/bench.py`; `--only NAME` re-measures one section "
             "and keeps the others).", "", "Machine: " + machine_description(), ""]
    for name in list(SECTIONS) + [n for n in sections if n not in SECTIONS]:
        if name in sections:
            parts += [MARK % name, sections[name], ""]
    text = "\n".join(parts) + "\n"
    if not args.no_write:
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + ".tmp"
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, out)
        print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

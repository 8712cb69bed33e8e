#!/usr/bin/python3
"""Reproduce the thesis' chapter 4 tables with the engine; write docs/thesis-tables.md.

    /usr/bin/python3 tools/thesis_tables.py [--no-write]

Runs on the bundled STL samples (the thesis' three surface kinds, rebuilt in
FreeCAD: `resources/samples/README.md`), with both placement rules: `thesis`
(the thesis' exact margins) and `centred` (the engine's default).
"""

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from freecad_micropattern.engine import Settings, build_topology, pattern, read_mesh  # noqa: E402

SAMPLES = os.path.join(ROOT, "resources", "samples")

# (table, surface, method, direction, pitch, thesis points, thesis % obtained, thesis time s)
THESIS = [
    ("4.1", "plane", "slicing-chain", "x", 0.35, 8094, None, 11.256),
    ("4.2", "arc", "slicing-chain", "x", 0.35, 3976, 87, 8.61),
    ("4.2", "arc", "slicing-chain", "y", 0.35, 2792, 61, 8.24),
    ("4.2", "arc", "slicing-chain", "z", 0.35, 4480, 98, 8.92),
    ("4.4", "glass", "slicing-chain", "x", 0.5, 35871, 74, 141.227),
    ("4.4", "glass", "slicing-chain", "y", 0.5, 42168, 87, 153.684),
    ("4.4", "glass", "slicing-chain", "z", 0.5, 35881, 74, 141.573),
    ("4.6", "glass", "slicing-chain", "y", 1.0, 10455, 87, 68.085),
    ("4.6", "glass", "slicing-chain", "y", 5.0, 396, 82, 19.508),
    ("4.7", "glass", "slicing-chain-modified", "y", 0.5, 47368, 98, 221.89),
    ("4.7", "glass", "slicing-chain-modified", "y", 0.7, 23902, 96, 212.64),
    ("4.7", "glass", "slicing-chain-modified", "y", 1.0, 11652, 96, 201.56),
]


def fmt(v, spec="%.3f"):
    return "–" if v is None else spec % v


def run():
    topo = {}
    rows = []
    for table, surface, method, direction, pitch, t_pts, t_pct, t_time in THESIS:
        if surface not in topo:
            topo[surface] = build_topology(read_mesh(os.path.join(SAMPLES, surface + ".stl")))
        for placement in ("thesis", "centred"):
            s = Settings(pitch=pitch, method=method, direction=direction, placement=placement)
            t = time.perf_counter()
            r = pattern(topo[surface], s)
            dt = time.perf_counter() - t
            q = r.quality
            rows.append(dict(table=table, surface=surface, method=method, direction=direction,
                             pitch=pitch, placement=placement, points=r.count,
                             coverage=q["coverage"],
                             within5=q["within5"], crowded=q["crowded"], holes=q["holes"],
                             time=dt, t_pts=t_pts, t_pct=t_pct, t_time=t_time,
                             area=q["area_mm2"]))
            print("%s %-6s %-23s %s d=%-4g %-8s %6d points (thesis %5d) coverage %.3f holes %s "
                  "%.2f s"
                  % (table, surface, method, direction, pitch, placement, r.count, t_pts,
                     q["coverage"], fmt(q["holes"]), dt), flush=True)
    return rows


def markdown(rows):
    out = ["# The thesis' chapter 4 tables, reproduced", "",
           "Written by `tools/thesis_tables.py` (run it to regenerate). Surfaces are the bundled "
           "samples, rebuilt in FreeCAD after the thesis' descriptions "
           "(`resources/samples/README.md`): the plane is appendix A's 50 × 20 mm rectangle; the "
           "uniform curved surface is a circular arc with the thesis' end points and length, "
           "extruded 10 mm along Z (562.12 mm²; the thesis' own sketch is a spline, so Y differs "
           "most); the non-uniform curved surface is a glass-like surface of revolution about Y of "
           "the thesis' area (12 075 mm²), not the thesis' own glass. *Coverage* is the thesis' "
           "\"% points obtained\" (N·d²/A). *thesis* placement is the thesis' rule (first point "
           "d/2 from a row start, d/2 kept at the end); *centred* is the engine's default (equal "
           "margins, evenly divided loops). The thesis timed MATLAB 2014a; our times are the whole "
           "`pattern()` call including the quality report, on the machine in "
           "`docs/benchmarks.md`.", "",
           "| table | surface | method | dir | d mm | placement | points | thesis points "
           "| coverage | thesis % | within ±5 % | crowded | holes | time s | thesis time s |",
           "|---|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append("| %s | %s | %s | %s | %g | %s | %d | %d | %.1f %% | %s | %s | %s | %s "
                   "| %.3f | %.2f |" % (
            r["table"], r["surface"], r["method"], r["direction"].upper(), r["pitch"],
            r["placement"],
            r["points"], r["t_pts"], 100 * r["coverage"], fmt(r["t_pct"], "%d %%"),
            fmt(r["within5"], "%.3f"), fmt(r["crowded"], "%.4f"), fmt(r["holes"], "%.4f"),
            r["time"], r["t_time"]))
    out += ["", "## What holds for any correct implementation", "",
            "- Planar case (4.1): exactly 57 × 142 = 8094 points, every neighbour 0.35 mm apart "
            "(`tests/test_engine_pattern.py`).",
            "- Uniform curved surface (4.2): slicing along the extrusion direction (Z) gives the "
            "most points; X and Z reproduce the thesis' counts exactly (3976, 4480).",
            "- Non-uniform curved surface (4.4, 4.6): slicing perpendicular to the axis of "
            "revolution (Y) gives the most points; plain slicing-chain leaves holes where the "
            "profile is steep, because planes d apart in space are more than d apart on the "
            "surface.",
            "- Modified method (4.7): planes through points d apart along the profile raise "
            "coverage to ≈ 99 % with no holes "
            "(`test_modified_method_beats_plain_slicing_chain_on_the_glass`).",
            ""]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    text = markdown(run())
    if not args.no_write:
        path = os.path.join(ROOT, "docs", "thesis-tables.md")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path + ".tmp", "w") as fh:
            fh.write(text)
        os.replace(path + ".tmp", path)
        print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

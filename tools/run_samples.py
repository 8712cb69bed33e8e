#!/usr/bin/python3
"""``make run``: pattern the bundled sample parts headless with the CLI and print a table.

Each sample (the thesis' three surface kinds, as STEP) is patterned by
``python3 -m freecad_micropattern pattern``; the machine CSVs, reports and uniformity maps
(``--plot``) go to ``build/run/``.  Then the seal ring's sealing face is textured with
micro-dimples (``texture``), written as a STEP file that is read back.  The
tables are read back from the reports, so they show what the CLI wrote.
"""

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "build", "run")

# (sample, pitch mm, extra CLI options) — the thesis' own pitches
RUNS = [
    ("plane.step", 0.35, []),
    ("arc.step", 0.35, []),
    ("glass.step", 0.5, []),
]

# (solid, CLI options) — laser-textured seal face: 200 µm dimples, 10 µm deep, 15 % of the area
TEXTURE_RUNS = [
    ("seal.step", ["--faces", "Face2", "--feature", "sphere", "--diameter", "0.2",
                   "--depth", "0.01", "--density", "0.15", "--skip-boundary"]),
]


def main():
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for sample, pitch, extra in RUNS:
        stem = os.path.splitext(sample)[0]
        csv = os.path.join(OUT, stem + "_Results.csv")
        report = os.path.join(OUT, stem + "_Results.json")
        cmd = [sys.executable, "-m", "freecad_micropattern", "pattern",
               os.path.join(ROOT, "resources", "samples", sample), "--pitch", str(pitch),
               "--out", csv, "--report", report, "--plot",
               os.path.join(OUT, stem + "_map.png"), "--quiet"] + extra
        done = subprocess.run(cmd, cwd=ROOT)
        if done.returncode != 0:
            print("make run: %s failed (exit %d): %s" % (sample, done.returncode, " ".join(cmd)),
                  file=sys.stderr)
            return done.returncode
        with open(report) as fh:
            rep = json.load(fh)
        q = rep["quality"]
        rows.append((sample, pitch, rep["counts"]["points"], q["coverage"], q.get("within5"),
                     q.get("holes"), q.get("deviation_max"), rep["timings"]["run_total"], csv))
    print("%-11s %6s %8s %9s %9s %7s %12s %7s  %s" % (
        "part", "d mm", "points", "coverage", "within5%", "holes", "deviation", "time s",
        "machine CSV (report .json, uniformity map _map.png beside it)"))
    for sample, pitch, n, cov, w5, holes, dev, t, csv in rows:
        print("%-11s %6g %8d %8.1f%% %8.1f%% %6.2f%% %9.1e mm %7.2f  %s" % (
            sample, pitch, n, 100 * cov, 100 * (w5 or 0), 100 * (holes or 0), dev or 0.0, t,
            os.path.relpath(csv, ROOT)))
    return texture_samples()


def texture_samples():
    rows = []
    for sample, options in TEXTURE_RUNS:
        stem = os.path.splitext(sample)[0]
        step = os.path.join(OUT, stem + "_textured.step")
        report = os.path.join(OUT, stem + "_textured.json")
        cmd = [sys.executable, "-m", "freecad_micropattern", "texture",
               os.path.join(ROOT, "resources", "samples", sample)] + options + \
              ["--out", step, "--report", report, "--quiet"]
        done = subprocess.run(cmd, cwd=ROOT)
        if done.returncode != 0:
            print("make run: texturing %s failed (exit %d): %s" % (sample, done.returncode,
                                                                   " ".join(cmd)), file=sys.stderr)
            return done.returncode
        with open(report) as fh:
            rep = json.load(fh)
        res, vol = rep["result"], rep["result"]["volume"]
        rows.append((sample, res["features"]["total"], res["valid"], vol["relative_error"],
                     rep["step_roundtrip"]["relative_difference"], rep["timings"]["total"], step))
    print()
    print("%-11s %8s %6s %14s %16s %7s  %s" % ("part", "dimples", "valid", "volume error",
                                              "STEP read back", "time s", "textured STEP"))
    for sample, n, valid, err, back, t, step in rows:
        print("%-11s %8d %6s %14.1e %16.1e %7.2f  %s" % (sample, n, valid, err, back, t,
                                                        os.path.relpath(step, ROOT)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``versions`` section of ``make bench``: the same cases on FreeCAD 0.20.2 and on 1.0.

Each case runs as a user runs it — the command line, or one texture case of
``tools/texture_bench.py`` — in its own process, once on this machine's
FreeCAD (Debian 12) and once inside the Debian 13 root of
``tools/debian13_root.sh`` (FreeCAD 1.0, OpenCASCADE 7.8), so a slowdown on
one version shows as a ratio.  Outputs go to ``build/bench-versions/`` (the
checkout is bound into the root at the same path).
"""

import json
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "build", "bench-versions")
SAMPLES = os.path.join(ROOT, "resources", "samples")
PYTHON = "/usr/bin/python3"
TRIXIE = [os.path.join(ROOT, "tools", "debian13_root.sh"), "run", "--private-tmp", "--"]


def _seal_texture(out):
    """The README's texture example (``make run``): the seal ring's sealing face."""
    step, report = os.path.join(out, "seal_textured.step"), os.path.join(out, "seal.json")
    cmd = [PYTHON, "-m", "freecad_micropattern", "texture", os.path.join(SAMPLES, "seal.step"),
           "--faces", "Face2", "--feature", "sphere", "--diameter", "0.2", "--depth", "0.01",
           "--density", "0.15", "--skip-boundary", "--out", step, "--report", report, "--quiet"]

    def read():
        with open(report) as fh:
            rep = json.load(fh)
        res = rep["result"]
        return {"features": res["features"]["total"], "valid": res["valid"],
                "volume_error": res["volume"]["relative_error"],
                "step_back": rep["step_roundtrip"]["relative_difference"]}
    return cmd, read


def _glass_pattern(out):
    """End to end: the glass STEP at d = 0.1 mm through the CLI, CSV and report written."""
    csv, report = os.path.join(out, "glass.csv"), os.path.join(out, "glass.json")
    cmd = [PYTHON, "-m", "freecad_micropattern", "pattern", os.path.join(SAMPLES, "glass.step"),
           "--pitch", "0.1", "--out", csv, "--report", report, "--quiet"]

    def read():
        with open(report) as fh:
            rep = json.load(fh)
        return {"points": rep["counts"]["points"], "coverage": rep["coverage"],
                "deviation_max": rep["quality"].get("deviation_max")}
    return cmd, read


def _texture_case(**case):
    def make(out):
        cmd = [PYTHON, os.path.join(ROOT, "tools", "texture_bench.py"), json.dumps(case)]
        holder = {}

        def read():
            rep = holder["result"]
            back = rep.get("step_roundtrip") or {}
            return {"features": rep.get("points"), "valid": rep.get("valid"),
                    "volume_error": rep.get("measured_error"),
                    "step_back": back.get("relative_difference"), "status": rep.get("status")}
        return cmd, read, holder
    return make


CASES = [
    ("README texture example: seal ring, 200 µm dimples (CLI)", _seal_texture),
    ("2 000 drilled holes, full cylinder r 10 (texture + STEP)",
     _texture_case(surface="cylinder", features=2000, feature="hole", step=True)),
    ("10 000 dimples, cylinder face (texture)", _texture_case(surface="cylinder", features=10000)),
    ("2 000 conical dimples, cylinder face (texture + STEP)",
     _texture_case(surface="cylinder", features=2000, feature="cone", step=True)),
    ("glass STEP, d = 0.1 mm, 1.2 M points (CLI pattern, end to end)", _glass_pattern),
]


def _run(cmd, inside, timeout):
    argv = (["bash"] + TRIXIE + cmd) if inside else cmd
    t = time.perf_counter()
    try:
        done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, time.perf_counter() - t, "stopped after %d s" % timeout
    seconds = time.perf_counter() - t
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        return None, seconds, "exit %d: %s" % (done.returncode, tail)
    return done.stdout, seconds, "ok"


def _one(make, inside, timeout):
    out = os.path.join(OUT, "1.0" if inside else "0.20")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    made = make(out)
    cmd, read = made[0], made[1]
    stdout, seconds, status = _run(cmd, inside, timeout)
    figures = {}
    if stdout is not None:
        if len(made) == 3:                       # texture_bench prints its JSON result
            made[2]["result"] = json.loads(stdout.strip().splitlines()[-1])
        figures = read()
        status = figures.pop("status", None) or status
    return {"seconds": seconds, "status": status, **figures}


#: A case whose first run took less than this is run REPEATS times in all, the median kept
#: (the glass varied 7-20 s between single runs on this machine, measured by hand once).
REPEAT_BELOW = 20.0
REPEATS = 3


def _timed(make, inside, timeout):
    """:func:`_one`, REPEATS times when the first run took under REPEAT_BELOW seconds: the
    median run's result, with ``runs`` (every run's seconds, sorted)."""
    first = _one(make, inside, timeout)
    done = [first]
    if first["status"] == "ok" and first["seconds"] < REPEAT_BELOW:
        done += [_one(make, inside, timeout) for _ in range(REPEATS - 1)]
    done.sort(key=lambda r: r["seconds"])
    out = dict(done[len(done) // 2])
    out["runs"] = [r["seconds"] for r in done]
    return out


def _warm_up(inside):
    """One small untimed texture run (pattern, texture and STEP writing): numba compiles
    what a new checkout has not cached yet for that Python (15 s or more) then, not in the
    first timed case."""
    out = os.path.join(OUT, "warm-up-" + ("1.0" if inside else "0.20"))
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    cmd = [PYTHON, "-m", "freecad_micropattern", "texture", os.path.join(SAMPLES, "seal.step"),
           "--faces", "Face2", "--feature", "sphere", "--diameter", "0.4", "--depth", "0.01",
           "--pitch", "2", "--out", os.path.join(out, "t.step"), "--quiet"]
    _, seconds, status = _run(cmd, inside, 900)
    return "%.1f s" % seconds if status == "ok" else status


def _version(inside):
    code = ("import sys; sys.path.insert(0, %r); from freecad_micropattern.cad.freecad_env "
            "import import_freecad; F, P = import_freecad()[:2]; "
            "print('.'.join(F.Version()[:3]), P.OCC_VERSION)" % ROOT)
    stdout, _, status = _run([PYTHON, "-c", code], inside, 120)
    parts = stdout.split() if stdout else []
    return tuple(parts[:2]) if len(parts) >= 2 else ("? (%s)" % status, "?")


def _runs(r):
    """The median seconds of a :func:`_timed` result, every run in brackets when several."""
    text = _fmt(r["seconds"], "%.1f")
    if len(r.get("runs", ())) > 1:
        text += " (%s)" % " / ".join("%.1f" % t for t in r["runs"])
    return text


def _fmt(value, form):
    return form % value if isinstance(value, (int, float)) and value == value else "–"


def bench_versions(quick=False):
    """Markdown of the section and its raw results."""
    subprocess.run(["bash", os.path.join(ROOT, "tools", "debian13_root.sh"), "ensure"],
                   check=True)
    versions = {"0.20": _version(False), "1.0": _version(True)}
    cases = CASES[:2] if quick else CASES
    warm = {"0.20": _warm_up(False), "1.0": _warm_up(True)}
    rows, raw = [], []
    for title, make in cases:
        host = _timed(make, False, 900)
        root = _timed(make, True, 900)
        raw.append({"case": title, "0.20": host, "1.0": root})
        print("versions: %s: 0.20 %.1f s (%s), 1.0 %.1f s (%s)"
              % (title, host["seconds"], host["status"], root["seconds"], root["status"]),
              flush=True)
        ratio = (root["seconds"] / host["seconds"] if host["status"] == root["status"] == "ok"
                 else float("nan"))
        checks = []
        for name, r in (("0.20", host), ("1.0", root)):
            bits = []
            if "valid" in r:
                bits.append("valid %s" % r["valid"])
            if r.get("volume_error") is not None:
                bits.append("volume %s" % _fmt(r["volume_error"], "%.1e"))
            if r.get("step_back") is not None:
                bits.append("STEP back %s" % _fmt(r["step_back"], "%.1e"))
            if r.get("points") is not None:
                bits.append("%d points, coverage %s" % (r["points"],
                                                        _fmt(r.get("coverage"), "%.3f")))
            if r["status"] != "ok":
                bits.append(r["status"])
            checks.append("%s: %s" % (name, ", ".join(bits)))
        rows.append("| %s | %s | %s | %s | %s |" % (
            title, _runs(host), _runs(root),
            _fmt(ratio, "%.2f×"), "; ".join(checks)))
    md = ["## FreeCAD 0.20.2 and 1.0: the same cases on both (issue 12)", "",
          "Each case is run as a user runs it, in its own process, once on this machine "
          "(FreeCAD %s, OpenCASCADE %s) and once in the Debian 13 root of "
          "`tools/debian13_root.sh` (FreeCAD %s, OpenCASCADE %s). *s* is the wall time of the "
          "whole command; the ratio is 1.0 over 0.20.2. Drilled holes are cut flat and get "
          "their 118° points as cones lofted from each hole's rim (OpenCASCADE 7.8 never "
          "finished the cone/cylinder intersections of the pointed tools). The volume error "
          "is the texture's own check; *STEP back* the volume difference after writing the "
          "STEP file and reading it back. Before the cases, one small untimed texture run on "
          "each version (numba compiles then what the checkout has not cached: warm-up %s on "
          "0.20.2, %s on 1.0); a case whose first run took under %.0f s is run %d times, the "
          "median given (all runs in brackets)." % (
              versions["0.20"] + versions["1.0"] + (warm["0.20"], warm["1.0"], REPEAT_BELOW,
                                                    REPEATS)), "",
          "| case | 0.20.2 s | 1.0 s | ratio | checks |", "|---|---:|---:|---:|---|"] + rows
    md.append("")
    return "\n".join(md), {"versions": versions, "cases": raw}


if __name__ == "__main__":
    text, _ = bench_versions(quick="--quick" in sys.argv)
    print(text)

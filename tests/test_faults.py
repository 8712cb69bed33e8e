"""The fault campaign (issue 14), kept: hostile runs of the real command line.

Every refused run must exit 2 with a message that names the setting or the file, print no
traceback and no "internal error", and leave every file that was there before byte for
byte the same, with no temporary left.  The cases: hostile inputs and option values, the
program limits, outputs that collide with each other or with an input, kill -9 during a
write, a full disk (a real tmpfs), batch jobs with wrong types, and two property tests
(hypothesis) that draw option values and output paths at random.

The runs are subprocesses of ``/usr/bin/python3 -m freecad_micropattern`` (tests/cli_support).
"""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import time

import pytest

from cli_support import (ARC_STL, PLANE_STL, PY, REPO, SAMPLES, bad, load_report, ok, run_cli,
                         snapshot)

import program_limits

try:
    from hypothesis import HealthCheck, event, given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - make test installs python3-hypothesis
    given = None

_snapshot = snapshot
PLANE_STEP = os.path.join(SAMPLES, "plane.step")
SEAL = os.path.join(SAMPLES, "seal.step")
PROFILE = {"name": "mine", "topology": "table-AC", "letters": {"tilt": "A", "rot": "C"},
           "limits": {"A": [-100, 50]}, "pivot": [0, 0, 0],
           "linear_limits": {"X": [-120, 120], "Y": [-120, 120], "Z": [-120, 120]}}


def _earlier(folder):
    """A folder as a user's: the parts, profiles and the outputs of an earlier run."""
    shutil.copy(ARC_STL, str(folder / "part.stl"))
    shutil.copy(PLANE_STEP, str(folder / "plane.step"))
    shutil.copy(SEAL, str(folder / "seal.step"))
    shutil.copy(SEAL, str(folder / "tool.step"))
    (folder / "huge.stl").write_text("solid big\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                                     "vertex 1e308 0 0\nvertex 0 1e308 0\nendloop\nendfacet\n"
                                     "endsolid big\n")
    (folder / "nan.stl").write_text("solid n\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                                    "vertex nan 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
                                    "endsolid n\n")
    (folder / "cut.stl").write_bytes(open(ARC_STL, "rb").read()[:300])
    (folder / "empty.stl").write_bytes(b"")
    (folder / "junk.step").write_bytes(hashlib.sha512(b"junk").digest() * 40)
    for name, safe_z in (("high.json", 500), ("low.json", -50), ("nan.json", "NaN")):
        text = json.dumps(dict(PROFILE, safe_z=0)).replace('"safe_z": 0', '"safe_z": %s' % safe_z)
        (folder / name).write_text(text)
    (folder / "folder.json").mkdir()
    for name in ("o.csv", "o.json", "o.machine.json", "o.ngc", "t.step", "t.json"):
        (folder / name).write_text("earlier %s\n" % name)
    return _snapshot(folder)


PATTERN = ["pattern", "part.stl", "--out", "o.csv"]
MACHINE = ["--machine", "linuxcnc-xyzbc-trt", "--gcode", "o.ngc"]
TEXTURE = ["texture", "seal.step", "--faces", "Face2", "--feature", "sphere", "--diameter",
           "0.2", "--depth", "0.01", "--out", "t.step"]

#: (args, texts in stderr): each run must be refused with exit 2 and change no file.
HOSTILE = [
    # hostile inputs
    (["pattern", "huge.stl", "--pitch", "1", "--out", "o.csv"], ["coordinates reach 1e+308 mm"]),
    (["info", "huge.stl"], ["coordinates reach 1e+308 mm, beyond 1e+09 mm"]),
    (["pattern", "nan.stl", "--pitch", "1", "--out", "o.csv"],
     ["triangle 1 has a NaN or infinite coordinate"]),
    (["pattern", "cut.stl", "--pitch", "1", "--out", "o.csv"], ["(truncated?)"]),
    (["pattern", "empty.stl", "--pitch", "1", "--out", "o.csv"], ["file is empty (0 bytes)"]),
    (["pattern", "junk.step", "--pitch", "1", "--out", "o.csv"],
     ["junk.step: is not a readable STEP file"]),
    (["info", "junk.step"], ["junk.step: is not a readable STEP file"]),
    (["pattern", "missing.stl", "--pitch", "1", "--out", "o.csv"], ["input file not found"]),
    # option values
    (PATTERN + ["--pitch", "1e-300"], ["pitch must be at least 1e-06 mm", "got 1e-300"]),
    (PATTERN + ["--pitch", "nan"], ["pitch must be a finite number, got nan"]),
    (PATTERN + ["--pitch", "inf"], ["pitch must be a finite number, got inf"]),
    (PATTERN + ["--pitch", "1e-4"], ["would make about 5.6", "more than the limit"]),
    (PATTERN + ["--pitch", "1", "--max-a", "nan"], ["max_a must be a finite number"]),
    (PATTERN + ["--pitch", "1", "--margin", "-1"], ["margin must be >= 0 mm, got -1"]),
    (PATTERN + ["--pitch", "1", "--direction", "0,0,0"], ["must not be the zero vector"]),
    (PATTERN + ["--pitch", "1", "--direction", "nan,0,1"], ["direction must be finite"]),
    (PATTERN + ["--pitch", "1", "--max-points", "0"], ["max_points must be a positive whole"]),
    (PATTERN + ["--density", "2", "--dimple-diameter", "0.1"],
     ["density must be between 0 and 0.9"]),
    (["pattern", "plane.step", "--pitch", "1", "--out", "o.csv", "--deflection", "1e-9"],
     ["deflection must be at least 1e-06 mm", "(option --deflection)"]),
    (["pattern", "plane.step", "--pitch", "1", "--out", "o.csv", "--faces",
      "Face1,Face999999999"], ["Face999999999: no such face", "has 1 face"]),
    (["pattern", "plane.step", "--pitch", "1", "--out", "o.csv", "--faces="],
     ["faces must be a text such as 'all'"]),
    # machine profiles and programs
    (PATTERN + ["--pitch", "1"] + MACHINE + ["--tolerance", "nan"],
     ["tolerance must be >= 0 and < 90 deg, got nan (option --tolerance)"]),
    (PATTERN + ["--pitch", "1"] + MACHINE + ["--feed", "inf"], ["feed must be > 0 mm/min"]),
    (PATTERN + ["--pitch", "2", "--machine", "high.json", "--gcode", "o.ngc"],
     ["the program would command Z500", "outside the Z limits [-120, 120] of machine profile "
      "mine; nothing was written"]),
    (PATTERN + ["--pitch", "2", "--machine", "low.json", "--gcode", "o.ngc"],
     ["below the holes' R planes", "raise safe_z in machine profile mine"]),
    (PATTERN + ["--pitch", "2", "--machine", "nan.json", "--gcode", "o.ngc"],
     ["machine profile nan.json: safe_z: must be finite, got nan"]),
    (PATTERN + ["--pitch", "2", "--machine", "folder.json"],
     ["machine profile folder.json is a folder, not a file"]),
    (PATTERN + ["--pitch", "1", "--max-a", "0.001"] + MACHINE,
     ["no point of the pattern is reachable on linuxcnc-xyzbc-trt", "no file was written"]),
    # collisions (more in test_outputs_that_collide_are_refused_before_anything_is_written)
    (PATTERN + ["--pitch", "1", "--plot", "part.stl"], ["would overwrite the input file"]),
    (PATTERN + ["--pitch", "1", "--report", "o.machine.json"] + MACHINE,
     ["the report and the machine sidecar would both be written to"]),
    # texture
    (TEXTURE[:-1] + ["seal.step", "--pitch", "2"], ["would overwrite the input file it reads"]),
    (TEXTURE[:5] + ["tool:tool.step", "--out", "tool.step", "--pitch", "2"],
     ["would overwrite the tool solid it reads"]),
    (TEXTURE + ["--pitch", "2", "--report", "t.step"], ["would both be written to"]),
    (TEXTURE + ["--pitch", "2", "--depth", "nan"], ["(option --depth)"]),
    (TEXTURE + ["--pitch", "2", "--memory-limit", "1K"], ["argument --memory-limit:",
                                                          "at least 64M"]),
    # overlapping features, one Boolean each: stopped by the time limit, nothing written
    (TEXTURE[:7] + ["0.8", "--depth", "0.01", "--out", "t.step", "--pitch", "0.5",
                    "--time-limit", "3"],
     ["texture stopped after 3 s (time limit)", "nothing was written (option --time-limit)"]),
]


@pytest.mark.parametrize("args, texts", HOSTILE, ids=[" ".join(a[1:]) for a, _ in HOSTILE])
def test_a_hostile_run_is_refused_by_name_and_changes_no_file(tmp_path, args, texts):
    before = _earlier(tmp_path)
    proc = bad(run_cli(*args, cwd=tmp_path), *texts)
    assert "internal error" not in proc.stderr + proc.stdout
    assert _snapshot(tmp_path) == before
    assert sorted(os.listdir(str(tmp_path))) == sorted(list(before) + ["folder.json"])


# ---------------------------------------------------------------- outputs, batch jobs

def test_existing_outputs_are_kept_when_the_run_fails(tmp_path):
    out, rep = tmp_path / "keep.csv", tmp_path / "keep.json"
    out.write_text("precious csv\n")
    rep.write_text('{"precious": true}\n')
    for pitch in ("100", "0"):
        bad(run_cli("pattern", PLANE_STL, "--pitch", pitch, "--out", out))
        assert out.read_text() == "precious csv\n"
        assert rep.read_text() == '{"precious": true}\n'
    assert sorted(os.listdir(str(tmp_path))) == ["keep.csv", "keep.json"]


def test_output_cannot_overwrite_the_input(tmp_path):
    part = tmp_path / "p.stl"
    shutil.copy(PLANE_STL, str(part))
    before = part.read_bytes()
    bad(run_cli("pattern", part, "--pitch", "1", "--out", part), "overwrite the input")
    assert part.read_bytes() == before


@pytest.mark.parametrize("args, text", [
    (["--plot", "{in}"], "the plot {in} would overwrite the input file it reads"),
    (["--plot", "o.csv", "--out", "o.csv"], "the CSV and the plot would both be written to"),
    (["--out", "o.csv", "--report", "o.csv"], "the CSV and the report would both be written"),
    (["--plot", "o.json", "--out", "o.csv"], "the report and the plot would both be written"),
    (["--plot", "o.txt", "--out", "o.csv"], "the map {dir}/o.txt must end in .png, .svg or .pdf"),
    (["--out", "o.csv", "--report", "o.machine.json", "--machine", "linuxcnc-xyzbc-trt"],
     "the report and the machine sidecar would both be written to"),
    (["--out", "o.csv", "--gcode", "o.json", "--machine", "linuxcnc-xyzbc-trt"],
     "the report and the G-code file would both be written to"),
    (["--out", "o.csv", "--gcode", "o.machine.json", "--machine", "linuxcnc-xyzbc-trt"],
     "the G-code file and the machine sidecar would both be written to"),
    (["--out", "link/part.stl"], "the CSV {dir}/link/part.stl would overwrite the input file"),
    (["--out", "m.csv", "--machine", "m.json"],
     "the report {dir}/m.json would overwrite the machine profile it reads"),
    (["--out", "m.csv", "--report", "r.json", "--gcode", "m.json", "--machine", "m.json"],
     "the G-code file {dir}/m.json would overwrite the machine profile it reads"),
])
def test_outputs_that_collide_are_refused_before_anything_is_written(tmp_path, args, text):
    """Two outputs of one run at one path, or an output at one of its inputs (also through a
    symlinked folder): exit 2 naming both, and every file there stays byte for byte (issue 14;
    the last writer used to win, or the input was overwritten)."""
    part = tmp_path / "part.stl"
    part.write_bytes(open(ARC_STL, "rb").read())
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    prof = {"name": "mine", "topology": "table-AC", "letters": {"tilt": "A", "rot": "C"},
            "limits": {"A": [-100, 50]}, "pivot": [0, 0, 0]}
    (tmp_path / "m.json").write_text(json.dumps(prof))
    for name in ("o.csv", "o.json", "o.machine.json"):
        (tmp_path / name).write_text("earlier %s\n" % name)
    before = _snapshot(tmp_path)
    fill = {"in": str(part), "dir": str(tmp_path)}
    proc = run_cli("pattern", part, "--pitch", "1", *[a.format(**fill) for a in args],
                   cwd=tmp_path)
    bad(proc, text.format(**fill))
    assert _snapshot(tmp_path) == before


def test_batch_jobs_never_write_over_the_job_file_inputs_or_each_other(tmp_path):
    """A job whose output is the job file, another job's input or another job's output (also
    through a symlinked folder) fails by name; the other jobs run; the files stay (issue 14)."""
    (tmp_path / "a.stl").write_bytes(open(ARC_STL, "rb").read())
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    job = {"defaults": {"pitch": 1},
           "jobs": [{"input": "a.stl", "out": "a.csv"},
                    {"input": PLANE_STL, "out": "job.csv", "report": "job.json"},
                    {"input": PLANE_STL, "out": "link/a.stl"},
                    {"input": PLANE_STL, "out": "link/a.csv"},
                    {"input": PLANE_STL, "out": "b.csv"}]}
    path = tmp_path / "job.json"
    path.write_text(json.dumps(job))
    kept = {name: (tmp_path / name).read_bytes() for name in ("job.json", "a.stl")}
    proc = run_cli("batch", path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    report = load_report(tmp_path / "job_report.json")
    assert [j["status"] for j in report["jobs"]] == ["ok", "failed", "failed", "failed", "ok"]
    errors = [j.get("error", "") for j in report["jobs"]]
    assert "would overwrite the job file it reads" in errors[1]
    assert "would overwrite the input of job 1 it reads" in errors[2]
    assert "which job 1 also writes" in errors[3]
    assert {name: (tmp_path / name).read_bytes() for name in kept} == kept
    # the combined report at the job file's own path is refused before any job runs
    job["report"] = "job.json"
    path.write_text(json.dumps(job))
    kept = path.read_bytes()
    bad(run_cli("batch", path), "the combined report %s would overwrite the job file" % path)
    assert path.read_bytes() == kept


def test_an_all_unreachable_pattern_gives_no_program_and_keeps_the_earlier_files(tmp_path):
    """Every point beyond the limits: exit 2 with the reason of a point, and the CSV, report,
    program and sidecar of the earlier run stay as they were (a program that only rapids
    and homes the rotaries used to be written, exit 0)."""
    args = ("pattern", ARC_STL, "--pitch", "1", "--out", tmp_path / "u.csv", "--machine",
            "linuxcnc-xyzbc-trt", "--gcode", tmp_path / "u.ngc")
    ok(run_cli(*args))
    before = _snapshot(tmp_path)
    assert sorted(before) == ["u.csv", "u.json", "u.machine.json", "u.ngc"]
    bad(run_cli(*args, "--max-a", "0.001"), "no point of the pattern is reachable on "
        "linuxcnc-xyzbc-trt (all ", "exceeds the maximum B of 0.001°", "no file was written")
    assert _snapshot(tmp_path) == before


def test_a_write_that_fails_late_leaves_the_earlier_outputs_whole(tmp_path):
    """The disk full (the file size limit of the process) while the plot is written, after
    the CSV, program and sidecar: exit 2 naming the file, and the earlier run's CSV, program,
    sidecar, plot and report are all still there, unchanged, with no temporary left (the CSV
    used to be replaced already: a new CSV beside an old report)."""
    import resource
    import signal

    args = ["pattern", ARC_STL, "--out", tmp_path / "p.csv", "--plot", tmp_path / "p.png",
            "--machine", "linuxcnc-xyzbc-trt", "--gcode", tmp_path / "p.ngc"]
    ok(run_cli(*args, "--pitch", "1"))
    before = _snapshot(tmp_path)
    sizes = {name: len(data) for name, data in before.items()}
    assert sizes["p.png"] > 100_000 > sizes["p.csv"]          # the plot is the one that fails

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)         # a write fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))

    env = dict(os.environ, PYTHONPATH=REPO, PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.run([PY, "-m", "freecad_micropattern"] + [str(a) for a in args]
                          + ["--pitch", "0.8"], capture_output=True, text=True, env=env,
                          cwd=str(tmp_path), preexec_fn=small_disk, timeout=600)
    bad(proc, "cannot write %s" % (tmp_path / "p.png"))
    assert _snapshot(tmp_path) == before
    assert sorted(os.listdir(str(tmp_path))) == sorted(before)


@pytest.mark.parametrize("entry, text", [
    ({"input": None}, "job 1: input must be the path of a mesh or CAD file, got null"),
    ({"input": PLANE_STL, "tolerance": "x", "machine": "linuxcnc-xyzbc-trt"},
     "tolerance must be a number in deg, got 'x'"),
    ({"input": PLANE_STL, "report": 5}, "job 1: report must be a path, got 5"),
    ({"input": PLANE_STL, "gcode": "x.ngc", "machine": "linuxcnc-xyzbc-trt",
      "gcode_options": {"tool": "one"}}, "tool must be a number, got 'one'"),
    ({"input": PLANE_STL, "gcode": "x.ngc", "machine": "linuxcnc-xyzbc-trt",
      "gcode_options": {"feed": "5"}}, "feed must be a number in mm/min, got '5'"),
])
def test_batch_jobs_with_wrong_json_types_fail_by_name_and_the_others_run(tmp_path, entry,
                                                                           text):
    """Wrong JSON types in a job (issue 14: TypeError, ValueError): that job fails with a
    message naming the key, on stderr even with --quiet; the good job still runs; exit 2."""
    job = {"defaults": {"pitch": 1}, "jobs": [entry, {"input": PLANE_STL, "out": "good.csv"}]}
    path = tmp_path / "job.json"
    path.write_text(json.dumps(job))
    proc = bad(run_cli("batch", path, "--quiet"), "job 1/2 failed: ", text)
    assert "internal error" not in proc.stderr + proc.stdout
    report = load_report(tmp_path / "job_report.json")
    assert [j["status"] for j in report["jobs"]] == ["failed", "ok"]
    assert (tmp_path / "good.csv").exists()


def test_a_job_file_nested_too_deeply_is_refused(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text('{"jobs": [{"input": "a.stl", "pitch": %s%s}]}' % ("[" * 100000,
                                                                         "]" * 100000))
    bad(run_cli("batch", path), "nests its arrays or objects too deeply to be a job file")


def test_all_points_beyond_a_tiny_linear_range_warn_with_the_reason(tmp_path):
    """A profile whose X/Y/Z range holds no point: exit 0 with an empty CSV and a warning that
    gives the reason, with or without --quiet (issue 14: an internal TypeError without
    --quiet, silence with it)."""
    prof = {"name": "tiny", "topology": "table-AC", "letters": {"tilt": "A", "rot": "C"},
            "limits": {"A": [-100, 50]}, "pivot": [0, 0, 0],
            "linear_limits": {"X": [0, 0.001], "Y": [0, 0.001], "Z": [0, 0.001]}}
    (tmp_path / "tiny.json").write_text(json.dumps(prof))
    for quiet in ([], ["--quiet"]):
        proc = ok(run_cli("pattern", ARC_STL, "--pitch", "1", "--out", tmp_path / "t.csv",
                          "--machine", tmp_path / "tiny.json", *quiet))
        assert "warning: all 560 points are unreachable (first: no solution inside the " \
               "limits" in proc.stderr and "outside [0, 0.001] mm" in proc.stderr
        assert "internal error" not in proc.stderr
        assert load_report(tmp_path / "t.json")["counts"]["written"] == 0


def test_a_job_writing_the_combined_report_fails_by_name(tmp_path):
    job = {"report": "out.csv", "jobs": [{"input": PLANE_STL, "pitch": 1, "out": "out.csv"}]}
    path = tmp_path / "job.json"
    path.write_text(json.dumps(job))
    bad(run_cli("batch", path), "job 1 would write the CSV to %s, the combined report"
        % (tmp_path / "out.csv"))


# ---------------------------------------------------------------- kill -9 and a full disk

def test_a_run_killed_while_it_writes_leaves_the_earlier_files_and_the_next_run_cleans_up(
        tmp_path):
    """kill -9 of the CLI while its temporaries are written (a 100 000-point CSV): the earlier
    CSV and report are whole; the next run removes the temporaries the dead one left."""
    before = _earlier(tmp_path)
    args = ["pattern", PLANE_STL, "--pitch", "0.1", "--out", tmp_path / "o.csv", "--quiet"]
    cmd = [PY, "-m", "freecad_micropattern"] + [str(a) for a in args]
    proc = subprocess.Popen(cmd, cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=REPO),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen, t0 = [], time.monotonic()
    while not seen and proc.poll() is None and time.monotonic() - t0 < 120:
        seen = [n for n in os.listdir(str(tmp_path)) if n.endswith(".tmp")]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert seen, "the run ended before it wrote a temporary file"
    left = sorted(set(os.listdir(str(tmp_path))) - set(before) - {"folder.json"})
    assert left and all(n.startswith(".") and ".pid%d." % proc.pid in n and n.endswith(".tmp")
                        for n in left), left
    assert _snapshot(tmp_path) == dict(before, **{n: (tmp_path / n).read_bytes() for n in left})
    ok(run_cli(*args[:-1], "--quiet", cwd=tmp_path))
    assert not [n for n in os.listdir(str(tmp_path)) if n.endswith(".tmp")]
    assert (tmp_path / "o.csv").read_bytes() != before["o.csv"]


_FULL_DISK = r"""
import hashlib, json, os, subprocess, sys
folder, result, repo = sys.argv[1:4]
cli = [sys.executable, "-m", "freecad_micropattern", "pattern", %(arc)r, "--out", "p.csv",
       "--machine", "linuxcnc-xyzbc-trt", "--gcode", "p.ngc", "--quiet"]
env = dict(os.environ, PYTHONPATH=repo, PYTHONDONTWRITEBYTECODE="1")
def files():
    return {n: hashlib.sha256(open(os.path.join(folder, n), "rb").read()).hexdigest()
            for n in sorted(os.listdir(folder))}
subprocess.run(["mount", "-t", "tmpfs", "-o", "size=%(size)s", "tmpfs", folder], check=True)
first = subprocess.run(cli + ["--pitch", "3"], cwd=folder, env=env, capture_output=True,
                       text=True)
before = files()
second = subprocess.run(cli + ["--pitch", "0.3"], cwd=folder, env=env, capture_output=True,
                        text=True)
json.dump({"first": [first.returncode, first.stderr], "before": before,
           "second": [second.returncode, second.stderr], "after": files()},
          open(result, "w"))
"""


def _private_mount_namespace():
    """The ``unshare`` command line for a private mount namespace, or None (not root)."""
    if os.geteuid() != 0 or not shutil.which("unshare"):
        return None
    for cmd in (["unshare", "--mount"], ["unshare", "--mount", "--propagation", "unchanged"]):
        # inside make test's Debian 13 chroot, / is no mount point: keep the (private) parent's
        if subprocess.run(cmd + ["true"], capture_output=True).returncode == 0:
            return cmd
    return None


@pytest.mark.skipif(_private_mount_namespace() is None,
                    reason="a tmpfs needs root and unshare (make test runs as root)")
def test_a_full_disk_leaves_the_earlier_outputs_whole(tmp_path):
    """A real full disk: a 160 KiB tmpfs (in a private mount namespace, gone with the test)
    that holds one run's CSV, report, program and sidecar but not the next, ten times
    larger.  The second run exits 2 naming the file and "No space left on device"; the
    first run's four files are there, unchanged, with no temporary beside them."""
    disk, result = tmp_path / "disk", tmp_path / "result.json"
    disk.mkdir()
    script = tmp_path / "full_disk.py"
    script.write_text(_FULL_DISK % {"arc": ARC_STL, "size": "160k"})
    subprocess.run(_private_mount_namespace() + [PY, str(script), str(disk), str(result), REPO],
                   check=True, timeout=600)
    out = json.loads(result.read_text())
    assert out["first"][0] == 0, out["first"][1]
    assert sorted(out["before"]) == ["p.csv", "p.json", "p.machine.json", "p.ngc"]
    code, err = out["second"]
    assert code == 2 and "Traceback" not in err and "internal error" not in err, err
    assert "No space left on device" in err and "cannot write %s" % (disk / "p.") in err, err
    assert out["after"] == out["before"]
    assert not os.listdir(str(disk))            # the mount is gone with its namespace


# ---------------------------------------------------------------- every program in its limits

def test_the_read_back_finds_a_program_that_leaves_its_limits(tmp_path):
    """The session's check of every program (tests/program_limits.py) is not a formality: a
    program the CLI wrote passes; with one Z word beyond the profile it is named, and
    without its limits line it is refused."""
    ok(run_cli("pattern", ARC_STL, "--pitch", "3", "--out", tmp_path / "p.csv", *MACHINE[:2],
               "--gcode", tmp_path / "p.ngc", "--quiet"))
    text = (tmp_path / "p.ngc").read_text()
    assert "(machine limits: X[-200, 200] Y[-100, 100] Z[-120, 120] mm, B[-100, 50] " \
           "C[-36000, 36000] deg" in text
    if not shutil.which("rs274"):
        pytest.skip("rs274 missing: apt-get install linuxcnc-uspace")
    assert program_limits.check_program(str(tmp_path / "p.ngc"), shutil.which("rs274")) == []
    lines = text.splitlines()
    first_z = next(i for i, ln in enumerate(lines) if ln.startswith("G0 Z"))
    lines[first_z] = "G0 Z130"
    moved = tmp_path / "tampered" / "moved.ngc"
    moved.parent.mkdir()
    moved.write_text("\n".join(lines) + "\n")
    problems = program_limits.check_program(str(moved), shutil.which("rs274"))
    assert problems and "moves Z to 130, outside [-120, 120] of profile linuxcnc-xyzbc-trt" \
        in problems[0]
    no_header = tmp_path / "tampered" / "bare.ngc"
    no_header.write_text("\n".join(ln for ln in text.splitlines()
                                   if not ln.startswith("(machine limits")) + "\n")
    assert "no '(machine limits: ...)' header line" in \
        program_limits.check_program(str(no_header), shutil.which("rs274"))[0]
    shutil.rmtree(str(moved.parent))     # the session's own check must not see them


# ---------------------------------------------------------------- properties

#: Values a hurried user, a script or a fuzzer may give any option ...
HOSTILE_VALUES = ["nan", "inf", "-inf", "-1", "0", "1e-300", "1e300", "abc", "", "1,0",
                  "0,0,0", "x", "hex", "1e-3", "200"]
#: ... and values each option takes (half the draws), so that many runs reach the engine.
VALID = {"--pitch": ["0.5", "2", "7"], "--margin": ["0", "0.5", "5"],
         "--max-a": ["0", "45", "90"], "--deflection": ["0.01", "1"], "--density": ["0.1"],
         "--dimple-diameter": ["0.2"], "--direction": ["x", "z", "1,0,0", "auto"],
         "--max-points": ["10", "100000"], "--layout": ["hex", "square", "rows"],
         "--method": ["geodesic", "slicing-chain", "auto"], "--seed": ["plane", "boundary"],
         "--placement": ["centred", "thesis"], "--normals": ["exact", "smooth", "facet"],
         "--signs": ["1,1,-1"], "--offset": ["0,0,5"]}


def _fresh(factory):
    folder = factory.mktemp("drawn")
    shutil.copy(PLANE_STL, str(folder / "part.stl"))
    (folder / "m.json").write_text(json.dumps(PROFILE))
    (folder / "link").symlink_to(folder, target_is_directory=True)
    (folder / "sub").mkdir()
    for name in ("a.csv", "a.json", "a.machine.json", "a.ngc"):
        (folder / name).write_text("earlier %s\n" % name)
    return folder


if given is not None:
    OPTION_VALUES = st.sampled_from(sorted(VALID)).flatmap(lambda o: st.tuples(
        st.just(o), st.one_of(st.sampled_from(VALID[o]), st.sampled_from(HOSTILE_VALUES))))

    @settings(max_examples=20, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(st.lists(OPTION_VALUES, min_size=1, max_size=4, unique_by=lambda t: t[0]).map(dict))
    def test_any_option_values_give_a_result_or_a_refusal_by_name(tmp_path_factory, drawn):
        """Random values for random options: a result (exit 0, the CSV and a report that
        parses) or exit 2 with a message naming one of the options, and the earlier files
        unchanged; never a traceback, an internal error or another exit code."""
        folder = _fresh(tmp_path_factory)
        before = _snapshot(folder)
        args = ["pattern", "part.stl", "--out", "a.csv", "--quiet"]
        if "--pitch" not in drawn and "--density" not in drawn:
            args += ["--pitch", "2"]          # so that most draws reach the engine
        for option, value in drawn.items():
            args.append("%s=%s" % (option, value))
        proc = run_cli(*args, cwd=folder, timeout=300)
        text = proc.stderr + proc.stdout
        assert proc.returncode in (0, 2), (args, text)
        assert "Traceback" not in text and "internal error" not in text, (args, text)
        event("exit %d" % proc.returncode)
        if proc.returncode == 0:
            assert load_report(folder / "a.json")["counts"]["points"] >= 0
            assert (folder / "a.csv").read_bytes() != before["a.csv"]
        else:
            names = {o[2:] for o in drawn} | {o[2:].replace("-", "_") for o in drawn} | {"pitch"}
            assert any(n in proc.stderr for n in names), (args, proc.stderr)
            assert _snapshot(folder) == before

    NAMES = st.one_of(st.none(), st.sampled_from(
        ["a.csv", "a.json", "a.machine.json", "a.ngc", "b.png", "part.stl", "m.json",
         "link/a.csv", "sub/../a.json", "link/b.png", "c.csv"]))

    @settings(max_examples=20, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(out=NAMES, report=NAMES, plot=NAMES, gcode=NAMES)
    def test_outputs_drawn_at_random_collide_exactly_when_they_share_a_file(
            tmp_path_factory, out, report, plot, gcode):
        """Random output paths (some the same file through a symlink or '..', some an input):
        refused with exit 2 and no file changed exactly when two outputs, or an output and an
        input, are one file, or the map is not named .png/.svg/.pdf; otherwise every output
        is written."""
        folder = _fresh(tmp_path_factory)
        before = _snapshot(folder)
        args = ["pattern", "part.stl", "--pitch", "2", "--quiet"]
        real = lambda name: os.path.realpath(os.path.join(str(folder), name))  # noqa: E731
        stem = lambda p: p[:-4] if p.lower().endswith(".csv") else p  # noqa: E731
        csv = real(out or "part_Results.csv")
        outputs = [csv, real(report) if report else stem(csv) + ".json"]
        inputs = [real("part.stl")]
        for option, name in (("--out", out), ("--report", report), ("--plot", plot)):
            if name:
                args += [option, name]
        if plot:
            outputs.append(real(plot))
        if gcode:
            args += ["--machine", "m.json", "--gcode", gcode]
            outputs += [real(gcode), stem(csv) + ".machine.json"]
            inputs.append(real("m.json"))
        collide = len(set(outputs)) < len(outputs) or bool(set(outputs) & set(inputs))
        not_a_map = bool(plot) and not plot.endswith((".png", ".svg", ".pdf"))
        proc = run_cli(*args, cwd=folder, timeout=300)
        if collide:
            bad(proc, "would")
            assert _snapshot(folder) == before
        elif not_a_map:
            bad(proc, "must end in .png, .svg or .pdf")
            assert _snapshot(folder) == before
        else:
            ok(proc)
            assert all(os.path.isfile(p) for p in outputs)

"""The command line, end to end: ``/usr/bin/python3 -m freecad_micropattern ...``.

Most tests run the CLI in a subprocess, as a designer would.  The in-process
tests replace the CAD layer lookup (``cli.cad_layer.load_cad_layer``) so that this
pytest process never imports FreeCAD.
"""

import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import time
import types

import numpy as np
import pytest
from scipy.spatial import cKDTree

import freecad_micropattern
from freecad_micropattern import cli
from freecad_micropattern.cli import cad_layer as cli_cad_layer
from freecad_micropattern.cli import compute as cli_compute
from freecad_micropattern.engine.machine import CSV_COLUMNS
from thesis_reference import solve_thesis
from freecad_micropattern.engine.settings import FIELDS, METHODS
from freecad_micropattern.engine.writers import read_machine_csv

from cli_support import (ARC_CENTRE, ARC_RADIUS, ARC_STL, DATA, FREECADCMD, PLANE_STL,  # noqa: F401
                         PLANE_WRL, PY, REPO, SAMPLES, _env, bad, load_report, ok, run_cli)


@pytest.fixture(scope="session")
def has_cad():
    """True when the CAD layer and FreeCAD import (checked in a subprocess)."""
    code = "from freecad_micropattern.cad import pattern_file, describe_file"
    proc = subprocess.run([PY, "-c", code], cwd=REPO, capture_output=True, text=True,
                          env=_env(), timeout=120)
    return proc.returncode == 0


def write_binary_stl(path, vertices, triangles):
    tri = np.asarray(vertices, float)[np.asarray(triangles)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, tri
    with open(str(path), "wb") as handle:
        handle.write(b"bump".ljust(80, b" ") + struct.pack("<I", len(tri)) + rec.tobytes())


@pytest.fixture(scope="module")
def bump_stl(tmp_path_factory):
    """A paraboloid z = (x² + y²)/40 over [-20, 20]², normals up: A from 0 to 55°."""
    m = 41
    u = np.linspace(-20, 20, m)
    xx, yy = np.meshgrid(u, u)
    verts = np.stack([xx.ravel(), yy.ravel(), (xx.ravel() ** 2 + yy.ravel() ** 2) / 40.0], 1)
    i = np.arange(m - 1)[:, None]
    j = np.arange(m - 1)[None, :]
    a, b = (i * m + j).ravel(), (i * m + j + 1).ravel()
    c, d = ((i + 1) * m + j + 1).ravel(), ((i + 1) * m + j).ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    path = tmp_path_factory.mktemp("bump") / "bump.stl"
    write_binary_stl(path, verts, tris)
    return path


# ---------------------------------------------------------------- help

def test_help_works_fast_and_without_freecad():
    t = time.perf_counter()
    top = ok(run_cli("--help"))
    assert "pattern" in top.stdout and "batch" in top.stdout and "info" in top.stdout
    pat = ok(run_cli("pattern", "--help"))
    for option in ("--pitch", "--faces", "--method", "--direction", "--invert-normals",
                   "--max-a", "--margin", "--deflection", "--normals", "--placement", "--out",
                   "--report", "--no-header", "--quiet"):
        assert option in pat.stdout, option
    assert "[mm]" in pat.stdout and "[deg]" in pat.stdout
    ok(run_cli("batch", "--help"))
    ok(run_cli("info", "--help"))
    assert time.perf_counter() - t < 30
    code = ("import sys, io, contextlib\n"
            "from freecad_micropattern.cli import main\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf):\n"
            "    rc = main(['pattern', '--help'])\n"
            "assert rc == 0 and '--max-a' in buf.getvalue()\n"
            "bad = [m for m in sys.modules if m.startswith(('FreeCAD', 'Part', 'Mesh', "
            "'freecad_micropattern.cad'))]\n"
            "assert not bad, bad\n")
    subprocess.run([PY, "-c", code], cwd=REPO, check=True, env=_env(), timeout=120)


def test_version():
    proc = ok(run_cli("--version"))
    assert freecad_micropattern.__version__ in proc.stdout


def test_options_come_from_the_settings_fields():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    pattern = sub.choices["pattern"]
    by_dest = {a.dest: a for a in pattern._actions}
    for name in FIELDS:
        assert name in by_dest, name
    assert "--max-a" in by_dest["max_a"].option_strings
    assert "--invert-normals" in by_dest["invert_normals"].option_strings
    assert by_dest["invert_normals"].nargs == 0                      # store_true
    assert list(by_dest["method"].choices) == list(METHODS)
    assert not by_dest["pitch"].required        # --dimple-diameter with --density may replace it
    args = parser.parse_args(["pattern", "x.stl", "--pitch", "350um", "--max-a", "55deg",
                              "--invert-normals"])
    assert args.pitch == pytest.approx(0.35) and args.max_a == 55.0 and args.invert_normals
    assert not hasattr(args, "margin")        # not given: the Settings default applies


def test_negative_direction_values_are_joined():
    assert cli.join_signed_values(["--direction", "-1,0,0", "--pitch", "1"]) == \
        ["--direction=-1,0,0", "--pitch", "1"]
    assert cli.join_signed_values(["--direction", "-x"]) == ["--direction=-x"]
    assert cli.join_signed_values(["--direction", "--quiet"]) == ["--direction", "--quiet"]


# ---------------------------------------------------------------- pattern: meshes

def test_thesis_plane(tmp_path):
    out = tmp_path / "plane.csv"
    proc = ok(run_cli("pattern", PLANE_STL, "--pitch", "0.35", "--direction", "x",
                      "--method", "slicing-chain", "--out", out))
    names, data = read_machine_csv(out)
    assert names == list(CSV_COLUMNS)
    assert data.shape == (8094, 11)
    xyz, normals = data[:, 5:8], data[:, 8:11]
    nn, _ = cKDTree(xyz).query(xyz, k=2)
    assert np.abs(nn[:, 1] - 0.35).max() < 1e-9
    assert np.abs(xyz[:, 1]).max() < 1e-12
    assert np.abs(normals - [0, 1, 0]).max() < 1e-12
    ref = solve_thesis(xyz, normals)
    assert np.abs(data[:, 0:3] - ref.machine_xyz).max() < 1e-9
    assert np.all(data[:, 3] == 0.0) and np.all(data[:, 4] == 90.0)

    report = load_report(tmp_path / "plane.json")
    assert report["counts"] == {"points": 8094, "written": 8094, "excluded": 0}
    assert report["input"] == PLANE_STL
    assert report["outputs"]["csv"] == str(out)
    assert report["settings"]["pitch"] == 0.35
    assert report["settings"]["method"] == "slicing-chain"
    assert report["settings"]["direction"] == "x"
    assert report["area_mm2"] == pytest.approx(1000.0)
    assert report["quality"]["within5"] == 1.0
    assert report["coverage"] == pytest.approx(8094 * 0.35 ** 2 / 1000.0)
    assert report["tool"]["version"] == freecad_micropattern.__version__
    assert report["machine"]["profile"] == "thesis"
    assert report["machine"]["units"] == {"length": "mm", "angle": "deg"}
    assert report["machine"]["signs"] == [1.0, 1.0, 1.0]
    assert report["excluded"]["count"] == 0
    assert report["tessellation"]["triangles"] == 2
    assert report["info"]
    for stage in ("machine", "write_csv", "run_total"):
        assert stage in report["timings"]
    line = proc.stdout.strip()
    assert len(line.splitlines()) == 1
    assert "8094 points" in line and str(out) in line and "coverage 99.2 %" in line


def test_arc_with_default_output_names(tmp_path):
    part = tmp_path / "arc.stl"
    shutil.copy(ARC_STL, str(part))
    ok(run_cli("pattern", "arc.stl", "--pitch", "0.5", "--direction", "z", cwd=tmp_path))
    assert (tmp_path / "arc_Results.csv").exists() and (tmp_path / "arc_Results.json").exists()
    names, data = read_machine_csv(tmp_path / "arc_Results.csv")
    assert len(data) > 2000
    xyz, normals = data[:, 5:8], data[:, 8:11]
    r = np.linalg.norm(xyz[:, :2] - ARC_CENTRE, axis=1)
    assert np.abs(r - ARC_RADIUS).max() < 2e-3
    assert xyz[:, 2].min() >= 0 and xyz[:, 2].max() <= 10
    assert np.all(np.einsum("ij,ij->i", normals[:, :2], xyz[:, :2] - ARC_CENTRE) > 0)
    assert np.abs(data[:, 4] - 90.0).max() < 1e-6          # horizontal normals: A = 90
    assert np.abs(np.linalg.norm(normals, axis=1) - 1).max() < 1e-9
    report = load_report(tmp_path / "arc_Results.json")
    assert report["counts"]["written"] == len(data)


def test_vrml_plane(tmp_path):
    out = tmp_path / "c.csv"
    ok(run_cli("pattern", PLANE_WRL, "--pitch", "0.35", "--direction", "x",
               "--method", "slicing-chain", "--out", out, "--quiet"))
    _, data = read_machine_csv(out)
    assert data.shape == (8094, 11)
    assert np.abs(data[:, 6]).max() < 1e-12


def test_no_header(tmp_path):
    out = tmp_path / "bare.csv"
    ok(run_cli("pattern", PLANE_STL, "--pitch", "1", "--direction", "x", "--out", out,
               "--no-header", "-q"))
    lines = out.read_text().splitlines()
    assert not lines[0][0].isalpha()
    assert all(len(line.split(",")) == 11 for line in lines)
    assert load_report(tmp_path / "bare.json")["outputs"]["header"] is False


def test_max_a_excludes_and_reports(tmp_path, bump_stl):
    full = tmp_path / "full.csv"
    ok(run_cli("pattern", bump_stl, "--pitch", "1", "--direction", "x", "--out", full, "-q"))
    limited = tmp_path / "limited.csv"
    proc = ok(run_cli("pattern", bump_stl, "--pitch", "1", "--direction", "x", "--max-a", "30",
                      "--out", limited))
    _, all_rows = read_machine_csv(full)
    _, rows = read_machine_csv(limited)
    report = load_report(tmp_path / "limited.json")
    counts = report["counts"]
    assert counts["points"] == len(all_rows)
    assert (counts["written"] == len(rows)
            and counts["written"] + counts["excluded"] == len(all_rows))
    assert 0 < counts["excluded"] < len(all_rows)
    assert rows[:, 4].max() <= 30.0
    assert np.count_nonzero(all_rows[:, 4] > 30.0) == counts["excluded"]
    ex = report["excluded"]
    assert ex["count"] == counts["excluded"]
    assert ex["listed"] == min(ex["count"], 1000) == len(ex["points"])
    first = ex["points"][0]
    assert re.fullmatch(r"A = \d+\.\d° exceeds the maximum A of 30°", first["reason"])
    assert first["a_deg"] > 30
    assert first["point"] == pytest.approx(all_rows[first["index"], 5:8].tolist(), abs=1e-9)
    assert report["settings"]["max_a"] == 30.0 and report["machine"]["max_a_deg"] == 30.0
    assert "%d excluded" % counts["excluded"] in proc.stdout


def test_signs_and_negative_direction(tmp_path):
    out = tmp_path / "s.csv"
    ok(run_cli("pattern", PLANE_STL, "--pitch", "1", "--direction", "-1,0,0",
               "--signs", "-1,-1,1", "--offset", "1,2,3", "--out", out, "-q"))
    _, data = read_machine_csv(out)
    ref = solve_thesis(data[:, 5:8], data[:, 8:11], signs=(-1, -1, 1), offset=(1, 2, 3))
    assert np.abs(data[:, :3] - ref.machine_xyz).max() < 1e-9
    report = load_report(tmp_path / "s.json")
    assert report["machine"]["signs"] == [-1.0, -1.0, 1.0]
    assert report["settings"]["direction"] == "-1,0,0"


def test_quiet_prints_nothing(tmp_path):
    proc = ok(run_cli("pattern", PLANE_STL, "--pitch", "2", "--direction", "x",
                      "--out", tmp_path / "q.csv", "--quiet"))
    assert proc.stdout == "" and proc.stderr == ""


# ---------------------------------------------------------------- pattern: bad input

def test_missing_input():
    bad(run_cli("pattern", "no/such/part.stl", "--pitch", "1"), "input file not found",
        "part.stl")


def test_input_is_a_folder(tmp_path):
    bad(run_cli("pattern", tmp_path, "--pitch", "1"), "is a folder")


@pytest.mark.parametrize("pitch, text", [
    ("0", "pitch must be > 0 mm, got 0"),
    ("-1", "pitch must be > 0 mm, got -1"),
    ("abc", "expected a number in mm"),
    ("nan", "pitch must be a finite number"),
])
def test_bad_pitch(tmp_path, pitch, text):
    bad(run_cli("pattern", PLANE_STL, "--pitch", pitch, "--out", tmp_path / "x.csv"), text)
    assert os.listdir(str(tmp_path)) == []


def test_pitch_is_required():
    bad(run_cli("pattern", PLANE_STL), "--pitch")


def test_pitch_larger_than_the_face(tmp_path):
    proc = bad(run_cli("pattern", PLANE_STL, "--pitch", "100", "--out", tmp_path / "x.csv"),
               "pitch 100 mm is larger than the surface (53.85 mm across): "
               "no points were placed")
    assert proc.stdout == ""
    assert os.listdir(str(tmp_path)) == []


def test_no_points_for_another_reason_says_what_to_try(tmp_path):
    # Slicing the XZ plane with planes normal to Y finds nothing.  (The default geodesic rows
    # then start from the plane's rim, on the STL as on the STEP of that plane: 961 points.)
    bad(run_cli("pattern", PLANE_STL, "--pitch", "1", "--direction", "y", "--method",
                "slicing-chain", "--out", tmp_path / "x.csv"), "no points were placed",
        "--direction")
    ok(run_cli("pattern", PLANE_STL, "--pitch", "1", "--direction", "y", "--quiet",
               "--out", tmp_path / "y.csv"))


@pytest.mark.parametrize("args, text", [
    (["--method", "magic"], "invalid choice"),
    (["--direction", "w"], "direction must be x, y, z, auto or three numbers"),
    (["--faces", "Face1"], "no faces"),
    (["--margin", "-1"], "margin must be >= 0 mm"),
    (["--max-a", "200"], "max_a must be between 0 and 180 deg"),
    (["--signs", "1,2,1"], "+1 or -1"),
    (["--offset", "1,2"], "three numbers"),
])
def test_bad_options(tmp_path, args, text):
    bad(run_cli("pattern", PLANE_STL, "--pitch", "1", "--out", tmp_path / "x.csv", *args), text)


@pytest.mark.parametrize("out, text", [
    ("/proc/x/out.csv", "does not exist"),
    ("{file}/out.csv", "is not a folder"),
    ("{tmp}/missing/out.csv", "does not exist"),
    ("{tmp}", "it is a folder"),
])
def test_output_not_writable(tmp_path, out, text):
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("x")
    out = out.format(file=a_file, tmp=tmp_path)
    t = time.perf_counter()
    bad(run_cli("pattern", PLANE_STL, "--pitch", "0.35", "--out", out), "cannot write", text)
    assert time.perf_counter() - t < 30          # refused before the work


def test_report_not_writable(tmp_path):
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("x")
    bad(run_cli("pattern", PLANE_STL, "--pitch", "1", "--out", tmp_path / "x.csv",
                "--report", a_file / "r.json"), "is not a folder")
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("content", [
    b"this is a text file, not a mesh\n" * 10,
    bytes(range(256)) * 2,
    b"",
])
def test_not_a_mesh_renamed_stl(tmp_path, content):
    fake = tmp_path / "fake.stl"
    fake.write_bytes(content)
    proc = bad(run_cli("pattern", fake, "--pitch", "1"), str(fake))
    assert "error:" in proc.stderr
    assert not (tmp_path / "fake_Results.csv").exists()


# ---------------------------------------------------------------- info

def test_info_on_an_stl():
    proc = ok(run_cli("info", PLANE_STL))
    assert "triangles: 2" in proc.stdout
    assert "1000" in proc.stdout
    info = json.loads(ok(run_cli("info", PLANE_STL, "--json")).stdout)
    assert info["triangles"] == 2
    assert info["area_mm2"] == pytest.approx(1000.0)


def test_info_on_a_missing_file():
    bad(run_cli("info", "nope.stl"), "input file not found")


# ---------------------------------------------------------------- batch

def _three_jobs(folder):
    shutil.copy(ARC_STL, str(folder / "arc.stl"))
    job = {
        "defaults": {"pitch": 0.35, "method": "slicing-chain"},
        "jobs": [
            {"input": PLANE_STL, "direction": "x", "out": "out/plane.csv"},
            {"input": "arc.stl", "direction": "z", "pitch": 0.5, "max-a": 95},
            {"input": PLANE_WRL, "direction": "x", "out": "out/vrml.csv", "header": False},
        ],
        "report": "combined.json",
    }
    (folder / "out").mkdir()
    path = folder / "job.json"
    path.write_text(json.dumps(job))
    return path


def check_three_jobs(folder):
    report = load_report(folder / "combined.json")
    assert report["totals"]["jobs"] == 3
    assert report["totals"]["ok"] == 3 and report["totals"]["failed"] == 0
    _, plane = read_machine_csv(folder / "out" / "plane.csv")
    _, arc = read_machine_csv(folder / "arc_Results.csv")
    assert (folder / "out" / "vrml.csv").read_text()[0].isdigit() or \
        (folder / "out" / "vrml.csv").read_text()[0] == "-"
    _, vrml = read_machine_csv(folder / "out" / "vrml.csv")
    assert len(plane) == 8094 and len(vrml) == 8094 and len(arc) > 2000
    assert report["totals"]["points"] == len(plane) + len(arc) + len(vrml)
    jobs = report["jobs"]
    assert [j["status"] for j in jobs] == ["ok", "ok", "ok"]
    assert jobs[1]["input"] == str(folder / "arc.stl")
    assert jobs[1]["detail"]["settings"]["pitch"] == 0.5
    assert jobs[1]["detail"]["settings"]["max_a"] == 95
    assert jobs[0]["detail"]["settings"]["method"] == "slicing-chain"
    assert (folder / "out" / "plane.json").exists()
    return report


def test_batch_three_jobs(tmp_path):
    job = _three_jobs(tmp_path)
    proc = ok(run_cli("batch", job))
    check_three_jobs(tmp_path)
    assert "3 of 3 jobs ok" in proc.stdout


def test_batch_failing_jobs_do_not_stop_the_others(tmp_path):
    job = {
        "defaults": {"pitch": 1},
        "jobs": [
            {"input": PLANE_STL, "direction": "x", "out": "a.csv"},
            {"input": "missing.stl"},
            {"input": PLANE_STL, "pitch": -1, "out": "b.csv"},
            {"input": PLANE_STL, "pich": 2, "out": "c.csv"},
            {"input": PLANE_STL, "pitch": 100, "out": "d.csv"},
            {"input": PLANE_WRL, "direction": "x", "out": "e.csv"},
        ],
    }
    path = tmp_path / "mixed.json"
    path.write_text(json.dumps(job))
    proc = run_cli("batch", path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    report = load_report(tmp_path / "mixed_report.json")
    status = [j["status"] for j in report["jobs"]]
    assert status == ["ok", "failed", "failed", "failed", "failed", "ok"]
    errors = [j.get("error", "") for j in report["jobs"]]
    assert "input file not found" in errors[1]
    assert "pitch must be > 0 mm" in errors[2]
    assert "unknown setting 'pich'" in errors[3]
    assert "larger than the surface" in errors[4]
    assert (tmp_path / "a.csv").exists() and (tmp_path / "e.csv").exists()
    assert not (tmp_path / "b.csv").exists()
    assert report["totals"]["ok"] == 2 and report["totals"]["failed"] == 4


@pytest.mark.parametrize("content, text", [
    ("{not json", "not valid JSON"),
    ('{"jobs": []}', "non-empty list"),
    ('{"defaults": {"pitch": 1}}', "non-empty list"),
    ('{"jobs": [{"input": "x.stl"}], "colour": 1}', "unknown key"),
])
def test_batch_bad_job_file(tmp_path, content, text):
    path = tmp_path / "job.json"
    path.write_text(content)
    bad(run_cli("batch", path), text)


def test_run_job_script_with_python(tmp_path):
    job = _three_jobs(tmp_path)
    script = os.path.join(REPO, "freecad_micropattern", "run_job.py")
    proc = subprocess.run([PY, script, str(job)], cwd=str(tmp_path), capture_output=True,
                          text=True, env=_env(), timeout=600)
    ok(proc)
    check_three_jobs(tmp_path)
    usage = subprocess.run([PY, script], cwd=str(tmp_path), capture_output=True, text=True,
                           env=_env(), timeout=60)
    assert usage.returncode == 2 and "usage" in usage.stderr


@pytest.fixture(scope="module")
def freecad_home(tmp_path_factory):
    """A FreeCAD user home with the addon installed as a symlink (Mod/MicroPattern)."""
    home = tmp_path_factory.mktemp("fc_home")
    (home / "Mod").mkdir()
    os.symlink(REPO, str(home / "Mod" / "MicroPattern"))
    return home


@pytest.mark.skipif(FREECADCMD is None, reason="freecadcmd is not installed")
def test_run_job_with_freecadcmd(tmp_path, freecad_home):
    job = tmp_path / "job.json"
    job.write_text(json.dumps({"defaults": {"pitch": 1, "direction": "x"},
                               "jobs": [{"input": PLANE_STL, "out": "one.csv"}]}))
    script = freecad_home / "Mod" / "MicroPattern" / "freecad_micropattern" / "run_job.py"
    env = _env(FREECAD_USER_HOME=str(freecad_home))
    proc = subprocess.run([FREECADCMD, str(script), str(job)], cwd=str(tmp_path),
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("job 1/1") == 1            # ran once, not twice
    assert "importYamlJsonMesh" not in proc.stdout + proc.stderr   # job.json not opened by FEM
    _, data = read_machine_csv(tmp_path / "one.csv")
    assert len(data) == 1000
    failing = tmp_path / "failing.json"
    failing.write_text(json.dumps({"jobs": [{"input": "missing.stl", "pitch": 1}]}))
    proc = subprocess.run([FREECADCMD, str(script), str(failing)], cwd=str(tmp_path),
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "input file not found" in proc.stderr          # failed jobs are told on stderr


def test_installed_addon_layout(tmp_path, freecad_home):
    """Run from FreeCAD's Mod folder: as a folder, and with -m from inside the addon."""
    pkg = freecad_home / "Mod" / "MicroPattern" / "freecad_micropattern"
    proc = subprocess.run([PY, str(pkg), "info", PLANE_STL, "--json"], cwd=str(tmp_path),
                          capture_output=True, text=True, env=_env(), timeout=300)
    ok(proc)
    assert json.loads(proc.stdout)["triangles"] == 2
    ok(run_cli("--help", cwd=freecad_home / "Mod" / "MicroPattern", repo_on_path=False))


# ---------------------------------------------------------------- in-process (no FreeCAD)

@pytest.fixture
def no_cad(monkeypatch):
    monkeypatch.setattr(cli_cad_layer, "load_cad_layer",
                        lambda: (None, ImportError("No module named 'FreeCAD'")))


def test_internal_error_exit_1(tmp_path, monkeypatch, capsys, no_cad):
    def boom(job, progress):
        raise RuntimeError("boom")

    monkeypatch.setattr(cli_compute, "compute_pattern", boom)
    argv = ["pattern", PLANE_STL, "--pitch", "1", "--out", str(tmp_path / "x.csv")]
    assert cli.main(argv) == 1
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: boom (please report)" in err
    assert "Traceback" not in err
    assert cli.main(argv + ["--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_engine_fallback_without_the_cad_layer(tmp_path, capsys, no_cad):
    out = tmp_path / "x.csv"
    assert cli.main(["pattern", PLANE_STL, "--pitch", "1", "--direction", "x", "--out",
                     str(out)]) == 0
    report = load_report(tmp_path / "x.json")
    assert report["pipeline"] == "engine"
    assert "not available" in report["info"]["cad_layer"]
    assert report["counts"]["points"] == 1000
    step = tmp_path / "part.step"
    step.write_text("ISO-10303-21;\n")
    assert cli.main(["pattern", str(step), "--pitch", "1"]) == 2
    err = capsys.readouterr().err
    assert "STEP files need the CAD layer" in err and "FreeCAD" in err
    assert cli.main(["info", str(step)]) == 2
    assert cli.main(["info", PLANE_STL]) == 0


def test_cad_results_are_reported(tmp_path, monkeypatch, capsys):
    """The CAD layer's result (face labels, tessellation, quality) reaches the report."""
    calls = []

    def pattern_file(path, settings, faces="all", progress=None, quality_beside=False):
        calls.append((path, settings.pitch, faces))
        pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        nrm = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.6, 0.8]])
        return types.SimpleNamespace(
            points=pts, normals=nrm, face_ids=np.array([0, 0, 1]), face_labels=["Face1", "Face3"],
            row=np.zeros(3, int), chain=np.zeros(3, int),
            quality={"coverage": 0.9, "area_mm2": 3.0, "deviation_max": 1e-9},
            timings={"load": 0.1, "total": 0.2}, tessellation={"triangles": 8, "area_mm2": 3.0},
            settings=settings, info={"engine": {"levels": 2}},
            # the attribute names every pattern result has (engine and CAD layer alike)
            direction=None, area=3.0, bounds=[[0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])

    fake = types.SimpleNamespace(pattern_file=pattern_file, describe_file=lambda p: {"faces": []})
    monkeypatch.setattr(cli_cad_layer, "load_cad_layer", lambda: (fake, None))
    step = tmp_path / "part.step"
    step.write_text("ISO-10303-21;\n")
    assert cli.main(["pattern", str(step), "--pitch", "0.5", "--faces", "Face1,Face3",
                     "--max-a", "40"]) == 0
    assert calls == [(str(step), 0.5, "Face1,Face3")]
    report = load_report(tmp_path / "part_Results.json")
    assert report["pipeline"] == "cad"
    assert report["faces"] == "Face1,Face3"
    assert report["faces_patterned"] == [{"face": 0, "points": 2, "label": "Face1"},
                                         {"face": 1, "points": 1, "label": "Face3"}]
    assert report["quality"]["deviation_max"] == 1e-9
    assert report["tessellation"]["triangles"] == 8
    assert report["counts"] == {"points": 3, "written": 2, "excluded": 1}
    assert report["excluded"]["points"][0]["index"] == 1
    _, rows = read_machine_csv(tmp_path / "part_Results.csv")
    assert rows.shape == (2, 11)
    assert "2 points" in capsys.readouterr().out


def test_progress_lines_for_long_stages():
    import io

    stream = io.StringIO()
    progress = cli.Progress("pattern", threshold=0.05, stream=stream)
    with progress.stage("slicing"):
        time.sleep(0.2)
    with progress.stage("writing"):
        pass
    text = stream.getvalue()
    assert "pattern: slicing\n" in text and "pattern: slicing done in" in text
    assert "pattern: writing" in text             # after the threshold every stage is named
    quiet = io.StringIO()
    progress = cli.Progress("pattern", quiet=True, threshold=0.0, stream=quiet)
    with progress.stage("slicing"):
        time.sleep(0.05)
    assert quiet.getvalue() == ""


# ---------------------------------------------------------------- CAD files (FreeCAD)

@pytest.fixture(scope="module")
def cad_variants(tmp_path_factory, has_cad):
    """plane.step converted to BREP, IGES and FCStd with FreeCAD."""
    if not has_cad:
        pytest.skip("the CAD layer (freecad_micropattern.cad with FreeCAD) is not available")
    folder = tmp_path_factory.mktemp("cad")
    code = (
        "import sys\n"
        "from freecad_micropattern.cad import import_freecad\n"
        "FreeCAD, Part, Mesh, MeshPart = import_freecad()\n"
        "src, folder = sys.argv[1], sys.argv[2]\n"
        "shape = Part.read(src)\n"
        "shape.exportBrep(folder + '/plane.brep')\n"
        "shape.exportIges(folder + '/plane.igs')\n"
        "doc = FreeCAD.newDocument('plane')\n"
        "obj = doc.addObject('Part::Feature', 'Plane')\n"
        "obj.Shape = shape\n"
        "doc.recompute()\n"
        "doc.saveAs(folder + '/plane.FCStd')\n")
    subprocess.run([PY, "-c", code, os.path.join(SAMPLES, "plane.step"), str(folder)],
                   cwd=REPO, check=True, env=_env(), timeout=300, capture_output=True)
    return folder


def test_step_samples(tmp_path, has_cad):
    if not has_cad:
        pytest.skip("the CAD layer (freecad_micropattern.cad with FreeCAD) is not available")
    cases = [("plane.step", ["--pitch", "1", "--direction", "x"], 1000),
             ("arc.step", ["--pitch", "0.5", "--direction", "z"], None),
             ("glass.step", ["--pitch", "2", "--direction", "y"], None)]
    for name, args, rows in cases:
        out = tmp_path / (name + ".csv")
        ok(run_cli("pattern", os.path.join(SAMPLES, name), *args, "--out", out, "-q"))
        _, data = read_machine_csv(out)
        if rows is not None:
            assert len(data) == rows, name
        assert len(data) > 100, name
        report = load_report(tmp_path / (name + ".json"))
        assert report["pipeline"] == "cad"
        assert report["counts"]["written"] == len(data)
        dev = report["quality"].get("deviation_max")
        assert dev is not None and dev < 1e-6, (name, dev)
        # From the CSV's normals (rounded to 1e-10): B is ill-conditioned near the
        # tool axis (glass bowl bottom), hence the looser tolerance.
        ref = solve_thesis(data[:, 5:8], data[:, 8:11])
        assert np.abs(data[:, :5] - np.hstack([ref.machine_xyz, ref.b_deg[:, None],
                                               ref.a_deg[:, None]])).max() < 1e-5
        if name == "arc.step":
            r = np.linalg.norm(data[:, 5:7] - ARC_CENTRE, axis=1)
            assert np.abs(r - ARC_RADIUS).max() < 1e-5


def test_step_faces_and_info(tmp_path, has_cad):
    if not has_cad:
        pytest.skip("the CAD layer (freecad_micropattern.cad with FreeCAD) is not available")
    plane = os.path.join(SAMPLES, "plane.step")
    ok(run_cli("pattern", plane, "--pitch", "1", "--direction", "x", "--faces", "Face1",
               "--out", tmp_path / "f.csv", "-q"))
    assert load_report(tmp_path / "f.json")["faces"] == "Face1"
    bad(run_cli("pattern", plane, "--pitch", "1", "--faces", "Face9",
                "--out", tmp_path / "g.csv"), "Face9")
    bad(run_cli("pattern", plane, "--pitch", "100", "--out", tmp_path / "h.csv"),
        "no points were placed")
    info = ok(run_cli("info", os.path.join(SAMPLES, "glass.step")))
    assert "SurfaceOfRevolution" in info.stdout
    data = json.loads(ok(run_cli("info", os.path.join(SAMPLES, "arc.step"), "--json")).stdout)
    assert data["faces"][0]["surface"] == "Cylinder"
    assert data["faces"][0]["area_mm2"] == pytest.approx(562.12, abs=1e-2)


@pytest.mark.parametrize("name", ["plane.brep", "plane.igs", "plane.FCStd"])
def test_brep_iges_fcstd(tmp_path, cad_variants, name):
    out = tmp_path / "v.csv"
    ok(run_cli("pattern", cad_variants / name, "--pitch", "1", "--direction", "x",
               "--out", out, "-q"))
    _, data = read_machine_csv(out)
    assert len(data) == 1000
    assert np.abs(data[:, 6]).max() < 1e-6              # on the plane y = 0


# ---------------------------------------------------------------- machine output (issue 4)

def test_machine_profile_order_gcode_and_sidecar(tmp_path):
    out, gc = tmp_path / "arc.csv", tmp_path / "arc.ngc"
    proc = ok(run_cli("pattern", ARC_STL, "--pitch", "1", "--direction", "z",
                      "--machine", "linuxcnc-xyzac-trt", "--gcode", gc, "--extended",
                      "--tolerance", "1", "--cycle", "G83", "--out", out, "-q"))
    assert proc.stdout == ""
    names, data = read_machine_csv(out)
    assert names[:11] == list(CSV_COLUMNS)
    assert names[11:] == ["order", "point", "branch", "iso_c_deg", "iso_a_deg"]
    assert data[:, 11].tolist() == list(range(len(data)))
    assert sorted(data[:, 12].astype(int).tolist()) == sorted(set(data[:, 12].astype(int)))
    assert set(data[:, 13].tolist()) <= {0.0, 1.0}                       # branch
    assert np.allclose(data[:, 14], -data[:, 3]) and np.allclose(data[:, 15], -data[:, 4])
    report = load_report(tmp_path / "arc.json")
    assert report["machine"]["profile"] == "linuxcnc-xyzac-trt"
    assert report["machine"]["units"] == {"length": "mm", "angle": "deg"}
    assert report["order"]["mode"] == "optimise" and report["order"]["tolerance_deg"] == 1.0
    times = report["order"]["modelled_time_s"]
    assert times["optimise"] <= times["zigzag"] * 1.001 and times["raw"] > 0
    assert report["outputs"]["gcode"] == str(gc) and report["gcode"]["cycle"] == "G83"
    side = load_report(tmp_path / "arc.machine.json")
    assert side["units"]["length"] == "mm" and side["sense"] == "table"
    assert side["pivot_mm"] == [0.0, 0.0, 0.0] and side["profile"] == "linuxcnc-xyzac-trt"
    assert side["csv"]["columns"] == names and side["machine_profile"]["topology"] == "table-AC"
    text = gc.read_text()
    assert "(machine profile: linuxcnc-xyzac-trt" in text and "G98 G83" in text
    check_cli_program(gc, out, tmp_path / "arc.machine.json", {"cycle": "G83"})


def check_cli_program(gcode_path, csv_path, sidecar_path, options):
    """Run a program the CLI wrote through rs274 and check every hole against its CSV."""
    import types

    from freecad_micropattern.engine import gcode, machine, readback
    from freecad_micropattern.engine.profiles import profile_from_dict

    if not readback.rs274_path():
        pytest.skip("rs274 missing: apt-get install linuxcnc-uspace")
    side = load_report(sidecar_path)
    prof = profile_from_dict(side["machine_profile"])
    _, data = read_machine_csv(csv_path)
    axes = machine.tool_axes(prof, data[:, 4], data[:, 3])       # a_deg = tilt, b_deg = rot
    plan = types.SimpleNamespace(
        solution=types.SimpleNamespace(profile=prof, points=data[:, 5:8], normals=data[:, 8:11],
                                       orientation=axes),
        order=np.arange(len(data)), tolerance=side["order"]["tolerance_deg"],
        model=types.SimpleNamespace(safe_z=side["order"]["model"]["safe_z_mm"]))
    opt = gcode.GcodeOptions(**options)
    res = readback.check_program(readback.run_rs274(str(gcode_path)), plan, opt)
    assert res.ok, res.problems[:5]
    assert res.holes.tolist() == list(range(len(data)))


def test_machine_thesis_keeps_the_thesis_csv(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ok(run_cli("pattern", ARC_STL, "--pitch", "0.7", "--direction", "z", "--out", a, "-q"))
    ok(run_cli("pattern", ARC_STL, "--pitch", "0.7", "--direction", "z", "--machine", "thesis",
               "--out", b, "-q"))
    assert a.read_bytes() == b.read_bytes()
    assert not (tmp_path / "a.machine.json").exists() and (tmp_path / "b.machine.json").exists()
    assert load_report(tmp_path / "b.json")["machine"]["profile"] == "thesis"


def test_machine_profile_file_and_unreachable_reasons(tmp_path):
    prof = {"name": "narrow", "topology": "table-BC", "letters": {"tilt": "B", "rot": "C"},
            "sense": "iso", "limits": {"B": [-60, 60], "C": None}, "pivot": [0, 0, 0]}
    path = tmp_path / "narrow.json"
    path.write_text(json.dumps(prof))
    out = tmp_path / "n.csv"
    ok(run_cli("pattern", ARC_STL, "--pitch", "1", "--direction", "z", "--machine", path,
               "--out", out, "-q"))
    report = load_report(tmp_path / "n.json")
    assert report["machine"]["profile"] == "narrow" and report["machine"]["sense"] == "iso"
    # the arc's normals lie in the XY plane: B = 90, beyond +-60 -> every point unreachable
    assert report["counts"]["written"] == 0 and report["excluded"]["count"] > 0
    assert "B outside the B limits [-60, 60]°" in report["excluded"]["points"][0]["reason"]


@pytest.mark.parametrize("changes, text", [
    ({"topology": "table-XY"}, "topology: must be one of"),
    ({"limits": {"A": [50, -100]}}, "limits.A: min 50 is not below max -100"),
    ({"pivot": None}, "pivot: is missing"),
])
def test_invalid_machine_profiles_name_the_field(tmp_path, changes, text):
    prof = {"name": "bad", "topology": "table-AC", "letters": {"tilt": "A", "rot": "C"},
            "limits": {"A": [-100, 50]}, "pivot": [0, 0, 0]}
    prof.update(changes)
    prof = {k: v for k, v in prof.items() if v is not None}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(prof))
    out = tmp_path / "x.csv"
    bad(run_cli("pattern", ARC_STL, "--pitch", "1", "--machine", path, "--out", out), text)
    assert not out.exists()


@pytest.mark.parametrize("args, text", [
    (["--machine", "nope"], "unknown machine profile 'nope'"),
    (["--machine", "head-bc", "--gcode", "x.ngc"], "use --dialect linuxcnc-tcp or tcp"),
    (["--tolerance", "95"], "tolerance must be >= 0 and < 90"),
    (["--gcode", "x.ngc", "--cycle", "G82", "--dwell", "0"], "dwell must be > 0"),
    (["--order", "fastest"], "invalid choice"),
    # non-finite numbers would be written as Finf, Pnan, Qinf, Snan (issue 14)
    (["--gcode", "x.ngc", "--feed", "inf"], "feed must be > 0 mm/min and finite, got inf "
                                            "(option --feed)"),
    (["--gcode", "x.ngc", "--cycle", "G82", "--dwell", "nan"], "dwell must be > 0 s for G82 "
                                                               "and finite, got nan"),
    (["--gcode", "x.ngc", "--cycle", "G82", "--dwell", "inf"], "(option --dwell)"),
    (["--gcode", "x.ngc", "--cycle", "G83", "--peck", "inf"], "peck must be > 0 mm and finite"),
    (["--gcode", "x.ngc", "--spindle", "nan"], "spindle must be >= 0 rpm and finite, got nan "
                                               "(option --spindle)"),
    (["--gcode", "x.ngc", "--spindle", "inf"], "(option --spindle)"),
    # the option is --drill-depth (texture's --depth is the dimple's): the error names it so
    (["--gcode", "x.ngc", "--drill-depth", "0"], "depth must be > 0 mm and finite, got 0.0 "
                                                 "(option --drill-depth)"),
    # T0 / H0 is no tool and no length offset on LinuxCNC
    (["--gcode", "x.ngc", "--tool", "0"], "tool must be > 0 (T0 and H0 mean no tool"),
    # a canned G81 or G83 has no dwell word: the header named a dwell the program did not make
    (["--machine", "linuxcnc-xyzac-trt", "--gcode", "x.ngc", "--dwell", "2"],
     "a dwell of 2 s needs cycle G82 (drill and dwell) in the linuxcnc dialect"),
    (["--gcode", "x.ngc", "--cycle", "G83", "--peck", "0.1", "--dwell", "1"],
     "its canned G83 does not dwell at the bottom (option --dwell)"),
])
def test_bad_machine_options(tmp_path, args, text):
    args = [str(tmp_path / a) if a.endswith(".ngc") else a for a in args]
    bad(run_cli("pattern", ARC_STL, "--pitch", "1", "--out", tmp_path / "o.csv", *args), text)
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "x.ngc").exists()


def test_batch_job_with_a_machine(tmp_path):
    job = {"defaults": {"pitch": 1, "direction": "z"},
           "jobs": [{"input": ARC_STL, "out": "a.csv", "machine": "linuxcnc-xyzbc-trt",
                     "order": "zigzag", "gcode": "a.ngc",
                     "gcode_options": {"cycle": "laser", "dwell": 0.02}}]}
    path = tmp_path / "job.json"
    path.write_text(json.dumps(job))
    ok(run_cli("batch", path, "-q"))
    assert (tmp_path / "a.ngc").exists()
    report = load_report(tmp_path / "a.json")
    assert report["order"]["mode"] == "zigzag" and report["gcode"]["cycle"] == "laser"
    assert "M64 P0" in (tmp_path / "a.ngc").read_text()
    check_cli_program(tmp_path / "a.ngc", tmp_path / "a.csv", tmp_path / "a.machine.json",
                      {"cycle": "laser", "dwell": 0.02})


@pytest.mark.parametrize("method", ["auto", "slicing-chain", "geodesic"])
def test_margin_is_the_distance_kept_from_the_boundary(tmp_path, method):
    """--margin measured, not just recorded: on the thesis plate (50 × 20 mm, z = 0) the
    points keep the margin from the plate's edge and come within a pitch of it (issue 14:
    --margin 0 and 5 gave byte-identical CSVs)."""
    seen = {}
    for margin in ("0", "2", "5"):
        out = tmp_path / ("m%s.csv" % margin)
        ok(run_cli("pattern", PLANE_STL, "--pitch", "1", "--margin", margin, "--method", method,
                   "--out", out))
        _, data = read_machine_csv(out)
        xy = data[:, 5:7]                                   # the points' CAD x, y
        gap = np.minimum(25.0 - np.abs(xy[:, 0]), 10.0 - np.abs(xy[:, 1]))
        m = float(margin)
        assert gap.min() >= m - 1e-6 and gap.min() <= m + 1.0, (margin, gap.min())
        seen[margin] = len(xy)
    assert seen["0"] > seen["2"] > seen["5"]

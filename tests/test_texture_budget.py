"""A texture run within its budget (issues 12 and 14): --time-limit, --memory-limit, Ctrl-C.

Through the real command line (``/usr/bin/python3 -m freecad_micropattern texture``)
with real FreeCAD: a run past a limit exits 2 with a clear message and writes
nothing (files already there stay byte for byte, no staging folder or temporary
file is left, the child process is gone); a run within it gives the same STEP
bytes and report as the in-process ``texture_command``.
"""

import json
import os
import signal
import subprocess
import time

import pytest

from cad_support import FreeCAD, Part  # noqa: F401  (FreeCAD first)
from freecad_micropattern.cad.texture import TextureCheckError, TextureError, texture_command
from freecad_micropattern.cad.texture import supervisor
from freecad_micropattern.cli.errors import internal_message, user_message
from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.settings import Settings

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3"
SEAL = os.path.join(REPO, "resources", "samples", "seal.step")
#: The README's seal ring, one Boolean per feature: minutes of work, stopped long before.
SLOW = [SEAL, "--faces", "Face2", "--feature", "sphere", "--diameter", "0.2", "--depth", "0.01",
        "--density", "0.15", "--skip-boundary", "--strategy", "onebyone"]
OLD_STEP, OLD_REPORT = b"ISO-10303-21;\n(an earlier result)\n", b'{"status": "earlier"}\n'


def _env():
    return dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=REPO)


def _cmd(*args):
    return [PY, "-m", "freecad_micropattern", "texture"] + [str(a) for a in args]


def _cli(*args, cwd):
    return subprocess.run(_cmd(*args), cwd=str(cwd), capture_output=True, text=True,
                          timeout=300, env=_env())


def _folder(path):
    """{name: bytes} of every file in ``path`` (hidden ones too), and its folder names."""
    files = {n: (path / n).read_bytes() for n in os.listdir(str(path)) if (path / n).is_file()}
    return files, sorted(n for n in os.listdir(str(path)) if (path / n).is_dir())


def _earlier_results(tmp_path):
    out, report = tmp_path / "seal_textured.step", tmp_path / "seal_textured.json"
    out.write_bytes(OLD_STEP)
    report.write_bytes(OLD_REPORT)
    return out, report, _folder(tmp_path)


def _workers(marker):
    """Pids of texture child processes whose command line holds ``marker``."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as fh:
                line = fh.read().decode("utf-8", "replace")
        except OSError:
            continue
        if supervisor.WORKER in line and marker in line:
            found.append(int(pid))
    return found


def _nothing_written(tmp_path, before, proc):
    assert proc.returncode == 2, proc.stderr
    assert "nothing was written" in proc.stderr and "Traceback" not in proc.stderr
    assert _folder(tmp_path) == before                  # byte-identical, no staging folder left
    assert _workers(str(tmp_path)) == []


def test_time_limit_stops_the_run_and_writes_nothing(tmp_path):
    out, _, before = _earlier_results(tmp_path)
    proc = _cli(*SLOW, "--out", out, "--time-limit", "2", cwd=tmp_path)
    _nothing_written(tmp_path, before, proc)
    assert "texture stopped after 2 s (time limit)" in proc.stderr
    assert "(option --time-limit)" in proc.stderr


def test_memory_limit_stops_the_run_and_writes_nothing(tmp_path):
    out, _, before = _earlier_results(tmp_path)
    proc = _cli(*SLOW, "--out", out, "--memory-limit", "300M", cwd=tmp_path)
    _nothing_written(tmp_path, before, proc)
    assert "texture stopped: it needed more than 300 MiB of memory" in proc.stderr
    assert "(option --memory-limit)" in proc.stderr


def _wait_for_worker(marker, proc):
    """The child's pid once it runs (the parent still running), bounded by a minute."""
    for _ in range(600):
        pids = _workers(marker)
        if pids:
            return pids[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    raise AssertionError("no texture child process started")


def _wait_until_gone(pid):
    for _ in range(600):
        if not os.path.exists("/proc/%d" % pid):
            return
        time.sleep(0.1)
    raise AssertionError("the texture child %d is still running" % pid)


def test_ctrl_c_stops_the_child_and_writes_nothing(tmp_path):
    out, _, before = _earlier_results(tmp_path)
    proc = subprocess.Popen(_cmd(*SLOW, "--out", out), cwd=str(tmp_path), env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child = _wait_for_worker(str(tmp_path), proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err, err
    _wait_until_gone(child)
    assert _folder(tmp_path) == before


def test_a_killed_parent_takes_its_child_and_staging_folder_along(tmp_path):
    out, _, before = _earlier_results(tmp_path)
    proc = subprocess.Popen(_cmd(*SLOW, "--out", out), cwd=str(tmp_path), env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    child = _wait_for_worker(str(tmp_path), proc)
    proc.kill()
    proc.wait(timeout=60)
    _wait_until_gone(child)
    assert _folder(tmp_path) == before


def _without_timings(report):
    if isinstance(report, dict):
        return {k: _without_timings(v) for k, v in report.items() if k not in ("timings",
                                                                                "outputs")}
    return report


def test_a_run_within_budget_gives_what_the_in_process_run_gives(tmp_path):
    src = tmp_path / "block.step"
    Part.makeBox(12, 12, 4).exportStep(str(src))
    options = ["--faces", "Face6", "--pitch", "2", "--feature", "sphere", "--diameter", "0.8",
               "--depth", "0.1"]
    (tmp_path / "in").mkdir()
    (tmp_path / "cli").mkdir()
    here = texture_command(str(src), Settings(pitch=2.0), "sphere", 0.8, 0.1,
                           str(tmp_path / "in" / "t.step"), str(tmp_path / "in" / "t.json"),
                           faces="Face6")
    proc = _cli(src, *options, "--out", tmp_path / "cli" / "t.step", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "36 features" in proc.stdout
    there = json.loads((tmp_path / "cli" / "t.json").read_text())
    assert there["status"] == "ok" and there["result"]["valid"] and there["result"]["volume"]["ok"]
    assert there["outputs"] == {"step": str(tmp_path / "cli" / "t.step"),
                                "report": str(tmp_path / "cli" / "t.json")}
    assert _without_timings(there) == _without_timings(json.loads(json.dumps(here)))
    assert ((tmp_path / "cli" / "t.step").read_bytes()
            == (tmp_path / "in" / "t.step").read_bytes())
    assert sorted(os.listdir(str(tmp_path / "cli"))) == ["t.json", "t.step"]
    assert (os.stat(str(tmp_path / "cli" / "t.step")).st_mode & 0o044) == 0o044


def test_errors_of_the_child_keep_their_words(tmp_path):
    """A setting the child refuses names its option; nothing is written."""
    out, _, before = _earlier_results(tmp_path)
    proc = _cli(SEAL, "--pitch", "2", "--feature", "star", "--diameter", "0.5", "--depth", "0.1",
                "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "sphere, hole, cone or tool:FILE" in proc.stderr and "--feature" in proc.stderr
    assert _folder(tmp_path) == before


@pytest.mark.parametrize("option, value", [("--time-limit", "0"), ("--time-limit", "nan"),
                                           ("--time-limit", "-5"), ("--time-limit", "inf"),
                                           ("--memory-limit", "x"), ("--memory-limit", "0"),
                                           ("--memory-limit", "-2G"),
                                           ("--memory-limit", "nan")])
def test_bad_limits_are_refused_by_name(tmp_path, option, value):
    out, _, before = _earlier_results(tmp_path)
    proc = _cli(*SLOW, "--out", out, "%s=%s" % (option, value), cwd=tmp_path)
    assert proc.returncode == 2
    assert "argument %s:" % option in proc.stderr and repr(value) in proc.stderr
    assert _folder(tmp_path) == before


def test_the_python_api_checks_its_limits(tmp_path):
    call = (SEAL, Settings(pitch=2.0), "sphere", 0.2, 0.01, str(tmp_path / "t.step"),
            str(tmp_path / "t.json"))
    for name, value in (("time_limit", float("nan")), ("time_limit", 0), ("memory_limit", 0),
                        ("memory_limit", "lots")):
        with pytest.raises(MicroPatternError) as err:
            supervisor.texture_in_child(*call, **{name: value})
        assert err.value.setting == name and name in str(err.value)
    with pytest.raises(TypeError):
        supervisor.texture_in_child(*call, colour="red")
    assert os.listdir(str(tmp_path)) == []


_CRASH = """
import ctypes, sys
import freecad_micropattern.cad.texture.solid          # FreeCAD imported, its handlers set
from freecad_micropattern.cad.texture import worker
if sys.argv[1] == "worker":
    worker.die_on_crash()
ctypes.string_at(0)                                    # a segmentation fault
"""


@pytest.mark.parametrize("how", ["worker", "freecad"])
def test_a_crash_in_the_child_ends_it_by_its_signal(how):
    """The worker puts the crash signals back to their default action after importing
    FreeCAD (whose own SIGSEGV handler allocates memory, and so waited for ever when the
    signal came inside malloc): a segmentation fault then ends the process by SIGSEGV at
    once, its Python stack on stderr; FreeCAD's handler (the control) turns it into exit
    code 1 instead, so its handler was there to replace."""
    proc = subprocess.run([PY, "-c", _CRASH, how], capture_output=True, text=True, timeout=120,
                          env=_env())
    if how == "worker":
        assert proc.returncode == -signal.SIGSEGV, proc.stderr[-2000:]
        assert "Fatal Python error: Segmentation fault" in proc.stderr
        assert "string_at" in proc.stderr           # where it crashed, from faulthandler
    else:
        assert proc.returncode == 1, proc.stderr[-2000:]
        assert "Fatal Python error" not in proc.stderr


def test_how_a_child_failed_becomes_the_parents_error(tmp_path):
    staging = supervisor._Staging(str(tmp_path / "t.step"), str(tmp_path / "t.json"))
    try:
        def failure(outcome, code=1, near=False):
            return supervisor._failure(outcome, code, type("W", (), {"near": near})(),
                                       300 << 20, staging, str(tmp_path / "t.json"))

        exc = failure({"outcome": "internal", "type": "ValueError", "message": "boom",
                       "traceback": "Traceback ...\nValueError: boom\n"})
        assert internal_message(exc) == "internal error: ValueError: boom (please report)"
        assert "ValueError: boom" in str(exc.__cause__)
        exc = failure({"outcome": "user", "class": "TextureError", "message": "depth is too big",
                       "setting": "depth"})
        assert isinstance(exc, TextureError) and user_message(exc).endswith("(option --depth)")
        assert "300 MiB" in str(failure(None, code=-9, near=True))
        assert "300 MiB" in str(failure({"outcome": "memory", "message": "MemoryError: "}))
        crash = failure(None, code=-11)
        assert isinstance(crash, supervisor.TextureWorkerError) and "SIGSEGV" in str(crash)
        assert failure({"outcome": "ok"}, code=0) is None
        # failed checks: the report is written as in-process (not the STEP file)
        with open(staging.report, "w") as fh:
            json.dump({"status": "failed checks", "result": {"valid": False}}, fh)
        exc = failure({"outcome": "check", "message": "the volume is off"})
        assert isinstance(exc, TextureCheckError) and exc.report == {"valid": False}
    finally:
        staging.remove()
    assert os.listdir(str(tmp_path)) == ["t.json"]
    assert json.loads((tmp_path / "t.json").read_text())["status"] == "failed checks"


def test_a_failed_check_is_exit_3_with_what_failed_and_where(tmp_path, monkeypatch, capsys):
    """A textured solid that fails its own checks is not an internal error: the CLI says which
    file and faces, what failed, where the report is and what to try (exit 3)."""
    from freecad_micropattern import cli

    def failing(*args, **kwargs):
        raise TextureCheckError("texture check failed: the result holds 4 solids instead of 1",
                                {"solids": 4})

    monkeypatch.setattr(supervisor, "texture_in_child", failing)
    code = cli.main(["texture", SEAL, "--faces", "Face2", "--pitch", "1", "--feature", "sphere",
                     "--diameter", "0.2", "--depth", "0.01", "--out",
                     str(tmp_path / "seal_textured.step"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "the texture of %s (faces Face2) failed its own checks: the result holds 4 solids" \
        % SEAL in err
    assert "seal_textured.json has the figures" in err and "--strategy boolean" in err
    assert "internal error" not in err and "please report the part" in err


@pytest.mark.parametrize("out, report, text", [
    ("tool.step", None, "the STEP file {dir}/tool.step would overwrite the tool solid it reads"),
    ("seal.step", None, "the STEP file {dir}/seal.step would overwrite the input file it reads"),
    ("t.step", "tool.step", "the report {dir}/tool.step would overwrite the tool solid"),
    ("t.step", "t.step", "the STEP file and the report would both be written to"),
])
def test_texture_outputs_never_overwrite_its_inputs(tmp_path, out, report, text):
    """The tool solid and the part are inputs of texture: an output there is refused (exit 2)
    and every file stays byte for byte (the tool used to be overwritten)."""
    (tmp_path / "seal.step").write_bytes(open(SEAL, "rb").read())
    Part.makeCone(0.1, 0.0, 0.05).exportStep(str(tmp_path / "tool.step"))
    before = _folder(tmp_path)
    args = ["seal.step", "--faces", "Face2", "--pitch", "1", "--feature", "tool:tool.step",
            "--diameter", "0.2", "--depth", "0.05", "--out", out]
    if report:
        args += ["--report", report]
    proc = _cli(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert text.format(dir=tmp_path) in proc.stderr and "Traceback" not in proc.stderr
    assert _folder(tmp_path) == before

"""Run FreeCAD's own test suites of the addon from pytest (so ``make test`` runs them).

- ``freecadcmd -t TestMicroPattern``: the App-side feature (headless).
- ``xvfb-run -a freecad -t TestMicroPatternGui``: the workbench in the real GUI.

Each runs as a subprocess with ``FREECAD_USER_HOME`` set to a temporary
folder holding ``Mod/MicroPattern`` -> this repository (the user's own
FreeCAD set-up is neither read nor changed), in its own process group, with
a timeout after which the whole group (Xvfb included) is killed.  A suite
passes when FreeCAD exits 0, its runner says OK, and neither FreeCAD's
output nor the GUI's Report view holds a traceback: exceptions raised in
view-provider or Qt callbacks are only printed, never fail a unittest.
"""

import os
import re
import shutil
import signal
import subprocess
import time

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FREECADCMD = shutil.which("freecadcmd")
FREECAD = shutil.which("freecad")
XVFB_RUN = shutil.which("xvfb-run")
APP_TIMEOUT = 240
GUI_TIMEOUT = 300
#: Where the GUI suite saves its screenshot: the test's own folder, so a test run leaves the
#: checkout as it was; ``make screenshots`` sets MICROPATTERN_SCREENSHOT to docs/images.
SCREENSHOT_TARGET = os.environ.get("MICROPATTERN_SCREENSHOT")


def _home(tmp_path):
    home = tmp_path / "freecad_home"
    (home / "Mod").mkdir(parents=True)
    os.symlink(REPO, str(home / "Mod" / "MicroPattern"))
    return home


def _run(argv, env, cwd, timeout):
    """(exit code, combined output, seconds); kills the process group on timeout."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        text = out.decode("utf-8", "replace")
        pytest.fail("%s did not finish within %d s (killed); output:\n%s"
                    % (" ".join(argv), timeout, text[-6000:]))
    return proc.returncode, out.decode("utf-8", "replace"), time.perf_counter() - t0


def _env(home, **extra):
    env = dict(os.environ, FREECAD_USER_HOME=str(home), PYTHONDONTWRITEBYTECODE="1",
               MICROPATTERN_TEST_OUTPUTS=os.path.join(str(home), "outputs"))
    env.pop("PYTHONPATH", None)          # the addon must load through Mod/ alone
    env.update(extra)
    return env


#: What FreeCAD says at each recompute of a plain link from outside a Body into it.
SCOPE_WARNING = "out of the allowed scope"


def _check(code, output, what):
    ran = re.findall(r"^Ran (\d+) tests? in", output, re.MULTILINE)
    assert code == 0, "%s exited %d:\n%s" % (what, code, output[-8000:])
    assert ran and int(ran[-1]) > 0, "%s ran no tests:\n%s" % (what, output[-4000:])
    assert re.search(r"^OK\b", output, re.MULTILINE), "%s did not pass:\n%s" % (
        what, output[-8000:])
    assert "Traceback" not in output, "%s printed a traceback:\n%s" % (what, output[-8000:])
    # a link of ours into a PartDesign Body must be a Global one (cad/link_scope.py)
    assert SCOPE_WARNING not in output, "%s: a link out of its scope:\n%s" % (
        what, output[-8000:])


def _timings(output):
    return [line.strip() for line in output.splitlines() if "MICROPATTERN_" in line]


@pytest.mark.skipif(FREECADCMD is None, reason="freecadcmd is not installed")
def test_app_suite(tmp_path):
    home = _home(tmp_path)
    code, output, seconds = _run([FREECADCMD, "-t", "TestMicroPattern"], _env(home),
                                 str(tmp_path), APP_TIMEOUT)
    _check(code, output, "freecadcmd -t TestMicroPattern")
    print("TestMicroPattern: %.1f s" % seconds)


@pytest.mark.skipif(FREECAD is None or XVFB_RUN is None,
                    reason="the FreeCAD GUI or xvfb-run is not installed")
def test_gui_suite(tmp_path):
    SCREENSHOT = SCREENSHOT_TARGET or str(tmp_path / "workbench.png")
    home = _home(tmp_path)
    report = tmp_path / "report_view.txt"
    before = os.path.getmtime(SCREENSHOT) if os.path.exists(SCREENSHOT) else None
    env = _env(home, QTWEBENGINE_DISABLE_SANDBOX="1", MICROPATTERN_GUI_LOG=str(report),
               MICROPATTERN_SCREENSHOT=SCREENSHOT)
    argv = [XVFB_RUN, "-a", "-s", "-screen 0 1280x1024x24", FREECAD, "-t", "TestMicroPatternGui"]
    code, output, seconds = _run(argv, env, str(tmp_path), GUI_TIMEOUT)
    _check(code, output, "freecad -t TestMicroPatternGui")
    assert report.exists(), "the GUI suite did not save the Report view"
    text = report.read_text(encoding="utf-8", errors="replace")
    assert "Traceback" not in text, "the Report view shows a traceback:\n" + text[-8000:]
    assert SCOPE_WARNING not in text, "the Report view: a link out of its scope:\n" + text
    assert os.path.exists(SCREENSHOT), "no screenshot at %s" % SCREENSHOT
    for name in ("1_create", "2_preview", "3_result", "4_texture"):     # the README's tour
        tour = os.path.join(os.path.dirname(SCREENSHOT), "tour_%s.png" % name)
        assert os.path.getsize(tour) > 20000, tour
    if before is not None:
        assert os.path.getmtime(SCREENSHOT) >= before
    print("TestMicroPatternGui: %.1f s; %s" % (seconds, "; ".join(_timings(output))))

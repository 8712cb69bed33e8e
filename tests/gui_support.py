"""Run a script inside the real FreeCAD GUI under Xvfb and read back what it saw.

The script is given the environment variable ``GUI_OUT`` (a JSON file to
write) plus ``env``; the addon is linked into a private FREECAD_USER_HOME so
the workbench loads as installed.  Used by the GUI tests that are not part of
FreeCAD's own TestMicroPatternGui suite.
"""

import json
import os
import shutil
import subprocess
import textwrap

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

needs_gui = pytest.mark.skipif(not (shutil.which("freecad") and shutil.which("xvfb-run")),
                               reason="needs the FreeCAD GUI and xvfb-run")


def gui_script(body):
    """A script for :func:`run_gui_script` from ``body``: code that fills the dict ``out``.

    The frame imports json, os, traceback, FreeCAD, FreeCADGui as Gui and the GUI testing
    helpers, records a traceback as ``out["error"]``, writes ``out`` to ``GUI_OUT`` and ends
    FreeCAD.
    """
    lines = ["import json, os, traceback", "out = {}", "try:",
             "    import FreeCAD, FreeCADGui as Gui",
             "    from freecad_micropattern.gui import testing"]
    lines += ["    " + line for line in textwrap.dedent(body).strip().splitlines()]
    lines += ["except Exception:", "    out['error'] = traceback.format_exc()",
              "with open(os.environ['GUI_OUT'], 'w') as fh:", "    json.dump(out, fh)",
              "os._exit(0)", ""]
    return "\n".join(lines)


def run_gui_script(tmp_path, script, env=None, timeout=240):
    """Run ``script`` (text) in ``freecad`` under Xvfb; returns (its JSON dict, stdout + stderr).

    Fails the test when the script wrote no result, reported an ``error`` or
    FreeCAD printed a traceback.
    """
    home = tmp_path / "home"
    (home / "Mod").mkdir(parents=True)
    os.symlink(REPO, str(home / "Mod" / "MicroPattern"))
    path = tmp_path / "gui_script.py"
    path.write_text(script)
    result = tmp_path / "gui_out.json"
    full_env = dict(os.environ, FREECAD_USER_HOME=str(home), QTWEBENGINE_DISABLE_SANDBOX="1",
                    GUI_OUT=str(result), **(env or {}))
    full_env.pop("PYTHONPATH", None)
    proc = subprocess.run([shutil.which("xvfb-run"), "-a", shutil.which("freecad"), str(path)],
                          env=full_env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout)
    said = proc.stdout + proc.stderr
    assert result.exists(), "no result; FreeCAD said:\n%s" % said[-6000:]
    out = json.loads(result.read_text())
    assert "error" not in out, out.get("error")
    assert "Traceback" not in said, said[-6000:]
    return out, said

"""Running the command line as a designer does, for the CLI and fault tests.

``run_cli`` runs ``/usr/bin/python3 -m freecad_micropattern ARGS`` in a subprocess;
``ok`` and ``bad`` check its exit code and messages; ``snapshot`` is every file of a
folder byte for byte (what must not change when a run is refused).
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
DATA = os.path.join(REPO, "tests", "data")
SAMPLES = os.path.join(REPO, "resources", "samples")
PLANE_STL = os.path.join(DATA, "thesis_appendix_a.stl")
PLANE_WRL = os.path.join(DATA, "thesis_appendix_c.wrl")
ARC_STL = os.path.join(SAMPLES, "arc.stl")
ARC_CENTRE = np.array([43.082882, 35.207204])
ARC_RADIUS = 55.638853
FREECADCMD = shutil.which("freecadcmd")


def _env(**extra):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    env.update(extra)
    return env


def run_cli(*args, cwd=REPO, timeout=600, repo_on_path=True):
    """Run ``python3 -m freecad_micropattern ARGS`` from ``cwd`` (the repo root by default).

    From another folder the repo is put on PYTHONPATH (as an installed
    package would be), unless ``repo_on_path`` is False.
    """
    extra = {}
    if repo_on_path and os.path.realpath(str(cwd)) != os.path.realpath(REPO):
        extra["PYTHONPATH"] = REPO
    return subprocess.run([PY, "-m", "freecad_micropattern"] + [str(a) for a in args],
                          cwd=str(cwd), capture_output=True, text=True, timeout=timeout,
                          env=_env(**extra))


def ok(proc):
    assert proc.returncode == 0, "exit %d\nstdout:\n%s\nstderr:\n%s" % (
        proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    return proc


def bad(proc, *texts):
    """Exit 2 with each text in stderr, and no traceback."""
    assert proc.returncode == 2, "exit %d\nstdout:\n%s\nstderr:\n%s" % (
        proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    for text in texts:
        assert text in proc.stderr, "%r not in stderr:\n%s" % (text, proc.stderr)
    return proc


def load_report(path):
    with open(str(path), encoding="utf-8") as handle:
        return json.load(handle)


def snapshot(folder):
    """{name: bytes} of the files directly in ``folder`` (a pathlib.Path)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}

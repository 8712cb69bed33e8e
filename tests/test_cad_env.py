"""freecad_env: FreeCAD is found from a plain /usr/bin/python3, from FREECAD_LIB and inside
freecadcmd."""

import os
import shutil
import subprocess

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3"

if not os.path.isdir("/usr/lib/freecad-python3/lib"):
    pytest.skip("FreeCAD (Debian package freecad) is not installed", allow_module_level=True)


def run(code, env=None, timeout=120):
    full = dict(os.environ)
    full.pop("FREECAD_LIB", None)
    full.update(env or {})
    full["PYTHONPATH"] = REPO
    return subprocess.run([PY, "-c", code], capture_output=True, text=True, env=full,
                          cwd=REPO, timeout=timeout)


def test_in_process_returns_the_four_modules():
    from freecad_micropattern.cad.freecad_env import import_freecad

    mods = import_freecad()
    assert [m.__name__ for m in mods] == ["FreeCAD", "Part", "Mesh", "MeshPart"]


def test_plain_interpreter_finds_debian_freecad():
    r = run("from freecad_micropattern.cad import import_freecad\n"
            "import sys\n"
            "m = import_freecad()\n"
            "print(m[0].Version()[0], 'Part' in sys.modules)")
    assert r.returncode == 0, r.stderr
    major, part_loaded = r.stdout.split()
    assert major in ("0", "1") and part_loaded == "True"     # FreeCAD 0.20 (Debian 12), 1.x (13)


def test_freecad_lib_variable_is_used():
    r = run("import freecad_micropattern.cad.freecad_env as e\n"
            "e.DEFAULT_LIB_DIRS = ()\n"
            "e.import_freecad(); print('ok')",
            env={"FREECAD_LIB": "/usr/lib/freecad-python3/lib"})
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


def test_missing_freecad_gives_install_advice():
    r = run("import freecad_micropattern.cad.freecad_env as e\n"
            "from freecad_micropattern.engine import MicroPatternError\n"
            "e.DEFAULT_LIB_DIRS = ()\n"
            "try:\n"
            "    e.import_freecad()\n"
            "except MicroPatternError as exc:\n"
            "    print(exc)\n",
            env={"FREECAD_LIB": "/nonexistent"})
    assert r.returncode == 0, r.stderr
    assert "FreeCAD is not installed or not found" in r.stdout
    assert "apt-get install freecad" in r.stdout and "FREECAD_LIB" in r.stdout


def test_package_import_does_not_load_freecad():
    r = run("import sys, freecad_micropattern.cad as c\n"
            "print('FreeCAD' in sys.modules, 'FreeCADGui' in sys.modules)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]


def test_cad_layer_never_imports_gui_modules():
    r = run("import sys\n"
            "from freecad_micropattern.cad import run, faces, loading, tessellate, refine, verify\n"
            "bad = [m for m in ('FreeCADGui', 'PySide', 'PySide2', 'pivy') if m in sys.modules]\n"
            "print(bad)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


@pytest.mark.skipif(shutil.which("freecadcmd") is None, reason="freecadcmd not installed")
def test_runs_inside_freecadcmd(tmp_path):
    script = tmp_path / "probe.py"
    script.write_text(
        "import sys\n"
        "sys.path.insert(0, %r)\n"
        "import Part\n"
        "from freecad_micropattern.cad import pattern_faces\n"
        "from freecad_micropattern.engine import Settings\n"
        "r = pattern_faces([Part.makeCylinder(3, 4).Faces[0]], "
        "Settings(pitch=0.5, direction='z'), check=20)\n"
        "print('MP_PROBE', r.count, r.quality['exact_check']['deviation_max_mm'] < 1e-6)\n" % REPO)
    env = dict(os.environ, FREECAD_USER_HOME=str(tmp_path))
    r = subprocess.run(["freecadcmd", str(script)], capture_output=True, text=True, env=env,
                       timeout=120)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("MP_PROBE")]
    assert line, r.stdout + r.stderr
    count, ok = line[0].split()[1:]
    assert int(count) > 100 and ok == "True"

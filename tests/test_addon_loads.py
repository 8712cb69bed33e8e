"""The repository loads as a FreeCAD 0.20.2 addon, and its manifest is valid.

FreeCAD is started headless (``freecadcmd``) with ``FREECAD_USER_HOME`` set to
a temporary folder that holds ``Mod/MicroPattern`` -> this repository.  In
0.20.2 that variable moves the whole user data and config folder there (the
user Mod folder becomes ``$FREECAD_USER_HOME/Mod``), so the run neither sees
nor changes the real user's FreeCAD set-up.
"""

import ast
import json
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FREECADCMD = shutil.which("freecadcmd")
NS = {"pkg": "https://wiki.freecad.org/Package_Metadata"}
MARKER = "MICROPATTERN_PROBE "

# Run inside freecadcmd after all Mods' Init.py files have been exec'd.
PROBE = r'''
import json, os, sys
import FreeCAD
report = {"user_app_data": FreeCAD.getUserAppDataDir(), "mod_paths": [],
          "package_file": None, "import_error": None}
repo = os.path.realpath(REPO_PATH)
for entry in sys.path:
    if os.path.isdir(entry) and os.path.realpath(entry) == repo:
        report["mod_paths"].append(entry)
try:
    import freecad_micropattern
    report["package_file"] = os.path.realpath(freecad_micropattern.__file__)
except Exception as exc:
    report["import_error"] = repr(exc)
print(MARKER + json.dumps(report))
sys.stdout.flush()
'''


def _version_tuple(text):
    return tuple(int(part) for part in re.findall(r"\d+", text)[:3])


@pytest.fixture(scope="module")
def freecad_run(tmp_path_factory):
    """Start freecadcmd once with the addon installed in an isolated user home;
    return (report dict or None, combined output, user home)."""
    if FREECADCMD is None:
        pytest.skip("freecadcmd is not installed (run tools/ensure_deps.sh)")
    home = tmp_path_factory.mktemp("freecad_home")
    (home / "Mod").mkdir()
    os.symlink(REPO, str(home / "Mod" / "MicroPattern"))
    probe = home / "probe.py"
    probe.write_text(PROBE.replace("REPO_PATH", repr(REPO)).replace("MARKER", repr(MARKER)))
    env = dict(os.environ, FREECAD_USER_HOME=str(home))
    env.pop("PYTHONPATH", None)  # the addon must be found through Mod/ alone
    proc = subprocess.run([FREECADCMD, str(probe)], cwd=str(home), env=env,
                          stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=300)
    output = proc.stdout.decode("utf-8", "replace")
    report = None
    for line in output.splitlines():
        if line.startswith(MARKER):
            report = json.loads(line[len(MARKER):])
    return report, output, home


def test_freecad_honours_isolated_user_home(freecad_run):
    report, output, home = freecad_run
    assert report is not None, "probe did not run; freecadcmd said:\n" + output
    assert os.path.realpath(report["user_app_data"]) == os.path.realpath(str(home))


def test_addon_folder_is_on_sys_path(freecad_run):
    report, output, home = freecad_run
    assert report is not None, "probe did not run; freecadcmd said:\n" + output
    assert report["mod_paths"], (
        "FreeCAD did not load Mod/MicroPattern (not on sys.path); output:\n" + output)


def test_package_imports_inside_freecad(freecad_run):
    report, output, _ = freecad_run
    assert report is not None, "probe did not run; freecadcmd said:\n" + output
    assert report["import_error"] is None, report["import_error"]
    assert report["package_file"] == os.path.realpath(
        os.path.join(REPO, "freecad_micropattern", "__init__.py"))


def test_no_errors_while_loading(freecad_run):
    _, output, _ = freecad_run
    lines = [line for line in output.splitlines() if not line.startswith(MARKER)]
    assert not any("Traceback" in line for line in lines), output
    # An error in Init.py is reported as 'During initialization the error "..."
    # occurred in .../Init.py'; a manifest FreeCAD rejects as 'NOTICE:
    # MicroPattern does not support this version of FreeCAD, so is being
    # skipped' (the folder is still put on sys.path in that case).
    bad = [line for line in lines
           if ("MicroPattern" in line or REPO in line)
           and re.search(r"error|exception|failed|skipp|not support", line, re.IGNORECASE)]
    bad += [line for line in lines if "During initialization the error" in line]
    assert not bad, "\n".join(bad)


def test_init_files_compile():
    for name in ("Init.py", "InitGui.py"):
        path = os.path.join(REPO, name)
        with open(path, encoding="utf-8") as handle:
            compile(handle.read(), path, "exec")


def _manifest():
    root = ET.parse(os.path.join(REPO, "package.xml")).getroot()
    assert root.tag == "{%s}package" % NS["pkg"]
    assert root.get("format") == "1"
    return root


def test_manifest_names_the_workbench_class():
    root = _manifest()
    assert root.findtext("pkg:name", namespaces=NS) == "MicroPattern"
    workbenches = root.findall("pkg:content/pkg:workbench", NS)
    assert len(workbenches) == 1
    classname = workbenches[0].findtext("pkg:classname", namespaces=NS)
    assert classname == "MicroPatternWorkbench"
    with open(os.path.join(REPO, "InitGui.py"), encoding="utf-8") as handle:
        tree = ast.parse(handle.read())
    classes = [node.name for node in tree.body if isinstance(node, ast.ClassDef)]
    assert classname in classes
    subdirectory = workbenches[0].findtext("pkg:subdirectory", namespaces=NS)
    assert os.path.isfile(os.path.join(REPO, subdirectory, "InitGui.py"))
    for icon in [workbenches[0].findtext("pkg:icon", namespaces=NS),
                 root.findtext("pkg:icon", namespaces=NS)]:
        if icon:
            assert os.path.isfile(os.path.join(REPO, icon)), icon
            ET.parse(os.path.join(REPO, icon))  # the SVG is well-formed XML


def test_manifest_accepts_freecad_0_20_2():
    # A <freecadmin> above the running version makes FreeCAD skip the addon.
    freecadmin = _manifest().findtext("pkg:freecadmin", namespaces=NS)
    assert freecadmin and _version_tuple(freecadmin) <= (0, 20, 2)


def test_manifest_version_and_license():
    root = _manifest()
    version_py = os.path.join(REPO, "freecad_micropattern", "_version.py")
    with open(version_py, encoding="utf-8") as handle:
        match = re.search(r'__version__\s*=\s*["\']([^"\']+)', handle.read())
    assert match and root.findtext("pkg:version", namespaces=NS) == match.group(1)
    license_node = root.find("pkg:license", NS)
    assert license_node.text == "LGPL-2.1-or-later"
    assert os.path.isfile(os.path.join(REPO, license_node.get("file", "LICENSE")))
    depends = {node.text for node in root.findall("pkg:depend", NS)}
    assert {"numpy", "scipy"} <= depends

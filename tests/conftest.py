"""Make the repository and the test helpers importable however pytest is run."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for p in (ROOT, HERE):
    if p not in sys.path:
        sys.path.insert(0, p)

try:
    from hypothesis import settings as _hsettings

    # No example database in the checkout: every run starts fresh and leaves nothing behind.
    # Developers' runs draw new examples each time (that is how they find bugs); CI (CI=true)
    # draws the same ones every time, so a landing is never decided by chance.
    _hsettings.register_profile("micropattern", database=None)
    _hsettings.register_profile("micropattern-ci", database=None, derandomize=True)
    _hsettings.load_profile("micropattern-ci" if os.environ.get("CI") == "true"
                            else "micropattern")
except ImportError:  # pragma: no cover - make test installs python3-hypothesis
    pass


def runtime_line():
    """Which FreeCAD the suite runs on (make test runs it on 0.20.2 and on 1.0)."""
    import platform

    import numpy

    line = "MicroPattern runtime: Python %s, numpy %s" % (platform.python_version(),
                                                        numpy.__version__)
    try:
        from freecad_micropattern.cad.freecad_env import import_freecad

        FreeCAD, Part = import_freecad()[:2]
        line += ", FreeCAD %s, OpenCASCADE %s" % (".".join(FreeCAD.Version()[:3]),
                                                  Part.OCC_VERSION)
    except Exception as exc:  # noqa: BLE001 - the header never stops the run
        line += ", FreeCAD not importable (%s)" % exc
    return line


def pytest_report_header(config):
    return runtime_line()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    # Also at the end, where a quiet (-q) run shows it.
    terminalreporter.write_line(runtime_line())

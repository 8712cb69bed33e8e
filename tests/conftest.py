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
    if _PROGRAMS["count"]:
        terminalreporter.write_line(
            "G-code read back through rs274: %d programs written by the tests, %s"
            % (_PROGRAMS["count"], "%d outside their limits:" % len(_PROGRAMS["problems"])
               if _PROGRAMS["problems"] else "every move within its profile's limits"))
    for problem in _PROGRAMS["problems"][:50]:
        terminalreporter.write_line("  " + problem, red=True)


# ---------------------------------------------------------------- every program read back
# Issue 14: no G-code line written by any test may leave its profile's limits.  When the
# session ends, every program under its temporary folder is read back through rs274
# (tests/program_limits.py); a program outside its limits fails the session.

_PROGRAMS = {"base": None, "count": 0, "problems": []}


def pytest_sessionstart(session):
    # Every tmp_path is under the base folder; the FreeCAD suites copy their programs to
    # MICROPATTERN_TEST_OUTPUTS under theirs (tests/test_freecad_suites.py).
    factory = getattr(session.config, "_tmp_path_factory", None)
    if factory is not None:
        _PROGRAMS["base"] = str(factory.getbasetemp())


def pytest_sessionfinish(session, exitstatus):
    import program_limits

    base = _PROGRAMS["base"]
    if not base or not os.path.isdir(base):
        return
    count, problems = program_limits.check_tree(base)
    _PROGRAMS.update(count=count, problems=problems)
    if problems and session.exitstatus == 0:
        session.exitstatus = 1

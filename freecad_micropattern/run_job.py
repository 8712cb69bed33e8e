"""Batch entry for FreeCADCmd: ``freecadcmd /path/to/freecad_micropattern/run_job.py job.json``.

FreeCADCmd takes every argument starting with '-' for itself, so the run is
described by a job file (the format of ``python3 -m freecad_micropattern
batch``; see :func:`freecad_micropattern.cli.batch.run_batch`).  Several job files
may be given.  Plain ``/usr/bin/python3 run_job.py job.json`` works as well.

FreeCADCmd quirks handled here:

* FreeCADCmd 1.0 starts ``sys.argv`` with ``freecadcmd`` and this script's
  path (0.20.2 with the script's path): the job files are the arguments after
  this script, wherever it stands;

* it first *imports* the script as a module named after the file
  (``__name__ == "run_job"``, its folder put on sys.path) and, only if that
  raises, runs it again as ``__main__``: so the code runs under either name
  and never lets an exception escape (that would run the job twice);
* afterwards it opens every remaining argument as a document (a .json file
  goes to the FEM importer) and exits 0 even after an uncaught exception:
  so this script always ends with ``sys.exit(code)``.
"""

import os
import sys


def _script_index(argv):
    """Index of this script in ``argv``: 0 for ``python3 run_job.py`` and FreeCADCmd 0.20,
    1 for FreeCADCmd 1.0 (whose ``sys.argv`` starts with ``freecadcmd``)."""
    me = globals().get("__file__")
    if me:
        for i, arg in enumerate(argv):
            if arg and os.path.realpath(arg) == os.path.realpath(me):
                return i
    for i, arg in enumerate(argv):
        if os.path.basename(arg) == "run_job.py":
            return i
    return 0


def _package_parent(argv):
    """The folder holding the freecad_micropattern package (symlinks resolved)."""
    here = globals().get("__file__") or (argv[_script_index(argv)] if argv else "")
    return os.path.dirname(os.path.dirname(os.path.realpath(here)))


def _run():
    given = sys.argv[_script_index(sys.argv) + 1:]
    args = [a for a in given if a not in ("--quiet", "-q", "--debug")]
    quiet = any(a in ("--quiet", "-q") for a in given)
    debug = "--debug" in given
    if not args:
        sys.stderr.write("usage: freecadcmd /path/to/freecad_micropattern/run_job.py JOB.json "
                         "[JOB.json ...]\n")
        return 2
    parent = _package_parent(sys.argv)
    # FreeCADCmd put this script's own folder on sys.path; its subpackages
    # (engine, cad) must not be importable as top-level names.
    own = os.path.join(parent, "freecad_micropattern")
    sys.path[:] = [p for p in sys.path if os.path.realpath(p or os.curdir) != own]
    if parent not in sys.path:
        sys.path.insert(0, parent)
    from freecad_micropattern.cli import run_job_files

    return run_job_files(args, quiet=quiet, debug=debug)


if __name__ != "freecad_micropattern.run_job":
    try:
        _code = _run()
    except SystemExit:
        raise
    except BaseException as _exc:  # noqa: BLE001 - never let FreeCADCmd re-run the file
        import traceback

        traceback.print_exc()
        sys.stderr.write("internal error: %s: %s (please report)\n" % (type(_exc).__name__, _exc))
        _code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(_code)

"""Batch entry for FreeCADCmd: ``freecadcmd /path/to/freecad_micropattern/run_job.py job.json``.

FreeCADCmd takes every argument starting with '-' for itself, so the run is
described by a job file (the format of ``python3 -m freecad_micropattern
batch``; see :func:`freecad_micropattern.cli.batch.run_batch`).  Several job files
may be given.  Plain ``/usr/bin/python3 run_job.py job.json`` works as well.

FreeCADCmd 0.20.2 quirks handled here:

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


def _package_parent():
    """The folder holding the freecad_micropattern package (symlinks resolved)."""
    here = globals().get("__file__") or (sys.argv[0] if sys.argv else "")
    return os.path.dirname(os.path.dirname(os.path.realpath(here)))


def _run():
    args = [a for a in sys.argv[1:] if a not in ("--quiet", "-q", "--debug")]
    quiet = any(a in ("--quiet", "-q") for a in sys.argv[1:])
    debug = "--debug" in sys.argv[1:]
    if not args:
        sys.stderr.write("usage: freecadcmd /path/to/freecad_micropattern/run_job.py JOB.json "
                         "[JOB.json ...]\n")
        return 2
    parent = _package_parent()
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

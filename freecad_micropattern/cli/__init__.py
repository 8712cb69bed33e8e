"""The headless command line: ``/usr/bin/python3 -m freecad_micropattern ...``.

Subcommands::

    pattern INPUT --pitch MM [options]   pattern one file, write the machine CSV and a JSON report
    texture INPUT --pitch MM --feature sphere|hole|cone|tool:FILE --diameter MM --depth MM
            --out TEXTURED.step          cut (or --fuse) a feature at every point; STEP + report
    batch JOB.json [JOB.json ...]        many parts/faces/settings, one combined report per job file
    info INPUT                           faces (type, area, bounding box) or mesh size

The pattern options are generated from :data:`engine.settings.FIELDS`, so
each parameter (unit, help, choices) is defined once.  Heavy modules (numpy
code, the CAD layer, FreeCAD) are imported only when a command runs, so
``--help`` is fast and works without FreeCAD.

Exit codes: 0 success; 2 bad arguments or input (every MicroPatternError,
SettingsError, MeshReadError, argparse errors, failed batch jobs); 1 an
internal error (a bug: "internal error: ... (please report)", traceback with
``--debug``).  Outputs are written atomically: a failed run leaves an
existing output file as it was.

Modules: :mod:`.arguments` (options and argparse types), :mod:`.jobs` (a
checked run), :mod:`.compute` and :mod:`.run` (running a job),
:mod:`.progress`, :mod:`.errors` (exit codes, error text), and one module per
subcommand (:mod:`.pattern`, :mod:`.texture`, :mod:`.batch` with
:mod:`.job_file`, :mod:`.info`).  This module holds the parser and
:func:`main`, and re-exports the names above.
"""

import argparse
import sys
import traceback

from freecad_micropattern._version import __version__
from freecad_micropattern.engine.errors import MicroPatternError

from .arguments import (add_machine_arguments, add_settings_arguments, common_parser,
                        join_signed_values, machine_options_of, quantity, triple)
from .batch import add_batch_parser, run_batch
from .cad_layer import CAD_EXTENSIONS, MESH_EXTENSIONS, load_cad_layer
from .compute import Outcome, compute_pattern
from .errors import (EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, internal_message,
                     user_message)
from .info import add_info_parser, describe_mesh, format_info
from .job_file import JOB_KEYS, load_job_file
from .jobs import Job, check_input, default_outputs, make_settings, prepare_job
from .pattern import add_pattern_parser
from .progress import Progress
from .run import run_job, summary_line
from .texture import add_texture_parser

__all__ = [
    "CAD_EXTENSIONS", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "JOB_KEYS",
    "MESH_EXTENSIONS", "Job", "Outcome", "Progress", "add_machine_arguments",
    "add_settings_arguments", "build_parser", "check_input", "compute_pattern",
    "default_outputs", "describe_mesh", "format_info", "join_signed_values", "load_cad_layer",
    "load_job_file", "machine_options_of", "main", "make_settings", "prepare_job", "quantity",
    "run_batch", "run_job", "run_job_files", "summary_line", "triple", "user_message",
]


def build_parser():
    """The argparse parser of every subcommand."""
    common = common_parser()
    parser = argparse.ArgumentParser(
        prog="python3 -m freecad_micropattern",
        description="MicroPattern: uniform micro-patterns of points on CAD faces and meshes, "
                    "with 5-axis machine translations and B/A angles (thesis kinematics).",
        epilog="Exit codes: 0 success, 2 bad arguments or input, 1 internal error. "
               "Units: mm and degrees.")
    parser.add_argument("--version", action="version", version="MicroPattern " + __version__)
    sub = parser.add_subparsers(dest="command", metavar="{pattern,texture,batch,info}")
    sub.required = True
    add_pattern_parser(sub, common)
    add_texture_parser(sub, common)
    add_batch_parser(sub, common)
    add_info_parser(sub, common)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code (never raises, except SystemExit)."""
    parser = build_parser()
    argv = join_signed_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        return args.func(args)
    except MicroPatternError as exc:
        print("error: %s" % user_message(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - turn bugs into exit 1 with a clear line
        print(internal_message(exc), file=sys.stderr)
        if getattr(args, "debug", False):
            traceback.print_exc()
        else:
            print("run again with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL


def run_job_files(paths, quiet=False, debug=False):
    """Entry of run_job.py (FreeCADCmd): ``batch`` for each job file; returns the exit code."""
    argv = ["batch"] + list(paths)
    if quiet:
        argv.append("--quiet")
    if debug:
        argv.append("--debug")
    return main(argv)

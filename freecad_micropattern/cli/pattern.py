"""The ``pattern`` subcommand: pattern one file, write the machine CSV and a JSON report."""


from .arguments import (add_input_arguments, add_machine_arguments, machine_options_of,
                        settings_values_of, triple)
from .errors import EXIT_OK
from .jobs import prepare_job
from .progress import Progress
from .run import run_job, summary_line


def add_pattern_parser(sub, common):
    """The ``pattern`` subcommand's parser, added to the subparsers ``sub``."""
    p = sub.add_parser(
        "pattern", parents=[common], help="pattern one file; write the machine CSV and a report",
        description="Place a uniform pattern on the faces of INPUT (STEP, IGES, BREP, FCStd, "
                    "STL, VRML) and write the 11-column machine CSV (machine_x, machine_y, "
                    "machine_z, b_deg, a_deg, x, y, z, nx, ny, nz) and a JSON report.")
    add_input_arguments(p, "the part: .step/.iges/.brep/.FCStd or .stl/.wrl",
                        "faces to pattern: all, or e.g. Face1,Face3 (CAD files) (default: all)")
    out = p.add_argument_group("output")
    out.add_argument("--out", metavar="FILE.csv",
                     help="machine CSV (default: <input stem>_Results.csv beside the input)")
    out.add_argument("--report", metavar="FILE.json",
                     help="JSON report (default: the CSV's name with .json)")
    out.add_argument("--no-header", action="store_true",
                     help="write the thesis' bare CSV layout, without the column-name row")
    out.add_argument("--plot", metavar="FILE.png",
                     help="write the uniformity map (.png, .svg or .pdf): every face unrolled "
                          "flat along the surface, points coloured by nearest-neighbour "
                          "spacing, holes and crowded points marked, the worst hole region "
                          "boxed, and the spacing histogram")
    mach = p.add_argument_group("machine (default: thesis kinematics)")
    mach.add_argument("--signs", type=triple("of +1 or -1"), default=(1.0, 1.0, 1.0),
                      metavar="SX,SY,SZ",
                      help="machine axis directions against CAD, e.g. -1,-1,1 (default: 1,1,1)")
    mach.add_argument("--offset", type=triple("in mm"), default=(0.0, 0.0, 0.0),
                      metavar="X,Y,Z", help="added to the machine translations [mm] "
                                            "(default: 0,0,0)")
    add_machine_arguments(p, mach)
    p.set_defaults(func=cmd_pattern)
    return p


def cmd_pattern(args):
    """Run ``pattern``; returns the exit code (errors raise MicroPatternError)."""
    job = prepare_job(args.input, settings_values_of(args), faces=args.faces, out=args.out,
                      report=args.report, header=not args.no_header, signs=args.signs,
                      offset=args.offset, machine_options=machine_options_of(args),
                      plot=getattr(args, "plot", None))
    progress = Progress("pattern", quiet=args.quiet)
    report = run_job(job, progress)
    if not args.quiet:
        print(summary_line(report))
    return EXIT_OK

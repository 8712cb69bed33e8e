"""The ``texture`` subcommand: a dimple, hole, cone, bump or tool at every point; STEP out.

The work runs in a child process within a time and a memory budget
(``--time-limit``, ``--memory-limit``; :mod:`...cad.texture.supervisor`):
OpenCASCADE's Booleans can otherwise run unbounded (issues 12 and 14).
"""

import argparse
import os
import sys

from freecad_micropattern.engine import budget
from freecad_micropattern.engine.errors import MicroPatternError

from . import cad_layer
from .arguments import add_input_arguments, quantity, settings_values_of
from .errors import EXIT_CHECK, EXIT_OK, check_message
from .jobs import check_input, check_outputs, make_settings
from .progress import Progress


def _add_feature_arguments(t):
    feat = t.add_argument_group("feature")
    feat.add_argument("--feature", required=True, metavar="sphere|hole|cone|tool:FILE",
                      help="spherical dimple, drilled hole, cone, or a tool solid from FILE "
                           "(placed with its z axis along the normal, origin at the point)")
    feat.add_argument("--diameter", type=quantity("mm"), metavar="MM",
                      help="feature diameter D at the surface [mm] (a tool: its own size)")
    feat.add_argument("--depth", type=quantity("mm"), metavar="MM",
                      help="feature depth, or height with --fuse [mm] (hemisphere at most for "
                           "sphere; holes: depth of the full diameter, the drill point below)")
    feat.add_argument("--fuse", action="store_true", help="add material (bumps, pins)")
    feat.add_argument("--skip-boundary", action="store_true",
                      help="leave out features that would cross the face boundary")
    feat.add_argument("--flat-bottom", action="store_true",
                      help="holes with a flat bottom instead of a 118° drill point")
    feat.add_argument("--point-angle", type=quantity("deg"), default=118.0, metavar="DEG",
                      help="included angle of a hole's drill point [deg] (default: 118)")
    feat.add_argument("--strategy", default="auto", choices=["auto", "boolean", "single",
                                                             "onebyone"],
                      help="auto: build the textured faces directly where possible (default); "
                           "boolean: tiled multi-tool Booleans; single: one Boolean with every "
                           "tool; onebyone: one Boolean per feature (the slow baseline of make "
                           "bench: on B-spline faces OpenCASCADE can stall on one of them)")
    feat.add_argument("--tile-size", type=int, default=64, metavar="N",
                      help="features per tile (default: 64)")


def _limit(parse):
    """argparse type from a budget parser (ValueError -> the option's own error line)."""
    def convert(text):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = parse.__name__
    return convert


def _add_budget_arguments(t):
    limits = t.add_argument_group("budget (the run stops, writing nothing, past either)")
    limits.add_argument("--time-limit", type=_limit(budget.parse_seconds),
                        default=budget.DEFAULT_TIME_LIMIT, metavar="SECONDS",
                        help="longest time the texture may take (also 90s, 30min, 2h; "
                             "default: %g)" % budget.DEFAULT_TIME_LIMIT)
    limits.add_argument("--memory-limit", type=_limit(budget.parse_size), metavar="SIZE",
                        help="most memory (address space) it may use: 8G, 512M or MiB "
                             "(default: 75 %%%% of the physical memory, here %s)"
                             % budget.format_size(budget.default_memory_limit()))


def add_texture_parser(sub, common):
    """The ``texture`` subcommand (pattern options as for ``pattern``)."""
    t = sub.add_parser(
        "texture", parents=[common],
        help="put a dimple, hole, cone, bump or tool at every pattern point; write STEP",
        description="Pattern the faces of INPUT (a STEP/IGES/BREP/FCStd solid) as `pattern` does, "
                    "then cut (or --fuse) a feature at every point along its normal and write "
                    "the textured solid as STEP and a JSON report. The result is checked: valid, "
                    "one solid, volume change equal to the features' volumes, and the STEP "
                    "file read back. Give --pitch, or --density (with --diameter as the "
                    "dimple diameter) for the pitch to follow.")
    add_input_arguments(t, "the part: .step/.iges/.brep/.FCStd",
                        "faces to texture: all, or e.g. Face1,Face3 (default: all)")
    _add_feature_arguments(t)
    _add_budget_arguments(t)
    out = t.add_argument_group("output")
    out.add_argument("--out", required=True, metavar="TEXTURED.step", help="the textured solid")
    out.add_argument("--report", metavar="FILE.json",
                     help="JSON report (default: the STEP file's name with .json)")
    t.set_defaults(func=cmd_texture)
    return t


def _texture_job(args):
    """(settings, input path, STEP path, report path) of ``texture``, checked."""
    values = settings_values_of(args)
    if "pitch" not in values and "density" in values and "dimple_diameter" not in values:
        values["dimple_diameter"] = args.diameter       # D and density give the pitch
    settings = make_settings(values)
    input_path = check_input(args.input)
    if not cad_layer.is_cad(input_path):
        raise MicroPatternError("%s: texture needs a CAD solid (.step/.stp, .iges/.igs, "
                                ".brep/.brp, .FCStd), not a mesh" % input_path)
    out = os.path.abspath(args.out)
    if not out.lower().endswith((".step", ".stp")):
        raise MicroPatternError("--out must name a .step or .stp file, got %s" % out)
    report = os.path.abspath(args.report) if args.report else os.path.splitext(out)[0] + ".json"
    feature = str(args.feature).strip()
    tool = feature[5:].strip() or None if feature.lower().startswith("tool:") else None
    check_outputs(input_path, out, report, "the STEP file", [("the tool solid", tool)])
    return settings, input_path, out, report


def _print_summary(args, input_path, out, report, rep):
    """Warnings on stderr, the one-line result on stdout."""
    from freecad_micropattern.cad.texture.checks import measured_change   # FreeCAD is loaded

    res = rep["result"]
    feats, vol = res["features"], res["volume"]
    for text in res.get("warnings", []):
        sys.stderr.write("warning: %s\n" % text)
    by = "" if vol.get("checked_by") in (None, "solid volume") else ", %s" % vol["checked_by"]
    print("%s: %d features (%d direct, %d by Booleans, %d skipped), valid %s, %.6g mm³ %s "
          "(expected %.6g, error %.1e%s), %.1f s -> %s, %s"
          % (os.path.basename(input_path), feats["total"] - feats["skipped_boundary"],
             feats["direct"], feats["boolean"], feats["skipped_boundary"], res["valid"],
             measured_change(vol), "added" if args.fuse else "removed", vol["expected"],
             vol["measured_relative_error"], by,
             rep["timings"]["total"], out, report))


def cmd_texture(args):
    """``texture``: pattern the faces, put a feature at every point, write STEP and a report."""
    settings, input_path, out, report = _texture_job(args)
    cad, reason = cad_layer.load_cad_layer()
    if cad is None:
        raise cad_layer.cad_unavailable(input_path, reason)
    from freecad_micropattern.cad.texture.supervisor import texture_in_child

    progress = Progress("texture", quiet=args.quiet)
    shown = [-1]

    def tell(fraction, text):
        step = int(fraction * 10)
        if step != shown[0] and progress.elapsed() > progress.threshold:
            shown[0] = step
            progress.say("%3d%% %s" % (int(100 * fraction), text))

    from freecad_micropattern.cad.texture.errors import TextureCheckError

    try:
        with progress.stage("texturing %s" % os.path.basename(input_path)):
            rep = texture_in_child(
                input_path, settings, args.feature, args.diameter, args.depth, out, report,
                time_limit=args.time_limit, memory_limit=args.memory_limit, progress=tell,
                faces=args.faces, fuse=args.fuse, skip_boundary=args.skip_boundary,
                drill_point=not args.flat_bottom, point_angle=args.point_angle,
                strategy=args.strategy, tile_size=args.tile_size)
    except TextureCheckError as exc:
        print(check_message(exc, input_path, args.faces, report), file=sys.stderr)
        return EXIT_CHECK
    if not args.quiet:
        _print_summary(args, input_path, out, report, rep)
    return EXIT_OK

"""The ``info`` subcommand: a file's faces (type, area, bounding box) or a mesh's size."""

import json

from . import cad_layer
from .errors import EXIT_OK
from .jobs import check_input


def add_info_parser(sub, common):
    """The ``info`` subcommand's parser, added to the subparsers ``sub``."""
    i = sub.add_parser("info", parents=[common],
                       help="faces with type, area, bounding box; mesh size for STL/VRML",
                       description="Describe INPUT: its faces (type, area, bounding box) or, "
                                   "for a mesh, its size, area and topology.")
    i.add_argument("input", metavar="INPUT")
    i.add_argument("--json", action="store_true", help="print JSON instead of text")
    i.set_defaults(func=cmd_info)
    return i


def describe_mesh(path):
    """Size, area (mm²), bounding box (mm) and topology of a mesh file (engine only)."""
    from freecad_micropattern.engine import build_topology, read_mesh

    mesh = read_mesh(path)
    topo = build_topology(mesh)
    lo, hi = mesh.bounds()
    return {
        "input": path,
        "kind": "mesh",
        "triangles": int(mesh.n_triangles),
        "vertices": int(mesh.n_vertices),
        "area_mm2": mesh.area(),
        "bounding_box": {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()},
        "topology": topo.report,
    }


def _text(value):
    if isinstance(value, float):
        return "%.6g" % value
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_text(v) for v in value) + ")"
    if isinstance(value, dict):
        return ", ".join("%s %s" % (k, _text(v)) for k, v in value.items())
    return str(value)


def format_info(info, indent=""):
    """Readable lines of an ``info`` dict (nested dicts indented, lists one per line)."""
    lines = []
    for key, value in info.items():
        if isinstance(value, dict) and any(isinstance(v, (dict, list)) for v in value.values()):
            lines.append("%s%s:" % (indent, key))
            lines.extend(format_info(value, indent + "  "))
        elif isinstance(value, dict):
            lines.append("%s%s: %s" % (indent, key, _text(value)))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            lines.append("%s%s (%d):" % (indent, key, len(value)))
            lines.extend("%s  %s" % (indent, _text(v)) for v in value)
        else:
            lines.append("%s%s: %s" % (indent, key, _text(value)))
    return lines


def cmd_info(args):
    """Run ``info``; returns the exit code (errors raise MicroPatternError)."""
    from freecad_micropattern.engine.writers import to_jsonable

    path = check_input(args.input)
    cad, reason = cad_layer.load_cad_layer()
    if cad_layer.is_cad(path):
        if cad is None:
            raise cad_layer.cad_unavailable(path, reason)
        info = cad.describe_file(path)
    elif cad is not None and cad_layer.is_mesh(path):
        info = cad.describe_file(path)
    else:
        info = describe_mesh(path)
    info = to_jsonable(info)
    if args.json:
        print(json.dumps(info, indent=2, ensure_ascii=False))
    else:
        print("\n".join(format_info(info)))
    return EXIT_OK

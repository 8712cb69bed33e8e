"""From a pattern to what a machine needs: the plan, the CSV rows, G-code, a sidecar.

One call for the front ends (CLI, batch jobs, the workbench)::

    plan = machining.make_plan(points, normals, "linuxcnc-xyzac-trt", order="optimise",
                               tolerance=1.0, rows=result.row, max_tilt=None)
    machining.write_csv("part_Results.csv", plan, extended=True)
    machining.write_gcode("part.ngc", plan, GcodeOptions(cycle="G83"))
    machining.write_sidecar("part_Results.machine.json", plan, ...)

The CSV keeps the thesis' 11 columns first (columns 4 and 5 hold the profile's rot
and tilt words; the thesis calls them B and A); ``extended`` adds ``order`` (the
row's position in the machining order), ``point`` (the point's index in the pattern),
``branch`` (0: tilt word >= 0, 1: the other solution) and the ISO 841 readout of the
two angles.  Rows are written in machining order; unreachable points are left out
and listed, each with its reason, in the report.
"""

import dataclasses

import numpy as np

from . import gcode as gcode_mod
from . import ordering, writers
from .errors import MicroPatternError, check_choice, check_number
from .machine_report import CSV_COLUMNS
from .profiles import load_profile, resolve_profile  # noqa: F401 - machining.resolve_profile


def make_plan(points, normals, profile="thesis", order="none", tolerance=0.0, rows=None,
              max_tilt=None, gcode_options=None, compare=None, time_budget=None):
    """:func:`~.ordering.plan_machining` with the G-code options' cycle in the time model.

    compare: model the raw and zig-zag orders too (default: when ordering is asked for).
    """
    opt = (gcode_options or gcode_mod.GcodeOptions()).validated()
    prof = load_profile(profile)
    if compare is None:
        compare = order != "none" or gcode_options is not None
    kwargs = {}
    if time_budget is not None:
        kwargs["time_budget"] = time_budget
    return ordering.plan_machining(
        points, normals, prof, mode=order, tolerance=tolerance, rows=rows, max_tilt=max_tilt,
        clearance=opt.clearance, depth=opt.depth if opt.cycle != "laser" else 0.0,
        dwell=opt.dwell, feed=opt.feed, compare=compare, **kwargs)


def extra_column_names(profile):
    tl, rl = profile.tilt_letter.lower(), profile.rot_letter.lower()
    return ["order", "point", "branch", "iso_%s_deg" % rl, "iso_%s_deg" % tl]


def csv_columns(plan, extended=False):
    """(machine_xyz, rot, tilt, points, normals, extra_columns dict) in machining order."""
    sol = plan.solution
    idx = np.asarray(plan.order, dtype=np.int64)
    extra = None
    if extended:
        iso_t, iso_r = sol.iso
        names = extra_column_names(sol.profile)
        extra = {names[0]: np.arange(len(idx), dtype=np.float64),
                 names[1]: idx.astype(np.float64),
                 names[2]: sol.branch[idx].astype(np.float64),
                 names[3]: iso_r[idx], names[4]: iso_t[idx]}
    return (sol.machine_xyz[idx], sol.rot[idx], sol.tilt[idx], sol.points[idx],
            np.asarray(sol.normals)[idx], extra)


def write_csv(path, plan, header=True, extended=False):
    """The machine CSV of a plan (atomically); returns the absolute path."""
    xyz, rot, tilt, p, n, extra = csv_columns(plan, extended)
    return writers.write_machine_csv(path, xyz, rot, tilt, p, n, header=header,
                                     extra_columns=extra)


def convention(plan):
    """The report's "machine" entry: the thesis keys plus the profile and the order."""
    sol = plan.solution
    prof = sol.profile
    out = prof.convention()
    out["max_a_deg"] = sol.max_tilt
    out["column_meaning"] = {"b_deg": "%s words (rot about Z)" % prof.rot_letter,
                             "a_deg": "%s words (tilt)" % prof.tilt_letter}
    out["definition"] = prof.to_dict()
    return out


def sidecar(plan, csv_path=None, gcode_path=None, gcode_options=None, extended=False,
            header=True, check=None):
    """JSON-ready facts a machinist needs to read the CSV and the program."""
    sol = plan.solution
    prof = sol.profile
    columns = list(CSV_COLUMNS) + (extra_column_names(prof) if extended else [])
    out = {
        "generator": "MicroPattern",
        "units": {"length": "mm", "angle": "deg", "feed": "mm/min", "time": "s"},
        "profile": prof.name,
        "topology": prof.topology,
        "letters": {"tilt": prof.tilt_letter, "rot": prof.rot_letter},
        "sense": prof.sense,
        "sense_note": ("words are table rotations; ISO = -word" if prof.sense == "table"
                       else "words are ISO 841 angles (tool relative to the part)"),
        "pivot_mm": list(prof.pivot),
        "tilt_offset_mm": list(prof.tilt_offset),
        "signs": list(prof.signs),
        "offset_mm": list(prof.offset),
        "tool_length_mm": prof.tool_length,
        "csv": {"path": csv_path, "header": header, "columns": columns,
                "rows": int(len(plan.order)), "row_order": plan.mode,
                "b_deg": "%s (rot about Z) words" % prof.rot_letter,
                "a_deg": "%s (tilt) words" % prof.tilt_letter},
        "order": plan.report(),
        "unreachable": int(sol.n_excluded),
        "machine_profile": prof.to_dict(),
    }
    if gcode_path:
        out["gcode"] = {"path": gcode_path,
                        "options": None if gcode_options is None else
                        dataclasses.asdict(gcode_options.validated())}
    if check is not None:
        out["rs274_check"] = check
    return out


def write_gcode(path, plan, options=None, title=""):
    """Write the program of a plan; returns (absolute path, Program)."""
    program = gcode_mod.make_program(plan, options, title=title)
    return gcode_mod.write_program(path, program), program


def default_sidecar_path(csv_path):
    base = csv_path[:-4] if csv_path.lower().endswith(".csv") else csv_path
    return base + ".machine.json"


# ---------------------------------------------------------------- front-end job

class MachineJob:
    """The machine part of a pattern run, validated before the heavy work.

    profile: MachineProfile; order: none/zigzag/optimise; tolerance: deg; extended: CSV
    columns; gcode: absolute path or None; gcode_options: GcodeOptions.
    """

    def __init__(self, profile, order, tolerance, extended, gcode, gcode_options):
        self.profile = profile
        self.order = order
        self.tolerance = tolerance
        self.extended = extended
        self.gcode = gcode
        self.gcode_options = gcode_options


def machine_job(machine=None, order=None, tolerance=None, extended=False, gcode=None,
                gcode_options=None, signs=None, offset=None):
    """A :class:`MachineJob`, or None when no machine option was given (the thesis CSV).

    order None means "optimise" when G-code is written, else "none".  gcode_options: a
    dict of :class:`~.gcode.GcodeOptions` fields.  Raises MicroPatternError naming the
    bad value.
    """
    given = (machine is not None or order is not None or tolerance not in (None, 0, 0.0)
             or extended or gcode is not None or bool(gcode_options))
    if not given:
        return None
    prof = resolve_profile(machine or "thesis", signs, offset)
    if order is None:
        order = "optimise" if gcode is not None else "none"
    check_choice("order", order, ordering.ORDERS)
    tol = 0.0 if tolerance is None else check_number("tolerance", tolerance, "deg",
                                                     setting="tolerance", finite=False)
    if not (0.0 <= tol < 90.0):
        raise MicroPatternError("tolerance must be >= 0 and < 90 deg, got %g" % tol,
                                setting="tolerance")
    if gcode_options is not None and not isinstance(gcode_options, dict):
        raise MicroPatternError("gcode_options must be an object of G-code options, got %r"
                                % (gcode_options,))
    fields = dict(gcode_options or {})
    unknown = sorted(set(fields) - set(gcode_mod.GcodeOptions.__dataclass_fields__))
    if unknown:
        known = ", ".join(gcode_mod.GcodeOptions.__dataclass_fields__)
        raise MicroPatternError("unknown G-code option %r; known: %s" % (unknown[0], known))
    try:
        opt = gcode_mod.GcodeOptions(**fields).validated()
    except TypeError as exc:
        raise MicroPatternError("bad G-code option: %s" % exc) from None
    if gcode is not None:
        check_dialect(prof, opt)
        gcode = writers.check_writable(gcode)
    return MachineJob(prof, order, tol, bool(extended), gcode, opt)


def check_dialect(prof, options):
    """Refuse a dialect that cannot drill on the machine ``prof`` (MicroPatternError)."""
    if not options.is_tcp and prof.is_head:
        raise MicroPatternError(
            "machine %s is a %s machine: the linuxcnc 3+2 dialect cannot drill with it; "
            "use --dialect linuxcnc-tcp or tcp" % (prof.name, prof.topology),
            setting="dialect")


def check_program(machine=None, order=None, tolerance=None, gcode_options=None):
    """The checks a G-code program's options get before a file is named (the task panel's
    G-code fields): unknown or out-of-range options and a dialect the machine cannot run
    raise MicroPatternError naming the option, as the command line's."""
    mjob = machine_job(machine=machine or "thesis", order=order or "optimise",
                       tolerance=tolerance, gcode_options=gcode_options)
    check_dialect(mjob.profile, mjob.gcode_options)
    return mjob


def run(mjob, points, normals, rows, max_tilt, csv_path, header=True, sidecar_path=None,
        title=""):
    """Plan, write the CSV, the G-code and the sidecar.  Returns (plan, report dict)."""
    import time

    t0 = time.perf_counter()
    plan = make_plan(points, normals, mjob.profile, mjob.order, mjob.tolerance, rows,
                     max_tilt, mjob.gcode_options if mjob.gcode else None,
                     compare=mjob.order != "none" or mjob.gcode is not None)
    timings = {"plan": time.perf_counter() - t0}
    sol = plan.solution
    if mjob.gcode and len(points) and not np.any(sol.reachable):
        first = int(np.flatnonzero(~sol.reachable)[0])
        raise MicroPatternError(
            "no point of the pattern is reachable on %s (all %d unreachable; point %d: %s): "
            "no G-code program can drill them, and no file was written; widen the limits "
            "(--max-a, the profile) or choose another machine" % (
                mjob.profile.name, len(points), first, sol.reasons.get(first, "unreachable")),
            setting="machine")
    t = time.perf_counter()
    write_csv(csv_path, plan, header=header, extended=mjob.extended)
    timings["write_csv"] = time.perf_counter() - t
    gcode_info = None
    if mjob.gcode:
        t = time.perf_counter()
        _, program = write_gcode(mjob.gcode, plan, mjob.gcode_options, title=title)
        timings["write_gcode"] = time.perf_counter() - t
        gcode_info = {"path": mjob.gcode, "dialect": mjob.gcode_options.dialect,
                      "cycle": mjob.gcode_options.cycle, "lines": len(program.lines),
                      "holes": int(len(program.holes)), "rotary_settings": program.info["runs"],
                      "warnings": program.info.get("warnings", [])}
    side = sidecar_path or default_sidecar_path(csv_path)
    writers.write_json(side, sidecar(plan, csv_path, mjob.gcode, mjob.gcode_options,
                                     mjob.extended, header))
    report = {"machine": convention(plan), "order": plan.report(), "gcode": gcode_info,
              "sidecar": side, "timings": timings}
    return plan, report

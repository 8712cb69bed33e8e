"""Running one job: pattern, solve the machine, write the CSV, the report (and a plot)."""

import os
import sys
import time

from freecad_micropattern._version import __version__
from freecad_micropattern.engine.errors import MicroPatternError

from . import compute


def no_points_error(job, outcome):
    """The MicroPatternError of a run that placed no points, with what to try."""
    d = job.settings.pitch
    size = compute.across(outcome.bounds) if outcome.bounds else None
    if size is not None and d >= size:
        return compute.pitch_too_large(d, size)
    text = " (%.4g mm across)" % size if size is not None else ""
    return MicroPatternError("no points were placed on %s%s with pitch %g mm, method %s, "
                             "direction %s; try another --direction or --method, or a smaller "
                             "--pitch" % (job.input, text, d, job.settings.method,
                                          job.settings.direction))


def face_summary(outcome):
    """Points per face: [{"face": i, "points": n, "label": "Face3"}, ...], or None."""
    import numpy as np

    if outcome.face_ids is None:
        return None
    ids = np.asarray(outcome.face_ids).reshape(-1)
    if len(ids) == 0:
        return []
    counts = np.bincount(ids.astype(np.int64) - min(0, int(ids.min())))
    labels = outcome.face_labels
    out = []
    for i, c in enumerate(counts.tolist()):
        if c == 0 and labels is None:
            continue
        entry = {"face": i, "points": int(c)}
        if labels is not None and i < len(labels):
            entry["label"] = str(labels[i])
        out.append(entry)
    return out


def _machine(job, outcome, progress):
    """Solve the machine and write the CSV.

    Returns (profile or None, solution, machine report or None, timings):
    without a machine job the thesis kinematics (shared with the workbench,
    cad/export.py, so both write the same CSV); with one, the profile, order
    and G-code of engine/machining.py, which writes the CSV itself.
    """
    from freecad_micropattern.cad import export

    n = len(outcome.points)
    mjob = job.machine
    profile = machine_report = None
    t = time.perf_counter()
    if mjob is None:
        with progress.stage("machine angles for %d points" % n):
            profile, solved = export.solve_machine(outcome.points, outcome.normals,
                                                   job.settings.max_a, job.signs, job.offset)
    else:
        from freecad_micropattern.engine import machining

        with progress.stage("machine %s, order %s, %d points"
                            % (mjob.profile.name, mjob.order, n)):
            plan, machine_report = machining.run(
                mjob, outcome.points, outcome.normals, outcome.row, job.settings.max_a,
                job.out, job.header, title=os.path.basename(job.input))
        solved = plan.solution
    timings = {"machine": time.perf_counter() - t}
    t = time.perf_counter()
    if mjob is None:
        with progress.stage("writing %s" % os.path.basename(job.out)):
            export.write_machine_csv(job.out, solved, header=job.header)
    timings["write_csv"] = time.perf_counter() - t
    return profile, solved, machine_report, timings


def _report(job, outcome, solved, timings, command):
    """The JSON report of a run, without its machine entries."""
    from freecad_micropattern.cad import export

    n = len(outcome.points)
    n_excl = solved.n_excluded
    settings = outcome.settings or job.settings
    quality = outcome.quality
    return {
        "tool": {"name": "MicroPattern", "version": __version__, "command": command},
        "input": job.input,
        "faces": job.faces,
        "outputs": {"csv": job.out, "report": job.report, "header": job.header,
                    "rows": int(n - n_excl)},
        "settings": settings.as_dict() if hasattr(settings, "as_dict") else settings,
        "counts": {"points": int(n), "written": int(n - n_excl), "excluded": int(n_excl)},
        "area_mm2": outcome.area if outcome.area is not None else quality.get("area_mm2"),
        "coverage": quality.get("coverage"),
        "quality": quality,
        "timings": timings,
        "tessellation": outcome.tessellation,
        "direction": outcome.direction,
        "faces_patterned": face_summary(outcome),
        "excluded": export.excluded_report(solved),
        "info": outcome.info,
        "pipeline": outcome.pipeline,
    }


def _add_machine_report(report, profile, machine_report):
    """The machine convention, and the order, G-code and sidecar of a machine job."""
    if machine_report is None:
        report["machine"] = profile.convention()
        return
    report["machine"] = machine_report["machine"]
    report["order"] = machine_report["order"]
    report["outputs"]["sidecar"] = machine_report["sidecar"]
    if machine_report["gcode"]:
        report["outputs"]["gcode"] = machine_report["gcode"]["path"]
        report["gcode"] = machine_report["gcode"]
    report["timings"]["machine_detail"] = machine_report["timings"]


def _plot(job, outcome, report, progress):
    """Write the uniformity picture of ``job.plot``, named in the report's outputs."""
    from freecad_micropattern.engine.plot import write_uniformity_plot

    settings = outcome.settings or job.settings
    with progress.stage("plotting %s" % os.path.basename(job.plot)):
        write_uniformity_plot(job.plot, outcome.points, settings.pitch,
                              os.path.basename(job.input), outcome.quality)
    report["outputs"]["plot"] = job.plot


def run_job(job, progress, command="pattern"):
    """Pattern, solve the machine, write the CSV and the report.  Returns the report dict."""
    from freecad_micropattern.engine import writers

    t0 = time.perf_counter()
    # Through the module, so that a test can replace compute_pattern.
    outcome = compute.compute_pattern(job, progress)
    n = len(outcome.points)
    if n == 0:
        raise no_points_error(job, outcome)
    profile, solved, machine_report, machine_timings = _machine(job, outcome, progress)
    timings = dict(outcome.timings)
    timings.update(machine_timings)
    timings["run_total"] = time.perf_counter() - t0
    report = _report(job, outcome, solved, timings, command)
    _add_machine_report(report, profile, machine_report)
    if job.plot:
        _plot(job, outcome, report, progress)
    with progress.stage("writing %s" % os.path.basename(job.report)):
        writers.write_json(job.report, report)
    if solved.n_excluded == n and not progress.quiet:
        sys.stderr.write("warning: all %d points exceed the maximum A of %g°; "
                         "the CSV has no rows\n" % (n, job.settings.max_a))
    return report


def summary_line(report):
    """The one-line result: points, coverage, excluded, time, outputs."""
    counts = report["counts"]
    cov = report.get("coverage")
    cov_text = "coverage %.1f %%" % (100 * cov) if cov is not None else "coverage n/a"
    return ("%s: %d points, %s, %d excluded, %.2f s -> %s, %s"
            % (os.path.basename(report["input"]), counts["written"], cov_text,
               counts["excluded"], report["timings"].get("run_total", 0.0),
               report["outputs"]["csv"], report["outputs"]["report"]))

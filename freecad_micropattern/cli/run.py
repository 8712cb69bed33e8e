"""Running one job: pattern, solve the machine, write the CSV, the report (and a plot)."""

import os
import sys
import time

from freecad_micropattern.engine import blas_threads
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


def _warn_empty_faces(report, progress):
    """Name the faces left without points in the report, and say so on stderr."""
    from freecad_micropattern.engine.report import (empty_face_message, face_name,
                                                    faces_without_points)

    empty = faces_without_points(report.get("faces_patterned"))
    if not empty:
        return
    report["faces_without_points"] = [face_name(e) for e in empty]
    if progress.quiet:
        return
    for e in empty:
        sys.stderr.write("warning: %s\n" % empty_face_message(e, "--direction or --method"))


def _machine(job, outcome, progress):
    """Solve the machine and write the CSV.

    Returns (solution, the report's machine entry, machine job report or None,
    timings): without a machine job the thesis kinematics through
    :func:`engine.machine_export.solve_pattern` (what the workbench runs, so
    both write the same CSV); with one, the profile, order and G-code of
    engine/machining.py, which writes the CSV itself.
    """
    from freecad_micropattern.engine import machine_export

    n = len(outcome.points)
    mjob = job.machine
    machine_report = None
    t = time.perf_counter()
    if mjob is None:
        with progress.stage("machine angles for %d points" % n):
            output = machine_export.solve_pattern(
                outcome.points, outcome.normals, outcome.row, job.settings.max_a,
                {"profile": machine_export.DEFAULT_PROFILE, "signs": job.signs,
                 "offset": job.offset}, lambda: no_points_error(job, outcome))
        solved, machine = output.solution, output.machine
    else:
        from freecad_micropattern.engine import machining

        if n == 0:
            raise no_points_error(job, outcome)
        with progress.stage("machine %s, order %s, %d points"
                            % (mjob.profile.name, mjob.order, n)):
            plan, machine_report = machining.run(
                mjob, outcome.points, outcome.normals, outcome.row, job.settings.max_a,
                job.out, job.header, title=os.path.basename(job.input))
        solved, machine = plan.solution, machine_report["machine"]
    timings = {"machine": time.perf_counter() - t}
    t = time.perf_counter()
    if mjob is None:
        with progress.stage("writing %s" % os.path.basename(job.out)):
            output.write_csv(job.out, header=job.header)
    timings["write_csv"] = time.perf_counter() - t
    return solved, machine, machine_report, timings


def _report(job, outcome, solved, machine, timings, command):
    """The JSON report of a run (:func:`engine.report.pattern_report`), without the entries
    of a machine job."""
    from freecad_micropattern.engine.report import face_summary, pattern_report

    outputs = {"csv": job.out, "report": job.report, "header": job.header}
    return pattern_report(command, job.input, job.faces, outputs, outcome.settings or job.settings,
                          len(outcome.points), solved, machine, outcome.area, outcome.quality,
                          outcome.direction, timings=timings, tessellation=outcome.tessellation,
                          faces_patterned=face_summary(outcome), info=outcome.info,
                          pipeline=outcome.pipeline)


def _add_machine_report(report, machine_report):
    """The order, G-code and sidecar of a machine job."""
    if machine_report is None:
        return
    report["order"] = machine_report["order"]
    report["outputs"]["sidecar"] = machine_report["sidecar"]
    if machine_report["gcode"]:
        report["outputs"]["gcode"] = machine_report["gcode"]["path"]
        report["gcode"] = machine_report["gcode"]
    report["timings"]["machine_detail"] = machine_report["timings"]


def _plot(job, outcome, report, progress):
    """Write the uniformity map of ``job.plot``, named in the report's outputs; keep its
    thumbnail (PNG bytes) in ``job.thumbnail`` when that is asked for."""
    from freecad_micropattern.engine import plot

    settings = outcome.settings or job.settings
    if outcome.map_panels is None or outcome.detail is None:
        raise MicroPatternError("%s: the uniformity map needs the quality report of the run"
                                % (job.plot or job.input))
    what = os.path.basename(job.plot) if job.plot else "thumbnail"
    t = time.perf_counter()
    with progress.stage("drawing the uniformity map %s" % what):
        fig = plot.uniformity_map(outcome.map_panels(), settings.pitch, outcome.quality,
                                  outcome.detail.nn, os.path.basename(job.input),
                                  outcome.detail.spacing)
        if job.plot:
            plot.write_figure(job.plot, fig)
            report["outputs"]["plot"] = job.plot
        if job.thumbnail:
            job.thumbnail = plot.render(fig, "png", dpi=plot.THUMBNAIL_DPI)
    report["timings"]["map"] = time.perf_counter() - t


@blas_threads.one_thread
def run_job(job, progress, command="pattern"):
    """Pattern, solve the machine, write the CSV and the report.  Returns the report dict."""
    from freecad_micropattern.engine import writers

    t0 = time.perf_counter()
    # Through the module, so that a test can replace compute_pattern.
    outcome = compute.compute_pattern(job, progress)
    with writers.transaction():         # the CSV, program, sidecar, plot and report: all or none
        return _write_outputs(job, outcome, progress, command, t0)


def _write_outputs(job, outcome, progress, command, t0):
    """Solve the machine and write every output of a run (inside one write transaction)."""
    from freecad_micropattern.engine import writers

    n = len(outcome.points)
    try:
        solved, machine, machine_report, machine_timings = _machine(job, outcome, progress)
    except BaseException:
        outcome.finish(raise_errors=False)      # no thread of the run outlives it
        raise
    outcome.finish()
    timings = dict(outcome.timings)
    timings.update(machine_timings)
    timings["run_total"] = time.perf_counter() - t0
    report = _report(job, outcome, solved, machine, timings, command)
    _warn_empty_faces(report, progress)
    _add_machine_report(report, machine_report)
    if job.plot or job.thumbnail:
        _plot(job, outcome, report, progress)
    with progress.stage("writing %s" % os.path.basename(job.report)):
        writers.write_json(job.report, report)
    if n and solved.n_excluded == n:         # said also with --quiet: the CSV is empty
        first = (report.get("excluded", {}).get("points") or [{}])[0]
        sys.stderr.write("warning: all %d points are unreachable (first: %s); the CSV has no "
                         "rows\n" % (n, first.get("reason", "outside the machine's limits")))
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

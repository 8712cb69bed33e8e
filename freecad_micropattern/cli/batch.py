"""The ``batch`` subcommand: every job of a job file, one combined report per job file.

A failing job is reported (on stderr, also with --quiet, and in the combined report) and the
others still run; the exit code is then 2 (1 if a job hit an internal error).
"""

import os
import sys
import time
import traceback

from freecad_micropattern.engine.errors import MicroPatternError

from .errors import EXIT_INTERNAL, EXIT_OK, EXIT_USAGE, internal_message, user_message
from .job_file import job_from_entry, load_job_file
from .jobs import check_paths, same_file
from .progress import Progress
from .run import run_job, summary_line


def add_batch_parser(sub, common):
    """The ``batch`` subcommand's parser, added to the subparsers ``sub``."""
    b = sub.add_parser(
        "batch", parents=[common], help="run a JSON job file (many parts, faces, settings)",
        description='Run JOB.json: {"defaults": {settings...}, "jobs": [{"input": "...", '
                    '"faces": "...", "out": "...", settings...}, ...], "report": '
                    '"combined.json"}. Relative paths resolve against the job file\'s folder. '
                    'A failing job is reported and the others still run (exit 2).')
    b.add_argument("job", nargs="+", metavar="JOB.json", help="job file(s)")
    b.set_defaults(func=cmd_batch)
    return b


def _combined_report_path(name, spec):
    """The combined report's path: the job file's "report", or ``<job file>_report.json``."""
    from freecad_micropattern.engine import writers

    report_path = spec.get("report")
    if report_path is None:
        report_path = os.path.splitext(name)[0] + "_report.json"
    elif not os.path.isabs(report_path):
        report_path = os.path.join(os.path.dirname(name), report_path)
    return writers.check_writable(report_path)


def _summary_path(name, spec, prepared, report_path):
    """The batch summary's path: the job file's "summary", else ``<job file>_summary.png``
    when a job draws a map, else None (checked: format, writable, no other output's)."""
    from freecad_micropattern.engine import writers
    from freecad_micropattern.engine.plot import plot_format

    path = spec.get("summary")
    if path is None:
        if not any(job is not None and job.plot for job in prepared):
            return None
        path = os.path.splitext(name)[0] + "_summary.png"
    elif not isinstance(path, str):
        raise MicroPatternError("job file %s: \"summary\" must be a path (.png, .svg, .pdf), "
                                "got %r" % (name, path))
    elif not os.path.isabs(path):
        path = os.path.join(os.path.dirname(name), path)
    for what, other in [("the job file", name), ("the combined report", report_path)] + [
            (w, p) for job in prepared if job is not None
            for w, p in _job_outputs(job) + [("the input", job.input)]]:
        if same_file(path, other):
            raise MicroPatternError("the batch summary %s would overwrite %s; set \"summary\" "
                                    "to another name" % (path, what))
    if not path.lower().endswith((".png", ".svg", ".pdf")):
        raise MicroPatternError("the batch summary %s must end in .png, .svg or .pdf; set "
                                "\"summary\" to such a name" % path)
    plot_format(path)
    return writers.check_writable(path)


def _write_summary(path, records, prepared, name):
    """The one-page summary: every job's figures and its map's thumbnail."""
    from freecad_micropattern.engine.plot_summary import write_summary

    rows = []
    for record, job in zip(records, prepared):
        detail = record.get("detail") or {}
        rows.append({"index": record["index"], "input": record.get("input"),
                     "status": record.get("status"), "error": record.get("error"),
                     "points": record.get("points"), "figures": detail.get("quality"),
                     "thumbnail": job.thumbnail if job is not None and job.thumbnail is not True
                     else None})
    return write_summary(path, rows, os.path.basename(name))


def _job_outputs(job):
    """``(what, path)`` of every file a prepared job writes."""
    from freecad_micropattern.engine import machining

    out = [("the CSV", job.out), ("the report", job.report), ("the map", job.plot)]
    if job.machine is not None:
        out += [("the G-code file", job.machine.gcode),
                ("the machine sidecar", machining.default_sidecar_path(job.out))]
    return [(what, path) for what, path in out if path is not None]


def _check_batch_paths(i, job, name, report_path, prepared):
    """Job ``i``'s outputs against the job file, the combined report, every job's input and
    the outputs of the jobs before it (after symlinks and ``..``)."""
    reads = [("the job file", name)] + [("the input of job %d" % k, other.input)
                                        for k, other in enumerate(prepared, 1) if other]
    check_paths(reads, _job_outputs(job))
    for what, path in _job_outputs(job):
        if same_file(path, report_path):
            raise MicroPatternError("job %d would write %s to %s, the combined report; give the "
                                    "job its own \"out\" (and \"report\")" % (i, what, path))
        for k, other in enumerate(prepared[:i - 1], 1):
            if other is not None and any(same_file(path, p) for _, p in _job_outputs(other)):
                raise MicroPatternError("job %d writes %s, which job %d also writes; give the "
                                        "job its own \"out\" (and \"report\")" % (i, path, k))


def _prepare_jobs(spec, base, report_path, name):
    """(records, jobs): one record dict per entry and its Job, None where it failed."""
    defaults = spec.get("defaults", {})
    records, prepared = [], []
    for i, entry in enumerate(spec["jobs"], 1):
        record = {"index": i, "input": entry.get("input") if isinstance(entry, dict) else entry}
        try:
            job = job_from_entry(entry, defaults, base, i)
            record.update({"input": job.input, "faces": job.faces, "csv": job.out,
                           "report": job.report})
        except MicroPatternError as exc:
            job = None
            record.update({"status": "failed", "error": user_message(exc)})
        records.append(record)
        prepared.append(job)
    for i, (record, job) in enumerate(zip(records, prepared), 1):
        if job is None:
            continue
        try:
            _check_batch_paths(i, job, name, report_path, prepared)
        except MicroPatternError as exc:
            record.update({"status": "failed", "error": user_message(exc)})
            prepared[i - 1] = None
    return records, prepared


def _run_one(record, job, progress, debug):
    """Run one prepared job, its outcome into ``record``; True when it hit an internal error."""
    start = time.perf_counter()
    internal = False
    try:
        rep = run_job(job, progress, command="batch")
    except MicroPatternError as exc:
        record.update({"status": "failed", "error": user_message(exc)})
    except Exception as exc:  # noqa: BLE001 - one job's bug must not stop the others
        internal = True
        record.update({"status": "failed", "error": internal_message(exc)})
        if debug:
            record["traceback"] = traceback.format_exc()
            traceback.print_exc()
    else:
        record.update({"status": "ok", "points": rep["counts"]["written"],
                       "excluded": rep["counts"]["excluded"],
                       "coverage": rep.get("coverage"), "detail": rep})
    record["seconds"] = time.perf_counter() - start
    return internal


def _run_jobs(records, prepared, progress, quiet, debug):
    """Run the prepared jobs in turn, a line each; True when one hit an internal error."""
    total = len(records)
    internal = False
    for i, (record, job) in enumerate(zip(records, prepared), 1):
        if job is None:
            print("job %d/%d failed: %s" % (i, total, record["error"]), file=sys.stderr)
            continue
        if progress.elapsed() > progress.threshold:
            progress.say("job %d/%d (%d%%) %s" % (i, total, 100 * (i - 1) // total,
                                                   os.path.basename(job.input)))
        job_progress = Progress("job %d/%d" % (i, total), quiet=quiet)
        internal = _run_one(record, job, job_progress, debug) or internal
        if record["status"] != "ok":        # errors on stderr, also with --quiet
            print("job %d/%d failed: %s" % (i, total, record["error"]), file=sys.stderr)
        elif not quiet:
            print("job %d/%d %s" % (i, total, summary_line(record["detail"])))
    return internal


def _combined_report(name, records, seconds):
    """The combined report of a job file: every job's record and the totals."""
    from freecad_micropattern.engine.report import tool_entry

    ok = [r for r in records if r.get("status") == "ok"]
    return {
        "tool": tool_entry("batch"),
        "job_file": name,
        "jobs": records,
        "totals": {"jobs": len(records), "ok": len(ok), "failed": len(records) - len(ok),
                   "points": sum(r["points"] for r in ok),
                   "excluded": sum(r["excluded"] for r in ok),
                   "seconds": seconds},
    }


def run_batch(job_file, quiet=False, debug=False):
    """Run every job of a job file; write the combined report.  Returns the exit code."""
    from freecad_micropattern.engine import writers

    name, spec = load_job_file(job_file)
    report_path = _combined_report_path(name, spec)
    progress = Progress("batch", quiet=quiet)
    if same_file(report_path, name):
        raise MicroPatternError("the combined report %s would overwrite the job file; set "
                                "\"report\" to another name" % report_path)
    records, prepared = _prepare_jobs(spec, os.path.dirname(name), report_path, name)
    summary = _summary_path(name, spec, prepared, report_path)
    for job in prepared:
        if job is not None and summary is not None:
            job.thumbnail = True
    t0 = time.perf_counter()
    internal = _run_jobs(records, prepared, progress, quiet, debug)
    combined = _combined_report(name, records, time.perf_counter() - t0)
    with writers.transaction():
        if summary is not None:
            combined["summary"] = _write_summary(summary, records, prepared, name)
        writers.write_json(report_path, combined)
    totals = combined["totals"]
    if not quiet:
        print("batch: %d of %d jobs ok, %d points -> %s"
              % (totals["ok"], totals["jobs"], totals["points"], report_path))
    if internal:
        return EXIT_INTERNAL
    return EXIT_USAGE if totals["failed"] else EXIT_OK


def cmd_batch(args):
    """Run ``batch`` on each job file; returns the highest exit code."""
    codes = [run_batch(path, quiet=args.quiet, debug=args.debug) for path in args.job]
    return max(codes)

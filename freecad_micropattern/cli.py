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
"""

import argparse
import contextlib
import json
import os
import sys
import threading
import time
import traceback
import typing

from freecad_micropattern._version import __version__

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2

MESH_EXTENSIONS = (".stl", ".wrl", ".vrml", ".wrz")
CAD_EXTENSIONS = (".step", ".stp", ".iges", ".igs", ".brep", ".brp", ".fcstd")

#: Job keys that are not settings.
JOB_KEYS = ("input", "faces", "out", "report", "header", "signs", "offset",
            "machine", "order", "tolerance", "extended", "gcode", "gcode_options")

_LENGTH_UNITS = {"mm": 1.0, "um": 1e-3, "µm": 1e-3, "μm": 1e-3, "cm": 10.0, "m": 1000.0}
_ANGLE_UNITS = {"deg": 1.0, "°": 1.0}


# ---------------------------------------------------------------- errors

def _errors():
    """The error types that mean "bad input" (exit 2), imported lazily."""
    from freecad_micropattern.engine.errors import MicroPatternError
    return (MicroPatternError,)


def _fail(message):
    from freecad_micropattern.engine.errors import MicroPatternError
    return MicroPatternError(message)


# ---------------------------------------------------------------- argument types

def quantity(unit):
    """argparse type: a number, optionally with a unit ("0.35", "350um", "55deg")."""
    table = _LENGTH_UNITS if unit == "mm" else _ANGLE_UNITS if unit == "deg" else {}

    def parse(text):
        raw = text.strip()
        for suffix in sorted(table, key=len, reverse=True):
            if raw.lower().endswith(suffix.lower()) and len(raw) > len(suffix):
                try:
                    return float(raw[:-len(suffix)].strip()) * table[suffix]
                except ValueError:
                    break
        try:
            return float(raw)
        except ValueError:
            example = {"mm": "0.35 or 350um", "deg": "55"}.get(unit, "1.5")
            raise argparse.ArgumentTypeError(
                "expected a number%s (e.g. %s), got %r"
                % (" in " + unit if unit else "", example, text)) from None

    parse.__name__ = "number in %s" % unit if unit else "number"
    return parse


def triple(kind):
    """argparse type: three comma-separated numbers."""

    def parse(text):
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != 3:
            raise argparse.ArgumentTypeError("expected three numbers %s, got %r" % (kind, text))
        return values

    parse.__name__ = "three numbers"
    return parse


def _field_kind(f):
    t = f.type
    if t is bool:
        return bool
    if t is int:
        return int
    if t is float or float in typing.get_args(t):
        return float
    return str


def add_settings_arguments(parser):
    """Add one option per :class:`Settings` field (from its metadata).

    Options that are not given are absent from the namespace (SUPPRESS), so
    Settings' own defaults apply.  Returns the list of field names added.
    """
    from freecad_micropattern.engine.settings import FIELDS
    import dataclasses

    group = parser.add_argument_group("pattern settings")
    names = []
    for name, f in FIELDS.items():
        meta = f.metadata or {}
        flag = meta.get("cli") or "--" + name.replace("_", "-")
        unit = meta.get("unit")
        text = meta.get("help") or name
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        kwargs = {"dest": name, "default": argparse.SUPPRESS}
        kind = _field_kind(f)
        if kind is bool:
            kwargs["action"] = "store_true"
        else:
            if kind is float:
                kwargs["type"] = quantity(unit)
            elif kind is int:
                kwargs["type"] = int
            if meta.get("choices"):
                kwargs["choices"] = list(meta["choices"])
                kwargs["metavar"] = "{%s}" % ",".join(meta["choices"])
            else:
                kwargs["metavar"] = {"mm": "MM", "deg": "DEG"}.get(unit, "N" if kind is int else
                                                                   "VALUE")
        if unit:
            text += " [%s]" % unit
        if name == "direction" or name == "cut_direction":
            text += "; write --%s=-1,0,0 for a value starting with '-'" % name.replace("_", "-")
        if required:
            kwargs["required"] = True
            text += " (required)"
        elif kind is not bool and "default" not in text:
            default = f.default
            text += " (default: %s)" % ("none" if default is None else default)
        kwargs["help"] = text.replace("%", "%%")
        group.add_argument(flag, **kwargs)
        names.append(name)
    return names


# ---------------------------------------------------------------- progress

class Progress:
    """Stage lines on stderr for runs longer than ``threshold`` seconds.

    ``with progress.stage("slicing"):`` prints "pattern: slicing" once the run
    has taken longer than the threshold (at stage start, or from a timer
    while a long stage runs), and "pattern: slicing done in 3.2 s" after a
    stage that took longer than the threshold.  Silent when ``quiet``.
    """

    def __init__(self, label="pattern", quiet=False, threshold=1.0, stream=None, tick=10.0):
        self.label = label
        self.quiet = quiet
        self.threshold = threshold
        self.tick = tick
        self.stream = stream
        self.t0 = time.perf_counter()
        self._lock = threading.Lock()

    def elapsed(self):
        return time.perf_counter() - self.t0

    def percent(self, stage, fraction):
        """Report ``stage`` at ``fraction`` (0-1) of the work, once past the threshold.

        Repeats of the same stage are printed only when the percentage moved
        by 10 points, so a long run gives a few lines, not hundreds.
        """
        pct = int(round(100 * fraction))
        last = getattr(self, "_last_percent", None)
        if last is not None and last[0] == stage and pct - last[1] < 10:
            return
        if self.elapsed() > self.threshold:
            self._last_percent = (stage, pct)
            self.say("%s %d%%" % (stage, pct))

    def say(self, text):
        if self.quiet:
            return
        stream = self.stream or sys.stderr
        with self._lock:
            stream.write("[%6.1f s] %s: %s\n" % (self.elapsed(), self.label, text))
            stream.flush()

    @contextlib.contextmanager
    def stage(self, name):
        start = time.perf_counter()
        announced = [False]
        if self.elapsed() > self.threshold:
            self.say(name)
            announced[0] = True
        done = threading.Event()

        def watch():
            wait = max(0.0, self.threshold - self.elapsed()) if not announced[0] else self.tick
            while not done.wait(wait):
                if not announced[0]:
                    self.say(name)
                    announced[0] = True
                else:
                    self.say("%s ... %.0f s" % (name, time.perf_counter() - start))
                wait = self.tick

        watcher = None
        if not self.quiet:
            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
        try:
            yield
        finally:
            done.set()
            if watcher is not None:
                watcher.join()
            took = time.perf_counter() - start
            if announced[0] and took > self.threshold:
                self.say("%s done in %.1f s" % (name, took))


# ---------------------------------------------------------------- jobs

class Job:
    """One validated pattern run: input, faces, outputs, settings, machine."""

    def __init__(self, input, settings, faces="all", out=None, report=None, header=True,
                 signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0), machine=None):
        self.input = input
        self.settings = settings
        self.faces = faces
        self.out = out
        self.report = report
        self.header = header
        self.signs = signs
        self.offset = offset
        #: engine.machining.MachineJob (profile, order, G-code...) or None: thesis CSV only
        self.machine = machine


def default_outputs(input_path, out=None, report=None):
    """The thesis' names: ``<stem>_Results.csv`` beside the input, the report
    beside the CSV with the same stem and ``.json``."""
    if out is None:
        stem = os.path.splitext(os.path.basename(input_path))[0]
        out = os.path.join(os.path.dirname(input_path), stem + "_Results.csv")
    if report is None:
        base = out[:-4] if out.lower().endswith(".csv") else out
        report = base + ".json"
    return os.path.abspath(out), os.path.abspath(report)


def check_input(path):
    """Absolute path of an existing regular input file, or MicroPatternError."""
    name = os.path.abspath(path)
    if not os.path.exists(name):
        raise _fail("input file not found: %s" % name)
    if os.path.isdir(name):
        raise _fail("input %s is a folder, not a file" % name)
    if not os.access(name, os.R_OK):
        raise _fail("input file %s is not readable" % name)
    return name


def make_settings(values):
    """Settings from a dict of field values (``max-a`` and ``max_a`` both accepted)."""
    from freecad_micropattern.engine.settings import Settings

    return Settings.from_mapping(values)


def _check_outputs(input_path, out, report, what):
    """Refuse outputs that overwrite the input or each other, or cannot be written."""
    from freecad_micropattern.engine.writers import check_writable

    for target in (out, report):
        if os.path.exists(target) and os.path.samefile(target, input_path):
            raise _fail("the output %s would overwrite the input file" % target)
    if out == report:
        raise _fail("%s and the report cannot both be %s" % (what, out))
    check_writable(out)
    check_writable(report)


def prepare_job(input, settings_values, faces="all", out=None, report=None, header=True,
                signs=(1, 1, 1), offset=(0, 0, 0), machine_options=None):
    """Validate everything that can be checked before the heavy work.

    machine_options: dict of :func:`engine.machining.machine_job` arguments (machine,
    order, tolerance, extended, gcode, gcode_options) or None.
    Raises MicroPatternError (or SettingsError) with the first problem.
    """
    from freecad_micropattern.engine import machine

    settings = make_settings(settings_values)
    input_path = check_input(input)
    out_path, report_path = default_outputs(input_path, out, report)
    if not isinstance(faces, str) or not faces.strip():
        raise _fail("faces must be a text such as 'all' or 'Face1,Face3', got %r" % (faces,))
    _check_outputs(input_path, out_path, report_path, "the CSV")
    signs = tuple(machine.check_signs(signs).tolist())
    offset = tuple(machine.check_offset(offset).tolist())
    mjob = None
    if machine_options:
        from freecad_micropattern.engine import machining

        mjob = machining.machine_job(signs=signs, offset=offset, **machine_options)
        if mjob is not None and mjob.gcode in (out_path, report_path, input_path):
            raise _fail("the G-code file %s would overwrite another file of this run"
                        % mjob.gcode)
    return Job(input_path, settings, faces.strip(), out_path, report_path, bool(header),
               signs, offset, mjob)


# ---------------------------------------------------------------- running a job

class Outcome:
    """What a pattern run produced, whichever layer made it."""

    def __init__(self, points, normals, face_ids=None, face_labels=None, row=None, chain=None,
                 quality=None, timings=None, tessellation=None, info=None, settings=None,
                 direction=None, area=None, bounds=None, pipeline="engine"):
        self.points = points
        self.normals = normals
        self.face_ids = face_ids
        self.face_labels = face_labels
        self.row = row
        self.chain = chain
        self.quality = quality or {}
        self.timings = timings or {}
        self.tessellation = tessellation or {}
        self.info = info or {}
        self.settings = settings
        self.direction = direction
        self.area = area
        self.bounds = bounds
        self.pipeline = pipeline


def _load_cad_layer():
    """The CAD layer module, or (None, reason).

    The layer is missing (ImportError), or present without FreeCAD (its
    import then raises MicroPatternError with install advice).
    """
    from freecad_micropattern.engine.errors import MicroPatternError

    try:
        from freecad_micropattern import cad
        cad.pattern_file, cad.describe_file     # resolves the lazy names: imports FreeCAD
    except (ImportError, AttributeError, MicroPatternError) as exc:
        return None, exc
    return cad, None


def _is_cad(path):
    return os.path.splitext(path)[1].lower() in CAD_EXTENSIONS


def _is_mesh(path):
    return os.path.splitext(path)[1].lower() in MESH_EXTENSIONS


def _cad_unavailable(path, reason):
    ext = os.path.splitext(path)[1].lower().lstrip(".").upper() or "this"
    return _fail("cannot read %s: %s files need the CAD layer (freecad_micropattern.cad with "
                 "FreeCAD), which is not available here (%s); convert the part to STL or "
                 "VRML, or run with FreeCAD installed" % (path, ext, reason))


def _bounds_of(obj):
    """[[xmin, ymin, zmin], [xmax, ymax, zmax]] of the surface a result lies on, or None."""
    for attr in ("topology", "mesh", "engine"):
        inner = getattr(obj, attr, None)
        if inner is None:
            continue
        inner = getattr(inner, "topology", None) or inner      # engine PatternResult
        mesh = getattr(inner, "mesh", inner)
        if hasattr(mesh, "bounds"):
            try:
                return [list(map(float, row)) for row in mesh.bounds()]
            except Exception:  # noqa: BLE001 - only a message depends on it
                pass
    return None


def _outcome(result, job, pipeline, extra_timings=None, tessellation=None, bounds=None):
    """An :class:`Outcome` from an engine PatternResult or a CAD layer result."""
    import numpy as np

    quality = dict(getattr(result, "quality", None) or {})
    tess = dict(tessellation or getattr(result, "tessellation", None) or {})
    area = quality.get("area_mm2")
    if area is None:
        area = tess.get("area_mm2", tess.get("area"))
    timings = dict(extra_timings or {})
    timings.update(getattr(result, "timings", None) or {})
    direction = getattr(result, "direction", None)
    if direction is None:
        direction = getattr(getattr(result, "engine", None), "direction", None)
    info = dict(getattr(result, "info", None) or {})
    return Outcome(np.asarray(result.points, float).reshape(-1, 3),
                   np.asarray(result.normals, float).reshape(-1, 3),
                   getattr(result, "face_ids", None), getattr(result, "face_labels", None),
                   getattr(result, "row", None), getattr(result, "chain", None),
                   quality, timings, tess, info,
                   getattr(result, "settings", None) or job.settings,
                   None if direction is None else np.asarray(direction, float).tolist(),
                   area, bounds or _bounds_of(result) or tess.get("bounds"), pipeline)


def _check_size(job, bounds):
    """Fail fast when the pitch exceeds the whole surface's bounding-box diagonal."""
    import numpy as np

    lo, hi = np.asarray(bounds, float)
    across = float(np.linalg.norm(hi - lo))
    if job.settings.pitch >= across:
        raise _fail("pitch %g mm is larger than the surface (%.4g mm across): no points were "
                    "placed" % (job.settings.pitch, across))


def _pattern_mesh_file(job, progress, cad):
    from freecad_micropattern.engine import pattern, read_mesh
    from freecad_micropattern.engine.errors import MeshReadError

    if job.faces.lower() not in ("all", "*"):
        raise _fail("%s: a mesh file has no faces to select; it is patterned as a whole "
                    "(leave --faces at all, got %r)" % (job.input, job.faces))
    t = time.perf_counter()
    with progress.stage("reading %s" % os.path.basename(job.input)):
        try:
            mesh = read_mesh(job.input)
        except MeshReadError as exc:
            if _is_mesh(job.input):
                raise
            raise _fail("%s; CAD files are read by their extension: .step/.stp, .iges/.igs, "
                        ".brep/.brp, .FCStd" % exc) from exc
    timings = {"read": time.perf_counter() - t}
    bounds = [list(map(float, r)) for r in mesh.bounds()]
    _check_size(job, bounds)
    with progress.stage("patterning %d triangles" % mesh.n_triangles):
        if cad is not None and hasattr(cad, "pattern_mesh"):
            result = cad.pattern_mesh(mesh, job.settings, source=job.input,
                                          progress=progress.percent)
            pipeline = "cad"
        else:
            result = pattern(mesh, job.settings)
            pipeline = "engine"
    tess = None
    if pipeline == "engine":
        tess = {"source": "mesh file", "triangles": int(result.topology.mesh.n_triangles),
                "vertices": int(result.topology.mesh.n_vertices)}
    outcome = _outcome(result, job, pipeline, timings, tess, bounds)
    if pipeline == "engine" and outcome.area is None:
        outcome.area = float(result.topology.mesh.area())
    return outcome


def compute_pattern(job, progress):
    """Pattern ``job``: CAD files through the CAD layer, meshes read here first.

    Meshes are read by the engine (a fast size check before the heavy work)
    and patterned by the CAD layer's ``pattern_mesh`` when it is available,
    else by ``engine.pattern``.
    """
    cad, reason = _load_cad_layer()
    if not _is_cad(job.input):
        outcome = _pattern_mesh_file(job, progress, cad)
        if cad is None:
            outcome.info.setdefault("cad_layer", "not available: %s" % reason)
        return outcome
    if cad is None:
        raise _cad_unavailable(job.input, reason)
    t = time.perf_counter()
    with progress.stage("patterning %s" % os.path.basename(job.input)):
        result = cad.pattern_file(job.input, job.settings, faces=job.faces,
                                  progress=progress.percent)
    outcome = _outcome(result, job, "cad")
    outcome.timings.setdefault("read", outcome.timings.get("load", 0.0))
    outcome.timings["cad_total"] = time.perf_counter() - t
    return outcome


def _no_points_error(job, outcome):
    d = job.settings.pitch
    across = None
    if outcome.bounds:
        import numpy as np
        lo, hi = np.asarray(outcome.bounds, float)
        across = float(np.linalg.norm(hi - lo))
    if across is not None and d >= across:
        return _fail("pitch %g mm is larger than the surface (%.4g mm across): no points were "
                     "placed" % (d, across))
    size = " (%.4g mm across)" % across if across is not None else ""
    return _fail("no points were placed on %s%s with pitch %g mm, method %s, direction %s; "
                 "try another --direction or --method, or a smaller --pitch"
                 % (job.input, size, d, job.settings.method, job.settings.direction))


def _face_summary(outcome):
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


def run_job(job, progress, command="pattern"):
    """Pattern, solve the machine, write the CSV and the report.  Returns the report dict."""
    from freecad_micropattern.cad import export
    from freecad_micropattern.engine import writers

    t0 = time.perf_counter()
    outcome = compute_pattern(job, progress)
    n = len(outcome.points)
    if n == 0:
        raise _no_points_error(job, outcome)

    t = time.perf_counter()
    mjob = getattr(job, "machine", None)
    machine_report = None
    if mjob is None:
        with progress.stage("machine angles for %d points" % n):
            # Shared with the workbench (cad/export.py), so both write the same CSV.
            profile, solved = export.solve_machine(outcome.points, outcome.normals,
                                                   job.settings.max_a, job.signs, job.offset)
    else:
        # Machine profile, order, G-code (engine/machining.py) - writes the CSV too.
        from freecad_micropattern.engine import machining

        with progress.stage("machine %s, order %s, %d points"
                            % (mjob.profile.name, mjob.order, n)):
            plan, machine_report = machining.run(
                mjob, outcome.points, outcome.normals, outcome.row, job.settings.max_a,
                job.out, job.header, title=os.path.basename(job.input))
        solved = plan.solution
    timings = dict(outcome.timings)
    timings["machine"] = time.perf_counter() - t

    t = time.perf_counter()
    if mjob is None:
        with progress.stage("writing %s" % os.path.basename(job.out)):
            export.write_machine_csv(job.out, solved, header=job.header)
    timings["write_csv"] = time.perf_counter() - t
    timings["run_total"] = time.perf_counter() - t0

    n_excl = solved.n_excluded
    settings = outcome.settings or job.settings
    quality = outcome.quality
    report = {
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
        "faces_patterned": _face_summary(outcome),
        "excluded": export.excluded_report(solved),
        "info": outcome.info,
        "pipeline": outcome.pipeline,
        "machine": profile.convention() if machine_report is None else machine_report["machine"],
    }
    if machine_report is not None:
        report["order"] = machine_report["order"]
        report["outputs"]["sidecar"] = machine_report["sidecar"]
        if machine_report["gcode"]:
            report["outputs"]["gcode"] = machine_report["gcode"]["path"]
            report["gcode"] = machine_report["gcode"]
        report["timings"]["machine_detail"] = machine_report["timings"]
    if getattr(job, "plot", None):
        from freecad_micropattern.engine.plot import write_uniformity_plot

        with progress.stage("plotting %s" % os.path.basename(job.plot)):
            write_uniformity_plot(job.plot, outcome.points, settings.pitch,
                                  os.path.basename(job.input), quality)
        report["outputs"]["plot"] = job.plot
    with progress.stage("writing %s" % os.path.basename(job.report)):
        writers.write_json(job.report, report)
    if n_excl == n and not progress.quiet:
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


# ---------------------------------------------------------------- commands

def cmd_pattern(args):
    from freecad_micropattern.engine.settings import FIELDS

    values = {name: getattr(args, name) for name in FIELDS if hasattr(args, name)}
    job = prepare_job(args.input, values, faces=args.faces, out=args.out, report=args.report,
                      header=not args.no_header, signs=args.signs, offset=args.offset,
                      machine_options=machine_options_of(args))
    if getattr(args, "plot", None):
        from freecad_micropattern.engine.writers import check_writable

        job.plot = os.path.abspath(args.plot)
        check_writable(job.plot)
    progress = Progress("pattern", quiet=args.quiet)
    report = run_job(job, progress)
    if not args.quiet:
        print(summary_line(report))
    return EXIT_OK


def load_job_file(path):
    """The parsed job file (dict with "jobs"), or MicroPatternError."""
    name = check_input(path)
    try:
        with open(name, "r", encoding="utf-8") as handle:
            spec = json.load(handle)
    except UnicodeDecodeError:
        raise _fail("job file %s is not UTF-8 text" % name) from None
    except json.JSONDecodeError as exc:
        raise _fail("job file %s is not valid JSON: %s (line %d, column %d)"
                    % (name, exc.msg, exc.lineno, exc.colno)) from None
    if isinstance(spec, list):
        spec = {"jobs": spec}
    if not isinstance(spec, dict):
        raise _fail("job file %s must hold an object with a \"jobs\" list" % name)
    unknown = set(spec) - {"defaults", "jobs", "report", "comment", "description"}
    if unknown:
        raise _fail("job file %s: unknown key(s) %s; expected defaults, jobs, report"
                    % (name, ", ".join(sorted(unknown))))
    jobs = spec.get("jobs")
    if not isinstance(jobs, list) or not jobs:
        raise _fail("job file %s: \"jobs\" must be a non-empty list" % name)
    if not isinstance(spec.get("defaults", {}), dict):
        raise _fail("job file %s: \"defaults\" must be an object" % name)
    return name, spec


def _job_from_entry(entry, defaults, base, index):
    if isinstance(entry, str):
        entry = {"input": entry}
    if not isinstance(entry, dict):
        raise _fail("job %d must be an object with at least \"input\", got %r" % (index, entry))
    merged = dict(defaults)
    merged.update(entry)
    merged = {str(k).replace("-", "_"): v for k, v in merged.items()}
    for key in ("comment", "description", "name"):
        merged.pop(key, None)
    if "input" not in merged:
        raise _fail("job %d has no \"input\"" % index)

    def resolve(value, what):
        if value is None:
            return None
        if not isinstance(value, str):
            raise _fail("job %d: %s must be a path, got %r" % (index, what, value))
        value = os.path.expanduser(value)
        return value if os.path.isabs(value) else os.path.join(base, value)

    settings = {k: v for k, v in merged.items() if k not in JOB_KEYS}
    header = merged.get("header", True)
    if not isinstance(header, bool):
        raise _fail("job %d: header must be true or false, got %r" % (index, header))
    return prepare_job(resolve(merged["input"], "input"), settings,
                       faces=merged.get("faces", "all"),
                       out=resolve(merged.get("out"), "out"),
                       report=resolve(merged.get("report"), "report"),
                       header=header, signs=merged.get("signs", (1, 1, 1)),
                       offset=merged.get("offset", (0, 0, 0)),
                       machine_options={
                           "machine": resolve(merged["machine"], "machine")
                           if isinstance(merged.get("machine"), str)
                           and merged["machine"].lower().endswith((".json", ".toml"))
                           else merged.get("machine"),
                           "order": merged.get("order"), "tolerance": merged.get("tolerance"),
                           "extended": bool(merged.get("extended", False)),
                           "gcode": resolve(merged.get("gcode"), "gcode"),
                           "gcode_options": merged.get("gcode_options") or {}})


def run_batch(job_file, quiet=False, debug=False):
    """Run every job of a job file; write the combined report.  Returns the exit code."""
    from freecad_micropattern.engine import writers

    errors = _errors()
    name, spec = load_job_file(job_file)
    base = os.path.dirname(name)
    defaults = spec.get("defaults", {})
    report_path = spec.get("report")
    if report_path is None:
        report_path = os.path.splitext(name)[0] + "_report.json"
    elif not os.path.isabs(report_path):
        report_path = os.path.join(base, report_path)
    report_path = writers.check_writable(report_path)

    entries = spec["jobs"]
    total = len(entries)
    progress = Progress("batch", quiet=quiet)
    records, prepared, claimed = [], [], {}
    for i, entry in enumerate(entries, 1):
        record = {"index": i, "input": entry.get("input") if isinstance(entry, dict) else entry}
        try:
            job = _job_from_entry(entry, defaults, base, i)
            record.update({"input": job.input, "faces": job.faces, "csv": job.out,
                           "report": job.report})
            for path in (job.out, job.report):
                if path in claimed or path == report_path:
                    raise _fail("job %d writes %s, which %s also writes; give the job its own "
                                "\"out\" (and \"report\")"
                                % (i, path, "the combined report" if path == report_path
                                   else "job %d" % claimed[path]))
            claimed[job.out] = claimed[job.report] = i
        except errors as exc:
            job = None
            record.update({"status": "failed", "error": str(exc)})
        records.append(record)
        prepared.append(job)

    t0 = time.perf_counter()
    internal = False
    for i, (record, job) in enumerate(zip(records, prepared), 1):
        if job is None:
            if not quiet:
                print("job %d/%d failed: %s" % (i, total, record["error"]))
            continue
        if progress.elapsed() > progress.threshold:
            progress.say("job %d/%d (%d%%) %s" % (i, total, 100 * (i - 1) // total,
                                                   os.path.basename(job.input)))
        start = time.perf_counter()
        try:
            rep = run_job(job, Progress("job %d/%d" % (i, total), quiet=quiet), command="batch")
        except errors as exc:
            record.update({"status": "failed", "error": str(exc)})
        except Exception as exc:  # noqa: BLE001 - one job's bug must not stop the others
            internal = True
            record.update({"status": "failed",
                           "error": "internal error: %s: %s (please report)"
                                    % (type(exc).__name__, exc)})
            if debug:
                record["traceback"] = traceback.format_exc()
                traceback.print_exc()
        else:
            record.update({"status": "ok", "points": rep["counts"]["written"],
                           "excluded": rep["counts"]["excluded"],
                           "coverage": rep.get("coverage"), "detail": rep})
        record["seconds"] = time.perf_counter() - start
        if not quiet:
            if record["status"] == "ok":
                print("job %d/%d %s" % (i, total, summary_line(record["detail"])))
            else:
                print("job %d/%d failed: %s" % (i, total, record["error"]))

    ok = [r for r in records if r.get("status") == "ok"]
    failed = [r for r in records if r.get("status") != "ok"]
    combined = {
        "tool": {"name": "MicroPattern", "version": __version__, "command": "batch"},
        "job_file": name,
        "jobs": records,
        "totals": {"jobs": total, "ok": len(ok), "failed": len(failed),
                   "points": sum(r["points"] for r in ok),
                   "excluded": sum(r["excluded"] for r in ok),
                   "seconds": time.perf_counter() - t0},
    }
    writers.write_json(report_path, combined)
    if not quiet:
        print("batch: %d of %d jobs ok, %d points -> %s"
              % (len(ok), total, combined["totals"]["points"], report_path))
    if internal:
        return EXIT_INTERNAL
    return EXIT_USAGE if failed else EXIT_OK


def cmd_batch(args):
    codes = [run_batch(path, quiet=args.quiet, debug=args.debug) for path in args.job]
    return max(codes)


def describe_mesh(path):
    """Size, area, bounding box and topology of a mesh file (engine only)."""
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
    from freecad_micropattern.engine.writers import to_jsonable

    path = check_input(args.input)
    cad, reason = _load_cad_layer()
    if _is_cad(path):
        if cad is None:
            raise _cad_unavailable(path, reason)
        info = cad.describe_file(path)
    elif cad is not None and _is_mesh(path):
        info = cad.describe_file(path)
    else:
        info = describe_mesh(path)
    info = to_jsonable(info)
    if args.json:
        print(json.dumps(info, indent=2, ensure_ascii=False))
    else:
        print("\n".join(format_info(info)))
    return EXIT_OK


def cmd_texture(args):
    """``texture``: pattern the faces, put a feature at every point, write STEP and a report."""
    from freecad_micropattern.engine.settings import FIELDS

    values = {name: getattr(args, name) for name in FIELDS if hasattr(args, name)}
    if "pitch" not in values and "density" in values and "dimple_diameter" not in values:
        values["dimple_diameter"] = args.diameter       # D and density give the pitch
    settings = make_settings(values)
    input_path = check_input(args.input)
    if not _is_cad(input_path):
        raise _fail("%s: texture needs a CAD solid (.step/.stp, .iges/.igs, .brep/.brp, "
                    ".FCStd), not a mesh" % input_path)
    out = os.path.abspath(args.out)
    if not out.lower().endswith((".step", ".stp")):
        raise _fail("--out must name a .step or .stp file, got %s" % out)
    report = os.path.abspath(args.report) if args.report else os.path.splitext(out)[0] + ".json"
    _check_outputs(input_path, out, report, "the STEP file")
    cad, reason = _load_cad_layer()
    if cad is None:
        raise _cad_unavailable(input_path, reason)
    from freecad_micropattern.cad import texture

    progress = Progress("texture", quiet=args.quiet)
    shown = [-1]

    def tell(fraction, text):
        step = int(fraction * 10)
        if step != shown[0] and progress.elapsed() > progress.threshold:
            shown[0] = step
            progress.say("%3d%% %s" % (int(100 * fraction), text))

    with progress.stage("texturing %s" % os.path.basename(input_path)):
        rep = texture.texture_command(
            input_path, settings, args.feature, args.diameter, args.depth, out, report,
            faces=args.faces, fuse=args.fuse, skip_boundary=args.skip_boundary,
            drill_point=not args.flat_bottom, point_angle=args.point_angle,
            strategy=args.strategy, tile_size=args.tile_size, progress=tell, version=__version__)
    if not args.quiet:
        res = rep["result"]
        feats, vol = res["features"], res["volume"]
        for text in res.get("warnings", []):
            sys.stderr.write("warning: %s\n" % text)
        print("%s: %d features (%d direct, %d by Booleans, %d skipped), valid %s, %.6g mm³ %s "
              "(expected %.6g, error %.1e), %.1f s -> %s, %s"
              % (os.path.basename(input_path), feats["total"] - feats["skipped_boundary"],
                 feats["direct"], feats["boolean"], feats["skipped_boundary"], res["valid"],
                 vol["change"], "added" if args.fuse else "removed", vol["expected"],
                 vol["measured_relative_error"],
                 rep["timings"]["total"], out, report))
    return EXIT_OK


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
    t.add_argument("input", metavar="INPUT", help="the part: .step/.iges/.brep/.FCStd")
    t.add_argument("--faces", default="all", metavar="SPEC",
                   help="faces to texture: all, or e.g. Face1,Face3 (default: all)")
    add_settings_arguments(t)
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
    out = t.add_argument_group("output")
    out.add_argument("--out", required=True, metavar="TEXTURED.step", help="the textured solid")
    out.add_argument("--report", metavar="FILE.json",
                     help="JSON report (default: the STEP file's name with .json)")
    t.set_defaults(func=cmd_texture)
    return t


# ---------------------------------------------------------------- parser and main

#: G-code options of the pattern command: (flag, GcodeOptions field, argparse kwargs).
_GCODE_FLAGS = (
    ("--dialect", "dialect", {"choices": ["linuxcnc", "linuxcnc-tcp", "tcp"],
                              "help": "linuxcnc: pre-computed 3+2 with canned cycles (table "
                                      "machines); linuxcnc-tcp: TCP kinematics switched on with "
                                      "M68 E3 Q1; tcp: Fanuc-style G43.4 (default: linuxcnc)"}),
    ("--cycle", "cycle", {"choices": ["G81", "G82", "G83", "laser"],
                          "help": "drilling cycle, or laser shots with M64/M65 and a dwell "
                                  "(default: G81)"}),
    ("--drill-depth", "depth", {"type": quantity("mm"), "metavar": "MM",
                                "help": "depth below the surface [mm] (default: 0.05)"}),
    ("--clearance", "clearance", {"type": quantity("mm"), "metavar": "MM",
                                  "help": "R plane above the surface [mm] (default: 1)"}),
    ("--feed", "feed", {"type": float, "metavar": "MM/MIN",
                        "help": "drilling feed [mm/min] (default: the profile's)"}),
    ("--dwell", "dwell", {"type": float, "metavar": "S",
                          "help": "dwell at the bottom / laser shot [s] (default: 0.5 for G82, "
                                  "0.05 for laser, else 0)"}),
    ("--peck", "peck", {"type": quantity("mm"), "metavar": "MM",
                        "help": "G83 peck from the R plane [mm] (default: (clearance + depth)/3)"}),
    ("--tool", "tool", {"type": int, "metavar": "N", "help": "tool and offset number (default: 1)"}),
    ("--spindle", "spindle", {"type": float, "metavar": "RPM",
                              "help": "spindle speed, 0 for none (default: 10000)"}),
    ("--laser-output", "laser_output", {"type": int, "metavar": "N",
                                        "help": "digital output of the laser (default: 0)"}),
    ("--laser-mode", "laser_mode", {"choices": ["M64", "M62"],
                                    "help": "M64: immediate on/off around a dwell; M62: switched "
                                            "with the motion onto the hole (default: M64)"}),
)


def add_machine_arguments(parser, group):
    """--machine, --order, --tolerance, --extended, --gcode and the G-code options."""
    group.add_argument("--machine", metavar="PROFILE|FILE", default=None,
                       help="machine profile: a built-in (thesis, linuxcnc-xyzac-trt, "
                            "linuxcnc-xyzbc-trt, head-bc) or a .json/.toml file "
                            "(default: thesis)")
    group.add_argument("--order", choices=["none", "zigzag", "optimise"], default=None,
                       help="machining order of the rows: none (the pattern's order, as the "
                            "thesis), zigzag by rows, or optimise (shared rotary settings, "
                            "nearest neighbour + 2-opt on a time model) (default: optimise "
                            "with --gcode, else none)")
    group.add_argument("--tolerance", type=quantity("deg"), default=None, metavar="DEG",
                       help="normals within this angle share one rotary setting [deg] "
                            "(default: 0, equal settings only)")
    group.add_argument("--extended", action="store_true",
                       help="add CSV columns after the 11 thesis columns: order, point, "
                            "branch, ISO angles")
    gc = parser.add_argument_group("G-code (with --gcode)")
    gc.add_argument("--gcode", metavar="FILE.ngc", default=None,
                    help="write a program for the machine profile (mm, degrees)")
    for flag, dest, kwargs in _GCODE_FLAGS:
        gc.add_argument(flag, dest="gcode_" + dest, default=None, **kwargs)


def machine_options_of(args):
    """The machine options of parsed arguments (a dict for prepare_job)."""
    gopts = {dest: getattr(args, "gcode_" + dest) for _, dest, _ in _GCODE_FLAGS
             if getattr(args, "gcode_" + dest, None) is not None}
    gcode = getattr(args, "gcode", None)
    return {"machine": getattr(args, "machine", None), "order": getattr(args, "order", None),
            "tolerance": getattr(args, "tolerance", None),
            "extended": bool(getattr(args, "extended", False)),
            "gcode": os.path.abspath(gcode) if gcode else None, "gcode_options": gopts}


def build_parser():
    """The argparse parser of every subcommand."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true",
                        help="no progress on stderr and no summary on stdout")
    common.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error")

    parser = argparse.ArgumentParser(
        prog="python3 -m freecad_micropattern",
        description="MicroPattern: uniform micro-patterns of points on CAD faces and meshes, "
                    "with 5-axis machine translations and B/A angles (thesis kinematics).",
        epilog="Exit codes: 0 success, 2 bad arguments or input, 1 internal error. "
               "Units: mm and degrees.")
    parser.add_argument("--version", action="version", version="MicroPattern " + __version__)
    sub = parser.add_subparsers(dest="command", metavar="{pattern,texture,batch,info}")
    sub.required = True

    p = sub.add_parser(
        "pattern", parents=[common], help="pattern one file; write the machine CSV and a report",
        description="Place a uniform pattern on the faces of INPUT (STEP, IGES, BREP, FCStd, "
                    "STL, VRML) and write the 11-column machine CSV (machine_x, machine_y, "
                    "machine_z, b_deg, a_deg, x, y, z, nx, ny, nz) and a JSON report.")
    p.add_argument("input", metavar="INPUT", help="the part: .step/.iges/.brep/.FCStd or .stl/.wrl")
    p.add_argument("--faces", default="all", metavar="SPEC",
                   help="faces to pattern: all, or e.g. Face1,Face3 (CAD files) (default: all)")
    add_settings_arguments(p)
    out = p.add_argument_group("output")
    out.add_argument("--out", metavar="FILE.csv",
                     help="machine CSV (default: <input stem>_Results.csv beside the input)")
    out.add_argument("--report", metavar="FILE.json",
                     help="JSON report (default: the CSV's name with .json)")
    out.add_argument("--no-header", action="store_true",
                     help="write the thesis' bare CSV layout, without the column-name row")
    out.add_argument("--plot", metavar="FILE.png",
                     help="write a uniformity picture: points coloured by nearest-neighbour "
                          "spacing, and the spacing histogram")
    mach = p.add_argument_group("machine (default: thesis kinematics)")
    mach.add_argument("--signs", type=triple("of +1 or -1"), default=(1.0, 1.0, 1.0),
                      metavar="SX,SY,SZ",
                      help="machine axis directions against CAD, e.g. -1,-1,1 (default: 1,1,1)")
    mach.add_argument("--offset", type=triple("in mm"), default=(0.0, 0.0, 0.0),
                      metavar="X,Y,Z", help="added to the machine translations [mm] "
                                            "(default: 0,0,0)")
    add_machine_arguments(p, mach)
    p.set_defaults(func=cmd_pattern)
    add_texture_parser(sub, common)

    b = sub.add_parser(
        "batch", parents=[common], help="run a JSON job file (many parts, faces, settings)",
        description='Run JOB.json: {"defaults": {settings...}, "jobs": [{"input": "...", '
                    '"faces": "...", "out": "...", settings...}, ...], "report": '
                    '"combined.json"}. Relative paths resolve against the job file\'s folder. '
                    'A failing job is reported and the others still run (exit 2).')
    b.add_argument("job", nargs="+", metavar="JOB.json", help="job file(s)")
    b.set_defaults(func=cmd_batch)

    i = sub.add_parser("info", parents=[common],
                       help="faces with type, area, bounding box; mesh size for STL/VRML",
                       description="Describe INPUT: its faces (type, area, bounding box) or, "
                                   "for a mesh, its size, area and topology.")
    i.add_argument("input", metavar="INPUT")
    i.add_argument("--json", action="store_true", help="print JSON instead of text")
    i.set_defaults(func=cmd_info)
    return parser


#: Options whose value may start with '-' (a direction such as -1,0,0 or -x).
_SIGNED_OPTIONS = ("--direction", "--cut-direction", "--signs", "--offset")


def join_signed_values(argv):
    """``--direction -1,0,0`` -> ``--direction=-1,0,0`` (argparse would take -1,0,0 for an option)."""
    out = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if (arg in _SIGNED_OPTIONS and nxt is not None and nxt.startswith("-")
                and len(nxt) > 1 and (nxt[1].isdigit() or nxt[1] == "." or nxt[1:] in "xyz")):
            out.append(arg + "=" + nxt)
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def user_message(exc):
    """The text of a MicroPatternError in the command line's words.

    The engine and the CAD layer name settings as the API does (``pitch``,
    ``max_a``); when the error says which setting it is about, the option
    that sets it is added (``(option --pitch)``) unless the text names it.
    """
    text = str(exc)
    setting = getattr(exc, "setting", None)
    if setting:
        flag = "--" + str(setting).replace("_", "-")
        if flag not in text:
            text += " (option %s)" % flag
    return text


def main(argv=None):
    """Run the command line; returns the exit code (never raises, except SystemExit)."""
    parser = build_parser()
    argv = join_signed_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    debug = getattr(args, "debug", False)
    try:
        errors = _errors()
    except Exception as exc:  # noqa: BLE001 - the engine itself cannot be imported
        print("internal error: cannot import the engine: %s: %s (please report)"
              % (type(exc).__name__, exc), file=sys.stderr)
        if debug:
            traceback.print_exc()
        return EXIT_INTERNAL
    try:
        return args.func(args)
    except errors as exc:
        print("error: %s" % user_message(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - turn bugs into exit 1 with a clear line
        print("internal error: %s: %s (please report)" % (type(exc).__name__, exc),
              file=sys.stderr)
        if debug:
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

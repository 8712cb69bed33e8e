"""Job files of ``batch``: read one, and turn each of its entries into a checked Job.

A job file is ``{"defaults": {settings...}, "jobs": [{"input": "...",
"faces": "...", "out": "...", "plot": "map.png", settings...}, ...], "report":
"combined.json", "summary": "summary.png"}`` (or just the list of jobs); relative paths
resolve against its folder.  ``"plot": true`` draws a job's uniformity map beside its CSV
(``<csv stem>_map.png``); a one-page summary of every job (figures and a thumbnail of its map)
is written to ``"summary"``, by default ``<job file stem>_summary.png`` when a job draws a map.
"""

import json
import os

from freecad_micropattern.engine.errors import MicroPatternError

from .jobs import check_input, prepare_job

#: Job keys that are not settings.
JOB_KEYS = ("input", "faces", "out", "report", "header", "signs", "offset",
            "machine", "order", "tolerance", "extended", "gcode", "gcode_options", "plot")


def load_job_file(path):
    """(absolute path, the parsed job file: a dict with "jobs"), or MicroPatternError."""
    name = check_input(path)
    try:
        with open(name, "r", encoding="utf-8") as handle:
            spec = json.load(handle)
    except UnicodeDecodeError:
        raise MicroPatternError("job file %s is not UTF-8 text" % name) from None
    except json.JSONDecodeError as exc:
        raise MicroPatternError("job file %s is not valid JSON: %s (line %d, column %d)"
                                % (name, exc.msg, exc.lineno, exc.colno)) from None
    except RecursionError:
        raise MicroPatternError("job file %s nests its arrays or objects too deeply to be a job "
                                "file" % name) from None
    if isinstance(spec, list):
        spec = {"jobs": spec}
    if not isinstance(spec, dict):
        raise MicroPatternError("job file %s must hold an object with a \"jobs\" list" % name)
    unknown = set(spec) - {"defaults", "jobs", "report", "summary", "comment", "description"}
    if unknown:
        raise MicroPatternError("job file %s: unknown key(s) %s; expected defaults, jobs, "
                                "report, summary" % (name, ", ".join(sorted(unknown))))
    jobs = spec.get("jobs")
    if not isinstance(jobs, list) or not jobs:
        raise MicroPatternError("job file %s: \"jobs\" must be a non-empty list" % name)
    if not isinstance(spec.get("defaults", {}), dict):
        raise MicroPatternError("job file %s: \"defaults\" must be an object" % name)
    return name, spec


def _merged_entry(entry, defaults, index):
    """The defaults updated by one entry, keys with '_' (``max-a`` -> ``max_a``)."""
    if isinstance(entry, str):
        entry = {"input": entry}
    if not isinstance(entry, dict):
        raise MicroPatternError("job %d must be an object with at least \"input\", got %r"
                                % (index, entry))
    merged = dict(defaults)
    merged.update(entry)
    merged = {str(k).replace("-", "_"): v for k, v in merged.items()}
    for key in ("comment", "description", "name"):
        merged.pop(key, None)
    if "input" not in merged:
        raise MicroPatternError("job %d has no \"input\"" % index)
    return merged


def job_from_entry(entry, defaults, base, index):
    """The checked :class:`Job` of entry number ``index`` (from 1); paths relative to ``base``."""
    merged = _merged_entry(entry, defaults, index)

    def resolve(value, what):
        if value is None:
            return None
        if not isinstance(value, str):
            raise MicroPatternError("job %d: %s must be a path, got %r" % (index, what, value))
        value = os.path.expanduser(value)
        return value if os.path.isabs(value) else os.path.join(base, value)

    settings = {k: v for k, v in merged.items() if k not in JOB_KEYS}
    header = merged.get("header", True)
    if not isinstance(header, bool):
        raise MicroPatternError("job %d: header must be true or false, got %r" % (index, header))
    machine = merged.get("machine")
    if isinstance(machine, str) and machine.lower().endswith((".json", ".toml")):
        machine = resolve(machine, "machine")       # a profile file, not a built-in name
    plot = merged.get("plot")
    if not (plot is None or isinstance(plot, (bool, str))):
        raise MicroPatternError("job %d: plot must be a path (.png, .svg, .pdf) or true, got %r"
                                % (index, plot))
    if merged.get("input") is None:
        raise MicroPatternError("job %d: input must be the path of a mesh or CAD file, got null"
                                % index)
    return prepare_job(resolve(merged["input"], "input"), settings,
                       faces=merged.get("faces", "all"),
                       out=resolve(merged.get("out"), "out"),
                       report=resolve(merged.get("report"), "report"),
                       header=header, signs=merged.get("signs", (1, 1, 1)),
                       offset=merged.get("offset", (0, 0, 0)),
                       machine_options={
                           "machine": machine,
                           "order": merged.get("order"), "tolerance": merged.get("tolerance"),
                           "extended": bool(merged.get("extended", False)),
                           "gcode": resolve(merged.get("gcode"), "gcode"),
                           "gcode_options": merged.get("gcode_options") or {}},
                       plot=resolve(plot, "plot") if isinstance(plot, str) else plot)

"""One pattern run checked before the heavy work: its input, outputs, settings and machine."""

import os

from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.settings import Settings


class Job:
    """One validated pattern run: input, faces, outputs, settings, machine.

    ``signs`` and ``offset`` are 3-tuples (axis signs +-1, offset in mm);
    ``plot`` is the uniformity map to write (a path) or None; ``thumbnail``: set True to
    keep a small PNG of the map (bytes, in ``thumbnail`` after the run) for a batch summary.
    """

    def __init__(self, input, settings, faces="all", out=None, report=None, header=True,
                 signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0), machine=None, plot=None):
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
        self.plot = plot
        self.thumbnail = False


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
        raise MicroPatternError("input file not found: %s" % name)
    if os.path.isdir(name):
        raise MicroPatternError("input %s is a folder, not a file" % name)
    if not os.access(name, os.R_OK):
        raise MicroPatternError("input file %s is not readable" % name)
    return name


def make_settings(values):
    """Settings from a dict of field values (``max-a`` and ``max_a`` both accepted)."""
    return Settings.from_mapping(values)


def same_file(a, b):
    """True when the paths ``a`` and ``b`` name one file (after symlinks and ``..``; an
    existing pair compared by device and inode, so hard links count too)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:                     # one of them does not exist yet
        return False


def check_paths(inputs, outputs):
    """Refuse a run whose outputs collide with each other or with one of its inputs.

    inputs, outputs: lists of ``(what, path)`` (``"the CSV"``, ``"the machine profile"``);
    None paths are skipped.  Raises MicroPatternError naming both, before anything is
    computed, so no file is lost.
    """
    outputs = [(what, path) for what, path in outputs if path is not None]
    for i, (what, path) in enumerate(outputs):
        for other, earlier in outputs[:i]:
            if same_file(path, earlier):
                raise MicroPatternError("%s and %s would both be written to %s; give them "
                                        "different names" % (other, what, path))
        for source, given in inputs:
            if given is not None and same_file(path, given):
                raise MicroPatternError("%s %s would overwrite %s it reads; choose another "
                                        "name" % (what, path, source))


def check_outputs(input_path, out, report, what, reads=()):
    """Refuse outputs that overwrite the input (or the other files ``reads``, ``(what, path)``)
    or each other, or cannot be written."""
    from freecad_micropattern.engine.writers import check_writable

    check_paths([("the input file", input_path)] + list(reads),
                [(what, out), ("the report", report)])
    check_writable(out)
    check_writable(report)


def prepare_job(input, settings_values, faces="all", out=None, report=None, header=True,
                signs=(1, 1, 1), offset=(0, 0, 0), machine_options=None, plot=None,
                inputs=()):
    """Validate everything that can be checked before the heavy work.

    machine_options: dict of :func:`engine.machining.machine_job` arguments (machine,
    order, tolerance, extended, gcode, gcode_options) or None; plot: the uniformity map's
    path, True for ``<csv stem>_map.png`` beside the CSV, or None; inputs: more
    ``(what, path)`` the run reads (a batch's job file).
    Every output must differ from every other and from every file the run reads.
    Raises MicroPatternError (or SettingsError) with the first problem.
    """
    from freecad_micropattern.engine import machine

    settings = make_settings(settings_values)
    input_path = check_input(input)
    out_path, report_path = default_outputs(input_path, out, report)
    if not isinstance(faces, str) or not faces.strip():
        raise MicroPatternError("faces must be a text such as 'all' or 'Face1,Face3', got %r"
                                % (faces,))
    check_outputs(input_path, out_path, report_path, "the CSV")
    signs = tuple(machine.check_signs(signs).tolist())
    offset = tuple(machine.check_offset(offset).tolist())
    mjob = None
    if machine_options:
        from freecad_micropattern.engine import machining

        mjob = machining.machine_job(signs=signs, offset=offset, **machine_options)
    if plot is True:
        plot = (out_path[:-4] if out_path.lower().endswith(".csv") else out_path) + "_map.png"
    plot = os.path.abspath(plot) if plot else None
    _check_run_paths(input_path, out_path, report_path, mjob, machine_options, plot, inputs)
    return Job(input_path, settings, faces.strip(), out_path, report_path, bool(header),
               signs, offset, mjob, plot)


def _check_run_paths(input_path, out_path, report_path, mjob, machine_options, plot, inputs):
    """check_paths for every file a pattern run reads and writes."""
    from freecad_micropattern.engine import machining

    reads = [("the input file", input_path)] + list(inputs)
    machine = (machine_options or {}).get("machine")
    if isinstance(machine, str) and os.path.isfile(machine):
        reads.append(("the machine profile", machine))
    writes = [("the CSV", out_path), ("the report", report_path), ("the plot", plot)]
    if mjob is not None:
        writes += [("the G-code file", mjob.gcode),
                   ("the machine sidecar", machining.default_sidecar_path(out_path))]
    check_paths(reads, writes)
    if plot:
        from freecad_micropattern.engine.plot import plot_format
        from freecad_micropattern.engine.writers import check_writable

        plot_format(plot)
        check_writable(plot)

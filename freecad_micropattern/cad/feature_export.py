"""Exports of a MicroPattern feature: the machine CSV, its JSON report, a G-code program.

Written by the engine's machine output (:mod:`engine.machine_export`) and
report (:mod:`engine.report`), the same functions the command line calls,
so the workbench's files equal the command line's for the same settings.
"""

import os

from ..engine import machine_export
from ..engine.errors import MicroPatternError
from ..engine.report import pattern_report
from ..engine.writers import write_json
from .feature_properties import TYPE, machine_values, settings_values
from .gcode_properties import program_of


def _export_input(obj):
    """(points (N, 3), normals (N, 3), machine_values) of a pattern with points to export."""
    if getattr(getattr(obj, "Proxy", None), "Type", None) != TYPE:
        raise MicroPatternError("%s is not a MicroPattern feature" % getattr(obj, "Label", obj))
    if obj.Count == 0:
        raise MicroPatternError("%s has no points to export (%s)" % (obj.Label, obj.Status))
    points, normals, _ = obj.Proxy.arrays(obj)
    return points, normals, machine_values(obj)


def write_csv(obj, path, report=None):
    """Write the feature's machine CSV to ``path`` (the CLI's writer and machine rule).

    report: optional path of a JSON report beside it (:func:`report_of`).
    Returns the CSV path.
    """
    points, normals, m = _export_input(obj)
    out = machine_export.machine_output(points, normals, m["max_a"], m["signs"], m["offset"],
                                        m["profile"], obj.Proxy.rows(obj))
    written = out.write_csv(path, header=m["header"])
    if report is not None:
        write_json(report, report_of(obj, out, written, report))
    return written


def report_of(obj, output, csv_path=None, report_path=None):
    """The JSON report of a feature's export: the command line's entries that a saved
    feature holds (settings, counts, quality, excluded points, machine), without timings.

    output: the :class:`engine.machine_export.MachineOutput` the CSV was written from.
    """
    m = machine_values(obj)
    doc = obj.Document
    quality = {"coverage": float(obj.Coverage), "within5": float(obj.Within5),
               "crowded": float(obj.Crowded), "holes": float(obj.Holes),
               "deviation_max": float(obj.DeviationMax),
               "normal_error_max_deg": float(obj.NormalErrorMax)}
    outputs = {"csv": csv_path, "report": report_path, "header": m["header"]}
    return pattern_report("workbench export", doc.FileName or doc.Name, obj.FaceSpec, outputs,
                          settings_values(obj), int(obj.Count), output.solution,
                          output.machine, float(obj.Area), quality,
                          getattr(obj, "DirectionUsed", None),
                          object=obj.Label, pitch_used_mm=float(obj.PitchUsed),
                          deflection_used_mm=float(obj.DeflectionUsed), status=obj.Status)


def write_gcode(obj, path, title=None, program=None):
    """Write a G-code program of the feature: the command line's ``--machine P --gcode``
    with the feature's G-code properties as its G-code options (or ``program``: a dict
    of ``order``, ``tolerance``, ``gcode_options``; see :mod:`.gcode_properties`)."""
    points, normals, m = _export_input(obj)
    if title is None:
        title = os.path.basename(obj.Document.FileName) if obj.Document.FileName else obj.Label
    if program is None:
        program = program_of(obj)
    return machine_export.write_gcode(path, points, normals, m["max_a"], m["signs"],
                                      m["offset"], m["profile"], obj.Proxy.rows(obj), title,
                                      **program)

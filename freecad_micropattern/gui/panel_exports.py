"""The Create panel's own exports: the shown preview's machine CSV, G-code and map.

A mixin of :class:`task_panel.MicroPatternTaskPanel`: it reads the panel's
``current_preview()``, ``last_error``, ``obj``, ``machine_values()`` and
``gcode`` box; the files are written by :mod:`.exporting`, the same writers
as the feature's and the command line's.
"""

from ..engine.errors import MicroPatternError
from . import exporting
from .fields import humane


class PanelExports:
    """Export CSV…, Export G-code… and Save map… of the task panel."""

    def _export_job(self, title):
        """(job, label) of the preview to export, or (None, label) after showing why not."""
        job = self.current_preview()
        if job is None:
            exporting.show_error(title, self.last_error or
                                 "no preview to export yet: pick faces and wait for the preview")
        return job, self.obj.Label if self.obj else "pattern"

    def export_csv(self, path=None):
        job, label = self._export_job("Export machine CSV")
        if job is None:
            return None
        header = self.machine_values()["header"]
        return exporting.export_output_csv(job.solved, header, path, label)

    def export_map(self, path=None):
        job, label = self._export_job("Save uniformity map")
        if job is None:
            return None
        return exporting.export_map(job.result, path, label)

    def export_gcode(self, path=None):
        """The preview's program with the G-code box's options (refused, with a message,
        when the box holds what the command line would refuse)."""
        try:
            program = self.gcode.program()
        except MicroPatternError as exc:
            exporting.show_error("Export G-code", "the G-code settings: %s" % humane(str(exc)))
            return None
        job, label = self._export_job("Export G-code")
        if job is None:
            return None
        return exporting.export_gcode(None, path, job=job, label=label, program=program)

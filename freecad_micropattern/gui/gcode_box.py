"""The Create panel's G-code box: how Export G-code drills.

One field per :data:`cad.gcode_properties.GCODE_PROPERTIES` entry (the
command line's ``--order``, ``--tolerance`` and G-code options), made by
:func:`fields.make_field` like the settings' fields; every edit is checked
as the command line checks it and what it would refuse is said under the
box at once.  OK stores the values in the feature's G-code properties.
"""

from PySide import QtGui

from ..cad import gcode_properties as gcode_props
from ..engine.errors import MicroPatternError
from .fields import field_label, humane, make_field
from .panel_base import narrow_form, task_box


class GcodeBox:
    """The box (``widget``), its fields (``fields``: field name -> Field) and the label
    that says what is wrong (``status``).  ``profile()`` gives the machine profile the
    program is checked against (the 3+2 dialect cannot drive a head machine)."""

    def __init__(self, profile):
        self.profile = profile
        self.fields = {}
        self.widget = task_box("G-code", "MicroPattern_ExportGCode.svg")
        layout = QtGui.QVBoxLayout(self.widget)
        form = narrow_form()
        for p in gcode_props.GCODE_PROPERTIES:
            f = make_field(p, self.check)
            form.addRow(field_label(p.field), f.widget)
            self.fields[p.field] = f
        layout.addLayout(form)
        self.status = QtGui.QLabel("")
        self.status.setObjectName("gcode_status")
        self.status.setWordWrap(True)
        self.status.setStyleSheet("color: #c0392b;")
        layout.addWidget(self.status)

    def load(self, obj=None):
        """Show the G-code properties of the feature ``obj`` (None: the command line's
        defaults); an option left off shows what the program uses instead."""
        values = gcode_props.field_values(obj) if obj is not None else {
            p.field: p.default for p in gcode_props.GCODE_PROPERTIES}
        for name, field in self.fields.items():
            value = values.get(name)
            field.set_value(value)
            if value is None and name == "gcode_peck":          # (clearance + depth) / 3
                depth = values.get("gcode_depth") or 0.0
                field.write(((values.get("gcode_clearance") or 0.0) + depth) / 3.0)
                field.set_value(None)
        self.check()

    def values(self):
        """``{field: value}`` of the box (None: an option left to its default)."""
        return {name: field.value() for name, field in self.fields.items()}

    def program(self):
        """The box's program dict, checked with the machine profile as the command line
        checks it (MicroPatternError naming the option)."""
        program = gcode_props.program_of_fields(self.values())
        gcode_props.check_program(program, self.profile())
        return program

    def check(self):
        """Say at once what the command line would refuse; True when nothing."""
        try:
            self.program()
        except MicroPatternError as exc:
            self.status.setText(humane(str(exc)))
            return False
        self.status.setText("")
        return True

"""The MicroPattern feature's G-code properties: how its program drills (the "G-code" group).

One property per option of the command line's G-code flags (``--dialect``,
``--cycle``, ``--drill-depth`` ...) plus the program's ``--order`` and
``--tolerance``; an option whose default depends on others (feed, dwell,
peck) has a ``Use...`` Bool beside it.  They only change the G-code
program, so they are added as outputs: editing one does not recompute the
pattern.  :func:`program_of` gives the dict the engine's
:func:`engine.machine_export.write_gcode` takes, checked as the command line
checks it.  Property names are stored in ``.FCStd`` files: never rename them.
"""

import dataclasses

from ..engine import gcode, machining, ordering
from .feature_properties import SettingProperty, quantity_value, show_used_values
from .freecad_env import QT_TRANSLATE_NOOP

GCODE_GROUP = "G-code"

#: Property status bit of addProperty: an output, setting it does not touch the object.
_OUTPUT = 8


@dataclasses.dataclass(frozen=True)
class GcodeProperty(SettingProperty):
    """One G-code option on the feature: ``option`` is its name in the program dict
    (``order``, ``tolerance`` or a :class:`engine.gcode.GcodeOptions` field), ``default``
    the command line's default (None: derived from others, see ``use_name``),
    ``minimum`` / ``maximum`` / ``decimals`` what the panel's field allows and shows."""

    option: str = ""
    default: object = None
    minimum: float = 0.0
    maximum: float = 1.0e9
    decimals: int = 4

    def default_value(self):
        return self.default


def _entry(option, type_id, kind, unit=None, choices=(), default=None, optional=False,
           help_text=None, **limits):
    name = "Gcode" + "".join(part.capitalize() for part in option.split("_"))
    text = help_text or gcode.OPTION_HELP[option]
    return GcodeProperty("gcode_" + option, name, type_id, kind, unit, tuple(choices), text,
                         "Use" + name if optional else None, option=option, default=default,
                         **limits)


_DEFAULTS = gcode.GcodeOptions()

#: The G-code properties, in the panel's order.
GCODE_PROPERTIES = (
    _entry("order", "App::PropertyEnumeration", str, choices=ordering.ORDERS,
           default="optimise", help_text=gcode.ORDER_HELP + " (default: optimise)"),
    _entry("tolerance", "App::PropertyAngle", float, "deg", default=0.0, maximum=89.999,
           help_text=gcode.TOLERANCE_HELP),
    _entry("dialect", "App::PropertyEnumeration", str, choices=gcode.DIALECTS,
           default=_DEFAULTS.dialect),
    _entry("cycle", "App::PropertyEnumeration", str, choices=gcode.CYCLES,
           default=_DEFAULTS.cycle),
    _entry("depth", "App::PropertyLength", float, "mm", default=_DEFAULTS.depth),
    _entry("clearance", "App::PropertyLength", float, "mm", default=_DEFAULTS.clearance),
    _entry("feed", "App::PropertyFloat", float, "mm/min", optional=True, decimals=1),
    _entry("dwell", "App::PropertyFloat", float, "s", optional=True, decimals=3),
    _entry("peck", "App::PropertyLength", float, "mm", optional=True),
    _entry("tool", "App::PropertyInteger", int, default=_DEFAULTS.tool, maximum=99999),
    _entry("spindle", "App::PropertyFloat", float, "rpm", default=_DEFAULTS.spindle,
           decimals=0),
    _entry("laser_output", "App::PropertyInteger", int, default=_DEFAULTS.laser_output,
           maximum=63),
    _entry("laser_mode", "App::PropertyEnumeration", str, choices=gcode.LASER_MODES,
           default=_DEFAULTS.laser_mode),
)

#: What an option left off means (its Use tooltip, the panel's check box).
DEFAULT_TEXT = {"gcode_feed": "the machine profile's feed",
                "gcode_dwell": "0.5 s for G82, 0.05 s for laser, else none",
                "gcode_peck": "(clearance + depth) / 3"}


def add_gcode_properties(obj):
    """Add the G-code properties ``obj`` lacks, with the command line's defaults; their names."""
    added = []
    for p in GCODE_PROPERTIES:
        if p.use_name and p.use_name not in obj.PropertiesList:
            obj.addProperty("App::PropertyBool", p.use_name, GCODE_GROUP,
                            QT_TRANSLATE_NOOP("App::Property", "use %s (off: %s)")
                            % (p.name, DEFAULT_TEXT[p.field]), _OUTPUT)
            setattr(obj, p.use_name, False)
            added.append(p.use_name)
        if p.name in obj.PropertiesList:
            continue
        obj.addProperty(p.type_id, p.name, GCODE_GROUP, p.help, _OUTPUT)
        if p.choices:
            setattr(obj, p.name, list(p.choices))
        if p.default is not None:
            setattr(obj, p.name, p.default)
        added.append(p.name)
    show_used_values(obj, GCODE_PROPERTIES)
    return added


def _read(p, raw):
    return quantity_value(raw) if p.kind is float else p.kind(raw)


def field_values(obj):
    """``{field: value}`` of the feature's G-code properties (None: an option left off), as
    the panel's fields hold them; a feature without them gives the defaults."""
    values = {}
    for p in GCODE_PROPERTIES:
        if not hasattr(obj, p.name) or (p.use_name and not getattr(obj, p.use_name, False)):
            values[p.field] = p.default
        else:
            values[p.field] = _read(p, getattr(obj, p.name))
    return values


def program_of_fields(values):
    """The program dict (``order``, ``tolerance``, ``gcode_options``) of ``{field: value}``;
    options left at None are left out (the engine derives them)."""
    program = {"order": values.get("gcode_order") or "optimise",
               "tolerance": float(values.get("gcode_tolerance") or 0.0), "gcode_options": {}}
    for p in GCODE_PROPERTIES:
        if p.option in ("order", "tolerance"):
            continue
        value = values.get(p.field)
        if value is not None:
            program["gcode_options"][p.option] = value
    return program


#: The program of a feature whose G-code properties were never changed (or that has none): the
#: command line's defaults.
DEFAULT_PROGRAM = program_of_fields({p.field: p.default for p in GCODE_PROPERTIES})


def program_of(obj):
    """The program dict of a feature's G-code properties (see :func:`program_of_fields`)."""
    return program_of_fields(field_values(obj))


def check_program(program, profile=None):
    """Raise MicroPatternError (naming the option) for a program dict the command line would
    refuse with the machine ``profile``; returns the engine's checked machine job."""
    return machining.check_program(profile, program.get("order"), program.get("tolerance"),
                                   program.get("gcode_options"))


def apply_fields(obj, values):
    """Write ``{field: value}`` (None: an optional option off) into the G-code properties;
    only properties whose value differs are assigned."""
    add_gcode_properties(obj)
    for p in GCODE_PROPERTIES:
        if p.field not in values:
            continue
        value = values[p.field]
        if p.use_name:
            used = value is not None
            if bool(getattr(obj, p.use_name)) != used:
                setattr(obj, p.use_name, used)
            if not used:
                continue
        if value is None:
            continue
        if _read(p, getattr(obj, p.name)) != p.kind(value):
            setattr(obj, p.name, p.kind(value))

"""The MicroPattern feature's properties: settings <-> properties, machine and results.

Every :class:`engine.settings.Settings` field is one property made from
:data:`engine.settings.FIELDS` (:data:`SETTING_PROPERTIES`: name, FreeCAD
type, unit, help); an optional field has a ``Use...`` Bool beside it.  The
machine properties only change the CSV; the result properties are read-only
outputs written by a recompute.  Property names are stored in ``.FCStd``
files: never rename them.
"""

import dataclasses
import json
import typing

from ..engine.settings import FIELDS, Settings
from ..engine.errors import MicroPatternError, SettingsError
from ..engine import kinematics, machine_export
from .freecad_env import QT_TRANSLATE_NOOP, import_freecad
from .link_scope import make_global

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: The pattern proxy's type string (scripts test ``obj.Proxy.Type == "MicroPattern"``).
TYPE = "MicroPattern"

SETTINGS_GROUP = "Pattern"
#: The faces' link: Global, so that it may reach into a PartDesign Body (:mod:`.link_scope`).
FACES_TYPE = "App::PropertyLinkSubListGlobal"
MACHINE_GROUP = "Machine"
RESULTS_GROUP = "Results"

#: Property status bits of addProperty: read-only in the editor, and an output
#: (setting it does not touch the object, so results do not trigger recomputes).
_READ_ONLY, _OUTPUT = 1, 8

#: Setting names whose CamelCase would clash with a property FreeCAD or the
#: results already use (``Placement`` of every Part feature, ``Normals``).
RENAMES = {"placement": "PointPlacement", "normals": "NormalMode"}

_RESERVED = {"Placement", "Shape", "Label", "Label2", "Faces", "Points", "Normals", "Count",
             "Status", "Proxy", "Visibility", "ExpressionEngine"}


def _camel(name):
    return "".join(part[:1].upper() + part[1:] for part in name.split("_"))


def _value_type(f):
    """(python type, optional) of a settings field: float, int, bool or str."""
    t = f.type
    args = typing.get_args(t)
    optional = type(None) in args or f.default is None
    if t is bool:
        return bool, optional
    if t is int:
        return int, optional
    if t is float or (float in args and str not in args):
        return float, optional
    if t is str or str in args:
        return str, optional
    return object, optional


@dataclasses.dataclass(frozen=True)
class SettingProperty:
    """How one :class:`Settings` field is stored on the feature.

    field: the settings name (``max_a``); name: the property (``MaxA``);
    type_id: the FreeCAD property type; use_name: the Bool property that
    says whether an optional field is set (``UseMaxA``), or None.
    """

    field: str
    name: str
    type_id: str
    kind: type
    unit: str
    choices: tuple
    help: str
    use_name: str = None

    def default_value(self):
        f = FIELDS[self.field]
        if f.default is dataclasses.MISSING or f.default is None:
            return None
        return f.default


def _property_for(name, f):
    meta = f.metadata or {}
    kind, optional = _value_type(f)
    unit = meta.get("unit")
    choices = tuple(meta.get("choices") or ())
    prop = RENAMES.get(name, _camel(name))
    if prop in _RESERVED:
        prop += "Setting"
    if choices:
        type_id = "App::PropertyEnumeration"
    elif kind is bool:
        type_id = "App::PropertyBool"
    elif kind is int:
        type_id = "App::PropertyInteger"
    elif kind is float and unit == "mm":
        type_id = "App::PropertyLength"
    elif kind is float and unit == "deg":
        type_id = "App::PropertyAngle"
    elif kind is float:
        type_id = "App::PropertyFloat"
    else:
        type_id = "App::PropertyString"
    use = "Use" + prop if optional and f.default is None else None
    text = meta.get("help") or name
    if unit:
        text += " [%s]" % unit
    return SettingProperty(name, prop, type_id, kind, unit, choices, text, use)


#: One entry per settings field, in the order of :data:`FIELDS`.
SETTING_PROPERTIES = [_property_for(name, f) for name, f in FIELDS.items()]
BY_FIELD = {p.field: p for p in SETTING_PROPERTIES}

#: Result properties: name -> (type, doc).  All read-only outputs.
RESULT_PROPERTIES = (
    ("Points", "App::PropertyVectorList", QT_TRANSLATE_NOOP(
        "App::Property", "pattern points on the exact faces [mm]")),
    ("Normals", "App::PropertyVectorList", QT_TRANSLATE_NOOP(
        "App::Property", "unit normal at each point")),
    ("Count", "App::PropertyInteger", QT_TRANSLATE_NOOP(
        "App::Property", "number of points")),
    ("CoveragePercent", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "points × cell area / area (cell d², hex √3/2·d²): points obtained "
                         "against an ideal lattice of the layout, about 100 when perfect, in "
                         "either layout [%]")),
    ("Within5Percent", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "share of points whose nearest neighbour is within ±5 % of d [%]")),
    ("CrowdedPercent", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "share of points whose nearest neighbour is closer than 0.9 d [%]")),
    ("HolesPercent", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "share of the interior farther than 0.8 d from every point [%]")),
    # the same four as fractions 0-1, as the JSON report has them (hidden: for scripts)
    ("Coverage", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "CoveragePercent / 100")),
    ("Within5", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "Within5Percent / 100")),
    ("Crowded", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "CrowdedPercent / 100")),
    ("Holes", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "HolesPercent / 100")),
    ("Unreachable", "App::PropertyInteger", QT_TRANSLATE_NOOP(
        "App::Property", "points whose A angle exceeds the maximum A")),
    ("UnreachableIndices", "App::PropertyIntegerList", QT_TRANSLATE_NOOP(
        "App::Property", "indices of the unreachable points")),
    ("Rows", "App::PropertyIntegerList", QT_TRANSLATE_NOOP(
        "App::Property", "slicing row of each point (machining order by rows)")),
    ("Spacing", "App::PropertyFloatList", QT_TRANSLATE_NOOP(
        "App::Property", "nearest-neighbour distance of each point / pitch, along the "
                         "surface across sharp edges (0: a lone point); the view's Color By "
                         "Spacing draws it")),
    ("HoleSamples", "App::PropertyVectorList", QT_TRANSLATE_NOOP(
        "App::Property", "surface samples farther than 0.8 pitch from every point (what Holes "
                         "counts; at most 20 000, every hole region kept) [mm]")),
    ("WorstRegion", "App::PropertyString", QT_TRANSLATE_NOOP(
        "App::Property", "the largest hole region: face, area and box along the face")),
    ("DeviationMax", "App::PropertyLength", QT_TRANSLATE_NOOP(
        "App::Property", "largest distance of a point to the exact surface")),
    ("NormalErrorMax", "App::PropertyAngle", QT_TRANSLATE_NOOP(
        "App::Property", "largest angle between a normal and the exact one")),
    ("Area", "App::PropertyArea", QT_TRANSLATE_NOOP(
        "App::Property", "total area of the faces")),
    ("PitchUsed", "App::PropertyLength", QT_TRANSLATE_NOOP(
        "App::Property", "pitch of the last run")),
    ("DirectionUsed", "App::PropertyVector", QT_TRANSLATE_NOOP(
        "App::Property", "slicing direction of the last run")),
    ("DeflectionUsed", "App::PropertyLength", QT_TRANSLATE_NOOP(
        "App::Property", "tessellation deflection of the last run")),
    ("ComputeTime", "App::PropertyFloat", QT_TRANSLATE_NOOP(
        "App::Property", "seconds the last run took")),
    ("FaceSpec", "App::PropertyString", QT_TRANSLATE_NOOP(
        "App::Property", "the faces as the command line's --faces")),
    ("Status", "App::PropertyString", QT_TRANSLATE_NOOP(
        "App::Property", "ok, or the error of the last recompute")),
)

#: What "Create datums" made of the pattern, to know when they no longer match it.
DATUM_GROUP = "Datums"
DATUM_PROPERTIES = (
    ("DatumNames", "App::PropertyStringList", QT_TRANSLATE_NOOP(
        "App::Property", "names of the datum objects Create datums made of this pattern")),
    ("DatumsDigest", "App::PropertyString", QT_TRANSLATE_NOOP(
        "App::Property", "fingerprint of the points the datums were made from")),
    ("DatumsStale", "App::PropertyBool", QT_TRANSLATE_NOOP(
        "App::Property", "true when the pattern changed after its datums were made: they "
                         "show the old points (make them again)")),
)

#: Machine properties (not pattern settings: they only change the CSV).
MACHINE_PROPERTIES = (
    ("MachineProfile", "App::PropertyEnumeration", QT_TRANSLATE_NOOP(
        "App::Property", "machine kinematics profile")),
    ("MachineSigns", "App::PropertyVector", QT_TRANSLATE_NOOP(
        "App::Property", "machine axis directions against CAD, ±1 each")),
    ("MachineOffset", "App::PropertyVectorDistance", QT_TRANSLATE_NOOP(
        "App::Property", "added to the machine translations [mm]")),
    ("CsvHeader", "App::PropertyBool", QT_TRANSLATE_NOOP(
        "App::Property", "write the column-name row in the machine CSV")),
)


def quantity_value(value):
    """A property's value as a float (a Quantity's in its internal unit: mm, mm², deg)."""
    return float(value.Value) if hasattr(value, "Value") else float(value or 0.0)


def settings_values(obj):
    """Dict of settings field values read from the feature's properties."""
    values = {}
    for p in SETTING_PROPERTIES:
        if not hasattr(obj, p.name):
            continue
        if p.use_name and not getattr(obj, p.use_name, False):
            values[p.field] = None
            continue
        raw = getattr(obj, p.name)
        if p.kind is float:
            value = quantity_value(raw)
        elif p.kind is int:
            value = int(raw)
        elif p.kind is bool:
            value = bool(raw)
        elif p.kind is str:
            value = str(raw)
        else:
            value = json.loads(raw) if raw else None
        values[p.field] = value
    return values


def settings_from_object(obj):
    """:class:`Settings` of the feature (raises :class:`SettingsError` for bad values)."""
    return Settings(**settings_values(obj))


def _property_value(p, value):
    if value is None:
        return None
    if isinstance(value, tuple) and p.kind is str:
        return ",".join(repr(float(c)) for c in value)
    if p.kind is object:
        return json.dumps(value)
    return value


def _derivable(settings, field):
    """True when ``field`` may be left unset: the settings come out the same without it
    (a pitch that dimple_diameter and density give)."""
    try:
        return settings.replace(**{field: None}) == settings
    except (SettingsError, TypeError):
        return False


def apply_settings(obj, settings):
    """Write a :class:`Settings` into the feature's properties.

    Only properties whose value differs are assigned, so an unchanged
    setting does not touch the object.  An optional field whose value the
    others imply (the pitch from dimple_diameter and density) is left unset.
    """
    values = settings.as_dict()
    for p in SETTING_PROPERTIES:
        if p.field not in values:
            continue
        value = values[p.field]
        if isinstance(value, list):
            value = tuple(value)
        if p.use_name:
            used = value is not None and not _derivable(settings, p.field)
            if bool(getattr(obj, p.use_name)) != used:
                setattr(obj, p.use_name, used)
            if not used:
                continue
        value = _property_value(p, value)
        if value is None:
            continue
        current = getattr(obj, p.name)
        if p.kind is float:
            if quantity_value(current) == float(value):
                continue
        elif current == value:
            continue
        setattr(obj, p.name, value)


def _add(obj, type_id, name, group, doc, attr=0):
    """Add one property unless ``obj`` has it; True when added.  ``doc``: its tooltip, marked
    for translation where it is written (the settings' help comes from the engine)."""
    if name in obj.PropertiesList:
        return False
    obj.addProperty(type_id, name, group, doc, attr)
    return True


def add_properties(obj):
    """Add every property the feature needs that ``obj`` does not have yet.

    Returns the names added (an older file restored by a newer version gets
    the new settings with their defaults).
    """
    added = []
    make_global(obj, "Faces", FACES_TYPE)
    if _add(obj, FACES_TYPE, "Faces", SETTINGS_GROUP,
            QT_TRANSLATE_NOOP("App::Property",
                              "the faces to pattern (patterned together as one surface)")):
        added.append("Faces")
    for p in SETTING_PROPERTIES:
        if p.use_name and _add(obj, "App::PropertyBool", p.use_name, SETTINGS_GROUP,
                               "use %s (off: %s)" % (p.name, _default_text(p))):
            added.append(p.use_name)
            setattr(obj, p.use_name, False)
        if _add(obj, p.type_id, p.name, SETTINGS_GROUP, p.help):
            added.append(p.name)
            if p.choices:
                setattr(obj, p.name, list(p.choices))
            default = _property_value(p, p.default_value())
            if default is not None:
                setattr(obj, p.name, default)
    for name, type_id, doc in MACHINE_PROPERTIES:
        if _add(obj, type_id, name, MACHINE_GROUP, doc):
            added.append(name)
            if name == "MachineProfile":
                obj.MachineProfile = machine_export.profile_names()
                obj.MachineProfile = machine_export.DEFAULT_PROFILE
            elif name == "MachineSigns":
                obj.MachineSigns = FreeCAD.Vector(1, 1, 1)
            elif name == "CsvHeader":
                obj.CsvHeader = True
    for name, type_id, doc in RESULT_PROPERTIES:
        if name in obj.PropertiesList and obj.getTypeIdOfProperty(name) != type_id:
            _retype(obj, name, type_id, doc)
        if _add(obj, type_id, name, RESULTS_GROUP, doc, _READ_ONLY | _OUTPUT):
            added.append(name)
        if name in FRACTIONS:
            obj.setEditorMode(name, ["ReadOnly", "Hidden"])
    for name, type_id, doc in DATUM_PROPERTIES:
        if _add(obj, type_id, name, DATUM_GROUP, doc, _READ_ONLY | _OUTPUT):
            added.append(name)
    if "Placement" in obj.PropertiesList:
        # the points are in the part's coordinates: moving the pattern would move what is
        # drawn but not Points, the CSV or the G-code (see MicroPatternFeature.onChanged)
        obj.setEditorMode("Placement", ["ReadOnly", "Hidden"])
    show_used_values(obj)
    return added


#: The results kept as fractions for scripts (hidden in the editor: the ...Percent ones show).
FRACTIONS = ("Coverage", "Within5", "Crowded", "Holes")


def _retype(obj, name, type_id, doc):
    """A result property saved with another type by an older version (Area was a plain float,
    now an area in mm²): the same value in the new type."""
    value = getattr(obj, name)
    obj.removeProperty(name)
    obj.addProperty(type_id, name, RESULTS_GROUP, doc, _READ_ONLY | _OUTPUT)
    try:
        setattr(obj, name, quantity_value(value))
    except (TypeError, ValueError):
        pass


def show_used_values(obj, properties=SETTING_PROPERTIES):
    """Hide an optional setting's value while its ``Use...`` is off: the editor showed
    "Margin 0.00 mm" and "Max A 0.00°" for "pitch / 2" and "no limit".  ``properties``:
    :class:`SettingProperty` entries (the G-code group's too)."""
    for p in properties:
        if p.use_name and p.use_name in obj.PropertiesList and p.name in obj.PropertiesList:
            obj.setEditorMode(p.name, [] if getattr(obj, p.use_name) else ["Hidden"])


#: What an optional setting left off means (its property's tooltip, the panel's placeholder).
DEFAULT_TEXT = {"pitch": "from dimple diameter and density", "margin": "pitch / 2",
                "deflection": "tied to the pitch",
                "angular_deflection": "5.7°, coarser on wavy faces", "max_a": "no limit"}


def _default_text(p):
    return DEFAULT_TEXT.get(p.field, "the default")


# ---------------------------------------------------------------- machine

def machine_values(obj):
    """``dict(max_a, signs, offset, profile, header)`` of the feature's machine properties."""
    values = settings_values(obj)
    return {"max_a": values.get("max_a"),
            "signs": tuple(getattr(obj, "MachineSigns", FreeCAD.Vector(1, 1, 1))),
            "offset": tuple(getattr(obj, "MachineOffset", FreeCAD.Vector())),
            "profile": str(getattr(obj, "MachineProfile", machine_export.DEFAULT_PROFILE)
                           or machine_export.DEFAULT_PROFILE),
            "header": bool(getattr(obj, "CsvHeader", True))}


def apply_machine(obj, machine):
    """Set MachineProfile / MachineSigns / MachineOffset / CsvHeader from a dict."""
    if "profile" in machine and machine["profile"]:
        names = list(obj.getEnumerationsOfProperty("MachineProfile"))
        if machine["profile"] not in names:
            raise MicroPatternError("unknown machine profile %r; known: %s"
                                    % (machine["profile"], ", ".join(names)))
        if obj.MachineProfile != machine["profile"]:
            obj.MachineProfile = machine["profile"]
    if "signs" in machine:
        signs = FreeCAD.Vector(*kinematics.check_signs(machine["signs"]).tolist())
        if obj.MachineSigns != signs:
            obj.MachineSigns = signs
    if "offset" in machine:
        offset = FreeCAD.Vector(*kinematics.check_offset(machine["offset"]).tolist())
        if obj.MachineOffset != offset:
            obj.MachineOffset = offset
    if "header" in machine and bool(obj.CsvHeader) != bool(machine["header"]):
        obj.CsvHeader = bool(machine["header"])



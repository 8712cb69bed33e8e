"""The parametric MicroPattern feature: the App side (works headless).

A ``Part::FeaturePython`` whose proxy is :class:`MicroPatternFeature`
(proxy ``Type`` ``"MicroPattern"``).  It links to faces of other objects
(``Faces``, a ``PropertyLinkSubList``), holds every pattern setting as a
property made from :data:`engine.settings.FIELDS`, and after a recompute
carries the results as read-only properties (``Points``, ``Normals``,
``Count``, ``Coverage``, ``Within5``, ``Holes``, ``Unreachable`` ...).  Its
``Shape`` is a compound of one vertex per point, so other tools (Draft
arrays, Lattice2) can use the points.

The module path ``freecad_micropattern.cad.feature`` and the class name
``MicroPatternFeature`` are written into every ``.FCStd`` file that holds a
pattern: never rename or move them.

Faces are resolved exactly as the command line resolves them in an FCStd
file (global placement applied, ordered by document object and face
number), so the feature and ``python3 -m freecad_micropattern pattern
doc.FCStd --faces Box.Face6,...`` give the same points.

Errors a designer can cause (no faces, a bad pitch, a face that will not
tessellate) do not raise out of ``execute``: the message goes to the
Report view and into ``Status``, and the results are emptied, so a
recompute never leaves stale points beside a changed part.
"""

import dataclasses
import hashlib
import json
import re
import time
import typing

import numpy as np

from ..engine.errors import MicroPatternError, SettingsError
from ..engine.settings import FIELDS, Settings
from . import export
from .freecad_env import import_freecad
from .proxy_state import ProxyState

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: The proxy's type string (scripts test ``obj.Proxy.Type == "MicroPattern"``).
TYPE = "MicroPattern"
#: Version of the property set; :meth:`MicroPatternFeature.onDocumentRestored` upgrades older ones.
VERSION = 1

SETTINGS_GROUP = "Pattern"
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


def _translate(text):
    try:
        return FreeCAD.Qt.QT_TRANSLATE_NOOP("App::Property", text)
    except AttributeError:  # pragma: no cover - very old FreeCAD
        return text


# ---------------------------------------------------------------- settings <-> properties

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
    ("Points", "App::PropertyVectorList", "pattern points on the exact faces [mm]"),
    ("Normals", "App::PropertyVectorList", "unit normal at each point"),
    ("Count", "App::PropertyInteger", "number of points"),
    ("Coverage", "App::PropertyFloat", "N·d²/A: points obtained against an ideal lattice (0-1)"),
    ("Within5", "App::PropertyFloat", "share of points whose nearest neighbour is within ±5 % of d"),
    ("Crowded", "App::PropertyFloat", "share of points whose nearest neighbour is closer than 0.9 d"),
    ("Holes", "App::PropertyFloat", "share of the interior farther than 0.8 d from every point"),
    ("Unreachable", "App::PropertyInteger", "points whose A angle exceeds the maximum A"),
    ("UnreachableIndices", "App::PropertyIntegerList", "indices of the unreachable points"),
    ("Rows", "App::PropertyIntegerList", "slicing row of each point (machining order by rows)"),
    ("DeviationMax", "App::PropertyFloat", "largest distance of a point to the exact surface [mm]"),
    ("NormalErrorMax", "App::PropertyFloat", "largest angle between a normal and the exact one [deg]"),
    ("Area", "App::PropertyFloat", "total area of the faces [mm²]"),
    ("PitchUsed", "App::PropertyFloat", "pitch of the last run [mm]"),
    ("DirectionUsed", "App::PropertyVector", "slicing direction of the last run"),
    ("DeflectionUsed", "App::PropertyFloat", "tessellation deflection of the last run [mm]"),
    ("ComputeTime", "App::PropertyFloat", "seconds the last run took"),
    ("FaceSpec", "App::PropertyString", "the faces as the command line's --faces"),
    ("Status", "App::PropertyString", "ok, or the error of the last recompute"),
)

#: Machine properties (not pattern settings: they only change the CSV).
MACHINE_PROPERTIES = (
    ("MachineProfile", "App::PropertyEnumeration", "machine kinematics profile"),
    ("MachineSigns", "App::PropertyVector", "machine axis directions against CAD, ±1 each"),
    ("MachineOffset", "App::PropertyVectorDistance", "added to the machine translations [mm]"),
    ("CsvHeader", "App::PropertyBool", "write the column-name row in the machine CSV"),
)


def _quantity_value(value):
    return float(value.Value) if hasattr(value, "Value") else float(value)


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
            value = _quantity_value(raw)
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
            if _quantity_value(current) == float(value):
                continue
        elif current == value:
            continue
        setattr(obj, p.name, value)


def _add(obj, type_id, name, group, doc, attr=0):
    if name in obj.PropertiesList:
        return False
    obj.addProperty(type_id, name, group, _translate(doc), attr)
    return True


def add_properties(obj):
    """Add every property the feature needs that ``obj`` does not have yet.

    Returns the names added (an older file restored by a newer version gets
    the new settings with their defaults).
    """
    added = []
    if _add(obj, "App::PropertyLinkSubList", "Faces", SETTINGS_GROUP,
            "the faces to pattern (patterned together as one surface)"):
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
                obj.MachineProfile = export.profile_names()
                obj.MachineProfile = export.DEFAULT_PROFILE
            elif name == "MachineSigns":
                obj.MachineSigns = FreeCAD.Vector(1, 1, 1)
            elif name == "CsvHeader":
                obj.CsvHeader = True
    for name, type_id, doc in RESULT_PROPERTIES:
        if _add(obj, type_id, name, RESULTS_GROUP, doc, _READ_ONLY | _OUTPUT):
            added.append(name)
    return added


def _default_text(p):
    return {"pitch": "from dimple_diameter and density", "margin": "pitch / 2",
            "deflection": "tied to the pitch", "max_a": "no limit"}.get(p.field, "the default")


# ---------------------------------------------------------------- faces

def _object_and_subs(item):
    """``(obj, [sub, ...])`` from ``(obj, ("Face1",))``, ``(obj, "Face1")``, ``obj`` or a SelectionObject."""
    if hasattr(item, "Object") and hasattr(item, "SubElementNames"):
        return item.Object, list(item.SubElementNames)
    if isinstance(item, (tuple, list)) and len(item) == 2:
        obj, subs = item
        if isinstance(subs, str):
            subs = [subs]
        return obj, list(subs or [])
    return item, []


def normalise_links(faces):
    """``[(obj, ("Face1", ...)), ...]`` for ``PropertyLinkSubList``.

    faces: ``[(obj, ("Face1", "Face6"))]``, ``[(obj, "Face1")]``, ``[obj]``
    (all its faces) or selection objects.  Several entries of one object are
    merged; the order is the document's object order, then face number (as
    the command line orders them).  Raises :class:`MicroPatternError` for
    anything that is not a face of a shape object.
    """
    if faces is None:
        faces = []
    if not isinstance(faces, (list, tuple)) or (len(faces) == 2 and isinstance(faces[1], (str, tuple))
                                                and hasattr(faces[0], "Shape")):
        faces = [faces]
    merged = {}
    order = []
    for item in faces:
        obj, subs = _object_and_subs(item)
        if obj is None or not hasattr(obj, "Shape") or not hasattr(obj, "Document"):
            raise MicroPatternError("%r is not a FreeCAD shape object; pass faces as "
                                    "[(obj, (\"Face1\", ...))]" % (obj,))
        if not subs:
            subs = ["Face%d" % (k + 1) for k in range(len(obj.Shape.Faces))]
        key = (obj.Document.Name, obj.Name)
        if key not in merged:
            merged[key] = (obj, {})
            order.append(key)
        for sub in subs:
            number = _face_number(sub)
            if number is None:
                raise MicroPatternError("%s.%s is not a face: a pattern needs faces (Face1, "
                                        "Face2, ...), not edges or vertices" % (obj.Label, sub))
            merged[key][1][number] = None
    if not merged:
        raise MicroPatternError("no faces selected: select at least one face to pattern")

    def doc_index(key):
        obj = merged[key][0]
        try:
            return obj.Document.Objects.index(obj)
        except ValueError:
            return len(obj.Document.Objects)

    out = []
    for key in sorted(order, key=doc_index):
        obj, numbers = merged[key]
        out.append((obj, tuple("Face%d" % k for k in sorted(numbers))))
    return out


_FACE = re.compile(r"^(?:.*\.)?Face(\d+)$")


def _face_number(sub):
    m = _FACE.match(str(sub))
    return int(m.group(1)) if m else None


def _global_shape(obj):
    # The command line's own rule (loading.py), so both give the same faces.
    from .loading import _global_shape as rule

    return rule(obj)


def resolve_faces(links):
    """The faces of a ``Faces`` link list as ``[(label, Part.Face)]`` in global coordinates.

    Labels are ``Name.FaceN`` (as the CLI labels FCStd faces).  Raises
    :class:`MicroPatternError` naming the object and face when a link is
    broken (object deleted, face number beyond the shape's faces).
    """
    out = []
    if not links:
        raise MicroPatternError("no faces selected: select at least one face to pattern")
    for obj, subs in normalise_links(list(links)):
        try:
            shape = _global_shape(obj)
        except Exception as exc:  # noqa: BLE001 - a broken base feature
            raise MicroPatternError("%s has no valid shape (%s)" % (obj.Label, exc)) from None
        faces = shape.Faces if not shape.isNull() else []
        for sub in subs:
            k = _face_number(sub)
            if k < 1 or k > len(faces):
                raise MicroPatternError("%s has %d face%s: %s does not exist any more; edit the "
                                        "pattern and pick the faces again"
                                        % (obj.Label, len(faces), "" if len(faces) == 1 else "s",
                                           sub))
            out.append(("%s.Face%d" % (obj.Name, k), faces[k - 1]))
    return out


def face_spec(links):
    """The faces as the command line's ``--faces`` text (``Box.Face6,Cylinder.Face1``)."""
    return ",".join("%s.%s" % (obj.Name, sub) for obj, subs in normalise_links(list(links))
                    for sub in subs)


def run_key(faces, settings):
    """A key identifying one computation: the settings and the faces' exact geometry."""
    h = hashlib.sha1()
    h.update(json.dumps(settings.as_dict(), sort_keys=True, default=str).encode())
    for label, face in faces:
        h.update(label.encode())
        h.update(face.exportBrepToString().encode())
    return h.hexdigest()


def compute(faces, settings):
    """Pattern resolved faces: :func:`run.pattern_faces` (what the CLI runs).

    A face OpenCASCADE cannot mesh makes the CAD layer fail with a bare
    RuntimeError ("Face has no triangulation"); that is turned into a
    :class:`MicroPatternError` naming the face.  Any other failure is a bug
    and propagates unchanged.
    """
    from .run import pattern_faces

    try:
        return pattern_faces(faces, settings)
    except MicroPatternError:
        raise
    except Exception as exc:  # noqa: BLE001 - diagnosed below, re-raised if not a face problem
        bad = untessellatable(faces, settings)
        if not bad:
            raise
        raise MicroPatternError(
            "%s cannot be tessellated (%s): the face is degenerate or broken; check it with "
            "Part > Check geometry, or leave it out of the pattern"
            % (", ".join(bad), str(exc).strip() or type(exc).__name__)) from None


def untessellatable(faces, settings):
    """Labels of the faces that OpenCASCADE cannot mesh on their own."""
    from .tessellate import default_deflection

    area = sum(float(f.Area) for _, f in faces)
    pitch = settings.pitch or 1.0
    deflection = settings.deflection or default_deflection(pitch, area)
    bad = []
    for label, face in faces:
        try:
            mesh = MeshPart.meshFromShape(Shape=face.copy(), LinearDeflection=deflection,
                                          AngularDeflection=0.5, Relative=False)
            ok = mesh.CountFacets > 0 and float(face.Area) > 0.0
        except Exception:  # noqa: BLE001 - OCC refuses the face: that is the answer
            ok = False
        if not ok:
            bad.append(label)
    return bad


def command_line(obj, input_path="part.FCStd", out=None):
    """The command line that patterns the same faces with the same settings.

    Returns a list of arguments for ``python3 -m freecad_micropattern``
    (``pattern INPUT --faces ... --pitch=0.35 ...``): the same CSV as the
    feature's export when INPUT is the saved document.
    """
    args = ["pattern", str(input_path), "--faces", face_spec(obj.Faces)]
    values = settings_values(obj)
    for p in SETTING_PROPERTIES:
        value = values.get(p.field)
        f = FIELDS[p.field]
        default = None if f.default is dataclasses.MISSING else f.default
        if value is None or value == default:
            continue
        flag = (f.metadata or {}).get("cli") or "--" + p.field.replace("_", "-")
        if p.kind is bool:
            if value:
                args.append(flag)
            continue
        args.append("%s=%s" % (flag, repr(value) if p.kind is float else value))
    m = machine_values(obj)
    if m["profile"] != export.DEFAULT_PROFILE:
        args.append("--machine=%s" % m["profile"])
    if tuple(m["signs"]) != (1.0, 1.0, 1.0):
        args.append("--signs=%s" % ",".join(repr(float(c)) for c in m["signs"]))
    if tuple(m["offset"]) != (0.0, 0.0, 0.0):
        args.append("--offset=%s" % ",".join(repr(float(c)) for c in m["offset"]))
    if not m["header"]:
        args.append("--no-header")
    if out:
        args += ["--out", str(out)]
    return args


def no_points_message(settings, area):
    return ("no points were placed on %.4g mm² with pitch %g mm, method %s, direction %s; try "
            "another direction or method, or a smaller pitch"
            % (area, settings.pitch, settings.method, settings.direction))


def machine_values(obj):
    """``dict(max_a, signs, offset, profile, header)`` of the feature's machine properties."""
    values = settings_values(obj)
    return {"max_a": values.get("max_a"),
            "signs": tuple(getattr(obj, "MachineSigns", FreeCAD.Vector(1, 1, 1))),
            "offset": tuple(getattr(obj, "MachineOffset", FreeCAD.Vector())),
            "profile": str(getattr(obj, "MachineProfile", export.DEFAULT_PROFILE)
                           or export.DEFAULT_PROFILE),
            "header": bool(getattr(obj, "CsvHeader", True))}


def _vectors(array):
    """(N, 3) array -> list of FreeCAD.Vector (the fastest way found: one C call each)."""
    a = np.asarray(array, dtype=np.float64).reshape(-1, 3)
    return list(map(FreeCAD.Vector, a[:, 0].tolist(), a[:, 1].tolist(), a[:, 2].tolist()))


def _array(vectors):
    n = len(vectors)
    if n == 0:
        return np.zeros((0, 3))
    from itertools import chain

    return np.fromiter(chain.from_iterable(vectors), dtype=np.float64, count=3 * n).reshape(n, 3)


def vertex_compound(points):
    """A compound of one ``Part.Vertex`` per point ((N, 3) mm, or a list of Vectors)."""
    vectors = points if isinstance(points, list) else _vectors(points)
    return Part.Compound(list(map(Part.Vertex, vectors)))


# ---------------------------------------------------------------- the proxy

class MicroPatternFeature(ProxyState):
    """App proxy of a MicroPattern feature (``Part::FeaturePython``).

    Transient (never saved): the last result (:class:`run.CadPatternResult`)
    and numpy copies of the points, normals and reachable mask, so the view
    provider and the exports do not convert 200 k Vectors again.
    """

    TYPE = TYPE
    VERSION = VERSION
    add_properties = staticmethod(add_properties)

    # -- document events
    def onDocumentRestored(self, obj):
        self.Type = TYPE
        added = add_properties(obj)
        if "MachineProfile" not in added and hasattr(obj, "MachineProfile"):
            current = obj.MachineProfile
            names = export.profile_names()
            if current not in names:
                names.append(current)
            if list(obj.getEnumerationsOfProperty("MachineProfile")) != names:
                obj.MachineProfile = names
                obj.MachineProfile = current
        self.Version = VERSION

    def onChanged(self, obj, prop):
        # Undo, redo and restore set the results without execute: drop the copies.
        if prop in ("Points", "Normals", "UnreachableIndices") and not getattr(self, "_storing", False):
            self._arrays = None

    def execute(self, obj):
        t0 = time.perf_counter()
        try:
            settings = settings_from_object(obj)
            faces = resolve_faces(obj.Faces)
            pending = getattr(self, "_pending", None)
            self._pending = None
            result = None
            if pending is not None:
                key, cached = pending
                if key == run_key(faces, settings):
                    result = cached
            if result is None:
                result = compute(faces, settings)
            if result.count == 0:
                raise MicroPatternError(no_points_message(settings, result.tessellation.get(
                    "area_mm2", 0.0)))
            mach = machine_values(obj)
            solved = export.machine_output(result.points, result.normals, mach["max_a"],
                                           mach["signs"], mach["offset"], mach["profile"],
                                           result.row)
        except MicroPatternError as exc:
            self._fail(obj, str(exc))
            return
        self._store(obj, result, solved, time.perf_counter() - t0)

    # -- results
    def _store(self, obj, result, solved, seconds):
        q = result.quality
        points = np.asarray(result.points, dtype=np.float64)
        normals = np.asarray(result.normals, dtype=np.float64)
        reachable = np.asarray(solved.reachable, dtype=bool)
        self._arrays = (points, normals, reachable)
        self.last_result = result
        self.last_solution = solved

        def figure(key):
            try:
                value = float(q.get(key))
            except (TypeError, ValueError):
                return 0.0
            return value if np.isfinite(value) else 0.0

        point_vectors = _vectors(points)
        self._storing = True
        try:
            obj.Points = point_vectors
            obj.Normals = _vectors(normals)
            obj.UnreachableIndices = np.flatnonzero(~reachable).tolist()
            rows = getattr(result, "row", None)
            obj.Rows = [] if rows is None or len(rows) != len(points) else \
                np.asarray(rows, dtype=np.int64).tolist()
        finally:
            self._storing = False
        obj.Unreachable = int(np.count_nonzero(~reachable))
        obj.Coverage = figure("coverage")
        obj.Within5 = figure("within5")
        obj.Crowded = figure("crowded")
        obj.Holes = figure("holes")
        obj.DeviationMax = figure("deviation_max")
        obj.NormalErrorMax = figure("normal_error_max_deg")
        obj.Area = float(result.tessellation.get("area_mm2") or 0.0)
        obj.PitchUsed = float(result.settings.pitch)
        direction = getattr(result.engine, "direction", None)
        obj.DirectionUsed = (FreeCAD.Vector(*[float(c) for c in direction])
                             if direction is not None else FreeCAD.Vector())
        obj.DeflectionUsed = float(result.tessellation.get("deflection_mm") or 0.0)
        obj.ComputeTime = float(result.timings.get("total", seconds))
        obj.FaceSpec = face_spec(obj.Faces)
        obj.Shape = vertex_compound(point_vectors)
        obj.Status = "ok"
        obj.Count = len(points)       # last: the view provider redraws on it

    def _fail(self, obj, message):
        self._arrays = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))
        self.last_result = None
        self.last_solution = None
        FreeCAD.Console.PrintError("MicroPattern %s: %s\n" % (obj.Label, message))
        self._storing = True
        try:
            obj.Points = []
            obj.Normals = []
            obj.UnreachableIndices = []
            obj.Rows = []
        finally:
            self._storing = False
        obj.Unreachable = 0
        for name in ("Coverage", "Within5", "Crowded", "Holes", "DeviationMax", "NormalErrorMax",
                     "ComputeTime"):
            setattr(obj, name, 0.0)
        try:
            obj.FaceSpec = face_spec(obj.Faces)
        except MicroPatternError:
            obj.FaceSpec = ""
        obj.Shape = Part.Shape()           # null: nothing for Part's view provider to mesh
        obj.Status = "error: " + message
        obj.Count = 0

    def arrays(self, obj):
        """``(points (N, 3), normals (N, 3), reachable (N,) bool)`` as numpy arrays.

        From the transient copies of the last recompute when they match the
        properties, else converted from the properties once (after a reopen).
        """
        cached = getattr(self, "_arrays", None)
        if cached is not None and len(cached[0]) == int(obj.Count):
            return cached
        points, normals = _array(obj.Points), _array(obj.Normals)
        if len(points) != len(normals):
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)
        reachable = np.ones(len(points), dtype=bool)
        idx = [i for i in obj.UnreachableIndices if 0 <= i < len(points)]
        reachable[idx] = False
        self._arrays = (points, normals, reachable)
        return self._arrays

    def rows(self, obj):
        """(N,) int64 row of each point, or None (a file from before rows were stored)."""
        rows = getattr(obj, "Rows", None)
        if rows is None or len(rows) != int(obj.Count):
            return None
        return np.asarray(rows, dtype=np.int64)

    def set_precomputed(self, faces, settings, result):
        """Let the next execute use ``result`` if faces and settings are still the same."""
        self._pending = (run_key(faces, settings), result)


# ---------------------------------------------------------------- helpers

def is_pattern(obj):
    """True for a MicroPattern feature."""
    return getattr(getattr(obj, "Proxy", None), "Type", None) == TYPE


def check_settings(values):
    """:class:`Settings` from a dict of field values; unknown names are refused by name."""
    return Settings.from_mapping(values)


def create(faces, settings, doc=None, name="MicroPattern", view_provider=None, machine=None):
    """Add a MicroPattern feature (not recomputed).  ``settings``: :class:`Settings`.

    faces: see :func:`normalise_links`; machine: optional dict with
    ``profile``, ``signs``, ``offset``, ``header``; view_provider: a class
    called with the view object when the GUI is up.
    """
    links = normalise_links(faces)
    resolve_faces(links)            # a broken face fails here, before anything is made
    doc = doc or links[0][0].Document
    obj = doc.addObject("Part::FeaturePython", name)
    MicroPatternFeature(obj)
    if view_provider is not None and FreeCAD.GuiUp and getattr(obj, "ViewObject", None) is not None:
        view_provider(obj.ViewObject)
    obj.Faces = links
    apply_settings(obj, settings)
    apply_machine(obj, machine or {})
    return obj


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
        signs = FreeCAD.Vector(*export.machine.check_signs(machine["signs"]).tolist())
        if obj.MachineSigns != signs:
            obj.MachineSigns = signs
    if "offset" in machine:
        offset = FreeCAD.Vector(*export.machine.check_offset(machine["offset"]).tolist())
        if obj.MachineOffset != offset:
            obj.MachineOffset = offset
    if "header" in machine and bool(obj.CsvHeader) != bool(machine["header"]):
        obj.CsvHeader = bool(machine["header"])


def make_pattern(faces, doc=None, name="MicroPattern", view_provider=None, recompute=True,
                 machine=None, **settings):
    """Create a parametric MicroPattern feature and compute it.

    faces: ``[(obj, ("Face1", ...)), ...]`` (or ``[(obj, "Face1")]``, ``[obj]``);
    settings: :class:`Settings` fields (``pitch=0.35``, ``direction="x"``, ...).
    Nothing is added to the document when the settings or faces are bad or
    the computation fails: a :class:`MicroPatternError` says why.
    """
    s = check_settings(settings)
    obj = create(faces, s, doc, name, view_provider, machine)
    if recompute:
        document = obj.Document
        document.recompute()
        status = obj.Status
        if status != "ok":
            document.removeObject(obj.Name)
            raise MicroPatternError(status[len("error: "):] if status.startswith("error: ")
                                    else status)
    return obj


def _export_input(obj):
    """(points (N, 3), normals (N, 3), machine_values) of a pattern with points to export."""
    if not is_pattern(obj):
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
    out = export.machine_output(points, normals, m["max_a"], m["signs"], m["offset"],
                                m["profile"], obj.Proxy.rows(obj))
    written = out.write_csv(path, header=m["header"])
    if report is not None:
        from ..engine.writers import write_json

        write_json(report, report_of(obj, out, written, report))
    return written


def report_of(obj, output, csv_path=None, report_path=None):
    """The JSON report of a feature's export: the command line's keys that a saved feature
    holds (settings, counts, quality, excluded points, machine), without its timings."""
    from .._version import __version__

    m = machine_values(obj)
    n = int(obj.Count)
    n_excl = int(output.n_excluded)
    if output.plan is None:
        machine = export.machine_profile(m["max_a"], m["signs"], m["offset"]).convention()
    else:
        from ..engine import machining

        machine = machining.convention(output.plan)
    direction = getattr(obj, "DirectionUsed", None)
    doc = obj.Document
    return {
        "tool": {"name": "MicroPattern", "version": __version__, "command": "workbench export"},
        "input": doc.FileName or doc.Name,
        "object": obj.Label,
        "faces": obj.FaceSpec,
        "outputs": {"csv": csv_path, "report": report_path, "header": m["header"],
                    "rows": n - n_excl},
        "settings": settings_values(obj),
        "counts": {"points": n, "written": n - n_excl, "excluded": n_excl},
        "area_mm2": float(obj.Area),
        "coverage": float(obj.Coverage),
        "quality": {"coverage": float(obj.Coverage), "within5": float(obj.Within5),
                    "crowded": float(obj.Crowded), "holes": float(obj.Holes),
                    "deviation_max": float(obj.DeviationMax),
                    "normal_error_max_deg": float(obj.NormalErrorMax)},
        "pitch_used_mm": float(obj.PitchUsed),
        "direction": None if direction is None else [float(c) for c in direction],
        "deflection_used_mm": float(obj.DeflectionUsed),
        "excluded": export.excluded_report(output.solution),
        "machine": machine,
        "status": obj.Status,
    }


def write_gcode(obj, path, title=None):
    """Write a G-code program of the feature (the command line's ``--machine P --gcode``)."""
    points, normals, m = _export_input(obj)
    if title is None:
        import os
        title = os.path.basename(obj.Document.FileName) if obj.Document.FileName else obj.Label
    return export.write_gcode(path, points, normals, m["max_a"], m["signs"], m["offset"],
                              m["profile"], obj.Proxy.rows(obj), title)

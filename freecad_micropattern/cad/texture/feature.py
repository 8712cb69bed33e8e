"""The parametric MicroPattern Texture feature: the App side (works headless).

A ``Part::FeaturePython`` whose proxy is :class:`MicroPatternTextureFeature`
(proxy ``Type`` ``"MicroPatternTexture"``).  It links to a MicroPattern
feature (``Pattern``) — or holds plain ``Points`` and ``Normals`` — and to
the solid its faces belong to (``Base``), and its ``Shape`` is the base solid
with a feature at every point (:func:`.solid.texture_solid`).  Because
``Pattern`` and ``Base`` are links, changing the pattern's pitch or the part
recomputes the texture.

``Preview`` true skips the Booleans: the shape is the base solid and the
view provider (GUI) draws the features as instanced Coin shapes.

The module path ``freecad_micropattern.cad.texture_feature`` and the class
name ``MicroPatternTextureFeature`` are stored in ``.FCStd`` files: the class
lives here, and that module re-exports it (never rename it, never remove
that module).
"""

import json
import time
from dataclasses import dataclass

import numpy as np

from ...engine.budget import DEFAULT_TIME_LIMIT
from ...engine.errors import MicroPatternError
from ..face_links import global_shape
from ..freecad_env import QT_TRANSLATE_NOOP, import_freecad
from ..link_scope import make_global
from ..proxy_state import ProxyState
from .checks import measured_change
from .spec import KINDS, STRATEGIES, TextureSpec

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: The proxy's type string (``obj.Proxy.Type == "MicroPatternTexture"``).
TYPE = "MicroPatternTexture"
VERSION = 1

GROUP = "Texture"
INPUT_GROUP = "Input"
RESULTS_GROUP = "Results"
_READ_ONLY, _OUTPUT = 1, 8


#: The inputs' defaults; a property not listed starts as the empty value of its type
#: (:data:`_EMPTY`, every result) or unset (links and point lists).
_DEFAULTS = {"Feature": list(KINDS), "Diameter": 0.1, "Depth": 0.01, "Fuse": False,
             "DrillPoint": True, "PointAngle": 118.0, "SkipBoundary": False,
             "Strategy": list(STRATEGIES), "TileSize": 64, "Preview": False,
             "TimeLimit": DEFAULT_TIME_LIMIT, "MemoryLimit": ""}
_EMPTY = {"App::PropertyInteger": 0, "App::PropertyFloat": 0.0, "App::PropertyBool": False,
          "App::PropertyString": ""}


def _rows(group, attributes, rows):
    """Full property rows of one group from ``(type, name, doc)`` rows (defaults as above)."""
    return tuple((type_id, name, group, doc, _DEFAULTS.get(name, _EMPTY.get(type_id)), attributes)
                 for type_id, name, doc in rows)


#: (type, name, group, doc, default, attributes) of every property, inputs first.
PROPERTIES = _rows(GROUP, 0, (
    ("App::PropertyLinkGlobal", "Pattern", QT_TRANSLATE_NOOP(
        "App::Property", "the MicroPattern feature whose points are textured")),
    ("App::PropertyLinkGlobal", "Base", QT_TRANSLATE_NOOP(
        "App::Property", "the solid to texture (default: the pattern's first object)")),
    ("App::PropertyEnumeration", "Feature", QT_TRANSLATE_NOOP(
        "App::Property", "sphere (dimple/bump), hole, cone or tool")),
    ("App::PropertyLength", "Diameter", QT_TRANSLATE_NOOP(
        "App::Property", "feature diameter D at the surface")),
    ("App::PropertyLength", "Depth", QT_TRANSLATE_NOOP(
        "App::Property", "feature depth (height for Fuse)")),
    ("App::PropertyBool", "Fuse", QT_TRANSLATE_NOOP(
        "App::Property", "add material (bumps, pins) instead of cutting")),
    ("App::PropertyBool", "DrillPoint", QT_TRANSLATE_NOOP(
        "App::Property", "holes end in a drill point (else flat)")),
    ("App::PropertyAngle", "PointAngle", QT_TRANSLATE_NOOP(
        "App::Property", "included angle of the drill point")),
    ("App::PropertyLinkGlobal", "Tool", QT_TRANSLATE_NOOP(
        "App::Property", "solid used as the tool for Feature = tool (its z along the normal)")),
    ("App::PropertyBool", "SkipBoundary", QT_TRANSLATE_NOOP(
        "App::Property", "leave out features that cross the face boundary")),
    ("App::PropertyEnumeration", "Strategy", QT_TRANSLATE_NOOP(
        "App::Property", "auto: direct build where possible; boolean, single, onebyone")),
    ("App::PropertyInteger", "TileSize", QT_TRANSLATE_NOOP(
        "App::Property", "features per tile of the direct build")),
    ("App::PropertyBool", "Preview", QT_TRANSLATE_NOOP(
        "App::Property", "draw the features without building them (GUI)")),
    ("App::PropertyFloat", "TimeLimit", QT_TRANSLATE_NOOP(
        "App::Property", "seconds the build may take before it is stopped [s]")),
    ("App::PropertyString", "MemoryLimit", QT_TRANSLATE_NOOP(
        "App::Property", "memory the build may use, as 8G or 500M; empty: 75 % of this "
        "machine's memory")),
)) + _rows(INPUT_GROUP, 0, (
    ("App::PropertyVectorList", "Points", QT_TRANSLATE_NOOP(
        "App::Property", "points to texture when no Pattern is linked [mm]")),
    ("App::PropertyVectorList", "Normals", QT_TRANSLATE_NOOP(
        "App::Property", "outward unit normals of Points")),
)) + _rows(RESULTS_GROUP, _READ_ONLY | _OUTPUT, (
    ("App::PropertyInteger", "FeatureCount", QT_TRANSLATE_NOOP(
        "App::Property", "features made")),
    ("App::PropertyInteger", "DirectCount", QT_TRANSLATE_NOOP(
        "App::Property", "features built directly (no Boolean)")),
    ("App::PropertyInteger", "BooleanCount", QT_TRANSLATE_NOOP(
        "App::Property", "features made by Booleans")),
    ("App::PropertyInteger", "BoundaryCount", QT_TRANSLATE_NOOP(
        "App::Property", "features crossing the face boundary")),
    ("App::PropertyInteger", "SkippedCount", QT_TRANSLATE_NOOP(
        "App::Property", "boundary features left out")),
    ("App::PropertyInteger", "OverlapPairs", QT_TRANSLATE_NOOP(
        "App::Property", "pairs of overlapping features")),
    ("App::PropertyFloat", "VolumeChange", QT_TRANSLATE_NOOP(
        "App::Property", "volume removed (cut) or added (fuse) [mm³]")),
    ("App::PropertyFloat", "ExpectedVolume", QT_TRANSLATE_NOOP(
        "App::Property", "sum of the features' volumes [mm³]")),
    ("App::PropertyFloat", "VolumeError", QT_TRANSLATE_NOOP(
        "App::Property", "relative difference of the two")),
    ("App::PropertyBool", "Valid", QT_TRANSLATE_NOOP(
        "App::Property", "the result passed isValid()")),
    ("App::PropertyFloat", "ComputeTime", QT_TRANSLATE_NOOP(
        "App::Property", "seconds the last recompute took")),
    ("App::PropertyString", "Report", QT_TRANSLATE_NOOP(
        "App::Property", "the last run's report (JSON)")),
    ("App::PropertyString", "Status", QT_TRANSLATE_NOOP(
        "App::Property", "ok, preview, or the error of the last recompute")),
))


def add_properties(obj):
    """Add the missing properties with their defaults; returns the names added."""
    added = []
    have = set(obj.PropertiesList)
    for type_id, name, group, doc, default, attr in PROPERTIES:
        if name in have:
            make_global(obj, name, type_id)     # a link an older document saved plain
            continue
        obj.addProperty(type_id, name, group, doc, attr)
        if default is not None:
            setattr(obj, name, default)
        added.append(name)
    return added


#: {budget setting: the property that holds it}
_BUDGET_PROPERTIES = {"time_limit": "TimeLimit", "memory_limit": "MemoryLimit"}


def budget_of(obj):
    """``(seconds, bytes)``: the build's time and memory limits from TimeLimit and MemoryLimit.

    Raises MicroPatternError naming the property for a value that is not a
    time or size > 0.
    """
    from ...engine.budget import check_memory_limit, check_time_limit

    try:
        return (check_time_limit(float(obj.TimeLimit)),
                check_memory_limit(str(obj.MemoryLimit or "").strip() or None))
    except MicroPatternError as exc:
        name = exc.setting
        text = str(exc)
        if name in _BUDGET_PROPERTIES and text.startswith(name + ":"):
            text = _BUDGET_PROPERTIES[name] + text[len(name):]
        raise MicroPatternError(text, setting=name) from None


def base_object(obj):
    """The object to texture: ``Base``, else the object of the pattern's first face link."""
    if obj.Base is not None:
        return obj.Base
    pattern = obj.Pattern
    if pattern is not None and getattr(pattern, "Faces", None):
        link = pattern.Faces[0]
        return link[0] if isinstance(link, tuple) else link
    return None


def spec_from_object(obj):
    """The :class:`TextureSpec` of the feature's properties."""
    tool_shape, tool_name = None, None
    if obj.Feature == "tool":
        if obj.Tool is None:
            raise MicroPatternError("Feature is tool but no Tool solid is linked")
        tool_shape, tool_name = global_shape(obj.Tool), obj.Tool.Label
        solids = tool_shape.Solids
        if len(solids) != 1:
            raise MicroPatternError("the tool %s must be one solid, it holds %d"
                                    % (tool_name, len(solids)))
        tool_shape = solids[0]
    return TextureSpec(feature=obj.Feature, diameter=float(obj.Diameter.Value),
                       depth=float(obj.Depth.Value), fuse=bool(obj.Fuse),
                       drill_point=bool(obj.DrillPoint), point_angle=float(obj.PointAngle.Value),
                       tool_shape=tool_shape, tool_name=tool_name,
                       skip_boundary=bool(obj.SkipBoundary), strategy=obj.Strategy,
                       tile_size=max(1, int(obj.TileSize)))


def _arrays(vectors):
    if not vectors:
        return np.zeros((0, 3))
    return np.array([(v.x, v.y, v.z) for v in vectors], dtype=np.float64)


def pattern_input(obj):
    """``(points (N, 3), normals (N, 3), faces or None, face_ids or None)`` to texture."""
    pattern = obj.Pattern
    if pattern is None:
        points, normals = _arrays(obj.Points), _arrays(obj.Normals)
        if len(points) != len(normals):
            raise MicroPatternError("Points and Normals differ in length (%d, %d)"
                                    % (len(points), len(normals)))
        return points, normals, None, None
    proxy = getattr(pattern, "Proxy", None)
    if getattr(proxy, "Type", None) != "MicroPattern":
        raise MicroPatternError("%s is not a MicroPattern feature" % pattern.Label)
    if int(pattern.Count) == 0:
        raise MicroPatternError("the pattern %s has no points (%s)"
                                % (pattern.Label, pattern.Status))
    points, normals, _ = proxy.arrays(pattern)
    from ..face_links import resolve_faces

    faces = resolve_faces(pattern.Faces)
    from ..mesh_input import split_inputs

    mesh, _ = split_inputs(faces)
    if mesh is not None:
        raise MicroPatternError(
            "the pattern %s is on the mesh %s: a texture cuts a solid, and a mesh is not one; "
            "make a solid of it (Part > Create shape from mesh, then Part > Convert to solid) "
            "and pattern the solid's faces" % (pattern.Label, mesh.labels[0]))
    last = getattr(proxy, "last_result", None)
    face_ids = None
    if last is not None and len(getattr(last, "face_ids", ())) == len(points):
        face_ids = np.asarray(last.face_ids)
    return points, normals, faces, face_ids


class MicroPatternTextureFeature(ProxyState):
    """App proxy of a MicroPattern Texture feature (``Part::FeaturePython``).

    Transient: ``last_result`` (:class:`.solid.TextureResult`) of the last
    recompute, for the GUI and scripts.
    """

    # FreeCAD writes the proxy's module and class name into the .FCStd file: keep writing the
    # path every saved document uses (cad/texture_feature.py re-exports this class).
    __module__ = "freecad_micropattern.cad.texture_feature"

    TYPE = TYPE
    VERSION = VERSION
    add_properties = staticmethod(add_properties)

    def execute(self, obj):
        from .errors import TextureCheckError
        from .supervisor import TextureWorkerError

        t0 = time.perf_counter()
        built_before = 0.0                  # seconds a prebuild() spent on the result
        self.last_result = None
        try:
            solid = _solid(obj)
            if obj.Preview:
                self._store_preview(obj, solid, t0)
                return
            inputs = _Inputs.of(obj, solid)
            pre, self.prebuilt = getattr(self, "prebuilt", None), None
            if pre is not None and pre[0] == inputs.key():
                result, built_before = pre[1], pre[2]   # built by prebuild() for these inputs
            else:
                result = self._build(obj, inputs, getattr(self, "progress", None),
                                     getattr(self, "cancel", None))
        except TextureCheckError as exc:
            self._fail(obj, str(exc), exc.report)
            return
        except (MicroPatternError, TextureWorkerError) as exc:   # the latter: the child crashed
            self._fail(obj, str(exc))
            return
        self._store(obj, result, built_before + time.perf_counter() - t0)

    def prebuild(self, obj, progress=None, cancel=None):
        """Build the textured solid now, outside a recompute, for the next ``execute``.

        The task panel calls this before ``doc.recompute()``: during a recompute
        FreeCAD's GUI swallows mouse clicks, so the panel's Cancel could not be
        pressed; here the panel's ``cancel()`` processes events while the child
        builds.  ``execute`` then uses the result if its inputs are the same
        (else it builds again) and shows this build's time as its ComputeTime.  Raises what
        the build raises (no solid, a
        cancelled or stopped build, bad inputs, failed checks); nothing is
        stored then.
        """
        self.prebuilt = None
        if obj.Preview:
            return
        t0 = time.perf_counter()
        inputs = _Inputs.of(obj, _solid(obj))
        result = self._build(obj, inputs, progress, cancel)
        self.prebuilt = (inputs.key(), result, time.perf_counter() - t0)

    def _build(self, obj, inputs, progress, cancel):
        """The :class:`.solid.TextureResult`, built in a child process within the budget.

        Without a plain Python beside FreeCAD's (some bundled builds) it is
        built here, unbounded, and the Report view says so.
        """
        from .isolated import texture_solid_in_child
        from .solid import texture_solid
        from .supervisor import child_python

        hooks = {"progress": progress, "cancel": cancel}
        if child_python() is None:
            FreeCAD.Console.PrintWarning(
                "MicroPattern %s: no Python program beside FreeCAD's to build in; building "
                "in FreeCAD itself, without the time and memory limits\n" % obj.Label)
            return texture_solid(*inputs.arrays(), faces=inputs.faces, face_ids=inputs.face_ids,
                                 **hooks)
        time_limit, memory_limit = budget_of(obj)
        return texture_solid_in_child(*inputs.arrays(), faces=inputs.faces,
                                      face_ids=inputs.face_ids, time_limit=time_limit,
                                      memory_limit=memory_limit,
                                      consequence="%s keeps no result and the part is unchanged"
                                      % obj.Label, **hooks)

    # -- results
    def _store_preview(self, obj, solid, t0):
        obj.Shape = solid.copy()
        obj.Status = "preview"
        obj.ComputeTime = time.perf_counter() - t0

    def _store(self, obj, result, seconds):
        rep = result.report
        feats = rep["features"]
        vol = rep["volume"]
        self.last_result = result
        obj.Shape = result.shape
        obj.FeatureCount = int(feats["total"] - feats["skipped_boundary"])
        obj.DirectCount = int(feats["direct"])
        obj.BooleanCount = int(feats["boolean"])
        obj.BoundaryCount = int(feats["boundary"])
        obj.SkippedCount = int(feats["skipped_boundary"])
        obj.OverlapPairs = int(rep["overlaps"]["pairs"])
        obj.VolumeChange = measured_change(vol)
        obj.ExpectedVolume = float(vol["expected"])
        err = vol.get("measured_relative_error")
        obj.VolumeError = float(err) if err is not None and np.isfinite(err) else 0.0
        obj.Valid = bool(rep.get("valid"))
        obj.ComputeTime = float(seconds)
        obj.Report = json.dumps(_summary(rep), default=str)
        for text in rep.get("warnings", []):
            FreeCAD.Console.PrintWarning("MicroPattern %s: %s\n" % (obj.Label, text))
        obj.Status = "ok"

    def _fail(self, obj, message, report=None):
        FreeCAD.Console.PrintError("MicroPattern %s: %s\n" % (obj.Label, message))
        self.last_result = None
        obj.Shape = Part.makeCompound([])
        for name in ("FeatureCount", "DirectCount", "BooleanCount", "BoundaryCount",
                     "SkippedCount", "OverlapPairs"):
            setattr(obj, name, 0)
        for name in ("VolumeChange", "ExpectedVolume", "VolumeError", "ComputeTime"):
            setattr(obj, name, 0.0)
        obj.Valid = False
        obj.Report = json.dumps(_summary(report), default=str) if report else ""
        obj.Status = "error: " + message


def _solid(obj):
    """The one solid the feature textures (global placement), or MicroPatternError."""
    from .solid import one_solid

    base = base_object(obj)
    if base is None:
        raise MicroPatternError("no solid to texture: link a Pattern or set Base")
    if not hasattr(base, "Shape"):
        raise MicroPatternError("%s has no solid to texture (a mesh or another non-shape "
                                "object): pattern and texture a solid's faces" % base.Label)
    return one_solid(global_shape(base), base.Label)


@dataclass
class _Inputs:
    """What one build takes: the solid, the pattern ((N, 3) mm, unit normals), its faces and
    face ids, and the :class:`TextureSpec`."""

    solid: object
    points: np.ndarray
    normals: np.ndarray
    faces: object
    face_ids: object
    spec: TextureSpec

    @classmethod
    def of(cls, obj, solid):
        points, normals, faces, face_ids = pattern_input(obj)
        return cls(solid, points, normals, faces, face_ids, spec_from_object(obj))

    def arrays(self):
        """``(solid, points, normals, spec)``: texture_solid's positional arguments."""
        return self.solid, self.points, self.normals, self.spec

    def key(self):
        """What a build depends on, to tell whether a prebuilt result is still the one to use."""
        import hashlib

        box = self.solid.BoundBox
        digest = hashlib.sha1(np.ascontiguousarray(self.points, dtype=np.float64).tobytes()
                              + np.ascontiguousarray(self.normals, dtype=np.float64).tobytes())
        tool = self.spec.tool_shape
        tool = None if tool is None else (round(tool.Volume, 12), round(tool.Area, 12))
        return (self.spec, tool, digest.hexdigest(), round(float(self.solid.Volume), 9),
                round(float(self.solid.Area), 9),
                tuple(round(v, 9) for v in (box.XMin, box.YMin, box.ZMin, box.XMax, box.YMax,
                                            box.ZMax)))


def _summary(rep):
    keep = ("features", "overlaps", "volume", "valid", "solids", "timings", "warnings")
    return {k: rep[k] for k in keep if k in rep}


# ---------------------------------------------------------------- helpers

def is_texture(obj):
    """True for a MicroPattern Texture feature."""
    return getattr(getattr(obj, "Proxy", None), "Type", None) == TYPE


def create(pattern=None, base=None, points=None, normals=None, doc=None, name="Texture",
           view_provider=None, **spec):
    """Add a Texture feature (not recomputed).

    pattern: a MicroPattern feature, or None with ``points`` and ``normals``
    ((N, 3) arrays) and ``base`` (the solid object); spec: property values
    (``feature="sphere", diameter=0.1, depth=0.01, fuse=False, ...``).
    """
    if pattern is None and (points is None or normals is None or base is None):
        raise MicroPatternError("give a MicroPattern feature, or points, normals and a base solid")
    doc = doc or (pattern or base).Document
    TextureSpec(**_spec_args(spec))            # bad values fail here, before anything is made
    obj = doc.addObject("Part::FeaturePython", name)
    MicroPatternTextureFeature(obj)
    if view_provider is not None and FreeCAD.GuiUp and getattr(obj, "ViewObject", None) is not None:
        view_provider(obj.ViewObject)
    obj.Pattern = pattern
    obj.Base = base
    if pattern is None:
        obj.Points = [FreeCAD.Vector(*p) for p in np.asarray(points, float).tolist()]
        obj.Normals = [FreeCAD.Vector(*n) for n in np.asarray(normals, float).tolist()]
    apply_spec(obj, spec)
    return obj


_NAMES = {"feature": "Feature", "diameter": "Diameter", "depth": "Depth", "fuse": "Fuse",
          "drill_point": "DrillPoint", "point_angle": "PointAngle", "tool": "Tool",
          "skip_boundary": "SkipBoundary", "strategy": "Strategy", "tile_size": "TileSize",
          "preview": "Preview", "time_limit": "TimeLimit", "memory_limit": "MemoryLimit"}
#: create()'s keywords that are properties of the feature, not of its TextureSpec.
_NOT_SPEC = ("tool", "preview", "time_limit", "memory_limit")


def _spec_args(spec):
    args = {k: v for k, v in spec.items() if k in _NAMES and k not in _NOT_SPEC}
    unknown = set(spec) - set(_NAMES)
    if unknown:
        raise MicroPatternError("unknown texture setting(s) %s; known: %s"
                                % (", ".join(sorted(unknown)), ", ".join(sorted(_NAMES))))
    if spec.get("feature") == "tool":
        tool = spec.get("tool")
        if tool is None:
            raise MicroPatternError("feature tool needs tool=<a solid object>")
        args["tool_shape"] = global_shape(tool)
    return args


def apply_spec(obj, spec):
    """Set the feature's properties from ``create``'s keyword arguments."""
    for key, value in spec.items():
        setattr(obj, _NAMES[key], value)


def make_texture(pattern=None, base=None, points=None, normals=None, doc=None, name="Texture",
                 view_provider=None, recompute=True, **spec):
    """Create a Texture feature and compute it.

    Nothing stays in the document when the inputs are bad or the texture
    fails its checks: the object is removed and :class:`MicroPatternError`
    says why.
    """
    obj = create(pattern, base, points, normals, doc, name, view_provider, **spec)
    if recompute:
        document = obj.Document
        document.recompute()
        status = obj.Status
        if status not in ("ok", "preview"):
            document.removeObject(obj.Name)
            raise MicroPatternError(status[len("error: "):] if status.startswith("error: ")
                                    else status)
    return obj

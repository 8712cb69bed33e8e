"""The parametric MicroPattern feature: the App side (works headless).

A ``Part::FeaturePython`` whose proxy is :class:`MicroPatternFeature`
(proxy ``Type`` ``"MicroPattern"``).  It links to faces of other objects
(``Faces``, a ``PropertyLinkSubListGlobal``, so faces inside a PartDesign Body too:
:mod:`.link_scope`), holds every pattern setting as a property made from
:data:`engine.settings.FIELDS`, and after a recompute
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

import hashlib
import json
import time

import numpy as np

from ..engine import hole_regions, machine_export
from ..engine.errors import MicroPatternError
from ..engine.settings import Settings
from .face_links import face_spec, global_shape, normalise_links, resolve_faces  # noqa: F401
from .feature_properties import (TYPE, BY_FIELD, MACHINE_PROPERTIES, RENAMES,  # noqa: F401
                                 RESULT_PROPERTIES, SETTING_PROPERTIES, SettingProperty,
                                 add_properties, apply_machine, apply_settings, machine_values,
                                 settings_from_object, settings_values, FRACTIONS,
                                 show_used_values)
from .gcode_properties import GCODE_PROPERTIES, add_gcode_properties
from .feature_export import report_of, write_csv, write_gcode  # noqa: F401
from .freecad_env import import_freecad
from .proxy_state import ProxyState
from .solve import compute, no_points_message, pattern_and_solve  # noqa: F401

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: The ``Use...`` Bools that show or hide their value in the property editor.
USE_PROPERTIES = frozenset(p.use_name for p in SETTING_PROPERTIES + list(GCODE_PROPERTIES)
                           if p.use_name)

#: Version of the property set; :meth:`MicroPatternFeature.onDocumentRestored` upgrades older ones.
VERSION = 1


def add_all_properties(obj):
    """Every property of the feature ``obj`` lacks (the settings, machine, results, datums and
    G-code groups); the names added."""
    return add_properties(obj) + add_gcode_properties(obj)


def run_key(faces, settings):
    """A key identifying one computation: the settings and the faces' exact geometry."""
    h = hashlib.sha1()
    h.update(json.dumps(settings.as_dict(), sort_keys=True, default=str).encode())
    for label, face in faces:
        h.update(label.encode())
        h.update((face.digest() if hasattr(face, "digest") else
                  face.exportBrepToString()).encode())
    return h.hexdigest()


def points_digest(points):
    """A fingerprint of (N, 3) points (the datums remember the one they were made from)."""
    return hashlib.sha1(np.ascontiguousarray(points, dtype=np.float64).tobytes()).hexdigest()


def _check_datums(obj, points):
    """Mark the pattern's datums stale (``DatumsStale``, a warning) when its points are no
    longer the ones they were made from; the datums themselves are not touched."""
    names = [n for n in getattr(obj, "DatumNames", []) if obj.Document.getObject(n)]
    if not names:
        return
    stale = points_digest(points) != obj.DatumsDigest
    if stale and not obj.DatumsStale:
        FreeCAD.Console.PrintWarning(
            "MicroPattern %s: its %d datum objects show the points it had when they were made; "
            "it has %d points now: make the datums again (Create datums)\n"
            % (obj.Label, len(names), len(points)))
    if bool(obj.DatumsStale) != stale:
        obj.DatumsStale = stale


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

#: Hole samples kept in a feature's HoleSamples.
HOLE_SAMPLES_KEPT = 20_000


def _spacing(result):
    """(the Spacing list: nn / d per point, 0 where undefined; the HoleSamples vectors; the
    WorstRegion text) of a pattern result (empty without its quality detail)."""
    detail = getattr(result, "quality_detail", None)
    if detail is None or detail.nn is None:
        spacing = []
    else:
        rel = np.asarray(detail.nn, dtype=np.float64) / float(detail.pitch)
        spacing = np.where(np.isfinite(rel), rel, 0.0).tolist()
    holes = []
    if detail is not None and len(detail.holes):
        keep = hole_regions.thinned(detail.holes, detail.regions.label, HOLE_SAMPLES_KEPT)
        holes = _vectors(detail.holes[keep])
    return spacing, holes, hole_regions.describe(result.quality.get("worst_region"))


def _warn_empty_faces(obj, result):
    """Say in the Report view which faces of the selection got no points but should have."""
    from ..engine.report import empty_face_message, face_summary, faces_without_points

    for entry in faces_without_points(face_summary(result)):
        FreeCAD.Console.PrintWarning("MicroPattern %s: %s\n" % (
            obj.Label, empty_face_message(entry, "Direction or Method")))


class MicroPatternFeature(ProxyState):
    """App proxy of a MicroPattern feature (``Part::FeaturePython``).

    Transient (never saved): the last result (:class:`run.CadPatternResult`)
    and numpy copies of the points, normals and reachable mask, so the view
    provider and the exports do not convert 200 k Vectors again.
    """

    TYPE = TYPE
    VERSION = VERSION
    add_properties = staticmethod(add_all_properties)

    # -- document events
    def onDocumentRestored(self, obj):
        self.Type = TYPE
        added = self.add_properties(obj)
        if "MachineProfile" not in added and hasattr(obj, "MachineProfile"):
            current = obj.MachineProfile
            names = machine_export.profile_names()
            if current not in names:
                names.append(current)
            if list(obj.getEnumerationsOfProperty("MachineProfile")) != names:
                obj.MachineProfile = names
                obj.MachineProfile = current
        self.Version = VERSION

    def onChanged(self, obj, prop):
        if prop.startswith("Use") and prop in USE_PROPERTIES:
            show_used_values(obj)
            show_used_values(obj, GCODE_PROPERTIES)
        # Undo, redo and restore set the results without execute: drop the copies.
        if prop in ("Points", "Normals", "UnreachableIndices", "Spacing", "HoleSamples") and \
                not getattr(self, "_storing", False):
            self._arrays = None
        if prop == "Placement" and not obj.Placement.isIdentity():
            # Points, the CSV and the G-code are in the part's coordinates; a moved pattern
            # would draw its points elsewhere than it exports them.  (Transform, or a script)
            obj.Placement = FreeCAD.Placement()
            FreeCAD.Console.PrintWarning(
                "MicroPattern %s: a pattern cannot be moved on its own (its points are where "
                "the faces are); move the part and the pattern follows on recompute\n"
                % obj.Label)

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
            result, solved = pattern_and_solve(faces, settings, machine_values(obj), result)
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
            spacing, holes, worst = _spacing(result)
            obj.Spacing = spacing if len(spacing) == len(points) else []
            obj.HoleSamples = holes
            obj.WorstRegion = worst
        finally:
            self._storing = False
        obj.Unreachable = int(np.count_nonzero(~reachable))
        for name in FRACTIONS:             # Coverage = CoveragePercent / 100 ...
            value = figure(name.lower())
            setattr(obj, name, value)
            setattr(obj, name + "Percent", 100.0 * value)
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
        _check_datums(obj, points)
        obj.Status = "ok"
        _warn_empty_faces(obj, result)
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
            obj.Spacing = []
            obj.HoleSamples = []
            obj.WorstRegion = ""
        finally:
            self._storing = False
        obj.Unreachable = 0
        for name in FRACTIONS + tuple(n + "Percent" for n in FRACTIONS) + (
                "DeviationMax", "NormalErrorMax", "ComputeTime"):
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

    def spacing(self, obj):
        """(N,) float64 nearest-neighbour distance / pitch of each point (0: undefined), or
        None (a file from before it was stored, or a failed run)."""
        values = getattr(obj, "Spacing", None)
        if values is None or len(values) != int(obj.Count) or not len(values):
            return None
        return np.asarray(values, dtype=np.float64)

    def hole_samples(self, obj):
        """(h, 3) float64 mm: the stored hole samples (empty when there are none)."""
        return _array(getattr(obj, "HoleSamples", []) or [])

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

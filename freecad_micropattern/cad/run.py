"""Patterning CAD faces and files: tessellate, run the engine, refine, measure.

``pattern_faces(faces, settings)`` works on faces already in memory (the
FreeCAD feature, the task panel); ``pattern_file(path, settings, faces)``
reads a STEP/IGES/BREP/FCStd file (or an STL/VRML mesh) first;
``describe_file(path)`` is what the ``info`` command prints.
"""

import functools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import List

import numpy as np

from .. import engine
from ..engine import blas_threads
from ..engine.errors import MicroPatternError, SettingsError
from ..engine.layouts import coverage_layout
from ..engine.patterning import estimate_points
from .faces import select_faces
from .flat_faces import ArcLength, name_regions
from .freecad_env import import_freecad
from .loading import file_kind, final_objects, load_cad
from .refine import refine_points
from . import mesh_budget
from .tessellate import default_deflection, tessellate_faces
from .verify import check_points

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Points checked independently with OCC's projection / distToShape per run.
CHECK_POINTS = 500
CHECK_FACE_POINTS = 50
#: Seconds each of the independent checks may take (a huge B-spline projects in 0.4 s a point).
CHECK_SECONDS = 2.0


@dataclass
class CadPatternResult:
    """A pattern on CAD faces (or on a mesh file).

    points (N, 3) float64 mm, normals (N, 3) unit, face_ids (N,) int64 index
    into face_labels, row (N,), chain (N,) int64.  quality: the engine's
    figures plus ``deviation_*`` / ``normal_error_*`` and ``exact_check``
    (the independent OCC sample).  timings: seconds per stage (load,
    tessellate, pattern, refine, quality, total).  tessellation: deflection_mm,
    triangles, vertices, deflection_source (default/user).  engine: the
    engine's PatternResult; refinement: dict of refinement counts (None for
    meshes); source: the file path or None; quality_detail: the
    :class:`~..engine.quality.QualityDetail` of the figures; flatten: the faces' arc-length
    map (:class:`~.flat_faces.ArcLength`, None for meshes); face_areas: {face: mm²}.
    """

    points: np.ndarray
    normals: np.ndarray
    face_ids: np.ndarray
    face_labels: List[str]
    row: np.ndarray
    chain: np.ndarray
    quality: dict
    timings: dict
    tessellation: dict
    engine: object
    settings: object
    refinement: dict = None
    source: str = None
    info: dict = field(default_factory=dict)
    quality_detail: object = None
    flatten: object = None
    face_areas: dict = None
    pending: object = None

    def finish(self):
        """Wait for a quality report made beside the caller's own work
        (``pattern_faces(..., quality_beside=True)``) and fill quality, quality_detail,
        flatten and the quality and total timings; nothing when there is none.  Raises what
        the report raised.  Returns self."""
        pending, self.pending = self.pending, None
        if pending is not None:
            (self.quality, self.quality_detail, self.flatten), seconds = pending.result()
            self.timings["quality"] = seconds
            self.timings["total"] = _total(self.timings)
        return self

    @property
    def count(self):
        """Number of points N."""
        return len(self.points)

    # The names below are shared with the engine's ``PatternResult``, so a
    # caller reads either result the same way.
    @property
    def direction(self):
        """(3,) float64 slicing direction the engine used, or None (``direct``)."""
        return None if self.engine is None else self.engine.direction

    @property
    def bounds(self):
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]] (mm) of the tessellated faces, or None."""
        return None if self.engine is None else self.engine.bounds

    @property
    def area(self):
        """Area (mm²) of the patterned faces (exact where the quality report measured it)."""
        area = (self.quality or {}).get("area_mm2", self.tessellation.get("area_mm2"))
        if area is None and self.engine is not None:
            return self.engine.area
        return None if area is None else float(area)

    def map_panels(self):
        """The faces laid flat for the uniformity map: unrolled by arc length along (u, v),
        a mesh projected face by face (:func:`~..engine.flat_map.panels`)."""
        from ..engine import flat_map

        if self.quality_detail is None:
            raise SettingsError("the uniformity map needs the quality report of the run")
        labels = None if self.flatten is None else self.face_labels
        return flat_map.panels(self.engine.topology, self.settings.pitch, self.points,
                               self.engine.tri, self.quality_detail, labels, self.flatten,
                               self.face_areas)


def _as_faces(faces):
    """Normalise faces to (labels, Part.Face list); a solid or shell gives all its faces."""
    if isinstance(faces, Part.Shape):
        faces = [faces]
    labels, out = [], []
    for i, item in enumerate(faces):
        if isinstance(item, tuple) and len(item) == 2:
            label, shape = item
        else:
            label, shape = None, item
        if not isinstance(shape, Part.Shape) or shape.isNull():
            raise MicroPatternError("item %d is not a FreeCAD face (got %s)"
                                    % (i + 1, type(shape).__name__))
        if shape.ShapeType == "Face":
            labels.append(label or "Face%d" % (len(out) + 1))
            out.append(shape)
        else:
            for j, f in enumerate(shape.Faces):
                labels.append("%s.Face%d" % (label, j + 1) if label else "Face%d" % (len(out) + 1))
                out.append(f)
    if not out:
        raise MicroPatternError("no faces selected: select at least one face to pattern")
    return labels, out


# Share of a typical run spent in each stage, for progress percentages.
STAGE_SPAN = {"tessellate": (0.0, 0.1), "pattern": (0.1, 0.55), "refine": (0.55, 0.85),
              "quality": (0.85, 1.0)}


def _report(progress, stage, fraction=0.0):
    """Call ``progress(stage, overall_fraction)`` if given (never lets it break the run)."""
    if progress is None:
        return
    lo, hi = STAGE_SPAN.get(stage, (0.0, 1.0))
    try:
        progress(stage, lo + (hi - lo) * min(max(fraction, 0.0), 1.0))
    except Exception:                       # a broken display must not stop the work
        pass


def _total(timings):
    """The seconds of a run's stages (load, tessellate, pattern, refine, quality)."""
    return sum(timings[k] for k in ("load", "tessellate", "pattern", "refine", "quality"))


def _timed(work):
    """``(work(), seconds it took)``."""
    t = time.perf_counter()
    return work(), time.perf_counter() - t


@blas_threads.one_thread
def pattern_faces(faces, settings, check=CHECK_POINTS, _timings=None, progress=None,
                  quality_beside=False):
    """Pattern faces as one surface.

    faces:    list of ``(label, Part.Face)`` or ``Part.Face`` (a solid or shell
              stands for all its faces).
    settings: :class:`engine.Settings`; ``deflection`` None means the default
              (:func:`~.tessellate.default_deflection`), ``angular_deflection`` None
              0.1 rad, coarsened when the mesh would pass its budget
              (:func:`~.mesh_budget.choose`: the run stops with an estimate when even the
              coarsest would).
    check:    number of points checked independently with OCC (0: none,
              None: every point; about 0.4 ms a point on B-spline faces).
    progress: optional callable ``progress(stage, fraction)`` (fraction of the
              whole run, 0-1), for the CLI's and the GUI's progress display.
    quality_beside: True makes the quality report in a thread and returns before it ends:
              the result's quality, quality_detail and flatten are None until
              :meth:`CadPatternResult.finish`, which the caller must call (the command
              line solves the machine and writes the CSV meanwhile; the caller must not
              use FreeCAD until then).
    Returns :class:`CadPatternResult`.
    """
    timings = dict(_timings or {})
    timings.setdefault("load", 0.0)
    t0 = time.perf_counter()
    labels, face_list = _as_faces(faces)
    area = float(sum(f.Area for f in face_list))
    est = estimate_points(area, settings)
    if est > settings.max_points:
        raise SettingsError(
            "pitch %g mm on %.6g mm² would make about %.3g points, more than the limit of %d; "
            "use a larger pitch or raise max_points"
            % (settings.pitch, area, est, settings.max_points))
    _report(progress, "tessellate")
    tess = _tessellate(face_list, labels, settings, area, est)
    timings["tessellate"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    _report(progress, "pattern")
    res = engine.pattern(tess.mesh, settings, quality=False,
                         progress=lambda f: _report(progress, "pattern", f))
    timings["pattern"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    _report(progress, "refine")
    ref = refine_points(tess, res.topology, res.tri, res.bary, res.points, res.normals,
                 settings.normals, settings.invert_normals)
    timings["refine"] = time.perf_counter() - t2

    _report(progress, "quality")
    measure = functools.partial(_measure, tess, res, ref, settings, labels, check)
    pending = None
    if quality_beside:
        pool = ThreadPoolExecutor(max_workers=1)
        pending = pool.submit(_timed, measure)
        pool.shutdown(wait=False)            # the thread ends with its one task
        q = detail = flatten = None
        timings["quality"] = 0.0
    else:
        (q, detail, flatten), timings["quality"] = _timed(measure)
    timings["total"] = _total(timings)

    tess_info = tess.summary()
    tess_info["area_mm2"] = area
    tess_info["per_face"] = tess.report["per_face"]
    return CadPatternResult(ref.points, ref.normals,
                            np.asarray(res.face_ids if res.face_ids is not None else ref.face),
                            list(labels), res.row, res.chain, q, timings, tess_info, res, settings,
                            refinement=ref.info,
                            info={"engine": res.info, "engine_timings": res.timings},
                            quality_detail=detail, flatten=flatten,
                            face_areas={k: float(f.Area) for k, f in enumerate(face_list)},
                            pending=pending)


def _tessellate(face_list, labels, settings, area, points):
    """The :class:`Tessellation` of the faces: the settings' deflections or the defaults, the
    angular one kept within the triangle budget of about ``points`` points
    (:func:`.mesh_budget.choose`, which stops a run that cannot fit, before meshing)."""
    user_set = settings.deflection is not None
    deflection = (float(settings.deflection) if user_set
                  else default_deflection(settings.pitch, area))
    user_angle = settings.angular_deflection
    angle, budget_info = mesh_budget.choose(
        face_list, deflection, points, None if user_angle is None else math.radians(user_angle))
    tess = tessellate_faces(face_list, deflection, angle, labels, user_set)
    tess.report.update(budget_info)
    return tess


def _measure(tess, res, ref, settings, labels, check):
    """(figures, QualityDetail, ArcLength) of refined points: the uniformity figures, the
    hole regions named on their faces, OCC's independent check of ``check`` points."""
    from ..engine import quality as quality_mod

    exact = {"deviation": ref.deviation, "normal_error_deg": ref.normal_error_deg}
    q, detail = quality_mod.measure_detailed(ref.points, settings.pitch, res.topology,
                                             exact=exact, tri=res.tri,
                                             layout=coverage_layout(settings.layout_used))
    flatten = ArcLength(tess, res.topology)
    name_regions(flatten, q, detail, labels)
    if (check is None or check > 0) and len(ref.points):
        summary, _ = check_points(ref.points, ref.normals, ref.face, ref.orientation, tess.faces,
                                  count=check, face_count=min(check or CHECK_FACE_POINTS,
                                                              CHECK_FACE_POINTS),
                                  seconds=None if check is None else CHECK_SECONDS)
        q["exact_check"] = summary
        # The figures a designer reads: the worse of the per-point measure and OCC's check.
        for key, ck in (("deviation_max", "deviation_max_mm"),
                        ("normal_error_max_deg", "normal_error_max_deg")):
            if summary.get(ck) is not None:
                q[key] = max(q.get(key) or 0.0, summary[ck])
    q["offset_max_mm"] = ref.info["offset_max_mm"]
    q["normal_mode"] = settings.normals
    return q, detail, flatten


@blas_threads.one_thread
def pattern_mesh(mesh, settings, source=None, _timings=None, progress=None):
    """Pattern a :class:`engine.TriMesh` (an STL/VRML file): no refinement, face_labels ["mesh"]."""
    timings = dict(_timings or {})
    timings.setdefault("load", 0.0)
    t1 = time.perf_counter()
    _report(progress, "pattern")
    res = engine.pattern(mesh, settings, quality=True,
                         progress=lambda f: _report(progress, "pattern", f))
    timings["pattern"] = time.perf_counter() - t1 - res.timings.get("quality", 0.0)
    timings["tessellate"] = 0.0
    timings["refine"] = 0.0
    timings["quality"] = res.timings.get("quality", 0.0)
    timings["total"] = _total(timings)
    q = dict(res.quality)
    q["normal_mode"] = res.info.get("normal_mode")
    n = len(res.points)
    tess_info = {"deflection_mm": None, "deflection_source": "mesh file",
                 "area_mm2": float(mesh.area()),
                 "triangles": int(res.topology.mesh.n_triangles),
                 "vertices": int(res.topology.mesh.n_vertices), "faces": 1}
    return CadPatternResult(res.points, res.normals, np.zeros(n, dtype=np.int64), ["mesh"],
                            res.row, res.chain, q, timings, tess_info, res, settings,
                            refinement=None, source=source, info={"engine": res.info},
                            quality_detail=res.quality_detail)


def pattern_file(path, settings, faces="all", check=CHECK_POINTS, progress=None,
                 quality_beside=False):
    """Pattern the selected faces of a CAD file, or a whole STL/VRML mesh.

    path: .step/.stp/.iges/.igs/.brep/.brp/.FCStd or .stl/.wrl/.vrml/.wrz;
    faces: face spec (see :func:`~.faces.select_faces`), ``"all"`` by default;
    mesh files accept only ``"all"``; quality_beside: see :func:`pattern_faces` (a mesh's
    report is made at once).  Returns :class:`CadPatternResult`.
    """
    name = os.fspath(path)
    t0 = time.perf_counter()
    kind = file_kind(name)
    if kind == "mesh":
        if faces not in (None, "all", "*", ["all"]):
            raise MicroPatternError("%s: a mesh file has no faces to select; leave the face "
                                    "selection at all (got %r)" % (name, faces))
        mesh = engine.read_mesh(name)
        return pattern_mesh(mesh, settings, source=name,
                            _timings={"load": time.perf_counter() - t0}, progress=progress)
    model = load_cad(name)
    chosen = select_faces(model, faces)
    out = pattern_faces(chosen, settings, check=check, _timings={"load": time.perf_counter() - t0},
                        progress=progress, quality_beside=quality_beside)
    out.source = name
    return out


def _bbox(bb):
    return [bb.XMin, bb.YMin, bb.ZMin, bb.XMax, bb.YMax, bb.ZMax]


def tight_box(shape):
    """The smallest axis-aligned box of ``shape`` (a FreeCAD BoundBox, mm): ``BoundBox`` holds
    the surfaces' control points and tolerances (a Ø40 cylinder with a 3 mm fillet read
    ±21.65 mm, a torus 1 mm too big a side), what a machinist sizes stock and fixtures by
    must not be; ``optimalBoundingBox`` measures the geometry itself."""
    try:
        return shape.optimalBoundingBox()
    except Exception:  # noqa: BLE001 - a shape OpenCASCADE cannot bound exactly
        return shape.BoundBox


def surface_type(face):
    """Class name of a face's surface (``Plane``, ``Cylinder``, ``BSplineSurface``...)."""
    try:
        return type(face.Surface).__name__
    except Exception:  # noqa: BLE001 - a surface FreeCAD cannot wrap
        return "unknown"


def describe_file(path):
    """What a file holds, for the ``info`` command (JSON-serialisable dict).

    CAD files: kind, objects (name, label, type, faces, final) and one entry
    per face (index, name to use in a face spec, object, surface type,
    orientation, area mm², bbox [xmin, ymin, zmin, xmax, ymax, zmax]), total
    area and bbox.  Meshes: triangles, vertices (welded), area, bbox.
    """
    name = os.fspath(path)
    kind = file_kind(name)
    if kind == "mesh":
        mesh = engine.read_mesh(name)
        topo = engine.build_topology(mesh)
        b = topo.mesh.bounds()
        return {"path": name, "kind": "mesh", "triangles": int(topo.mesh.n_triangles),
                "vertices": int(topo.mesh.n_vertices), "input_triangles": int(mesh.n_triangles),
                "area_mm2": float(topo.mesh.area()), "bbox": [float(c) for c in b.ravel()],
                "boundary_edges": int(topo.report["boundary_edges"]),
                "nonmanifold_edges": int(topo.report["nonmanifold_edges"])}
    model = load_cad(name)
    objects, faces = [], []
    finals = {id(o) for o in final_objects(model)}
    bb = None
    area = 0.0
    for obj in model.objects:
        final = id(obj) in finals
        objects.append({"name": obj.name, "label": obj.label, "type": obj.type_id,
                        "faces": len(obj.faces), "final": final})
        for k, f in enumerate(obj.faces):
            faces.append({"index": k + 1,
                          "name": (("%s.Face%d" % (obj.name, k + 1)) if obj.name
                                   else "Face%d" % (k + 1)),
                          "object": obj.name, "surface": surface_type(f),
                          "orientation": f.Orientation, "area_mm2": float(f.Area),
                          "bbox": _bbox(tight_box(f))})
        if final:
            area += float(obj.shape.Area)
            obb = tight_box(obj.shape)
            bb = obb if bb is None else bb.united(obb)
    return {"path": name, "kind": model.kind, "objects": objects, "faces": faces,
            "n_faces": len(faces), "area_mm2": area, "bbox": _bbox(bb) if bb is not None else None}

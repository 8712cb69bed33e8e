"""Pattern a job's input: CAD files through the CAD layer, meshes read by the engine first.

The result of either layer becomes one :class:`Outcome`, which the rest of
the run (machine angles, CSV, report) reads.
"""

import os
import time

from freecad_micropattern.engine.errors import MeshReadError, MicroPatternError

from . import cad_layer


class Outcome:
    """What a pattern run produced, whichever layer made it.

    ``points`` and ``normals`` are (n, 3) float64 (mm, unit vectors);
    ``face_ids`` (n,) ints or None; ``bounds`` [[xmin, ymin, zmin],
    [xmax, ymax, zmax]] in mm or None; ``pipeline`` "cad" or "engine"; ``detail`` the
    quality computation's :class:`QualityDetail` (or None) and ``map_panels()`` the faces
    laid flat for the uniformity map (or None).  ``pending``: the CAD result whose quality
    report is still being made (quality, detail and area are filled by :meth:`finish`).
    """

    def __init__(self, points, normals, face_ids=None, face_labels=None, row=None, chain=None,
                 quality=None, timings=None, tessellation=None, info=None, settings=None,
                 direction=None, area=None, bounds=None, pipeline="engine", detail=None,
                 map_panels=None):
        self.points = points
        self.normals = normals
        self.face_ids = face_ids
        self.face_labels = face_labels
        self.row = row
        self.chain = chain
        self.quality = quality or {}
        self.timings = timings or {}
        self.tessellation = tessellation or {}
        self.info = info or {}
        self.settings = settings
        self.direction = direction
        self.area = area
        self.bounds = bounds
        self.pipeline = pipeline
        self.detail = detail
        self.map_panels = map_panels
        self.pending = None

    def finish(self, raise_errors=True):
        """Wait for a CAD run's quality report, made in a thread while the machine is solved
        and the CSV written (``cad.pattern_file(..., quality_beside=True)``), and take its
        figures, detail, area and timings; nothing when there is none.  Raises what the
        report raised, unless ``raise_errors`` is False (another error is on its way: only
        the thread's end is waited for)."""
        result, self.pending = self.pending, None
        if result is None:
            return
        try:
            result.finish()
        except BaseException:
            if raise_errors:
                raise
            return
        self.quality = dict(result.quality)
        self.detail = result.quality_detail
        self.area = result.area
        for key in ("quality", "total"):
            self.timings[key] = result.timings[key]


def _outcome(result, job, pipeline, extra_timings=None):
    """An :class:`Outcome` from an engine ``PatternResult`` or a ``CadPatternResult``.

    Both results have the same attribute names (points, normals, face_ids,
    face_labels, row, chain, direction, quality, timings, info, settings,
    tessellation, bounds, area).
    """
    import numpy as np

    timings = dict(extra_timings or {})
    timings.update(result.timings)
    direction = result.direction
    pending = getattr(result, "pending", None) is not None
    outcome = Outcome(np.asarray(result.points, float).reshape(-1, 3),
                      np.asarray(result.normals, float).reshape(-1, 3),
                      result.face_ids, result.face_labels, result.row, result.chain,
                      None if pending else dict(result.quality), timings,
                      dict(result.tessellation), dict(result.info),
                      result.settings or job.settings,
                      None if direction is None else np.asarray(direction, float).tolist(),
                      result.area, result.bounds, pipeline,
                      getattr(result, "quality_detail", None),
                      getattr(result, "map_panels", None))
    if pending:
        outcome.pending = result
    return outcome


def across(bounds):
    """The diagonal of a bounding box [[xmin, ymin, zmin], [xmax, ymax, zmax]] (mm)."""
    import numpy as np

    lo, hi = np.asarray(bounds, float)
    return float(np.linalg.norm(hi - lo))


def pitch_too_large(pitch, size):
    """The error for a pitch (mm) not smaller than the surface's diagonal ``size`` (mm)."""
    return MicroPatternError("pitch %g mm is larger than the surface (%.4g mm across): no points "
                             "were placed" % (pitch, size))


def _read_mesh_file(job, progress):
    """The engine mesh of a mesh job (any file the CAD layer does not read)."""
    from freecad_micropattern.engine import read_mesh

    if job.faces.lower() not in ("all", "*"):
        raise MicroPatternError("%s: a mesh file has no faces to select; it is patterned as a "
                                "whole (leave --faces at all, got %r)" % (job.input, job.faces))
    with progress.stage("reading %s" % os.path.basename(job.input)):
        try:
            return read_mesh(job.input)
        except MeshReadError as exc:
            if cad_layer.is_mesh(job.input):
                raise
            raise MicroPatternError("%s; CAD files are read by their extension: .step/.stp, "
                                    ".iges/.igs, .brep/.brp, .FCStd" % exc) from exc


def _pattern_mesh_file(job, progress, cad):
    from freecad_micropattern.engine import pattern

    t = time.perf_counter()
    mesh = _read_mesh_file(job, progress)
    timings = {"read": time.perf_counter() - t}
    bounds = [list(map(float, r)) for r in mesh.bounds()]
    size = across(bounds)
    if job.settings.pitch >= size:      # fail fast, before the heavy work
        raise pitch_too_large(job.settings.pitch, size)
    with progress.stage("patterning %d triangles" % mesh.n_triangles):
        if cad is not None and hasattr(cad, "pattern_mesh"):
            result = cad.pattern_mesh(mesh, job.settings, source=job.input,
                                      progress=progress.percent)
            pipeline = "cad"
        else:
            result = pattern(mesh, job.settings)
            pipeline = "engine"
    outcome = _outcome(result, job, pipeline, timings)
    if pipeline == "engine":
        outcome.tessellation = dict(source="mesh file", **outcome.tessellation)
    return outcome


def compute_pattern(job, progress):
    """Pattern ``job``: CAD files through the CAD layer, meshes read here first.

    Meshes are read by the engine (a fast size check before the heavy work)
    and patterned by the CAD layer's ``pattern_mesh`` when it is available,
    else by ``engine.pattern``.  Returns an :class:`Outcome`.
    """
    cad, reason = cad_layer.load_cad_layer()
    if not cad_layer.is_cad(job.input):
        outcome = _pattern_mesh_file(job, progress, cad)
        if cad is None:
            outcome.info.setdefault("cad_layer", "not available: %s" % reason)
        return outcome
    if cad is None:
        raise cad_layer.cad_unavailable(job.input, reason)
    t = time.perf_counter()
    with progress.stage("patterning %s" % os.path.basename(job.input)):
        # the quality report made in a thread while run.py solves the machine and writes
        # the CSV (they do not need it; the glass at 0.1 mm: the report and those two stages
        # 1.6-2.0 s one after the other, 1.3-1.7 s side by side, measured once)
        result = cad.pattern_file(job.input, job.settings, faces=job.faces,
                                  progress=progress.percent, quality_beside=True)
    outcome = _outcome(result, job, "cad")
    outcome.timings.setdefault("read", outcome.timings.get("load", 0.0))
    outcome.timings["cad_total"] = time.perf_counter() - t
    return outcome

"""``pattern(mesh, settings)``: the engine's one entry point."""

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Optional, Union

import numpy as np

from . import blas_threads, layouts, methods, run_start
from .area_moments import area_covariance
from .errors import SettingsError
from .mesh import TriMesh
from .normals import normals_at, normals_on_segments, vertex_normals
from .samples import drop_near_boundary
from .settings import Settings, parse_direction
from .topology import Topology, build_topology


@dataclass
class PatternResult:
    """A pattern on a mesh.

    points:    (N, 3) float64 mm.
    normals:   (N, 3) float64 unit vectors (orientation: mesh winding, or
               flipped by ``invert_normals``).
    tri:       (N,) int64 triangle of each point in ``topology.mesh``.
    bary:      (N, 3) float64 barycentric coordinates in that triangle
               (computed on first access).
    face_ids:  (N,) int64 CAD face index of each point, or None.
    row:       (N,) int64 row (slicing level) of each point.
    chain:     (N,) int64 chain of each point.
    direction: (3,) float64 slicing direction used (None for ``direct``).
    quality:   dict of the quality figures (``quality.measure``).
    timings:   dict of seconds per stage.
    info:      dict of counts (levels, chains, topology report, candidates tried).
    settings:  the :class:`Settings` used.
    topology:  the :class:`Topology` the points lie on.
    quality_detail: the :class:`~.quality.QualityDetail` the figures came from (per-point
               spacing, hole samples and regions), None without the quality report.
    """

    points: np.ndarray
    normals: np.ndarray
    tri: np.ndarray
    samples: object
    face_ids: object
    row: np.ndarray
    chain: np.ndarray
    direction: object
    quality: dict
    timings: dict
    info: dict
    settings: Settings
    topology: Topology = field(repr=False, default=None)
    quality_detail: object = field(repr=False, default=None)

    @property
    def bary(self):
        return self.samples.bary

    @property
    def count(self):
        """Number of points N."""
        return len(self.points)

    # The names below are shared with ``cad.run.CadPatternResult``, so a caller
    # reads either result the same way.
    face_labels = None      #: a mesh has no named faces

    @property
    def tessellation(self):
        """The mesh the points lie on: ``{"triangles": int, "vertices": int}``."""
        mesh = self.topology.mesh
        return {"triangles": int(mesh.n_triangles), "vertices": int(mesh.n_vertices)}

    @property
    def bounds(self):
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]] (mm) of the mesh the points lie on."""
        return [[float(c) for c in row] for row in self.topology.mesh.bounds()]

    @property
    def area(self):
        """Area (mm²) of the patterned surface."""
        area = self.quality.get("area_mm2")
        return float(self.topology.mesh.area()) if area is None else float(area)

    def map_panels(self):
        """The faces laid flat for the uniformity map (:func:`.flat_map.panels`; a mesh is
        projected face by face); needs the quality report."""
        from . import flat_map

        if self.quality_detail is None:
            raise SettingsError("the uniformity map needs the quality report of the run")
        return flat_map.panels(self.topology, self.settings.pitch, self.points, self.tri,
                               self.quality_detail)


def topology_vertex_normals(topology):
    """Vertex normals of a topology's mesh, computed once and kept on it."""
    vn = getattr(topology, "_vertex_normals", None)
    if vn is None:
        vn = vertex_normals(topology.mesh)
        topology._vertex_normals = vn
    return vn


def topology_area(topology):
    """Area of a topology's mesh (mm²), computed once and kept on it."""
    a = getattr(topology, "_area", None)
    if a is None:
        a = topology.mesh.area()
        topology._area = a
    return a


def estimate_points(area, settings):
    """Rough number of points a run will make: area / d²."""
    return float(area) / (settings.pitch ** 2)


#: Two candidate directions closer than this (degrees) make the same pattern.
SAME_DIRECTION_DEG = 1.0
#: Two principal axes whose variances differ by less than this share of the largest are
#: the same (their directions are arbitrary in their plane).
EQUAL_AXES = 1e-3


def candidate_directions(topology):
    """Directions tried by ``direction="auto"``: the surface's own axes, (k, 3) float64.

    The directions of the straight parts of its boundary (:func:`_boundary_lines`) and the
    principal axes of its area (:func:`.area_moments.area_covariance`), each snapped to the world
    axis within :data:`SAME_DIRECTION_DEG` of it (an axis-aligned part gets exact x, y, z
    rows) and signed so its largest component is positive.  Where two axes are the same
    (within :data:`EQUAL_AXES` of each other's spread: a surface of revolution, a square)
    any pair in their plane is one, so the world axes nearest that plane are used there.
    The candidates so turn with the part, and so does its pattern (tests/test_orientation.py
    turns parts by odd angles about odd axes; with world x, y, z among the candidates, a
    part turned 30° about x got straight rows along a world axis that crossed its top
    obliquely, 1.4 % fewer points).
    """
    vals, vecs = np.linalg.eigh(area_covariance(topology.mesh))
    if not np.all(np.isfinite(vals)):
        return np.eye(3)
    axes = [vecs[:, i] for i in range(3)]
    scale = max(float(vals.max()), 1e-300)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        if abs(vals[i] - vals[j]) <= EQUAL_AXES * scale:
            k = 3 - i - j                          # the distinct axis, normal to the pair
            axes = _pair_from_world(axes[k], k)
            break
    out = []
    for v in axes + _boundary_lines(topology):
        v = v / np.linalg.norm(v)
        world = int(np.argmax(np.abs(v)))
        if abs(v[world]) >= np.cos(np.radians(SAME_DIRECTION_DEG)):
            v = np.eye(3)[world]
        v = v if v[int(np.argmax(np.abs(v)))] > 0 else -v
        if all(abs(v @ c) < np.cos(np.radians(SAME_DIRECTION_DEG)) for c in out):
            out.append(v)
    return np.array(out)


def _boundary_lines(topology, count=2, share=0.1):
    """Up to ``count`` unit directions of the straight parts of the surface's boundary: the
    1° bins of boundary segment directions holding at least ``share`` of its length, largest
    first (a block top's edges; none on a round face)."""
    seg = topology.boundary_segments()
    if len(seg) == 0:
        return []
    vec = seg[:, 1] - seg[:, 0]
    length = np.linalg.norm(vec, axis=1)
    ok = length > 0
    vec, length = vec[ok] / length[ok, None], length[ok]
    vec = np.where((vec[np.arange(len(vec)), np.argmax(np.abs(vec), axis=1)] < 0)[:, None],
                   -vec, vec)
    theta = np.degrees(np.arccos(np.clip(vec[:, 2], -1.0, 1.0)))
    phi = np.degrees(np.arctan2(vec[:, 1], vec[:, 0])) % 360.0
    key = np.floor(theta).astype(np.int64) * 360 + np.floor(phi).astype(np.int64)
    keys, inverse = np.unique(key, return_inverse=True)
    weight = np.bincount(inverse, weights=length)
    out = []
    for b in np.argsort(-weight)[:count]:
        if weight[b] < share * length.sum():
            break
        mean = (vec[inverse == b] * length[inverse == b, None]).sum(axis=0)
        out.append(mean / np.linalg.norm(mean))
    return out


def _pair_from_world(normal, k):
    """Three axes: ``normal`` (the k-th) and, in the plane normal to it, the world axis that
    lies most in that plane, projected, and its perpendicular."""
    normal = normal / np.linalg.norm(normal)
    world = np.eye(3)[int(np.argmin(np.abs(normal)))]
    a = world - (world @ normal) * normal
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    pair = [a, b]
    return [normal if i == k else pair.pop(0) for i in range(3)]


def direction_score(quality):
    """Higher is better: coverage × within5 × (1 − holes), the points that are a pitch from
    their neighbour, less the holes.

    Within ±5 % counts crowded points as misses, and also the ones a little too far or a
    little too near (0.9–0.95 d) where rows meet: on a flat face, rows advancing along its
    normal are nested loops from its boundary meeting in the middle, and they cover a little
    more than straight rows (96 % against 94 % on a 60 × 5 side face) with 7.5 % of their
    points off the pitch; coverage × (1 − crowded) chose them.  (1 − crowded) is used when
    there is no within5 figure (fewer than two points).
    """
    cov = quality.get("coverage") or 0.0
    within = quality.get("within5")
    on_pitch = (1.0 - (quality.get("crowded") or 0.0)) if within is None else within
    holes = quality.get("holes") or 0.0
    return cov * on_pitch * (1.0 - holes)


def _run_method(topology, settings, direction, method=None, pitch=None, cache=None):
    from . import surface_rows

    d = settings.pitch if pitch is None else pitch
    # a candidate evaluated at a coarser pitch keeps the margin in proportion (at the real
    # pitch it is the user's margin: the best candidate's points may be the result)
    m = settings.margin_mm * d / settings.pitch
    mode = settings.placement
    method = settings.method if method is None else method
    layout = settings.layout_used
    if method == "direct":
        return methods.direct(topology, d, m)
    if method == "slicing":
        return methods.slicing(topology, direction, d, m, mode)
    # the rows' own rule keeps m only at chain ends (along the row): points nearer the
    # boundary than m across it (rows oblique to an edge) are left out, as on geodesic rows
    if method == "slicing-chain":
        return drop_near_boundary(methods.slicing_chain(topology, direction, d, m, mode,
                                                        layout), topology, m)[0]
    if method == "slicing-chain-modified":
        cut = parse_direction(settings.cut_direction, "cut_direction")
        return drop_near_boundary(methods.slicing_chain_modified(topology, direction, d, m, mode,
                                                                 cut), topology, m)[0]
    if method == "geodesic":
        return surface_rows.geodesic_rows(topology, direction, d, m, layout if layout != "rows" or
                                          settings.layout == "rows" else "square",
                                          settings.seed, cache=cache,
                                          refine_length=refine_length(topology, settings))
    raise SettingsError("unknown method %r" % method)


def refine_length(topology, settings):
    """Longest mesh edge (mm) the geodesic rows are found on: twice the pitch candidates are
    compared at for big runs (:func:`budget_pitch`), so the field varies inside long CAD
    triangles, the refined copy does not grow with a finer pitch (and is capped, see
    ``surface_rows.REFINED_TRIANGLES``), and one distance field serves the candidates and
    the result."""
    return 2.0 * budget_pitch(topology_area(topology), settings.pitch)


AUTO_METHODS = ("geodesic", "slicing-chain", "slicing-chain-modified")

#: Candidates are compared at a coarser pitch d_eval only when it is more than this many
#: times the run's d: three candidates at d (N points each) cost less than three at d_eval
#: (N (d / d_eval)² each) and the result made again at d (N) while (d_eval / d)² < 1.5.
COARSER_FROM = float(np.sqrt(1.5))


def budget_pitch(area, pitch, budget=40000):
    """The run's pitch d mm, or the coarser one that puts ~``budget`` points on ``area``
    mm²."""
    return max(pitch, float(np.sqrt(area / budget)))


def evaluation_pitch(area, pitch, budget=40000):
    """Pitch used to compare candidates: the real one, or coarser for big runs.

    Quality figures are ratios, so a pattern of ~``budget`` points ranks candidates as well
    as one of millions, at a fraction of the cost; the coarser pitch is used only where it
    saves work (:data:`COARSER_FROM`: the 47 k glass at 0.5 mm, 48 000 points, compared
    its candidates at 0.55 mm and then made the winner again).
    """
    coarse = budget_pitch(area, pitch, budget)
    return coarse if coarse > COARSER_FROM * pitch else float(pitch)


@blas_threads.one_thread
def pattern(mesh: Union[TriMesh, Topology], settings: Settings, quality: bool = True,
            progress: Optional[Callable[[float], None]] = None) -> "PatternResult":
    """Place a uniform pattern of points on a mesh.

    Parameters
    ----------
    mesh : TriMesh or Topology
        The mesh (vertices in mm) raw, as read, or a prepared :class:`Topology`.
    settings : Settings
        Pitch (mm), method, direction...
    quality : bool
        Compute the quality report (``False`` skips it, for speed).
    progress : callable or None
        ``progress(fraction)`` (0-1), called as candidates are tried and stages end.

    Returns
    -------
    PatternResult
        points (N, 3) float64 mm, normals (N, 3) unit, quality, timings (s), info.

    Raises
    ------
    SettingsError
        Before any work, when the run would exceed ``settings.max_points``.
    TopologyError
        When the mesh cannot be patterned as it is.
    """
    timings = {}
    t0 = time.perf_counter()
    topology = mesh if isinstance(mesh, Topology) else build_topology(mesh)
    timings["topology"] = time.perf_counter() - t0
    area = topology_area(topology)
    est = estimate_points(area, settings)
    if est > settings.max_points:
        raise SettingsError(
            "pitch %g mm on %.6g mm² would make about %.3g points, more than the limit of %d; "
            "use a larger pitch or raise max_points" % (settings.pitch, area, est,
                                                         settings.max_points))
    tell = _teller(progress)
    t1 = time.perf_counter()
    mode = "facet" if settings.normals == "facet" else "smooth"
    normals_ahead = _vertex_normals_ahead(topology, mode)
    layout_q = layouts.coverage_layout(settings.layout_used)
    cache = {}
    if quality:
        _report_samples_ahead(topology, settings, cache)
    best, candidates = _choose(topology, settings, area, layout_q, cache, tell, quality)
    _, method_used, direction, samples, measured = best
    q, detail = measured if measured is not None else (None, None)
    tell(0.7)
    if samples is None:
        samples = _run_method(topology, settings, direction, method_used, None, cache)
    timings["place"] = time.perf_counter() - t1
    tell(0.85)

    if normals_ahead is not None:
        normals_ahead.result()              # kept on the topology
    report = quality and q is None          # else made with the candidate, or not asked for
    normals, q_made, detail_made = _normals_and_report(topology, samples, settings, mode,
                                                       report, layout_q, timings, cache)
    if report:
        q, detail = q_made, detail_made
    face_ids = topology.mesh.face_ids[samples.tri] if topology.mesh.face_ids is not None else None
    info = dict(samples.info)
    info["topology"] = topology.report
    info["normal_mode"] = mode
    info["method"] = method_used
    info["layout"] = settings.layout_used
    if candidates:
        info["candidates"] = candidates
    timings["total"] = time.perf_counter() - t0
    return PatternResult(samples.points, normals, samples.tri, samples, face_ids,
                         samples.row, samples.chain,
                         None if direction is None else np.asarray(direction, float),
                         q if quality else {}, timings, info, settings, topology,
                         detail if quality else None)


def _report_samples_ahead(topology, settings, cache):
    """With the direction fixed (no start of :func:`.run_start.start` to make them), the
    report's surface samples (they depend on neither the direction nor the points) started
    in a thread, into ``cache``, while the points are placed; with method "auto" the
    methods' ranking report may be the run's instead (runs under ~3 300 points, whose
    samples cost little)."""
    if settings.direction_vector() is not None:
        from . import quality as quality_mod

        quality_mod.hole_samples_ahead(settings.pitch, topology, cache=cache)


def _vertex_normals_ahead(topology, mode):
    """A future of :func:`topology_vertex_normals` computed in a thread while the points are
    placed (they do not depend on them), or None: facet normals, one core, or made already."""
    if mode != "smooth" or (os.cpu_count() or 1) < 2 or \
            getattr(topology, "_vertex_normals", None) is not None:
        return None
    pool = ThreadPoolExecutor(max_workers=1)
    future = pool.submit(topology_vertex_normals, topology)
    pool.shutdown(wait=False)               # the thread ends with its one task
    return future


def _normals_and_report(topology, samples, settings, mode, report, layout_q, timings,
                        cache=None):
    """(normals (N, 3), quality figures or None, QualityDetail or None) of the final samples;
    the normals, then with ``report`` the quality report (one after the other: each splits
    its work between the cores already, and the normals in a thread beside the report only
    shared them; 467 k triangles: 1.5-1.8 s with the thread, 1.47-1.66 s without, measured
    in one session, not in make bench).  timings gets "normals" and "quality" (s)."""
    def timed_normals():
        t = time.perf_counter()
        out = _normals(topology, samples, settings, mode)
        timings["normals"] = time.perf_counter() - t
        return out

    normals = timed_normals()
    if not report:
        timings["quality"] = 0.0
        return normals, None, None
    from . import quality as quality_mod

    t = time.perf_counter()
    q, detail = quality_mod.measure_detailed(samples.points, settings.pitch, topology,
                                             layout=layout_q, tri=samples.tri, cache=cache)
    timings["quality"] = time.perf_counter() - t
    return normals, q, detail


def _teller(progress):
    """``tell(fraction)``: progress(fraction) that never lets a broken display stop the work."""
    def tell(fraction):
        if progress is not None:
            try:
                progress(fraction)
            except Exception:           # a broken display must not stop the work
                pass
    return tell


def _tried(topology, settings):
    """The (method, direction or None) pairs to try, without repeats."""
    fixed = settings.direction_vector()
    method_list = AUTO_METHODS if settings.method == "auto" else (settings.method,)
    if fixed is not None:
        dirs = [np.asarray(fixed, float)]
    else:
        dirs = list(candidate_directions(topology))
    tried = [(meth, None if meth == "direct" else u) for meth in method_list
             for u in (dirs if meth != "direct" else [None])]
    if method_list == ("direct",):
        tried = [("direct", None)]
    seen = set()
    return [t for t in tried if (t[0], None if t[1] is None else tuple(t[1])) not in seen
            and not seen.add((t[0], None if t[1] is None else tuple(t[1])))]


def _choose(topology, settings, area, layout_q, cache, tell, report=True):
    """(best, candidates): the best (score, method, direction, samples, (quality, detail)) and the
    report of every candidate tried (samples/quality None unless made at the real pitch).

    Candidates are independent: with two cores or more they are evaluated at once in
    threads, up to :data:`CANDIDATE_THREADS` (the surface distance, the nearest-point searches
    and numpy's large array operations run without the GIL); the shared refined copy of the
    mesh is made first, once."""
    from . import quality as quality_mod

    parallel = (os.cpu_count() or 1) > 1
    d_eval = evaluation_pitch(area, settings.pitch)
    if parallel:
        # the directions (the area's principal axes) found while what the candidates share
        # is made (run_start.start)
        tried = run_start.start(topology, settings, area, d_eval,
                                refine_length(topology, settings), report, cache,
                                lambda: _tried(topology, settings))
    else:
        tried = _tried(topology, settings)
    if len(tried) <= 1:
        return (0.0, tried[0][0], tried[0][1], None, None), []
    done = []

    def evaluate(candidate):
        meth, u = candidate
        samples = _run_method(topology, settings, u, meth, d_eval, cache)
        # ranking candidates needs fewer samples than the report (at most 100 000)
        measured = quality_mod.measure_detailed(
            samples.points, d_eval, topology, layout=layout_q,
            hole_samples=run_start.ranking_samples(area, d_eval), tri=samples.tri, cache=cache)
        done.append(candidate)
        tell(0.7 * len(done) / len(tried))
        return samples, measured

    workers = min(len(tried), CANDIDATE_THREADS) if parallel else 1
    tell(0.0)
    if workers > 1:
        run_start.shared_first(topology, settings, tried, refine_length(topology, settings),
                               cache)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(evaluate, tried))
    else:
        results = [evaluate(c) for c in tried]
    candidates = []
    for (meth, u), (samples, measured) in zip(tried, results):
        q = measured[0]
        candidates.append({"method": meth,
                           "direction": None if u is None else [float(c) for c in u],
                           "pitch_mm": d_eval, "points": int(len(samples.points)),
                           "coverage": q["coverage"], "within5": q["within5"],
                           "holes": q["holes"], "crowded": q["crowded"],
                           "score": direction_score(q)})
    i = _winner(candidates)
    meth, u = tried[i]
    samples, measured = results[i]
    best = (candidates[i]["score"], meth, u, samples if d_eval == settings.pitch else None,
            measured if run_start.ranked_as_reported(area, d_eval, settings.pitch) else None)
    return best, candidates


#: Candidates scoring within this share of the best are a tie ...
SCORE_TIE = 0.01


def _winner(candidates):
    """Index of the chosen candidate: the highest score, unless another within ``SCORE_TIE``
    of it leaves at least ``HOLES_STEP`` less of the surface in holes (then the highest
    score among those).  Scores that close differ with the tessellation: a filleted plate's
    two best directions were 0.24 % apart as built and 0.8 % the other way round turned by
    23.7° on OpenCASCADE 7.8, and the pattern changed with the turn; the holes told them
    apart both times (0.05 % against 0.24 %).  Holes closer than a step are no reason to
    give up points (the seal ring's 0.018 % against 0.004 % would have cost 11 of 2 431),
    and are no reason either way: holes compared in rounded steps flipped the choice when
    one candidate's holes lay near half a step (a filleted block's 0.048 % or 0.083 % by
    how it was turned, against 0.005 %: a 1.8 % different pattern)."""
    top = max(range(len(candidates)), key=lambda i: (candidates[i]["score"], -i))
    best = candidates[top]["score"]

    def holes(i):
        return candidates[i]["holes"] or 0.0

    fewer = [i for i, c in enumerate(candidates) if c["score"] >= (1.0 - SCORE_TIE) * best
             and holes(i) <= holes(top) - HOLES_STEP]
    return max(fewer, key=lambda i: (candidates[i]["score"], -i)) if fewer else top


#: ... and a tied candidate wins only with at least this share of the surface less in holes
#: (the holes target is 0.5 %).
HOLES_STEP = 0.001


#: Candidates evaluated at once (threads, on a machine with two cores or more): the usual
#: three together even on two cores, since a third candidate run alone after the first two
#: left a core idle for a third of the time (467 k triangles at 0.1 mm: the default 9.3 ->
#: 7.8 s in one measurement with other work running, not in make bench; make bench's
#: *whole call* has the default).
CANDIDATE_THREADS = 3


def _normals(topology, samples, settings, mode):
    """(N, 3) unit normals at the samples: smooth (vertex normals) or facet."""
    if mode == "smooth" and samples.segs is not None:
        return normals_on_segments(topology, samples.segs, samples.seg, samples.frac,
                                   topology_vertex_normals(topology), settings.invert_normals)
    vn = topology_vertex_normals(topology) if mode == "smooth" else None
    return normals_at(topology.mesh, samples.tri, samples.bary, mode,
                      settings.invert_normals, vn)

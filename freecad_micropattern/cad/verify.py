"""Independent check of refined points against OpenCASCADE's own projection.

The refinement finds (u, v) by its own Gauss-Newton steps; here a sample of
the points is projected again with ``Surface.parameter`` (OCC's
Extrema-based projection, about 0.4 ms a point on a B-spline face), and the
distance to the surface point there and the angle between the point's
normal and ``face.normalAt`` there are measured.  ``distToShape`` against
the trimmed faces is measured on a smaller sample, so a point that left its
face's boundary shows up too.

OCC's projection costs what the surface does: 0.4 ms a point on a small B-spline, 0.4 s on
a 312 × 323-pole terrain (measured once: 500 points took 200 s of a 212 s run).  So a run can
give the check a time budget: the sample is visited in random order and the check stops,
after at least :data:`MIN_CHECKED` points, once the budget is spent; the report says how many
were measured.
"""

import time

import numpy as np

from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()


#: Points measured at least, whatever the time budget.
MIN_CHECKED = 8


def sample_indices(n, count, seed=0):
    """Sorted indices of ``count`` of ``n`` points (all when count >= n); same seed, same sample."""
    if count is None or count >= n:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=int(count), replace=False))


def check_points(points, normals, face, orientation, faces, count=500, face_count=100, seed=0,
                 seconds=None):
    """Deviation and normal error of a sample of points, measured by OCC.

    points (N, 3) mm, normals (N, 3), face (N,) index into ``faces``,
    orientation (N,) ±1: the normal a point should have is
    ``orientation · face.normalAt``.  count: points projected with
    ``Surface.parameter`` (None: all); face_count: points measured with
    ``distToShape`` against the compound of the faces (0: none); seconds: time budget of
    each of the two measures (None: none), a measure stops once it is spent (after at least
    :data:`MIN_CHECKED` points), ``stopped_by_time`` then true.
    Returns a JSON-serialisable dict (``deviation_max_mm``,
    ``normal_error_max_deg``, means, sample sizes, ``face_distance_max_mm``,
    seconds) and the per-point arrays ``(idx, deviation, normal_error_deg)``.
    """
    t0 = time.perf_counter()
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    idx = sample_indices(len(points), count, seed)
    if seconds is not None:             # a representative prefix when the time runs out
        idx = np.random.default_rng(seed).permutation(idx)
    dev = np.zeros(len(idx))
    err = np.zeros(len(idx))
    surfaces = {}
    stopped = False
    for j, i in enumerate(idx):
        if seconds is not None and j >= MIN_CHECKED and time.perf_counter() - t0 > seconds:
            idx, dev, err, stopped = idx[:j], dev[:j], err[:j], True
            break
        k = int(face[i])
        f = faces[k]
        s = surfaces.get(k)
        if s is None:
            s = surfaces[k] = f.Surface
        p = FreeCAD.Vector(*points[i])
        u, v = s.parameter(p)
        q = s.value(u, v)
        dev[j] = (q - p).Length
        try:
            ne = np.array(tuple(f.normalAt(u, v))) * orientation[i]
            c = float(np.clip(ne @ normals[i], -1.0, 1.0))
            cr = float(np.linalg.norm(np.cross(ne, normals[i])))
            err[j] = np.degrees(np.arctan2(cr, c))
        except Exception:  # noqa: BLE001 - normal undefined (a pole): not measurable here
            err[j] = np.nan
    out = {
        "method": "Surface.parameter + face.normalAt",
        "points": int(len(idx)),
        "of": int(len(points)),
        "stopped_by_time": stopped,
        "deviation_max_mm": float(dev.max()) if len(dev) else None,
        "deviation_mean_mm": float(dev.mean()) if len(dev) else None,
        "normal_error_max_deg": float(np.nanmax(err)) if np.any(np.isfinite(err)) else None,
        "normal_error_mean_deg": float(np.nanmean(err)) if np.any(np.isfinite(err)) else None,
    }
    if face_count:
        comp = Part.Compound(list(faces))
        fidx = sample_indices(len(points), face_count, seed + 1)
        t1 = time.perf_counter()
        dist = []
        for i in fidx:
            if seconds is not None and len(dist) >= MIN_CHECKED // 4 and \
                    time.perf_counter() - t1 > seconds:
                out["stopped_by_time"] = True
                break
            dist.append(Part.Vertex(FreeCAD.Vector(*points[i])).distToShape(comp)[0])
        out["face_distance_points"] = int(len(dist))
        out["face_distance_max_mm"] = float(max(dist)) if dist else None
    out["seconds"] = time.perf_counter() - t0
    return out, (idx, dev, err)

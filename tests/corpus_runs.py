"""Running the corpus (tests/data/corpus.py): every face, every face with its neighbours,
and a texture on each solid; shared by tests/test_corpus.py and ``make bench`` (corpus).

A selection is ``single`` (one face), ``tangent`` (a face and its neighbours, every shared
edge smooth: normals within 2°) or ``sharp``.  The spacing targets of issue 13: within ±5 %
≥ 0.95, crowded ≤ 0.5 %, holes ≤ 0.5 % (quality report figures, nearest neighbours along
the surface across sharp edges).
"""

import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "data"))
sys.path.insert(0, os.path.dirname(HERE))

from corpus import Part  # noqa: E402  (FreeCAD first)

from freecad_micropattern.cad import pattern_faces  # noqa: E402
from freecad_micropattern.cad.texture import TextureSpec, texture_solid  # noqa: E402
from freecad_micropattern.engine import Settings  # noqa: E402
from freecad_micropattern.engine.report import face_summary, faces_without_points  # noqa: E402

#: A join of two faces is smooth when their normals at the shared edge's middle are this close.
TANGENT_DEG = 2.0
#: A face may stay empty when fewer points than this fit farther than the margin (d/2) from
#: its boundary (a chamfer strip or the end ring of a tube at a coarse pitch).
EMPTY_ALLOWED_BELOW = 4.0


def interior_points(face, pitch):
    """About how many points fit on ``face`` farther than the default margin (d/2) from its
    boundary: (area - perimeter · d/2) / d², at least 0."""
    return max(0.0, face.Area - face.Length * 0.5 * pitch) / pitch ** 2


def meets_targets(q):
    """The issue's spacing targets on a quality report (dict)."""
    return ((q.get("within5") or 0) >= 0.95 and (q.get("crowded") or 0) <= 0.005
            and (q.get("holes") or 0) <= 0.005)


def _normal_at(face, point):
    u, v = face.Surface.parameter(point)
    return np.array(tuple(face.normalAt(u, v)))


def _smooth(face_a, face_b, edge):
    p = edge.valueAt(0.5 * (edge.FirstParameter + edge.LastParameter))
    try:
        na, nb = _normal_at(face_a, p), _normal_at(face_b, p)
    except Exception:  # noqa: BLE001 - a degenerate point: call it sharp
        return False
    return float(na @ nb) >= math.cos(math.radians(TANGENT_DEG))


def selections(shape):
    """[(kind, (face indices, 0-based))]: every face alone, then every face with the faces that
    share an edge with it (once per distinct set)."""
    faces = shape.Faces
    out = [("single", (i,)) for i in range(len(faces))]
    seen = set()
    for i, f in enumerate(faces):
        group, smooth = [i], True
        for j, g in enumerate(faces):
            if j == i:
                continue
            shared = [e for e in f.Edges if not getattr(e, "Degenerated", False)
                      and any(e.isSame(o) for o in g.Edges)]
            if shared:
                group.append(j)
                smooth &= all(_smooth(f, g, e) for e in shared)
        key = tuple(sorted(group))
        if len(key) > 1 and key not in seen:
            seen.add(key)
            out.append(("tangent" if smooth else "sharp", key))
    return out


def pattern_selection(shape, idx, points, **settings):
    """Pattern the faces ``idx`` at the pitch that gives about ``points`` points (default
    settings, or ``settings``); a dict of what was measured (figures, empty faces,
    deviation, time)."""
    faces = [("Face%d" % (k + 1), shape.Faces[k]) for k in idx]
    area = sum(f.Area for _, f in faces)
    pitch = math.sqrt(area / points)
    t = time.perf_counter()
    r = pattern_faces(faces, Settings(pitch=pitch, **settings))
    seconds = time.perf_counter() - t
    q = r.quality
    by_label = dict(faces)
    empty = [e for e in faces_without_points(face_summary(r)) or []
             if interior_points(by_label[e["label"]], pitch) >= EMPTY_ALLOWED_BELOW]
    return {"faces": [label for label, _ in faces], "pitch": pitch, "points": int(r.count),
            "quality": q, "empty": [e["label"] for e in empty], "seconds": seconds,
            "deviation": float(q.get("deviation_max") or 0.0), "result": r}


def texture_part(shape, points):
    """Spherical dimples (D = 0.4 d, depth 0.04 d) on the solid's largest curved face (its
    largest face when all are planar), from the product's own pattern; a dict (report,
    seconds) or None for a shape that is not one solid."""
    if len(shape.Solids) != 1:
        return None
    solid = shape.Solids[0]
    curved = [k for k, f in enumerate(solid.Faces) if type(f.Surface).__name__ != "Plane"]
    pool = curved or list(range(len(solid.Faces)))
    k = max(pool, key=lambda i: solid.Faces[i].Area)
    face = solid.Faces[k]
    pitch = math.sqrt(face.Area / points)
    r = pattern_faces([("Face%d" % (k + 1), face)], Settings(pitch=pitch))
    spec = TextureSpec(feature="sphere", diameter=0.4 * pitch, depth=0.04 * pitch)
    t = time.perf_counter()
    res = texture_solid(solid, r.points, r.normals, spec, faces=[face],
                        face_ids=np.zeros(r.count, dtype=np.int64))
    return {"face": "Face%d" % (k + 1), "surface": type(face.Surface).__name__,
            "points": int(r.count), "report": res.report, "shape": res.shape,
            "seconds": time.perf_counter() - t}


def read(path):
    """The part as a user brings it: its STEP file read back."""
    return Part.read(path)

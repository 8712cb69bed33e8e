"""`make bench` section *holes samples*: what the quality report's holes figure costs and sees
at fewer surface samples a point (issue 16 asks a 47 k report no dearer than its engine; the
report's cost is mostly the figure's samples, 30 a point).

On the whole-call section's 47 k glass mesh at d = 0.5 mm (slicing-chain, the pattern whose
engine the target compares with), single points far from the boundary and from the pattern's
own holes are taken out, 100 at a time at least 4 d apart; a taken point's hole is *seen* when
a hole sample of the report lies within 0.5 d of where the point was.  The report
(`quality.measure_detailed`, samples made in the call) is timed alone, the median over the
draws, beside the slicing-chain call without its report from the STL as read (the best of
five), the engine the target compares with.
"""

import os
import time

import numpy as np
from scipy.spatial import cKDTree

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Samples a point tried (the report's own figure first).
PER_POINT = (30, 15, 10, 6)
#: Draws of taken-out points, each of TAKEN points.
DRAWS = 4
TAKEN = 100
PITCH = 0.5


def _taken(points, candidates, rng):
    """(k,) int64 up to TAKEN of ``candidates`` at least 4 d apart."""
    keep = []
    for i in rng.permutation(candidates):
        if all(np.linalg.norm(points[i] - points[j]) > 4 * PITCH for j in keep):
            keep.append(i)
            if len(keep) == TAKEN:
                break
    return np.array(keep, dtype=np.int64)


def bench_holes(mesh_path, best_of, quick=False):
    """(markdown, rows) for the mesh at ``mesh_path`` (an STL); best_of: ``tools/bench.py``'s
    timer, ``best_of(fn, repeat) -> (seconds, fn's output)``."""
    from freecad_micropattern.engine import Settings, pattern, read_mesh
    from freecad_micropattern.engine import quality as Q
    from freecad_micropattern.engine.topology import build_topology

    raw = read_mesh(mesh_path)
    topo = build_topology(raw)
    chain = Settings(pitch=PITCH, direction="y", method="slicing-chain")
    pts = pattern(topo, chain, quality=False).points
    engine = best_of(lambda: pattern(raw, chain, quality=False), 5)[0]
    area = topo.mesh.area()
    far = Q.distance_to_boundary(pts, topo, Q.boundary_resolution(topo, PITCH)) > 2 * PITCH
    own = Q.measure_detailed(pts, PITCH, topo)[1].holes
    clear = cKDTree(own).query(pts, distance_upper_bound=2 * PITCH)[0] == np.inf \
        if len(own) else np.ones(len(pts), dtype=bool)
    candidates = np.flatnonzero(far & clear)
    rows = []
    for per_point in PER_POINT[:2] if quick else PER_POINT:
        samples = int(per_point * area / PITCH ** 2)
        seen, seconds = [], []
        for draw in range(DRAWS):
            taken = _taken(pts, candidates, np.random.default_rng(draw))
            kept = np.ones(len(pts), dtype=bool)
            kept[taken] = False
            t = time.perf_counter()
            _, detail = Q.measure_detailed(pts[kept], PITCH, topo, hole_samples=samples,
                                           seed=draw)
            seconds.append(time.perf_counter() - t)
            near = (cKDTree(detail.holes).query(pts[taken], distance_upper_bound=0.5 * PITCH)[0]
                    if len(detail.holes) else np.full(len(taken), np.inf))
            seen.append(float(np.mean(np.isfinite(near))))
        rows.append(dict(per_point=per_point, samples=samples, seconds=float(np.median(seconds)),
                         seen=float(np.mean(seen)), draws=seen))
        print("holes samples: %d a point (%d): report %.3f s, one-point holes seen %.1f %%"
              % (per_point, samples, rows[-1]["seconds"], 100 * rows[-1]["seen"]), flush=True)
    md = ["## Holes samples: what the holes figure costs and sees (issue 16)", "",
          __doc__.split("\n\n", 1)[1].strip().replace("\n", " "), "",
          "%d points at d = %g mm on %d triangles; %d far from the boundary and the pattern's own "
          "holes to take out from; %d draws of %d. The slicing-chain call without its report: "
          "%.3f s. The report keeps %d samples a point (at most %d in all)." % (
              len(pts), PITCH, topo.mesh.n_triangles, len(candidates), DRAWS, TAKEN, engine,
              Q.HOLE_SAMPLES_PER_POINT, Q.MAX_HOLE_SAMPLES), "",
          "| samples a point | samples | report alone s (median of %d) | one-point holes seen | "
          "each draw |" % DRAWS, "|---:|---:|---:|---:|---|"]
    for r in rows:
        md.append("| %d | %d | %.3f | %.1f %% | %s |" % (
            r["per_point"], r["samples"], r["seconds"], 100 * r["seen"],
            " / ".join("%.2f" % s for s in r["draws"])))
    md.append("")
    return "\n".join(md), rows

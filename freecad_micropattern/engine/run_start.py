"""What the default run makes before it tries its candidate directions, once for all of them.

The geodesic candidates read the same refined copy of the mesh, its march geometry and the
same surface samples (the hole filling's, the ranking report's and the result's report's),
none of which depends on the direction or on the points.  :func:`start` makes them on both
cores while the directions are found; :func:`shared_first` makes the mesh part where the
directions had to be known first.  Everything made goes into the run's cache
(:mod:`.run_cache`), where the candidates and the result find it.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: Surface samples of the quality report that ranks the candidates, at most (the report's
#: own are about 30 a point: quality.hole_sample_target).
RANKING_SAMPLES = 100_000


def ranking_samples(area, d_eval):
    """Surface samples of the quality report that ranks the candidates (at most
    :data:`RANKING_SAMPLES`: fewer than the report's own); area mm², d_eval mm."""
    from . import quality

    return min(RANKING_SAMPLES, quality.hole_sample_target(area, d_eval))


def ranked_as_reported(area, d_eval, pitch):
    """True when the winner's ranking report is the run's report: made at the run's pitch
    with as many surface samples as the report takes.  (Reusing it whenever the pitch was
    the same gave runs of 3 300-40 000 points a holes figure from 100 000 samples, 3-30 a
    point instead of 30: the 47 k glass at 0.6 mm reported 100 000, at 0.5 mm 1.45 million.)"""
    from . import quality

    return d_eval == pitch and quality.hole_sample_target(area, pitch) <= RANKING_SAMPLES


def shared_first(topology, settings, tried, refine, cache):
    """Make what every geodesic candidate reads before they run side by side: the refined
    copy of the mesh (sides longer than ``refine`` mm split, or None) and the march's corner
    geometry on it (one each, not one per thread); tried: the (method, direction) pairs."""
    from . import surface_rows

    for meth, u in tried:
        if meth == "geodesic":
            surface_rows.prepare_march(topology, u, settings.seed, refine, cache)
            return


def start(topology, settings, area, d_eval, refine, report, cache, find_tried):
    """``find_tried()`` (the candidates), with what they share made meanwhile where the
    directions do not matter: the default method may try geodesic rows, the direction is
    not fixed (no candidates to find then) and the mesh is not one plane (whose flat rows
    skip the march).  One thread finds the directions and makes the ranking report's samples
    on ``topology`` at the evaluation pitch d_eval mm (and, with ``report``, starts the
    report's at the run's pitch in a thread of their own, unless :func:`ranked_as_reported`);
    this one makes the refined copy, its march geometry and the hole filling's samples on it
    (at d_eval and, when it is another, at the run's pitch).  area: mm²; refine:
    :func:`shared_first`'s."""
    from . import quality, ridges, surface_rows

    may_march = settings.method in ("auto", "geodesic") and settings.direction_vector() is None
    early = may_march and surface_rows._plane(topology) is None
    pitch = settings.pitch

    def beside():
        tried = find_tried()
        if early:
            quality.hole_samples_of(d_eval, topology, 0, ranking_samples(area, d_eval), cache)
            if report and not ranked_as_reported(area, d_eval, pitch):
                # read at the end only: made beside the candidates, not before them (this
                # thread ended 0.1 s after the other at 47 k and at 467 k triangles)
                quality.hole_samples_ahead(pitch, topology, cache=cache)
        return tried

    with ThreadPoolExecutor(max_workers=1) as pool:
        future = pool.submit(beside)
        if early:
            rows_on = surface_rows.prepare_march(topology, np.array([1.0, 0.0, 0.0]),
                                                 settings.seed, refine, cache)
            ridges.fill_samples(rows_on, d_eval, cache=cache)
            # not in threads beside the candidates: there they slowed the 467 k glass'
            # whole call (4.0-4.1 -> 4.2-4.7 s) more than they sped the 47 k one
            # (0.80-0.99 -> 0.72-0.92 s; interleaved runs in one session, not in make bench)
            if d_eval != pitch:
                ridges.fill_samples(rows_on, pitch, cache=cache)
        return future.result()

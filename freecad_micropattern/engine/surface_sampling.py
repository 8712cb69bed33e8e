"""Area-uniform, stratified samples of a mesh surface (the quality report's holes figure and
the holes filled where geodesic rows meet).

:func:`sample_surface` shares the samples among the triangles by area and stratifies them
inside each; the samples are placed by a compiled loop where numba is (the same numbers as
the numpy expressions it stands in for, which run without it: 0.57 s -> 0.15 s for the
glass' 1.4 M samples at 0.5 mm, measured once, not in make bench).
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .compiled import in_threads
from .compiled import nb as _nb
from .errors import SettingsError

#: Triangles from which the samples are placed by shares in threads.
PARALLEL_FROM = 100_000


def _allocate(expected, rng):
    """Integer counts (m,) summing to round(sum(expected)), each within 1 of ``expected``.

    Systematic rounding of the cumulative sum with one random offset: unbiased
    per triangle and stratified along the triangle order.
    """
    cum = np.concatenate([[0.0], np.cumsum(expected)])
    cum[-1] = round(cum[-1])             # no lost sample to rounding of the sum
    edges = np.floor(cum + rng.random())
    return np.diff(edges).astype(np.int64)


@dataclass
class SamplePlan:
    """Where :func:`sample_surface`'s samples go, before they are placed: enough to place
    all of them (:func:`place`) or only those of some triangles (:mod:`.hole_scan`), the same
    numbers either way.

    visit: (m,) int64, the triangles in the order visited (spatially coherent); counts, k:
    (m,) int64, the samples and the strata per side of each visited triangle (k² stratified
    samples, counts − k² uniform in the triangle); u_strat (k²-sum, 2), u_rest (rest, 2):
    the uniform numbers; strat_at, rest_at: (m,) int64, the index of each visited
    triangle's first stratified and first other sample among all the samples (the
    stratified samples of every triangle come first, in the visit order, then the others).
    """

    visit: np.ndarray
    counts: np.ndarray
    k: np.ndarray
    u_strat: np.ndarray
    u_rest: np.ndarray
    strat_at: np.ndarray
    rest_at: np.ndarray

    @property
    def n(self):
        """The number of samples."""
        return len(self.u_strat) + len(self.u_rest)


def plan_samples(mesh, spacing, max_samples=None, seed=0):
    """The :class:`SamplePlan` of :func:`sample_surface` (the same arguments), or None when
    the surface has no area or the cap is below one sample."""
    if not spacing > 0:
        raise SettingsError("sample spacing must be > 0 mm, got %r" % (spacing,))
    rng = np.random.default_rng(seed)
    areas = mesh.triangle_areas()
    total = float(areas.sum())
    cap = np.inf if max_samples is None else max_samples
    if total <= 0 or cap < 1:
        return None
    target = int(min(cap, max(1, round(total / (spacing * spacing)))))
    # an unbalanced tree builds fastest (as quality.point_tree); its indices are the order
    visit = mesh.memo("centroid order", lambda: cKDTree(
        _centroids(mesh), balanced_tree=False, compact_nodes=False).indices.copy())
    counts = _allocate(areas[visit] * (target / total), rng)
    k = np.floor(np.sqrt(counts)).astype(np.int64)
    n_strat = int((k * k).sum())
    # the random numbers drawn in one order either way: the stratified part's, the rest's
    u_strat = rng.random((n_strat, 2))
    u_rest = rng.random((int(counts.sum()) - n_strat, 2))
    strat_at = np.cumsum(k * k) - k * k
    rest_at = np.cumsum(counts - k * k) - (counts - k * k) + n_strat
    plan = SamplePlan(visit.astype(np.int64), counts, k, u_strat, u_rest, strat_at, rest_at)
    for a in (plan.visit, counts, k, u_strat, u_rest, strat_at, rest_at):
        a.setflags(write=False)             # placed again and again, by threads too
    return plan


def _centroids(mesh):
    """(m, 3) mm, every triangle's centroid: the corners summed one by one (the same numbers
    as ``corners().mean(axis=1)``, which numpy 1.24 reduces three times slower)."""
    v, t = mesh.vertices, mesh.triangles
    return (v[t[:, 0]] + v[t[:, 1]] + v[t[:, 2]]) / 3.0


def sample_surface(mesh, spacing, max_samples=None, seed=0):
    """Area-uniform samples of a mesh surface, about one per spacing².

    mesh: :class:`TriMesh`; spacing: mm.  About ``area / spacing²`` samples
    (at most ``max_samples``, None: no cap) are shared among the triangles by area
    (systematic rounding), and inside a triangle that gets n samples it is cut
    into k² = ⌊√n⌋² congruent sub-triangles with one random sample in each,
    the n − k² left over random in the whole triangle.  So every sample
    stands for the same area in expectation, and the estimate of a share of
    the area is much tighter than with independent samples.  Triangles are
    visited in a spatially coherent order (that of a k-d tree over their
    centroids), so the samples come out spatially sorted, which makes later
    tree queries with them several times faster.

    Returns ``(samples (s, 3) float64 mm, triangle (s,) int64)``; the same
    seed gives the same samples, with numba or without.
    """
    return place(mesh, plan_samples(mesh, spacing, max_samples, seed))


def place(mesh, plan):
    """(samples (s, 3) float64 mm, triangle (s,) int64): every sample of ``plan`` (a
    :class:`SamplePlan` of ``mesh``, or None: none)."""
    if plan is None:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    if _nb is not None:
        samples = np.empty((plan.n, 3))
        tri = np.empty(plan.n, dtype=np.int64)
        # each triangle's samples have their places (the stratified ones first, then the
        # rest), so shares of the triangles are placed in threads, the same numbers
        args = (plan.visit, plan.counts, plan.k, mesh.vertices,
                np.asarray(mesh.triangles, np.int64), plan.u_strat, plan.u_rest, samples, tri,
                plan.strat_at, plan.rest_at)
        in_threads(lambda a, b: _place(*args, a, b), len(plan.counts), PARALLEL_FROM)
        return samples, tri
    return _place_numpy(plan.visit, plan.counts, plan.k, *_corner_edges_numpy(mesh),
                        plan.u_strat, plan.u_rest)


def place_some(mesh, plan, vs):
    """(samples (p, 3) float64 mm, triangle (p,) int64, index (p,) int64): the samples of
    ``plan`` (a :class:`SamplePlan` of ``mesh``) on the visited triangles ``vs`` (visit
    positions, (t,) int64), each with its index among all the plan's samples (in an order of
    their own): the same numbers as :func:`place` puts at those indices."""
    vs = np.asarray(vs, dtype=np.int64)
    if _nb is None:
        kk = plan.k[vs] * plan.k[vs]
        strat = _runs(plan.strat_at[vs], kk)
        rest = _runs(plan.rest_at[vs], plan.counts[vs] - kk)
        samples, tri = _place_numpy(plan.visit[vs], plan.counts[vs], plan.k[vs],
                                    *_corner_edges_numpy(mesh), plan.u_strat[strat],
                                    plan.u_rest[rest - len(plan.u_strat)])
        return samples, tri, np.concatenate([strat, rest])
    n = plan.counts[vs]
    dest = np.cumsum(n) - n
    total = int(n.sum())
    samples = np.empty((total, 3))
    tri = np.empty(total, dtype=np.int64)
    index = np.empty(total, dtype=np.int64)
    args = (vs, dest, plan.visit, plan.counts, plan.k, mesh.vertices,
            np.asarray(mesh.triangles, np.int64), plan.u_strat, plan.u_rest, plan.strat_at,
            plan.rest_at, samples, tri, index)
    in_threads(lambda a, b: _place_some(*args, a, b), len(vs), PARALLEL_FROM)
    return samples, tri, index


def _runs(starts, lengths):
    """(sum(lengths),) int64: the runs starts[i] .. starts[i] + lengths[i] one after another."""
    first = np.cumsum(lengths) - lengths
    return np.repeat(starts - first, lengths) + np.arange(int(lengths.sum()), dtype=np.int64)


def _corner_edges_numpy(mesh):
    """(origin, edge1, edge2), each (m, 3) mm: every triangle's first corner and its two
    edges from it."""
    v = mesh.vertices.take(mesh.triangles, axis=0)
    return v[:, 0], v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]


def _place_numpy(visit, counts, k, origin, edge1, edge2, u_strat, u_rest):
    """:func:`_place` in numpy expressions: (samples (s, 3), triangle (s,))."""
    # Stratified part: sub-triangle j of a k x k subdivision, row r = ⌊√j⌋
    # holds 2r + 1 of them (r + 1 pointing up, r pointing down).
    n_strat = k * k
    tri_s = np.repeat(np.arange(len(counts), dtype=np.int64), n_strat)
    start = np.repeat(np.cumsum(n_strat) - n_strat, n_strat)
    j = np.arange(len(tri_s), dtype=np.int64) - start
    kk = np.repeat(k, n_strat).astype(np.float64)
    r = np.floor(np.sqrt(j)).astype(np.int64)
    r -= (r * r > j)                      # guard the float square root
    r += ((r + 1) * (r + 1) <= j)
    q = j - r * r
    up = q <= r
    a = np.where(up, q, q - r - 1)
    b = np.where(up, r - q, 2 * r - q)
    x, y = _fold(u_strat)
    s = np.where(up, a + x, a + 1 - x) / kk
    t = np.where(up, b + y, b + 1 - y) / kk

    # Left-over part: uniform in the whole triangle.
    tri_r = np.repeat(np.arange(len(counts), dtype=np.int64), counts - n_strat)
    xr, yr = _fold(u_rest)

    at = np.concatenate([tri_s, tri_r])          # positions in the visit: runs, rising
    tri = visit[at].astype(np.int64)
    s = np.concatenate([s, xr])
    t = np.concatenate([t, yr])
    # the corners in visit order, read sequentially (gathering them by triangle number
    # jumped all over the arrays: 0.40 s of 0.5 at 2 M samples, measured once on numpy
    # 1.24, not in make bench)
    samples = origin.take(visit, axis=0).take(at, axis=0)     # take: faster than [ ]
    samples += edge1.take(visit, axis=0).take(at, axis=0) * s[:, None]
    samples += edge2.take(visit, axis=0).take(at, axis=0) * t[:, None]
    return samples, tri


def _fold(u):
    """(x, y): the uniform samples ``u`` (n, 2) of the unit square folded into the triangle
    x, y ≥ 0, x + y ≤ 1 (``u`` is left as it is: a plan is placed more than once)."""
    fold = u.sum(axis=1) > 1.0
    return (np.where(fold, 1.0 - u[:, 0], u[:, 0]), np.where(fold, 1.0 - u[:, 1], u[:, 1]))


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _corner_edges(vertices, triangles, t, o, e1, e2):
        """Triangle t's first corner and its two edges from it, into o, e1, e2 (3,)."""
        for c in range(3):
            o[c] = vertices[triangles[t, 0], c]
            e1[c] = vertices[triangles[t, 1], c] - o[c]
            e2[c] = vertices[triangles[t, 2], c] - o[c]

    @_nb.njit(cache=True, nogil=True)
    def _place_triangle(t, kv, rest, vertices, triangles, u_strat, u_rest, us, ur, out, tri,
                        at_strat, at_rest, o, e1, e2):
        """Triangle t's samples into ``out`` (s, 3) and ``tri`` (s,): its kv² stratified ones
        from ``u_strat[us:]`` at ``out[at_strat:]``, its ``rest`` others from ``u_rest[ur:]``
        at ``out[at_rest:]`` (the arithmetic of :func:`_place_numpy` in its order, the
        corner and edge vectors in o, e1, e2 (3,) scratch, so the same numbers)."""
        if kv == 0 and rest == 0:
            return
        _corner_edges(vertices, triangles, t, o, e1, e2)
        kk = float(kv)
        # the corner and edges as scalars: read from the arrays, they were read again
        # for every sample (out might alias them)
        o0, o1, o2 = o[0], o[1], o[2]
        a0, a1, a2 = e1[0], e1[1], e1[2]
        b0, b1, b2 = e2[0], e2[1], e2[2]
        j = 0
        # sub-triangle j = r² + q: row r by row, q along it (no square root a sample)
        for r in range(kv):
            for q in range(2 * r + 1):
                x = u_strat[us + j, 0]
                y = u_strat[us + j, 1]
                if x + y > 1.0:
                    x = 1.0 - x
                    y = 1.0 - y
                if q <= r:
                    s = (q + x) / kk
                    w = ((r - q) + y) / kk
                else:
                    s = ((q - r - 1) + 1 - x) / kk
                    w = ((2 * r - q) + 1 - y) / kk
                out[at_strat + j, 0] = o0 + a0 * s + b0 * w
                out[at_strat + j, 1] = o1 + a1 * s + b1 * w
                out[at_strat + j, 2] = o2 + a2 * s + b2 * w
                tri[at_strat + j] = t
                j += 1
        for j in range(rest):
            x = u_rest[ur + j, 0]
            y = u_rest[ur + j, 1]
            if x + y > 1.0:
                x = 1.0 - x
                y = 1.0 - y
            for c in range(3):
                out[at_rest + j, c] = o[c] + e1[c] * x + e2[c] * y
            tri[at_rest + j] = t

    @_nb.njit(cache=True, nogil=True)
    def _place(visit, counts, k, vertices, triangles, u_strat, u_rest, out, tri, strat_at,
               rest_at, start, stop):
        """The samples of :func:`_place_numpy` of the triangles ``visit[start:stop]``,
        written into ``out`` (s, 3) and ``tri`` (s,): the stratified ones from
        ``strat_at[v]``, the rest from ``rest_at[v]``."""
        o = np.empty(3)
        e1 = np.empty(3)
        e2 = np.empty(3)
        n_strat = len(u_strat)
        for v in range(start, stop):
            _place_triangle(visit[v], k[v], counts[v] - k[v] * k[v], vertices, triangles,
                            u_strat, u_rest, strat_at[v], rest_at[v] - n_strat, out, tri,
                            strat_at[v], rest_at[v], o, e1, e2)

    @_nb.njit(cache=True, nogil=True)
    def _place_some(vs, dest, visit, counts, k, vertices, triangles, u_strat, u_rest,
                    strat_at, rest_at, out, tri, index, start, stop):
        """The samples of the visited triangles ``vs[start:stop]`` (visit positions), packed:
        those of vs[i] from ``dest[i]`` on in ``out`` (p, 3), ``tri`` (p,) and ``index`` (p,),
        each sample's index among all the plan's samples (the same numbers as :func:`_place`
        puts there)."""
        o = np.empty(3)
        e1 = np.empty(3)
        e2 = np.empty(3)
        n_strat = len(u_strat)
        for i in range(start, stop):
            v = vs[i]
            kk = k[v] * k[v]
            rest = counts[v] - kk
            _place_triangle(visit[v], k[v], rest, vertices, triangles, u_strat, u_rest,
                            strat_at[v], rest_at[v] - n_strat, out, tri, dest[i],
                            dest[i] + kk, o, e1, e2)
            for j in range(kk):
                index[dest[i] + j] = strat_at[v] + j
            for j in range(rest):
                index[dest[i] + kk + j] = rest_at[v] + j

"""Distance along the surface from a seed: the field whose level sets are rows
spaced evenly *on the surface*.

How the distance is computed, and why it is accurate enough for rows within
±2 % of their spacing:

1. **Order**: a multi-source Dijkstra along mesh edges (scipy, C speed) gives
   every vertex an over-estimate of its distance, good enough to know which
   vertices are reached before which.  (The heat method was tried first: on
   CAD tessellations full of long thin triangles its cotangent weights go
   negative and the result was off by tens of millimetres; this needs no
   Laplacian.)
2. **Fast-marching updates**: vertices are updated band by band in that order
   (bands one mean edge long, several passes each) with the exact planar
   triangle update of fast marching (Kimmel & Sethian 1998): the shortest path
   to a vertex through the opposite edge, with the distance linear along that
   edge, falling back to the two edge paths when the path would leave the
   triangle.  Whole-mesh Jacobi sweeps of the same update then run until no
   vertex changes by more than 1e-9 of the mean edge length, so the result is
   the discrete eikonal solution (``|∇φ| = 1`` in every triangle the front
   crosses) independent of the ordering.  Consecutive level sets are then
   their level difference apart along the surface, to the accuracy of the
   mesh's approximation of the surface; the uniformity benchmarks measure it.

3. **Through the mesh flipped away from its caps** (where numba is: :mod:`.intrinsic`):
   the planar update is ill-posed on caps (angles near 180°, in CAD tessellations and in
   the copies cut from them), where the march crept for thousands of rounds; Lawson's flips
   on edge lengths alone, towards the intrinsic Delaunay triangulation, give triangles of
   the same surface without them, and the distance is solved at the same vertices through
   those (a mesh without caps keeps its own triangles).

Seeds are vertices with a known distance (0 on a boundary or a vertex set, or
the exact distance to a cutting plane for vertices next to a plane cut).
"""

import os

import numpy as np
from scipy import sparse

from . import intrinsic, marching
from .tolerances import CONVERGENCE_EPS, DIVISION_GUARD, RELATIVE_EPS


def edge_graph_distance(mesh, seeds, seed_values):
    """(n,) float64 shortest-path distance along mesh edges from the seeds (mm).

    scipy's multi-source Dijkstra; it overestimates the surface distance
    (paths follow edges) but orders the vertices almost causally, which is all
    the eikonal pass needs from it.
    """
    from scipy.sparse import csgraph

    n = mesh.n_vertices
    t = mesh.triangles
    a = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    b = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    # each edge once (a sparse matrix would add up duplicates)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = np.unique(lo * n + hi)
    a, b = key // n, key % n
    w = np.linalg.norm(mesh.vertices[a] - mesh.vertices[b], axis=1)
    # a virtual source joined to every seed with its seed value as edge weight
    src = np.full(len(seeds), n)
    rows = np.concatenate([a, b, src])
    cols = np.concatenate([b, a, seeds])
    vals = np.concatenate([w, w, np.asarray(seed_values, float) + DIVISION_GUARD])
    g = sparse.coo_matrix((vals, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    d = csgraph.dijkstra(g, directed=True, indices=n)
    return d[:n]


class _Updater:
    """Vectorised planar triangle updates (distance to a vertex through the opposite edge);
    triangulation: ``(triangles (m', 3), lengths (m', 3) mm)`` of the mesh's vertices to
    update through (:func:`intrinsic_of`), or None: the mesh's own triangles."""

    def __init__(self, mesh, triangulation=None):
        t = mesh.triangles if triangulation is None else triangulation[0]
        self.target = np.ascontiguousarray(t.reshape(-1), dtype=np.int64)  # corner k of i: 3i+k
        self.a = np.ascontiguousarray(t[:, [1, 2, 0]].reshape(-1), dtype=np.int64)
        self.b = np.ascontiguousarray(t[:, [2, 0, 1]].reshape(-1), dtype=np.int64)
        self.n = mesh.n_vertices
        if triangulation is not None:
            self.E, self.W, self.WW, self.X, self.wa, self.wb = \
                intrinsic.slot_geometry_from_lengths(triangulation[1])
            self.order, self.slot_starts = marching.slots_by_vertex(self.target, self.n)
        elif marching.available() and len(t):
            # one compiled pass split between the cores, and the slots counted into their
            # vertices (0.46 -> 0.08 s at 467 k triangles, measured once, not in make bench)
            self.E, self.W, self.WW, self.X, self.wa, self.wb = marching.slot_geometry(
                mesh.vertices, np.ascontiguousarray(t, dtype=np.int64))
            self.order, self.slot_starts = marching.slots_by_vertex(self.target, self.n)
        else:
            self._geometry_numpy(mesh)
            self.order = np.argsort(self.target, kind="stable")
            # CSR of the corner slots by vertex: self.order[slot_starts[v]:...[v + 1]]
            self.slot_starts = np.zeros(self.n + 1, dtype=np.int64)
            np.cumsum(np.bincount(self.target, minlength=self.n), out=self.slot_starts[1:])
        self.sorted_target = self.target[self.order]
        self.starts = np.flatnonzero(np.r_[True, self.sorted_target[1:] != self.sorted_target[:-1]])
        self.vertices = self.sorted_target[self.starts]

    def _geometry_numpy(self, mesh):
        """The slots' E, W, WW, X, wa, wb (3m,) by numpy (:func:`.marching.slot_geometry`
        says what they are)."""
        c = mesh.corners()
        A = c[:, [1, 2, 0]].reshape(-1, 3)
        B = c[:, [2, 0, 1]].reshape(-1, 3)
        C = c.reshape(-1, 3)
        e = B - A
        w = C - A
        self.E = np.einsum("ij,ij->i", e, e)
        self.W = np.einsum("ij,ij->i", w, e)
        self.WW = np.einsum("ij,ij->i", w, w)
        self.X = np.linalg.norm(np.cross(e, w), axis=1)          # |e × w|
        self.wa = np.sqrt(self.WW)                              # |c - a|
        self.wb = np.linalg.norm(C - B, axis=1)                 # |c - b|

    def candidates(self, phi, sel=None):
        """(k,) candidate distances for the corner slots ``sel`` (all if None)."""
        idx = slice(None) if sel is None else sel
        pa = phi[self.a[idx]]
        pb = phi[self.b[idx]]
        E, W, WW, X = self.E[idx], self.W[idx], self.WW[idx], self.X[idx]
        with np.errstate(invalid="ignore"):
            delta = pb - pa
        out = np.minimum(pa + self.wa[idx], pb + self.wb[idx])
        ok = np.isfinite(delta) & (delta * delta < E)
        if np.any(ok):
            d = delta[ok]
            s = W[ok] / E[ok] - d * X[ok] / (E[ok] * np.sqrt(E[ok] - d * d))
            inside = (s > 0) & (s < 1)
            s = np.clip(s, 0.0, 1.0)
            q = np.sqrt(np.maximum(WW[ok] - 2 * s * W[ok] + s * s * E[ok], 0.0))
            f = pa[ok] + s * d + q
            cur = out[ok]
            out[ok] = np.where(inside, np.minimum(cur, f), cur)
        return out

    def sweep(self, phi, fixed):
        """One Jacobi sweep over every vertex; returns the largest decrease."""
        cand = self.candidates(phi)[self.order]
        best = np.minimum.reduceat(cand, self.starts)
        new = phi.copy()
        upd = self.vertices
        new[upd] = np.minimum(phi[upd], best)
        new[fixed] = phi[fixed]
        with np.errstate(invalid="ignore"):
            change = np.nanmax(np.where(np.isfinite(phi), phi - new,
                                        np.where(np.isfinite(new), np.inf, 0)))
        return new, float(change)


def _band_pass(upd, phi, order_by, fixed, h, tol, passes=4):
    """Update vertices band by band in increasing ``order_by`` (bands ``h`` wide)."""
    finite = np.isfinite(order_by)
    if not finite.any():
        return phi
    lo = np.min(order_by[finite])
    band = np.full(len(order_by), -1, dtype=np.int64)
    band[finite] = np.floor((order_by[finite] - lo) / h).astype(np.int64)
    slot_band = band[upd.target]
    order = np.argsort(slot_band, kind="stable")
    bands = slot_band[order]
    cuts = np.flatnonzero(np.r_[True, bands[1:] != bands[:-1], True])
    for i in range(len(cuts) - 1):
        if bands[cuts[i]] < 0:
            continue
        sel = order[cuts[i]:cuts[i + 1]]
        # the band's slots grouped by their vertex once: each pass is then one reduceat
        # (instead of np.unique and np.minimum.at in every pass; the same distances)
        sel = sel[np.argsort(upd.target[sel], kind="stable")]
        tgt = upd.target[sel]
        starts = np.flatnonzero(np.r_[True, tgt[1:] != tgt[:-1]])
        vt = tgt[starts]
        keep = fixed[vt]
        for _ in range(passes):
            best = np.minimum.reduceat(upd.candidates(phi, sel), starts)
            new = np.where(keep, phi[vt], np.minimum(phi[vt], best))
            with np.errstate(invalid="ignore"):
                done = not np.any((phi[vt] - new) > tol)
            phi[vt] = new
            if done:
                break
    return phi


def eikonal_refine(mesh, phi0, seeds, seed_values, tol=None, max_passes=6, max_sweeps=200,
                   triangulation=None):
    """Turn an approximate distance into the discrete eikonal solution.

    phi0: (n,) approximate distance used only to order the vertices;
    seeds/seed_values: vertices with known distance.  Band passes in the order
    of the current estimate are repeated (each pass reorders by the better
    estimate the previous one produced) until a pass changes nothing by more
    than ``tol``; whole-mesh Jacobi sweeps then settle what is left.  Updates
    only ever lower a value, so the result does not depend on the ordering.
    triangulation: the triangles to update through (see :class:`_Updater`).
    Returns ``(phi (n,) float64 mm, passes + sweeps used, change left mm)``: the last
    sweep's largest change, 0 when the sweeps settled before ``max_sweeps`` (a CAD mesh's
    caps can keep them creeping; the caller reports it).
    """
    upd = _Updater(mesh, triangulation)
    seeds = np.asarray(seeds, dtype=np.int64)
    phi = np.full(mesh.n_vertices, np.inf)
    phi[seeds] = seed_values
    fixed = np.zeros(mesh.n_vertices, dtype=bool)
    fixed[seeds] = True
    h = float(np.mean(np.sqrt(upd.E)))
    tol = RELATIVE_EPS * h if tol is None else tol
    order_by = phi0
    used = 0
    for used in range(1, max_passes + 1):
        before = phi.copy()
        phi = _band_pass(upd, phi, order_by, fixed, h, tol)
        with np.errstate(invalid="ignore"):
            change = np.nanmax(np.where(np.isfinite(before), before - phi, np.inf))
        order_by = phi
        if change <= max(tol, CONVERGENCE_EPS * h):
            break
    left = 0.0
    for _ in range(max_sweeps):
        phi, change = upd.sweep(phi, fixed)
        used += 1
        left = float(change) if change > tol else 0.0
        if not left:
            break
    return phi, used, left


def compiled_solver():
    """True when :func:`distance_from_seeds` uses the compiled march (:mod:`.marching`);
    ``MICROPATTERN_SOLVER=vectorised`` in the environment forces the numpy solver."""
    return marching.available() and os.environ.get("MICROPATTERN_SOLVER") != "vectorised"


def intrinsic_of(mesh, cache=None):
    """``(triangles (m, 3) int64, lengths (m, 3) mm, flips)``: the mesh flipped away from
    its caps (:func:`.intrinsic.intrinsic_delaunay`), the triangles the distance is solved
    through when ``flips`` > 0, made once per mesh and kept in ``cache`` when given; None
    where numba is missing (Lawson's flips in Python would cost more than they save: the
    mesh's own triangles then)."""
    if not marching.available():
        return None
    key = ("intrinsic delaunay", mesh.n_vertices, mesh.n_triangles)
    out = cache.get(key) if cache is not None else None
    if out is None:
        out = intrinsic.intrinsic_delaunay(mesh.vertices, mesh.triangles)
        if cache is not None:
            cache[key] = out
    return out


def march_geometry(mesh, cache=None):
    """The corner-slot geometry the compiled march reads (a :class:`.marching.MarchMesh` of
    :func:`intrinsic_of`'s triangles), made once per mesh and kept in ``cache`` (a dict kept
    for this mesh) when given."""
    key = ("march geometry", mesh.n_vertices, mesh.n_triangles)
    upd = cache.get(key) if cache is not None else None
    if upd is None:
        tris, lengths, flips = intrinsic_of(mesh, cache)
        # nothing flipped: the geometry from the coordinates (compiled, the same numbers)
        upd = marching.MarchMesh(mesh, tris, lengths) if flips else marching.MarchMesh(mesh)
        if cache is not None:
            cache[key] = upd
    return upd


def distance_from_seeds(mesh, seeds, seed_values=None, cache=None):
    """Surface distance (mm) from seed vertices: the discrete eikonal solution, by the
    compiled fast march when numba is there, else by the vectorised band passes.

    cache: optional dict kept for one mesh: the triangle geometry the march reads is built
    once for every seed set (candidate directions share it).
    Returns ``(phi (n,) float64, info dict)``.
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    values = np.zeros(len(seeds)) if seed_values is None else np.asarray(seed_values, float)
    # the flipped triangles once for this call when the caller keeps no cache (the march's
    # geometry and the report's flip count both read them)
    cache = {} if cache is None else cache
    if compiled_solver():
        upd = march_geometry(mesh, cache)
        phi = np.full(mesh.n_vertices, np.inf)
        phi[seeds] = values
        fixed = np.zeros(mesh.n_vertices, dtype=bool)
        fixed[seeds] = True
        h = float(np.mean(np.sqrt(upd.E))) if len(upd.E) else 0.0
        work = marching.march(upd, phi, fixed, RELATIVE_EPS * h)
        unreached = ~np.isfinite(phi)
        return phi, dict({"solver": "compiled fast march", "seeds": int(len(seeds))}, **work,
                         unreached_vertices=int(unreached.sum()),
                         intrinsic_flips=int(intrinsic_of(mesh, cache)[2]))
    phi0 = edge_graph_distance(mesh, seeds, values)
    flipped = intrinsic_of(mesh, cache)
    phi, sweeps, left = eikonal_refine(mesh, phi0, seeds, values,
                                       triangulation=flipped[:2] if flipped and flipped[2]
                                       else None)
    unreached = ~np.isfinite(phi)
    with np.errstate(invalid="ignore"):         # inf - inf where the seeds do not reach
        gap = np.where(unreached, 0.0, phi - phi0)
    return phi, {"solver": "vectorised band passes", "seeds": int(len(seeds)),
                 "passes": int(sweeps), "unreached_vertices": int(unreached.sum()),
                 "unsettled_change_mm": left,
                 "edge_path_minus_surface_max_mm": float(np.nanmax(np.abs(gap)))}

"""Compiled fast marching (numba): the surface distance of :mod:`.geodesic` in one pass.

:func:`march` is a label-correcting fast march over the mesh's vertices: a binary heap
hands out the vertex with the smallest tentative distance; every triangle around it
updates its two other corners with the same planar triangle update as the vectorised
solver (Kimmel & Sethian 1998, falling back to the two edge paths); a corner that
improves by more than ``tol`` goes back on the heap, even one handed out before (on
obtuse triangles the front can overtake itself).  Around slivers that re-visiting can go on
and on in tiny steps, so a vertex is handed out at most ``MAX_VISITS`` times; work-list
Gauss-Seidel rounds (``_settle``: every vertex once, then only those whose neighbour
changed) finish from there.  The result is the fixed point the vectorised Jacobi sweeps
converge to (within ``tol`` mm of an update), in about n log n compiled steps on ordinary
meshes instead of thousands of passes driven from Python.  It reads the mesh renumbered for
locality (:class:`MarchMesh`): the loads of a front's corners, not the arithmetic, are
what it waits on.

numba is optional: :func:`available` is False when it cannot be imported (an older
FreeCAD bundle), and :mod:`.geodesic` then keeps its vectorised solver.  Compiled code
is cached on disk (numba's ``cache=True``: next to this module, or in the user's cache
directory when that is read-only), so only the first run on a machine compiles (~2 s).
"""

import numpy as np

from .compiled import available  # noqa: F401  (marching.available(): the march can run)
from .compiled import in_threads
from .compiled import nb as _nb

#: Triangles from which :func:`slot_geometry` splits its loop between the cores.
PARALLEL_FROM = 100_000


def slot_geometry(vertices, triangles):
    """The planar update's geometry of every corner slot (slot 3i + k: corner k of triangle
    i, the target c, with a and b its triangle's next two corners):
    ``(E, W, WW, X, wa, wb)``, each (3m,) float64: |b - a|², (c - a)·(b - a), |c - a|²,
    |(b - a) × (c - a)|, |c - a|, |c - b| (mm², mm², mm², mm², mm, mm).

    The arithmetic of the numpy expressions it stands in for (``geodesic._Updater``), the
    three-term dot products summed as numpy's einsum sums them here ((x0 + x2) + x1, its
    two SIMD lanes): the same numbers on this machine's numpy 1.24 and 2.2, within an ulp
    where einsum pairs them otherwise.  vertices (n, 3) float64, triangles (m, 3) int64.
    """
    s = 3 * len(triangles)
    out = tuple(np.empty(s) for _ in range(6))
    in_threads(lambda a, b: _slot_geometry(vertices, triangles, *out, a, b), len(triangles),
               PARALLEL_FROM)
    return out


def slots_by_vertex(target, n):
    """``(order (3m,), starts (n + 1,))``: the slots ordered by their target vertex (a
    stable argsort of ``target`` (3m,) int64, by counting) and where each vertex's run of
    them starts."""
    return _slots_by_vertex(target, n)


#: Bits a coordinate is quantised to for :func:`locality_order`'s Morton codes (3 × 21 = 63).
MORTON_BITS = 21


def locality_order(vertices, triangles):
    """``(vertex order (n,), triangle order (m,))`` int64 that keep what is near on the
    surface near in memory: the vertices by the Morton code of their position (coordinates
    quantised to :data:`MORTON_BITS` bits over the bounding cube, ties in index order), the
    triangles, renumbered so, by their lowest corner (ties in index order).  The march
    reads a front's triangles and vertices together; in the mesh's own order they are far
    apart (467 k triangles of the glass: 0.40-0.49 -> 0.23-0.28 s a march, measured once,
    not in make bench).  vertices (n, 3) float64 mm, triangles (m, 3) int64."""
    lo = vertices.min(axis=0) if len(vertices) else np.zeros(3)
    span = float((vertices.max(axis=0) - lo).max()) if len(vertices) else 0.0
    scale = ((1 << MORTON_BITS) - 1) / span if span > 0 and np.isfinite(span) else 0.0
    vertex_order = np.argsort(_morton_codes(vertices, lo, scale), kind="stable")
    new_id = np.empty(len(vertices), np.int64)
    new_id[vertex_order] = np.arange(len(vertices), dtype=np.int64)
    return vertex_order, _by_lowest_corner(new_id, triangles, len(vertices))


class MarchMesh:
    """What the compiled march reads of a mesh, in :func:`locality_order`: the corner slots
    (slot 3i + k: corner k of local triangle i) with their targets, other corners and
    geometry (:func:`slot_geometry`), and each local vertex's run of slots.
    ``vertex_order`` (n,) maps local vertex ids to the mesh's (local j is vertex
    ``vertex_order[j]``); the march takes and gives values in the mesh's own ids.

    triangles, lengths: another triangulation of the mesh's vertices, (m', 3) int64, and its
    side lengths (m', 3) mm (side k from corner k to k + 1), the intrinsic Delaunay one of
    :func:`.intrinsic.intrinsic_delaunay`; None: the mesh's own triangles, the geometry
    from its coordinates."""

    def __init__(self, mesh, triangles=None, lengths=None):
        self.n = mesh.n_vertices
        tris = mesh.triangles if triangles is None else np.asarray(triangles, np.int64)
        self.vertex_order, tri_order = locality_order(mesh.vertices, tris)
        new_id = np.empty(self.n, np.int64)
        new_id[self.vertex_order] = np.arange(self.n, dtype=np.int64)
        t = np.ascontiguousarray(new_id[tris[tri_order]])
        self.target = t.reshape(-1)
        self.a = np.ascontiguousarray(t[:, [1, 2, 0]].reshape(-1))
        self.b = np.ascontiguousarray(t[:, [2, 0, 1]].reshape(-1))
        if lengths is None:
            geometry = slot_geometry(np.ascontiguousarray(mesh.vertices[self.vertex_order]), t)
        else:
            from .intrinsic import slot_geometry_from_lengths

            geometry = slot_geometry_from_lengths(np.asarray(lengths)[tri_order])
        self.E, self.W, self.WW, self.X, self.wa, self.wb = geometry
        self.order, self.slot_starts = slots_by_vertex(self.target, self.n)



if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _candidate(s, phi, a, b, E, W, WW, X, wa, wb):
        """The planar update of corner slot ``s`` from its triangle's other two values."""
        pa = phi[a[s]]
        pb = phi[b[s]]
        out = min(pa + wa[s], pb + wb[s])
        if pa < np.inf and pb < np.inf:
            d = pb - pa
            e = E[s]
            if d * d < e:
                t = W[s] / e - d * X[s] / (e * np.sqrt(e - d * d))
                if 0.0 < t < 1.0:
                    q = np.sqrt(max(WW[s] - 2.0 * t * W[s] + t * t * e, 0.0))
                    out = min(out, pa + t * d + q)
        return out

    @_nb.njit(cache=True, nogil=True)
    def _push(keys, verts, size, key, v):
        if size == len(keys):           # grow the heap (amortised doubling)
            k2 = np.empty(2 * size, keys.dtype)
            v2 = np.empty(2 * size, verts.dtype)
            k2[:size] = keys
            v2[:size] = verts
            keys, verts = k2, v2
        i = size
        while i > 0:
            p = (i - 1) >> 1
            if keys[p] <= key:
                break
            keys[i] = keys[p]
            verts[i] = verts[p]
            i = p
        keys[i] = key
        verts[i] = v
        return keys, verts, size + 1

    @_nb.njit(cache=True, nogil=True)
    def _pop(keys, verts, size):
        key = keys[0]
        v = verts[0]
        size -= 1
        lk = keys[size]
        lv = verts[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and keys[c + 1] < keys[c]:
                c += 1
            if keys[c] >= lk:
                break
            keys[i] = keys[c]
            verts[i] = verts[c]
            i = c
        if size > 0:
            keys[i] = lk
            verts[i] = lv
        return key, v, size

    @_nb.njit(cache=True, nogil=True)
    def _march(phi, fixed, starts, slots, target, a, b, E, W, WW, X, wa, wb, tol, max_visits):
        n = len(phi)
        visits = np.zeros(n, np.int64)
        keys = np.empty(max(16, 2 * n), np.float64)
        verts = np.empty(max(16, 2 * n), np.int64)
        size = 0
        for v in range(n):
            if phi[v] < np.inf:
                keys, verts, size = _push(keys, verts, size, phi[v], v)
        pops = 0
        while size > 0:
            key, v, size = _pop(keys, verts, size)
            if key > phi[v]:            # stale: v was lowered after this entry was pushed
                continue
            pops += 1
            visits[v] += 1
            for j in range(starts[v], starts[v + 1]):
                sl = slots[j]
                base = sl - sl % 3
                k = sl - base
                for step in (1, 2):
                    s = base + (k + step) % 3
                    c = target[s]
                    if fixed[c] or visits[c] >= max_visits:
                        continue
                    cand = _candidate(s, phi, a, b, E, W, WW, X, wa, wb)
                    if cand < phi[c] - tol:
                        phi[c] = cand
                        keys, verts, size = _push(keys, verts, size, cand, c)
        return pops, int(np.count_nonzero(visits >= max_visits))


    @_nb.njit(cache=True, nogil=True)
    def _settle(phi, fixed, starts, slots, a, b, E, W, WW, X, wa, wb, tol, max_rounds):
        """Gauss-Seidel rounds over a work list: each vertex takes the best update of its
        corners; a vertex that improves by more than ``tol`` puts its neighbours on the next
        round's list.  The first round holds every vertex (it checks the fixed point)."""
        n = len(phi)
        cur = np.empty(n, np.int64)
        nxt = np.empty(n, np.int64)
        mark = np.zeros(n, np.bool_)
        ncur = 0
        for v in range(n):
            if not fixed[v]:
                cur[ncur] = v
                ncur += 1
        rounds = 0
        while ncur > 0 and rounds < max_rounds:
            rounds += 1
            nn = 0
            for i in range(ncur):
                v = cur[i]
                best = phi[v]
                for j in range(starts[v], starts[v + 1]):
                    c = _candidate(slots[j], phi, a, b, E, W, WW, X, wa, wb)
                    if c < best:
                        best = c
                if best < phi[v] - tol:
                    phi[v] = best
                    for j in range(starts[v], starts[v + 1]):
                        s = slots[j]
                        for w in (a[s], b[s]):
                            if not fixed[w] and not mark[w]:
                                mark[w] = True
                                nxt[nn] = w
                                nn += 1
            for i in range(nn):
                mark[nxt[i]] = False
            cur, nxt = nxt, cur
            ncur = nn
        return rounds, ncur


    @_nb.njit(cache=True, nogil=True)
    def _slot_geometry(vertices, tris, E, W, WW, X, wa, wb, start, stop):
        """:func:`slot_geometry` of triangles start..stop."""
        for t in range(start, stop):
            for k in range(3):
                i = 3 * t + k
                ia, ib, ic = tris[t, (k + 1) % 3], tris[t, (k + 2) % 3], tris[t, k]
                e0 = vertices[ib, 0] - vertices[ia, 0]
                e1 = vertices[ib, 1] - vertices[ia, 1]
                e2 = vertices[ib, 2] - vertices[ia, 2]
                w0 = vertices[ic, 0] - vertices[ia, 0]
                w1 = vertices[ic, 1] - vertices[ia, 1]
                w2 = vertices[ic, 2] - vertices[ia, 2]
                E[i] = (e0 * e0 + e2 * e2) + e1 * e1
                W[i] = (w0 * e0 + w2 * e2) + w1 * e1
                WW[i] = (w0 * w0 + w2 * w2) + w1 * w1
                c0 = e1 * w2 - e2 * w1
                c1 = e2 * w0 - e0 * w2
                c2 = e0 * w1 - e1 * w0
                X[i] = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
                wa[i] = np.sqrt(WW[i])
                v0 = vertices[ic, 0] - vertices[ib, 0]
                v1 = vertices[ic, 1] - vertices[ib, 1]
                v2 = vertices[ic, 2] - vertices[ib, 2]
                wb[i] = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)

    @_nb.njit(cache=True, nogil=True)
    def _morton_codes(vertices, lo, scale):
        """(n,) uint64: the bits of the quantised x, y, z interleaved (0 where not finite)."""
        top = (1 << MORTON_BITS) - 1
        out = np.zeros(len(vertices), np.uint64)
        for i in range(len(vertices)):
            code = np.uint64(0)
            for ax in range(3):
                q = (vertices[i, ax] - lo[ax]) * scale
                if not (q >= 0.0):              # NaN, or below the box by rounding
                    q = 0.0
                c = np.uint64(int(min(q, float(top))))
                for bit in range(MORTON_BITS):
                    code |= ((c >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + ax)
            out[i] = code
        return out

    @_nb.njit(cache=True, nogil=True)
    def _by_lowest_corner(new_id, triangles, n):
        """(m,) the triangles by the lowest of their corners' new ids, stably (counting)."""
        lowest = np.empty(len(triangles), np.int64)
        starts = np.zeros(n + 1, np.int64)
        for t in range(len(triangles)):
            v = min(new_id[triangles[t, 0]], new_id[triangles[t, 1]], new_id[triangles[t, 2]])
            lowest[t] = v
            starts[v + 1] += 1
        for v in range(n):
            starts[v + 1] += starts[v]
        order = np.empty(len(triangles), np.int64)
        for t in range(len(triangles)):
            order[starts[lowest[t]]] = t
            starts[lowest[t]] += 1
        return order

    @_nb.njit(cache=True, nogil=True)
    def _slots_by_vertex(target, n):
        starts = np.zeros(n + 1, np.int64)
        for v in target:
            starts[v + 1] += 1
        for v in range(n):
            starts[v + 1] += starts[v]
        fill = starts[:n].copy()
        order = np.empty(len(target), np.int64)
        for i in range(len(target)):
            v = target[i]
            order[fill[v]] = i
            fill[v] += 1
        return order, starts


#: A vertex is handed out at most this many times by the heap ...  Around CAD slivers (a
#: B-spline face's degenerate edge, fillets cut into strips) the updates lower a vertex by
#: small steps many times over, and in the heap's order by value that converges slowly (a
#: filleted plate: still 3 mm off after 20 000 visits a vertex); what the heap leaves is
#: settled by work-list rounds, which converge there like the Jacobi sweeps.
MAX_VISITS = 64
#: ... and the settling rounds stop after this many (each visits only vertices whose
#: neighbour changed; the filleted plate needs ~1 000).
MAX_ROUNDS = 20_000


def march(upd, phi, fixed, tol, max_visits=MAX_VISITS, max_rounds=MAX_ROUNDS):
    """Lower ``phi`` in place to the discrete eikonal solution: the heap march, then the
    settling rounds (the first of which checks every vertex).

    upd: the :class:`MarchMesh` of the mesh (corner slots and their geometry, in locality
    order); phi: (n,) float64 mm, the seeds' values and ``inf`` elsewhere, in the mesh's
    vertex ids; fixed: (n,) bool, the seeds (never changed); tol: mm, the smallest change
    that is propagated.
    Returns a dict: ``vertices_handed_out``, ``vertices_at_visit_limit`` (by the heap),
    ``settling_rounds``, ``unsettled_vertices`` (still changing when the rounds stopped: 0
    unless ``max_rounds`` was reached).
    """
    if _nb is None:
        raise RuntimeError("numba is not available")
    geometry = (upd.E, upd.W, upd.WW, upd.X, upd.wa, upd.wb)
    local = np.ascontiguousarray(phi[upd.vertex_order])
    local_fixed = np.ascontiguousarray(fixed[upd.vertex_order])
    pops, capped = _march(local, local_fixed, upd.slot_starts, upd.order, upd.target, upd.a,
                          upd.b, *geometry, float(tol), int(max_visits))
    rounds, left = _settle(local, local_fixed, upd.slot_starts, upd.order, upd.a, upd.b,
                           *geometry, float(tol), int(max_rounds))
    phi[upd.vertex_order] = local
    return {"vertices_handed_out": int(pops), "vertices_at_visit_limit": int(capped),
            "settling_rounds": int(rounds), "unsettled_vertices": int(left)}

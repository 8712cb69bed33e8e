"""Tours over holes: zig-zag rows, nearest neighbour, serpentines and windowed 2-opt.

2-opt is *windowed*: a move reverses at most ``window`` consecutive positions
(default 40), all moves of one length are evaluated at once (numpy) and the
non-overlapping improving ones applied together; passes repeat until nothing
improves by more than ``min_gain`` of the path's cost, or a deadline passes.
"""

import time

import numpy as np
from scipy.spatial import cKDTree

from .tolerances import GEOMETRIC_EPS, TWO_OPT_MIN_GAIN

DEFAULT_WINDOW = 40


def _typical_step(x, y):
    """Median nearest-neighbour spacing of points (x, y), for serpentine rows."""
    pts = np.stack([x, y], axis=1)
    if len(pts) < 2:
        return 1.0
    sample = pts[:: max(1, len(pts) // 5000)]
    d, _ = cKDTree(pts).query(sample, k=2)
    step = float(np.median(d[:, 1]))
    return step if step > 0 else 1.0



# ---------------------------------------------------------------- zig-zag

def zigzag_order(points, rows=None):
    """Zig-zag by rows: rows in order, every other row reversed.

    points: (N, 3); rows: (N,) row number of each point (the pattern's slicing
    level; points of a row keep their order along the row).  Without rows, the points
    are rastered along their two longest principal directions at the median spacing.
    Returns (N,) int64 indices.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = len(p)
    if N == 0:
        return np.zeros(0, dtype=np.int64)
    if rows is None or len(rows) != N:
        centred = p - p.mean(axis=0)
        _, _, vt = np.linalg.svd(centred[:: max(1, N // 20000)], full_matrices=False)
        along, across = centred @ vt[0], centred @ vt[1]
        if N > 1:
            d, _ = cKDTree(p).query(p[:: max(1, N // 5000)], k=2)
            step = float(np.median(d[:, 1])) or 1.0
        else:
            step = 1.0
        rows = np.floor((across - across.min()) / step + 0.5).astype(np.int64)
        within = along
    else:
        rows = np.asarray(rows).reshape(-1)
        within = np.arange(N, dtype=np.float64)
    _, rank = np.unique(rows, return_inverse=True)
    rank = rank.reshape(-1)
    key = np.where(rank % 2 == 1, -within, within)
    return np.lexsort((key, rank)).astype(np.int64)


# ---------------------------------------------------------------- 2-opt

def two_opt(tour, cost, window=DEFAULT_WINDOW, deadline=None, max_passes=100,
            min_gain=TWO_OPT_MIN_GAIN):
    """Windowed 2-opt of an open path.

    tour: (n,) int64 node ids; cost(a, b): vectorised symmetric pair cost of node id
    arrays (node id -1 is a free end: cost 0).  A move reverses tour[i+1 .. i+k] for
    k <= window; all moves of one k are evaluated at once and the non-overlapping
    improving ones applied together.  Stops when a pass gains less than ``min_gain`` of
    the path's cost, after ``max_passes`` or at ``deadline`` (a time.perf_counter()
    value).  Returns the tour.
    """
    tour = np.asarray(tour, dtype=np.int64).copy()
    n = len(tour)
    if n < 3:
        return tour
    ext = np.concatenate([[-1], tour, [-1]])           # free ends

    def c(a, b):
        out = cost(np.maximum(a, 0), np.maximum(b, 0))
        return np.where((a < 0) | (b < 0), 0.0, out)

    for _ in range(max_passes):
        improved = False
        edge = c(ext[:-1], ext[1:])                      # edge[i] = cost(ext[i], ext[i+1])
        before = float(edge.sum())
        for k in range(2, min(window, n) + 1):
            # move at i: edges (i, i+1) and (i+k, i+k+1) -> (i, i+k) and (i+1, i+k+1)
            m = len(ext) - k - 1
            if m <= 0:
                break
            i = np.arange(m)
            gain = edge[i] + edge[i + k] - c(ext[i], ext[i + k]) - c(ext[i + 1], ext[i + k + 1])
            cand = np.flatnonzero(gain > GEOMETRIC_EPS)
            if cand.size == 0:
                continue
            chosen = []
            last = -1
            for j in cand.tolist():
                if j > last:
                    chosen.append(j)
                    last = j + k
            sel = np.asarray(chosen, dtype=np.int64)
            pos = sel[:, None] + 1 + np.arange(k)[None, :]
            src = sel[:, None] + k - np.arange(k)[None, :]
            ext[pos] = ext[src].copy()
            improved = True
            edge = c(ext[:-1], ext[1:])
            if deadline is not None and time.perf_counter() > deadline:
                return ext[1:-1]
        if not improved or (deadline is not None and time.perf_counter() > deadline):
            break
        if before - float(edge.sum()) <= min_gain * before:
            break
    return ext[1:-1]


# ---------------------------------------------------------------- nearest neighbour

def nearest_neighbour(features, cost, start=0, k=10):
    """Nearest-neighbour path through every row of ``features``.

    features: (n, d) embedding in which Euclidean distance roughly follows ``cost``;
    cost: vectorised pair cost of index arrays, which decides among the candidates.
    Each point's ``k`` nearest rows (KD-tree, one batch query) are ranked by ``cost``
    once; the walk takes the first unvisited one and asks the tree again (then all
    unvisited points) only when those are used up.  Returns (n,) int64.
    """
    f = np.asarray(features, dtype=np.float64)
    n = len(f)
    if n <= 2:
        return np.roll(np.arange(n, dtype=np.int64), -int(start) if n else 0)
    tree = cKDTree(f)
    kk = min(k + 1, n)
    _, knn = tree.query(f, k=kk)
    knn = np.asarray(knn, dtype=np.int64).reshape(n, kk)
    rows = np.repeat(np.arange(n), kk)
    cc = cost(rows, knn.reshape(-1)).reshape(n, kk)
    cc[knn == np.arange(n)[:, None]] = np.inf
    knn = np.take_along_axis(knn, np.argsort(cc, axis=1, kind="stable"), axis=1)
    lists = knn[:, :-1].tolist() if kk > 1 else [[] for _ in range(n)]
    visited = bytearray(n)
    seen = np.zeros(n, dtype=bool)          # the same, for array look-ups
    out = np.empty(n, dtype=np.int64)
    unvisited = np.arange(n, dtype=np.int64)
    live = n
    cur = int(start)
    for step in range(n):
        out[step] = cur
        visited[cur] = 1
        seen[cur] = True
        live -= 1
        if live == 0:
            break
        nxt = -1
        for j in lists[cur]:
            if not visited[j]:
                nxt = j
                break
        if nxt < 0:
            q = min(n, 64)
            while nxt < 0 and q <= min(n, 1024):
                _, idx = tree.query(f[cur], k=q)
                idx = np.asarray(idx, dtype=np.int64).reshape(-1)
                idx = idx[idx < n]
                free = idx[~seen[idx]]
                if free.size:
                    nxt = int(free[np.argmin(cost(np.full(free.size, cur), free))])
                elif q == n:
                    break
                q = min(n, q * 8) if q < min(n, 1024) else q + 1
            if nxt < 0:
                unvisited = unvisited[~seen[unvisited]]
                nxt = int(unvisited[np.argmin(cost(np.full(unvisited.size, cur), unvisited))])
        cur = nxt
    return out


def serpentine(x, y, group, step):
    """Inside every group at once: rows of height ``step`` along y, alternately along
    +x and -x.  Returns (N,) int64, grouped by group (groups in increasing order)."""
    row = np.floor(y / step).astype(np.int64)
    row -= row.min() if len(row) else 0
    key = np.where(row % 2 == 1, -x, x)
    return np.lexsort((key, row, group)).astype(np.int64)

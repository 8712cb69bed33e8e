"""Chaining level-set segments by mesh topology.

Two segments of one level join where their triangles share a mesh edge: the
end node of one is the start node of the next (``levelset`` makes nodes per
(level, edge), so this is an index lookup, never a coordinate comparison).
Chains are then ranked with pointer doubling, which gives every segment its
arc-length position along its chain in O(s log L) vectorised steps instead of
a Python walk over segments.
"""

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from .compiled import nb as _nb


@dataclass
class Chains:
    """Segments grouped into chains, with arc-length positions.

    seg_chain:    (s,) int64, chain index of every segment.
    seg_s0:       (s,) float64, arc length (mm) from the chain start to the
                  segment start.
    seg_s1:       (s,) float64, arc length to the segment end; equal, bit for
                  bit, to ``seg_s0`` of the next segment.
    seg_next:     (s,) int64, next segment in the chain, -1 at the end.
    seg_rank:     (s,) int64, position of the segment along its chain (0, 1, ...).
    chain_level:  (C,) int64, level index of each chain.
    chain_length: (C,) float64, total arc length, mm.
    chain_closed: (C,) bool, True for loops (end node == start node).
    chain_head:   (C,) int64, first segment of each chain.
    report:       dict with counts (chains, closed, breaks not on a boundary).
    """

    seg_chain: np.ndarray
    seg_s0: np.ndarray
    seg_s1: np.ndarray
    seg_next: np.ndarray
    seg_rank: np.ndarray
    chain_level: np.ndarray
    chain_length: np.ndarray
    chain_closed: np.ndarray
    chain_head: np.ndarray
    report: dict

    @property
    def n_chains(self):
        return len(self.chain_level)

    def ordered_segments(self):
        """(s,) int64 segment indices sorted by chain, then along the chain."""
        return np.lexsort((self.seg_rank, self.seg_chain))


def _rank(prev, weight):
    """Pointer doubling along ``prev`` links (acyclic).

    prev:   (s,) int64, predecessor of each item or -1 at a chain head.
    weight: (s,) float64, weight of each item.
    Returns ``(head (s,) int64, before (s,) float64)``: the head of each
    item's chain and the sum of the weights of all items before it.
    """
    n = len(prev)
    idx = np.arange(n, dtype=np.int64)
    has = prev >= 0
    ptr = np.where(has, prev, idx)
    acc = np.where(has, weight[np.where(has, prev, 0)], 0.0)
    active = np.nonzero(ptr != idx)[0]
    while len(active):
        p = ptr[active]
        acc[active] = acc[active] + acc[p]
        ptr[active] = ptr[p]
        active = active[ptr[active] != ptr[ptr[active]]]
    return ptr, acc


def _walk(nxt, lengths, starts, seg_chain, seg_s0, seg_rank, first_chain, budget):
    """Walk from ``starts`` along ``nxt`` in lock step, one segment per step.

    Fills ``seg_chain`` and ``seg_s0`` for every segment reached; a walk stops
    at the end of an open chain or when it comes back to its start (a loop).
    Returns ``(closed (k,) bool, finished)``; ``finished`` is False when the
    step budget ran out (very long chains: the caller falls back to pointer
    doubling).  Cost: (longest chain) numpy steps on arrays of (number of
    chains), so thousands of rows of similar length take milliseconds.
    """
    k = len(starts)
    closed = np.zeros(k, dtype=bool)
    cur = starts.copy()
    chain = np.arange(first_chain, first_chain + k, dtype=np.int64)
    origin = starts.copy()
    acc = np.zeros(k)
    for step in range(budget):
        seg_chain[cur] = chain
        seg_s0[cur] = acc
        seg_rank[cur] = step
        acc = acc + lengths[cur]
        cur = nxt[cur]
        alive = cur >= 0
        back = alive & (cur == origin)
        if back.any():
            closed[chain[back] - first_chain] = True
            alive &= ~back
        if not alive.all():
            cur, chain, origin, acc = cur[alive], chain[alive], origin[alive], acc[alive]
        if len(cur) == 0:
            return closed, True
    return closed, False


def _walk_budget(s):
    """The steps a walk of ``s`` segments may take before pointer doubling takes over."""
    return max(4096, 64 * int(np.sqrt(max(s, 1))))


def _walk_all(nxt, prv, lengths, seg_level, budget=None, max_rounds=8):
    """Chains by lock-step walks: open chains from their heads, then loops.

    Loops have no head: each round starts one walk per level from the
    lowest-numbered segment not yet reached (two loops of one level are
    never started together, so no loop is walked twice).  Returns
    ``(seg_chain, seg_s0, heads, closed)`` or None when a budget is exceeded.
    """
    s = len(nxt)
    budget = _walk_budget(s) if budget is None else budget
    seg_chain = np.full(s, -1, dtype=np.int64)
    seg_s0 = np.zeros(s)
    seg_rank = np.zeros(s, dtype=np.int64)
    heads_open = np.nonzero(prv < 0)[0]
    closed_open, ok = _walk(nxt, lengths, heads_open, seg_chain, seg_s0, seg_rank, 0, budget)
    if not ok:
        return None
    heads = [heads_open]
    closed = [closed_open]
    n = len(heads_open)
    for _ in range(max_rounds):
        left = np.nonzero(seg_chain < 0)[0]
        if len(left) == 0:
            break
        _, first = np.unique(seg_level[left], return_index=True)
        starts = left[first]
        c, ok = _walk(nxt, lengths, starts, seg_chain, seg_s0, seg_rank, n, budget)
        if not ok:
            return None
        heads.append(starts)
        closed.append(c)
        n += len(starts)
    else:
        if np.any(seg_chain < 0):
            return None
    return seg_chain, seg_s0, seg_rank, np.concatenate(heads), np.concatenate(closed)


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _walk_one(start, chain, nxt, lengths, seg_chain, seg_s0, seg_rank, budget):
        """One chain of :func:`_walk` from ``start``: (closed, finished)."""
        cur = start
        acc = 0.0
        for step in range(budget):
            seg_chain[cur] = chain
            seg_s0[cur] = acc
            seg_rank[cur] = step
            acc = acc + lengths[cur]
            cur = nxt[cur]
            if cur < 0:
                return False, True
            if cur == start:
                return True, True
        return False, False

    @_nb.njit(cache=True, nogil=True)
    def _walk_all_kernel(nxt, prv, lengths, seg_level, n_levels, budget, max_rounds):
        """:func:`_walk_all` chain by chain instead of in lock step (each chain's arc length
        summed in the same order, so the same numbers): (finished, seg_chain, seg_s0,
        seg_rank, heads, closed)."""
        s = len(nxt)
        seg_chain = np.full(s, -1, np.int64)
        seg_s0 = np.zeros(s)
        seg_rank = np.zeros(s, np.int64)
        heads = np.empty(s, np.int64)
        closed = np.zeros(s, np.bool_)
        n = 0
        for i in range(s):
            if prv[i] < 0:
                heads[n] = i
                c, ok = _walk_one(i, n, nxt, lengths, seg_chain, seg_s0, seg_rank, budget)
                if not ok:
                    return False, seg_chain, seg_s0, seg_rank, heads[:0], closed[:0]
                closed[n] = c
                n += 1
        first = np.empty(n_levels, np.int64)
        for _ in range(max_rounds + 1):
            first[:] = -1
            left = False
            for i in range(s):          # the lowest-numbered segment not reached, a level
                if seg_chain[i] < 0:
                    left = True
                    if first[seg_level[i]] < 0:
                        first[seg_level[i]] = i
            if not left:
                return True, seg_chain, seg_s0, seg_rank, heads[:n], closed[:n]
            if _ == max_rounds:
                break
            for lv in range(n_levels):  # one loop a level a round, levels in order
                i = first[lv]
                if i < 0:
                    continue
                heads[n] = i
                c, ok = _walk_one(i, n, nxt, lengths, seg_chain, seg_s0, seg_rank, budget)
                if not ok:
                    return False, seg_chain, seg_s0, seg_rank, heads[:0], closed[:0]
                closed[n] = c
                n += 1
        return False, seg_chain, seg_s0, seg_rank, heads[:0], closed[:0]


def _walk_compiled(nxt, prv, lengths, seg_level, budget=None, max_rounds=8):
    """:func:`_walk_all` by the compiled walk (None where it would be)."""
    s = len(nxt)
    budget = _walk_budget(s) if budget is None else budget
    n_levels = int(seg_level.max()) + 1 if s else 0
    ok, seg_chain, seg_s0, seg_rank, heads, closed = _walk_all_kernel(
        nxt, prv, lengths, np.asarray(seg_level, np.int64), n_levels, budget, max_rounds)
    return (seg_chain, seg_s0, seg_rank, heads, closed) if ok else None


def _rank_all(nxt, prv, lengths):
    """Chains by pointer doubling (any chain length); loops found with csgraph."""
    s = len(nxt)
    seg_ids = np.arange(s, dtype=np.int64)
    nxt = nxt.copy()
    prv = prv.copy()
    closed_head = np.zeros(0, dtype=np.int64)
    if s and np.any(prv >= 0):
        linked = nxt >= 0
        g = sparse.coo_matrix((np.ones(int(linked.sum()), dtype=np.int8),
                               (seg_ids[linked], nxt[linked])), shape=(s, s))
        _, labels = csgraph.connected_components(g, directed=False)
        n_lab = labels.max() + 1
        open_comp = np.zeros(n_lab, dtype=bool)
        open_comp[labels[prv < 0]] = True
        in_cycle = ~open_comp[labels]
        if np.any(in_cycle):
            rep = np.full(n_lab, s, dtype=np.int64)
            np.minimum.at(rep, labels[in_cycle], seg_ids[in_cycle])
            closed_head = rep[~open_comp]
            nxt[prv[closed_head]] = -1
            prv[closed_head] = -1
    head, before = _rank(prv, lengths)
    _, rank = _rank(prv, np.ones(s))
    heads = np.nonzero(prv < 0)[0]
    chain_of_head = np.full(s, -1, dtype=np.int64)
    chain_of_head[heads] = np.arange(len(heads), dtype=np.int64)
    closed = np.zeros(len(heads), dtype=bool)
    closed[chain_of_head[closed_head]] = True
    return chain_of_head[head], before, rank.astype(np.int64), heads, closed


def _links(seg_start, seg_end, k):
    """``(next, prev)`` (s,) int64 of segments running from node seg_start to node seg_end
    (s,) among k nodes: s -> n only where s is the one segment ending at a node and n the
    one starting there (a non-manifold node breaks the chain); -1 where there is none."""
    if _nb is not None and len(seg_start):
        return _links_kernel(seg_start, seg_end, k)    # the same arrays, in one pass
    s = len(seg_start)
    seg_ids = np.arange(s, dtype=np.int64)
    start_count = np.bincount(seg_start, minlength=k)
    end_count = np.bincount(seg_end, minlength=k)
    out_seg = np.full(k, -1, dtype=np.int64)
    out_seg[seg_start] = seg_ids
    out_seg[start_count != 1] = -1    # a node shared by more segments: break
    nxt = out_seg[seg_end]
    ok = (nxt >= 0) & (end_count[seg_end] == 1)
    nxt = np.where(ok, nxt, -1)
    prv = np.full(s, -1, dtype=np.int64)
    prv[nxt[nxt >= 0]] = seg_ids[nxt >= 0]
    return nxt, prv


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _links_kernel(seg_start, seg_end, k):
        s = len(seg_start)
        starts = np.zeros(k, np.int64)
        ends = np.zeros(k, np.int64)
        out_seg = np.full(k, -1, np.int64)
        for i in range(s):
            starts[seg_start[i]] += 1
            ends[seg_end[i]] += 1
            out_seg[seg_start[i]] = i
        nxt = np.full(s, -1, np.int64)
        prv = np.full(s, -1, np.int64)
        for i in range(s):
            node = seg_end[i]
            if ends[node] == 1 and starts[node] == 1:
                nxt[i] = out_seg[node]
                prv[out_seg[node]] = i
        return nxt, prv


def chain_segments(segs, topology=None, each_segment_alone=False):
    """Join the segments of :class:`~.levelset.LevelSegments` into chains.

    segs:     level segments (oriented, node-indexed).
    topology: optional, used only to tell chain breaks on the mesh boundary
              from breaks at non-manifold or inconsistently wound edges.
    each_segment_alone: make every segment its own open chain (the thesis'
              plain ``slicing`` method, section 2.4).
    Returns :class:`Chains`.
    """
    s = segs.n_segments
    k = len(segs.node_edge)
    lengths = segs.segment_lengths()
    if each_segment_alone:
        nxt = np.full(s, -1, dtype=np.int64)
        prv = np.full(s, -1, dtype=np.int64)
        n_breaks = 0
    else:
        nxt, prv = _links(segs.seg_start, segs.seg_end, k)
        n_breaks = 0
        if topology is not None:
            # A chain should only end on a boundary edge.
            ends = segs.seg_end[nxt < 0]
            starts = segs.seg_start[prv < 0]
            nodes = np.concatenate([ends, starts])
            counts = topology.edge_count[segs.node_edge[nodes]]
            n_breaks = int(np.count_nonzero(counts != 1))

    if _nb is not None and s:
        walked = _walk_compiled(nxt, prv, lengths, segs.seg_level)
    else:
        walked = _walk_all(nxt, prv, lengths, segs.seg_level)
    if walked is None:
        walked = _rank_all(nxt, prv, lengths)
    seg_chain, seg_s0, seg_rank, heads, closed = walked
    # Order chains by level, then by head index (deterministic).
    order = np.lexsort((heads, segs.seg_level[heads]))
    renumber = np.empty(len(heads), dtype=np.int64)
    renumber[order] = np.arange(len(heads), dtype=np.int64)
    heads = heads[order]
    chain_closed = closed[order]
    seg_chain = renumber[seg_chain]
    nxt = nxt.copy()
    # A loop's last segment has no successor inside the chain.
    last = np.nonzero(nxt >= 0)[0]
    last = last[nxt[last] == heads[seg_chain[last]]]
    last = last[chain_closed[seg_chain[last]]]
    nxt[last] = -1
    seg_s1 = np.where(nxt >= 0, seg_s0[np.where(nxt >= 0, nxt, 0)], seg_s0 + lengths)
    tails = nxt < 0
    chain_length = np.zeros(len(heads))
    chain_length[seg_chain[tails]] = seg_s1[tails]
    report = {
        "segments": int(s),
        "chains": int(len(heads)),
        "closed_chains": int(chain_closed.sum()),
        "breaks_off_boundary": int(n_breaks),
    }
    return Chains(seg_chain, seg_s0, seg_s1, nxt, seg_rank, segs.seg_level[heads].astype(np.int64),
                  chain_length, chain_closed, heads, report)


def chain_polylines(segs, chains):
    """List of (p, 3) float64 polylines, one per chain, in chain order.

    Closed chains repeat their first point at the end.  Meant for tests,
    previews and direction curves, not for the hot path.
    """
    order = chains.ordered_segments()
    cid = chains.seg_chain[order]
    bounds = np.searchsorted(cid, np.arange(chains.n_chains + 1))
    out = []
    for c in range(chains.n_chains):
        sl = order[bounds[c]:bounds[c + 1]]
        pts = np.concatenate([segs.node_points[segs.seg_start[sl]],
                              segs.node_points[segs.seg_end[sl[-1:]]]])
        out.append(pts)
    return out

"""Level-set slicing: where a per-vertex scalar field crosses given levels.

Planes are the level sets of ``f(v) = u·v`` for a unit direction u, but the
code takes any per-vertex field (a surface distance, say).

Symbolic perturbation: a vertex counts as *above* a level when
``f(v) >= level``.  A triangle side crosses a level exactly when one end is
below and the other above, i.e. ``min(f) < level <= max(f)``; so a vertex
lying exactly on a level never creates a segment of its own, a side lying in
the level is never crossed twice, and every crossing triangle has exactly two
crossed sides.  Crossing points are computed once per (edge, level) from the
edge's canonical vertex order, so the two triangles of an edge agree bit for
bit.

Segments are oriented: with consistently wound triangles, each segment runs
from the side crossed below→above (in the triangle's winding) to the side
crossed above→below.  Across a shared edge the neighbour traverses that edge
the other way, so at every crossing node exactly one segment ends and one
starts.  That makes chaining a successor lookup (see ``chains``).
"""

from dataclasses import dataclass

import numpy as np


@dataclass
class LevelSegments:
    """Level-set crossings of a mesh, as nodes and oriented segments.

    node_edge:   (k,) int64, mesh edge of each crossing node.
    node_level:  (k,) int64, level index of each node.
    node_t:      (k,) float64, position along the edge (0 at ``edge_verts[e, 0]``).
    node_points: (k, 3) float64, mm.
    seg_tri:     (s,) int64, the triangle each segment lies in.
    seg_level:   (s,) int64, level index of each segment.
    seg_start:   (s,) int64, node where the segment starts.
    seg_end:     (s,) int64, node where it ends.
    levels:      (L,) float64, the level values (sorted ascending).
    """

    node_edge: np.ndarray
    node_level: np.ndarray
    node_t: np.ndarray
    node_points: np.ndarray
    seg_tri: np.ndarray
    seg_level: np.ndarray
    seg_start: np.ndarray
    seg_end: np.ndarray
    levels: np.ndarray

    @property
    def n_segments(self):
        return len(self.seg_tri)

    def segment_points(self):
        """(s, 2, 3) float64: start and end point of every segment, mm."""
        return np.stack([self.node_points[self.seg_start], self.node_points[self.seg_end]], axis=1)

    def segment_lengths(self):
        """(s,) float64 segment lengths, mm."""
        d = self.node_points[self.seg_end] - self.node_points[self.seg_start]
        return np.sqrt(np.einsum("ij,ij->i", d, d))


def plane_field(vertices, direction):
    """(n,) float64: ``u·v`` for the unit vector along ``direction`` (3,)."""
    u = np.asarray(direction, dtype=np.float64)
    u = u / np.linalg.norm(u)
    return vertices @ u


def level_segments(topology, field, levels):
    """Cut a mesh with levels of a per-vertex scalar field.

    topology: :class:`~.topology.Topology` (consistent winding expected).
    field:    (n,) float64 value at each vertex of ``topology.mesh``.
    levels:   (L,) float64 level values; sorted here if they are not.
    Returns :class:`LevelSegments`.  Interval based: each triangle is paired
    only with the levels in ``(min f, max f]`` (two ``searchsorted`` calls), so
    the cost is proportional to the number of segments, not triangles × levels.
    """
    mesh = topology.mesh
    tris = mesh.triangles
    field = np.asarray(field, dtype=np.float64)
    levels = np.sort(np.asarray(levels, dtype=np.float64).reshape(-1))
    ft = field[tris]                                   # (m, 3)
    fmin = ft.min(axis=1)
    fmax = ft.max(axis=1)
    lo = np.searchsorted(levels, fmin, side="right")   # first level > fmin
    hi = np.searchsorted(levels, fmax, side="right")   # first level > fmax
    count = np.maximum(hi - lo, 0)
    total = int(count.sum())
    seg_tri = np.repeat(np.arange(len(tris), dtype=np.int64), count)
    # level index for each pair: lo[t] + running offset inside the triangle
    offset = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    seg_level = np.repeat(lo, count) + offset
    lv = levels[seg_level]                             # (s,)
    above = ft[seg_tri] >= lv[:, None]                  # (s, 3) bool
    nxt = np.roll(above, -1, axis=1)
    up = (~above) & nxt          # side k goes below -> above along the winding
    down = above & (~nxt)        # side k goes above -> below
    k_start = np.argmax(up, axis=1)
    k_end = np.argmax(down, axis=1)
    e_start = topology.tri_edges[seg_tri, k_start]
    e_end = topology.tri_edges[seg_tri, k_end]

    # Nodes: unique (level, edge) pairs.
    n_edges = len(topology.edge_verts)
    keys = np.concatenate([seg_level * n_edges + e_start, seg_level * n_edges + e_end])
    ukeys, inverse = np.unique(keys, return_inverse=True)
    seg_start = inverse[:total].astype(np.int64)
    seg_end = inverse[total:].astype(np.int64)
    node_level = (ukeys // n_edges).astype(np.int64)
    node_edge = (ukeys % n_edges).astype(np.int64)
    ev = topology.edge_verts[node_edge]
    fa = field[ev[:, 0]]
    fb = field[ev[:, 1]]
    node_t = (levels[node_level] - fa) / (fb - fa)     # fb != fa: the edge is crossed
    va = mesh.vertices[ev[:, 0]]
    vb = mesh.vertices[ev[:, 1]]
    node_points = va + node_t[:, None] * (vb - va)
    return LevelSegments(node_edge, node_level, node_t, node_points,
                         seg_tri, seg_level, seg_start, seg_end, levels)


def barycentric_at_nodes(topology, segs, tri, node):
    """(k, 3) float64 barycentric coordinates of crossing nodes in triangles.

    tri: (k,) triangle indices; node: (k,) node indices, each node lying on a
    side of its triangle.
    """
    tris = topology.mesh.triangles[tri]
    ev = topology.edge_verts[segs.node_edge[node]]
    t = segs.node_t[node]
    bary = np.zeros((len(tri), 3))
    for c in range(3):
        bary[:, c] += np.where(tris[:, c] == ev[:, 0], 1.0 - t, 0.0)
        bary[:, c] += np.where(tris[:, c] == ev[:, 1], t, 0.0)
    return bary

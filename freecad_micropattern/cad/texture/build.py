"""Building the textured solid: tiles, directly built faces, Booleans.

Measured on this machine (docs/benchmarks.md, ``make bench``): OpenCASCADE
spends 15–20 ms per spherical dimple on a curved face in its face/face
intersection alone, whether the tools go in one by one, in one multi-tool
Boolean or in tiles; and validating one face with thousands of holes grows
with the square of the holes.  So the fast path computes the intersections
itself and never runs a Boolean:

1. The rim of every feature (tool ∩ surface) is solved in the face's own
   (u, v) (:func:`.surface.solve_rims`) and fitted with a periodic
   B-spline of degree 7 on 16 poles (10⁻⁸ mm from the tool on the test
   faces, and cheap for ``isValid`` to check).
2. The textured faces are cut into tiles of about ``tile_size`` features
   along Voronoi edges of the features' points (in (u, v) scaled to mm), so
   no tile border touches a rim, by one ``generalFuse`` of the solid's faces
   with the border edges.  Every tile then gets a handful of holes.
3. Each rim becomes a hole in its tile, and the feature's own face (the
   sphere cap) is cut from a patch of the tool's sphere by that same edge
   (``Part.makeSplitShape``, which adds the sphere's pcurve to the edge); a
   cone's face is made from its cone and the rim wire and completed by
   ShapeFix (:mod:`.feature_faces` builds each feature's faces).
   On planar faces the features are OpenCASCADE primitives whose cap lies in
   the plane, so the rim is an exact circle.
4. ``replaceShape`` swaps every tile for the compound of its holed face and
   its feature faces: one solid, no sewing, no Boolean.

Features this cannot build (on the face boundary, across a periodic seam,
overlapping another feature, holes on curved faces, user tools)
are cut or fused afterwards with multi-tool Booleans of ``chunk_size``
tools, in spatial order.
"""

import math
import time

import numpy as np
from scipy.spatial import Voronoi, cKDTree

from ...engine.tolerances import (DIVISION_GUARD, FIX_MAX_TOLERANCE, LENGTH_FLOOR, OCC_CONFUSION,
                                  ROUNDING_EPS, SAME_FACE_EPS, UV_EPS)
from ..freecad_env import import_freecad
from .errors import TextureCancelled, TextureError

FreeCAD, Part, Mesh, MeshPart = import_freecad()

#: Rims are tested against tile borders and the face boundary this much larger.
RIM_MARGIN = 1.08

V = FreeCAD.Vector
V2 = FreeCAD.Base.Vector2d


class Steps:
    """Progress reporting and cancelling between steps.

    progress(fraction, text) is called with 0 <= fraction <= 1; cancel() is
    asked between tiles and Boolean chunks and stops the run with
    :class:`TextureCancelled` when it returns True.
    """

    def __init__(self, progress=None, cancel=None):
        self.progress = progress
        self.cancel = cancel
        self.base = 0.0
        self.span = 1.0

    def stage(self, start, end):
        self.base, self.span = start, end - start

    def tick(self, fraction, text):
        if self.cancel is not None and self.cancel():
            raise TextureCancelled("texture cancelled; the model was not changed")
        if self.progress is not None:
            self.progress(min(1.0, self.base + self.span * max(0.0, min(1.0, fraction))), text)


# ---------------------------------------------------------------- faces on one surface object

def rebuild_on_surfaces(solid, infos):
    """The solid with its curved textured faces rebuilt on ``info.surface``.

    Returns ``(solid, faces)``: faces[i] is the rebuilt face of infos[i] (the
    same face for planes, whose pcurves OpenCASCADE computes on the fly).
    The boundary edges keep being shared with the neighbouring faces; their
    pcurves on the new surface object are added by one ``fix``.
    """
    pairs = []
    for info in infos:
        if info.planar:
            continue
        old = info.face
        if _closed_on_itself(solid, old):
            # a closed face (an ellipsoid's one B-spline face: its wire is a seam and two
            # poles) rebuilt from its wire has no area; it is its surface's whole range
            new = info.surface.toShape(*old.ParameterRange)
        else:
            new = Part.Face(info.surface, old.OuterWire)
            inner = [w for w in old.Wires if not w.isSame(old.OuterWire)]
            if inner:
                new.cutHoles(inner)
        if old.Orientation == "Reversed":
            new = new.reversed()
        pairs.append((old, new))
    if not pairs:
        return solid, [info.face for info in infos]
    rebuilt = solid.replaceShape(pairs)
    rebuilt.fix(OCC_CONFUSION, OCC_CONFUSION, FIX_MAX_TOLERANCE)
    if rebuilt.ShapeType == "Compound" and len(rebuilt.Solids) == 1:
        rebuilt = rebuilt.Solids[0]
    faces = []
    for info in infos:
        faces.append(rebuilt.Faces[info.index])
    for info, face in zip(infos, faces):
        if abs(face.Area - info.face.Area) > SAME_FACE_EPS * max(1.0, info.face.Area):
            raise FaceRebuildError(info.index, face.Area, info.face.Area)
    return rebuilt, faces


def _closed_on_itself(solid, face):
    """True when no edge of ``face`` borders another face of ``solid`` (its edges are seams
    and poles: a whole sphere-like face)."""
    return all(e.Degenerated or len(solid.ancestorsOfType(e, Part.Face)) == 1
               for e in face.Edges)


class FaceRebuildError(TextureError):
    """A face rebuilt on its surface object from its own wires is not the same face (a
    closed B-spline face, whose one wire is a seam and two poles: its area came out 0.09 %
    off).  ``index``: the face's 0-based index in the solid."""

    def __init__(self, index, area, before):
        super().__init__("internal: face %d changed while rebuilding it (area %.9g mm² for "
                         "%.9g)" % (index + 1, area, before))
        self.index = index


# ---------------------------------------------------------------- tiles

def metric_scale(frames):
    """(2,) mm per unit of u and v (medians over the features), for isotropic Voronoi cells."""
    su = np.linalg.norm(frames.su, axis=1)
    sv = np.linalg.norm(frames.sv, axis=1)
    return np.array([np.median(su), np.median(sv)])


def tile_ids(xy, tile_size):
    """(k,) int64 tile of each scaled site (square cells of about tile_size features)."""
    if len(xy) < 2:
        return np.zeros(len(xy), dtype=np.int64)
    spacing = np.median(cKDTree(xy).query(xy, 2)[0][:, 1])
    cell = max(math.sqrt(tile_size) * spacing, LENGTH_FLOOR)
    ij = np.floor((xy - xy.min(axis=0)) / cell).astype(np.int64)
    return ij[:, 0] * 1_000_003 + ij[:, 1]


def crossing_tiles(xy, tiles, rim_xy, own):
    """(k,) bool: a feature's rim (scaled, (k, M, 2)) reaches into another tile's Voronoi cell."""
    tree = cKDTree(xy)
    _, nearest = tree.query(rim_xy.reshape(-1, 2))
    nearest = nearest.reshape(rim_xy.shape[:2])
    return np.any(tiles[nearest] != tiles[own][:, None], axis=1)


def _clip(a, b, lo, hi):
    """Liang–Barsky: the part of segment a-b inside the box [lo, hi], or None."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for k in range(2):
        if abs(d[k]) < DIVISION_GUARD:
            if a[k] < lo[k] or a[k] > hi[k]:
                return None
            continue
        ta, tb = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 >= t1 - ROUNDING_EPS:
            return None
    return a + t0 * d, a + t1 * d


def _chains(pairs):
    """Split an edge list [(a, b), ...] of vertex ids into chains between junctions.

    Returns the chains, each a list of vertex ids.
    """
    adj = {}
    for a, b in pairs:
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    used = set()
    chains = []

    def walk(start, nxt):
        chain = [start, nxt]
        used.add((min(start, nxt), max(start, nxt)))
        prev, cur = start, nxt
        while len(adj[cur]) == 2:
            a, b = adj[cur]
            step = b if a == prev else a
            key = (min(cur, step), max(cur, step))
            if key in used:
                break
            used.add(key)
            chain.append(step)
            prev, cur = cur, step
        return chain

    for node, nbrs in adj.items():
        if len(nbrs) != 2:
            for nb in nbrs:
                if (min(node, nb), max(node, nb)) not in used:
                    chains.append(walk(node, nb))
    for a, b in pairs:                      # closed loops of degree-2 vertices
        if (min(a, b), max(a, b)) not in used:
            chains.append(walk(a, b))
    return chains


def _clip_polyline(pts, lo, hi):
    """Runs (lists of (2,) points) of a polyline inside the box [lo, hi]."""
    runs, cur = [], []
    for a, b in zip(pts[:-1], pts[1:]):
        part = _clip(a, b, lo, hi)
        if part is None:
            if len(cur) > 1:
                runs.append(cur)
            cur = []
            continue
        pa, pb = part
        if cur and np.allclose(cur[-1], pa, rtol=0, atol=UV_EPS):
            cur.append(pb)
        else:
            if len(cur) > 1:
                runs.append(cur)
            cur = [pa, pb]
        if not np.allclose(pb, b, rtol=0, atol=UV_EPS):      # left the box
            runs.append(cur)
            cur = []
    if len(cur) > 1:
        runs.append(cur)
    return runs


def _segment_curve(a, b):
    curve = Part.Geom2d.BSplineCurve2d()
    curve.buildFromPolesMultsKnots([V2(*map(float, a)), V2(*map(float, b))], [2, 2], [0.0, 1.0],
                                   False, 1)
    return curve


def _clear(a, b, tree, radius, scale, step):
    """True when the straight (u, v) segment a-b keeps RIM_MARGIN × radius from every site."""
    length = float(np.linalg.norm((b - a) * scale))
    n = max(2, int(math.ceil(length / step)) + 1)
    pts = (a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)) * scale
    dist, idx = tree.query(pts, k=min(2, tree.n))
    dist, idx = dist.reshape(n, -1), idx.reshape(n, -1)
    return bool(np.all(dist >= RIM_MARGIN * radius[idx]))


def _simplify(pts, tree, radius, scale, step):
    """Indices of a Douglas–Peucker simplification of a polyline that keeps clear of the rims."""
    keep = {0, len(pts) - 1}
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2 or _clear(pts[i], pts[j], tree, radius, scale, step):
            continue
        a, b = pts[i] * scale, pts[j] * scale
        d = b - a
        mid = pts[i + 1:j] * scale
        off = np.abs(d[0] * (mid[:, 1] - a[1]) - d[1] * (mid[:, 0] - a[0])) / max(
            float(np.linalg.norm(d)), DIVISION_GUARD)
        m = i + 1 + int(np.argmax(off))
        keep.add(m)
        stack.extend([(i, m), (m, j)])
    return sorted(keep)


def border_curves(info, xy, tiles, scale, rim_radius):
    """Straight (u, v) segments between the tiles, few of them.

    The Voronoi edges between sites of different tiles (in (u, v) scaled by
    ``scale`` mm per unit; four far ghost sites keep every edge finite) are
    joined into chains between junctions, clipped to the face's parameter
    box and simplified (Douglas–Peucker) as long as the straight pieces keep
    RIM_MARGIN × ``rim_radius`` (scaled, per site) from every site:
    ``generalFuse`` costs about 5 ms per edge on a B-spline face, whatever
    its length.  Straight (u, v) segments, because smooth curves through
    the chains split B-spline faces into pieces whose areas do not add up.
    Returns a list of ``Part.Geom2d.BSplineCurve2d`` (degree 1).
    """
    if len(np.unique(tiles)) < 2:
        return []
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    ext = float((hi - lo).max()) * 10.0 + 1.0
    ghosts = np.array([[lo[0] - ext, lo[1] - ext], [hi[0] + ext, lo[1] - ext],
                       [hi[0] + ext, hi[1] + ext], [lo[0] - ext, hi[1] + ext]])
    vor = Voronoi(np.vstack([xy, ghosts]))
    k = len(xy)
    pairs = []
    for (i, j), verts in zip(vor.ridge_points.tolist(), vor.ridge_vertices):
        if i >= k or j >= k or -1 in verts or tiles[i] == tiles[j]:
            continue
        pairs.append((verts[0], verts[1]))
    u0, u1, v0, v1 = info.bounds
    box_lo, box_hi = np.array([u0, v0]), np.array([u1, v1])
    uv_vertices = vor.vertices / scale
    tree = cKDTree(xy)
    step = 0.25 * float(np.min(rim_radius)) if len(rim_radius) else 1.0
    curves = []
    for chain in _chains(pairs):
        for run in _clip_polyline(uv_vertices[chain], box_lo, box_hi):
            run = np.array(run)
            keep = np.concatenate([[True], np.linalg.norm(np.diff(run, axis=0), axis=1) > UV_EPS])
            run = run[keep]
            if len(run) < 2:
                continue
            idx = _simplify(run, tree, rim_radius, scale, step)
            curves.extend(_segment_curve(run[a], run[b]) for a, b in zip(idx[:-1], idx[1:]))
    return curves


def border_clearance(curves, xy, rim_radius, scale, samples=24):
    """(k,) bool: sites whose rim (radius ``rim_radius``, scaled) a border curve comes near."""
    bad = np.zeros(len(xy), dtype=bool)
    if not curves or len(xy) == 0:
        return bad
    pts = []
    for c in curves:
        n = max(samples, 8 * c.NbPoles)
        ts = np.linspace(c.FirstParameter, c.LastParameter, n)
        pts.extend((q.x, q.y) for q in (c.value(t) for t in ts))
    pts = np.array(pts) * scale
    dist, idx = cKDTree(xy).query(pts, k=min(3, len(xy)))
    dist = dist.reshape(len(pts), -1)
    idx = idx.reshape(len(pts), -1)
    near = dist < RIM_MARGIN * rim_radius[idx]
    bad[np.unique(idx[near])] = True
    return bad


def split_faces(solid, textured, borders):
    """generalFuse of the faces of the solid's textured shells with the tile borders.

    solid: the solid (its textured faces rebuilt), one shell or several (a
    part with internal voids); textured: indices into ``solid.Faces`` of the
    textured faces; borders: their lists of border edges, in that order.
    Returns ``(split_solid, pieces)``: pieces[i] the tile faces of
    ``solid.Faces[textured[i]]``.  A shell without textured faces (a void
    nobody textures) is kept as it is.
    """
    solid_faces = list(solid.Faces)
    shells = solid.Shells
    if len(shells) == 1:
        groups = [(None, list(range(len(solid_faces))))]
    else:
        groups = []
        for shell in shells:
            members = [i for i, f in enumerate(solid_faces)
                       if any(f.isSame(g) for g in shell.Faces)]
            if set(members) & set(textured):
                groups.append((shell, members))
    pieces = [None] * len(textured)
    pairs = []
    for shell, members in groups:
        mine = [j for j, i in enumerate(textured) if i in members]
        edges = [e for j in mine for e in borders[j]]
        faces = [solid_faces[i] for i in members]
        result, images = faces[0].generalFuse(faces[1:] + edges)
        for j in mine:
            pieces[j] = list(images[members.index(textured[j])])
        if shell is None:
            return Part.Solid(Part.Shell(result.Faces)), pieces
        pairs.append((shell, Part.Shell(result.Faces)))
    split = solid.replaceShape(pairs)
    if split.ShapeType != "Solid" and len(split.Solids) == 1:
        split = split.Solids[0]
    return split, pieces


def assign_pieces(pieces, uv, tiles):
    """(k,) index into ``pieces`` of the tile face holding each site (−1: none)."""
    out = np.full(len(uv), -1, dtype=np.int64)
    if not pieces:
        return out
    boxes = np.array([f.ParameterRange for f in pieces])
    order = np.argsort(tiles, kind="stable")
    uniq, starts = np.unique(tiles[order], return_index=True)
    bounds = list(starts) + [len(order)]
    for a, b in zip(bounds[:-1], bounds[1:]):
        members = order[a:b]
        for site in members:
            if out[site] >= 0:
                continue
            u, v = uv[site]
            cand = np.flatnonzero((boxes[:, 0] <= u) & (boxes[:, 1] >= u) &
                                  (boxes[:, 2] <= v) & (boxes[:, 3] >= v))
            hit = -1
            for c in cand:
                if pieces[c].isPartOfDomain(float(u), float(v)):
                    hit = int(c)
                    break
            if hit < 0:
                continue
            out[site] = hit
            # the other sites of this tile are almost always on the same piece
            rest = members[out[members] < 0]
            if len(rest):
                piece = pieces[hit]
                pb = boxes[hit]
                for s in rest:
                    su, sv = uv[s]
                    if pb[0] <= su <= pb[1] and pb[2] <= sv <= pb[3] and \
                            piece.isPartOfDomain(float(su), float(sv)):
                        out[s] = hit
    return out


def holed(piece, edges, flip):
    """``piece`` with the closed ``edges`` as holes (wires reversed when ``flip``)."""
    face = Part.Face(piece)
    wires = [Part.Wire([e]) for e in edges]
    face.cutHoles([w.reversed() for w in wires] if flip else wires)
    return face


def hole_orientation(piece, edge):
    """True when the rim edges must be reversed to be holes of ``piece`` (one area test)."""
    target = piece.Area
    for flip in (True, False):
        if holed(piece, [edge], flip).Area < target:
            return flip
    raise TextureError("internal: a hole could not be cut in a tile")


def assemble(split_solid, pieces, assignment, edges, faces, steps, piece_face=None):
    """Replace every tile with its holed face and its feature faces.

    piece_face: (len(pieces),) id of the solid face each piece comes from;
    the hole orientation is found once per face.
    """
    pairs = []
    flips = {}
    order = np.argsort(assignment, kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(assignment[order])) + 1) if len(order) else []
    for n_done, group in enumerate(groups):
        if not len(group):
            continue
        which = int(assignment[group[0]])
        piece = pieces[which]
        key = (None if piece_face is None else int(piece_face[which]), piece.Orientation)
        if key not in flips:
            flips[key] = hole_orientation(piece, edges[group[0]])
        new = holed(piece, [edges[j] for j in group], flips[key])
        parts = [new]
        for j in group:
            parts.extend(faces[j])
        pairs.append((piece, Part.makeCompound(parts)))
        if n_done % 8 == 0:
            steps.tick(n_done / max(1, len(groups)), "tile %d of %d" % (n_done + 1, len(groups)))
    if not pairs:
        return split_solid
    result = split_solid.replaceShape(pairs)
    if result.ShapeType != "Solid" and len(result.Solids) == 1:
        result = result.Solids[0]
    return result


# ---------------------------------------------------------------- Booleans

def spatial_order(points, cell):
    """Indices of points sorted by a 3D grid of ``cell`` mm (tools of one chunk stay together)."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    ijk = np.floor((points - points.min(axis=0)) / max(cell, LENGTH_FLOOR)).astype(np.int64)
    return np.lexsort((ijk[:, 2], ijk[:, 1], ijk[:, 0]))


def boolean_features(shape, tools, fuse, chunk_size, steps, mode="tiled"):
    """Cut (or fuse) the tools into ``shape``: multi-tool Booleans of ``chunk_size``.

    mode: ``tiled`` (chunks, in the order given), ``single`` (one Boolean
    with every tool), ``onebyone`` (one Boolean per tool).
    """
    if not tools:
        return shape
    if mode == "single":
        chunks = [tools]
    elif mode == "onebyone":
        chunks = [[t] for t in tools]
    else:
        chunks = [tools[i:i + chunk_size] for i in range(0, len(tools), chunk_size)]
    done = 0
    for chunk in chunks:
        steps.tick(done / len(tools), "Boolean: %d of %d features" % (done, len(tools)))
        arg = chunk if len(chunk) > 1 else chunk[0]
        shape = shape.fuse(arg) if fuse else shape.cut(arg)
        done += len(chunk)
        if shape.isNull():
            raise TextureError("OpenCASCADE returned an empty shape from a Boolean")
    if shape.ShapeType == "Compound" and len(shape.Solids) == 1:
        shape = shape.Solids[0]
    return shape


def timed(timings, key):
    """Context manager adding the elapsed seconds to timings[key]."""

    class _T:
        def __enter__(self):
            self.t = time.perf_counter()

        def __exit__(self, *exc):
            timings[key] = timings.get(key, 0.0) + time.perf_counter() - self.t
            return False

    return _T()

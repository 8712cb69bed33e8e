"""Making the textured solid from a :class:`classify.Plan`: tiles, direct features, Booleans.

The phases :func:`texture_solid <.solid.texture_solid>` runs in order (each
timed in the report): split the textured faces into tiles
(:func:`tiled_faces`, :func:`split_tiles`), build the directly made features' faces
(:func:`build_direct`), sew them into the tiles (:func:`assemble`), and cut
the rest with multi-tool Booleans (:func:`cut_booleans`).  The geometry
itself is in :mod:`.build`; why it is fast is in docs/benchmarks.md.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..freecad_env import import_freecad
from . import build
from .feature_faces import (PlanarTool, curved_cone_feature, curved_sphere_feature, rim_alpha,
                            rim_fit_matrix)
from .errors import TextureError
from .surface import RIM_SAMPLES
from .tools import local_tool, placed

FreeCAD, Part, Mesh, MeshPart = import_freecad()


@dataclass
class Tiles:
    """The solid with its textured faces split along tile borders.

    split: that solid; pieces: list of its ``Part.Face`` tile pieces;
    piece_face: (P,) index into ``infos`` of each piece; assignment: (N,)
    int64 piece of each directly built feature, −1 for the others.
    """

    split: object
    pieces: list
    piece_face: np.ndarray
    assignment: np.ndarray


def tiled_faces(infos, loc, cls, plan):
    """Indices into ``infos`` of the faces to rebuild in tiles (more than one tile, or direct
    features)."""
    used = [k for k in range(len(infos))
            if plan.tiled and len(np.unique(plan.tiles[(loc.face == k) & ~cls.skipped])) > 1]
    if not (plan.tiled and (used or plan.direct.any())):
        return []
    return sorted(set(used) | {k for k in range(len(infos))
                               if np.any(plan.direct & (loc.face == k))})


def _borders(infos, loc, rims, cls, plan, rebuild):
    """Tile border edges of every rebuilt face; features too near a border are no longer direct."""
    borders = []
    for k in rebuild:
        sel = np.flatnonzero((loc.face == k) & ~cls.skipped)
        scale = rims.scales[k]
        xy = loc.uv[sel] * scale
        grown = (rims.uv[sel] - loc.uv[sel][:, None, :]) * scale
        radius = np.max(np.linalg.norm(grown, axis=2), axis=1)
        curves = build.border_curves(infos[k], xy, plan.tiles[sel], scale, radius)
        near = build.border_clearance(curves, xy, radius, scale)
        plan.crossing[sel[near & plan.direct[sel]]] = True
        plan.direct[sel[near]] = False
        borders.append([c.toShape(infos[k].surface) for c in curves])
    return borders


def split_tiles(solid, infos, loc, rims, cls, plan, rebuild):
    """:class:`Tiles` of the solid with the faces ``rebuild`` (:func:`tiled_faces`) tiled.

    Updates ``plan``: features too near a tile border, or in no piece, are
    no longer built directly.
    """
    rebuilt, _ = build.rebuild_on_surfaces(solid, [infos[k] for k in rebuild])
    borders = _borders(infos, loc, rims, cls, plan, rebuild)
    split, pieces = build.split_faces(rebuilt, [infos[k].index for k in rebuild],
                                      borders)
    piece_list, piece_face = [], []
    assignment = np.full(len(loc.points), -1, dtype=np.int64)
    for k, face_pieces in zip(rebuild, pieces):
        sel = np.flatnonzero(plan.direct & (loc.face == k))
        got = build.assign_pieces(face_pieces, loc.uv[sel], plan.tiles[sel])
        good = got >= 0
        assignment[sel[good]] = got[good] + len(piece_list)
        piece_list.extend(face_pieces)
        piece_face.extend([k] * len(face_pieces))
    lost = plan.direct & (assignment < 0)
    if lost.any():
        plan.direct &= ~lost
    return Tiles(split, piece_list, np.array(piece_face), assignment)


def build_direct(spec, infos, loc, rims, plan, tiles, steps):
    """``(edges, faces)``: dicts feature index -> rim edge and -> its ``Part.Face`` list.

    A feature OpenCASCADE fails to build is left to the Booleans (``plan``
    and ``tiles.assignment`` are updated).
    """
    edges, faces, failed = {}, {}, []
    fit = rim_fit_matrix(2.0 * np.pi * np.arange(RIM_SAMPLES) / RIM_SAMPLES)
    alpha = rim_alpha(spec) if spec.feature == "sphere" else None
    planar_tool = None
    order = np.flatnonzero(plan.direct)
    p, nrm = loc.points, loc.normals
    for count, i in enumerate(order):
        info = infos[loc.face[i]]
        try:
            if info.planar:
                if planar_tool is None:
                    planar_tool = PlanarTool(spec)
                e, fs = planar_tool.feature(p[i], nrm[i])
            elif spec.feature == "cone":
                e, fs = curved_cone_feature(info, spec, rims.uv[i], fit, p[i], nrm[i])
            else:
                e, fs = curved_sphere_feature(info, spec, rims.uv[i], fit, p[i], nrm[i], alpha)
        except (Part.OCCError, TextureError, RuntimeError, ValueError):
            failed.append(i)
            continue
        edges[i], faces[i] = e, fs
        if count % 200 == 0:
            steps.tick(count / max(1, len(order)), "features %d of %d" % (count, len(order)))
    for i in failed:
        plan.direct[i] = False
        tiles.assignment[i] = -1
    return edges, faces


def assemble(tiles, plan, edges, faces, steps):
    """The split solid with the direct features' faces sewn into their tile pieces."""
    sel = np.flatnonzero(plan.direct)
    return build.assemble(tiles.split, tiles.pieces, tiles.assignment[sel],
                          [edges[i] for i in sel], [faces[i] for i in sel], steps,
                          tiles.piece_face)


def tool_reach(spec, p, nrm, rim_pts, which):
    """How far (mm) Boolean tools reach past the surface, so they cross it cleanly.

    p, nrm: (N, 3) points and outward normals; rim_pts: (N, M, 3) rims;
    which: (N,) bool, the features made by Booleans.
    """
    if not np.any(which):
        return max(0.25 * spec.reach, 0.02 * spec.radius)
    rise = spec.sign * np.einsum("kmj,kj->km", rim_pts[which] - p[which][:, None, :], nrm[which])
    top = float(np.nanmax(rise)) if rise.size else 0.0
    return max(0.25 * spec.reach, 2.0 * max(top, 0.0) + 0.05 * spec.radius)


def cut_booleans(shape, spec, loc, boolean, above, steps, plain=None, across=None):
    """``shape`` with the features ``boolean`` ((N,) bool) cut (or fused) by Booleans.

    The tools are placed in a spatial order (chunks of neighbours) and reach
    ``above`` mm past the surface.  Drilled holes (pointed pins) among the
    ``plain`` ones ((N,) bool: clear of the boundary and of other features)
    are cut flat and get their points from :func:`drill_points`.  across: optional (N, 3)
    direction each tool's seam is turned to (:func:`.surface.seam_clear_directions`).
    """
    p, nrm = loc.points, loc.normals
    idx = np.flatnonzero(boolean)
    idx = idx[build.spatial_order(p[idx], math.sqrt(spec.chunk_size) * 2.0 * spec.diameter)]
    proto = local_tool(spec, above)
    flat = np.zeros(len(idx), dtype=bool)
    if spec.feature == "hole" and spec.tip > 0 and plain is not None:
        flat = plain[idx]
        flat_proto = local_tool(dataclasses.replace(spec, drill_point=False), above)
    def turn(i):
        return None if across is None or spec.feature == "tool" else across[i]
    tools = [placed(flat_proto if f else proto, p[i], nrm[i], turn(i)) for i, f in zip(idx, flat)]
    mode = {"single": "single", "onebyone": "onebyone"}.get(spec.strategy, "tiled")
    shape = build.boolean_features(shape, tools, spec.fuse, spec.chunk_size, steps, mode)
    if not flat.any():
        return shape
    ends = idx[flat]
    shape, found = drill_points(shape, p[ends] - spec.sign * spec.depth * nrm[ends], nrm[ends],
                                spec)
    again = [placed(proto, p[i], nrm[i], turn(i)) for i in ends[~found]]   # no intact disc
    return build.boolean_features(shape, again, spec.fuse, spec.chunk_size, steps, mode)


def drill_points(shape, ends, normals, spec, tol=1e-6):
    """``(shape, found)``: the flat ends of holes (pins) swapped for their drill points.

    OpenCASCADE intersects every tool face with every part face whose box it
    shares: a drill point's cone with the curved face it never meets.  7.8
    (FreeCAD 1.0) spends seconds on each (IntPatch_ALineToWLine, cone and
    cylinder quadrics), more the more tools a Boolean holds: 200 pointed holes
    on a cylinder take minutes, flat ones a second.  So those holes are cut
    flat, and each flat end (a plane disc bounded by one circle) is replaced by
    the cone lofted from that very circle to the apex: one analytic Cone face
    on the same edge, no sewing, no Boolean, the solid of the pointed Boolean.

    ends, normals: (k, 3) centre of each flat end, the feature's unit normal;
    found: (k,) bool, the ends replaced (the others were not one intact disc).
    """
    found = np.zeros(len(ends), dtype=bool)
    if not len(ends):
        return shape, found
    tree = cKDTree(ends)
    disc = math.pi * spec.radius ** 2
    pairs = []
    for face in shape.Faces:
        if len(face.Edges) != 1 or type(face.Surface).__name__ != "Plane":
            continue
        c = face.CenterOfMass
        dist, i = tree.query((c.x, c.y, c.z))
        if dist > tol or found[i] or abs(face.Area - disc) > tol * disc:
            continue
        n = FreeCAD.Vector(*map(float, normals[i]))
        apex = FreeCAD.Vector(*map(float, ends[i])) - n * (spec.sign * spec.tip)
        rim = face.Edges[0]
        cone = Part.makeLoft([Part.Wire([rim]), Part.Vertex(apex)], False, True).Faces[0]
        mid = (apex + rim.Vertexes[0].Point) * 0.5
        if cone.normalAt(*cone.Surface.parameter(mid)).dot(n) < 0:   # outward: along +n
            cone = cone.reversed()
        pairs.append((face, cone))
        found[i] = True
    if pairs:
        shape = shape.replaceShape(pairs)
        if shape.ShapeType != "Solid" and len(shape.Solids) == 1:
            shape = shape.Solids[0]
    return shape, found

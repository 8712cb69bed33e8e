"""The ``geodesic`` method: rows at equal distance *along the surface*.

The thesis' planes are d apart in space, so on a surface tilted by β to the
slicing direction its rows are d / sin β apart on the surface (its sections
2.4.6 and 2.5.4).  Here rows are level sets of the surface distance from a
seed curve (``geodesic.distance_from_seeds``), cut, chained and placed by the
same level-set, chain and placement code as the planes.

Seeds:
``plane``    the cut of the surface by the plane through its middle,
             normal to the slicing direction (rows at ±d/2, ±3d/2, … from it);
``boundary`` the boundary loop lowest along the slicing direction (rows at
             the margin, margin + d, … from it);
or explicit seed vertices (a selected CAD edge, given by the CAD layer).

On a closed surface (a torus) the row spacing is adjusted to the nearest
value that divides the largest distance evenly, so rows close up without a
crowded or a wide last gap.  Rows shorter than the pitch (where rows shrink to
a singular point such as a sphere's pole seeded from its rim) get no points;
they are counted and located in ``info["singular_rows"]``, and the point
farthest from the seed (where rows end: a pole, a cone tip, a ridge) is
reported in ``info["farthest_point"]``.
"""

import numpy as np

from . import chains as chains_mod
from . import geodesic, layouts, levelset
from .geodesic import distance_from_seeds
from .layouts import anchor_plane
from .flips import flip_within_parents
from .samples import Samples, drop_near_boundary, samples_from_placed
from .placement import place_along_chains
from .quality import distance_to_segments
from .tolerances import LENGTH_FLOOR, RELATIVE_EPS
from .subdivision import (barycentric_on, plane_normal, planar_faces, side_lengths,
                          split_long_edges, split_slivers)
from .ridges import fill_holes, thin_crowded
from .topology import build_topology

SEEDS = ("plane", "boundary")


def plane_cut_seeds(topology, field, level):
    """Seed vertices next to the cut ``field = level`` and their distances to it (mm).

    For every triangle the cut passes through, each corner's distance to the
    cut segment inside that triangle (exact in the triangle's plane); the
    smallest per vertex is kept.  Returns ``(vertices (k,), distances (k,))``.
    """
    segs = levelset.level_segments(topology, field, np.array([level]))
    if segs.n_segments == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    p0 = segs.node_points[segs.seg_start]
    p1 = segs.node_points[segs.seg_end]
    tris = topology.mesh.triangles[segs.seg_tri]
    verts = tris.reshape(-1)
    q = topology.mesh.vertices[verts]
    a = np.repeat(p0, 3, axis=0)
    b = np.repeat(p1, 3, axis=0)
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.where(denom > 0, np.einsum("ij,ij->i", q - a, ab) / np.where(denom > 0, denom, 1), 0.0)
    t = np.clip(t, 0.0, 1.0)
    dist = np.linalg.norm(q - (a + t[:, None] * ab), axis=1)
    best = np.full(topology.mesh.n_vertices, np.inf)
    np.minimum.at(best, verts, dist)
    idx = np.nonzero(np.isfinite(best))[0]
    return idx, best[idx]


def boundary_seeds(topology, field):
    """Vertices of the boundary loop lowest along ``field`` (distance 0).

    Boundary edges are grouped into loops (connected components); the loop
    with the smallest mean field value is the seed, the longest of those
    within :data:`~.tolerances.RELATIVE_EPS` of the mesh's size of it (on a
    flat face seen along its normal every loop is at one height, and rounding
    picked the inner or the outer ring of an annulus by how the part was
    turned).  Returns ``(vertices, zeros)`` or empty arrays for a closed surface.
    """
    from scipy import sparse
    from scipy.sparse import csgraph

    be = topology.boundary_edges
    if len(be) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    n = topology.mesh.n_vertices
    g = sparse.coo_matrix((np.ones(len(be)), (be[:, 0], be[:, 1])), shape=(n, n))
    _, labels = csgraph.connected_components(g, directed=False)
    verts = np.unique(be)
    lab = labels[verts]
    mean = np.bincount(lab, weights=field[verts]) / np.maximum(np.bincount(lab), 1)
    present = np.unique(lab)
    span = float(np.ptp(topology.mesh.vertices, axis=0).max()) + LENGTH_FLOOR
    low = present[mean[present] <= mean[present].min() + RELATIVE_EPS * span]
    ends = topology.mesh.vertices[be]
    length = np.bincount(labels[be[:, 0]], weights=np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1),
                         minlength=labels.max() + 1)
    pick = low[np.argmax(length[low])]
    sel = verts[lab == pick]
    return sel, np.zeros(len(sel))


def geodesic_rows(topology, direction, pitch, margin, layout="square", seed="plane",
                  seed_vertices=None, cache=None, refine_length=None):
    """Rows at equal surface distance from a seed; see the module docstring.

    direction: (3,) unit slicing direction (which way rows advance, and the
    normal of the seed plane); layout: ``rows``, ``square`` or ``hex``;
    seed_vertices: optional (k,) int64 vertices (distance 0) that override
    ``seed``; cache: optional dict reused across calls on one topology (the
    distance field does not depend on the pitch); refine_length: mm, or None: the rows are
    found on a copy of the mesh whose planar faces have no edge longer than this
    (:func:`refined`), so the distance can vary inside a CAD plane's two triangles, and
    mapped back.
    Returns :class:`~.samples.Samples` on ``topology``'s triangles.
    """
    coarse = topology
    fine = shared_copy(topology, direction, seed if seed_vertices is None else "vertices",
                       refine_length, cache)
    if fine is not None:
        topology = fine[0]
    samples = _rows(topology, direction, pitch, margin, layout, seed, seed_vertices, cache)
    if fine is not None:
        samples = _to_coarse(samples, coarse, fine)
    return samples


def shared_copy(topology, direction, seed, refine_length, cache=None):
    """The refined copy (:func:`refined`) the rows along ``direction`` are found on, or None
    (no ``refine_length``, or nothing to split, or a plane seeded by a plane: on one plane the
    distance from the seed line is linear on any triangulation)."""
    flat = seed == "plane" and _in_plane(topology, direction) is not None
    return refined(topology, refine_length, cache) if refine_length and not flat else None


def prepare_march(topology, direction, seed, refine_length, cache):
    """Make, in ``cache``, the refined copy and the march geometry of the mesh the rows along
    ``direction`` are found on (nothing for one plane: its distance is not marched); returns
    the topology the rows are found on (the refined copy, or ``topology``)."""
    fine = shared_copy(topology, direction, seed, refine_length, cache)
    work = fine[0] if fine is not None else topology
    if geodesic.compiled_solver() and _plane(work) is None and work.mesh.n_triangles:
        geodesic.march_geometry(work.mesh, _mesh_cache(cache, work))
    return work


#: A mesh file is refined (as a curved CAD face is) only when it is coarse: triangles with
#: a side longer than this many refine lengths cover :data:`MESH_FILE_SHARE` of its area.
#: An exported mesh is often fine for the pattern already (the 47 k glass STL was split to
#: 81 k triangles for no better rows, 0.48 -> 0.75 s, measured once; the bundled glass STL
#: is checked to get no copy in tests/test_cad_run.py); what needs it is triangles many
#: pitches long (an STL cylinder's 20 mm cap slivers).
MESH_FILE_LENGTH = 4.0
#: (an STL cylinder's long triangles cover 99.6 % of it, a box's 100 %; the glass meshed by
#: MeshPart's 0.04-0.5 %)
MESH_FILE_SHARE = 0.05
#: A refined copy has at most this many triangles, or twice the input's.
REFINED_TRIANGLES = 200_000
#: A triangle whose longest side is this many times its shortest is a sliver: cut into
#: strips (bisection would fan it into ever thinner ones).
SLIVER_ASPECT = 4.0


def refined(topology, length, cache=None):
    """``(fine Topology, parent (m',) int64)``: ``topology`` with no edge of a CAD face longer
    than ``length`` mm where a distance would be linear over more (:mod:`.subdivision`):
    planar faces' triangles and curved faces' large ones bisected, curved faces' slivers cut
    into strips; None when there is nothing to split.  A mesh file (no face ids) has no
    planar faces to tell; where it is coarse (:data:`MESH_FILE_LENGTH`) its large triangles
    and slivers are split as a curved face's:
    an STL cylinder's caps, strips of 20 mm slivers with no vertex inside, held one distance
    value, so no row crossed them (the points there were the holes filled where rows meet,
    within ±5 % 0.80 against 1.00 from the STEP).  Cached per length in ``cache``."""
    key = ("refined", round(float(length), 12))
    if cache is not None and key in cache:
        return cache[key]
    out = None
    mesh = topology.mesh
    planar = planar_faces(mesh)
    if mesh.face_ids is None:
        if not _coarse_mesh_file(mesh, MESH_FILE_LENGTH * length):
            if cache is not None:
                cache[key] = None
            return None
    if mesh.n_triangles:
        budget = max(REFINED_TRIANGLES, 2 * mesh.n_triangles)
        drive = bisected(mesh, length, planar)
        parent = np.arange(mesh.n_triangles, dtype=np.int64)
        if drive.any():
            mesh, parent, _ = split_long_edges(mesh, length, budget, drive)
        slivers = ~planar[parent] & (side_lengths(mesh).max(axis=1) > length)
        cut = None
        if slivers.any():
            cut = split_slivers(mesh, _strip_length(mesh, slivers, length, budget), slivers)
        if cut is not None:
            mesh, parent = cut[0], parent[cut[1]]
        if mesh is not topology.mesh:
            mesh, flips = flip_within_parents(mesh, parent)
            fine = build_topology(mesh, weld_tolerance=0.0)
            fine.report["refine_length_mm"] = float(length)
            fine.report["edges_flipped"] = flips
            out = (fine, parent[fine.kept_triangles])
    if cache is not None:
        cache[key] = out
    return out


#: Triangles :func:`_coarse_mesh_file` looks at (every k-th: the share is an estimate).
COARSE_PROBES = 20_000


def _coarse_mesh_file(mesh, length):
    """True when triangles with a side longer than ``length`` mm cover at least
    :data:`MESH_FILE_SHARE` of ``mesh``'s area, as every k-th of about
    :data:`COARSE_PROBES` of them says (all of them took 36 ms on the 467 k glass, these a
    few; measured once, not in make bench)."""
    m = mesh.n_triangles
    if m == 0:
        return False
    pick = np.arange(0, m, max(1, m // COARSE_PROBES))
    corners = mesh.vertices[mesh.triangles[pick]]
    sides = corners[:, [1, 2, 0]] - corners
    long = np.einsum("ijk,ijk->ij", sides, sides).max(axis=1) > length * length
    areas = mesh.triangle_areas()[pick]         # kept by the mesh: the run's area reads them
    return float(areas[long].sum()) >= MESH_FILE_SHARE * float(areas.sum())


def bisected(mesh, length, planar):
    """(m,) bool: the triangles :func:`refined` bisects for ``length`` mm: the planar faces'
    (``planar`` (m,) bool) and the curved faces' large ones that are not slivers."""
    sides = side_lengths(mesh)
    fat = (sides.min(axis=1) > length) & (sides.max(axis=1) < SLIVER_ASPECT * sides.min(axis=1))
    return planar | fat


def _strip_length(mesh, slivers, length, budget):
    """The piece length for :func:`split_slivers`: ``length``, or longer where the strips
    would pass ``budget`` triangles (a sliver makes about one per piece of each long side)."""
    pieces = np.ceil(side_lengths(mesh)[slivers] / length).sum()
    return length * max(1.0, float(pieces) / max(1, budget - mesh.n_triangles))


def _to_coarse(samples, coarse, fine):
    """The samples found on the refined copy, on ``coarse``'s triangles (same points)."""
    tri = fine[1][samples.tri]
    bary = barycentric_on(coarse.mesh, samples.points, tri)
    info = dict(samples.info)
    info["refined_mesh"] = {"triangles": int(fine[0].mesh.n_triangles),
                            "from_triangles": int(coarse.mesh.n_triangles),
                            "max_edge_mm": fine[0].report["refine_length_mm"]}
    return Samples(tri, bary, samples.points, samples.row, samples.chain, info,
                   topology=coarse)


def _rows(topology, direction, pitch, margin, layout, seed, seed_vertices, cache):
    mesh = topology.mesh
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    f = mesh.vertices @ u
    level0 = 0.5 * (f.min() + f.max())
    phi, dinfo, seed_used = _distance_field(topology, u, f, level0, seed, seed_vertices, cache)
    spacing = layouts.row_spacing(pitch, layout)
    finite = np.isfinite(phi)
    reach = float(np.max(phi[finite])) if finite.any() else 0.0
    closed_surface = len(topology.boundary_edges) == 0
    if closed_surface and reach > 0:
        spacing = reach / max(1, int(np.rint(reach / spacing)))
    field, levels = _row_levels(phi, f, level0, seed_used, reach, spacing, margin)
    segs = levelset.level_segments(topology, field, levels)
    ch = chains_mod.chain_segments(segs, topology)
    # signed row number: its parity sets the hexagonal shift
    if seed_used == "plane":
        half = len(levels) // 2
        row_index = ch.chain_level - half
    else:
        row_index = ch.chain_level.copy()
    lay = layouts.layout_for_chains(segs, ch, pitch, margin, layout, row_index,
                                    anchor_plane(topology, u, segs, ch))
    placed = place_along_chains(segs, ch, pitch, margin, layout=lay)
    samples = samples_from_placed(topology, segs, placed)
    samples, n_edge = drop_near_boundary(samples, topology, margin)
    # where rows meet (a ridge of the distance), the rows nearest the seed keep their points
    samples, n_thin = thin_crowded(samples, topology, pitch, np.abs(levels[samples.row]),
                                   cache=cache)
    samples, n_fill = fill_holes(samples, topology, pitch, margin, cache=cache)
    samples.info.update(ch.report)
    samples.info["dropped_near_boundary"] = n_edge
    samples.info["where_rows_meet"] = {"removed": n_thin, "added": n_fill}
    dropped = (ch.chain_length < pitch) & (ch.chain_length > 0)
    centres = np.zeros((ch.n_chains, 3))
    if np.any(dropped):
        np.add.at(centres, ch.seg_chain, segs.node_points[segs.seg_start])
        cnt = np.bincount(ch.seg_chain, minlength=ch.n_chains)
        centres = centres / np.maximum(cnt, 1)[:, None]
    far = int(np.argmax(np.where(finite, phi, -np.inf)))
    on_boundary = bool(np.isin(far, topology.boundary_edges))
    samples.info.update({
        "farthest_point": {"at": [float(c) for c in mesh.vertices[far]], "distance_mm": reach,
                           "on_boundary": on_boundary},
        "levels": int(len(levels)), "row_spacing_mm": float(spacing), "seed": seed_used,
        "distance": dinfo, "layout": layout,
        "singular_rows": {"count": int(dropped.sum()),
                          "at": [[float(c) for c in p] for p in centres[dropped][:20]]},
    })
    return samples


def _distance_field(topology, u, f, level0, seed, seed_vertices, cache):
    """(phi (n,) mm, distance info, seed used): surface distance of every vertex from the
    seed; cached per direction and seed (it does not depend on the pitch)."""
    key = (tuple(np.round(u, 12)), seed, None if seed_vertices is None else len(seed_vertices),
           topology.mesh.n_triangles)
    if cache is not None and key in cache:
        return cache[key]
    if seed_vertices is not None:
        sv = np.asarray(seed_vertices, np.int64)
        vals = np.zeros(len(sv))
        seed_used = "vertices"
    elif seed == "boundary":
        sv, vals = boundary_seeds(topology, f)
        seed_used = "boundary"
    else:
        flat = _on_one_plane(topology, u, f, level0)
        if flat is not None:
            if cache is not None:
                cache[key] = flat
            return flat
        sv, vals = plane_cut_seeds(topology, f, level0)
        seed_used = "plane"
    if len(sv) == 0:               # the middle plane misses the mesh, or no boundary
        sv, vals = (boundary_seeds(topology, f) if seed_used == "plane"
                    else plane_cut_seeds(topology, f, level0))
        seed_used = "boundary" if seed_used == "plane" else "plane"
    flat = _from_loop_on_one_plane(topology, sv) if seed_used == "boundary" else None
    phi, dinfo = (flat if flat is not None else
                  distance_from_seeds(topology.mesh, sv, vals, cache=_mesh_cache(cache, topology)))
    if cache is not None:
        cache[key] = (phi, dinfo, seed_used)
    return phi, dinfo, seed_used


def _mesh_cache(cache, topology):
    """The part of ``cache`` kept for ``topology``'s mesh (a refined copy has its own), or
    None."""
    if cache is None:
        return None
    return cache.setdefault(("mesh", id(topology.mesh)), {})


def _from_loop_on_one_plane(topology, loop):
    """``(phi, info)``: on a mesh that is one plane, every vertex's exact distance (in the
    plane) to the boundary loop whose vertices are ``loop``; else None.  Rows from a
    boundary are then true parallels of it (circles on an annulus), however the plane was
    triangulated; marching the distance across a triangulation bends them."""
    if _plane(topology) is None or len(loop) == 0:
        return None
    be = topology.boundary_edges
    on_loop = np.zeros(topology.mesh.n_vertices, dtype=bool)
    on_loop[loop] = True
    seg = topology.mesh.vertices[be[on_loop[be[:, 0]] & on_loop[be[:, 1]]]]
    if len(seg) == 0:
        return None
    step = float(np.median(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)))
    phi = distance_to_segments(topology.mesh.vertices, seg, resolution=max(step, LENGTH_FLOOR))
    phi[loop] = 0.0
    return phi, {"field": "plane: exact distance to the boundary loop", "seeds": int(len(loop)),
                 "unreached_vertices": 0}


def _plane(topology):
    """The plane normal of ``topology``'s mesh (:func:`.subdivision.plane_normal`), or None;
    computed once per topology (every candidate direction asks)."""
    if not hasattr(topology, "_plane_normal"):
        topology._plane_normal = plane_normal(topology.mesh)
    return topology._plane_normal


def _in_plane(topology, u):
    """|u_t|, the length of the part of the unit direction ``u`` in the mesh's plane, when the
    mesh is one plane and ``u`` is not (nearly) its normal; else None."""
    n = _plane(topology)
    if n is None:
        return None
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    in_plane = float(np.linalg.norm(u - (u @ n) * n))
    return in_plane if in_plane >= 1e-3 else None


def _on_one_plane(topology, u, f, level0):
    """``(phi, info, "plane")`` on a mesh that is one plane (or parallel ones), else None.

    There the distance along the surface from the seed line (the plane's cut by
    ``u·x = level0``) is ``|u·x - level0| / |u_t|``, ``u_t`` the part of ``u`` in the plane:
    rows are straight lines d apart, as a designer expects on a flat face, also around its
    holes (the marched distance bends around a hole and its rows meet in a cusp behind it,
    crowding points there).  None when ``u`` is (nearly) the plane's normal.
    """
    in_plane = _in_plane(topology, u)
    if in_plane is None or not np.any(f >= level0) or not np.any(f < level0):
        return None
    phi = np.abs(f - level0) / in_plane
    return phi, {"field": "plane: the faces are one plane, rows are straight lines",
                 "seeds": 0, "unreached_vertices": 0}, "plane"


def _narrow_face_levels(field, levels, margin):
    """``levels``, or one row when none of them is farther than the margin from both ends of
    the field (a strip narrower than d + 2·margin across the rows: rows at ±d/2 from the seed
    are both too near its edges, a row along it fits): on the seed itself when the seed is
    far enough from both ends, else in the middle of what the margin leaves.  (The seed plane
    halves the strip in space, not along the surface: on a 3 mm fillet band cut at its middle
    height the seed lay 1.57 mm from one edge and 3.14 mm from the other, and at d = 4 mm no
    row was left; its middle holds one closed row.)"""
    if len(field) == 0:
        return levels
    lo, hi = float(field.min()) + margin, float(field.max()) - margin
    if np.any((levels >= lo) & (levels <= hi)) or lo > hi:
        return levels
    return np.zeros(1) if lo <= 0.0 <= hi else np.array([0.5 * (lo + hi)])


def _row_levels(phi, f, level0, seed_used, reach, spacing, margin):
    """(field (n,), levels (L,)): the field the rows are level sets of, and their values."""
    finite = np.isfinite(phi)
    if seed_used == "plane":
        # Signed distance: smooth across the seed (no V-kink to interpolate),
        # and exact on a plane however coarse its triangles.  The seed is the
        # whole cut f = level0, so the sign of f - level0 only changes there.
        field = np.where(f >= level0, phi, -phi)
        k = np.arange(max(0, int(np.floor(reach / spacing - 0.5)) + 1))
        levels = np.concatenate([-(k[::-1] + 0.5) * spacing, (k + 0.5) * spacing])
        levels = _narrow_face_levels(field[finite], levels, margin)
    else:
        field = phi
        k = np.arange(max(0, int(np.floor((reach - margin) / spacing)) + 1))
        levels = margin + spacing * k
    field = np.where(finite, field, np.nan_to_num(field, nan=0.0, posinf=reach + spacing,
                                                   neginf=-reach - spacing))
    return field, levels

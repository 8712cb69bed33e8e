"""Property tests of slicing, chaining and placement on random meshes."""

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

import meshes
from freecad_micropattern.engine import build_topology
from freecad_micropattern.engine import chains as chains_mod
from freecad_micropattern.engine import levelset, methods
from freecad_micropattern.engine.placement import place_along_chains


def random_surface(seed, kind):
    """A random mesh: a bumpy grid (open), a bumpy sphere-like closed surface, or a quantised
    grid."""
    rng = np.random.default_rng(seed)
    if kind == 0:
        nx, ny = rng.integers(3, 25, size=2)
        m = meshes.saddle(size=10.0, k=rng.uniform(-0.1, 0.1), n=int(nx))
        m.vertices[:, :2] += rng.uniform(-0.1, 0.1, size=(len(m.vertices), 2)) * 10.0 / nx
        m.vertices[:, 2] += rng.normal(0, 0.2, size=len(m.vertices))
        return m
    if kind == 1:
        m = meshes.torus(R=rng.uniform(6, 10), r=rng.uniform(1, 4),
                         n_major=int(rng.integers(8, 40)), n_minor=int(rng.integers(5, 20)))
        m.vertices += rng.normal(0, 0.05, size=m.vertices.shape)
        return m
    # vertices on an integer lattice so that many lie exactly on levels
    m = meshes.saddle(size=8.0, k=0.0, n=int(rng.integers(3, 12)))
    m.vertices = np.round(m.vertices * 2.0) / 2.0
    m.vertices[:, 2] = rng.integers(-2, 3, size=len(m.vertices)) * 0.5
    return m


cases = st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 2),
                  st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                  st.floats(0.2, 2.0), st.booleans())


def prepare(seed, kind, direction, pitch, axis):
    mesh = random_surface(seed, kind)
    topo = build_topology(mesh)
    u = (np.array([1.0, 0.0, 0.0]) if axis or np.linalg.norm(direction) < 1e-3
         else np.array(direction))
    u = u / np.linalg.norm(u)
    f = topo.mesh.vertices @ u
    if axis:
        # levels exactly at vertex values: the degenerate case crossSections doubles
        levels = np.unique(f)[::2]
    else:
        levels = methods.plane_levels(f, pitch, pitch / 2)
    return topo, f, levels


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_segment_ends_lie_on_their_level(case):
    seed, kind, direction, pitch, axis = case
    topo, f, levels = prepare(seed, kind, direction, pitch, axis)
    segs = levelset.level_segments(topo, f, levels)
    # interpolate the field at each node: it equals the node's level
    ev = topo.edge_verts[segs.node_edge]
    fn = f[ev[:, 0]] + segs.node_t * (f[ev[:, 1]] - f[ev[:, 0]])
    np.testing.assert_allclose(fn, levels[segs.node_level], atol=1e-9)
    assert np.all((segs.node_t >= 0) & (segs.node_t <= 1))
    # every node is on a side of the triangle of the segments that use it
    for which in (segs.seg_start, segs.seg_end):
        assert np.all(np.any(topo.tri_edges[segs.seg_tri] == segs.node_edge[which][:, None],
                             axis=1))
    # no segment is produced twice: (triangle, level) pairs are unique
    key = segs.seg_tri * (len(levels) + 1) + segs.seg_level
    assert len(np.unique(key)) == len(key)
    # no node is produced twice
    nkey = segs.node_edge * (len(levels) + 1) + segs.node_level
    assert len(np.unique(nkey)) == len(nkey)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_chains_are_connected_through_shared_edges(case):
    seed, kind, direction, pitch, axis = case
    topo, f, levels = prepare(seed, kind, direction, pitch, axis)
    segs = levelset.level_segments(topo, f, levels)
    ch = chains_mod.chain_segments(segs, topo)
    order = ch.ordered_segments()
    cid = ch.seg_chain[order]
    assert np.all(ch.seg_chain >= 0)
    same = cid[1:] == cid[:-1]
    a, b = order[:-1][same], order[1:][same]
    # consecutive segments of a chain meet in one node (a mesh edge shared by their triangles)
    np.testing.assert_array_equal(segs.seg_end[a], segs.seg_start[b])
    shared = segs.node_edge[segs.seg_end[a]]
    np.testing.assert_array_equal(topo.edge_count[shared] >= 2, True)
    assert np.all(segs.seg_level[a] == segs.seg_level[b])
    assert np.all(segs.seg_tri[a] != segs.seg_tri[b])
    # arc length is continuous along a chain
    np.testing.assert_allclose(ch.seg_s1[a], ch.seg_s0[b], rtol=0, atol=0)
    # open chains end on the boundary; loops close on themselves
    heads = ch.chain_head
    tails = np.nonzero(ch.seg_next < 0)[0]
    closed = ch.chain_closed
    tail_of = np.empty(ch.n_chains, dtype=np.int64)
    tail_of[ch.seg_chain[tails]] = tails
    np.testing.assert_array_equal(segs.seg_start[heads[closed]], segs.seg_end[tail_of[closed]])
    open_ends = np.concatenate([segs.seg_start[heads[~closed]], segs.seg_end[tail_of[~closed]]])
    assert np.all(topo.edge_count[segs.node_edge[open_ends]] == 1)
    assert ch.report["breaks_off_boundary"] == 0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases, st.sampled_from(["centred", "thesis"]))
# found on FreeCAD 1.0's run: a direction 2e-16 off Z put a level along an edge and back
@example(case=(0, 2, (0.0, 2.220446049250313e-16, 1.0), 1.0, False), mode="centred")
def test_consecutive_points_are_one_pitch_apart_along_the_chain(case, mode):
    seed, kind, direction, pitch, axis = case
    topo, f, levels = prepare(seed, kind, direction, pitch, axis)
    segs = levelset.level_segments(topo, f, levels)
    ch = chains_mod.chain_segments(segs, topo)
    placed = place_along_chains(segs, ch, pitch, pitch / 2, mode)
    # arc-length position of every point, from its segment
    s = ch.seg_s0[placed.seg] + placed.frac * (ch.seg_s1[placed.seg] - ch.seg_s0[placed.seg])
    same = placed.chain[1:] == placed.chain[:-1]
    gaps = np.diff(s)[same]
    for c in np.unique(placed.chain):
        sel = placed.chain == c
        # consecutive positions (a point where the chain folds onto itself is dropped)
        g = np.diff(s[sel])[np.diff(placed.index[sel]) == 1]
        if ch.chain_closed[c] and mode == "centred":
            step = ch.chain_length[c] / np.rint(ch.chain_length[c] / pitch)
            np.testing.assert_allclose(g, step, rtol=1e-7, atol=1e-9)
        else:
            np.testing.assert_allclose(g, pitch, rtol=1e-7, atol=1e-9)
            assert s[sel].min() >= pitch / 2 - 1e-9
            assert s[sel].max() <= ch.chain_length[c] - pitch / 2 + 1e-9
    assert np.all(gaps > 0)
    # nothing is produced twice
    assert len(np.unique(placed.chain * 10**6 + placed.index)) == len(placed.chain)
    if len(placed.points) > 1 and not axis:
        # (with levels through vertices two branches of a level may touch at a
        # saddle vertex, and a point there legitimately lies on both)
        from scipy.spatial import cKDTree

        d, _ = cKDTree(placed.points).query(placed.points, k=2)
        assert d[:, 1].min() > 1e-9


def test_vertex_exactly_on_level_gives_single_clean_rows():
    """A plane through a row of vertices: one chain per row, no doubled segment."""
    m = meshes.plane(10.0, 10.0, nu=11, nv=11)      # vertices every 1 mm
    topo = build_topology(m)
    f = topo.mesh.vertices[:, 0]
    levels = np.arange(-4.0, 5.0, 1.0)              # exactly through vertex rows
    segs = levelset.level_segments(topo, f, levels)
    ch = chains_mod.chain_segments(segs, topo)
    assert ch.n_chains == len(levels)
    np.testing.assert_allclose(ch.chain_length, 10.0)
    placed = place_along_chains(segs, ch, 1.0, 0.5)
    assert len(placed.points) == len(levels) * 10


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_pointer_doubling_fallback_agrees_with_lock_step_walks(case):
    """Very long chains fall back to pointer doubling; both give the same chains."""
    seed, kind, direction, pitch, axis = case
    topo, f, levels = prepare(seed, kind, direction, pitch, axis)
    segs = levelset.level_segments(topo, f, levels)
    walked = chains_mod.chain_segments(segs, topo)
    original = chains_mod._walk_all
    chains_mod._walk_all = lambda *a, **k: None
    try:
        doubled = chains_mod.chain_segments(segs, topo)
    finally:
        chains_mod._walk_all = original
    assert walked.n_chains == doubled.n_chains
    np.testing.assert_array_equal(walked.chain_closed, doubled.chain_closed)
    np.testing.assert_allclose(walked.chain_length, doubled.chain_length, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(walked.chain_level, doubled.chain_level)
    # same segments in the same chains (chain numbering is deterministic)
    np.testing.assert_array_equal(walked.seg_chain, doubled.seg_chain)


def _compiled_case(module, case):
    """(topo, f, levels, segs) of a hypothesis case, skipped where ``module`` has no numba."""
    if module._nb is None:
        pytest.skip("numba is not installed")
    topo, f, levels = prepare(*case)
    return topo, f, levels, levelset.level_segments(topo, f, levels)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases, st.sampled_from(["centred", "thesis"]))
def test_compiled_placement_is_the_numpy_placement(case, mode):
    """placement._spread_compiled (numba) against the numpy expressions it stands in for: the
    same segments, fractions, points and indices, levels through vertices included."""
    from freecad_micropattern.engine import placement

    topo, f, levels, segs = _compiled_case(placement, case)
    pitch = case[3]
    ch = chains_mod.chain_segments(segs, topo)
    layout = placement.chain_layout(ch.chain_length, ch.chain_closed, pitch, pitch / 2, mode)
    compiled = placement._spread_compiled(segs, ch, *layout)
    plain = placement._spread(segs, ch, *layout)
    assert compiled is not None
    for a, b in zip(compiled, plain):
        np.testing.assert_array_equal(a, b)


def test_compiled_placement_on_the_bundled_glass():
    """The same, level sets and placement, on a real tessellation (the bundled STL), rows in
    an odd direction."""
    import os

    from freecad_micropattern.engine import placement, read_mesh

    if placement._nb is None:
        pytest.skip("numba is not installed")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    topo = build_topology(read_mesh(os.path.join(root, "resources", "samples", "glass.stl")))
    f = levelset.plane_field(topo.mesh.vertices, np.array([0.3, -0.5, 0.81]))
    for mode in ("centred", "thesis"):
        levels = methods.plane_levels(f, 0.2, 0.1, mode)
        segs = levelset.level_segments(topo, f, levels)
        plain = _numpy_segments(topo, f, levels)
        for name in _SEGMENT_ARRAYS:
            np.testing.assert_array_equal(getattr(segs, name), getattr(plain, name))
        ch = chains_mod.chain_segments(segs, topo)
        layout = placement.chain_layout(ch.chain_length, ch.chain_closed, 0.2, 0.1, mode)
        compiled = placement._spread_compiled(segs, ch, *layout)
        assert compiled is not None and len(compiled[0]) > 10_000
        for a, b in zip(compiled, placement._spread(segs, ch, *layout)):
            np.testing.assert_array_equal(a, b)


_SEGMENT_ARRAYS = ("node_edge", "node_level", "node_t", "node_points", "seg_tri", "seg_level",
                   "seg_start", "seg_end", "levels", "seg_k_start", "seg_k_end")


def _numpy_segments(topo, f, levels):
    from freecad_micropattern.engine import levelset as ls

    saved, ls._nb = ls._nb, None
    try:
        return ls.level_segments(topo, f, levels)
    finally:
        ls._nb = saved


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases, st.booleans())
def test_compiled_level_sets_are_the_numpy_level_sets(case, unreached):
    """levelset's compiled pass against its numpy expressions: the same nodes and segments in
    the same order and dtype, levels through vertices (ties in a triangle's corners) and
    vertices a field never reaches (inf, as the surface distance leaves them) included."""
    topo, f, levels, _ = _compiled_case(levelset, case)
    if unreached:
        f = f.copy()
        f[::7] = np.inf
    compiled = levelset.level_segments(topo, f, levels)
    plain = _numpy_segments(topo, f, levels)
    for name in _SEGMENT_ARRAYS:
        a, b = getattr(compiled, name), getattr(plain, name)
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)


def _numpy_chains(segs, topo):
    saved, chains_mod._nb = chains_mod._nb, None
    try:
        return chains_mod.chain_segments(segs, topo)
    finally:
        chains_mod._nb = saved


_CHAIN_ARRAYS = ("seg_chain", "seg_s0", "seg_s1", "seg_next", "seg_rank", "chain_level",
                 "chain_length", "chain_closed", "chain_head")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_compiled_chains_are_the_lock_step_chains(case):
    """chains' compiled walk (chain by chain) against the lock-step numpy walks: the same
    chains, numbering, ranks and arc lengths to the bit, loops (several a level) included."""
    topo, f, levels, segs = _compiled_case(chains_mod, case)
    compiled = chains_mod.chain_segments(segs, topo)
    plain = _numpy_chains(segs, topo)
    for name in _CHAIN_ARRAYS:
        np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name),
                                      err_msg=name)
    assert compiled.report == plain.report


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_compiled_segment_lengths_are_numpys(case):
    """The segments' lengths by the compiled pass against numpy's take and einsum: the same
    bits where this numpy sums a row of three as (x0 + x2) + x1, as the pass does, else
    within an ulp."""
    topo, f, levels, segs = _compiled_case(levelset, case)
    compiled, plain = segs.segment_lengths(), segs._segment_lengths_numpy()
    probe = np.random.default_rng(3).normal(size=(500, 3))
    squares = probe * probe
    if np.array_equal(np.einsum("ij,ij->i", probe, probe),
                      (squares[:, 0] + squares[:, 2]) + squares[:, 1]):
        np.testing.assert_array_equal(compiled, plain)
    else:
        np.testing.assert_array_max_ulp(compiled, plain, 1)


def test_compiled_links_are_numpys_at_non_manifold_nodes():
    """Chains' links (the one segment ending at a node to the one starting there) by the
    compiled pass against numpy's counts, on random node lists where many nodes start or end
    several segments (non-manifold, the chain breaks there) or none."""
    if chains_mod._nb is None:
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(11)
    for _ in range(200):
        k, s = int(rng.integers(1, 300)), int(rng.integers(1, 400))
        start, end = rng.integers(0, k, s), rng.integers(0, k, s)
        compiled = chains_mod._links(start, end, k)
        saved, chains_mod._nb = chains_mod._nb, None
        try:
            plain = chains_mod._links(start, end, k)
        finally:
            chains_mod._nb = saved
        for a, b in zip(compiled, plain):
            np.testing.assert_array_equal(a, b)


def test_compiled_chains_fall_back_where_the_walks_would(monkeypatch):
    """A chain longer than the walk's step budget, and more loops on a level than rounds:
    both walks give up and pointer doubling makes the same chains."""
    if chains_mod._nb is None:
        pytest.skip("numba is not installed")
    topo, f, levels = prepare(3, 1, (0.2, 0.5, 0.7), 0.5, False)      # a torus: loops
    segs = levelset.level_segments(topo, f, levels)
    compiled_walk, numpy_walk = chains_mod._walk_compiled, chains_mod._walk_all
    for limit in ({"budget": 2}, {"max_rounds": 0}):
        gave = []
        monkeypatch.setattr(chains_mod, "_walk_compiled", lambda *a, kw=limit: gave.append(
            compiled_walk(*a, **kw)) or gave[-1])
        monkeypatch.setattr(chains_mod, "_walk_all", lambda *a, kw=limit: numpy_walk(*a, **kw))
        compiled = chains_mod.chain_segments(segs, topo)
        assert gave == [None]
        plain = _numpy_chains(segs, topo)
        assert compiled.chain_closed.sum() > 10
        for name in _CHAIN_ARRAYS:
            np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name))

"""The engine's slicer against FreeCAD's own C++ Mesh.crossSections."""

import sys

import numpy as np
import pytest

import meshes
from freecad_micropattern.engine import build_topology
from freecad_micropattern.engine import chains as chains_mod
from freecad_micropattern.engine import levelset

sys.path.append("/usr/lib/freecad-python3/lib")
FreeCAD = pytest.importorskip(
    "FreeCAD", reason="Debian's freecad package is required (make test installs it)")
import Mesh  # noqa: E402  (FreeCAD must be imported first)


def freecad_mesh(mesh):
    return Mesh.Mesh(mesh.corners().reshape(-1, 3).tolist())


def polyline_length(poly):
    return sum((a - b).Length for a, b in zip(poly[1:], poly[:-1]))


def test_plane_through_a_vertex_ring_crosssections_doubles_the_engine_does_not():
    m = meshes.cylinder(radius=10.0, length=20.0, n_around=40, n_len=21)   # a ring every 1 mm
    ring = 40 * 2 * 10.0 * np.sin(np.pi / 40)
    fc = freecad_mesh(m)
    (through,), = [fc.crossSections([(FreeCAD.Vector(0, 5.0, 0), FreeCAD.Vector(0, 1, 0))], 1e-9)]
    # FreeCAD: one polyline that runs round the ring twice
    assert len(through) == 1 and abs(polyline_length(through[0]) - 2 * ring) < 1e-6
    topo = build_topology(m)
    segs = levelset.level_segments(topo, topo.mesh.vertices[:, 1], np.array([5.0]))
    ch = chains_mod.chain_segments(segs, topo)
    assert ch.n_chains == 1 and ch.chain_closed[0]
    np.testing.assert_allclose(ch.chain_length[0], ring, rtol=1e-12)
    # and no node is visited twice
    assert len(np.unique(segs.node_edge)) == len(segs.node_edge)


@pytest.mark.parametrize("direction", [(0, 1, 0), (0.3, 1, 0.2), (1, 0, 0)])
def test_same_chains_as_crosssections_on_generic_planes(direction):
    m = meshes.glass(80, 60)
    topo = build_topology(m)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    f = topo.mesh.vertices @ u
    levels = np.linspace(f.min(), f.max(), 23)[1:-1] + 0.01234      # clear of every vertex
    segs = levelset.level_segments(topo, f, levels)
    ch = chains_mod.chain_segments(segs, topo)
    fc = freecad_mesh(m)
    planes = [(FreeCAD.Vector(*(u * lv)), FreeCAD.Vector(*u)) for lv in levels]
    sections = fc.crossSections(planes, 1e-9)
    for i, polys in enumerate(sections):
        ours = np.sort(ch.chain_length[ch.chain_level == i])
        theirs = np.sort([polyline_length(p) for p in polys])
        assert len(ours) == len(theirs)
        # FreeCAD keeps mesh points in single precision
        np.testing.assert_allclose(ours, theirs, rtol=2e-6, atol=1e-6)

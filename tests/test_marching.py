"""The compiled fast march (engine/marching.py) against the vectorised solver it stands in for,
on real tessellations (MeshPart meshes of STEP parts, the bundled STL) and through the whole
default ``pattern()`` call; and the vectorised solver still there when numba is not."""

import os
import subprocess
import sys

import numpy as np
import pytest
from cad_support import FreeCAD, Part

from freecad_micropattern.cad.tessellate import tessellate_faces
from freecad_micropattern.engine import Settings, build_topology, geodesic, pattern, read_mesh
from freecad_micropattern.engine import marching
from freecad_micropattern.engine.surface_rows import plane_cut_seeds

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLES = os.path.join(ROOT, "resources", "samples")

pytestmark = pytest.mark.skipif(not marching.available(), reason="numba is not installed")


def _both(mesh, seeds, values, monkeypatch):
    compiled = geodesic.distance_from_seeds(mesh, seeds, values)
    with monkeypatch.context() as m:
        m.setenv("MICROPATTERN_SOLVER", "vectorised")
        vectorised = geodesic.distance_from_seeds(mesh, seeds, values)
    return compiled, vectorised


def _plane_seeds(topology, direction):
    f = topology.mesh.vertices @ (np.asarray(direction, float) / np.linalg.norm(direction))
    return plane_cut_seeds(topology, f, 0.5 * (f.min() + f.max()))


def _step_topology(name, deflection, rotate=None):
    shape = Part.read(os.path.join(SAMPLES, name))
    if rotate is not None:
        shape.rotate(*rotate)
    return build_topology(tessellate_faces(shape.Faces, deflection).mesh)


@pytest.mark.parametrize("name, deflection, direction", [
    ("seal.step", 0.01, (0.3, 0.8, -0.52)),     # four faces: two full cylinders with seams
    ("glass.step", 0.05, (1.0, 0.0, 0.0)),      # one freeform B-spline face
    ("arc.step", 0.002, (0.6, 0.0, 0.8)),
])
def test_the_march_finds_the_vectorised_solution_on_real_tessellations(
        name, deflection, direction, monkeypatch):
    topo = _step_topology(name, deflection, rotate=((0, 0, 0), (1, 2, 3), 37.0))
    seeds, values = _plane_seeds(topo, direction)
    assert len(seeds) > 10
    (phi, info), (ref, ref_info) = _both(topo.mesh, seeds, values, monkeypatch)
    assert info["solver"] == "compiled fast march"
    assert ref_info["solver"] == "vectorised band passes"
    assert info["unreached_vertices"] == ref_info["unreached_vertices"]
    finite = np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(phi), finite)
    reach = ref[finite].max()
    assert reach > 1.0
    # both stop within 1e-9 of the mean edge of the discrete eikonal fixed point
    assert np.abs(phi[finite] - ref[finite]).max() < 1e-7 * reach
    np.testing.assert_array_equal(phi[seeds], values)
    # every vertex handed out about once: a march, not a relaxation
    assert info["vertices_handed_out"] < 1.5 * topo.mesh.n_vertices


def test_parts_the_seeds_cannot_reach_stay_unreached(monkeypatch):
    a = Part.makeBox(10, 10, 2)
    b = Part.makeCylinder(3, 5, FreeCAD.Vector(30, 0, 0))
    topo = build_topology(tessellate_faces(a.Faces + b.Faces, 0.05).mesh)
    on_box = np.flatnonzero(topo.mesh.vertices[:, 0] < 0.5)
    (phi, info), (ref, _) = _both(topo.mesh, on_box, np.zeros(len(on_box)), monkeypatch)
    far = topo.mesh.vertices[:, 0] > 20
    assert far.any() and np.all(np.isinf(phi[far])) and np.all(np.isinf(ref[far]))
    assert info["unreached_vertices"] == int(far.sum())
    ok = ~far
    assert np.abs(phi[ok] - ref[ok]).max() < 1e-7


def test_the_default_call_places_the_same_points_with_either_solver(monkeypatch):
    """The bundled STL, the default settings (geodesic, every candidate direction): the same
    winner, the same points, the same figures."""
    mesh = read_mesh(os.path.join(SAMPLES, "arc.stl"))
    fast = pattern(mesh, Settings(pitch=0.5))
    with monkeypatch.context() as m:
        m.setenv("MICROPATTERN_SOLVER", "vectorised")
        slow = pattern(mesh, Settings(pitch=0.5))
    assert fast.info["method"] == slow.info["method"] == "geodesic"
    np.testing.assert_allclose(fast.direction, slow.direction)
    assert fast.count == slow.count > 100
    np.testing.assert_allclose(fast.points, slow.points, atol=1e-6)
    assert fast.quality["within5"] == pytest.approx(slow.quality["within5"], abs=1e-3)


def test_without_numba_the_vectorised_solver_runs():
    """An interpreter where numba cannot be imported (a FreeCAD bundle without it): the
    engine says so and patterns the bundled sample all the same, the quality report by the
    k-d tree, a large CSV table by numpy."""
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "from freecad_micropattern.engine import marching, geodesic, pattern, read_mesh, "
        "Settings\n"
        "assert not marching.available() and not geodesic.compiled_solver()\n"
        "from freecad_micropattern.engine import fixed_text, grid_search, writers\n"
        "assert not grid_search.available() and not fixed_text.available()\n"
        "import numpy as np\n"
        "assert writers.encode_rows(np.full((30000, 2), 0.5)) == b'0.5,0.5\\n' * 30000\n"
        "r = pattern(read_mesh(%r), Settings(pitch=1.0))\n"
        "assert r.count > 50 and r.quality['holes'] is not None, r.count\n"
        "print(r.samples.info['distance']['solver'])\n" % os.path.join(SAMPLES, "arc.stl"))
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "vectorised band passes"


def test_where_slivers_slow_the_heap_the_rounds_settle_the_same_fixed_point(monkeypatch):
    """A B-spline face whose mid-height cut runs along one of its edges (test_cad_refine's
    wavy face, rows along z): MeshPart leaves slivers 0.3 µm wide there, and on the mesh's
    own triangles the updates lower a vertex by small steps thousands of times over (the
    first version of the march hung there; capped at 64 visits it stopped mm short).  The
    heap stops at MAX_VISITS, the settling rounds finish, and the result is the vectorised
    solver's fixed point run to convergence (thousands of sweeps, not its usual 200).  The
    product solves through the intrinsic Delaunay triangles instead (test_intrinsic.py);
    the march must still settle on any triangulation it is given."""
    from cad_support import MAKE

    from freecad_micropattern.cad import pattern_faces
    from freecad_micropattern.engine import surface_rows

    calls = []

    def spy(mesh, seeds, values=None, cache=None):
        phi, info = geodesic.distance_from_seeds(mesh, seeds, values, cache)
        calls.append((mesh, np.asarray(seeds), values, info))
        return phi, info

    monkeypatch.setattr(surface_rows, "distance_from_seeds", spy)
    r = pattern_faces([("wavy", MAKE.wavy_face())], Settings(pitch=1.0, direction="z"),
                      check=None)
    assert r.count > 200
    runs = []
    for mesh, seeds, values, info in calls:
        assert info["unsettled_vertices"] == 0 and info["unreached_vertices"] == 0
        own = marching.MarchMesh(mesh)                  # the mesh's own triangles
        phi = np.full(mesh.n_vertices, np.inf)
        phi[seeds] = values
        fixed = np.zeros(mesh.n_vertices, dtype=bool)
        fixed[seeds] = True
        work = marching.march(own, phi, fixed, 1e-9 * float(np.mean(np.sqrt(own.E))))
        runs.append((work["vertices_at_visit_limit"], mesh, seeds, values, phi, work))
    capped, mesh, seeds, values, phi, work = max(runs, key=lambda run: run[0])
    assert capped > 0, [run[-1] for run in runs]
    assert work["vertices_handed_out"] <= marching.MAX_VISITS * mesh.n_vertices
    assert work["unsettled_vertices"] == 0 and work["settling_rounds"] > 100
    start = geodesic.edge_graph_distance(mesh, seeds, values)
    ref, sweeps, left = geodesic.eikonal_refine(mesh, start, seeds, values, max_sweeps=50_000)
    assert sweeps > 1000 and left == 0
    reach = ref.max()
    assert np.abs(phi - ref).max() < 1e-7 * reach
    # stopped at its usual 200 sweeps the vectorised solver says it had not settled
    early, used, left = geodesic.eikonal_refine(mesh, start, seeds, values)
    assert used < sweeps and left > 1e-9 * reach and np.abs(early - ref).max() > 1e-9 * reach


@pytest.mark.parametrize("source", ["glass.stl", "seal.step"])
def test_the_compiled_slot_geometry_is_numpys(source, monkeypatch):
    """The march's corner-slot geometry by the compiled loop (split between the cores) and
    by counting, against the numpy expressions: the same slot order and vertex runs, the
    same lengths; the dot products within an ulp (numpy's einsum pairs a row's three terms
    by its SIMD lanes: equal to the bit on this machine, where the loop pairs them alike)."""
    if source.endswith(".stl"):
        mesh = build_topology(read_mesh(os.path.join(SAMPLES, source))).mesh
    else:
        mesh = _step_topology(source, 0.01).mesh
    monkeypatch.setattr(marching, "PARALLEL_FROM", 1)
    compiled = geodesic._Updater(mesh)
    monkeypatch.setattr(marching, "available", lambda: False)
    numpy_made = geodesic._Updater(mesh)
    for name in ("target", "a", "b", "order", "slot_starts", "sorted_target", "starts",
                 "vertices"):
        assert np.array_equal(getattr(compiled, name), getattr(numpy_made, name)), name
    # where this numpy's einsum sums a row of three as (x0 + x2) + x1, as the loop does, the
    # numbers are the same to the bit; elsewhere within an ulp
    probe = np.random.default_rng(2).normal(size=(2000, 3))
    squares = probe * probe
    pairs_alike = np.array_equal(np.einsum("ij,ij->i", probe, probe),
                                 (squares[:, 0] + squares[:, 2]) + squares[:, 1])
    for name in ("E", "W", "WW", "X", "wa", "wb"):
        if pairs_alike:
            assert np.array_equal(getattr(compiled, name), getattr(numpy_made, name)), name
        else:
            np.testing.assert_array_max_ulp(getattr(compiled, name), getattr(numpy_made, name),
                                            1)


def test_the_march_reads_the_mesh_in_locality_order_whatever_order_it_came_in():
    """The march's copy of the mesh (marching.MarchMesh) numbers vertices by Morton code
    and triangles by their lowest corner, so it does not depend on how the mesh came
    numbered: the seal's tessellation shuffled (vertices and triangles) gets the distance
    it got as made, to the march's tolerance; and the orders are permutations, the codes
    rising, a vertex that is not finite taken in without error."""
    topo = _step_topology("seal.step", 0.01)
    mesh = topo.mesh
    vo, to = marching.locality_order(mesh.vertices, mesh.triangles)
    assert np.array_equal(np.sort(vo), np.arange(mesh.n_vertices))
    assert np.array_equal(np.sort(to), np.arange(mesh.n_triangles))
    span = float((mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)).max())
    codes = marching._morton_codes(mesh.vertices, mesh.vertices.min(axis=0),
                                   ((1 << marching.MORTON_BITS) - 1) / span)
    assert np.all(np.diff(codes[vo].astype(np.float64)) >= 0)
    new_id = np.empty(mesh.n_vertices, np.int64)
    new_id[vo] = np.arange(mesh.n_vertices)
    assert np.all(np.diff(new_id[mesh.triangles[to]].min(axis=1)) >= 0)

    seeds, values = _plane_seeds(topo, (0.3, 0.8, -0.52))
    as_made, _ = geodesic.distance_from_seeds(mesh, seeds, values)
    rng = np.random.default_rng(7)
    shuffle_v = rng.permutation(mesh.n_vertices)
    old_to_new = np.empty(mesh.n_vertices, np.int64)
    old_to_new[shuffle_v] = np.arange(mesh.n_vertices)
    shuffled = type(mesh)(mesh.vertices[shuffle_v],
                          old_to_new[mesh.triangles[rng.permutation(mesh.n_triangles)]])
    again, _ = geodesic.distance_from_seeds(shuffled, old_to_new[seeds], values)
    h = float(np.mean(np.linalg.norm(mesh.vertices[mesh.triangles[:, 1]]
                                     - mesh.vertices[mesh.triangles[:, 0]], axis=1)))
    assert np.isfinite(as_made).all()
    assert np.abs(again[old_to_new] - as_made).max() < 1e-6 * h

    bad = mesh.vertices.copy()
    bad[0] = np.nan
    vo_bad, _ = marching.locality_order(bad, mesh.triangles)
    assert np.array_equal(np.sort(vo_bad), np.arange(mesh.n_vertices))


@pytest.mark.parametrize("source", ["arc.stl", "seal.step"])
def test_the_default_on_one_core_places_what_it_places_on_two(source, monkeypatch):
    """The default call with its side work in threads (the directions found while the
    marched mesh is made, the candidates side by side, normals beside the report) and on one
    core, all in turn: the same winner, points and normals to the last bit."""
    if source.endswith(".stl"):
        mesh = read_mesh(os.path.join(SAMPLES, source))
        settings = Settings(pitch=0.5)
    else:
        mesh = tessellate_faces(Part.read(os.path.join(SAMPLES, source)).Faces, 0.02).mesh
        settings = Settings(pitch=0.4)
    threaded = pattern(mesh, settings)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    alone = pattern(mesh, settings)
    assert threaded.info["method"] == alone.info["method"]
    assert np.array_equal(threaded.direction, alone.direction)
    assert threaded.count > 100
    assert np.array_equal(threaded.points, alone.points)
    assert np.array_equal(threaded.normals, alone.normals)
    assert threaded.quality["holes"] == alone.quality["holes"]

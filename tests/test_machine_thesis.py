"""Thesis kinematics (docs/kinematics.md): angles, rotations, machine coordinates."""

import json
import math

import numpy as np
import pytest

from freecad_micropattern.engine import machine
from freecad_micropattern.engine.errors import MicroPatternError
from thesis_reference import THESIS, Profile, rotation_matrices, solve_thesis, thesis_angles

Z = np.array([0.0, 0.0, 1.0])


def random_unit_normals(n, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def test_reference_normal_from_the_brief():
    n = np.array([[0.5, 0.5, 0.5]]) / np.linalg.norm([0.5, 0.5, 0.5])
    b, a = thesis_angles(n)
    assert b[0] == pytest.approx(45.0, abs=1e-12)
    assert a[0] == pytest.approx(54.735610317245346, abs=1e-12)
    assert round(a[0], 3) == 54.736


@pytest.mark.parametrize("normal, b, a", [
    ((0, 1, 0), 0.0, 90.0),       # the thesis plane (appendix A): normal +Y
    ((1, 0, 0), 90.0, 90.0),
    ((-1, 0, 0), -90.0, 90.0),
    ((0, -1, 0), 180.0, 90.0),
    ((0, 0, 1), 0.0, 0.0),
    ((0, 0, -1), 0.0, 180.0),
    ((1, 1, 0), 45.0, 90.0),
    ((0, 1, 1), 0.0, 45.0),
])
def test_axis_normals(normal, b, a):
    bb, aa = thesis_angles(np.array([normal], float))
    assert bb[0] == pytest.approx(b, abs=1e-12)
    assert aa[0] == pytest.approx(a, abs=1e-12)


def test_b_is_zero_when_the_normal_is_parallel_to_z():
    # Tessellation noise in nx, ny must not swing B.
    n = np.array([[1e-17, -3e-17, 1.0], [-2e-16, 1e-18, -1.0], [0.0, 0.0, 2.0]])
    b, a = thesis_angles(n)
    assert np.all(b == 0.0)
    assert a.tolist() == pytest.approx([0.0, 180.0, 0.0], abs=1e-10)
    r = rotation_matrices(b, a)
    unit = n / np.linalg.norm(n, axis=1)[:, None]
    assert np.abs(np.einsum("nij,nj->ni", r, unit) - Z).max() < 1e-12


def test_angle_ranges_and_no_negative_zero():
    b, a = thesis_angles(random_unit_normals(5000, seed=3))
    assert np.all((b > -180.0) & (b <= 180.0))
    assert np.all((a >= 0.0) & (a <= 180.0))
    b0, a0 = thesis_angles(np.array([[-0.0, 1.0, 0.0], [-0.0, -0.0, 1.0]]))
    assert math.copysign(1.0, b0[0]) == 1.0 and math.copysign(1.0, b0[1]) == 1.0


def test_round_trip_on_thousands_of_random_normals():
    n = random_unit_normals(20000, seed=1)
    b, a = thesis_angles(n)
    r = rotation_matrices(b, a)
    assert r.shape == (20000, 3, 3)
    rn = np.einsum("nij,nj->ni", r, n)
    assert np.linalg.norm(rn - Z, axis=1).max() < 1e-12
    rtr = np.einsum("nki,nkj->nij", r, r)
    assert np.abs(rtr - np.eye(3)).max() < 1e-12
    assert np.abs(np.linalg.det(r) - 1.0).max() < 1e-12


def test_matrices_are_rx_times_rz_of_design_md():
    b, a = 30.0, 70.0
    cb, sb = math.cos(math.radians(b)), math.sin(math.radians(b))
    ca, sa = math.cos(math.radians(a)), math.sin(math.radians(a))
    rz = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    assert np.abs(rotation_matrices([b], [a])[0] - rx @ rz).max() < 1e-15


def test_second_solution_reaches_the_same_orientation():
    n = random_unit_normals(2000, seed=2)
    b, a = thesis_angles(n)
    r2 = rotation_matrices(b + 180.0, -a)
    assert np.linalg.norm(np.einsum("nij,nj->ni", r2, n) - Z, axis=1).max() < 1e-12


def test_solve_matches_the_matrices_and_moves_along_the_normal_as_z():
    rng = np.random.default_rng(4)
    n = random_unit_normals(3000, seed=4)
    p = rng.uniform(-80, 80, size=(3000, 3))
    res = solve_thesis(p, n)
    r = rotation_matrices(res.b_deg, res.a_deg)
    assert np.abs(res.machine_xyz - np.einsum("nij,nj->ni", r, p)).max() < 1e-11
    # Going 1 mm along the normal is 1 mm along the machine's tool axis.
    res2 = solve_thesis(p + n, n)
    assert np.abs(res2.machine_xyz - res.machine_xyz - Z).max() < 1e-11
    assert res.reachable.all() and res.excluded == [] and res.n_excluded == 0


def test_thesis_plane_point():
    res = solve_thesis([[-24.675, 0.0, 9.8]], [[0.0, 1.0, 0.0]])
    assert res.b_deg[0] == 0.0 and res.a_deg[0] == 90.0
    assert res.machine_xyz[0].tolist() == pytest.approx([-24.675, -9.8, 0.0], abs=1e-12)


def test_signs_and_offset():
    n = random_unit_normals(100, seed=5)
    p = np.random.default_rng(5).uniform(-10, 10, size=(100, 3))
    base = solve_thesis(p, n).machine_xyz
    res = solve_thesis(p, n, signs=(-1, 1, -1), offset=(1.0, 2.0, 3.0))
    assert np.abs(res.machine_xyz - (base * [-1, 1, -1] + [1, 2, 3])).max() < 1e-12
    assert res.signs == (-1.0, 1.0, -1.0) and res.offset == (1.0, 2.0, 3.0)


def test_max_a_excludes_and_explains():
    t = math.radians(63.2)
    n = np.array([[0.0, math.sin(t), math.cos(t)], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    p = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [4.0, 5.0, 6.0]])
    res = solve_thesis(p, n, max_a=55)
    assert res.reachable.tolist() == [False, True, False]
    assert res.excluded_index.tolist() == [0, 2]
    ex = res.excluded
    assert [e["index"] for e in ex] == [0, 2]
    assert ex[0]["reason"] == "A = 63.2° exceeds the maximum A of 55°"
    assert ex[1]["reason"] == "A = 90.0° exceeds the maximum A of 55°"
    assert ex[0]["point"] == [1.0, 2.0, 3.0]
    assert ex[0]["normal"] == pytest.approx(n[0].tolist())
    assert ex[0]["a_deg"] == pytest.approx(63.2)
    assert res.excluded_points(limit=1) == ex[:1]
    json.dumps(ex)
    # A point exactly at the limit is reachable.
    assert solve_thesis([[0, 0, 0]], [[0, 1, 1]], max_a=45).reachable.tolist() == [True]


@pytest.mark.parametrize("kwargs, text", [
    ({"points": np.zeros((2, 3)), "normals": np.ones((3, 3))}, "2 points but 3 normals"),
    ({"points": np.zeros((1, 3)), "normals": np.zeros((1, 3))}, "zero length"),
    ({"points": np.zeros((1, 2)), "normals": np.ones((1, 3))}, "(N, 3)"),
    ({"points": [[np.nan, 0, 0]], "normals": [[0, 0, 1]]}, "not finite"),
    ({"points": [[0, 0, 0]], "normals": [[0, 0, 1]], "signs": (1, 2, 1)}, "+1 or -1"),
    ({"points": [[0, 0, 0]], "normals": [[0, 0, 1]], "signs": "1,1"}, "+1 or -1"),
    ({"points": [[0, 0, 0]], "normals": [[0, 0, 1]], "offset": (1, 2)}, "offset"),
    ({"points": [[0, 0, 0]], "normals": [[0, 0, 1]], "max_a": 200}, "max_a"),
])
def test_bad_input_is_a_clear_error(kwargs, text):
    with pytest.raises(MicroPatternError) as err:
        solve_thesis(**kwargs)
    assert text in str(err.value)


def test_profile():
    n = random_unit_normals(50, seed=6)
    p = np.random.default_rng(6).uniform(-5, 5, size=(50, 3))
    a = THESIS.solve(p, n)
    b = solve_thesis(p, n)
    assert np.array_equal(a.machine_xyz, b.machine_xyz)
    prof = Profile(signs=(-1.0, -1.0, 1.0), max_a=40.0)
    res = prof.solve(p, n)
    assert res.max_a == 40.0 and res.signs == (-1.0, -1.0, 1.0)
    conv = json.loads(json.dumps(prof.convention()))
    assert conv["profile"] == "thesis"
    assert conv["units"] == {"length": "mm", "angle": "deg"}
    assert conv["columns"] == list(machine.CSV_COLUMNS)
    with pytest.raises(MicroPatternError):
        Profile(name="nope").solve(p, n)


def test_a_million_points_is_fast():
    import time

    n = random_unit_normals(1_000_000, seed=7)
    p = np.random.default_rng(7).uniform(-50, 50, size=(1_000_000, 3))
    t = time.perf_counter()
    res = solve_thesis(p, n, max_a=60)
    assert time.perf_counter() - t < 10.0     # about 0.3 s unloaded
    assert res.machine_xyz.shape == (1_000_000, 3)

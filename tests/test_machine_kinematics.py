"""Kinematics of every machine profile: round trips, both solutions, both senses, limits.

docs/kinematics.md: for random normals and both solutions ``‖M·n − ẑ‖ < 1e-12``,
``MᵀM = I`` and ``forward(inverse(p)) = p``; reference values from FreeCAD's
rotation generator; LinuxCNC's own trt formulas (trtfuncs.c) for the offsets.
"""

import contextlib
import importlib
import io
import math
import os
import sys

import numpy as np
import pytest

from freecad_micropattern.engine import machine
from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.profiles import load_profile
from thesis_reference import solve_thesis

Z = np.array([0.0, 0.0, 1.0])
PROFILES = ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt", "head-bc")


def unit_normals(n, seed):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def free(name, sense):
    """The profile with the given sense, no linear limits, and full tilt range."""
    prof = load_profile(name)
    lim = {prof.tilt_letter: [-180, 180], prof.rot_letter: None}
    return prof.replace(sense=sense, linear_limits=None, limits=lim,
                        rotary_mode={prof.rot_letter: "unwound"})


@pytest.mark.parametrize("name", PROFILES)
@pytest.mark.parametrize("sense", ("table", "iso"))
def test_round_trip_both_solutions(name, sense):
    prof = free(name, sense)
    n = unit_normals(4000, seed=11)
    p = np.random.default_rng(12).uniform(-80, 80, size=(4000, 3))
    cand = machine.candidates(p, n, prof)
    assert cand.feasible.all()
    for b in (0, 1):
        tilt, rot = cand.tilt[b], cand.rot[b]
        if b == 0:
            assert np.all(tilt >= 0)
        else:
            assert np.all(tilt <= 0)
        m = machine.orientation_matrices(prof, tilt, rot)
        assert np.linalg.norm(np.einsum("nij,nj->ni", m, n) - Z, axis=1).max() < 1e-12
        assert np.abs(np.einsum("nki,nkj->nij", m, m) - np.eye(3)).max() < 1e-12
        assert np.abs(np.linalg.det(m) - 1.0).max() < 1e-12
        assert np.abs(machine.tool_axes(prof, tilt, rot) - n).max() < 1e-12
        # the component-exact XYZ of candidates equals inverse() of the words
        xyz = machine.inverse(prof, p, tilt, rot)
        assert np.abs(xyz - cand.xyz[b]).max() < 1e-9
        back = machine.forward(prof, xyz, tilt, rot)
        assert np.abs(back - p).max() < 1e-9
        # a whole turn of the rot changes nothing
        assert np.abs(machine.inverse(prof, p, tilt, rot + 720.0) - xyz).max() < 1e-9
    # the two solutions are the same pose: (tilt, rot) and (-tilt, rot + 180)
    d = (cand.rot[1] - cand.rot[0]) % 360.0
    assert np.allclose(np.minimum(d, 360 - d), 180.0, atol=1e-9)
    assert np.allclose(cand.tilt[1], -cand.tilt[0])


@pytest.mark.parametrize("name", PROFILES)
def test_senses_are_negatives_and_iso_readout(name):
    n = unit_normals(500, seed=3)
    p = np.zeros((500, 3))
    t = machine.candidates(p, n, free(name, "table"))
    i = machine.candidates(p, n, free(name, "iso"))
    # branch 0 of one sense is branch 1 of the other, negated
    assert np.allclose(i.tilt[0], -t.tilt[1]) and np.allclose(i.tilt[1], -t.tilt[0])
    d = np.mod(i.rot[1] + t.rot[0] + 1e-9, 360.0) - 1e-9
    assert np.abs(d).max() < 1e-9
    it, ir = machine.iso_angles(free(name, "table"), t.tilt[0], t.rot[0])
    assert np.allclose(it, -t.tilt[0]) and np.allclose(ir, -t.rot[0])
    it, ir = machine.iso_angles(free(name, "iso"), i.tilt[0], i.rot[0])
    assert np.allclose(it, i.tilt[0]) and np.allclose(ir, i.rot[0])


def test_reference_values():
    n = np.array([[0.5, 0.5, 0.5]]) / math.sqrt(0.75)
    for prof in (load_profile("thesis"), free("linuxcnc-xyzac-trt", "table")):
        sol = machine.solve(np.zeros((1, 3)), n, prof, prefer_branch=0)
        assert sol.tilt[0] == pytest.approx(54.735610317245346, abs=1e-12)
        assert sol.rot[0] == pytest.approx(45.0, abs=1e-12)
    # LinuxCNC's sample limits A in [-100, 50]: only the other solution is inside
    sol = machine.solve(np.zeros((1, 3)), n, "linuxcnc-xyzac-trt")
    assert (sol.tilt[0], sol.rot[0], sol.branch[0]) == (
        pytest.approx(-54.735610317245346), pytest.approx(-135.0), 1)
    # ISO readout of the same motion: A_iso = -A, C_iso = -C
    it, ir = machine.iso_angles("linuxcnc-xyzac-trt", [54.7356], [45.0])
    assert (it[0], ir[0]) == (-54.7356, -45.0)
    # table-BC: B = acos(Kz), C = atan2(Ky, -Kx) in the table sense
    k = np.array([[0.3, -0.4, 0.866]])
    k /= np.linalg.norm(k)
    c = machine.candidates(np.zeros((1, 3)), k, free("linuxcnc-xyzbc-trt", "table"))
    assert c.tilt[0, 0] == pytest.approx(math.degrees(math.acos(k[0, 2])), abs=1e-12)
    assert c.rot[0, 0] == pytest.approx(math.degrees(math.atan2(k[0, 1], -k[0, 0])), abs=1e-12)
    ci = machine.candidates(np.zeros((1, 3)), k, free("linuxcnc-xyzbc-trt", "iso"))
    assert ci.rot[0, 0] == pytest.approx(math.degrees(math.atan2(k[0, 1], k[0, 0])), abs=1e-12)
    # head: the tool axis is the normal, ISO B tilts +Z towards +X
    h = machine.candidates(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), load_profile("head-bc"))
    assert (h.tilt[0, 0], h.rot[0, 0]) == (pytest.approx(90.0), pytest.approx(0.0))


def test_against_freecads_rotation_generator():
    from freecad_micropattern.cad import import_freecad

    FreeCAD = import_freecad()[0]
    # FreeCAD 0.20: Mod/Path/Generators/rotation_generator.py; 1.x: Mod/CAM/Path/Base/
    # Generator/rotation.py (import_freecad puts Mod/CAM on sys.path).
    sys.path.append(os.path.join(FreeCAD.getResourceDir(), "Mod", "Path"))
    rg = None
    for name in ("Generators.rotation_generator", "Path.Base.Generator.rotation"):
        try:
            rg = importlib.import_module(name)
            break
        except ImportError:
            continue
    if rg is None:
        pytest.skip("FreeCAD's rotation generator is in neither of its known places")
    prof = free("linuxcnc-xyzac-trt", "table")
    n = unit_normals(200, seed=21)
    cand = machine.candidates(np.zeros((200, 3)), n, prof)
    for i in range(200):
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                cmds = rg.generate(FreeCAD.Vector(*n[i]), compound=True)
            except ValueError:      # the generator's own gaps (strict limit tests)
                continue
        a, c = cmds[0].Parameters["A"], cmds[0].Parameters["C"]
        ok = [abs(a - cand.tilt[b, i]) < 1e-9 and
              abs((c - cand.rot[b, i] + 180) % 360 - 180) < 1e-9 for b in (0, 1)]
        assert any(ok), (n[i], a, c, cand.tilt[:, i], cand.rot[:, i])


def linuxcnc_xyzac_inverse(pos, a, c, dy, dz, rot_point=(0, 0, 0)):
    """xyzacKinematicsInverse of LinuxCNC's trtfuncs.c, transcribed (degrees in)."""
    xr, yr, zr = rot_point
    A, C = math.radians(a), math.radians(c)
    x, y, z = pos
    px = math.cos(C) * (x - xr) - math.sin(C) * (y - yr) + xr
    py = (math.sin(C) * math.cos(A) * (x - xr) + math.cos(C) * math.cos(A) * (y - yr)
          - math.sin(A) * (z - zr) - math.cos(A) * dy + math.sin(A) * dz + dy + yr)
    pz = (math.sin(C) * math.sin(A) * (x - xr) + math.cos(C) * math.sin(A) * (y - yr)
          + math.cos(A) * (z - zr) - math.sin(A) * dy - math.cos(A) * dz + dz + zr)
    return px, py, pz


def linuxcnc_xyzbc_inverse(pos, b, c, dx, dz, rot_point=(0, 0, 0)):
    """xyzbcKinematicsInverse of LinuxCNC's trtfuncs.c, transcribed (degrees in)."""
    xr, yr, zr = rot_point
    B, C = math.radians(b), math.radians(c)
    x, y, z = pos
    dpx = -math.cos(B) * dx - math.sin(B) * dz + dx
    dpz = math.sin(B) * dx - math.cos(B) * dz + dz
    px = (math.cos(C) * math.cos(B) * (x - xr) - math.sin(C) * math.cos(B) * (y - yr)
          + math.sin(B) * (z - zr) + dpx + xr)
    py = math.sin(C) * (x - xr) + math.cos(C) * (y - yr) + yr
    pz = (-math.cos(C) * math.sin(B) * (x - xr) + math.sin(C) * math.sin(B) * (y - yr)
          + math.cos(B) * (z - zr) + dpz + zr)
    return px, py, pz


@pytest.mark.parametrize("name, fn, offsets", [
    ("linuxcnc-xyzac-trt", linuxcnc_xyzac_inverse, (20.0, 10.0)),
    ("linuxcnc-xyzbc-trt", linuxcnc_xyzbc_inverse, (-20.0, -15.0)),
])
def test_matches_linuxcncs_trt_kinematics(name, fn, offsets):
    pivot = (3.0, -4.0, 5.0)
    prof = load_profile(name).replace(pivot=list(pivot), linear_limits=None)
    rng = np.random.default_rng(5)
    p = rng.uniform(-60, 60, size=(300, 3))
    tilt = rng.uniform(-100, 50, size=300)
    rot = rng.uniform(-720, 720, size=300)
    ours = machine.inverse(prof, p, tilt, rot)
    theirs = np.array([fn(p[i], tilt[i], rot[i], *offsets, rot_point=pivot) for i in range(300)])
    assert np.abs(ours - theirs).max() < 1e-10


def test_thesis_profile_is_the_thesis_csv_to_the_bit():
    n = unit_normals(20000, seed=1)
    n[:5] = [[0, 0, 1], [0, 0, -1], [1e-17, 0, 1], [0, -1, 0], [-0.0, -1.0, 0.0]]
    p = np.random.default_rng(2).uniform(-50, 50, size=(20000, 3))
    for signs, offset in (((1, 1, 1), (0, 0, 0)), ((-1, 1, -1), (1.5, 2, -3))):
        ref = solve_thesis(p, n, signs=signs, offset=offset)
        prof = load_profile("thesis").replace(signs=list(signs), offset=list(offset))
        sol = machine.solve(p, n, prof)
        assert np.array_equal(sol.machine_xyz, ref.machine_xyz)
        assert np.array_equal(sol.rot, ref.b_deg) and np.array_equal(sol.tilt, ref.a_deg)
        assert sol.reachable.all()
    # max A is a limit like the others, with the thesis' wording
    ref = solve_thesis(p, n, max_a=55)
    sol = machine.solve(p, n, "thesis", max_tilt=55)
    assert np.array_equal(sol.reachable, ref.reachable)
    assert sol.excluded_points(3) == [dict(e, a_deg=e["a_deg"], b_deg=e["b_deg"])
                                      for e in ref.excluded_points(3)]


def test_unreachable_points_say_why():
    prof = load_profile("linuxcnc-xyzac-trt")
    n = np.array([[0.0, math.sin(math.radians(120)), math.cos(math.radians(120))],  # A 120
                  [0.0, math.sin(math.radians(70)), math.cos(math.radians(70))],    # only -70
                  [0.0, math.sin(math.radians(30)), math.cos(math.radians(30))]])   # both
    p = np.zeros((3, 3))
    sol = machine.solve(p, n, prof)
    assert sol.reachable.tolist() == [False, True, True]
    assert sol.tilt[1] == pytest.approx(-70.0) and sol.branch[1] == 1
    why = sol.reasons[0]
    assert why.startswith("no solution inside the limits: ")
    assert "A outside the A limits [-100, 50]°" in why and "120.000" in why
    ex = sol.excluded_points()
    assert ex[0]["index"] == 0 and ex[0]["reason"] == why and "a_deg" in ex[0]
    # a linear limit: a point far out in Y
    far = machine.solve(np.array([[0.0, 150.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]), prof)
    assert not far.reachable[0]
    assert "Y = 150.000 mm outside [-100, 100] mm" in far.reasons[0]
    # the thesis' maximum A
    th = machine.solve(p, n, "thesis", max_tilt=40)
    assert th.reasons[0] == "A = 120.0° exceeds the maximum A of 40°"
    assert th.reasons[1] == "A = 70.0° exceeds the maximum A of 40°"
    with pytest.raises(MicroPatternError, match="maximum A"):
        machine.solve(p, n, "thesis", max_tilt=200)


def test_rot_is_unwound_and_held_parallel_to_z():
    prof = load_profile("linuxcnc-xyzac-trt")
    # normals going round and round Z at 30° tilt: C keeps counting up
    ang = np.radians(np.arange(0, 1080, 10.0))
    t = math.radians(30)
    n = np.stack([np.sin(t) * np.sin(ang), np.sin(t) * np.cos(ang),
                  np.full_like(ang, math.cos(t))], axis=1)
    sol = machine.solve(np.zeros_like(n), n, prof)
    assert sol.reachable.all()
    step = np.diff(sol.rot)
    assert np.all(np.abs(step) < 180.0)
    assert sol.rot[-1] - sol.rot[0] == pytest.approx(1070.0, abs=1e-6)
    assert np.all(sol.branch == sol.branch[0])       # no needless flips
    # a normal parallel to Z keeps the previous C
    n2 = np.array([[0.5, 0.5, 0.7071], [0.0, 0.0, 1.0], [1e-15, -1e-15, 1.0]])
    s2 = machine.solve(np.zeros((3, 3)), n2, prof)
    assert s2.rot[1] == s2.rot[0] and s2.rot[2] == s2.rot[0] and s2.tilt[1] == 0.0
    # ... in the order given by the sequence
    s3 = machine.solve(np.zeros((3, 3)), n2, prof, sequence=[1, 0, 2])
    assert s3.rot[1] == 0.0 and s3.rot[2] == s3.rot[0]
    # the thesis puts B = 0 there, as its CSV
    s4 = machine.solve(np.zeros((3, 3)), n2, "thesis")
    assert s4.rot[1] == 0.0 and s4.rot[2] == 0.0


def test_wrapped_rotary_stays_in_its_turn():
    prof = load_profile("linuxcnc-xyzac-trt").replace(rotary_mode={"C": "wrapped"},
                                                      limits={"A": [-100, 50], "C": None})
    ang = np.radians(np.arange(0, 1080, 10.0))
    t = math.radians(30)
    n = np.stack([np.sin(t) * np.sin(ang), np.sin(t) * np.cos(ang),
                  np.full_like(ang, math.cos(t))], axis=1)
    sol = machine.solve(np.zeros_like(n), n, prof)
    assert np.all((sol.rot >= 0) & (sol.rot < 360))


def test_limited_rot_range_picks_a_turn_inside():
    prof = load_profile("linuxcnc-xyzac-trt").replace(
        limits={"A": [-100, 50], "C": [100, 300]}, linear_limits=None)
    n = unit_normals(2000, seed=8)
    sol = machine.solve(np.zeros_like(n), n, prof)
    ok = sol.reachable
    assert ok.any() and (~ok).any()
    assert np.all((sol.rot[ok] >= 100 - 1e-9) & (sol.rot[ok] <= 300 + 1e-9))
    m = machine.orientation_matrices(prof, sol.tilt[ok], sol.rot[ok])
    assert np.linalg.norm(np.einsum("nij,nj->ni", m, n[ok]) - Z, axis=1).max() < 1e-12
    bad = int(np.flatnonzero(~ok)[0])
    assert "limits" in sol.reasons[bad]


def test_profile_solve_and_the_workbench_lookup():
    prof = machine.load_profile("linuxcnc-xyzbc-trt")
    n = unit_normals(50, seed=4)
    sol = machine.solve(np.zeros((50, 3)), n, prof)
    assert np.array_equal(sol.b_deg, sol.rot) and np.array_equal(sol.a_deg, sol.tilt)
    conv = prof.convention()
    assert conv["profile"] == "linuxcnc-xyzbc-trt" and conv["units"]["angle"] == "deg"
    assert machine.get_profile is machine.load_profile


def test_hundred_thousand_points_solve_quickly():
    import time

    n = unit_normals(100_000, seed=9)
    p = np.random.default_rng(9).uniform(-40, 40, size=(100_000, 3))
    t = time.perf_counter()
    machine.solve(p, n, "linuxcnc-xyzac-trt")
    assert time.perf_counter() - t < 5.0        # about 0.5 s

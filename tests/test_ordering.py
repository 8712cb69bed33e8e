"""Machining order: shared settings, zig-zag, nearest neighbour + 2-opt, the time model."""

import math
import os
import time

import numpy as np
import pytest

from freecad_micropattern.engine import ordering
from freecad_micropattern.engine.errors import MicroPatternError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARC_STL = os.path.join(REPO, "resources", "samples", "arc.stl")


def arc_rows_along(pitch=0.5):
    """The arc sample's cylinder, points in rows *along* the arc (rows at constant z)."""
    R, c = 55.638853, np.array([43.082882, 35.207204])
    th0 = math.atan2(-20 - c[1], 50 - c[0])
    ns, nz = int(R * math.radians(57.886) / pitch), int(10 / pitch)
    th = th0 - (np.arange(ns) + 0.5) * pitch / R
    z = (np.arange(nz) + 0.5) * pitch
    T, Zg = np.meshgrid(th, z)
    n = np.stack([np.cos(T), np.sin(T), np.zeros_like(T)], axis=-1).reshape(-1, 3)
    p = np.stack([c[0] + R * np.cos(T), c[1] + R * np.sin(T), Zg], axis=-1).reshape(-1, 3)
    rows = np.repeat(np.arange(nz), ns)
    return p, n, rows


def cap(n_points, seed=0, spread=40.0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n_points, 3))
    v[:, 2] = np.abs(v[:, 2]) + 1.0
    v /= np.linalg.norm(v, axis=1)[:, None]
    return spread * v, v


def test_group_normals_exact_and_with_tolerance():
    n = np.array([[0, 0, 1], [0, 0, 1.0 + 1e-15], [0, 1, 0], [0, 0, 1]], float)
    g, rep = ordering.group_normals(n, 0)
    assert g[0] == g[1] == g[3] != g[2] and len(rep) == 2
    _, v = cap(5000, seed=3)
    for tol in (0.5, 2.0, 11.0):
        g, rep = ordering.group_normals(v, tol)
        cos = np.einsum("ij,ij->i", v, rep[g])
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() <= tol + 1e-9
        assert len(rep) < len(v)
    fewer = [len(ordering.group_normals(v, t)[1]) for t in (0.5, 2.0, 11.0)]
    assert fewer == sorted(fewer, reverse=True)
    with pytest.raises(MicroPatternError, match="tolerance"):
        ordering.group_normals(v, -1)


def test_zigzag_reverses_every_other_row():
    p = np.array([[x, y, 0.0] for y in range(3) for x in range(4)])
    rows = np.repeat(np.arange(3), 4)
    order = ordering.zigzag_order(p, rows)
    assert order.tolist() == [0, 1, 2, 3, 7, 6, 5, 4, 8, 9, 10, 11]
    # without rows: a raster along the long direction
    rng = np.random.default_rng(1)
    q = np.array([[x, y, 0.0] for y in range(5) for x in range(20)], float)
    perm = rng.permutation(len(q))
    o = ordering.zigzag_order(q[perm])
    steps = np.linalg.norm(np.diff(q[perm][o], axis=0), axis=1)
    assert steps.max() <= 1.0 + 1e-9          # neighbours only: a serpentine


def test_two_opt_untangles_and_never_worsens():
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 100, size=(400, 2))

    def cost(a, b):
        return np.linalg.norm(pts[a] - pts[b], axis=1)

    tour = rng.permutation(400)
    length = lambda t: cost(t[:-1], t[1:]).sum()  # noqa: E731
    better = ordering.two_opt(tour, cost, window=400)
    assert sorted(better.tolist()) == list(range(400))
    assert length(better) < 0.5 * length(tour)
    again = ordering.two_opt(better, cost, window=400)
    assert length(again) <= length(better) + 1e-9


def test_nearest_neighbour_visits_everything_once():
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 10, size=(3000, 2))
    order = ordering.nearest_neighbour(pts, lambda a, b: np.linalg.norm(pts[a] - pts[b], axis=1))
    assert sorted(order.tolist()) == list(range(3000))
    steps = np.linalg.norm(np.diff(pts[order], axis=0), axis=1)
    assert np.median(steps) < 0.2


def test_time_model_by_hand():
    model = ordering.TimeModel(rapid=(600.0, 600.0, 600.0), tilt_speed=600.0, rot_speed=600.0,
                               feed=60.0, safe_z=100.0, clearance=1.0, depth=1.0, dwell=0.5)
    xyz = np.array([[0.0, 0.0, 10.0], [30.0, 0.0, 10.0], [30.0, 0.0, 10.0]])
    tilt = np.array([0.0, 0.0, 30.0])
    rot = np.array([0.0, 0.0, 0.0])
    t = ordering.modelled_time(xyz, tilt, rot, [0, 1, 2], model)
    # 10 mm/s rapids, 1 mm/s feed: per hole rapid down 0 s, feed 2 s, rapid out 0.2 s, dwell
    assert t["cycle_s"] == pytest.approx(3 * (2.0 + 0.2 + 0.5))
    assert t["xy_s"] == pytest.approx(3.0)                     # 30 mm at 10 mm/s
    assert t["rotations"] == 2 and t["rotate_s"] == pytest.approx(3.0)   # 30° at 10°/s
    # two runs: retract 100 -> 11 at the start (from safe_z: 89 mm down) and up/down again
    assert t["retract_s"] == pytest.approx((89 + 89 + 89) / 10.0)
    assert t["end_s"] == pytest.approx(8.9 + 3.0)
    assert t["total_s"] == pytest.approx(sum(t[k] for k in ("cycle_s", "xy_s", "rotate_s",
                                                            "retract_s", "end_s")))


def test_optimise_beats_zigzag_when_rows_run_along_the_arc():
    p, n, rows = arc_rows_along(0.5)
    for name in ("thesis", "linuxcnc-xyzac-trt"):
        plan = ordering.plan_machining(p, n, name, mode="optimise", rows=rows)
        times = plan.report()["modelled_time_s"]
        assert plan.n_groups == len(np.unique(np.round(n, 9), axis=0))
        assert plan.times["chosen"]["rotations"] == plan.n_groups
        assert times["zigzag"] >= 2.0 * times["optimise"], times
        assert times["raw"] >= times["zigzag"] * 0.99
        assert sorted(plan.order.tolist()) == list(range(len(p)))


def test_optimise_is_never_worse_than_zigzag_and_tolerance_helps():
    p, n = cap(3000, seed=5)
    rows = np.floor((p[:, 1] + 50) / 2.0).astype(int)
    last = None
    for tol in (0.0, 2.0, 5.0):
        plan = ordering.plan_machining(p, n, "linuxcnc-xyzac-trt", tolerance=tol, rows=rows)
        times = plan.report()["modelled_time_s"]
        assert times["optimise"] <= times["zigzag"] * 1.001
        if last is not None:
            assert times["optimise"] < last
        last = times["optimise"]
        sol = plan.solution
        k, m = sol.tool_axes()[plan.order], n[plan.order]
        angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(k, m), axis=1),
                                      np.einsum("ij,ij->i", k, m)))
        assert angle.max() <= tol + 1e-9


def test_unreachable_points_stay_out_of_the_order():
    p, n = cap(500, seed=6)
    n[:50] = [0.0, math.sin(math.radians(120)), math.cos(math.radians(120))]
    plan = ordering.plan_machining(p, n, "linuxcnc-xyzac-trt")
    assert not set(plan.order.tolist()) & set(range(50))
    assert plan.solution.n_excluded >= 50 and (plan.group[:50] == -1).all()
    assert len(plan.order) == plan.solution.reachable.sum()


def test_modes_and_the_pattern_sample():
    from freecad_micropattern.engine import Settings, pattern, read_mesh

    res = pattern(read_mesh(ARC_STL), Settings(pitch=0.5, direction="z"))
    raw = ordering.plan_machining(res.points, res.normals, "thesis", mode="none",
                                  rows=res.row)
    assert raw.order.tolist() == list(range(res.count))
    zz = ordering.plan_machining(res.points, res.normals, "thesis", mode="zigzag", rows=res.row)
    assert sorted(zz.order.tolist()) == list(range(res.count))
    assert zz.times["chosen"]["total_s"] == zz.times["zigzag"]["total_s"]
    with pytest.raises(MicroPatternError, match="order must be one of"):
        ordering.plan_machining(res.points, res.normals, "thesis", mode="fastest")


def test_hundred_thousand_points_are_ordered_in_under_ten_seconds():
    p, n = cap(100_000, seed=7)
    t = time.perf_counter()
    plan = ordering.plan_machining(p, n, "linuxcnc-xyzac-trt", tolerance=1.0, compare=False)
    took = time.perf_counter() - t
    assert took < 10.0, took
    assert len(plan.order) == plan.solution.reachable.sum() > 90_000
    assert plan.times["chosen"]["rotations"] == plan.n_groups

"""G-code programs, checked by LinuxCNC's own interpreter (``rs274 -g FILE.ngc``).

Every program written here runs through rs274; its canonical moves are read back
and :func:`engine.readback.check_program` proves that every planned hole is
drilled once, in order, with the tool on the point along its normal, and that
rotations happen alone at the safe height.  Needs Debian's linuxcnc-uspace
(``tools/ensure_deps.sh`` installs it for ``make test``).
"""

import math
import os
import re

import numpy as np
import pytest

from freecad_micropattern.engine import gcode, ordering, readback
from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.profiles import load_profile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARC_STL = os.path.join(REPO, "resources", "samples", "arc.stl")

pytestmark = pytest.mark.skipif(readback.rs274_path() is None,
                                reason="rs274 missing: apt-get install linuxcnc-uspace")


def holes():
    """The arc sample at 1 mm (normals in the XY plane) and a cap of tilted normals."""
    from freecad_micropattern.engine import Settings, pattern, read_mesh

    res = pattern(read_mesh(ARC_STL), Settings(pitch=1.0, direction="z"))
    rng = np.random.default_rng(3)
    v = rng.normal(size=(150, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.3
    v /= np.linalg.norm(v, axis=1)[:, None]
    v[:3] = [[0, 0, 1], [0, 0, 1], [1e-14, 0, 1]]          # parallel to Z: rot held
    q = 30.0 * v + [10.0, -40.0, 0.0]
    q[:3] += [[0, 0, 0], [3, 0, 0], [0, 3, 0]]             # three distinct points
    # five normals tilted 150° from +Z: beyond every tilt limit but the thesis'
    down = np.tile(np.array([[0.5, 0.0, -math.sqrt(0.75)]]), (5, 1))
    low = np.array([[-20.0 + 4 * i, 10.0, -5.0] for i in range(5)])
    p = np.vstack([res.points[:250], q, low])
    n = np.vstack([res.normals[:250], v, down])
    rows = np.concatenate([res.row[:250], 1000 + np.arange(150) // 15, [2000] * 5])
    return p, n, rows


@pytest.fixture(scope="module")
def plans():
    p, n, rows = holes()
    out = {}
    for name in ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt", "head-bc"):
        for tol in (0.0, 2.0):
            out[name, tol] = ordering.plan_machining(p, n, name, tolerance=tol, rows=rows,
                                                     time_budget=1.0)
    return out


def write_and_check(tmp_path, plan, opt, stem="prog"):
    prog = gcode.make_program(plan, opt, title="test")
    path = tmp_path / (stem + ".ngc")
    gcode.write_program(str(path), prog)
    calls = readback.run_rs274(str(path))
    return prog, calls, readback.check_program(calls, plan, opt, prog)


# every profile x dialect x cycle; 3+2 canned cycles need a table machine (the head
# machine's refusal is tested below)
CASES = [(name, dialect, cycle, mode)
         for name in ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt", "head-bc")
         for dialect in ("linuxcnc", "linuxcnc-tcp")
         for cycle, mode in (("G81", "M64"), ("G82", "M64"), ("G83", "M64"), ("laser", "M64"),
                             ("laser", "M62"))
         if not (name == "head-bc" and dialect == "linuxcnc")]


@pytest.mark.parametrize("name, dialect, cycle, mode", CASES)
def test_every_program_passes_rs274_and_drills_every_hole_once(tmp_path, plans, name, dialect,
                                                               cycle, mode):
    tol = 2.0 if cycle in ("G82", "laser") else 0.0
    plan = plans[name, tol]
    opt = gcode.GcodeOptions(dialect=dialect, cycle=cycle, laser_mode=mode, depth=0.08,
                             clearance=0.5)
    prog, calls, res = write_and_check(tmp_path, plan, opt)
    assert res.ok, res.problems[:10]
    assert res.holes.tolist() == plan.order.tolist()
    assert len(plan.order) > 150
    if cycle == "laser":
        assert res.laser_shots == len(plan.order) and res.strokes == 0
    else:
        assert res.strokes >= len(plan.order)
    assert res.max_position_error_mm < 2e-4 and res.max_axis_error_deg < 1e-3
    assert res.max_normal_error_deg <= tol + 1e-3
    assert res.rotations >= prog.info["runs"]


def test_unreachable_points_are_left_out_and_counted(tmp_path, plans):
    plan = plans["linuxcnc-xyzbc-trt", 0.0]
    assert plan.solution.n_excluded >= 5
    prog, _, res = write_and_check(tmp_path, plan, gcode.GcodeOptions())
    assert res.ok
    assert "%d unreachable left out" % plan.solution.n_excluded in prog.text
    assert not set(res.holes.tolist()) & set(plan.solution.excluded_index.tolist())


def test_program_follows_the_linuxcnc_rules(plans):
    plan = plans["linuxcnc-xyzac-trt", 0.0]
    prog = gcode.make_program(plan, gcode.GcodeOptions(cycle="G83"))
    lines = prog.lines
    text = prog.text
    for needle in ("(generator: MicroPattern", "(units: mm, degrees", "(machine profile: "
                   "linuxcnc-xyzac-trt", "(kinematics mode: pre-computed 3+2", "(rotary sense: "
                   "table", "(pivot: X0 Y0 Z0 mm", "tilt-axis offset 0 20 10", "(tool: T1 H1",
                   "(holes: %d in this program" % len(plan.order), "(order: optimise"):
        assert needle in text, needle
    body = [ln for ln in lines if not ln.startswith("(")]
    assert body[:2] == ["G17 G21 G40 G49 G54 G80 G90 G94", "G64 P0.001"]
    assert body[2:6] == ["T1 M6", "G43 H1", "S10000 M3", "G4 P1"]
    assert body[-5:] == ["G80", "G0 Z%s" % gcode._Fmt(4)(plan.model.safe_z), "M5", "G0 A0 C0",
                         "M2"]
    rotary = re.compile(r"\b[AC]-?\d")
    for i, ln in enumerate(body[:-2]):          # the last two: rotaries home, M2
        if rotary.search(ln):
            # alone on its line, after G80 and a retract to the safe height
            assert re.fullmatch(r"G0 A-?[\d.]+ C-?[\d.]+", ln), ln
            assert body[i - 2] == "G80" and body[i - 1].startswith("G0 Z"), body[i - 3:i + 1]
        if re.search(r"G8[123]", ln):
            assert not rotary.search(ln)
    assert sum(1 for ln in body if ln.startswith("G0 A")) == prog.info["runs"] + 1


def test_fanuc_tcp_is_the_linuxcnc_tcp_program_with_g43_4(plans):
    """rs274 does not know G43.4 ("Unknown g code used"), so the Fanuc-style program is
    compared with the LinuxCNC TCP program, which rs274 checks above: only the TCP
    on/off blocks differ."""
    plan = plans["head-bc", 0.0]
    fanuc = gcode.make_program(plan, gcode.GcodeOptions(dialect="tcp", tool=3)).lines
    lcnc = gcode.make_program(plan, gcode.GcodeOptions(dialect="linuxcnc-tcp", tool=3)).lines
    assert "G43.4 H3" in fanuc and "G49" in fanuc
    body_f = [ln for ln in fanuc if ln not in ("G43.4 H3", "G49") and not ln.startswith("(")]
    body_l = [ln for ln in lcnc if ln not in ("M68 E3 Q1", "M68 E3 Q0", "M66 E0 L0")
              and not ln.startswith("(")]
    assert body_f == body_l
    assert fanuc.index("G43.4 H3") < min(i for i, ln in enumerate(fanuc) if " A" in ln
                                        or ln.startswith("G0 B"))


def test_the_checker_catches_broken_programs(tmp_path, plans):
    plan = plans["linuxcnc-xyzac-trt", 0.0]
    opt = gcode.GcodeOptions()
    prog = gcode.make_program(plan, opt)
    lines = list(prog.lines)
    hole_lines = [i for i, ln in enumerate(lines) if re.fullmatch(r"X\S+ Y\S+ Z\S+ R\S+", ln)]
    assert hole_lines

    def check(mutated, stem):
        path = tmp_path / (stem + ".ngc")
        path.write_text("\n".join(mutated) + "\n")
        return readback.check_program(readback.run_rs274(str(path)), plan, opt, prog)

    missing = check(lines[:hole_lines[0]] + lines[hole_lines[0] + 1:], "missing")
    assert any("not drilled" in p for p in missing.problems)
    twice = check(lines[:hole_lines[0] + 1] + [lines[hole_lines[0]]] + lines[hole_lines[0] + 1:],
                  "twice")
    assert any("drilled 2 times" in p for p in twice.problems)
    moved = list(lines)
    x = float(re.match(r"X(\S+)", moved[hole_lines[1]]).group(1))
    moved[hole_lines[1]] = re.sub(r"^X\S+", "X%.4f" % (x + 0.01), moved[hole_lines[1]])
    shifted = check(moved, "moved")
    assert any("from the nearest planned point" in p for p in shifted.problems)
    # a rotation inside a canned cycle is refused by LinuxCNC itself
    cycle_line = next(i for i, ln in enumerate(lines) if ln.startswith("G98 G81"))
    bad = list(lines)
    bad[cycle_line] = bad[cycle_line] + " A10"
    path = tmp_path / "rotary_in_cycle.ngc"
    path.write_text("\n".join(bad) + "\n")
    with pytest.raises(MicroPatternError, match="rs274 rejected .*canned cycle"):
        readback.run_rs274(str(path))
    # a rotation below the safe height
    low = list(lines)
    rot_lines = [i for i, ln in enumerate(lines) if ln.startswith("G0 A")]
    low[rot_lines[2] - 1] = "G0 Z1"
    below = check(low, "low")
    assert any("below the safe height" in p for p in below.problems)


def test_bad_options_and_machines(plans):
    plan = plans["head-bc", 0.0]
    with pytest.raises(MicroPatternError, match="linuxcnc-tcp or tcp"):
        gcode.make_program(plan, gcode.GcodeOptions(dialect="linuxcnc"))
    for kwargs, text in (({"dialect": "heidenhain"}, "dialect"), ({"cycle": "G84"}, "cycle"),
                         ({"depth": 0}, "depth"), ({"clearance": 0}, "clearance"),
                         ({"cycle": "G82", "dwell": 0}, "dwell"),
                         ({"laser_mode": "M99"}, "laser mode"), ({"feed": -1}, "feed"),
                         ({"decimals": 12}, "decimals"), ({"tool": 0}, "tool must be > 0"),
                         ({"dwell": 1.0}, "needs cycle G82"),
                         ({"cycle": "G83", "dwell": 1.0}, "needs cycle G82")):
        with pytest.raises(MicroPatternError, match=text):
            gcode.GcodeOptions(**kwargs).validated()
    with pytest.raises(MicroPatternError) as depth:
        gcode.GcodeOptions(depth=-1).validated()
    assert depth.value.setting == "drill_depth"         # the command line's --drill-depth
    # the TCP dialects drill by G1 moves and make a dwell after any cycle (G4)
    for dialect in ("linuxcnc-tcp", "tcp"):
        assert gcode.GcodeOptions(dialect=dialect, dwell=1.0).validated().dwell == 1.0
    p, n, rows = holes()
    flipped = load_profile("thesis").replace(signs=[1, 1, -1])
    plan2 = ordering.plan_machining(p[:20], n[:20], flipped, compare=False)
    with pytest.raises(MicroPatternError, match="signs"):
        gcode.make_program(plan2, gcode.GcodeOptions())


def test_comments_cannot_break_the_program(tmp_path, plans):
    plan = plans["thesis", 0.0]
    opt = gcode.GcodeOptions()
    prog = gcode.make_program(plan, opt, title="part (v2) msg,hello")
    assert prog.lines[0].count("(") == 1 and "[v2]" in prog.lines[0]
    path = tmp_path / "title.ngc"
    gcode.write_program(str(path), prog)
    assert readback.check_program(readback.run_rs274(str(path)), plan, opt, prog).ok


def test_safe_height_stops_at_the_z_limit_with_a_warning(tmp_path):
    rng = np.random.default_rng(9)
    v = rng.normal(size=(40, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.5
    v /= np.linalg.norm(v, axis=1)[:, None]
    p = 90.0 * v                          # 90 mm from the pivot: swing needs Z > 120
    plan = ordering.plan_machining(p, v, "linuxcnc-xyzac-trt", compare=False)
    assert plan.model.safe_z == 120.0
    opt = gcode.GcodeOptions()
    prog, _, res = write_and_check(tmp_path, plan, opt)
    assert res.ok, res.problems[:5]
    assert "(WARNING: clearing the patterned points' swing" in prog.text
    assert prog.info["warnings"] and prog.info["safe_z"] == 120.0


def _profile_plan(**changes):
    """A plan of 30 reachable points on linuxcnc-xyzac-trt with the profile changed."""
    rng = np.random.default_rng(4)
    v = rng.normal(size=(30, 3))
    v[:, 2] = np.abs(v[:, 2]) + 1.0
    v /= np.linalg.norm(v, axis=1)[:, None]
    prof = load_profile("linuxcnc-xyzac-trt").replace(**changes)
    return ordering.plan_machining(20.0 * v, v, prof, compare=False)


@pytest.mark.parametrize("changes, words", [
    ({"safe_z": 500.0}, ["would command Z500 on line", "outside the Z limits [-120, 120]"]),
    ({"safe_z": -50.0}, ["the rotations would run at Z-50, below the holes' R planes",
                         "raise safe_z"]),
])
def test_a_program_outside_the_machine_limits_is_refused(changes, words):
    """Safe heights are checked like drilled poses (issue 14): a safe_z beyond the Z limits,
    or below the R planes (the tool in the part while the table turns), gives no program."""
    plan = _profile_plan(**changes)
    with pytest.raises(MicroPatternError) as info:
        gcode.make_program(plan, gcode.GcodeOptions())
    for word in words:
        assert word in str(info.value)
    assert info.value.setting == "machine"


def test_every_word_of_the_programs_written_is_inside_the_limits(tmp_path):
    """The programs the product writes pass the same check word by word (read back by
    LinuxCNC's rs274 where it is installed, like the other program tests)."""
    plan = _profile_plan()
    prog = gcode.make_program(plan, gcode.GcodeOptions())
    gcode.check_limits(prog.lines, plan.solution.profile, gcode.GcodeOptions().validated())
    prof = plan.solution.profile
    lo, hi = prof.tilt_limits
    tilts = [float(w[1:]) for line in prog.lines if not line.startswith("(")
             for w in line.split() if w.startswith(prof.tilt_letter)]
    assert tilts and all(lo <= t <= hi for t in tilts)


def test_a_tilt_range_without_zero_homes_to_its_nearest_limit():
    """The end block homes the rotaries to 0, or to the limit nearest 0 when the range excludes
    it (the program used to command A0 outside the limits)."""
    plan = _profile_plan(limits={"A": [5, 100]})
    reachable = plan.solution.reachable
    if not reachable.any():
        pytest.skip("no point reachable with A in [5, 100]")
    prog = gcode.make_program(plan, gcode.GcodeOptions())
    assert prog.lines[-2].startswith("G0 A5 C0")

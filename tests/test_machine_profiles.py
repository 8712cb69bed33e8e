"""Machine profiles as data: built-ins, JSON and TOML files, validation naming the field."""

import json
import math

import pytest

from freecad_micropattern.engine import machine
from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.profiles import (MACHINES_DIR, MachineProfile, builtin_names,
                                                  load_profile, profile_from_dict)

BUILTINS = ("thesis", "linuxcnc-xyzac-trt", "linuxcnc-xyzbc-trt", "head-bc")


def base(**changes):
    data = {"name": "mine", "topology": "table-AC", "letters": {"tilt": "A", "rot": "C"},
            "sense": "table", "limits": {"A": [-100, 50], "C": None}, "pivot": [0, 0, 0]}
    data.update(changes)
    return data


def test_builtins_are_listed_and_load():
    assert set(BUILTINS) <= set(builtin_names())
    assert machine.profile_names()[0] == "thesis"
    for name in BUILTINS:
        prof = load_profile(name)
        assert isinstance(prof, MachineProfile) and prof.name == name
        # the data round-trips through to_dict
        again = profile_from_dict(json.loads(json.dumps(prof.to_dict())))
        assert again == prof


def test_builtin_values_follow_their_sources():
    thesis = load_profile("thesis")
    assert (thesis.topology, thesis.letters, thesis.sense) == ("table-AC", ("A", "B"), "table")
    assert thesis.tilt_limits == (0.0, 180.0) and thesis.parallel_rot == "zero"
    ac = load_profile("linuxcnc-xyzac-trt")
    # LinuxCNC sim xyzac-trt.ini: JOINT_3 (A) [-100, 50], C +-36000, y/z-offset 20/10
    assert ac.tilt_limits == (-100.0, 50.0) and ac.rot_limits == (-36000.0, 36000.0)
    assert ac.tilt_offset == (0.0, 20.0, 10.0) and ac.rot_mode == "unwound"
    assert ac.linear_limits == ((-200.0, 200.0), (-100.0, 100.0), (-120.0, 120.0))
    assert ac.rapid_mm_min == (1200.0, 1200.0, 1200.0) and ac.tilt_speed == 1800.0
    bc = load_profile("linuxcnc-xyzbc-trt")
    assert (bc.topology, bc.letters) == ("table-BC", ("B", "C"))
    assert bc.tilt_limits == (-100.0, 50.0) and bc.tilt_offset == (-20.0, 0.0, -15.0)
    head = load_profile("head-bc")
    assert head.is_head and head.sense == "iso" and head.tilt_limits == (-120.0, 120.0)


def test_json_and_toml_files(tmp_path):
    js = tmp_path / "m.json"
    js.write_text(json.dumps(base(name="from-json")))
    assert load_profile(str(js)).name == "from-json"
    toml = tmp_path / "m.toml"
    toml.write_text('name = "from-toml"\ntopology = "table-BC"\nsense = "iso"\n'
                    'pivot = [1.0, 2.0, 3.0]\ntilt_offset = [-20, 0, -15]\n'
                    '[letters]\ntilt = "B"\nrot = "C"\n'
                    '[limits]\nB = [-100, 50]\nC = [-36000, 36000]\n'
                    '[rotary_mode]\nC = "unwound"\n'
                    '[speeds]\nfeed_mm_min = 60\n[speeds.rapid_mm_min]\nX = 3000\n')
    prof = load_profile(str(toml))
    assert (prof.name, prof.topology, prof.sense, prof.pivot) == (
        "from-toml", "table-BC", "iso", (1.0, 2.0, 3.0))
    assert prof.rapid_mm_min == (3000.0, 1200.0, 1200.0) and prof.feed_mm_min == 60.0


@pytest.mark.parametrize("changes, field, text", [
    ({"topology": "table-XY"}, "topology", "must be one of table-AC, table-BC, head-BC"),
    ({"limits": {"A": [50, -100]}}, "limits.A", "limits reversed"),
    ({"limits": {"A": [10, 10]}}, "limits.A", "limits reversed"),
    ({"pivot": None}, "pivot", "is missing"),
    ({"pivot": [1, 2]}, "pivot", "three numbers"),
    ({"sense": "clockwise"}, "sense", "table, iso"),
    ({"letters": {"tilt": "A", "rot": "A"}}, "letters", "different letters"),
    ({"letters": {"tilt": "Q", "rot": "C"}}, "letters.tilt", "rotary axis letter"),
    ({"limits": {"B": [0, 1]}}, "limits.B", "not a rotary of this profile"),
    ({"limits": {"A": [-200, 50]}}, "limits.A", "[-180, 180]"),
    ({"signs": [1, 2, 1]}, "signs", "+1 or -1"),
    ({"rotary_mode": {"C": "spinning"}}, "rotary_mode.C", "unwound, wrapped"),
    ({"rotary_mode": {"A": "wrapped"}}, "rotary_mode.A", "cannot be wrapped"),
    ({"rotary_mode": {"C": "wrapped"}, "limits": {"C": [0, 90]}}, "limits.C", "one turn"),
    ({"tool_length": -1}, "tool_length", ">= 0"),
    ({"speeds": {"rapid_mm_min": {"X": 0}}}, "speeds.rapid_mm_min.X", "> 0"),
    ({"linear_limits": {"X": [5, -5]}}, "linear_limits.X", "limits reversed"),
    ({"colour": "red"}, "colour", "unknown field"),
])
def test_invalid_profiles_name_the_field(changes, field, text):
    data = base(**changes)
    if changes.get("pivot", 0) is None:
        data.pop("pivot")
    with pytest.raises(MicroPatternError) as err:
        profile_from_dict(data, where="bad.json")
    msg = str(err.value)
    assert msg.startswith("machine profile bad.json: %s: " % field), msg
    assert text in msg, msg


def test_a_profile_without_a_name_takes_its_file_name():
    assert profile_from_dict(base(name=""), where="/x/my-mill.json").name == "my-mill"
    with pytest.raises(MicroPatternError, match="name: is missing"):
        profile_from_dict(base(name=""))
    # no tilt limits: the full half-turn each way
    assert profile_from_dict(base(limits={})).tilt_limits == (-180.0, 180.0)


def test_bad_files_and_names(tmp_path):
    with pytest.raises(MicroPatternError, match="unknown machine profile 'nope'"):
        load_profile("nope")
    bad = tmp_path / "b.json"
    bad.write_text("{not json")
    with pytest.raises(MicroPatternError, match="not valid JSON"):
        load_profile(str(bad))
    badt = tmp_path / "b.toml"
    badt.write_text("name = ")
    with pytest.raises(MicroPatternError, match="not valid TOML"):
        load_profile(str(badt))
    with pytest.raises(MicroPatternError, match="is a folder"):
        load_profile(str(tmp_path))
    missing = tmp_path / "m.json"
    missing.write_text(json.dumps({k: v for k, v in base().items() if k != "pivot"}))
    with pytest.raises(MicroPatternError, match=r"m\.json: pivot: is missing"):
        load_profile(str(missing))


def test_max_tilt_narrows_the_limits_and_replace_validates():
    prof = load_profile("linuxcnc-xyzac-trt")
    assert prof.with_max_tilt(30).tilt_limits == (-30.0, 30.0)
    assert prof.with_max_tilt(None) is prof
    assert prof.replace(sense="iso").sense == "iso"
    with pytest.raises(MicroPatternError, match="sense"):
        prof.replace(sense="sideways")
    assert math.isinf(prof.replace(linear_limits=None).linear_limits[0][1])


def test_every_builtin_file_is_valid_json_with_a_description():
    import os

    for name in builtin_names():
        with open(os.path.join(MACHINES_DIR, name + ".json"), encoding="utf-8") as handle:
            data = json.load(handle)
        assert data["name"] == name and len(data["description"]) > 40

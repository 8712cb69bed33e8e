"""Machine profiles as data: what a 5-axis machine is, read from JSON or TOML.

A profile names the machine's topology, its rotary letters and sense, the
limits of every axis, the pivot, the tilt-axis offset, the per-axis signs of
the machine axes against CAD, the tool length, a safe retract height and the
speeds of the time model.  Built-in profiles live in ``resources/machines``
as JSON files; ``load_profile("thesis")`` reads one by name,
``load_profile("my.json")`` (or ``.toml``) reads a file.  Every problem is a
:class:`~.errors.MicroPatternError` naming the field::

    machine profile my.json: limits.A: min 50 is not below max -100 (limits reversed)

Fields (JSON keys; units mm, degrees, mm/min, deg/min)::

    name          text
    description   text (optional)
    topology      "table-AC"  rotary table C (about Z) on an A trunnion (about X)
                              (LinuxCNC xyzac-trt)
                  "table-BC"  rotary table C on a B trunnion (about Y) (LinuxCNC xyzbc-trt)
                  "head-BC"   spindle head: C (about Z) carrying a B fork (about Y); the part
                              stays still
    letters       {"tilt": "A", "rot": "C"}: the words the controller uses (the thesis calls
                  its about-Z axis "B")
    sense         "table" (the table turns by +angle: LinuxCNC trt default, thesis) or "iso"
                  (ISO 841: tool relative to the part); ISO angles = -table angles
    limits        {"A": [min, max], "C": [min, max] or null}; asymmetric limits are fine
    rotary_mode   {"C": "unwound" | "wrapped"}: unwound words run on continuously (within the
                  limits); wrapped words stay in [0, 360) (LinuxCNC WRAPPED_ROTARY), or in
                  [limit min, limit min + 360) when limits are given
    parallel_rot  "hold" (default: keep the previous rot when the normal is parallel to Z) or
                  "zero" (rot = 0 there, as the thesis CSV)
    pivot         [x, y, z] mm, CAD coordinates at the zero pose: a point on the rotary axes of
                  a table; for a head, the CAD point at machine zero.  Required.
    tilt_offset   [dx, dy, dz] mm: tables - the tilt axis' offset from the pivot (LinuxCNC
                  x/y/z-offset); heads - the spindle nose relative to the head's rotation centre
                  at the zero pose (e.g. [0, 0, -250])
    signs         [sx, sy, sz] of +1/-1: machine axes against CAD axes
    offset        [x, y, z] mm added to the machine translations last (thesis option)
    tool_length   mm (heads: nose to tip; tables: header and swing clearance only, the
                  controller's G43 carries it)
    safe_z        mm, machine Z that clears the part's swing for rotations; null = computed from
                  the points (farthest point from the pivot + swing_margin)
    swing_margin  mm added to the computed safe_z (default 5)
    linear_limits {"X": [min, max], ...} mm (optional): machine XYZ outside is unreachable
    speeds        {"rapid_mm_min": {"X": .., "Y": .., "Z": ..},
                   "rotary_deg_min": {"A": .., "C": ..}, "feed_mm_min": ..}
"""

import copy
import json
import math
import os
from dataclasses import dataclass, field
from typing import Optional, Tuple

from .errors import MicroPatternError
from .machine_report import convention_entry
from .tolerances import GEOMETRIC_EPS

TOPOLOGIES = ("table-AC", "table-BC", "head-BC")
SENSES = ("table", "iso")
ROTARY_MODES = ("unwound", "wrapped")
PARALLEL_ROT = ("hold", "zero")

#: Axis about which the tilt turns, per topology ("x" or "y"); the rot axis is always Z.
TILT_AXIS = {"table-AC": "x", "table-BC": "y", "head-BC": "y"}

#: Folder of the built-in profiles (JSON, one per machine).
MACHINES_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "resources", "machines")

DEFAULT_RAPID = 1200.0          # mm/min (LinuxCNC sim: 20 mm/s)
DEFAULT_ROTARY = 1800.0         # deg/min (LinuxCNC sim: 30 deg/s)
DEFAULT_FEED = 100.0            # mm/min

_KEYS = ("name", "description", "topology", "letters", "sense", "limits", "rotary_mode",
         "parallel_rot", "pivot", "tilt_offset", "signs", "offset", "tool_length", "safe_z",
         "swing_margin", "linear_limits", "speeds", "source", "comment")


@dataclass(frozen=True)
class MachineProfile:
    """One machine, validated.  Build with :func:`profile_from_dict` / :func:`load_profile`.

    Angles in degrees, lengths in mm, speeds in mm/min and deg/min.  ``tilt_limits`` and
    ``rot_limits`` are (min, max) with ±inf for "no limit".
    """

    name: str
    topology: str
    tilt_letter: str
    rot_letter: str
    sense: str
    tilt_limits: Tuple[float, float]
    rot_limits: Tuple[float, float]
    rot_mode: str
    pivot: Tuple[float, float, float]
    tilt_offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    signs: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_length: float = 0.0
    safe_z: Optional[float] = None
    swing_margin: float = 5.0
    parallel_rot: str = "hold"
    linear_limits: Tuple[Tuple[float, float], ...] = ((-math.inf, math.inf),) * 3
    rapid_mm_min: Tuple[float, float, float] = (DEFAULT_RAPID,) * 3
    tilt_speed: float = DEFAULT_ROTARY
    rot_speed: float = DEFAULT_ROTARY
    feed_mm_min: float = DEFAULT_FEED
    description: str = field(default="", compare=False)
    source: Optional[str] = field(default=None, compare=False)

    # ------------------------------------------------------------ derived facts
    @property
    def is_head(self):
        return self.topology.startswith("head")

    @property
    def tilt_axis(self):
        """"x" or "y": the axis the tilt turns about."""
        return TILT_AXIS[self.topology]

    @property
    def sense_sign(self):
        """+1 when program words are table angles, -1 when they are ISO angles."""
        return 1.0 if self.sense == "table" else -1.0

    @property
    def letters(self):
        return (self.tilt_letter, self.rot_letter)

    def replace(self, **changes):
        """A copy with fields changed, validated again."""
        data = self.to_dict()
        for key, value in changes.items():
            if key == "max_tilt":
                continue
            data[key] = value
        out = profile_from_dict(data, where=self.source)
        return out

    def with_max_tilt(self, max_tilt):
        """This profile with |tilt| <= max_tilt as well (the thesis' "maximum A")."""
        if max_tilt is None:
            return self
        m = float(max_tilt)
        lo, hi = self.tilt_limits
        data = self.to_dict()
        data["limits"][self.tilt_letter] = [max(lo, -m), min(hi, m)]
        if data["limits"][self.tilt_letter][0] > data["limits"][self.tilt_letter][1]:
            raise MicroPatternError("maximum %s of %g° leaves no room inside the %s limits "
                                    "[%g, %g]" % (self.tilt_letter, m, self.tilt_letter, lo, hi))
        return profile_from_dict(data, where=self.source)

    def convention(self):
        """JSON-ready description for reports (the thesis profile's keys and more)."""
        out = convention_entry(self.name, self.description, self.signs, self.offset, None)
        out.update(self.summary())
        return out

    def to_dict(self):
        """The profile as JSON-ready data (the same keys a profile file uses)."""
        def lim(pair):
            return None if not any(math.isfinite(v) for v in pair) else [
                _finite_or_none(pair[0]), _finite_or_none(pair[1])]

        out = {
            "name": self.name,
            "description": self.description,
            "topology": self.topology,
            "letters": {"tilt": self.tilt_letter, "rot": self.rot_letter},
            "sense": self.sense,
            "limits": {self.tilt_letter: lim(self.tilt_limits),
                       self.rot_letter: lim(self.rot_limits)},
            "rotary_mode": {self.rot_letter: self.rot_mode},
            "parallel_rot": self.parallel_rot,
            "pivot": list(self.pivot),
            "tilt_offset": list(self.tilt_offset),
            "signs": list(self.signs),
            "offset": list(self.offset),
            "tool_length": self.tool_length,
            "safe_z": self.safe_z,
            "swing_margin": self.swing_margin,
            "linear_limits": {axis: lim(pair) for axis, pair in zip("XYZ", self.linear_limits)
                              if lim(pair) is not None},
            "speeds": {"rapid_mm_min": dict(zip("XYZ", self.rapid_mm_min)),
                       "rotary_deg_min": {self.tilt_letter: self.tilt_speed,
                                          self.rot_letter: self.rot_speed},
                       "feed_mm_min": self.feed_mm_min},
        }
        if self.source:
            out["source"] = self.source
        return out

    def summary(self):
        """Short JSON-ready description for reports and G-code headers."""
        return {
            "profile": self.name,
            "topology": self.topology,
            "letters": {"tilt": self.tilt_letter, "rot": self.rot_letter},
            "sense": self.sense,
            "pivot_mm": list(self.pivot),
            "tilt_offset_mm": list(self.tilt_offset),
            "signs": list(self.signs),
            "offset_mm": list(self.offset),
            "tool_length_mm": self.tool_length,
            "limits_deg": {self.tilt_letter: [_finite_or_none(v) for v in self.tilt_limits],
                           self.rot_letter: [_finite_or_none(v) for v in self.rot_limits]},
            "rotary_mode": {self.rot_letter: self.rot_mode},
            "units": {"length": "mm", "angle": "deg"},
            "source": self.source,
        }


def _finite_or_none(v):
    return float(v) if math.isfinite(v) else None


# ---------------------------------------------------------------- validation

class _Checker:
    def __init__(self, where):
        self.where = where

    def fail(self, field_name, text):
        prefix = "machine profile %s: " % self.where if self.where else "machine profile: "
        raise MicroPatternError("%s%s: %s" % (prefix, field_name, text))

    def number(self, field_name, value, finite=True):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field_name, "must be a number, got %r" % (value,))
        v = float(value)
        if finite and not math.isfinite(v):
            self.fail(field_name, "must be finite, got %r" % (value,))
        return v

    def vector(self, field_name, value, required=False, default=None):
        if value is None:
            if required:
                self.fail(field_name, "is missing; give [x, y, z] in mm")
            return default
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            self.fail(field_name, "must be three numbers [x, y, z], got %r" % (value,))
        return tuple(self.number("%s[%d]" % (field_name, i), v) for i, v in enumerate(value))

    def pair(self, field_name, value):
        """(min, max); None means unlimited."""
        if value is None:
            return (-math.inf, math.inf)
        if isinstance(value, dict):
            value = [value.get("min"), value.get("max")]
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(field_name, "must be [min, max], got %r" % (value,))
        lo = -math.inf if value[0] is None else self.number(field_name + " min", value[0])
        hi = math.inf if value[1] is None else self.number(field_name + " max", value[1])
        if not lo < hi:
            self.fail(field_name, "min %g is not below max %g (limits reversed)" % (lo, hi))
        return (lo, hi)

    def choice(self, field_name, value, choices, default=None):
        if value is None:
            if default is None:
                self.fail(field_name, "is missing; one of %s" % ", ".join(choices))
            return default
        if value not in choices:
            self.fail(field_name, "must be one of %s, got %r" % (", ".join(choices), value))
        return value

    def positive(self, field_name, value, default):
        if value is None:
            return default
        v = self.number(field_name, value)
        if v <= 0:
            self.fail(field_name, "must be > 0, got %g" % v)
        return v


def _letter(check, field_name, value):
    if not isinstance(value, str) or len(value) != 1 or value.upper() not in "ABCUVW":
        check.fail(field_name, "must be one rotary axis letter A, B or C (or U, V, W), got %r"
                   % (value,))
    return value.upper()


def profile_from_dict(data: dict, where: Optional[str] = None) -> "MachineProfile":
    """A validated :class:`MachineProfile` from profile data (see the module docstring).

    Parameters
    ----------
    data : dict
        Profile fields (JSON keys; mm, degrees, mm/min, deg/min).
    where : str or None
        The file or name the data came from, for messages and ``source``.

    Returns
    -------
    MachineProfile
        Every field checked; ``source`` is the data's own, else ``where``.

    Raises
    ------
    MicroPatternError
        Naming the field at fault.
    """
    check = _Checker(where or (data.get("name") if isinstance(data, dict) else None))
    if not isinstance(data, dict):
        check.fail("profile", "must be an object with topology, letters, limits, pivot...; got %r"
                   % (type(data).__name__,))
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        check.fail(unknown[0], "unknown field; known fields: %s" % ", ".join(_KEYS[:-2]))
    name = data.get("name") or (os.path.splitext(os.path.basename(where))[0] if where else None)
    if not isinstance(name, str) or not name.strip():
        check.fail("name", "is missing")
    topology = check.choice("topology", data.get("topology"), TOPOLOGIES)
    tilt_l, rot_l = _read_letters(check, data, topology)
    sense = check.choice("sense", data.get("sense"), SENSES,
                         default="iso" if topology.startswith("head") else "table")

    tilt_limits, rot_limits, rot_mode = _read_rotaries(check, data, tilt_l, rot_l)
    parallel = check.choice("parallel_rot", data.get("parallel_rot"), PARALLEL_ROT,
                            default="hold")

    geometry = _read_geometry(check, data)
    lin = data.get("linear_limits") or {}
    if not isinstance(lin, dict) or set(lin) - set("XYZ"):
        check.fail("linear_limits", "must be {\"X\": [min, max], \"Y\": ..., \"Z\": ...}, got %r"
                   % (lin,))
    linear = tuple(check.pair("linear_limits.%s" % a, lin.get(a)) for a in "XYZ")

    speeds = _read_speeds(check, data, tilt_l, rot_l)
    desc = data.get("description") or ""
    if not isinstance(desc, str):
        check.fail("description", "must be text")
    return MachineProfile(
        name=name.strip(), topology=topology, tilt_letter=tilt_l, rot_letter=rot_l, sense=sense,
        tilt_limits=tilt_limits, rot_limits=rot_limits, rot_mode=rot_mode, parallel_rot=parallel,
        linear_limits=linear, description=desc, source=data.get("source") or where,
        **geometry, **speeds)


def _read_letters(check, data, topology):
    """(tilt letter, rot letter) of the profile data."""
    letters = data.get("letters")
    default_letters = {"table-AC": ("A", "C"), "table-BC": ("B", "C"), "head-BC": ("B", "C")}
    if letters is None:
        tilt_l, rot_l = default_letters[topology]
    elif not isinstance(letters, dict) or set(letters) - {"tilt", "rot"}:
        check.fail("letters", "must be {\"tilt\": letter, \"rot\": letter}, got %r" % (letters,))
    else:
        tilt_l = _letter(check, "letters.tilt", letters.get("tilt", default_letters[topology][0]))
        rot_l = _letter(check, "letters.rot", letters.get("rot", default_letters[topology][1]))
    if tilt_l == rot_l:
        check.fail("letters", "tilt and rot must be different letters, both are %r" % tilt_l)
    return tilt_l, rot_l


def _read_rotaries(check, data, tilt_l, rot_l):
    """(tilt_limits, rot_limits, rot_mode): the rotary limits (deg) and the rot's mode."""
    limits = data.get("limits") or {}
    if not isinstance(limits, dict):
        check.fail("limits", "must be {letter: [min, max]}, got %r" % (limits,))
    extra = sorted(set(limits) - {tilt_l, rot_l})
    if extra:
        check.fail("limits.%s" % extra[0], "is not a rotary of this profile (letters %s, %s)"
                   % (tilt_l, rot_l))
    tilt_limits = check.pair("limits.%s" % tilt_l, limits.get(tilt_l))
    if not all(math.isfinite(v) for v in tilt_limits):      # no end stops: the full turn
        tilt_limits = (max(tilt_limits[0], -180.0), min(tilt_limits[1], 180.0))
    rot_limits = check.pair("limits.%s" % rot_l, limits.get(rot_l))
    if tilt_limits[0] < -180.0 - GEOMETRIC_EPS or tilt_limits[1] > 180.0 + GEOMETRIC_EPS:
        check.fail("limits.%s" % tilt_l, "a tilt axis turns within [-180, 180] deg here, got "
                   "[%g, %g]" % tilt_limits)
    modes = data.get("rotary_mode") or {}
    if not isinstance(modes, dict):
        check.fail("rotary_mode", "must be {letter: \"unwound\" | \"wrapped\"}, got %r" % (modes,))
    for key in modes:
        if key not in (tilt_l, rot_l):
            check.fail("rotary_mode.%s" % key, "is not a rotary of this profile")
    if modes.get(tilt_l, "unwound") != "unwound":
        check.fail("rotary_mode.%s" % tilt_l, "a tilt axis cannot be wrapped (it has end stops)")
    rot_mode = check.choice("rotary_mode.%s" % rot_l, modes.get(rot_l), ROTARY_MODES,
                            default="unwound")
    if rot_mode == "wrapped" and all(math.isfinite(v) for v in rot_limits) \
            and abs(rot_limits[1] - rot_limits[0] - 360.0) > GEOMETRIC_EPS:
        check.fail("limits.%s" % rot_l, "a wrapped rotary covers one turn: give [lo, lo + 360] "
                   "or null, got [%g, %g]" % rot_limits)
    return tilt_limits, rot_limits, rot_mode


def _read_geometry(check, data):
    """Pivot, tilt offset, signs, offset, tool length, safe Z and swing margin (mm)."""
    pivot = check.vector("pivot", data.get("pivot"), required=True)
    tilt_offset = check.vector("tilt_offset", data.get("tilt_offset"), default=(0.0, 0.0, 0.0))
    signs = check.vector("signs", data.get("signs"), default=(1.0, 1.0, 1.0))
    if any(abs(s) != 1.0 for s in signs):
        check.fail("signs", "must be three values of +1 or -1, got %r" % (list(signs),))
    offset = check.vector("offset", data.get("offset"), default=(0.0, 0.0, 0.0))
    tool = 0.0 if data.get("tool_length") is None else check.number("tool_length",
                                                                   data["tool_length"])
    if tool < 0:
        check.fail("tool_length", "must be >= 0 mm, got %g" % tool)
    safe_z = None if data.get("safe_z") is None else check.number("safe_z", data["safe_z"])
    margin = 5.0 if data.get("swing_margin") is None else check.number("swing_margin",
                                                                       data["swing_margin"])
    if margin < 0:
        check.fail("swing_margin", "must be >= 0 mm, got %g" % margin)

    return {"pivot": pivot, "tilt_offset": tilt_offset, "signs": signs, "offset": offset,
            "tool_length": tool, "safe_z": safe_z, "swing_margin": margin}


def _read_speeds(check, data, tilt_l, rot_l):
    """Rapid (mm/min per axis), rotary (deg/min) and feed speeds of the time model."""
    speeds = data.get("speeds") or {}
    if not isinstance(speeds, dict) or set(speeds) - {"rapid_mm_min", "rotary_deg_min",
                                                      "feed_mm_min"}:
        check.fail("speeds", "must be {\"rapid_mm_min\": {...}, \"rotary_deg_min\": {...}, "
                   "\"feed_mm_min\": number}, got %r" % (speeds,))
    rapid = speeds.get("rapid_mm_min") or {}
    if isinstance(rapid, (int, float)) and not isinstance(rapid, bool):
        rapid = {a: rapid for a in "XYZ"}
    if not isinstance(rapid, dict) or set(rapid) - set("XYZ"):
        check.fail("speeds.rapid_mm_min", "must be {\"X\": .., \"Y\": .., \"Z\": ..} in mm/min")
    rapid_t = tuple(check.positive("speeds.rapid_mm_min.%s" % a, rapid.get(a), DEFAULT_RAPID)
                    for a in "XYZ")
    rotary = speeds.get("rotary_deg_min") or {}
    if isinstance(rotary, (int, float)) and not isinstance(rotary, bool):
        rotary = {tilt_l: rotary, rot_l: rotary}
    if not isinstance(rotary, dict) or set(rotary) - {tilt_l, rot_l}:
        check.fail("speeds.rotary_deg_min", "must be {\"%s\": .., \"%s\": ..} in deg/min"
                   % (tilt_l, rot_l))
    tilt_speed = check.positive("speeds.rotary_deg_min.%s" % tilt_l, rotary.get(tilt_l),
                                DEFAULT_ROTARY)
    rot_speed = check.positive("speeds.rotary_deg_min.%s" % rot_l, rotary.get(rot_l),
                               DEFAULT_ROTARY)
    feed = check.positive("speeds.feed_mm_min", speeds.get("feed_mm_min"), DEFAULT_FEED)
    return {"rapid_mm_min": rapid_t, "tilt_speed": tilt_speed, "rot_speed": rot_speed,
            "feed_mm_min": feed}


# ---------------------------------------------------------------- loading

def builtin_names():
    """Names of the built-in profiles (``resources/machines/*.json``), sorted."""
    try:
        names = [f[:-5] for f in os.listdir(MACHINES_DIR) if f.endswith(".json")]
    except OSError:
        names = []
    return sorted(names)


def read_profile_file(path):
    """Profile data (dict) of a ``.json`` or ``.toml`` file, or MicroPatternError."""
    name = os.fspath(path)
    ext = os.path.splitext(name)[1].lower()
    try:
        with open(name, "rb") as handle:
            raw = handle.read()
    except OSError as exc:
        raise MicroPatternError("cannot read machine profile %s: %s"
                                % (name, exc.strerror or exc)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise MicroPatternError("machine profile %s is not UTF-8 text" % name) from None
    if ext == ".toml":
        import tomllib

        try:
            return tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise MicroPatternError("machine profile %s is not valid TOML: %s" % (name, exc)) \
                from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise MicroPatternError("machine profile %s is not valid JSON: %s (line %d, column %d)"
                                % (name, exc.msg, exc.lineno, exc.colno)) from None


_CACHE = {}


def load_profile(spec="thesis"):
    """A :class:`MachineProfile` from a built-in name, a file path, a dict or a profile.

    spec: ``"thesis"``, ``"linuxcnc-xyzac-trt"``... (see :func:`builtin_names`), a path to a
    ``.json``/``.toml`` file, profile data as a dict, or a MachineProfile (returned as is).
    """
    if isinstance(spec, MachineProfile):
        return spec
    if isinstance(spec, dict):
        return profile_from_dict(copy.deepcopy(spec))
    if not isinstance(spec, (str, os.PathLike)):
        raise MicroPatternError("machine profile must be a name or a file, got %r" % (spec,))
    text = os.fspath(spec)
    if os.path.sep not in text and text in builtin_names():
        if text not in _CACHE:
            path = os.path.join(MACHINES_DIR, text + ".json")
            _CACHE[text] = profile_from_dict(read_profile_file(path), where=text)
        return _CACHE[text]
    if os.path.exists(text):
        if os.path.isdir(text):
            raise MicroPatternError("machine profile %s is a folder, not a file" % text)
        return profile_from_dict(read_profile_file(text), where=text)
    raise MicroPatternError("unknown machine profile %r: not a built-in (%s) and no such file"
                            % (text, ", ".join(builtin_names())))


def resolve_profile(spec, signs=None, offset=None):
    """The profile ``spec`` (name, file, dict or profile) with optional axis signs and
    offset overriding its own."""
    prof = load_profile(spec or "thesis")
    changes = {}
    if signs is not None and tuple(float(v) for v in signs) != tuple(prof.signs):
        changes["signs"] = [float(v) for v in signs]
    if offset is not None and tuple(float(v) for v in offset) != tuple(prof.offset):
        changes["offset"] = [float(v) for v in offset]
    return prof.replace(**changes) if changes else prof

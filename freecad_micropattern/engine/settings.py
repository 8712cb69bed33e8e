"""The one settings object of a pattern run.

Every parameter is defined once here, with its unit, default, choices and
help text in the field metadata; the command line, the task panel and the
feature's properties are generated from :data:`FIELDS`.  ``Settings`` is
frozen and validated on construction: an invalid value raises
:class:`~.errors.SettingsError` with a message a designer can act on.
"""

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Optional, Tuple, Union

from .errors import SettingsError, check_choice, check_number
from .tolerances import MIN_DEFLECTION, MIN_PITCH, RELATIVE_EPS, UNIT_NORM_EPS

METHODS = ("geodesic", "slicing-chain", "slicing-chain-modified", "slicing", "direct", "auto")
LAYOUTS = ("auto", "rows", "square", "hex")
SEEDS = ("plane", "boundary")
DIRECTIONS = ("auto", "x", "y", "z")
NORMAL_MODES = ("exact", "smooth", "facet")
PLACEMENTS = ("centred", "thesis")

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _meta(unit, help, choices=None, cli=None):
    return {"unit": unit, "help": help, "choices": choices, "cli": cli}


@dataclass(frozen=True)
class Settings:
    """Parameters of one pattern run (millimetres and degrees).

    The one schema of the product: the CLI's options, the feature's properties
    and the panel's fields are generated from these fields; each field's unit,
    help text and choices are in its ``metadata`` (see :data:`FIELDS`).
    ``max_a`` is the thesis' "max A" (degrees), the machine API's ``max_tilt``.
    Build from a mapping with :meth:`from_mapping`; values are checked when a Settings
    is made (:func:`validate`), which raises :class:`SettingsError` naming the setting.
    """

    pitch: Optional[float] = field(default=None, metadata=_meta(
        "mm", "distance d between neighbouring points (or give dimple_diameter and density)"))
    method: str = field(default="geodesic", metadata=_meta(
        None, "geodesic: rows evenly spaced along the surface (default); the thesis' "
              "slicing-chain, slicing-chain-modified, slicing, direct; auto: best per surface",
        METHODS))
    direction: Union[str, Tuple[float, float, float]] = field(default="auto", metadata=_meta(
        None, "slicing direction: x, y, z, auto (try candidates, keep the best) or ux,uy,uz"))
    layout: str = field(default="auto", metadata=_meta(
        None, "square grid, hex (rows d·√3/2 apart, every other row shifted d/2), rows "
              "(independent rows); auto: square for geodesic, rows for the thesis methods",
        LAYOUTS))
    seed: str = field(default="plane", metadata=_meta(
        None, "geodesic: rows start from the middle plane cut or the lowest boundary loop", SEEDS))
    dimple_diameter: Optional[float] = field(default=None, metadata=_meta(
        "mm", "dimple diameter D; with density gives the pitch"))
    density: Optional[float] = field(default=None, metadata=_meta(
        None, "dimple area density ρ (0-1, e.g. 0.1 for 10 %); square d = D·√(π/4ρ), "
              "hex d = D·√(π/(2√3·ρ))"))
    margin: Optional[float] = field(default=None, metadata=_meta(
        "mm", "free length kept at open row ends (default: pitch/2)"))
    placement: str = field(default="centred", metadata=_meta(
        None, "centred: even margins and loops; thesis: the thesis' exact rule", PLACEMENTS))
    normals: str = field(default="exact", metadata=_meta(
        None, "exact (on CAD faces; smooth on meshes), smooth or facet (thesis)", NORMAL_MODES))
    invert_normals: bool = field(default=False, metadata=_meta(
        None, "flip every normal (pattern the other side of the surface)"))
    cut_direction: Union[str, Tuple[float, float, float]] = field(default="auto", metadata=_meta(
        None, "slicing-chain-modified: normal of the plane that cuts the direction curve"))
    deflection: Optional[float] = field(default=None, metadata=_meta(
        "mm", "tessellation deflection for CAD faces (default tied to the pitch)"))
    angular_deflection: Optional[float] = field(default=None, metadata=_meta(
        "deg", "tessellation angular deflection for CAD faces (default 5.73° = 0.1 rad, "
               "coarsened on very wavy faces so the mesh stays within what the pattern needs)"))
    max_a: Optional[float] = field(default=None, metadata=_meta(
        "deg", "exclude points whose A (tilt) angle exceeds this"))
    max_points: int = field(default=20_000_000, metadata=_meta(
        None, "refuse runs estimated to make more points than this"))

    def __post_init__(self):
        validate(self)
        if self.pitch is None:
            object.__setattr__(self, "pitch", pitch_from_density(
                self.dimple_diameter, self.density, self.layout_used))

    @property
    def layout_used(self):
        """The layout after resolving ``auto`` for the method."""
        if self.layout != "auto":
            return self.layout
        return "square" if self.method in ("geodesic", "auto") else "rows"

    @classmethod
    def from_mapping(cls, values):
        """Settings from a mapping of field values: a job file entry, feature properties, the CLI.

        Keys may use ``-`` or ``_`` (``max-a`` and ``max_a``); list values of
        vector fields become tuples (JSON has no tuples).  An unknown key is
        refused by name, every value is validated as in the constructor.
        Raises :class:`~.errors.SettingsError`.
        """
        if not isinstance(values, Mapping):
            raise SettingsError("settings must be a mapping of names to values, got %s"
                                % type(values).__name__)
        clean = {}
        for key, value in values.items():
            name = str(key).replace("-", "_")
            if name not in FIELDS:
                raise SettingsError("unknown setting %r; known settings: %s"
                                    % (key, ", ".join(FIELDS)))
            if isinstance(value, list):
                value = tuple(value)
            clean[name] = value
        return cls(**clean)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def margin_mm(self):
        """The margin in mm, with the default (pitch / 2) resolved."""
        return self.pitch / 2.0 if self.margin is None else float(self.margin)

    def direction_vector(self):
        """(3,) tuple unit vector, or None for ``auto``."""
        return parse_direction(self.direction, "direction")

    def as_dict(self):
        """JSON-serialisable dict of every field."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


FIELDS = {f.name: f for f in dataclasses.fields(Settings)}


def _number(name, value, unit):
    return check_number(name, value, unit, SettingsError)


def parse_direction(value, name="direction"):
    """Turn ``"x"``, ``"auto"``, ``"1,0,1"`` or a 3-sequence into a unit vector.

    Returns a tuple of three floats, or None for ``"auto"``.
    """
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto":
            return None
        if text in AXES:
            return AXES[text]
        if text.startswith("-") and text[1:] in AXES:
            return tuple(-c for c in AXES[text[1:]])
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        try:
            vec = [float(p) for p in parts]
        except ValueError:
            vec = None
        if vec is None or len(vec) != 3:
            raise SettingsError("%s must be x, y, z, auto or three numbers ux,uy,uz, got %r"
                                % (name, value))
    else:
        try:
            vec = [float(c) for c in value]
        except (TypeError, ValueError):
            raise SettingsError("%s must be x, y, z, auto or three numbers, got %r" % (name, value))
        if len(vec) != 3:
            raise SettingsError("%s needs three components, got %d" % (name, len(vec)))
    if not all(math.isfinite(c) for c in vec):
        raise SettingsError("%s must be finite, got %r" % (name, value))
    norm = math.sqrt(sum(c * c for c in vec))
    if norm < UNIT_NORM_EPS:
        raise SettingsError("%s must not be the zero vector" % name)
    return tuple(c / norm for c in vec)


def pitch_from_density(diameter, density, layout):
    """Pitch (mm) that gives dimples of ``diameter`` mm an area ``density`` (0-1).

    Square: one dimple per d² → d = D·√(π / 4ρ); hexagonal: one per (√3/2)·d²
    → d = D·√(π / (2√3·ρ)).
    """
    if layout == "hex":
        return diameter * math.sqrt(math.pi / (2.0 * math.sqrt(3.0) * density))
    return diameter * math.sqrt(math.pi / (4.0 * density))


#: The default deflection's floor, mm (``cad.tessellate.MIN_DEFAULT_DEFLECTION``).
DEFAULT_DEFLECTION_FLOOR = 0.01


def _check_deflection_against_margin(s, deflection):
    """Refuse a tessellation coarser than the margin the points keep from the faces' edges:
    a mesh edge lies up to the deflection inside a hole or beyond a face's edge, and points the
    engine keeps the margin from it were placed off the part (a Ø6 hole meshed at 50 mm put 39
    points inside it, up to 0.76 mm off the face, while the refinement, which projects onto
    the untrimmed surface, said they were exact).  What the default rule gives
    (``cad.tessellate.default_deflection``: pitch / 20, at least
    :data:`DEFAULT_DEFLECTION_FLOOR`) is allowed whatever the margin."""
    d = s.pitch if s.pitch is not None else pitch_from_density(
        s.dimple_diameter, s.density, s.layout_used)
    margin = d / 2.0 if s.margin is None else float(s.margin)
    limit = max(margin, d / 20.0, DEFAULT_DEFLECTION_FLOOR)
    if deflection > limit * (1.0 + RELATIVE_EPS):
        raise SettingsError(
            "deflection %.4g mm is coarser than the %.4g mm margin the points keep from the "
            "faces' edges: the mesh's edges may then lie inside a hole or beyond a face's edge, "
            "and points would land off the part; give at most %.4g mm (the default is pitch / "
            "20, at least %g mm)" % (deflection, margin, limit, DEFAULT_DEFLECTION_FLOOR),
            setting="deflection")


def validate(s):
    """Check every field of ``s``; raise :class:`SettingsError` on the first problem."""
    if s.dimple_diameter is not None:
        dd = _number("dimple_diameter", s.dimple_diameter, "mm")
        if dd <= 0:
            raise SettingsError("dimple_diameter must be > 0 mm, got %g" % dd)
    if s.density is not None:
        rho = _number("density", s.density, None)
        if not 0 < rho <= 0.9:
            raise SettingsError("density must be between 0 and 0.9 (an area share: 0.1 is "
                                "10 %%), got %g" % rho)
    if s.pitch is None:
        if s.dimple_diameter is None or s.density is None:
            raise SettingsError("give the pitch, or a dimple_diameter together with a density",
                                setting="pitch")
    else:
        pitch = _number("pitch", s.pitch, "mm")
        if s.dimple_diameter is not None and s.density is not None:
            derived = pitch_from_density(s.dimple_diameter, s.density, s.layout_used)
            if abs(derived - pitch) > RELATIVE_EPS * derived:
                raise SettingsError("give either the pitch or dimple_diameter with density, "
                                    "not both (they give %g mm, the pitch says %g mm)"
                                    % (derived, pitch))
        if pitch <= 0:
            raise SettingsError("pitch must be > 0 mm, got %g" % pitch)
        if pitch < MIN_PITCH:
            raise SettingsError("pitch must be at least %g mm (OpenCASCADE tells points apart "
                                "to 1e-7 mm), got %g" % (MIN_PITCH, pitch), setting="pitch")
    for name, choices in (("layout", LAYOUTS), ("seed", SEEDS), ("method", METHODS),
                          ("placement", PLACEMENTS), ("normals", NORMAL_MODES)):
        check_choice(name, getattr(s, name), choices, SettingsError)
    parse_direction(s.direction, "direction")
    parse_direction(s.cut_direction, "cut_direction")
    if s.margin is not None:
        margin = _number("margin", s.margin, "mm")
        if margin < 0:
            raise SettingsError("margin must be >= 0 mm, got %g" % margin)
    if s.deflection is not None:
        defl = _number("deflection", s.deflection, "mm")
        if defl <= 0:
            raise SettingsError("deflection must be > 0 mm, got %g" % defl)
        if defl < MIN_DEFLECTION:
            raise SettingsError("deflection must be at least %g mm (OpenCASCADE works to 1e-7 "
                                "mm), got %g" % (MIN_DEFLECTION, defl), setting="deflection")
        _check_deflection_against_margin(s, defl)
    if s.angular_deflection is not None:
        ang = _number("angular_deflection", s.angular_deflection, "deg")
        if not 0.01 <= ang <= 60:
            raise SettingsError("angular_deflection must be between 0.01 and 60 deg, got %g"
                                % ang, setting="angular_deflection")
    if s.max_a is not None:
        a = _number("max_a", s.max_a, "deg")
        if not 0 <= a <= 180:
            raise SettingsError("max_a must be between 0 and 180 deg, got %g" % a)
    if not isinstance(s.invert_normals, bool):
        raise SettingsError("invert_normals must be true or false, got %r" % (s.invert_normals,))
    if isinstance(s.max_points, bool) or not isinstance(s.max_points, int) or s.max_points < 1:
        raise SettingsError("max_points must be a positive whole number, got %r" % (s.max_points,))

"""What a texture makes at every pattern point: :class:`TextureSpec` (sizes in mm, degrees).

The feature kinds and their shapes are described in :mod:`.tools`; a spec is
checked when it is made, so a bad diameter or depth fails before any
geometry is built.
"""

import math
from dataclasses import dataclass, field

from ...engine.errors import check_choice
from ...engine.tolerances import LENGTH_FLOOR, ROUNDING_EPS
from ..freecad_env import import_freecad
from .errors import TextureError

FreeCAD, Part, Mesh, MeshPart = import_freecad()

KINDS = ("sphere", "hole", "cone", "tool")
STRATEGIES = ("auto", "boolean", "single", "onebyone")

#: Included angle of a twist drill's point (degrees).
DRILL_POINT_ANGLE = 118.0


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TextureError("%s must be a number in mm, got %r" % (name, value), setting=name)
    if value <= 0:
        raise TextureError("%s must be > 0 mm, got %g" % (name, value), setting=name)
    return float(value)


@dataclass(frozen=True)
class TextureSpec:
    """What to make at every pattern point (mm, degrees).

    feature: sphere, hole, cone or tool; diameter D and depth (height for a
    fuse); fuse: add material (bumps, pins) instead of removing it;
    drill_point: holes end in a point of ``point_angle`` (else flat);
    tool_shape: the tool solid for ``tool`` (its own frame, z along the
    normal); skip_boundary: leave out features that would cross the face
    boundary; strategy: ``auto`` (build the textured faces directly where
    the geometry allows, Booleans for the rest), ``boolean`` (tiled
    multi-tool Booleans for all), ``single`` (one multi-tool Boolean),
    ``onebyone`` (one Boolean per feature, the baseline); tile_size:
    features per tile of the direct build; chunk_size: tools per Boolean.
    """

    feature: str = "sphere"
    diameter: float = None
    depth: float = None
    fuse: bool = False
    drill_point: bool = True
    point_angle: float = DRILL_POINT_ANGLE
    tool_shape: object = field(default=None, compare=False, repr=False)
    tool_name: str = None
    skip_boundary: bool = False
    strategy: str = "auto"
    tile_size: int = 64
    chunk_size: int = 200
    check: bool = True

    def __post_init__(self):
        check_choice("feature", self.feature, KINDS, TextureError, setting="feature")
        check_choice("strategy", self.strategy, STRATEGIES, TextureError, setting="strategy")
        if self.feature == "tool":
            shape = self.tool_shape
            if shape is None or not isinstance(shape, Part.Shape) or shape.isNull():
                raise TextureError(
                    "feature 'tool' needs a tool solid (tool:FILE on the command line)")
            if not shape.Solids:
                raise TextureError("the tool %s holds no solid (only %d faces); give a closed solid"
                                   % (self.tool_name or "shape", len(shape.Faces)))
            if self.diameter is None:
                object.__setattr__(self, "diameter", 2.0 * tool_radius(shape))
            if self.depth is None:
                bb = shape.BoundBox
                object.__setattr__(self, "depth", max(-bb.ZMin, bb.ZMax) if not self.fuse
                                   else max(bb.ZMax, LENGTH_FLOOR))
        if self.diameter is None:
            raise TextureError("give the feature diameter D, in mm", setting="diameter")
        if self.depth is None:
            raise TextureError("give the feature depth, in mm", setting="depth")
        _positive("diameter", self.diameter)
        _positive("depth", self.depth)
        if self.feature == "sphere" and self.depth > self.diameter / 2.0 * (1 + ROUNDING_EPS):
            raise TextureError(
                "a spherical dimple can be at most a hemisphere: depth %g mm is more than "
                "D/2 = %g mm; use a smaller depth or a larger diameter"
                % (self.depth, self.diameter / 2.0),
                setting="depth")
        if self.feature == "hole" and self.drill_point:
            if not 10.0 <= self.point_angle < 180.0:
                raise TextureError("point_angle must be between 10 and 180 degrees, got %g"
                                   % self.point_angle, setting="point_angle")
        for name in ("tile_size", "chunk_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise TextureError("%s must be a positive whole number, got %r" % (name, value))

    # -- sizes
    @property
    def radius(self):
        """a = D/2 (mm)."""
        return self.diameter / 2.0

    @property
    def sphere_radius(self):
        """R = (D²/4 + h²)/(2h) (sphere only)."""
        h = self.depth
        return (self.diameter ** 2 / 4.0 + h * h) / (2.0 * h)

    @property
    def tip(self):
        """Length of a hole's drill point below ``depth`` (0 for flat holes and other kinds)."""
        if self.feature != "hole" or not self.drill_point:
            return 0.0
        return self.radius / math.tan(math.radians(self.point_angle) / 2.0)

    @property
    def reach(self):
        """How far the tool goes into the material (cut) or above the surface (fuse), mm."""
        if self.feature == "tool":
            bb = self.tool_shape.BoundBox
            return max(-bb.ZMin, 0.0) if not self.fuse else max(bb.ZMax, 0.0)
        return self.depth + self.tip

    @property
    def sign(self):
        """+1 for a cut, −1 for a fuse (the mirror factor on z)."""
        return -1.0 if self.fuse else 1.0

    def describe(self):
        """One line for messages and reports."""
        what = {"sphere": "spherical %s" % ("bump" if self.fuse else "dimple"),
                "hole": "pin" if self.fuse else
                        ("drilled hole" if self.drill_point else "flat hole"),
                "cone": "conical %s" % ("pin" if self.fuse else "dimple"),
                "tool": "tool %s" % (self.tool_name or "solid")}[self.feature]
        return "%s D %g mm, %s %g mm" % (what, self.diameter, "height" if self.fuse else "depth",
                                          self.depth)

    def as_dict(self):
        return {"feature": self.feature, "diameter_mm": self.diameter, "depth_mm": self.depth,
                "fuse": self.fuse,
                "drill_point": self.drill_point if self.feature == "hole" else None,
                "point_angle_deg": self.point_angle if self.feature == "hole" else None,
                "tool": self.tool_name, "skip_boundary": self.skip_boundary,
                "strategy": self.strategy, "tile_size": self.tile_size,
                "chunk_size": self.chunk_size,
                "sphere_radius_mm": self.sphere_radius if self.feature == "sphere" else None}


def tool_radius(shape):
    """Largest distance from the z axis of a tool solid's bounding box corners (mm)."""
    bb = shape.BoundBox
    xs = (bb.XMin, bb.XMax)
    ys = (bb.YMin, bb.YMax)
    return max(math.hypot(x, y) for x in xs for y in ys)


def pitch_for(diameter, density, layout="square"):
    """The pattern pitch (mm) that gives features of ``diameter`` an area ``density`` (0-1)."""
    from ...engine.settings import Settings

    return Settings(dimple_diameter=diameter, density=density,
                    layout=layout if layout != "auto" else "square").pitch

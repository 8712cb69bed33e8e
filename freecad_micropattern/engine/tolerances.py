"""Named tolerances of the engine: every comparison slack in one place.

Each value is what the engine always used at that place; the names say what
the slack is for.  Lengths are in mm, angles in degrees; "relative" values
multiply a scale (a pitch, a length, a bounding-box diagonal).
"""

#: Absolute slack (mm, deg or s) under which two coordinates, angles, lengths or times
#: count as equal.
GEOMETRIC_EPS = 1e-9

#: Relative slack (times a pitch or length) so that a length of exactly k pitches fits k.
RELATIVE_EPS = 1e-9

#: Relative slack against float rounding in comparisons of costs, chords and cosines.
ROUNDING_EPS = 1e-12

#: Slack (deg or mm) on machine limit comparisons: a value printed at a limit is inside it.
LIMIT_EPS = 1e-9

#: |(nx, ny)| / |n| below this counts as parallel to Z (then the rot about Z is free).
PARALLEL_TOLERANCE = 1e-12

#: A vector whose norm is below this counts as zero (no direction).
UNIT_NORM_EPS = 1e-12

#: Relative length below which a projected vector gives no usable direction.
DIRECTION_EPS = 1e-6

#: Floor of a divisor that must never be zero (lengths, seed values).
DIVISION_GUARD = 1e-300

#: Slack (mm) of the G-code read-back on clearance heights and retract radii.
CLEARANCE_EPS = 1e-3

#: Relative change (times the mean edge length) under which an iteration has converged.
CONVERGENCE_EPS = 1e-6

#: Relative slack on a margin: a point 0.1 % nearer the boundary than the margin is kept.
MARGIN_SLACK = 1e-3

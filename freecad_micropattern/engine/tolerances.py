"""Named tolerances of the package: every comparison slack in one place.

Each value is what the code always used at that place; the names say what
the slack is for.  Lengths are in mm, angles in degrees; "relative" values
multiply a scale (a pitch, a length, a bounding-box diagonal).  The engine
uses the first group; the CAD layer (OpenCASCADE geometry, the texture) and
the workbench import the rest from here too (a downward edge).
"""

# ---------------------------------------------------------------- general

#: Absolute slack (mm, deg or s) under which two coordinates, angles, lengths or times
#: count as equal.
GEOMETRIC_EPS = 1e-9

#: Relative slack (times a pitch or length) so that a length of exactly k pitches fits k.
RELATIVE_EPS = 1e-9

#: Relative slack against float rounding in comparisons of costs, chords and cosines.
ROUNDING_EPS = 1e-12

#: Relative slack (times the field's magnitude) under which a vertex value counts as lying on
#: a level: a hair's difference from float rounding (a direction 2e-16 off an axis) must not
#: make a level run along an edge and back.
LEVEL_SNAP = 64 * 2.220446049250313e-16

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

#: Floor (mm, or the scaled units of a tiling) of a length used as a divisor or a start
#: value (a grid cell, a rim radius, a fused tool's height), so a degenerate one stays finite.
LENGTH_FLOOR = 1e-9

# ---------------------------------------------------------------- engine

#: Slack (mm) of the G-code read-back on clearance heights and retract radii.
CLEARANCE_EPS = 1e-3

#: Slack (mm) and (deg) of the G-code read-back on positions and axis angles: they cover
#: the program's 4-decimal printout.
READBACK_POSITION_TOL = 5e-4
READBACK_ANGLE_TOL = 2e-3

#: Relative change (times the mean edge length) under which an iteration has converged.
CONVERGENCE_EPS = 1e-6

#: Relative slack on a margin: a point 0.1 % nearer the boundary than the margin is kept.
MARGIN_SLACK = 1e-3

#: Points closer than this (mm) count as duplicates.
DUPLICATE_DISTANCE = 1e-9

#: 2-opt stops when a pass gains less than this share of the path's cost (relative).
TWO_OPT_MIN_GAIN = 1e-5

# ---------------------------------------------------------------- CAD geometry

#: OpenCASCADE's Precision::Confusion (mm): points closer are one point; also the working
#: precision and smallest tolerance ShapeFix gives a rebuilt solid.
OCC_CONFUSION = 1e-7

#: The finest tessellation deflection accepted (mm): ten times OpenCASCADE's confusion
#: distance.  Below about 1e-8 mm BRepMesh aborts the process (Standard_NumericError).
MIN_DEFLECTION = 10 * OCC_CONFUSION

#: The smallest pitch accepted (mm): neighbouring points must be ten times further apart
#: than OpenCASCADE's confusion distance (below about 1e-154 mm the point estimate
#: d² underflowed to a division by zero).
MIN_PITCH = 10 * OCC_CONFUSION

#: Largest tolerance (mm) ShapeFix may give an edge or a vertex of a rebuilt solid.
FIX_MAX_TOLERANCE = 1e-5

#: Free-edge midpoints closer than this (mm, or 10 × the faces' tolerance)
#: are taken as one seam that is not shared.
SEAM_DISTANCE = 1e-5

#: Relative difference (times max(1, the size in mm or mm²)) under which a face's area and
#: centre of mass count as unchanged (by sewing, by rebuilding a solid).
SAME_FACE_EPS = 1e-6

#: A face of a rebuilt solid is the face looked for when their areas differ by less than
#: FACE_LOOKUP_AREA_EPS × max(1, area) (relative) and their centres of mass by less than
#: FACE_LOOKUP_CENTRE_EPS (mm).
FACE_LOOKUP_AREA_EPS = 1e-7
FACE_LOOKUP_CENTRE_EPS = 1e-6

#: ``face.Surface`` evaluates like the face when the points differ by less than this,
#: relative to 1 + |point| (mm).
SURFACE_CHECK_EPS = 1e-6

#: Relative margin that survives a pass through a C float (single precision keeps ~7 digits).
C_FLOAT_SLACK = 1e-6

#: A vectorised evaluator must match OCC to this, relative to the face's size.
MATCH_TOLERANCE = 1e-9
#: ... and its unit normal to this (absolute, per component).
NORMAL_MATCH_TOLERANCE = 1e-8

#: |S_u × S_v| below this times max(|S_u|², |S_v|²) (relative) is a pole or an apex, where
#: the normal's direction is rounding noise.
DEGENERATE_NORMAL_EPS = 1e-10

#: Gauss-Newton stops when a step moves the point less than this (mm).  The
#: point is ``S(u, v)`` whatever the step, so this only bounds how far it may
#: sit from the exact closest point: the next step would be smaller still by
#: about (distance × curvature), i.e. far below 1e-10 mm.
STEP_TOLERANCE = 1e-8

#: Determinant of the Gauss-Newton normal equations below this times a11·a22 (relative,
#: ROUNDING_EPS squared): the step is singular.
SINGULAR_DET_EPS = 1e-24

# ---------------------------------------------------------------- texture

#: Distance (mm) within which a pattern point counts as on a face (the smallest default
#: of the texture's ``tolerance``; the face's domain gets this much slack too).
ON_FACE_TOLERANCE = 1e-3

#: The rim secant stops when a step is shorter than this (mm).
RIM_TOLERANCE = 1e-11

#: Smallest rim radius a secant step may reach, relative to the feature's radius.
RIM_FLOOR = 1e-6

#: Two (u, v) points this close (absolute, in parameter units) are one point of a clipped
#: cell boundary (the clip's own rounding).
UV_EPS = 1e-12

#: How far below the surface (mm) the segment that looks for other faces in a feature's
#: way starts, so that the surface at the feature's point itself does not count as a hit.
RAY_START_OFFSET = 1e-6

#: Relative tolerance of the volume check on planar and on curved faces.
VOLUME_TOLERANCE_PLANAR = 1e-6
VOLUME_TOLERANCE_CURVED = 1e-3

#: OpenCASCADE's Volume of a solid is a Gauss integration over its faces; on curved faces
#: with many holes its error was measured up to 1.6e-6 of the body's volume (a cylinder
#: r 10 × 20 with 314 bumps: 1.2e-3 of their total), so this much is taken as its accuracy.
OCC_VOLUME_ACCURACY = 1e-5

#: Relative volume difference a textured solid may show after a STEP write and read back.
STEP_ROUNDTRIP_TOLERANCE = 1e-6

# ---------------------------------------------------------------- workbench

#: Smallest height (mm) a feature preview is drawn with (a zero-height cone is nothing).
DISPLAY_LENGTH_FLOOR = 1e-6

#: The largest coordinate a mesh file may hold (mm, 1000 km): beyond it squared distances
#: overflow (an STL with 1e308 gave "floating point overflow").
MAX_COORDINATE = 1e9

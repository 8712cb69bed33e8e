"""Features measured by Booleans: each by its own with the untextured solid, groups by
their union.

What a feature removes (adds) is ``tool ∩ solid`` (``tool − solid`` for a
fuse).  OpenCASCADE's Boolean of a small tool with a curved solid is not
always sound: on a rational B-spline body (a sphere scaled 20 : 12 : 8) the
common with a small ball came out empty, the whole body, or 7-140 % too
large for one placement of the tool and right (within 1e-3) for another.
So each feature's Boolean is tried with the tool turned about its axis and
reaching further above the surface (neither changes the part inside the
solid) until the result is sound: one solid, no larger than the tool, and
within :data:`BOOLEAN_SANITY` of the feature's closed form where that is
known.  All volumes in mm³.
"""

import numpy as np

from .tools import local_tool, placed

#: Turns (degrees about the normal) tried for a feature's own Boolean; None: the shortest
#: rotation from +Z (as the texture itself is cut first).
MEASURE_TURNS_DEG = (None, 37.0, 71.0, 101.0, 149.0)
#: How far the tool reaches above the surface for each try round, × the texture's own reach.
MEASURE_REACH = (1.0, 2.0)
#: A feature's Boolean further than this (relative) from its closed form is a failed one;
#: the closed form is used as that guess only where its own bound is below half of it.
BOOLEAN_SANITY = 0.02


def sanity_guess(vol, bound, trusted):
    """(N,) closed forms ``vol`` where they are a fair guess of a Boolean: ``trusted`` (N,)
    bool and their bound (N,) (:func:`tools.closed_form_error`, 0 on a plane) below half
    of :data:`BOOLEAN_SANITY`; NaN elsewhere."""
    ok = np.asarray(trusted, dtype=bool) & np.isfinite(vol) & (bound <= BOOLEAN_SANITY / 2)
    return np.where(ok, vol, np.nan)


def _sound(part, tool_volume, guess):
    """The part's volume, or None when OpenCASCADE's Boolean failed: no solid, nothing, more
    than the tool itself, or far from ``guess`` (NaN: none known)."""
    v = float(part.Volume) if part.Solids else 0.0
    if not 0.0 < v <= tool_volume * (1.0 + BOOLEAN_SANITY):
        return None
    if np.isfinite(guess) and guess > 0 and abs(v / guess - 1.0) > BOOLEAN_SANITY:
        return None
    return v


def _turns(n):
    """The ``across`` directions of :data:`MEASURE_TURNS_DEG` at a unit normal n (3,)."""
    side = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    side /= np.linalg.norm(side)
    return [None if deg is None else
            side * np.cos(np.radians(deg)) + np.cross(n, side) * np.sin(np.radians(deg))
            for deg in MEASURE_TURNS_DEG]


def feature_boolean(solid, spec, protos, p, n, guess):
    """mm³ the feature at p (3,) with unit normal n (3,) removes (adds) by its own Boolean
    with the solid: the first sound one over ``protos`` (local tools, :func:`reaching_tools`)
    and the turns; None when none is."""
    n = np.asarray(n, dtype=float)
    turns = _turns(n)
    for proto in protos:
        for across in turns:
            tool = placed(proto, p, n, across)
            part = tool.cut(solid) if spec.fuse else tool.common(solid)
            got = _sound(part, tool.Volume, guess)
            if got is not None:
                return got
    return None


def reaching_tools(spec, above):
    """The local tools of :data:`MEASURE_REACH` (one when ``above`` is None: a plane's)."""
    if above is None:
        return [local_tool(spec, None)]
    return [local_tool(spec, above * k) for k in MEASURE_REACH]


def measured_one_by_one(solid, spec, loc, vol, which, above, guess):
    """Set ``vol[i]`` of the features ``which`` ((N,) bool) by their own Boolean with the
    solid, kept as it was where none was sound; returns the (N,) bool mask of those.
    guess: (N,) what each should be near (:func:`sanity_guess`; NaN: not known)."""
    failed = np.zeros(len(vol), dtype=bool)
    protos = reaching_tools(spec, above) if which.any() else []
    for i in np.flatnonzero(which):
        got = feature_boolean(solid, spec, protos, loc.points[i], loc.normals[i], guess[i])
        if got is None:
            failed[i] = True
        else:
            vol[i] = got
    return failed


def fused(shapes):
    """The union of ``shapes`` (list of Part shapes, neighbours next to each other: the
    pattern's order, row by row), fused in pairs, then pairs of pairs: each Boolean meets
    few faces (measured once, not in make bench: 784 overlapping spheres 41 s against 58 s
    for one fuse of all of them)."""
    level = list(shapes)
    while len(level) > 1:
        level = [level[k].fuse(level[k + 1]) if k + 1 < len(level) else level[k]
                 for k in range(0, len(level), 2)]
    return level[0]


def union_volumes(solid, spec, loc, vol, built, feature_groups, above):
    """Put the exact volume of each overlapping group's union on its first built feature."""
    proto = local_tool(spec, above)
    for g in feature_groups:
        g = [i for i in g if built[i]]
        if not g:
            continue
        union = fused([placed(proto, loc.points[i], loc.normals[i]) for i in g])
        part = union.cut(solid) if spec.fuse else union.common(solid)
        vol[g] = 0.0
        vol[g[0]] = float(part.Volume)

#!/usr/bin/python3
"""The repository's corpus of real-looking parts, built with FreeCAD's Part module.

    /usr/bin/python3 tests/data/corpus.py OUT_FOLDER      # writes OUT_FOLDER/NAME.step

Parts nobody tuned the pattern for: filleted and chamfered blocks, a shelled
box, plates with holes and slots, revolved profiles with tori and cones,
lofts and sweeps, drafted faces, a bent sheet, a freeform B-spline patch,
millimetre-scale and metre-scale parts, parts turned by odd angles, a solid
with an internal void.  ``PARTS`` maps a name to ``(description, builder)``;
:func:`build` writes every part as STEP (what a user brings), so the tests
and ``make bench`` (section ``corpus``) read them back as users do.
"""

import math
import os
import sys

sys.path.append("/usr/lib/freecad/lib")
sys.path.append("/usr/lib/freecad-python3/lib")

import FreeCAD  # noqa: E402,F401  (before Part, or plain python3 segfaults)
import Part  # noqa: E402

V = FreeCAD.Vector


def _edges_at_z(shape, z):
    return [e for e in shape.Edges if abs(e.BoundBox.ZMin - z) < 1e-6 and abs(e.BoundBox.ZMax - z)
            < 1e-6]


def _turned(shape, axis, angle, centre=(0, 0, 0)):
    out = shape.copy()
    out.rotate(V(*centre), V(*axis), angle)
    return out


def filleted_top():
    box = Part.makeBox(40, 30, 10)
    return box.makeFillet(3, _edges_at_z(box, 10))


def filleted_all():
    box = Part.makeBox(30, 20, 12)
    return box.makeFillet(2, box.Edges)


def chamfered_top():
    box = Part.makeBox(40, 30, 10)
    return box.makeChamfer(2, _edges_at_z(box, 10))


def shelled_box():
    box = Part.makeBox(50, 40, 20)
    top = [f for f in box.Faces if abs(f.CenterOfMass.z - 20) < 1e-9]
    return box.makeThickness(top, -2.0, 1e-3)


def plate_holes():
    plate = Part.makeBox(60, 40, 5)
    for x, y, r in ((12, 12, 4), (45, 28, 6), (30, 10, 2.5)):
        plate = plate.cut(Part.makeCylinder(r, 5, V(x, y, 0)))
    return plate


def plate_slot():
    plate = Part.makeBox(60, 30, 4)
    slot = Part.makeBox(30, 8, 4, V(15, 11, 0)).fuse(
        [Part.makeCylinder(4, 4, V(15, 15, 0)), Part.makeCylinder(4, 4, V(45, 15, 0))])
    return plate.cut(slot).removeSplitter()


def cylinder():
    return Part.makeCylinder(10, 25)


def tube():
    return Part.makeCylinder(15, 30).cut(Part.makeCylinder(11, 30))


def frustum():
    return Part.makeCone(15, 6, 20)


def sphere():
    return Part.makeSphere(12)


def torus():
    return Part.makeTorus(20, 5)


def _revolved(points, arcs=()):
    """A solid of revolution about z from a closed profile in the xz plane."""
    edges = []
    for a, b in zip(points, points[1:] + points[:1]):
        mid = dict(arcs).get((a, b))
        if mid:
            edges.append(Part.Arc(V(*a), V(*mid), V(*b)).toShape())
        else:
            edges.append(Part.LineSegment(V(*a), V(*b)).toShape())
    face = Part.Face(Part.Wire(edges))
    return face.revolve(V(0, 0, 0), V(0, 0, 1), 360)


def valve_seat():
    """A revolved seat: cone, torus (the rounded lip), cylinders and rings."""
    c45 = 4 * math.sqrt(0.5)
    pts = [(6, 0, 0), (20, 0, 0), (20, 0, 12), (14 + c45, 0, 12), (10, 0, 6), (6, 0, 6)]
    return _revolved(pts, {((20, 0, 12), (14 + c45, 0, 12)): (17.5, 0, 13.2)})


def revolved_profile():
    """A flanged spindle: cylinders, a cone, a torus groove, flat rings."""
    pts = [(0, 0, 0), (25, 0, 0), (25, 0, 4), (12, 0, 4), (12, 0, 10), (8, 0, 22), (8, 0, 34),
           (0, 0, 34)]
    body = _revolved(pts)
    groove = Part.makeTorus(8, 2, V(0, 0, 28))
    return body.cut(groove)


def loft_round_square():
    circle = Part.Wire(Part.makeCircle(10, V(0, 0, 0)))
    square = Part.makePolygon([V(-8, -8, 25), V(8, -8, 25), V(8, 8, 25), V(-8, 8, 25),
                               V(-8, -8, 25)])
    return Part.makeLoft([circle, square], True, False)


def loft_ellipses():
    e1 = Part.Wire(Part.Ellipse(V(0, 0, 0), 16, 8).toShape())
    e2 = Part.Wire(Part.Ellipse(V(0, 0, 20), 9, 6).toShape())
    e3 = Part.Wire(Part.Ellipse(V(2, 0, 40), 14, 10).toShape())
    return Part.makeLoft([e1, e2, e3], True, False)


def sweep_arc():
    """A rectangle swept along a quarter circle: a curved duct of square section."""
    path = Part.Wire(Part.makeCircle(40, V(0, 0, 0), V(0, 0, 1), 0, 90))
    profile = Part.Wire(Part.makePolygon([V(40 - 5, 0, -5), V(40 + 5, 0, -5), V(40 + 5, 0, 5),
                                          V(40 - 5, 0, 5), V(40 - 5, 0, -5)]))
    sweep = Part.BRepOffsetAPI.MakePipeShell(path)
    sweep.add(profile)
    sweep.build()
    sweep.makeSolid()
    return sweep.shape()


def drafted_block():
    """A boss with 7° drafted sides (a ruled loft between two rectangles), as moulded."""
    t = 15 * math.tan(math.radians(7))
    r1 = Part.makePolygon([V(0, 0, 0), V(40, 0, 0), V(40, 30, 0), V(0, 30, 0), V(0, 0, 0)])
    r2 = Part.makePolygon([V(t, t, 15), V(40 - t, t, 15), V(40 - t, 30 - t, 15),
                           V(t, 30 - t, 15), V(t, t, 15)])
    return Part.makeLoft([r1, r2], True, True)


def bent_sheet():
    """A 2 mm sheet bent 90° with an inner radius of 3 mm, 30 mm wide."""
    r_in, t = 3.0, 2.0
    r_out = r_in + t
    s = math.sqrt(0.5)
    outer = [Part.LineSegment(V(-40, 0, 0), V(0, 0, 0)).toShape(),
             Part.Arc(V(0, 0, 0), V(r_out * s, 0, r_out - r_out * s), V(r_out, 0, r_out)).toShape(),
             Part.LineSegment(V(r_out, 0, r_out), V(r_out, 0, r_out + 30)).toShape(),
             Part.LineSegment(V(r_out, 0, r_out + 30), V(r_in, 0, r_out + 30)).toShape(),
             Part.LineSegment(V(r_in, 0, r_out + 30), V(r_in, 0, r_out)).toShape(),
             Part.Arc(V(r_in, 0, r_out), V(r_in * s, 0, r_out - r_in * s),
                      V(0, 0, r_out - r_in)).toShape(),
             Part.LineSegment(V(0, 0, t), V(-40, 0, t)).toShape(),
             Part.LineSegment(V(-40, 0, t), V(-40, 0, 0)).toShape()]
    return Part.Face(Part.Wire(outer)).extrude(V(0, 30, 0))


def bspline_patch():
    """A freeform face: a bicubic B-spline over 60 x 40 mm with a bump and a ridge."""
    poles = []
    for i in range(8):
        row = []
        for j in range(6):
            x, y = 60.0 * i / 7, 40.0 * j / 5
            z = 6 * math.exp(-((x - 25) ** 2 + (y - 20) ** 2) / 150) + 0.08 * x
            row.append(V(x, y, z))
        poles.append(row)
    surf = Part.BSplineSurface()
    surf.buildFromPolesMultsKnots(poles, [4, 1, 1, 1, 1, 4], [4, 1, 1, 4],
                                  [0, 1, 2, 3, 4, 5], [0, 1, 2, 3], False, False, 3, 3)
    return surf.toShape()


def tiny_block():
    """A 0.8 x 0.5 x 0.3 mm SMD-sized part with 0.05 mm fillets on top."""
    box = Part.makeBox(0.8, 0.5, 0.3)
    return box.makeFillet(0.05, _edges_at_z(box, 0.3))


def tiny_pin():
    return Part.makeCylinder(0.3, 1.2).fuse(Part.makeSphere(0.3, V(0, 0, 1.2))).removeSplitter()


def metre_block():
    """A 2 m x 1 m x 0.5 m block with 50 mm fillets on its top edges."""
    box = Part.makeBox(2000, 1000, 500)
    return box.makeFillet(50, _edges_at_z(box, 500))


def metre_drum():
    return Part.makeCylinder(400, 1500)


def turned_filleted():
    return _turned(filleted_top(), (1, 2, 3), 23.0)


def turned_tube():
    return _turned(tube(), (0.3, -1, 0.2), 37.0, (5, 5, 5))


def turned_seam_cylinder():
    """A cylinder whose seam is turned to an arbitrary angle about its own axis."""
    return _turned(Part.makeCylinder(8, 20), (0, 0, 1), 131.0)


def hollow_block():
    """A block with a spherical void inside: a solid of two shells."""
    return Part.makeBox(30, 30, 30).cut(Part.makeSphere(8, V(15, 15, 15)))


def heat_sink():
    base = Part.makeBox(40, 30, 4)
    fins = [Part.makeBox(2, 30, 16, V(3 + 6.5 * k, 0, 4)) for k in range(6)]
    return base.fuse(fins).removeSplitter()


def mould_cavity():
    """A block with a spherical cavity and a cylindrical runner: concave faces."""
    block = Part.makeBox(40, 40, 15)
    return block.cut(Part.makeSphere(10, V(20, 20, 15))).cut(
        Part.makeCylinder(3, 20, V(20, 20, 15), V(1, 0, 0)))


def grooved_shaft():
    shaft = Part.makeCylinder(10, 40)
    for z in (10, 20, 30):
        shaft = shaft.cut(Part.makeTorus(10, 1.5, V(0, 0, z)))
    return shaft


def ellipsoid():
    """A sphere scaled 1 : 0.6 : 0.4 (a B-spline face after the affine map)."""
    m = FreeCAD.Matrix()
    m.scale(20, 12, 8)
    return Part.makeSphere(1).transformGeometry(m)


def chamfered_cylinder():
    cyl = Part.makeCylinder(12, 20)
    return cyl.makeChamfer(1.5, cyl.Edges[:2] if len(cyl.Edges) > 2 else cyl.Edges)


PARTS = {
    "filleted_top": ("block, top edges filleted r 3", filleted_top),
    "filleted_all": ("block, every edge filleted r 2", filleted_all),
    "chamfered_top": ("block, top edges chamfered 2 mm", chamfered_top),
    "shelled_box": ("open box shelled to 2 mm", shelled_box),
    "plate_holes": ("plate with three holes", plate_holes),
    "plate_slot": ("plate with a slot", plate_slot),
    "cylinder": ("cylinder r 10", cylinder),
    "tube": ("tube r 15 / 11", tube),
    "frustum": ("cone frustum", frustum),
    "sphere": ("sphere r 12", sphere),
    "torus": ("torus 20 / 5", torus),
    "valve_seat": ("revolved valve seat: cone and torus lip", valve_seat),
    "revolved_profile": ("revolved spindle with a torus groove", revolved_profile),
    "loft_round_square": ("loft from a circle to a square", loft_round_square),
    "loft_ellipses": ("loft through three ellipses", loft_ellipses),
    "sweep_arc": ("sweep of a square section along a quarter circle", sweep_arc),
    "drafted_block": ("boss with 7° draft", drafted_block),
    "bent_sheet": ("sheet bent 90°, inner radius 3", bent_sheet),
    "bspline_patch": ("freeform bicubic B-spline face", bspline_patch),
    "tiny_block": ("0.8 x 0.5 x 0.3 mm part, 0.05 mm fillets", tiny_block),
    "tiny_pin": ("0.3 mm pin with a domed end", tiny_pin),
    "metre_block": ("2 m block, 50 mm fillets", metre_block),
    "metre_drum": ("drum r 400 mm, 1.5 m long", metre_drum),
    "turned_filleted": ("filleted block turned 23° about (1, 2, 3)", turned_filleted),
    "turned_tube": ("tube turned 37° about a skew axis", turned_tube),
    "turned_seam_cylinder": ("cylinder with its seam turned 131°", turned_seam_cylinder),
    "hollow_block": ("block with a spherical void (two shells)", hollow_block),
    "heat_sink": ("base with six fins", heat_sink),
    "mould_cavity": ("block with a spherical cavity and a runner", mould_cavity),
    "grooved_shaft": ("shaft with three torus grooves", grooved_shaft),
    "ellipsoid": ("sphere scaled 20 : 12 : 8 (B-spline)", ellipsoid),
    "chamfered_cylinder": ("cylinder with chamfered ends", chamfered_cylinder),
}


def build(folder, names=None, verbose=False):
    """Write ``folder/NAME.step`` for every part (or ``names``); returns ``[(name, path,
    description)]``.  A part that is not a valid shape is an error (the corpus is fixed)."""
    os.makedirs(folder, exist_ok=True)
    out = []
    for name in names or PARTS:
        text, make = PARTS[name]
        if verbose:
            print("%-22s %s" % (name, text), flush=True)
        shape = make()
        if shape.isNull() or not shape.isValid():
            raise RuntimeError("corpus part %s is not a valid shape" % name)
        path = os.path.join(folder, name + ".step")
        shape.exportStep(path)
        out.append((name, path, text))
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[2])
    build(sys.argv[1], verbose=True)

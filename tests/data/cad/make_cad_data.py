"""Make the small CAD files the CAD-layer tests read (run with /usr/bin/python3).

    /usr/bin/python3 tests/data/cad/make_cad_data.py [output folder]

Writes, into this folder by default (every file well under 1 MB):

- ``tray.step``, ``tray.iges``, ``tray.brep``: a 41.3 × 29.7 × 10 mm box
  whose four top edges have a 3.3 mm fillet (10 faces: Face8 is the top,
  Face3/7/9/10 the fillets; Face7 and Face10 are Reversed in the BREP).
  The IGES is written in faces mode, so its faces do not share edges.
- ``wavy.step``: one interpolated B-spline face, 55 × 55 mm, ±2 mm waves.
- ``parts.FCStd``: a document with ``Box`` (used by ``Fillet``, labelled
  ``Tray``) and ``Cylinder`` (labelled ``Pin``) inside an ``App::Part``
  ``Holder`` placed at y = 50 mm.
- ``not_a_step.step`` (text), ``empty.step`` (0 bytes), ``points.step``
  (a STEP holding only two vertices), ``not_a_doc.FCStd`` (text).

The shapes are also available in memory (``tray_solid()``, ``wavy_face()``)
for tests that need no file.  STEP headers carry a fixed time stamp so the
files do not change when they are made again.
"""

import math
import os
import re
import sys

sys.path.append("/usr/lib/freecad-python3/lib")
import FreeCAD  # noqa: E402  (FreeCAD before Part, or Part segfaults)
import Part  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

TRAY_SIZE = (41.3, 29.7, 10.0)
TRAY_FILLET = 3.3
STAMP = "2024-01-01T00:00:00"


def tray_solid():
    """The box with filleted top edges (a ``Part.Solid``, 10 faces)."""
    length, width, height = TRAY_SIZE
    box = Part.makeBox(length, width, height)
    top = [e for e in box.Edges
           if abs(e.BoundBox.ZMin - height) < 1e-9 and abs(e.BoundBox.ZMax - height) < 1e-9]
    return box.makeFillet(TRAY_FILLET, top)


def tray_face_numbers(solid):
    """(top face number, [fillet face numbers]) of :func:`tray_solid`, 1-based."""
    height = TRAY_SIZE[2]
    top = [i + 1 for i, f in enumerate(solid.Faces)
           if type(f.Surface).__name__ == "Plane" and abs(f.BoundBox.ZMin - height) < 1e-9]
    fillets = [i + 1 for i, f in enumerate(solid.Faces)
               if type(f.Surface).__name__ in ("Cylinder", "SurfaceOfRevolution")]
    return top[0], fillets


def wavy_face(n=12, step=5.0, amplitude=2.0):
    """An interpolated B-spline face over an n × n grid (mm)."""
    pts = [[FreeCAD.Vector(i * step, j * step,
                           amplitude * math.sin(i * 0.7) * math.cos(j * 0.5))
            for j in range(n)] for i in range(n)]
    surface = Part.BSplineSurface()
    surface.interpolate(pts)
    return surface.toShape()


def _fix_step_stamp(path):
    with open(path, "r", encoding="latin-1") as handle:
        text = handle.read()
    text = re.sub(r"(FILE_NAME\('[^']*',)'[^']*'", r"\1'%s'" % STAMP, text, count=1)
    with open(path, "w", encoding="latin-1") as handle:
        handle.write(text)


def write_step(shape, path):
    shape.exportStep(path)
    _fix_step_stamp(path)


def write_fcstd(path):
    doc = FreeCAD.newDocument("MicroPatternTestParts")
    try:
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = TRAY_SIZE
        doc.recompute()
        height = TRAY_SIZE[2]
        top = [i + 1 for i, e in enumerate(box.Shape.Edges)
               if abs(e.BoundBox.ZMin - height) < 1e-9 and abs(e.BoundBox.ZMax - height) < 1e-9]
        fillet = doc.addObject("Part::Fillet", "Fillet")
        fillet.Base = box
        fillet.Edges = [(i, TRAY_FILLET, TRAY_FILLET) for i in top]
        fillet.Label = "Tray"
        holder = doc.addObject("App::Part", "Holder")
        holder.Placement = FreeCAD.Placement(FreeCAD.Vector(0, 50, 0), FreeCAD.Rotation())
        pin = doc.addObject("Part::Cylinder", "Cylinder")
        pin.Radius, pin.Height = 5.0, 10.0
        pin.Label = "Pin"
        holder.addObject(pin)
        doc.recompute()
        doc.saveAs(path)
    finally:
        FreeCAD.closeDocument(doc.Name)


FILES = ("tray.step", "tray.iges", "tray.brep", "wavy.step", "parts.FCStd", "points.step",
         "not_a_step.step", "not_a_doc.FCStd", "empty.step")


def ensure_data(fallback):
    """This folder when it holds every file, else the files made afresh in ``fallback``."""
    if all(os.path.isfile(os.path.join(HERE, name)) for name in FILES):
        return HERE
    make_all(fallback)
    return fallback


def make_all(folder=HERE):
    os.makedirs(folder, exist_ok=True)
    tray = tray_solid()
    write_step(tray, os.path.join(folder, "tray.step"))
    tray.exportIges(os.path.join(folder, "tray.iges"))
    tray.exportBrep(os.path.join(folder, "tray.brep"))
    write_step(wavy_face(), os.path.join(folder, "wavy.step"))
    write_fcstd(os.path.join(folder, "parts.FCStd"))
    write_step(Part.Compound([Part.Vertex(0, 0, 0), Part.Vertex(1, 2, 3)]),
               os.path.join(folder, "points.step"))
    with open(os.path.join(folder, "not_a_step.step"), "w") as handle:
        handle.write("This is a text file renamed to .step; it holds no CAD data.\n" * 20)
    with open(os.path.join(folder, "not_a_doc.FCStd"), "w") as handle:
        handle.write("not a zip archive\n")
    open(os.path.join(folder, "empty.step"), "w").close()
    return sorted(os.listdir(folder))


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else HERE
    for name in make_all(out):
        path = os.path.join(out, name)
        if os.path.isfile(path):
            print("%-20s %8d bytes" % (name, os.path.getsize(path)))

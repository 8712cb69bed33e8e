"""Build the thesis' three sample surfaces and write them as STEP and STL.

Run with FreeCAD's console interpreter, from anywhere:

    freecadcmd tools/make_samples.py [OUT_DIR]

(OUT_DIR defaults to resources/samples in this repository.  freecadcmd takes
every argument that starts with "-" for itself, so there are no options.)
It also runs under Debian's plain /usr/bin/python3.

Writes, for each of plane / arc / glass, ``<name>.step`` (the exact B-rep
face), ``<name>.stl`` (binary STL tessellated with MeshPart), the solid
``seal.step`` (for ``texture``) and a ``README.md`` with the measured facts,
which are printed as well.

The surfaces (thesis chapter 4 and appendices A and B):

plane
    The 50 x 20 mm rectangle of appendix A: XZ plane at y = 0,
    x in [-25, 25], z in [-10, 10], normal +Y.  Area 1000 mm^2.
glass
    The "non-uniform curved surface": a goblet-like surface of revolution
    about the Y axis (a B-spline profile of stem and bowl, open at both ends,
    revolved 360 degrees), scaled so that its area is the thesis' 12 075 mm^2.
arc
    The "uniform curved surface": a circular arc in the XY plane from
    (50, -20, 0) to (0, 0, 0) with arc length 56.212 mm, extruded 10 mm along
    +Z, so its area is the thesis' 562.12 mm^2.  The thesis' own curve
    (appendix B) is a sketch spline whose exact shape the thesis does not
    give; a circular arc with the same end points and length stands in for it.
seal
    A solid to texture: the seal ring of a mechanical face seal, outer
    diameter 40 mm, inner 30 mm, 10 mm high, axis +Z.  Face2 is its sealing
    face (the flat annulus at z = 10) and Face1 its outer cylinder.
"""

import math
import os
import sys
import time
import traceback

if "FreeCAD" not in sys.modules:
    # Plain /usr/bin/python3: FreeCAD must be imported before Part or Mesh.
    sys.path.append("/usr/lib/freecad-python3/lib")
import FreeCAD  # noqa: E402  (must precede Part / Mesh / MeshPart)
import Part  # noqa: E402
import Mesh  # noqa: E402
import MeshPart  # noqa: E402

Vector = FreeCAD.Vector

ANGULAR_DEFLECTION = 0.5  # rad, for every sample

# --- uniform curved surface (arc) -------------------------------------------
ARC_START = (50.0, -20.0, 0.0)
ARC_END = (0.0, 0.0, 0.0)
ARC_LENGTH = 56.212  # mm; x 10 mm extrusion = 562.12 mm^2 (thesis table 4.2)
ARC_HEIGHT = 10.0  # mm, along +Z
ARC_DEFLECTION = 0.001  # mm

# --- non-uniform curved surface (glass) -------------------------------------
GLASS_AREA = 12075.0  # mm^2 (thesis table 4.4)
GLASS_DEFLECTION = 0.012  # mm; the thesis used 0.0038881 mm -> 47 290 triangles
# Profile (radius, height) in the XY plane before scaling: a foot that flares a
# little, a thin stem, and a bowl that widens and closes in slightly at the rim.
GLASS_PROFILE = [
    (5.0, 0.0), (3.2, 6.0), (2.6, 14.0), (2.6, 24.0), (3.4, 32.0),
    (7.0, 38.0), (14.0, 44.0), (20.0, 52.0), (24.0, 62.0), (25.5, 72.0),
    (25.0, 80.0), (24.0, 86.0),
]

# --- planar surface ----------------------------------------------------------
PLANE_DEFLECTION = 0.01  # mm (a rectangle always gives 2 triangles)


def repo_root():
    here = globals().get("__file__") or (sys.argv[0] if sys.argv else "")
    return os.path.dirname(os.path.dirname(os.path.abspath(here)))


def oriented(face, point, wanted_normal):
    """Return ``face`` or its reverse so that its normal at ``point`` has a
    positive component along ``wanted_normal`` (both FreeCAD Vectors)."""
    u, v = face.Surface.parameter(point)
    if face.normalAt(u, v).dot(wanted_normal) < 0:
        return face.reversed()
    return face


def make_plane():
    corners = [Vector(-25, 0, -10), Vector(25, 0, -10), Vector(25, 0, 10),
               Vector(-25, 0, 10)]
    face = Part.Face(Part.makePolygon(corners + corners[:1]))
    face = oriented(face, Vector(0, 0, 0), Vector(0, 1, 0))
    return face, "Planar surface of thesis appendix A: 50 x 20 mm rectangle in " \
                 "the XZ plane at y = 0, normal +Y."


def arc_half_angle(chord, length):
    """Solve ``length / chord = a / sin(a)`` for the half angle a (rad) of a
    circular arc, by bisection on (0, pi)."""
    ratio = length / chord
    if ratio <= 1.0:
        raise ValueError("arc length %.6g must exceed its chord %.6g" % (length, chord))
    lo, hi = 1e-12, math.pi - 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid / math.sin(mid) < ratio:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def make_arc():
    p0, p1 = Vector(*ARC_START), Vector(*ARC_END)
    chord_vec = p1 - p0
    chord = chord_vec.Length
    half = arc_half_angle(chord, ARC_LENGTH)
    radius = ARC_LENGTH / (2.0 * half)
    # The arc sags below its chord (towards -Y) and the centre lies above it,
    # so the outward normals point to -Y like the facet normals of the
    # thesis' appendix B.
    up = Vector(-chord_vec.y, chord_vec.x, 0)  # chord turned +90 deg about +Z
    if up.y < 0:
        up = -up
    up.normalize()
    midpoint = (p0 + p1) * 0.5
    centre = midpoint + up * (radius * math.cos(half))
    apex = centre - up * radius
    edge = Part.Arc(p0, apex, p1).toShape()
    face = edge.extrude(Vector(0, 0, ARC_HEIGHT))
    if face.ShapeType != "Face":
        face = face.Faces[0]
    probe = apex + Vector(0, 0, 0.5 * ARC_HEIGHT)
    face = oriented(face, probe, probe - (centre + Vector(0, 0, 0.5 * ARC_HEIGHT)))
    text = ("Uniform curved surface of thesis 4.2: circular arc in the XY plane from "
            "(50, -20, 0) to (0, 0, 0), chord %.4f mm, arc length %.3f mm, radius "
            "%.6f mm, centre (%.6f, %.6f, 0), sweep %.6f deg, sagging towards -Y; "
            "extruded %g mm along +Z; normals point away from the centre (-Y side)."
            % (chord, ARC_LENGTH, radius, centre.x, centre.y, math.degrees(2 * half),
               ARC_HEIGHT))
    return face, text


def glass_face(scale):
    curve = Part.BSplineCurve()
    curve.interpolate([Vector(r * scale, y * scale, 0) for r, y in GLASS_PROFILE])
    face = curve.toShape().revolve(Vector(0, 0, 0), Vector(0, 1, 0), 360)
    if face.ShapeType != "Face":
        face = face.Faces[0]
    return face


def make_glass():
    # Area scales with the square of a uniform scale, so one step is exact.
    scale = math.sqrt(GLASS_AREA / glass_face(1.0).Area)
    face = glass_face(scale)
    r, y = GLASS_PROFILE[len(GLASS_PROFILE) // 2]
    probe = Vector(r * scale, y * scale, 0)
    face = oriented(face, probe, Vector(1, 0, 0))  # outward, away from the Y axis
    text = ("Non-uniform curved surface of thesis 4.3: glass-like surface of "
            "revolution about the Y axis; interpolating B-spline profile (foot, "
            "stem, bowl; open at both ends) in the XY plane, scaled by %.6f, "
            "revolved 360 deg; one face; normals point away from the axis."
            % scale)
    return face, text


# --- a solid to texture (seal ring) -------------------------------------------
SEAL_OUTER, SEAL_INNER, SEAL_HEIGHT = 20.0, 15.0, 10.0  # mm (radii, height)


def make_seal():
    ring = Part.makeCylinder(SEAL_OUTER, SEAL_HEIGHT).cut(
        Part.makeCylinder(SEAL_INNER, SEAL_HEIGHT)).Solids[0].removeSplitter()
    faces = ring.Faces
    top = [i for i, f in enumerate(faces) if type(f.Surface).__name__ == "Plane"
           and abs(f.CenterOfMass.z - SEAL_HEIGHT) < 1e-9]
    outer = [i for i, f in enumerate(faces) if type(f.Surface).__name__ == "Cylinder"
             and abs(f.Surface.Radius - SEAL_OUTER) < 1e-9]
    if top != [1] or outer != [0] or not ring.isValid():
        raise RuntimeError("the seal ring's faces are not in the expected order "
                           "(Face1 outer cylinder, Face2 top annulus)")
    return ring


def write_solid_sample(out_dir, name, solid):
    path = os.path.join(out_dir, name + ".step")
    solid.exportStep(path)
    back = Part.read(path)
    if len(back.Solids) != 1 or abs(back.Solids[0].Volume - solid.Volume) > 1e-6 * solid.Volume:
        raise RuntimeError("%s does not read back as the same solid" % path)
    names = ["Face%d %s %.3f mm²" % (i + 1, type(f.Surface).__name__, f.Area)
             for i, f in enumerate(back.Solids[0].Faces)]
    return {"name": name, "volume": solid.Volume, "faces": names,
            "step_bytes": os.path.getsize(path)}


def exact_bound_box(shape):
    """Bounding box of the exact geometry.

    In FreeCAD 0.20.2 ``Shape.BoundBox`` is not it: before tessellation it can
    be too small (the glass: radius 31.659 instead of 31.689 mm), after it it
    follows the triangulation.  ``optimalBoundingBox()`` is exact on a shape
    not yet tessellated (afterwards it too grows with the mesh), and only when
    called without arguments: 0.20.2 misparses its arguments and may crash.
    """
    try:
        return shape.optimalBoundingBox()
    except Exception:  # noqa: BLE001 - older/newer builds
        return shape.BoundBox


def write_sample(out_dir, name, face, deflection, text):
    step_path = os.path.join(out_dir, name + ".step")
    stl_path = os.path.join(out_dir, name + ".stl")
    face.exportStep(step_path)
    bb = exact_bound_box(face)  # before meshing: afterwards it follows the mesh
    started = time.time()
    mesh = MeshPart.meshFromShape(Shape=face, LinearDeflection=deflection,
                                  AngularDeflection=ANGULAR_DEFLECTION, Relative=False)
    seconds = time.time() - started
    mesh.write(stl_path)
    with open(stl_path, "rb") as handle:
        head = handle.read(84)
    count = int.from_bytes(head[80:84], "little")
    if os.path.getsize(stl_path) != 84 + 50 * count or count != mesh.CountFacets:
        raise RuntimeError("%s is not the binary STL expected" % stl_path)
    reread = Mesh.Mesh(stl_path)
    return {
        "name": name,
        "text": text,
        "faces": len(face.Faces) if hasattr(face, "Faces") else 1,
        "area": face.Area,
        "mesh_area": reread.Area,
        "bbox": (bb.XMin, bb.YMin, bb.ZMin, bb.XMax, bb.YMax, bb.ZMax),
        "triangles": reread.CountFacets,
        "vertices": reread.CountPoints,
        "deflection": deflection,
        "mesh_seconds": seconds,
        "stl_bytes": os.path.getsize(stl_path),
        "step_bytes": os.path.getsize(step_path),
    }


def _mm(values):
    """Round for printing, without "-0.0000"."""
    return tuple(round(v, 4) + 0.0 for v in values)


def describe(fact):
    bb = _mm(fact["bbox"])
    return [
        "## %s (`%s.step`, `%s.stl`)" % (fact["name"], fact["name"], fact["name"]),
        "",
        fact["text"],
        "",
        "| fact | value |",
        "|---|---|",
        "| B-rep faces | %d |" % fact["faces"],
        "| area of the exact face | %.3f mm² |" % fact["area"],
        "| area of the STL | %.3f mm² |" % fact["mesh_area"],
        "| bounding box min | (%.4f, %.4f, %.4f) mm |" % bb[:3],
        "| bounding box max | (%.4f, %.4f, %.4f) mm |" % bb[3:],
        "| STL triangles | %d |" % fact["triangles"],
        "| STL vertices | %d |" % fact["vertices"],
        "| linear deflection | %g mm (absolute), angular deflection %g rad |"
        % (fact["deflection"], ANGULAR_DEFLECTION),
        "| file sizes | STEP %d bytes, binary STL %d bytes |"
        % (fact["step_bytes"], fact["stl_bytes"]),
        "",
    ]


def main(argv):
    # FreeCADCmd 1.0 gives [freecadcmd, make_samples.py, ...], 0.20 [make_samples.py, ...]
    mine = [i for i, a in enumerate(argv) if os.path.basename(a) == "make_samples.py"]
    args = [a for a in argv[(mine[0] if mine else 0) + 1:] if a]
    out_dir = os.path.abspath(args[0]) if args else os.path.join(
        repo_root(), "resources", "samples")
    os.makedirs(out_dir, exist_ok=True)
    facts = []
    for name, builder, deflection in (("plane", make_plane, PLANE_DEFLECTION),
                                      ("arc", make_arc, ARC_DEFLECTION),
                                      ("glass", make_glass, GLASS_DEFLECTION)):
        face, text = builder()
        facts.append(write_sample(out_dir, name, face, deflection, text))
    seal = write_solid_sample(out_dir, "seal", make_seal())
    lines = [
        "# Sample surfaces",
        "",
        "The three surface kinds of the thesis (chapter 4), as exact B-rep faces",
        "(STEP) and binary STL tessellations. Generated by `make samples`",
        "(`freecadcmd tools/make_samples.py`) with FreeCAD %s; do not edit by hand."
        % ".".join(FreeCAD.Version()[:3]),
        "STL files are made with `MeshPart.meshFromShape(Shape=face,",
        "LinearDeflection=d, AngularDeflection=%g, Relative=False)`. Units: mm."
        % ANGULAR_DEFLECTION,
        "Each surface's STEP file holds one face; FreeCAD reads it back as a Shell of that",
        "one face. Normals (the face orientation, and the STL facet winding) point",
        "to the side named below.",
        "",
    ]
    for fact in facts:
        lines += describe(fact)
    lines += [
        "## seal (`seal.step`): a solid to texture",
        "",
        "The seal ring of a mechanical face seal: outer diameter %g mm, inner %g mm, %g mm "
        "high, axis +Z, as one solid (STEP only). Face2 is the sealing face (the annulus at "
        "z = %g) that `make run` textures with micro-dimples; Face1 is the outer cylinder."
        % (2 * SEAL_OUTER, 2 * SEAL_INNER, SEAL_HEIGHT, SEAL_HEIGHT),
        "",
        "| fact | value |",
        "|---|---|",
        "| volume | %.3f mm³ |" % seal["volume"],
        "| faces (as read back) | %s |" % "; ".join(seal["faces"]),
        "| file size | STEP %d bytes |" % seal["step_bytes"],
        "",
    ]
    with open(os.path.join(out_dir, "README.md"), "w", encoding="utf-8") as handle:
        handle.write("\n".join(lines))
    print()  # FreeCAD's progress output does not end its line
    for fact in facts:
        bb = _mm(fact["bbox"])
        print("%-5s area %.3f mm^2 (STL %.3f), %d triangles at %g mm, bbox "
              "(%.3f, %.3f, %.3f)..(%.3f, %.3f, %.3f), STL %d bytes"
              % (fact["name"], fact["area"], fact["mesh_area"], fact["triangles"],
                 fact["deflection"], bb[0], bb[1], bb[2], bb[3], bb[4], bb[5],
                 fact["stl_bytes"]))
    print("wrote %s" % out_dir)
    return 0


# freecadcmd runs this file with __name__ set to the file's stem, not
# "__main__", and exits 0 after an uncaught exception: so turn failures into
# an exit status here.
if __name__ in ("__main__", "make_samples"):
    try:
        _status = main(sys.argv)
    except Exception:  # noqa: BLE001 - any failure becomes exit status 1
        traceback.print_exc()
        sys.stdout.flush()
        sys.exit(1)
    if _status:
        sys.exit(_status)

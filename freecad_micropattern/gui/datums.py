"""Pattern points as datum points with datum lines along their normals.

Inside the active PartDesign Body the points become ``PartDesign::Point``
and the normals ``PartDesign::Line`` (unattached, placed in the Body's own
coordinates, lines of the glyph length); without an active Body they
become ``Part::Vertex`` and ``Part::Line`` objects in a group.  Thousands
of datums make a document slow, so the command asks before making more
than the ``DatumLimit`` preference (500 by default).  The pattern remembers what it made
(``DatumNames``, ``DatumsDigest``); when it recomputes to other points its ``DatumsStale``
turns true with a warning, and the view shows "(stale)" after the datums' group's label.
"""

import FreeCAD

from ..cad import feature
from ..cad.feature_properties import quantity_value
from ..engine.errors import MicroPatternError


def datum_length(obj):
    """Length (mm) of the datum lines: the view's glyph length, else 1.5 × pitch."""
    vp = getattr(getattr(obj, "ViewObject", None), "Proxy", None)
    if vp is not None and hasattr(vp, "glyph_length"):
        return float(vp.glyph_length())
    return 1.5 * (quantity_value(obj.PitchUsed) or 1.0)


def create_datums(obj, body=None, length=None):
    """Create the datums of a MicroPattern feature; returns the new objects.

    body: a ``PartDesign::Body`` to put PartDesign datums in, or None for
    Part objects in a new group.  The caller opens the transaction.
    """
    if not feature.is_pattern(obj):
        raise MicroPatternError("%s is not a MicroPattern feature" % obj.Label)
    if obj.Count == 0:
        raise MicroPatternError("%s has no points (%s)" % (obj.Label, obj.Status))
    doc = obj.Document
    points, normals, _ = obj.Proxy.arrays(obj)
    length = float(length if length is not None else datum_length(obj))
    z = FreeCAD.Vector(0, 0, 1)
    made = []
    if body is not None:
        to_body = body.getGlobalPlacement().inverse()
        for i, (p, n) in enumerate(zip(points.tolist(), normals.tolist())):
            place = to_body.multiply(FreeCAD.Placement(FreeCAD.Vector(*p),
                                                       FreeCAD.Rotation(z, FreeCAD.Vector(*n))))
            point = body.newObject("PartDesign::Point", "MicroPatternPoint")
            point.Placement = place
            point.Label = "%s point %d" % (obj.Label, i + 1)
            line = body.newObject("PartDesign::Line", "MicroPatternNormal")
            line.Placement = place
            if "ResizeMode" in line.PropertiesList:
                line.ResizeMode = "Manual"
                line.Length = length
            line.Label = "%s normal %d" % (obj.Label, i + 1)
            made += [point, line]
    else:
        group = doc.addObject("App::DocumentObjectGroup", "MicroPatternDatums")
        group.Label = "%s datums" % obj.Label
        members = []
        for i, (p, n) in enumerate(zip(points.tolist(), normals.tolist())):
            vertex = doc.addObject("Part::Vertex", "MicroPatternPoint")
            vertex.X, vertex.Y, vertex.Z = p
            vertex.Label = "%s point %d" % (obj.Label, i + 1)
            line = doc.addObject("Part::Line", "MicroPatternNormal")
            line.X1, line.Y1, line.Z1 = p
            line.X2, line.Y2, line.Z2 = (p[k] + length * n[k] for k in range(3))
            line.Label = "%s normal %d" % (obj.Label, i + 1)
            members += [vertex, line]
        group.addObjects(members)
        made = [group] + members
    obj.DatumNames = [o.Name for o in made]
    obj.DatumsDigest = feature.points_digest(points)
    obj.DatumsStale = False
    doc.recompute()
    return made

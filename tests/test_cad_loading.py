"""Loading STEP, IGES, BREP and FCStd files, and the errors for bad files."""

import os

import pytest

from cad_support import HERE, MAKE, FreeCAD, MeshPart, Part, data  # noqa: E402,F401
from freecad_micropattern.cad import describe_file, load_cad, read_shape  # noqa: E402
from freecad_micropattern.engine import MicroPatternError  # noqa: E402





@pytest.mark.parametrize("name", ["tray.step", "tray.iges", "tray.brep"])
def test_single_shape_files_read_every_face(data, name):
    model = load_cad(os.path.join(data, name))
    assert model.kind == {"step": "STEP", "iges": "IGES", "brep": "BREP"}[name.split(".")[1]]
    assert len(model.objects) == 1 and model.objects[0].name == ""
    ref = MAKE.tray_solid()
    faces = model.objects[0].faces
    assert len(faces) == 10
    # Same faces, same order as the solid that was written.
    assert [round(f.Area, 6) for f in faces] == [round(f.Area, 6) for f in ref.Faces]


@pytest.mark.parametrize("name", ["tray.step", "tray.iges", "tray.brep"])
def test_face_orientation_survives_the_file(data, name):
    """normalAt of every face read back points out of the solid that was written."""
    ref = MAKE.tray_solid()
    for f in load_cad(os.path.join(data, name)).objects[0].faces:
        u0, u1, v0, v1 = f.ParameterRange
        u, v = (u0 + u1) / 2, (v0 + v1) / 2
        p, n = f.valueAt(u, v), f.normalAt(u, v)
        assert not ref.isInside(p + n * 0.01, 1e-7, True)
        assert ref.isInside(p - n * 0.01, 1e-7, True)


def test_stp_and_igs_extensions_and_case(data, tmp_path):
    import shutil

    for src, dst in (("tray.step", "PART.STP"), ("tray.iges", "part.IGS"),
                     ("tray.brep", "part.brp")):
        shutil.copy(os.path.join(data, src), tmp_path / dst)
        assert len(load_cad(str(tmp_path / dst)).objects[0].faces) == 10


def test_fcstd_objects_labels_and_global_placement(data):
    model = load_cad(os.path.join(data, "parts.FCStd"))
    assert model.kind == "FCStd"
    by_name = {o.name: o for o in model.objects}
    # the App::Part container is not repeated
    assert set(by_name) == {"Box", "Fillet", "Cylinder"}
    assert by_name["Fillet"].label == "Tray" and by_name["Cylinder"].label == "Pin"
    assert by_name["Box"].final is False                     # used by the Fillet
    assert by_name["Fillet"].final and by_name["Cylinder"].final
    bb = by_name["Cylinder"].shape.BoundBox                  # inside Holder, placed at y = 50
    assert abs(bb.YMin - 45) < 1e-9 and abs(bb.YMax - 55) < 1e-9
    assert FreeCAD.listDocuments() == {}                     # closed again
    # The shapes stay usable after the document is closed.
    assert abs(by_name["Fillet"].shape.Faces[7].Area - (41.3 - 6.6) * (29.7 - 6.6)) < 1e-6


def test_links_in_moved_containers_are_patterned_where_they_are_shown(tmp_path):
    """An App::Link inside an App::Part (how an assembly holds its parts: FreeCAD 1.0's
    Assembly, Assembly4) and one in a nested App::Part, both moved by odd angles: the command
    line on the saved document and the feature put the points on the faces where FreeCAD
    shows them (``Part.getShape`` from the outermost container), not at the container's
    origin; so do the App::Part's own objects."""
    import numpy as np

    from cli_support import ok, run_cli
    from freecad_micropattern.cad.face_links import resolve_faces

    path = str(tmp_path / "assembly.FCStd")
    doc = FreeCAD.newDocument("LinkAssembly")
    try:
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = 10.0, 6.0, 3.0
        box.Placement.Base = FreeCAD.Vector(-40.0, -40.0, 0.0)
        outer = doc.addObject("App::Part", "Assembly")
        outer.Placement = FreeCAD.Placement(FreeCAD.Vector(30.0, 0.0, 2.0),
                                            FreeCAD.Rotation(FreeCAD.Vector(1, 2, 3), 37.3))
        inner = doc.addObject("App::Part", "SubAssembly")
        inner.Placement = FreeCAD.Placement(FreeCAD.Vector(0.0, -15.0, 0.0),
                                            FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), 23.9))
        outer.addObject(inner)
        link = doc.addObject("App::Link", "Link")
        link.setLink(box)
        link.LinkPlacement = FreeCAD.Placement(FreeCAD.Vector(0.0, 10.0, 0.0),
                                               FreeCAD.Rotation(FreeCAD.Vector(0, 1, 0), 11.0))
        outer.addObject(link)
        deep = doc.addObject("App::Link", "DeepLink")
        deep.setLink(box)
        inner.addObject(deep)
        own = doc.addObject("Part::Cylinder", "Pin")
        inner.addObject(own)
        doc.recompute()
        shown = {"Link.Face6": Part.getShape(outer, "Link.Face6", needSubElement=True),
                 "DeepLink.Face6": Part.getShape(outer, "SubAssembly.DeepLink.Face6",
                                                 needSubElement=True),
                 "Pin.Face1": Part.getShape(outer, "SubAssembly.Pin.Face1",
                                            needSubElement=True)}
        # not where the linked box itself is: the test would prove nothing
        assert shown["Link.Face6"].distToShape(box.Shape.Faces[5])[0] > 10.0
        for spec, face in shown.items():
            name, sub = spec.split(".")
            (_, resolved), = resolve_faces([(doc.getObject(name), (sub,))])
            assert abs(resolved.Area - face.Area) < 1e-9 * face.Area
            assert resolved.CenterOfMass.distanceToPoint(face.CenterOfMass) < 1e-9, spec
        doc.saveAs(path)
    finally:
        FreeCAD.closeDocument(doc.Name)
    for spec, face in shown.items():
        csv = tmp_path / ("%s.csv" % spec.replace(".", "_"))
        ok(run_cli("pattern", path, "--faces", spec, "--pitch", "1", "--out", csv, "--quiet"))
        rows = np.loadtxt(str(csv), delimiter=",", skiprows=1, ndmin=2)
        assert len(rows) > 20, spec
        far = max(face.distToShape(Part.Vertex(FreeCAD.Vector(*p)))[0] for p in rows[::7, 5:8])
        assert far < 1e-6, (spec, far)


def test_fcstd_already_open_document_is_left_open(data):
    path = os.path.join(data, "parts.FCStd")
    doc = FreeCAD.openDocument(path, hidden=True)
    try:
        load_cad(path)
        assert doc.Name in FreeCAD.listDocuments()
    finally:
        FreeCAD.closeDocument(doc.Name)


@pytest.mark.parametrize("name, words", [
    ("missing.step", ["missing.step", "file not found"]),
    ("empty.step", ["empty.step", "empty"]),
    ("not_a_step.step", ["not_a_step.step", "is not a readable STEP file", "export"]),
    ("points.step", ["points.step", "holds no faces", "2 vertices"]),
    ("not_a_doc.FCStd", ["not_a_doc.FCStd", "is not a readable FCStd file"]),
])
def test_bad_files_say_what_is_wrong(data, name, words):
    with pytest.raises(MicroPatternError) as err:
        load_cad(os.path.join(data, name))
    for w in words:
        assert w in str(err.value)


def test_step_content_renamed_iges_and_junk_inside_valid_header(data, tmp_path):
    import shutil

    shutil.copy(os.path.join(data, "tray.step"), tmp_path / "wrong.iges")
    with pytest.raises(MicroPatternError, match="is not a readable IGES file"):
        load_cad(str(tmp_path / "wrong.iges"))
    bad = tmp_path / "broken.step"
    bad.write_text("ISO-10303-21;\nHEADER;\nthis is garbage\n")
    with pytest.raises(MicroPatternError, match="broken.step: is not a readable STEP file"):
        read_shape(str(bad))


def test_unknown_extension_and_mesh_file(tmp_path):
    p = tmp_path / "part.dwg"
    p.write_text("x")
    with pytest.raises(MicroPatternError, match="unknown file type '.dwg'.*STEP"):
        load_cad(str(p))
    with pytest.raises(MicroPatternError, match="is a mesh file"):
        load_cad(os.path.join(HERE, "data", "thesis_appendix_a.stl"))
    folder = tmp_path / "dir.step"
    folder.mkdir()
    with pytest.raises(MicroPatternError, match="is a directory"):
        load_cad(str(folder))


def test_describe_cad_file(data):
    info = describe_file(os.path.join(data, "tray.step"))
    assert info["kind"] == "STEP" and info["n_faces"] == 10
    top, fillets = MAKE.tray_face_numbers(MAKE.tray_solid())
    faces = {f["index"]: f for f in info["faces"]}
    assert faces[top]["surface"] == "Plane" and faces[top]["name"] == "Face%d" % top
    assert all(faces[k]["surface"] == "Cylinder" for k in fillets)
    assert abs(faces[top]["area_mm2"] - (41.3 - 6.6) * (29.7 - 6.6)) < 1e-6
    assert (faces[top]["bbox"][2] == pytest.approx(10.0)
            and faces[top]["bbox"][5] == pytest.approx(10.0))
    assert info["bbox"] == pytest.approx([0, 0, 0, 41.3, 29.7, 10], abs=1e-6)
    import json

    json.dumps(info)


def test_describe_gives_tight_boxes(tmp_path):
    """info's boxes are the geometry's, not OpenCASCADE's quick ones (control points and
    tolerances: ±21.65 for this Ø40 cylinder with a fillet, a torus 1 mm too big a side)."""
    cyl = Part.makeCylinder(20.0, 30.0)
    cyl = cyl.makeFillet(3.0, [e for e in cyl.Edges if abs(e.BoundBox.ZMin - 30.0) < 1e-9])
    torus = Part.makeTorus(10.0, 2.0)
    torus.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(1, 2, 3), 37.3)
    torus.translate(FreeCAD.Vector(100.0, 0.0, 0.0))
    assert cyl.BoundBox.XMax > 21.0                 # the quick box, which info must not give
    for shape, name in ((cyl, "cyl.step"), (torus, "torus.step")):
        path = str(tmp_path / name)
        shape.exportStep(path)
        info = describe_file(path)
        if name == "cyl.step":
            assert info["bbox"] == pytest.approx([-20, -20, 0, 20, 20, 30], abs=1e-6)
        else:
            # the extremes of the tube, sampled finely, touch the box on every side
            face = torus.Faces[0]
            u0, u1, v0, v1 = face.ParameterRange
            import numpy as np
            pts = np.array([tuple(face.valueAt(u, v)) for u in np.linspace(u0, u1, 400)
                            for v in np.linspace(v0, v1, 400)])
            lo, hi = np.array(info["bbox"][:3]), np.array(info["bbox"][3:])
            assert np.all(pts.min(axis=0) >= lo - 1e-6) and np.all(pts.max(axis=0) <= hi + 1e-6)
            assert np.all(pts.min(axis=0) - lo < 1e-3) and np.all(hi - pts.max(axis=0) < 1e-3)
        whole = info["bbox"]
        for f in info["faces"]:
            assert all(f["bbox"][i] >= whole[i] - 1e-9 for i in range(3))
            assert all(f["bbox"][i] <= whole[i] + 1e-9 for i in range(3, 6))


def test_describe_fcstd_and_mesh(data):
    info = describe_file(os.path.join(data, "parts.FCStd"))
    names = [f["name"] for f in info["faces"]]
    assert "Fillet.Face8" in names and "Cylinder.Face1" in names
    assert {o["name"]: o["final"] for o in info["objects"]} == {"Box": False, "Fillet": True,
                                                                "Cylinder": True}
    mesh = describe_file(os.path.join(HERE, "data", "thesis_appendix_a.stl"))
    assert mesh["kind"] == "mesh" and mesh["triangles"] > 0 and mesh["vertices"] > 0
    assert mesh["area_mm2"] > 0 and len(mesh["bbox"]) == 6

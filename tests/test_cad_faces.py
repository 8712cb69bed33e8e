"""Face selection specs."""

import os

import pytest

from cad_support import HERE, MAKE, FreeCAD, MeshPart, Part, data  # noqa: E402,F401
from freecad_micropattern.cad import load_cad, select_faces  # noqa: E402
from freecad_micropattern.engine import MicroPatternError  # noqa: E402





@pytest.fixture(scope="module")
def step(data):
    return load_cad(os.path.join(data, "tray.step"))


@pytest.fixture(scope="module")
def doc(data):
    return load_cad(os.path.join(data, "parts.FCStd"))


def labels(source, spec):
    return [label for label, _ in select_faces(source, spec)]


@pytest.mark.parametrize("spec, expected", [
    ("all", ["Face%d" % i for i in range(1, 11)]),
    ("Face3,Face7", ["Face3", "Face7"]),
    ("Face7,Face3", ["Face3", "Face7"]),              # stable order, whatever the spec's
    ("face3, FACE7 ", ["Face3", "Face7"]),
    ("Face2-Face5", ["Face2", "Face3", "Face4", "Face5"]),
    ("2-5", ["Face2", "Face3", "Face4", "Face5"]),
    ("5-2", ["Face2", "Face3", "Face4", "Face5"]),
    ("1,3,5-7", ["Face1", "Face3", "Face5", "Face6", "Face7"]),
    ("3,3,Face3", ["Face3"]),
    (["Face1", "2-3"], ["Face1", "Face2", "Face3"]),
    (None, ["Face%d" % i for i in range(1, 11)]),
])
def test_specs_on_a_step_file(step, spec, expected):
    assert labels(step, spec) == expected


def test_faces_are_the_shape_faces(step):
    faces = step.objects[0].faces
    for label, face in select_faces(step, "1,8"):
        assert face.isSame(faces[int(label[4:]) - 1])


@pytest.mark.parametrize("spec, words", [
    ("Fce3", ["'Fce3'", "10 faces", "Face2-Face5", "1,3,5-7"]),
    ("Face99", ["Face99", "no such face", "10 faces (Face1 to Face10)"]),
    ("0", ["no such face", "10 faces"]),
    ("3-11", ["Face11", "no such face"]),
    ("Face1-Face999999999", ["Face999999999", "no such face"]),    # not a billion-entry list
    ("Face1,Face999999999", ["Face999999999", "no such face"]),
    ("", ["no faces selected"]),
    ("Tray.Face1", ["'Tray.Face1'", "10 faces"]),
])
def test_spec_errors_on_a_step_file(step, spec, words):
    with pytest.raises(MicroPatternError) as err:
        select_faces(step, spec)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("spec, expected", [
    ("Fillet.Face8", ["Fillet.Face8"]),
    ("Tray.Face8", ["Fillet.Face8"]),                  # by label
    ("Pin", ["Cylinder.Face1", "Cylinder.Face2", "Cylinder.Face3"]),
    ("Cylinder.1", ["Cylinder.Face1"]),
    ("Tray.Face2-Face4", ["Fillet.Face2", "Fillet.Face3", "Fillet.Face4"]),
    ("Pin.Face1,Tray.3", ["Fillet.Face3", "Cylinder.Face1"]),
    ("Box.Face6", ["Box.Face6"]),                      # a consumed object, asked for by name
])
def test_specs_in_a_document(doc, spec, expected):
    assert labels(doc, spec) == expected


def test_all_in_a_document_skips_consumed_objects(doc):
    got = labels(doc, "all")
    assert got == (["Fillet.Face%d" % i for i in range(1, 11)]
                   + ["Cylinder.Face%d" % i for i in (1, 2, 3)])


@pytest.mark.parametrize("spec, words", [
    ("Face3", ["ambiguous", "Fillet (label Tray): 10 faces", "Object.Face3"]),
    ("Nope.Face1", ["'Nope'", "Cylinder (label Pin): 3 faces"]),
    ("Tray.Face11", ["no such face", "object Fillet has 10 faces"]),
    ("Tray.Fce1", ["'Tray.Fce1'", "Object.Face3"]),
    ("Nothing", ["'Nothing'", "Object.Face3"]),
])
def test_spec_errors_in_a_document(doc, spec, words):
    with pytest.raises(MicroPatternError) as err:
        select_faces(doc, spec)
    for w in words:
        assert w in str(err.value)


def test_plain_shape_source():
    solid = Part.makeCylinder(2, 3)
    got = select_faces(solid, "1")
    assert got[0][0] == "Face1" and got[0][1].isSame(solid.Faces[0])

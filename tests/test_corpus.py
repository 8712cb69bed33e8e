"""The repository's corpus (tests/data/corpus.py) through the product, at a coarse pitch.

Every face alone and every face with its neighbours is patterned from the part's STEP
file; every solid gets spherical dimples on its largest curved face from the product's
own pattern.  Asserted: no error, every point on its exact face (1e-6 mm), no face of a
selection left without points where some fit, and every texture a valid single solid
whose volume check passed.  The rows run along x here (one direction instead of the
default's five or six candidates) to keep this about a minute; ``make bench`` (section
``corpus``) runs the default at about 3 000 points a selection and tabulates the spacing
targets.
"""

import numpy as np
import pytest

import corpus_runs as C
from corpus import PARTS, build

#: Points per selection here (coarse: the properties, not the figures, are tested).
POINTS = 40
KNOWN_TEXTURE_PROBLEMS = {}


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    return {name: path for name, path, _ in build(str(folder))}


def test_the_corpus_has_the_parts_the_issue_asks_for():
    assert len(PARTS) >= 30
    for word in ("fillet", "chamfer", "shell", "hole", "slot", "torus", "cone", "loft", "sweep",
                 "draft", "bent", "B-spline", "mm part", "2 m", "turned", "void"):
        assert any(word.lower() in text.lower() for text, _ in PARTS.values()), word


@pytest.mark.parametrize("name", sorted(PARTS))
def test_every_selection_of_the_part_is_patterned(parts, name):
    shape = C.read(parts[name])
    sels = C.selections(shape)
    assert sels[0][0] == "single" and len(sels) >= len(shape.Faces)
    problems = []
    for kind, idx in sels:
        m = C.pattern_selection(shape, idx, POINTS, direction="x")
        if m["empty"]:              # also a selection with no point where some fit
            problems.append("%s %s: %s left empty" % (kind, m["faces"], m["empty"]))
        if not m["deviation"] <= 1e-6:
            problems.append("%s %s: a point %.3g mm off its face" % (kind, m["faces"],
                                                                   m["deviation"]))
    assert not problems, problems


@pytest.mark.parametrize("name", sorted(PARTS))
def test_the_solid_is_textured_from_its_own_pattern(parts, name):
    shape = C.read(parts[name])
    if len(shape.Solids) != 1:
        pytest.skip("%s is not one solid" % name)
    if name in KNOWN_TEXTURE_PROBLEMS:
        with pytest.raises(Exception, match=KNOWN_TEXTURE_PROBLEMS[name]):
            C.texture_part(shape, 60)
        return
    t = C.texture_part(shape, 60)
    rep = t["report"]
    assert rep["valid"] and rep["solids"] == 1 and rep["volume"]["ok"] is True, rep["volume"]
    assert rep["features"]["total"] == t["points"] > 0
    assert np.isfinite(rep["volume"]["change"]) and rep["volume"]["change"] > 0


def test_a_dimple_on_a_cone_seam_is_cut(parts):
    """The revolved profile's cone at ~1 000 dimples has one exactly on the seam (u = 0):
    the tool's own seam lay in that plane too and OpenCASCADE's cut dropped the dimple
    without a word ("982 feature faces for 983 features"); tools of revolution are turned
    about their axis now, and every dimple has its face."""
    t = C.texture_part(C.read(parts["revolved_profile"]), 1000)
    rep = t["report"]
    assert rep["features"]["seam"] > 0 and rep["features"]["boolean"] > 0
    assert rep["feature_faces"] == rep["features"]["total"] == t["points"]
    assert rep["valid"] and rep["solids"] == 1 and rep["volume"]["ok"] is True, rep["volume"]


def test_a_closed_bspline_face_is_rebuilt_whole(parts):
    """The ellipsoid's one face (a B-spline closed on itself: a seam and two poles) rebuilt
    from its wire had no area ("face 1 changed while rebuilding it", an internal error); it
    is rebuilt from its surface's whole range now, the same face."""
    import Part  # noqa: F401

    from freecad_micropattern.cad.texture import build as texture_build

    solid = C.read(parts["ellipsoid"]).Solids[0]
    face = solid.Faces[0]

    class Info:
        planar = False
        index = 0
        surface = face.Surface
    Info.face = face
    rebuilt, faces = texture_build.rebuild_on_surfaces(solid, [Info])
    assert rebuilt.isValid() and faces[0].Area == pytest.approx(face.Area, rel=1e-9)
    assert rebuilt.Volume == pytest.approx(solid.Volume, rel=1e-9)

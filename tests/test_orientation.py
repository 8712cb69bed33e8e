"""The same part in any orientation gets the same pattern (issue 13): the default settings,
a part read from STEP and turned by odd angles about odd axes; the number of points within
±0.5 % and every figure within 0.5 % (absolute) of the part as built."""

import math
import os

import pytest

import corpus_runs as C
from cad_support import FreeCAD, Part  # noqa: F401  (FreeCAD first)
from corpus import build
from freecad_micropattern.cad import pattern_faces
from freecad_micropattern.engine import Settings

HERE = os.path.dirname(os.path.abspath(__file__))
TURNS = [(10.0, (1, 0, 0)), (23.7, (0.3, 0.5, 0.8)), (61.1, (-0.7, 0.2, 0.4))]
FIGURES = ("coverage", "within5", "crowded", "holes")


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    out = {name: C.read(path) for name, path, _ in build(str(folder), ["filleted_top",
                                                                       "loft_ellipses"])}
    out["seal"] = Part.read(os.path.join(os.path.dirname(HERE), "resources", "samples",
                                         "seal.step"))
    return out


@pytest.mark.parametrize("part, faces", [
    ("seal", (1,)),              # a flat annulus: rings from its outer edge
    ("seal", (2,)),              # the other flat ring: its outer edge, not a rounding-picked one
    ("filleted_top", (0, 1, 2, 3, 4)),   # a plane with fillets meeting in mitres (sharp)
    ("loft_ellipses", (0,)),     # a B-spline loft
])
def test_a_turned_part_gets_the_same_pattern(parts, part, faces):
    shape = parts[part]
    pitch = math.sqrt(sum(shape.Faces[i].Area for i in faces) / 1500)

    def run(turn):
        s = shape.copy()
        if turn is not None:
            s.rotate(FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(*turn[1]), turn[0])
        r = pattern_faces([("Face%d" % (i + 1), s.Faces[i]) for i in faces],
                          Settings(pitch=pitch))
        return r.count, r.quality

    n0, q0 = run(None)
    assert n0 > 1000
    for turn in TURNS:
        n, q = run(turn)
        assert abs(n / n0 - 1) <= 0.005, (turn, n, n0)
        for key in FIGURES:
            assert abs(q[key] - q0[key]) <= 0.005, (turn, key, q[key], q0[key])

"""Mesh file readers: the thesis appendices, CAD dialects, transforms, bad input."""

import gzip
import math
import os
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from freecad_micropattern.engine import filebytes, stl, vrml
from freecad_micropattern.engine.errors import MeshReadError
from freecad_micropattern.engine.readers import read_mesh
from freecad_micropattern.engine.stl import read_stl
from freecad_micropattern.engine.vrml import read_vrml

DATA = os.path.join(os.path.dirname(__file__), "data")
APPENDIX_A = os.path.join(DATA, "thesis_appendix_a.stl")
APPENDIX_B = os.path.join(DATA, "thesis_appendix_b.stl")
APPENDIX_C = os.path.join(DATA, "thesis_appendix_c.wrl")


def write(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    return str(path)


def binary_stl(corners, header=b"binary", normals=None):
    """Bytes of a binary STL with the (m, 3, 3) ``corners``."""
    corners = np.asarray(corners, dtype=np.float32).reshape(-1, 3, 3)
    records = np.zeros(len(corners), dtype=stl.BINARY_FACET)
    records["vertices"] = corners
    if normals is not None:
        records["normal"] = normals
    return header.ljust(80, b" ")[:80] + struct.pack("<I", len(corners)) + records.tobytes()


def ascii_stl(corners, name="part"):
    lines = ["solid %s" % name]
    for tri in np.asarray(corners, dtype=np.float64).reshape(-1, 3, 3):
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += ["      vertex %r %r %r" % tuple(float(c) for c in v) for v in tri]
        lines += ["    endloop", "  endfacet"]
    return "\n".join(lines + ["endsolid %s" % name, ""])


def expect_error(path, *fragments, where=None, reader=read_mesh):
    """Read ``path``; the MeshReadError must name the file and hold ``fragments``."""
    with pytest.raises(MeshReadError) as info:
        reader(path)
    err = info.value
    text = str(err)
    assert os.fspath(path) in text
    assert err.path == os.fspath(path)
    for fragment in fragments:
        assert fragment in text, text
    if where is not None:
        assert err.where == where, text
    return err


def corner_set(mesh):
    return sorted(tuple(map(tuple, tri)) for tri in mesh.corners().tolist())


# -- the thesis appendices ----------------------------------------------------

def test_appendix_a_planar_stl():
    mesh = read_stl(APPENDIX_A)
    assert mesh.n_triangles == 2
    expected = [[25, 0, -10], [-25, 0, -10], [25, 0, 10],
                [25, 0, 10], [-25, 0, -10], [-25, 0, 10]]
    np.testing.assert_array_equal(mesh.vertices, np.array(expected, dtype=float))
    assert mesh.vertices.dtype == np.float64 and mesh.triangles.dtype == np.int64
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [3, 4, 5]])
    assert mesh.area() == pytest.approx(1000.0, abs=1e-9)
    np.testing.assert_allclose(mesh.facet_normals(), [[0, 1, 0], [0, 1, 0]])
    np.testing.assert_array_equal(mesh.meta["file_normals"], [[0, 1, 0], [0, 1, 0]])
    assert mesh.meta["format"] == "stl-ascii"
    assert mesh.meta["solid_names"] == ["plane1"]
    assert mesh.face_ids is None
    assert mesh.source == APPENDIX_A


def test_appendix_a_file_is_verbatim():
    text = open(APPENDIX_A).read()
    for printed in ("0.000000e+000-1.000000e+001", "-1.0000000e+001", "0.0000000e+000",
                    "\nendloop\n", "endsolid"):
        assert printed in text


def test_appendix_b_curved_stl():
    # The thesis prints the first three facets and the last one; the facets in
    # between are elided in the thesis, so the file holds these four only.
    mesh = read_mesh(APPENDIX_B)
    assert mesh.n_triangles == 4
    assert mesh.meta["solid_names"] == ["curved surf1"]
    c = mesh.corners()
    np.testing.assert_array_equal(c[0], [[50, -20, 0], [50, -20, 10], [49.69327, -19.98837, 10]])
    np.testing.assert_array_equal(c[2, 1], [49.69327, -19.98837, 10])
    np.testing.assert_array_equal(c[3], [[3.520512e-01, 2.051629e-01, 0.0],
                                         [0.0, 0.0, 10.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(mesh.meta["file_normals"][3], [5.087036e-01, -8.609417e-01, 0])
    np.testing.assert_array_equal(mesh.meta["file_normals"][0], [-3.700537e-02, -9.993151e-01, 0])
    # the first three are strips of the cylinder wall, 10 mm high
    np.testing.assert_allclose(mesh.triangle_areas()[:2], 0.5 * 10 * math.hypot(
        50 - 49.69327, -20 + 19.98837), rtol=1e-12)


def test_appendix_c_planar_vrml1():
    mesh = read_vrml(APPENDIX_C)
    assert mesh.n_triangles == 2
    assert mesh.n_vertices == 4
    np.testing.assert_array_equal(mesh.vertices, [[-25, 0, -10], [-25, 0, 10],
                                                  [25, 0, -10], [25, 0, 10]])
    np.testing.assert_array_equal(mesh.triangles, [[2, 0, 3], [3, 0, 1]])
    assert mesh.area() == pytest.approx(1000.0)
    np.testing.assert_array_equal(mesh.face_ids, [0, 0])
    assert mesh.meta["format"] == "vrml1"
    assert mesh.meta["skipped_nodes"] == {"MaterialBinding": 1, "Material": 1}
    # the same plane as appendix A, triangle for triangle
    assert corner_set(mesh) == corner_set(read_stl(APPENDIX_A))


def test_appendix_c_file_is_verbatim():
    text = open(APPENDIX_C).read()
    assert text.startswith("#VRML V1.0 ascii\n")
    assert "25.000000\n0.000000-10.000000" in text
    assert "0.7921570.819608 0.933333" in text


# -- STL dialects ----------------------------------------------------------------

def test_binary_stl_starting_with_solid_is_binary(tmp_path):
    corners = [[[0, 0, 0], [2, 0, 0], [0, 3, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1]]]
    path = write(tmp_path, "solidworks.stl",
                 binary_stl(corners, header=b"solid part exported by SolidWorks",
                            normals=[[0, 0, 1], [0, 0, 1]]))
    mesh = read_mesh(path)
    assert mesh.meta["format"] == "stl-binary"
    assert mesh.meta["header"] == "solid part exported by SolidWorks"
    np.testing.assert_array_equal(mesh.corners(), corners)
    np.testing.assert_array_equal(mesh.meta["file_normals"], [[0, 0, 1], [0, 0, 1]])
    assert mesh.area() == pytest.approx(3.5)


def test_ascii_crlf_upper_case_tabs_several_solids(tmp_path):
    text = ("SOLID\r\n"
            "\tFACET NORMAL 0 0 1\r\n\t\tOUTER LOOP\r\n"
            "\t\t\tVERTEX 0 0 0\r\n\t\t\tVERTEX 1E+001 0 0\r\n\t\t\tVERTEX 0 1.0E1 0\r\n"
            "ENDLOOP\r\n\tENDFACET\r\n"
            "ENDSOLID\r\n"
            "solid second One\r\n"
            "facet normal 0 0 1 outer loop vertex 0 0 5 vertex 1 0 5 vertex 0 1 5 "
            "endloop endfacet\r\n"
            "  facet normal 0 0 1\n outer loop\n vertex 0 0 6\n vertex 2 0 6\n vertex 0 2 6\n"
            " endloop\n endfacet\n"
            "endsolid second One\r\n")
    mesh = read_mesh(write(tmp_path, "mixed.stl", text))
    assert mesh.n_triangles == 3
    assert mesh.meta["solid_names"] == ["", "second One"]
    np.testing.assert_array_equal(mesh.face_ids, [0, 1, 1])
    np.testing.assert_allclose(mesh.triangle_areas(), [50, 0.5, 2])
    np.testing.assert_array_equal(mesh.corners()[0, 2], [0, 10, 0])


def test_ascii_fused_numbers(tmp_path):
    text = ("solid fused\n facet normal 0.000000e+000 0.000000e+000 1.000000e+000\n outer loop\n"
            "  vertex 1.000000e+001-2.000000e+001-3.000000e+000\n"
            "  vertex -1.0000000e+001+5.0e-0012.5e+002\n"
            "  vertex 3.520512e-0012.051629e-0010.000000e+000\n"
            " endloop\n endfacet\nendsolid\n")
    mesh = read_stl(write(tmp_path, "fused.stl", text))
    np.testing.assert_array_equal(mesh.vertices, [[10, -20, -3], [-10, 0.5, 250],
                                                  [0.3520512, 0.2051629, 0]])


def test_binary_and_ascii_of_the_same_mesh_are_identical(tmp_path):
    rng = np.random.default_rng(7)
    corners = rng.normal(scale=30.0, size=(40, 3, 3)).astype(np.float32).astype(np.float64)
    b = read_stl(write(tmp_path, "b.stl", binary_stl(corners)))
    a = read_stl(write(tmp_path, "a.stl", ascii_stl(corners)))
    assert b.meta["format"] == "stl-binary" and a.meta["format"] == "stl-ascii"
    for name in ("vertices", "triangles"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(x, y)
    assert a.face_ids is None and b.face_ids is None


def test_large_ascii_stl_is_fast(tmp_path):
    import time
    m = 60000
    corners = np.random.default_rng(1).normal(size=(m, 3, 3))
    facet = ("facet normal 0 0 0\nouter loop\nvertex %e %e %e\nvertex %e %e %e\n"
             "vertex %e %e %e\nendloop\nendfacet\n")
    text = "solid big\n" + "".join(facet % tuple(c) for c in corners.reshape(m, 9)) + "endsolid\n"
    path = write(tmp_path, "big.stl", text)
    start = time.perf_counter()
    mesh = read_stl(path)
    elapsed = time.perf_counter() - start
    assert mesh.n_triangles == m
    np.testing.assert_allclose(mesh.corners(), corners, rtol=1e-6)
    assert elapsed < 2.0     # ~10x this size still reads in a few seconds


# -- VRML ------------------------------------------------------------------------

def regular_polygon(n, radius=1.0):
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros(n)], axis=1)


VRML2_SCENE = """#VRML V2.0 utf8
# a comment { with [ brackets ] and "quotes"
WorldInfo { title "test { scene ]" info [ "x", "y" ] }
DEF T Transform {
  translation 10 20 30
  rotation 0 0 1 1.5707963267948966
  scale 2 3 4
  children [
    Shape {
      appearance Appearance { material DEF M Material { diffuseColor 0.8 0.8 0.8 } }
      geometry DEF QUAD IndexedFaceSet {
        coord DEF C Coordinate { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0 ] }
        coordIndex [ 0, 1, 2, 3, -1 ]
        solid FALSE
      }
    }
  ]
}
Transform { translation 100 0 0 children USE T }
Group { children [
  Shape { geometry IndexedFaceSet {
    coord Coordinate { point [ %s ] }
    coordIndex [ 0 1 2 3 4 ]      # the last face ends with the list, no -1
  } }
  Shape { appearance Appearance { material USE M }
          geometry IndexedFaceSet { coord USE C coordIndex [ 0 1 2 -1 ] } }
] }
ROUTE T.translation_changed TO T.set_translation
""" % ", ".join("%r %r %r" % tuple(p) for p in regular_polygon(5, 2.0).tolist())


def test_vrml2_transform_def_use_and_polygons(tmp_path):
    mesh = read_mesh(write(tmp_path, "scene.wrl", VRML2_SCENE))
    assert mesh.meta["format"] == "vrml2"
    # quad (2) + its USE instance (2) + pentagon (3) + triangle (1)
    assert mesh.n_triangles == 8
    np.testing.assert_array_equal(mesh.face_ids, [0, 0, 1, 1, 2, 2, 2, 3])
    areas = np.bincount(mesh.face_ids, weights=mesh.triangle_areas())
    pentagon = 2.5 * 2.0 ** 2 * math.sin(math.radians(72))
    np.testing.assert_allclose(areas, [6.0, 6.0, pentagon, 0.5], rtol=1e-12)

    # P' = T R S p, checked with scipy's own rotation
    unit = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    rot = Rotation.from_rotvec([0, 0, math.pi / 2]).as_matrix()
    placed = unit * [2, 3, 4] @ rot.T + [10, 20, 30]
    first = mesh.vertices[np.unique(mesh.triangles[mesh.face_ids == 0])]
    second = mesh.vertices[np.unique(mesh.triangles[mesh.face_ids == 1])]
    np.testing.assert_allclose(first, placed, atol=1e-12)
    np.testing.assert_allclose(second, placed + [100, 0, 0], atol=1e-12)
    np.testing.assert_allclose(first[2], [7, 22, 30], atol=1e-12)
    # the winding survives the transform: all normals are +Z
    np.testing.assert_allclose(mesh.facet_normals(), np.tile([0, 0, 1.0], (8, 1)), atol=1e-12)


def test_vrml2_center_scale_orientation_and_nesting(tmp_path):
    text = """#VRML V2.0 utf8
Transform { rotation 1 0 0 0.5 translation 1 2 3 children [
  Transform {
    center 1 1 0  scaleOrientation 0 0 1 0.7  scale 1 2 1  rotation 0 1 1 0.3
    children Shape { geometry IndexedFaceSet {
      coord Coordinate { point [ 0 0 0  1 0 0  0 1 0 ] } coordIndex [ 0 1 2 ] } }
  } ] }
"""
    mesh = read_vrml(write(tmp_path, "nested.wrl", text))

    def rotation(axis, angle):
        axis = np.asarray(axis, float)
        return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()

    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    c = np.array([1, 1, 0.0])
    so = rotation([0, 0, 1], 0.7)
    inner = (((p - c) @ so) * [1, 2, 1]) @ so.T @ rotation([0, 1, 1], 0.3).T + c
    outer = inner @ rotation([1, 0, 0], 0.5).T + [1, 2, 3]
    np.testing.assert_allclose(mesh.corners()[0], outer, atol=1e-12)


def test_vrml2_mirror_and_ccw_false_keep_outward_winding(tmp_path):
    shape = ("Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0, 1 0 0, 0 1 0] } "
             "coordIndex [0 1 2 -1] %s } }")
    text = ("#VRML V2.0 utf8\nTransform { scale -1 1 1 children [ %s ] }\n%s\n"
            % (shape % "", shape % "ccw FALSE"))
    mesh = read_vrml(write(tmp_path, "mirror.wrl", text))
    np.testing.assert_allclose(mesh.facet_normals(), [[0, 0, 1], [0, 0, -1]])
    assert mesh.vertices[:, 0].min() == -1


def test_vrml1_transforms_accumulate_and_separators_restore(tmp_path):
    text = """#VRML V1.0 ascii
Separator {
  Coordinate3 { point [ 0 0 0, 1 0 0, 0 1 0 ] }
  Translation { translation 10 0 0 }
  Separator {
    Rotation { rotation 0 0 1 1.5707963267948966 }
    Scale { scaleFactor 2 2 2 }
    IndexedFaceSet { coordIndex [ 0, 1, 2, -1 ] }
  }
  IndexedFaceSet { coordIndex [ 0, 1, 2, -1 ] }
  MatrixTransform { matrix 1 0 0 0  0 1 0 0  0 0 1 0  5 6 7 1 }
  Transform { translation 0 0 1 scaleFactor 3 3 3 }
  DEF FACE IndexedFaceSet { coordIndex [ 0, 1, 2, -1 ] }
  TransformSeparator { Translation { translation 0 0 100 } }
  USE FACE
}
"""
    mesh = read_mesh(write(tmp_path, "v1.wrl", text))
    c = mesh.corners()
    assert mesh.n_triangles == 4
    np.testing.assert_allclose(c[0], [[10, 0, 0], [10, 2, 0], [8, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(c[1], [[10, 0, 0], [11, 0, 0], [10, 1, 0]])
    np.testing.assert_allclose(c[2], [[15, 6, 8], [18, 6, 8], [15, 9, 8]])
    np.testing.assert_allclose(c[3], c[2])
    np.testing.assert_array_equal(mesh.face_ids, [0, 1, 2, 3])


def test_vrml_switch_lod_comments_commas_and_gzip(tmp_path):
    text = """#VRML V2.0 utf8
Switch { whichChoice 1 choice [
  Shape { geometry IndexedFaceSet {
    coord Coordinate { point [0 0 0,9 0 0,0 9 0] } coordIndex [0,1,2] } }
  LOD { level [
    Shape { geometry IndexedFaceSet { coord Coordinate { point [0,0,0, 1,0,0, 1,1,0, 0,1,0,] }
            coordIndex [0,1,2,3,-1, 0 1 -1, -1] } } # a degenerate face and an empty one
    Shape { geometry Box { } }
  ] }
] }
Switch { choice Shape { geometry IndexedFaceSet {
  coord Coordinate { point [0 0 0,9 0 0,0 9 0] } coordIndex [0,1,2] } } }
"""
    mesh = read_mesh(write(tmp_path, "switch.wrl", text))
    assert mesh.n_triangles == 2
    assert mesh.area() == pytest.approx(1.0)
    packed = read_mesh(write(tmp_path, "switch.wrz", gzip.compress(text.encode())))
    np.testing.assert_array_equal(packed.vertices, mesh.vertices)


def test_vrml_def_inside_skipped_node_can_be_used(tmp_path):
    text = """#VRML V2.0 utf8
Shape { geometry IndexedLineSet {
  coord DEF P Coordinate { point [0 0 0, 4 0 0, 0 4 0] } coordIndex [0 1] } }
Shape { geometry IndexedFaceSet { coord USE P coordIndex [0 1 2] } }
"""
    mesh = read_vrml(write(tmp_path, "lines.wrl", text))
    assert mesh.area() == pytest.approx(8.0)
    assert mesh.meta["skipped_nodes"] == {"IndexedLineSet": 1}


def test_read_mesh_sniffs_content_not_extension(tmp_path):
    assert read_mesh(write(tmp_path, "plane.txt", open(APPENDIX_C, "rb").read())).n_triangles == 2
    assert read_mesh(write(tmp_path, "plane.dat", open(APPENDIX_A, "rb").read())).n_triangles == 2
    corners = [[[0, 0, 0], [1, 0, 0], [0, 1, 0]]]
    assert read_mesh(write(tmp_path, "part.bin", binary_stl(corners))).n_triangles == 1


# -- bad input ---------------------------------------------------------------------

def test_empty_files(tmp_path):
    for name in ("empty.stl", "empty.wrl", "empty"):
        expect_error(write(tmp_path, name, b""), "file is empty")
    expect_error(write(tmp_path, "e.stl", b""), "empty", reader=read_stl)
    expect_error(write(tmp_path, "e.wrl", b""), "empty", reader=read_vrml)


def test_truncated_binary_gives_count_and_size(tmp_path):
    data = binary_stl(np.zeros((3, 3, 3)))
    err = expect_error(write(tmp_path, "cut.stl", data[:-20]), "triangle count",
                       "3 triangles", "234 bytes", "214 bytes", "truncated", where="byte 80")
    assert err.problem.count("bytes") >= 2
    expect_error(write(tmp_path, "long.stl", data + b"\0" * 7), "3 triangles", "241 bytes",
                 where="byte 80")


def test_binary_header_claiming_billions_is_rejected_at_once(tmp_path):
    data = b"x" * 80 + struct.pack("<I", 4000000000) + b"\0" * 16
    expect_error(write(tmp_path, "huge.stl", data), "4000000000 triangles", "100 bytes",
                 where="byte 80")


def test_binary_no_triangles_and_nan(tmp_path):
    expect_error(write(tmp_path, "zero.stl", binary_stl(np.zeros((0, 3, 3)))), "no triangles")
    corners = np.zeros((3, 3, 3))
    corners[2, 1, 0] = np.inf
    expect_error(write(tmp_path, "inf.stl", binary_stl(corners)),
                 "triangle 3 of 3", "NaN or infinite", where="byte %d" % (84 + 100 + 12))


@pytest.mark.parametrize("fmt", ["ascii", "binary", "vrml"])
def test_coordinates_near_the_float_limit_are_refused(tmp_path, fmt):
    """1e308 is finite but its square is not: every distance later would overflow (issue 14)."""
    big = 3e38 if fmt == "binary" else 1e308          # binary STL holds float32
    corners = np.array([[[0.0, 0, 0], [big, 0, 0], [0, big, 0]]])
    if fmt == "binary":
        path = write(tmp_path, "huge.stl", binary_stl(corners))
    elif fmt == "ascii":
        facets = "".join("vertex %r %r %r\n" % tuple(map(float, c)) for c in corners[0])
        path = write(tmp_path, "huge.stl", "solid h\nfacet normal 0 0 1\nouter loop\n%s"
                     "endloop\nendfacet\nendsolid h\n" % facets)
    else:
        pts = ", ".join("%r %r %r" % tuple(map(float, c)) for c in corners[0])
        path = write(tmp_path, "huge.wrl", "#VRML V2.0 utf8\nShape { geometry IndexedFaceSet {"
                     " coord Coordinate { point [ %s ] } coordIndex [ 0 1 2 -1 ] } }\n" % pts)
    expect_error(path, "coordinates reach %.3g mm" % big, "not in millimetres")


def test_ascii_nan_inf_name_triangle_and_line(tmp_path):
    text = open(APPENDIX_A).read()
    expect_error(write(tmp_path, "nan.stl", text.replace("0.0000000e+000 1.000000e+001", "nan 10")),
                 "triangle 1", "NaN or infinite", "'nan'", where="line 6")
    expect_error(write(tmp_path, "inf.stl", text.replace(
        "-2.500000e+001 0.000000e+000 1.000000e+001", "-2.5e+001 0.0e+000 1e999")),
        "triangle 2", "'1e999'", where="line 13")
    fused = text.replace("0.0000000e+000 1.000000e+001", "0.0e+000-1.0e+999")
    expect_error(write(tmp_path, "fusedinf.stl", fused), "triangle 1", where="line 6")


@pytest.mark.parametrize("old, new, fragment, line", [
    ("endloop\n    endfacet\n    facet", "vertex 1 2 3\nendloop\n    endfacet\n    facet",
     "more than 3 vertices", 7),
    ("            vertex 2.500000e+001 0.0000000e+000 1.000000e+001\n", "",
     "only 2 vertices", 6),
    ("0.0000000e+000 1.000000e+001", "abc 1.0", "expected a number, found 'abc'", 6),
    ("outer loop", "outer \xfe\xffloop", "expected 'loop'", 3),
    ("endsolid", "", "ends before the 'endsolid'", 17),
    ("endsolid", "endsolid\ntrailing garbage", "unexpected text after 'endsolid'", 17),
    ("    facet normal 0.000000e+000 1.000000e+000 0.000000e+000\n        outer loop\n"
     "            vertex 2.500000e+001 0.000000e+000 1.000000e+001",
     "solid again\n    facet normal 0 1 0\n        outer loop\n            vertex 25 0 10",
     "'solid' inside the solid", 9),
    ("endfacet\nendsolid", "endsolid", "facet is incomplete", 15),
])
def test_ascii_structure_errors_say_where(tmp_path, old, new, fragment, line):
    text = open(APPENDIX_A, encoding="latin-1").read()
    assert old in text
    bad = text.replace(old, new, 1) if old != "endsolid" else text.replace(old, new)
    expect_error(write(tmp_path, "bad.stl", bad.encode("latin-1")), fragment,
                 where="line %d" % line)


def test_ascii_without_facets_has_no_triangles(tmp_path):
    expect_error(write(tmp_path, "nothing.stl", "solid nothing\nendsolid nothing\n"),
                 "no triangles")


def test_vrml_index_out_of_range_names_index_points_and_line(tmp_path):
    text = open(APPENDIX_C).read().replace("3, 0, 1, -1", "3, 0, 7, -1")
    expect_error(write(tmp_path, "oob.wrl", text), "coordIndex 7", "4 points", where="line 34")
    v2 = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet {\n coord Coordinate { point [0 0 0]"
          " }\n coordIndex [\n0 0 0 -1\n0 0 12 -1 ] } }\n")
    expect_error(write(tmp_path, "oob2.wrl", v2), "coordIndex 12", "1 points", where="line 6")
    v1 = "#VRML V1.0 ascii\nSeparator { IndexedFaceSet { coordIndex [ 0, 1, 2, -1 ] } }\n"
    expect_error(write(tmp_path, "nocoord.wrl", v1), "coordIndex", "no coordinates",
                 where="line 2")
    neg = open(APPENDIX_C).read().replace("3, 0, 1, -1", "3, 0, -2, -1")
    expect_error(write(tmp_path, "neg.wrl", neg), "coordIndex -2 is invalid", where="line 34")


def test_vrml_nan_point_says_line(tmp_path):
    text = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [\n"
            "0 0 0,\n1 0 0,\nnan 1 0 ] } coordIndex [0 1 2] } }\n")
    expect_error(write(tmp_path, "nan.wrl", text), "point 2", "NaN or infinite", where="line 5")
    text = text.replace("nan 1 0", "1e999 1 0").replace("0 0 0,", "0 0-0,")  # fused list
    expect_error(write(tmp_path, "inf.wrl", text), "point 2", where="line 5")
    bad = "#VRML V2.0 utf8\nTransform { translation 0 nan 0 }\n"
    expect_error(write(tmp_path, "nant.wrl", bad), "translation", "NaN", where="line 2")


@pytest.mark.parametrize("content, fragment, where", [
    ("#VRML V2.0 utf8\nShape { geometry Box { size 1 2 3 } }\n", "no triangles", None),
    ("#VRML V2.0 utf8\nShape { geometry Sphere { } }\n", "skipped unsupported nodes: Sphere", None),
    ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0] }"
     " coordIndex [0 0 -1] } }\n", "no triangles", None),
    ("Shape { geometry Box { } }\n", "not a VRML file", "line 1"),
    ("#VRML V3.0 utf8\n", "unsupported VRML version", "line 1"),
    ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord USE X } }\n", "USE X", "line 2"),
    ("#VRML V2.0 utf8\nGroup { children [\nShape {\n", "file ends inside", "line 4"),
    ("#VRML V2.0 utf8\nFoo { bar [ 1 2 }\n", "'}' does not match", "line 2"),
    ("#VRML V2.0 utf8\nWorldInfo { title \"open\n}\n", "unterminated string", "line 2"),
    ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coordIndex [ 0 1 2.5 ] } }\n",
     "integers", "line 2"),
    ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coordIndex [ 0 1 x ] } }\n",
     "expected a number in coordIndex, found 'x'", "line 2"),
    ("#VRML V2.0 utf8\n} \n", "expected a node", "line 2"),
    ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { ccw MAYBE } }\n", "TRUE or FALSE",
     "line 2"),
])
def test_vrml_errors(tmp_path, content, fragment, where):
    expect_error(write(tmp_path, "bad.wrl", content), fragment, where=where)


def test_vrml_hostile_nesting_and_instancing_are_refused(tmp_path):
    deep = "#VRML V2.0 utf8\n" + "Group { children [ " * 5000
    expect_error(write(tmp_path, "deep.wrl", deep), "nested more than", where="line 2")
    deep1 = "#VRML V1.0 ascii\n" + "Separator {\n" * 5000
    expect_error(write(tmp_path, "deep1.wrl", deep1), "nested more than")
    defs = "DEF D\n" * 5000
    expect_error(write(tmp_path, "defs.wrl", "#VRML V2.0 utf8\n" + defs), "nested more than")
    # each level USEs the previous one twice: 2**40 instances if nothing stopped it
    lines = ["#VRML V2.0 utf8",
             "DEF L0 Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0 1 0 0 "
             "0 1 0] } coordIndex [0 1 2] } }"]
    lines += ["DEF L%d Group { children [ USE L%d USE L%d ] }" % (i, i - 1, i - 1)
              for i in range(1, 41)]
    expect_error(write(tmp_path, "bomb.wrl", "\n".join(lines)), "instancing expands")
    skipped = "#VRML V2.0 utf8\n" + "Foo { " * 200000
    expect_error(write(tmp_path, "skip.wrl", skipped), "nested more than")


def test_vrml_undecodable_bytes_give_byte_offset(tmp_path):
    data = b"#VRML V2.0 utf8\nWorldInfo { title \"\xff\xfe\" }\n"
    expect_error(write(tmp_path, "latin.wrl", data), "undecodable byte 0xff", where="byte 35")
    expect_error(write(tmp_path, "nul.wrl", b"#VRML V2.0 utf8\nGroup { \x00 }\n"),
                 "unexpected character", where="line 2")
    expect_error(write(tmp_path, "bad.wrz", b"\x1f\x8b\x08\x00garbage"), "gzip")
    expect_error(write(tmp_path, "cut.wrz", gzip.compress(b"#VRML V2.0 utf8\n" * 50)[:-12]),
                 "gzip")


def test_not_a_mesh(tmp_path):
    png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR" + bytes(range(256)) * 2
    expect_error(write(tmp_path, "picture.png", png), "unknown mesh format", "STL", "VRML")
    expect_error(write(tmp_path, "picture.stl", png), "not an ASCII STL", "triangle count")
    expect_error(write(tmp_path, "notes.txt", "Dear designer,\nthis is a letter.\n"),
                 "unknown mesh format", ".stl", ".wrl")
    expect_error(write(tmp_path, "short.stl", "Dear designer"), "not an STL file")
    expect_error(write(tmp_path, "picture.wrl", png), "undecodable byte", reader=read_vrml)
    expect_error(write(tmp_path, "letter.stl", "solid but then\nnothing useful\n"),
                 "expected 'facet' or 'endsolid'", where="line 2")


def test_missing_file_directory_and_unreadable(tmp_path, monkeypatch):
    missing = str(tmp_path / "nowhere.stl")
    for reader in (read_mesh, read_stl, read_vrml):
        expect_error(missing, "file not found", reader=reader)
    expect_error(str(tmp_path), "is a directory", reader=read_mesh)
    expect_error(str(tmp_path), "is a directory", reader=read_vrml)
    path = write(tmp_path, "locked.stl", open(APPENDIX_A, "rb").read())

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(filebytes, "open", refuse, raising=False)
    expect_error(path, "cannot read the file", "Permission denied")


def test_file_too_large_is_refused_before_reading(tmp_path, monkeypatch):
    path = write(tmp_path, "large.stl", open(APPENDIX_A, "rb").read())
    monkeypatch.setattr(filebytes, "MAX_FILE_BYTES", 100)
    expect_error(path, "too large", "limit is 100 bytes")
    big = tmp_path / "sparse.stl"
    with open(big, "wb") as handle:
        handle.truncate(101)
    expect_error(str(big), "too large")


def test_unexpected_exceptions_become_internal_errors(tmp_path, monkeypatch):
    path = write(tmp_path, "a.stl", open(APPENDIX_A, "rb").read())

    def broken(tokens):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(stl, "_fast_facets", broken)
    err = expect_error(path, "internal error", "ZeroDivisionError", "boom")
    assert isinstance(err.__cause__, ZeroDivisionError)
    monkeypatch.setattr(vrml, "_rotation", broken)
    expect_error(write(tmp_path, "t.wrl", VRML2_SCENE), "internal error")


def test_path_objects_and_non_paths(tmp_path):
    from pathlib import Path
    assert read_mesh(Path(APPENDIX_A)).n_triangles == 2
    with pytest.raises(MeshReadError, match="not a file path"):
        read_mesh(12.5)

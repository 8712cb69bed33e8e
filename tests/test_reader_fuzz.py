"""Fuzzing the mesh readers: nothing but MeshReadError escapes, quickly.

Random bytes and random mutations (bit flips, truncation, insertion, deletion,
duplicated chunks, inserted keywords) of the thesis files and of a binary STL
and a VRML 2.0 scene.  A read either raises MeshReadError naming the file or
returns a finite, consistent TriMesh; either way within 2 s.
"""

import os
import struct
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from freecad_micropattern.engine import stl
from freecad_micropattern.engine.errors import MeshReadError
from freecad_micropattern.engine.readers import read_mesh
from freecad_micropattern.engine.stl import read_stl
from freecad_micropattern.engine.vrml import read_vrml

DATA = os.path.join(os.path.dirname(__file__), "data")


def _binary_seed():
    corners = np.array([[[25, 0, -10], [-25, 0, -10], [25, 0, 10]],
                        [[25, 0, 10], [-25, 0, -10], [-25, 0, 10]]], dtype=np.float32)
    records = np.zeros(2, dtype=stl.BINARY_FACET)
    records["vertices"] = corners
    records["normal"] = [0, 1, 0]
    return b"solid plane1 (binary)".ljust(80, b" ") + struct.pack("<I", 2) + records.tobytes()


VRML2 = b"""#VRML V2.0 utf8
DEF T Transform { translation 1 2 3 rotation 0 0 1 0.5 scale 2 2 2 children [
  Shape { geometry DEF F IndexedFaceSet {
    coord DEF C Coordinate { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0, 0.5 1.5 0 ] }
    coordIndex [ 0 1 2 4 3 -1 0 1 2 ] ccw TRUE } }
] }
Transform { translation 10 0 0 children [ USE T ] }
Switch { whichChoice 0 choice Shape { geometry IndexedFaceSet { coord USE C coordIndex [2 3 4] } } }
"""

SEEDS = {
    "a.stl": open(os.path.join(DATA, "thesis_appendix_a.stl"), "rb").read(),
    "b.stl": open(os.path.join(DATA, "thesis_appendix_b.stl"), "rb").read(),
    "c.wrl": open(os.path.join(DATA, "thesis_appendix_c.wrl"), "rb").read(),
    "bin.stl": _binary_seed(),
    "v2.wrl": VRML2,
}
TOKENS = [b"solid", b"endsolid", b"facet", b"normal", b"outer loop", b"vertex", b"endloop",
          b"endfacet", b"{", b"}", b"[", b"]", b"DEF X", b"USE X", b"USE T", b"-1", b"7", b"#",
          b'"', b"nan", b"1e999", b"-", b"Transform {", b"children [", b"Separator {",
          b"IndexedFaceSet { coordIndex [ 0 1 2 ] }", b"\r\n", b"\x00", b"\xff", b"0.5e-0012"]

LIMIT_SECONDS = 2.0


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def mutate(data, operations):
    data = bytearray(data)
    for kind, where, size, payload in operations:
        at = where % (len(data) + 1)
        if kind == "flip" and data:
            data[at % len(data)] ^= 1 << (size % 8)
        elif kind == "truncate":
            del data[at:]
        elif kind == "insert":
            data[at:at] = payload
        elif kind == "token":
            data[at:at] = TOKENS[size % len(TOKENS)]
        elif kind == "delete":
            del data[at:at + size]
        elif kind == "duplicate":
            data[at:at] = data[at:at + size * 4]
        elif kind == "byte" and data:
            data[at % len(data)] = payload[0]
    return bytes(data)


operation = st.tuples(st.sampled_from(["flip", "truncate", "insert", "token", "delete",
                                       "duplicate", "byte"]),
                      st.integers(0, 1 << 20), st.integers(1, 64),
                      st.binary(min_size=1, max_size=12))


def check_read(reader, path):
    """Read ``path``: a MeshReadError naming it, or a sound TriMesh, within the time limit."""
    start = time.perf_counter()
    try:
        mesh = reader(path)
    except MeshReadError as err:
        assert str(err).startswith(str(path))
        mesh = None
    elapsed = time.perf_counter() - start
    assert elapsed < LIMIT_SECONDS, "read took %.2f s" % elapsed
    if mesh is None:
        return None
    v, t = mesh.vertices, mesh.triangles
    assert v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert t.dtype == np.int64 and t.ndim == 2 and t.shape[1] == 3
    assert len(t) >= 1 and np.isfinite(v).all()
    assert t.min() >= 0 and t.max() < len(v)
    if mesh.face_ids is not None:
        assert mesh.face_ids.shape == (len(t),) and mesh.face_ids.min() >= 0
    assert np.isfinite(mesh.area())
    normals = mesh.meta.get("file_normals")
    if normals is not None:
        assert normals.shape == (len(t), 3) and np.isfinite(normals).all()
    return mesh


def read_all_ways(path):
    """Read with the dispatcher and with the reader its extension names."""
    first = check_read(read_mesh, path)
    check_read(read_stl if path.endswith(".stl") else read_vrml, path)
    return first


@pytest.mark.parametrize("name", sorted(SEEDS))
def test_seeds_read_cleanly(workdir, name):
    path = str(workdir / name)
    with open(path, "wb") as handle:
        handle.write(SEEDS[name])
    assert read_all_ways(path) is not None


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=600), ext=st.sampled_from([".stl", ".wrl", ".bin"]),
       prefix=st.sampled_from([b"", b"solid ", b"#VRML V2.0 utf8\n", b"#VRML V1.0 ascii\n"]))
def test_random_bytes(workdir, data, ext, prefix):
    path = str(workdir / ("random" + ext))
    with open(path, "wb") as handle:
        handle.write(prefix + data)
    check_read(read_mesh, path)
    check_read(read_stl if ext == ".stl" else read_vrml, path)


@settings(deadline=None, max_examples=400, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(SEEDS)), operations=st.lists(operation, min_size=1, max_size=5))
def test_mutated_files(workdir, name, operations):
    path = str(workdir / ("mutated_" + name))
    with open(path, "wb") as handle:
        handle.write(mutate(SEEDS[name], operations))
    read_all_ways(path)


@settings(deadline=None, max_examples=60)
@given(corners=st.lists(st.lists(st.floats(-1e6, 1e6, width=32), min_size=9, max_size=9),
                        min_size=1, max_size=20),
       upper=st.booleans(), crlf=st.booleans(), fuse=st.booleans())
def test_ascii_and_binary_round_trip(workdir, corners, upper, crlf, fuse):
    """Any triangles, written in binary and in an ASCII dialect, read back identical."""
    corners = np.array(corners, dtype=np.float32).astype(np.float64).reshape(-1, 3, 3)
    records = np.zeros(len(corners), dtype=stl.BINARY_FACET)
    records["vertices"] = corners
    binary = b"solid looks ascii".ljust(80) + struct.pack("<I", len(corners)) + records.tobytes()
    lines = ["solid rt"]
    for tri in corners:
        lines += ["facet normal 0 0 1", "outer loop"]
        for vertex in tri:
            numbers = ["%.16e" % x for x in vertex]   # 17 digits: exact
            # MATLAB style: no space before a negative number
            text = "".join((" " if not n.startswith("-") else "") + n for n in numbers) \
                if fuse else " " + " ".join(numbers)
            lines.append("vertex" + text)
        lines += ["endloop", "endfacet"]
    text = ("\r\n" if crlf else "\n").join(lines + ["endsolid rt", ""])
    text = text.upper() if upper else text
    paths = []
    for name, content in (("rt_bin.stl", binary), ("rt_ascii.stl", text.encode())):
        paths.append(str(workdir / name))
        with open(paths[-1], "wb") as handle:
            handle.write(content)
    b, a = (check_read(read_stl, p) for p in paths)
    assert b.meta["format"] == "stl-binary" and a.meta["format"] == "stl-ascii"
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    np.testing.assert_array_equal(b.vertices, corners.reshape(-1, 3))


@settings(deadline=None, max_examples=60)
@given(sizes=st.lists(st.integers(0, 8), min_size=1, max_size=12), terminate=st.booleans())
def test_vrml_fan_triangulation_counts(workdir, sizes, terminate):
    """A face of k corners gives k - 2 triangles (none below 3), whatever the list layout."""
    points = np.random.default_rng(len(sizes)).normal(size=(8, 3))
    faces = [" ".join(str(i) for i in range(k)) for k in sizes]
    index = " -1, ".join(faces) + (" -1" if terminate else "")
    coords = ", ".join("%r %r %r" % tuple(map(float, p)) for p in points)   # plain floats
    text = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ %s ] }"
            " coordIndex [ %s ] } }\n" % (coords, index))
    path = str(workdir / "fan.wrl")
    with open(path, "w") as handle:
        handle.write(text)
    expected = sum(max(k - 2, 0) for k in sizes)
    mesh = check_read(read_vrml, path)
    if expected == 0:
        assert mesh is None
    else:
        assert mesh.n_triangles == expected
        assert (mesh.triangles[:, 0] == mesh.triangles[0, 0]).all()   # fans from corner 0


def test_billion_triangle_header_is_rejected_without_allocating(workdir):
    path = str(workdir / "claims_billions.stl")
    with open(path, "wb") as handle:
        handle.write(b"solid".ljust(80, b"\0") + struct.pack("<I", 4000000000) + b"\0" * 16)
    assert os.path.getsize(path) == 100
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(MeshReadError, match="4000000000 triangles"):
            read_mesh(path)
        elapsed = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert elapsed < 0.1
    assert peak < 1 << 20   # under a megabyte; 4e9 triangles would be 200 GB

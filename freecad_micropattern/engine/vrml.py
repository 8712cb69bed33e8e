"""Reading VRML 1.0 and VRML 2.0/97 files into a :class:`TriMesh` (mm).

A small tokenizer and a recursive-descent parser with a depth limit build a
tree of the nodes that matter for geometry; every other node is skipped by
bracket matching (a regex jump from bracket to bracket, so it is fast and
needs no recursion).  The tree is then walked with the transforms applied:

* VRML 2.0: ``Shape { geometry IndexedFaceSet { coord Coordinate { point
  [...] } coordIndex [...] ccw } }`` under ``Transform`` (translation,
  rotation, scale, scaleOrientation, center), ``Group``, ``Anchor``,
  ``Collision``, ``Billboard``, ``Switch`` (``whichChoice``) and ``LOD``
  (first level).
* VRML 1.0: ``Separator`` / ``Group`` / ``TransformSeparator`` /
  ``Switch`` / ``WWWAnchor`` / ``LOD`` with ``Coordinate3``,
  ``IndexedFaceSet`` and the transform nodes ``Transform``,
  ``Translation``, ``Rotation``, ``Scale``, ``MatrixTransform``, which
  accumulate along the state, as in Open Inventor.

``DEF``/``USE`` instance nodes; ``PROTO``, ``EXTERNPROTO``, ``ROUTE`` and
``IS`` are skipped.  Number lists are read in one pass (commas are
whitespace; fused numbers like ``0.000000-10.000000`` are split with a
regex).  Polygons are fan-triangulated; faces end at ``-1`` or at the end of
the list; faces with fewer than 3 corners are dropped.
"""

import zlib

import numpy as np

from . import filebytes
from .errors import MeshReadError
from .mesh import TriMesh
from .vrml_parser import (_GROUPS, _HEADER_RE, _TRANSFORMS_V1, MAX_DEPTH,  # noqa: F401
                          Parser)

MAX_NODE_VISITS = 1000000   # DEF/USE instancing must not expand beyond this
MAX_TRIANGLES = 20000000    # ... nor beyond this many triangles


def read_vrml(path):
    """Read the VRML 1.0 or 2.0 file at ``path`` (plain or gzip-compressed).

    Returns a :class:`TriMesh`: ``vertices`` (n, 3) float64 mm after all
    transforms, ``triangles`` (m, 3) int64, ``face_ids`` (m,) int64 = the
    number of the IndexedFaceSet instance (0, 1, 2, ... in file order,
    counting only those that yield triangles; a ``USE`` is a new instance),
    ``meta`` with ``format`` (``"vrml1"``/``"vrml2"``), ``face_lines`` (the
    line of each IndexedFaceSet) and ``skipped_nodes`` ({type: count}).
    Raises :class:`MeshReadError`.
    """
    return parse_vrml(filebytes.load_bytes(path), str(path))


def parse_vrml(data, source="<bytes>"):
    """Parse VRML ``data`` (bytes); ``source`` names it in errors. See :func:`read_vrml`."""
    return filebytes.guarded(source, "VRML", _parse, data)


def _parse(data, source):
    if data.startswith(b"\x1f\x8b"):
        data = _gunzip(data, source)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MeshReadError(source, "undecodable byte 0x%02x: the file is not ASCII/UTF-8 text"
                            % data[exc.start], "byte %d" % exc.start) from None
    header = _HEADER_RE.match(text.lstrip())
    if header is None:
        raise MeshReadError(source, "not a VRML file: the first line must be '#VRML V2.0 utf8' "
                                    "or '#VRML V1.0 ascii'", "line 1")
    version = int(header.group(1))
    if version not in (1, 2):
        raise MeshReadError(source, "unsupported VRML version V%s.%s (V1.0 and V2.0 are read)"
                            % header.groups(), "line 1")
    parser = _Parser(text, source)
    roots = parser.scene()
    return parser.build(roots, version)


def _gunzip(data, source):
    limit = filebytes.MAX_FILE_BYTES
    try:
        inflater = zlib.decompressobj(16 + zlib.MAX_WBITS)
        out = inflater.decompress(data, limit + 1)
    except zlib.error as exc:
        raise MeshReadError(source, "corrupt gzip data: %s" % exc) from None
    if len(out) > limit:
        raise MeshReadError(source, "the gzip data expands to more than %d bytes" % limit)
    if not inflater.eof or not out:
        raise MeshReadError(source, "the gzip data is empty or truncated")
    return out


class _State:
    """VRML 1.0 traversal state: current matrix (4, 4) and coordinates."""
    __slots__ = ("matrix", "points")

    def __init__(self, matrix, points):
        self.matrix, self.points = matrix, points

    def copy(self):
        return _State(self.matrix, self.points)


class _Parser(Parser):
    """The parser with the geometry walk: transforms applied, one TriMesh."""

    # -- geometry ------------------------------------------------------------
    def build(self, roots, version):
        """Walk the node tree with its transforms and make one TriMesh."""
        self.version, self.visits, self.n_triangles = version, 0, 0
        self.parts = []     # (vertices (k, 3), triangles (t, 3) local, line)
        self.check_expansion(roots)
        state = _State(np.eye(4), None)
        for root in roots:
            self.visit(root, state, 0)
        if not self.parts:
            skipped = ""
            if self.skipped:
                skipped = " (skipped unsupported nodes: %s)" % ", ".join(sorted(self.skipped))
            raise MeshReadError(self.source, "no triangles: the file has no IndexedFaceSet with "
                                             "a face of 3 or more corners" + skipped)
        offsets = np.cumsum([0] + [len(v) for v, _, _ in self.parts])
        vertices = np.concatenate([v for v, _, _ in self.parts])
        triangles = np.concatenate([t + o for (_, t, _), o in zip(self.parts, offsets)])
        face_ids = np.repeat(np.arange(len(self.parts)), [len(t) for _, t, _ in self.parts])
        return TriMesh(vertices, triangles, face_ids, source=self.source,
                       meta={"format": "vrml%d" % version,
                             "face_lines": [line for _, _, line in self.parts],
                             "skipped_nodes": dict(self.skipped)})

    def check_expansion(self, roots):
        """Refuse, before any geometry is made, a scene whose DEF/USE instancing
        expands beyond MAX_NODE_VISITS nodes or MAX_TRIANGLES triangles."""
        memo = {}

        def size(node, depth):     # -> (nodes, triangles) of the expanded subtree
            if node is None or node.skipped:
                return 0, 0
            if id(node) in memo:
                return memo[id(node)]
            if depth > 4 * MAX_DEPTH:
                self.fail("nodes nest (through USE) more than %d levels deep"
                          % (4 * MAX_DEPTH), node.pos)
            nodes, triangles = 1, 0
            if node.type in _GROUPS and (node.type != "Transform" or self.version == 2):
                for child in self.chosen(node):
                    n, t = size(child, depth + 1)
                    nodes, triangles = nodes + n, triangles + t
            geometry = node.fields.get("geometry") if node.type == "Shape" else node
            if geometry is not None and geometry.type == "IndexedFaceSet":
                index = geometry.fields.get("coordIndex")
                if index is not None and index.values.size:
                    if geometry.cache is None:
                        geometry.cache = self.triangulate(index)
                    triangles += len(geometry.cache[0])
            memo[id(node)] = nodes, triangles
            return nodes, triangles

        nodes = triangles = 0
        for root in roots:
            n, t = size(root, 0)
            nodes, triangles = nodes + n, triangles + t
            if nodes > MAX_NODE_VISITS:
                self.fail("DEF/USE instancing expands to more than %d nodes"
                          % MAX_NODE_VISITS, root.pos)
            if triangles > MAX_TRIANGLES:
                self.fail("the file expands to more than %d triangles (DEF/USE instancing)"
                          % MAX_TRIANGLES, root.pos)

    def visit(self, node, state, depth):
        if node is None or node.skipped:
            return
        self.visits += 1
        if depth > 4 * MAX_DEPTH:
            self.fail("nodes nest (through USE) more than %d levels deep" % (4 * MAX_DEPTH),
                      node.pos)
        if self.visits > MAX_NODE_VISITS:
            self.fail("DEF/USE instancing expands to more than %d nodes" % MAX_NODE_VISITS,
                      node.pos)
        kind = node.type
        if kind in _TRANSFORMS_V1 and (self.version == 1 or kind != "Transform"):
            if self.version == 1:
                state.matrix = state.matrix @ _matrix(node)
            return
        if kind in _GROUPS:
            if kind == "Separator" or kind == "Transform":
                state = state.copy()
                if kind == "Transform":
                    state.matrix = state.matrix @ _matrix(node)
            saved = state.matrix
            for child in self.chosen(node):
                self.visit(child, state, depth + 1)
            if kind == "TransformSeparator":
                state.matrix = saved
        elif kind in ("Coordinate3", "Coordinate"):
            state.points = node
        elif kind == "Shape":
            geometry = node.fields.get("geometry")
            if geometry is not None and geometry.type == "IndexedFaceSet":
                self.emit(geometry, geometry.fields.get("coord"), state.matrix)
        elif kind == "IndexedFaceSet":
            coord = node.fields.get("coord") if self.version == 2 else state.points
            self.emit(node, coord, state.matrix)

    def chosen(self, node):
        children = node.children
        if node.type == "LOD":
            return children[:1]
        if node.type != "Switch":
            return children
        which = node.fields.get("whichChoice", node.fields.get("whichChild", -1))
        if which == -3 and self.version == 1:
            return children
        return children[which:which + 1] if 0 <= which < len(children) else []

    def emit(self, ifs, coord, matrix):
        """Add one IndexedFaceSet instance, transformed by ``matrix`` (4, 4)."""
        if coord is not None and coord.type not in ("Coordinate", "Coordinate3"):
            self.fail("the coord of this IndexedFaceSet is a %s, not a Coordinate" % coord.type,
                      ifs.pos)
        points = coord.fields.get("point") if coord is not None else None
        points = points.values if points is not None else np.zeros((0, 3))
        index = ifs.fields.get("coordIndex")
        if index is None or index.values.size == 0:
            return
        if ifs.cache is None:
            ifs.cache = self.triangulate(index)
        triangles, top = ifs.cache
        if top >= len(points):
            k = int(np.argmax(index.values >= len(points)))
            self.fail("coordIndex %d is out of range: %s" % (
                index.values[k], "there are %d points (valid indices 0 to %d)"
                % (len(points), len(points) - 1) if len(points) else
                "there are no coordinates (no Coordinate node before it)"),
                self.item_pos(index, k))
        if len(triangles) == 0:
            return
        self.n_triangles += len(triangles)
        if self.n_triangles > MAX_TRIANGLES:
            self.fail("the file expands to more than %d triangles" % MAX_TRIANGLES, ifs.pos)
        used, local = np.unique(triangles, return_inverse=True)
        vertices = points[used] @ matrix[:3, :3].T + matrix[:3, 3]
        if not np.isfinite(vertices).all():
            self.fail("coordinates become infinite after applying the transforms", ifs.pos)
        local = local.reshape(-1, 3)
        if (np.linalg.det(matrix[:3, :3]) < 0) != (ifs.fields.get("ccw", True) is False):
            local = local[:, [0, 2, 1]]
        self.parts.append((vertices, local, self.line(ifs.pos)))

    def triangulate(self, index):
        """Fan-triangulate a coordIndex -> ((t, 3) int64 point indices, largest index)."""
        idx = index.values
        bad = idx < -1
        if bad.any():
            k = int(np.argmax(bad))
            self.fail("coordIndex %d is invalid: indices are 0 or more, and -1 ends a face"
                      % idx[k], self.item_pos(index, k))
        if idx[-1] != -1:
            idx = np.append(idx, -1)
        ends = np.flatnonzero(idx == -1)
        starts = np.concatenate(([0], ends[:-1] + 1))
        fans = np.maximum(ends - starts - 2, 0)
        total = int(fans.sum())
        first = np.repeat(starts, fans)
        step = np.arange(total) - np.repeat(np.cumsum(fans) - fans, fans)
        triangles = np.stack([idx[first], idx[first + step + 1], idx[first + step + 2]], axis=1)
        return triangles, int(idx.max())


def _rotation(axis_angle):
    """(3, 3) rotation from VRML axis-angle (x, y, z, radians); a zero axis is no rotation."""
    axis, angle = np.asarray(axis_angle[:3], dtype=float), float(axis_angle[3])
    length = np.linalg.norm(axis)
    if length == 0 or not np.isfinite(length):
        return np.eye(3)
    x, y, z = axis / length
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _matrix(node):
    """(4, 4) matrix of a transform node, acting on column vectors.

    Transform: T(translation) T(center) R(rotation) R(scaleOrientation)
    S(scale) R(scaleOrientation)^-1 T(-center).  MatrixTransform holds a
    row-vector matrix (translation in the last row), so it is transposed.
    """
    if node.cache is not None:
        return node.cache
    f = node.fields
    if node.type == "MatrixTransform":
        out = f["matrix"].reshape(4, 4).T.copy() if "matrix" in f else np.eye(4)
    else:
        def move(v):
            m = np.eye(4)
            m[:3, 3] = v
            return m

        def turn(r):
            m = np.eye(4)
            m[:3, :3] = _rotation(r)
            return m

        scale = f.get("scale", f.get("scaleFactor", np.ones(3)))
        center = f.get("center", np.zeros(3))
        orient = f.get("scaleOrientation", np.array([0.0, 0.0, 1.0, 0.0]))
        out = (move(f.get("translation", np.zeros(3))) @ move(center)
               @ turn(f.get("rotation", np.array([0.0, 0.0, 1.0, 0.0]))) @ turn(orient)
               @ np.diag(np.append(scale, 1.0)) @ turn(orient).T @ move(-center))
    node.cache = out
    return out

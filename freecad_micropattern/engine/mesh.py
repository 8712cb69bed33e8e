"""The triangle mesh the engine works on."""

import threading
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from .compiled import nb as _nb

#: Held while a memo is made (:meth:`TriMesh.memo`); re-entrant, a memo may read another.
_MEMO_LOCK = threading.RLock()


@dataclass
class TriMesh:
    """A triangle mesh in millimetres.

    Parameters
    ----------
    vertices : (n, 3) float64, mm
    triangles : (m, 3) int64
        Indices into ``vertices``; the winding gives the facet normal by the
        right-hand rule.
    face_ids : (m,) int64 or None
        The CAD face each triangle came from (0-based index into the list of
        faces that were tessellated).
    source : str
        A short text naming where the mesh came from (file path).
    meta : dict
        Reader facts (format, skipped nodes...).

    Raises
    ------
    ValueError
        When ``face_ids`` does not have one entry per triangle.
    """

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int64]
    face_ids: Optional[NDArray[np.int64]] = None
    source: str = ""
    meta: dict = field(default_factory=dict)
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        if self.face_ids is not None:
            self.face_ids = np.ascontiguousarray(self.face_ids, dtype=np.int64).reshape(-1)
            if len(self.face_ids) != len(self.triangles):
                raise ValueError("face_ids has %d entries for %d triangles"
                                 % (len(self.face_ids), len(self.triangles)))

    def memo(self, name, make):
        """``make()``, computed once for these vertex and triangle arrays and kept (read-only
        when it is an array): the triangle areas, the sampling order, read many times by one
        run.  A new array assigned to ``vertices`` or ``triangles`` starts afresh; the
        arrays are not changed in place anywhere in MicroPattern."""
        key = (name, id(self.vertices), id(self.triangles), self.vertices.shape,
               self.triangles.shape)
        hit = self._memo.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]
        # made once when threads ask at the same time (the run's first samples are made on
        # both cores, both asking for the sampling order of one mesh): one makes, the other
        # waits for it
        with _MEMO_LOCK:
            hit = self._memo.get(name)
            if hit is not None and hit[0] == key:
                return hit[1]
            value = make()
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            self._memo[name] = (key, value)
        return value

    @property
    def n_vertices(self):
        return len(self.vertices)

    @property
    def n_triangles(self):
        return len(self.triangles)

    def corners(self):
        """(m, 3, 3) float64: the three corner points of every triangle."""
        return self.vertices[self.triangles]

    def facet_normals(self):
        """(m, 3) float64 unit normals by the winding (zero for degenerate triangles; read-only,
        computed once: :meth:`memo`)."""
        def make():
            if self._indices_valid():
                # the same numbers by one compiled loop (0.13 -> 0.01 s at 467 k triangles,
                # measured once, not in make bench)
                return _facet_normals(self.vertices, self.triangles)
            return self._facet_normals_numpy()
        return self.memo("facet normals", make)

    def compiled_reads(self, tri=None):
        """True when a compiled loop may read the corners of the triangles ``tri`` (ints; None:
        every triangle) unchecked: :meth:`_indices_valid` and each of ``tri`` (at least one)
        is a triangle of this mesh (else numpy's indexing raises the error)."""
        if tri is None:
            return self._indices_valid()
        tri = np.asarray(tri)
        return tri.size > 0 and int(tri.min()) >= 0 and int(tri.max()) < len(self.triangles) \
            and self._indices_valid()

    def _indices_valid(self):
        """True when the compiled loops can read the triangles' corners: numba is there and
        every index is a vertex (else numpy's indexing raises the error)."""
        # kept for these arrays: every compiled loop of a run asks (a pass over the table)
        return _nb is not None and len(self.triangles) > 0 and self.memo(
            "indices valid", lambda: int(self.triangles.min()) >= 0
            and int(self.triangles.max()) < len(self.vertices))

    def _facet_normals_numpy(self):
        """:meth:`facet_normals` by numpy alone."""
        c = self.corners()
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        length = np.linalg.norm(n, axis=1)
        out = np.zeros_like(n)
        ok = length > 0
        out[ok] = n[ok] / length[ok, None]
        return out

    def triangle_areas(self):
        """(m,) float64 triangle areas, mm² (read-only, computed once: :meth:`memo`)."""
        def make():
            if self._indices_valid():
                # the same numbers by one compiled loop (0.08 -> 0.01 s at 467 k triangles,
                # measured once, not in make bench)
                return _areas(self.vertices, self.triangles)
            return self._areas_numpy()
        return self.memo("areas", make)

    def _areas_numpy(self):
        """:meth:`triangle_areas` by numpy alone."""
        c = self.corners()
        return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)

    def area(self):
        """Total surface area, mm²."""
        return float(self.triangle_areas().sum())

    def bounds(self):
        """(2, 3) float64: minimum and maximum corner of the bounding box."""
        if len(self.vertices) == 0:
            return np.zeros((2, 3))
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _cross(vertices, triangles, t):
        """Triangle t's (corner 1 - corner 0) × (corner 2 - corner 0), as numpy's cross
        computes it: (c0, c1, c2) and its squared length summed x, y, z."""
        i, j, k = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        a0 = vertices[j, 0] - vertices[i, 0]
        a1 = vertices[j, 1] - vertices[i, 1]
        a2 = vertices[j, 2] - vertices[i, 2]
        b0 = vertices[k, 0] - vertices[i, 0]
        b1 = vertices[k, 1] - vertices[i, 1]
        b2 = vertices[k, 2] - vertices[i, 2]
        c0 = a1 * b2 - a2 * b1
        c1 = a2 * b0 - a0 * b2
        c2 = a0 * b1 - a1 * b0
        return c0, c1, c2, c0 * c0 + c1 * c1 + c2 * c2

    @_nb.njit(cache=True, nogil=True)
    def _areas(vertices, triangles):
        """(m,) triangle areas: :meth:`TriMesh._areas_numpy`'s arithmetic, operation for
        operation (the cross product's length, halved)."""
        out = np.empty(triangles.shape[0])
        for t in range(triangles.shape[0]):
            out[t] = 0.5 * np.sqrt(_cross(vertices, triangles, t)[3])
        return out

    @_nb.njit(cache=True, nogil=True)
    def _facet_normals(vertices, triangles):
        """(m, 3) unit facet normals: :meth:`TriMesh._facet_normals_numpy`'s arithmetic,
        operation for operation (zero where the length is not positive, NaN included)."""
        out = np.zeros((triangles.shape[0], 3))
        for t in range(triangles.shape[0]):
            c0, c1, c2, square = _cross(vertices, triangles, t)
            length = np.sqrt(square)
            if length > 0:
                out[t, 0], out[t, 1], out[t, 2] = c0 / length, c1 / length, c2 / length
        return out

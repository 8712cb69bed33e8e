"""Reading mesh files: format detection and the checks every reader shares.

``read_mesh(path)`` looks at the file's content first (a ``#VRML`` header, a
gzip stream, the binary STL size rule, a leading ``solid``) and at its
extension second, and hands the bytes to :func:`.stl.parse_stl` or
:func:`.vrml.parse_vrml`.  Every failure is a :class:`MeshReadError` naming
the file, the problem and, where it makes sense, the line or byte offset.
"""

import os
from typing import Union

import numpy as np

from .errors import MeshReadError
from .mesh import TriMesh
from .filebytes import load_bytes
from .stl import looks_like_stl, parse_stl
from .tolerances import MAX_COORDINATE
from .vrml import parse_vrml

SUPPORTED_FORMATS = ("STL, ASCII or binary (.stl); VRML 1.0 or 2.0/97 "
                     "(.wrl, .vrml, or gzip-compressed .wrz)")

_STL_EXTENSIONS = (".stl",)
_VRML_EXTENSIONS = (".wrl", ".vrml", ".wrz")
_BOM = b"\xef\xbb\xbf"


def read_mesh(path: Union[str, "os.PathLike[str]"]) -> TriMesh:
    """Read an STL or VRML file into a :class:`TriMesh` (vertices in mm).

    The format is chosen by content, then by extension.

    Parameters
    ----------
    path : str or os.PathLike
        The mesh file: STL (ASCII or binary), VRML 1.0 or 2.0/97, gzip-compressed VRML.

    Returns
    -------
    TriMesh
        vertices (n, 3) float64 mm, triangles (m, 3) int64.

    Raises
    ------
    MeshReadError
        Naming the file and the problem (the line or byte where it makes sense); an
        unknown format names the supported formats.
    """
    data = load_bytes(path)
    name = os.fspath(path)
    head = data[3:] if data.startswith(_BOM) else data
    head = head[:256].lstrip()
    ext = os.path.splitext(name)[1].lower()
    if head.startswith(b"#VRML") or data.startswith(b"\x1f\x8b"):
        return _sized(parse_vrml(data, name), name)
    if looks_like_stl(data) or ext in _STL_EXTENSIONS:
        return _sized(parse_stl(data, name), name)
    if ext in _VRML_EXTENSIONS:
        return _sized(parse_vrml(data, name), name)
    raise MeshReadError(name, "unknown mesh format: the file is neither STL nor VRML; "
                              "supported formats are " + SUPPORTED_FORMATS)


def _sized(mesh, name):
    """``mesh``, unless a coordinate is beyond :data:`MAX_COORDINATE` (squares of such
    numbers overflow in every distance computed later)."""
    big = float(np.abs(mesh.vertices).max()) if mesh.n_vertices else 0.0
    if big > MAX_COORDINATE:
        raise MeshReadError(name, "coordinates reach %.3g mm, beyond %.0e mm (1000 km): the file "
                                  "is corrupt or not in millimetres" % (big, MAX_COORDINATE))
    return mesh


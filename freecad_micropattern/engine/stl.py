"""Reading STL files, ASCII and binary, into a :class:`TriMesh` (mm).

Binary or ASCII is decided by the binary size rule (``size == 84 + 50 *
count`` with ``count`` the little-endian uint32 at byte 80), not by the word
``solid``, which many binary writers put in their header.

ASCII files are read the way CAD systems write them: keywords in any case,
CRLF or tabs, several ``solid ... endsolid`` blocks, names or no names, and
numbers fused together as in MATLAB/SolidWorks output
(``0.000000e+000-1.000000e+001``, ``3.520512e-0012.051629e-001``).  The text
is split once and checked facet by facet with list slices (every facet is 21
tokens: ``facet normal n n n outer loop vertex x y z (x3) endloop
endfacet``); only if that fails is it re-tokenised with a number regex, and
only if that fails too is it walked token by token to say where it is wrong.

Vertices are not welded: triangle ``k`` uses vertices ``3k, 3k+1, 3k+2``.
The normals written in the file are kept in ``meta["file_normals"]`` but the
engine takes normals from the winding.
"""

import re
from itertools import islice

import numpy as np

from . import filebytes
from .errors import MeshReadError
from .mesh import TriMesh

#: One binary STL record: normal, three vertices, attribute byte count (50 bytes).
BINARY_FACET = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)),
                         ("attribute", "<u2")])
assert BINARY_FACET.itemsize == 50

_FACET_TOKENS = 21
_KEYWORD_SLOTS = ((0, b"facet"), (1, b"normal"), (5, b"outer"), (6, b"loop"),
                  (7, b"vertex"), (11, b"vertex"), (15, b"vertex"), (19, b"endloop"),
                  (20, b"endfacet"))
_NUMBER_SLOTS = (2, 3, 4, 8, 9, 10, 12, 13, 14, 16, 17, 18)
_EXPECTED = [None] * _FACET_TOKENS
for _slot, _word in _KEYWORD_SLOTS:
    _EXPECTED[_slot] = _word

_SOLID_WORD = re.compile(rb"solid")
_EOL = re.compile(rb"[\r\n]")
_FUSED_EXPONENT = re.compile(rb"(e[+-][0-9]{3})([0-9.])")
_PLAIN_TOKEN = re.compile(rb"\S+")
# Tokens when numbers may be fused ("1.0e+001-2.0e+001", "3.5e-0012.0e-001"):
# an exponent has at most three digits and a sign starts a new number.
_FUSED_TOKEN = re.compile(rb"[+-]?(?:\d+\.\d*|\.\d+|\d+)(?:e[+-]?\d{1,3})?|[a-z]+|\S")
_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x1f\x7f]")
_PIECE_BYTES = 1 << 23  # parse ASCII in ~8 MB pieces to bound the token lists
_TRAILER = b" \t\r\n\x0b\x0c\x00\x1a"


def read_stl(path):
    """Read the STL file at ``path``.

    Returns a :class:`TriMesh` with ``vertices`` (3m, 3) float64 mm,
    ``triangles`` (m, 3) int64, ``face_ids`` (m,) int64 = index of the
    ``solid`` block when an ASCII file has several (else ``None``) and
    ``meta`` holding ``format`` (``"stl-ascii"`` / ``"stl-binary"``),
    ``file_normals`` (m, 3) float64 (non-finite ones zeroed) and
    ``solid_names`` or ``header``.  Raises :class:`MeshReadError`.
    """
    return parse_stl(filebytes.load_bytes(path), str(path))


def parse_stl(data, source="<bytes>"):
    """Parse STL ``data`` (bytes); ``source`` names it in errors. See :func:`read_stl`."""
    return filebytes.guarded(source, "STL", _parse, data)


def binary_count(data):
    """The triangle count of a binary STL if ``data`` obeys the size rule, else ``None``."""
    if len(data) < 84:
        return None
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    return count if len(data) == 84 + 50 * count else None


def looks_like_stl(data):
    """True if ``data`` obeys the binary size rule or starts like an ASCII STL."""
    return binary_count(data) is not None or _looks_ascii(data)


def _looks_ascii(data):
    head = data[3:1027] if data.startswith(b"\xef\xbb\xbf") else data[:1024]
    return head.lstrip()[:5].lower() == b"solid" and not _CONTROL.search(head)


def _parse(data, source):
    if not data:
        raise MeshReadError(source, "file is empty (0 bytes)")
    count = binary_count(data)
    if count is not None:
        return _parse_binary(data, count, source)
    if _looks_ascii(data):
        return _parse_ascii(data, source)
    if len(data) >= 84:
        count = int(np.frombuffer(data, "<u4", 1, 80)[0])
        raise MeshReadError(
            source, "not an ASCII STL (it does not start with 'solid') and the triangle "
                    "count in the binary header does not match the file size: the header "
                    "says %d triangles, which needs %d bytes, but the file has %d bytes%s"
                    % (count, 84 + 50 * count, len(data),
                       " (truncated?)" if 84 + 50 * count > len(data) else ""), "byte 80")
    raise MeshReadError(source, "not an STL file: it does not start with 'solid' and at %d "
                                "bytes it is shorter than the 84-byte header of a binary STL"
                                % len(data))


def _parse_binary(data, count, source):
    """Vectorised read of ``count`` 50-byte records after the 84-byte header."""
    if count == 0:
        raise MeshReadError(source, "no triangles: the binary STL header says 0 triangles",
                            "byte 80")
    records = np.frombuffer(data, BINARY_FACET, count, 84)
    corners = records["vertices"].astype(np.float64)  # (m, 3, 3)
    bad = ~np.isfinite(corners).all(axis=(1, 2))
    if bad.any():
        k = int(np.argmax(bad))
        raise MeshReadError(source, "triangle %d of %d has a NaN or infinite vertex coordinate"
                            % (k + 1, count), "byte %d" % (84 + 50 * k + 12))
    header = data[:80].split(b"\0", 1)[0].decode("latin-1").strip()
    return TriMesh(corners.reshape(-1, 3), np.arange(3 * count).reshape(-1, 3),
                   source=source,
                   meta={"format": "stl-binary", "header": header,
                         "file_normals": _clean_normals(records["normal"])})


def _parse_ascii(data, source):
    low = data.lower()
    start = 3 if low.startswith(b"\xef\xbb\xbf") else 0
    names, normals, corners, face_ids = [], [], [], []
    cursor, open_at, done = start, None, 0

    def fail(problem, pos):
        raise MeshReadError(source, problem, "line %d" % (data.count(b"\n", 0, pos) + 1))

    for keyword, at, name_at, line_end in _solid_lines(low, start):
        if keyword == b"solid":
            if open_at is not None:
                fail("'solid' inside the solid that starts at line %d (missing 'endsolid')"
                     % (data.count(b"\n", 0, open_at) + 1), at)
            gap = low[cursor:at]
            if gap.strip():
                fail("expected 'solid', found %s" % _show(gap.split()[0]),
                     cursor + len(gap) - len(gap.lstrip()))
            open_at = at
            names.append(data[name_at:line_end].strip().decode("utf-8", "replace"))
        else:
            if open_at is None:
                fail("'endsolid' without a 'solid' before it", at)
            n, c = _parse_facets(low, cursor, at, done, source)
            if len(n):
                face_ids.append(np.full(len(n), len(normals), dtype=np.int64))
                normals.append(n)
                corners.append(c)
                done += len(n)
            open_at = None
        cursor = line_end
    if open_at is not None:
        _parse_facets(low, cursor, len(low), done, source)   # a broken facet is the news
        fail("file ends before the 'endsolid' of the solid that starts at line %d "
             "(truncated?)" % (data.count(b"\n", 0, open_at) + 1), len(data))
    rest = low[cursor:].strip(_TRAILER)
    if rest:
        fail("unexpected text after 'endsolid': %s" % _show(rest.split()[0]),
             low.index(rest[:1], cursor))
    if not normals:
        raise MeshReadError(source, "no triangles: the ASCII STL has no facets")
    corners = np.concatenate(corners)
    return TriMesh(corners.reshape(-1, 3), np.arange(3 * len(corners)).reshape(-1, 3),
                   np.concatenate(face_ids) if len(face_ids) > 1 else None, source=source,
                   meta={"format": "stl-ascii", "solid_names": names,
                         "file_normals": _clean_normals(np.concatenate(normals))})


def _solid_lines(low, start):
    """Lines that start with ``solid``/``endsolid``: (keyword, its offset, name offset, line end).

    A literal search for ``solid`` (fast even in a 100 MB file) and a look
    back to the start of the line.
    """
    for match in _SOLID_WORD.finditer(low, start):
        at, keyword = match.start(), b"solid"
        if at - 3 >= start and low[at - 3:at] == b"end":
            at, keyword = at - 3, b"endsolid"
        j = at
        while j > start and low[j - 1] in b" \t":
            j -= 1
        if j > start and low[j - 1] not in b"\r\n":
            continue
        eol = _EOL.search(low, match.end())
        yield keyword, at, match.end(), eol.start() if eol else len(low)


def _parse_facets(low, start, end, done, source):
    """Facets in ``low[start:end]`` -> normals (k, 3), corners (k, 3, 3) float64.

    ``done`` triangles come before them in the file (for messages).
    """
    normals, corners = [], []
    for a, b in _pieces(low, start, end):
        piece, tokenizer = low[a:b], _PLAIN_TOKEN
        values = _fast_facets(piece.split())
        if values is None:              # fused numbers: split them, keep the fast path
            piece = _unfuse(piece)
            values = _fast_facets(piece.split())
        if values is None:              # odd fusions ("1.2.3", unsigned exponents)
            piece, tokenizer = low[a:b], _FUSED_TOKEN
            values = _fast_facets(tokenizer.findall(piece))
        if values is None:
            _raise_structure_error(low, a, b, source)
        bad = ~np.isfinite(values[:, 3:])
        if bad.any():
            facet, column = divmod(int(np.argmax(bad.ravel())), 9)
            token = next(islice(tokenizer.finditer(piece),
                                facet * _FACET_TOKENS + _NUMBER_SLOTS[3 + column], None))
            raise MeshReadError(
                source, "triangle %d has a NaN or infinite coordinate (%s)"
                % (done + facet + 1, _show(token.group())),
                "line %d" % (low.count(b"\n", 0, a) + piece.count(b"\n", 0, token.start()) + 1))
        done += len(values)
        normals.append(values[:, :3])
        corners.append(values[:, 3:].reshape(-1, 3, 3))
    if not normals:
        return np.zeros((0, 3)), np.zeros((0, 3, 3))
    return np.concatenate(normals), np.concatenate(corners)


def _unfuse(text):
    """Put spaces between fused numbers (``1.0e+001-2.0e+001``, ``3.5e-0012.0e-001``).

    A sign not after ``e`` starts a new number; a digit or point after a
    three-digit exponent does too.  Newlines are kept, so line numbers hold.
    """
    text = text.replace(b"-", b" -").replace(b"+", b" +")
    text = text.replace(b"e -", b"e-").replace(b"e +", b"e+")   # exponent signs stay
    return _FUSED_EXPONENT.sub(rb"\1 \2", text)


def _pieces(low, start, end):
    """Split ``[start, end)`` after ``endfacet`` words into pieces of ~8 MB."""
    while end - start > _PIECE_BYTES:
        cut = low.find(b"endfacet", start + _PIECE_BYTES, end)
        if cut < 0:
            break
        yield start, cut + 8
        start = cut + 8
    yield start, end


def _fast_facets(tokens):
    """(k, 12) float64 [normal, v0, v1, v2] if ``tokens`` are k well-formed facets, else None."""
    if len(tokens) % _FACET_TOKENS:
        return None
    k = len(tokens) // _FACET_TOKENS
    for slot, word in _KEYWORD_SLOTS:
        if tokens[slot::_FACET_TOKENS].count(word) != k:
            return None
    columns = np.empty((12, k))
    try:
        for row, slot in enumerate(_NUMBER_SLOTS):
            columns[row] = np.fromiter(map(float, tokens[slot::_FACET_TOKENS]), np.float64, k)
    except ValueError:
        return None
    return columns.T


def _raise_structure_error(low, start, end, source):
    """Walk the tokens of ``low[start:end]`` and raise at the first one out of place."""
    def fail(problem, pos):
        raise MeshReadError(source, problem, "line %d" % (low.count(b"\n", 0, pos) + 1))

    i, vertices = 0, 0
    for match in _FUSED_TOKEN.finditer(low, start, end):
        token, slot, pos = match.group(), i % _FACET_TOKENS, match.start()
        expected = _EXPECTED[slot]
        if expected is None:
            try:
                float(token)
            except ValueError:
                fail("expected a number, found %s" % _show(token), pos)
        elif token != expected:
            if expected == b"endloop" and token == b"vertex":
                fail("facet has more than 3 vertices", pos)
            if expected == b"vertex" and token == b"endloop":
                fail("facet has only %d vertices; 3 are needed" % vertices, pos)
            if slot == 0:
                fail("expected 'facet' or 'endsolid', found %s" % _show(token), pos)
            fail("expected '%s', found %s" % (expected.decode(), _show(token)), pos)
        vertices = vertices + 1 if token == b"vertex" else (0 if slot == 0 else vertices)
        i += 1
    if i % _FACET_TOKENS:
        wanted = _EXPECTED[i % _FACET_TOKENS]
        fail("facet is incomplete: expected %s before %s"
             % ("'%s'" % wanted.decode() if wanted else "a number",
                "'endsolid'" if end < len(low) else "the end of the file"), end)
    fail("internal error: the facets could not be parsed", start)


def _clean_normals(normals):
    out = np.asarray(normals, dtype=np.float64).reshape(-1, 3).copy()
    out[~np.isfinite(out).all(axis=1)] = 0.0
    return out


def _show(token):
    """A short printable rendering of a token for messages."""
    text = token.decode("latin-1") if isinstance(token, bytes) else str(token)
    return repr(text if len(text) <= 30 else text[:27] + "...")

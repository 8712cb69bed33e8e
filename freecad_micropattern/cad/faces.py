"""Face selection specs: ``all``, ``Face3,Face7``, ``Face2-Face5``, ``1,3,5-7``,
and in FCStd documents ``Object.Face3``, ``Label.Face3`` or ``Object``.

Faces are numbered from 1 as in FreeCAD (``Face3`` is ``shape.Faces[2]``).
The result is always in the same order, whatever the order of the spec:
by object (document order), then by face number; a face named twice is
taken once.
"""

import re

from ..engine.errors import MicroPatternError
from .freecad_env import import_freecad
from .loading import CadModel, ShapeObject, final_objects

FreeCAD, Part, Mesh, MeshPart = import_freecad()

SYNTAX = ("write faces as all, Face3, Face3,Face7, a range Face2-Face5 or 2-5, "
          "or a list such as 1,3,5-7")
SYNTAX_DOC = " (in an FCStd document also Object.Face3, Label.Face3 or Object for all its faces)"

_ONE = re.compile(r"^(?:face)?\s*(\d+)$", re.IGNORECASE)
_RANGE = re.compile(r"^(?:face)?\s*(\d+)\s*-\s*(?:face)?\s*(\d+)$", re.IGNORECASE)


def _as_objects(source):
    """(objects, where, is_document) from a CadModel, a ShapeObject list or a Part.Shape."""
    if isinstance(source, CadModel):
        return list(source.objects), source.path, source.kind == "FCStd"
    if isinstance(source, ShapeObject):
        return [source], source.name or "the shape", bool(source.name)
    if isinstance(source, (list, tuple)) and all(isinstance(o, ShapeObject) for o in source):
        return list(source), "the document", True
    if isinstance(source, Part.Shape):
        return [ShapeObject("", "", source, source.ShapeType)], "the shape", False
    raise TypeError("select_faces needs a CadModel, ShapeObject(s) or Part.Shape, got %r"
                    % type(source).__name__)


def _tokens(spec):
    if spec is None:
        return ["all"]
    if isinstance(spec, str):
        items = [spec]
    else:
        items = [str(s) for s in spec]
    out = []
    for item in items:
        out.extend(t.strip() for t in item.split(",") if t.strip())
    return out


def _face_numbers(text):
    """``Face3`` -> [3]; ``2-5`` / ``Face2-Face5`` -> range(2, 6); None if not face syntax."""
    m = _ONE.match(text)
    if m:
        return [int(m.group(1))]
    m = _RANGE.match(text)
    if m:
        a, b = sorted((int(m.group(1)), int(m.group(2))))
        return range(a, b + 1)          # a range, checked by its ends: Face1-Face999999999
    return None


def _object_summary(objects):
    parts = []
    for o in objects:
        name = o.name if not o.label or o.label == o.name else "%s (label %s)" % (o.name, o.label)
        parts.append("%s: %d faces" % (name, len(o.faces)))
    return "; ".join(parts)


def _count_text(obj, where):
    n = len(obj.faces)
    whose = ("object %s" % obj.name) if obj.name else where
    return "%s has %d face%s (Face1 to Face%d)" % (whose, n, "" if n == 1 else "s", n)


def _find_object(objects, text):
    for o in objects:
        if o.name and o.name == text:
            return o
    for o in objects:
        if o.label and o.label == text:
            return o
    return None


def select_faces(source, spec="all"):
    """Pick faces by a spec; returns a list of ``(label, Part.Face)``.

    source: :class:`CadModel`, :class:`ShapeObject` (list) or ``Part.Shape``.
    spec:   text (``"all"``, ``"Face3,Face7"``, ``"2-5"``, ``"1,3,5-7"``,
            ``"Fillet.Face3"``, ``"Tray"``) or a list of such texts.
    Labels are ``Face3`` for a single shape and ``Name.Face3`` in a document.
    Raises :class:`MicroPatternError` for an unknown face or object, a face
    number out of range, or text that is not face syntax; the message says how
    many faces there are and how to write the selection.
    """
    objects, where, is_doc = _as_objects(source)
    syntax = SYNTAX + (SYNTAX_DOC if is_doc else "")
    tokens = _tokens(spec)
    if not tokens:
        raise MicroPatternError("no faces selected; %s" % syntax)
    chosen = {}                       # (object index, face number) -> None

    def add(obj, numbers, token):
        n = len(obj.faces)
        ends = (numbers.start, numbers.stop - 1) if isinstance(numbers, range) and numbers \
            else numbers
        bad = [k for k in ends if k < 1 or k > n]
        if bad:
            raise MicroPatternError("%s: no such face (Face%d); %s; %s"
                                    % (token, bad[-1] if bad[-1] > n else bad[0],
                                       _count_text(obj, where), syntax))
        i = objects.index(obj)
        for k in numbers:
            chosen[(i, k)] = None

    for token in tokens:
        if token.lower() in ("all", "*"):
            for obj in (final_objects(CadModel("", "", objects)) if is_doc else objects):
                add(obj, range(1, len(obj.faces) + 1), token)
            continue
        numbers = _face_numbers(token)
        if numbers is not None:
            if len(objects) > 1:
                raise MicroPatternError(
                    "%s is ambiguous: %s holds several objects with faces (%s); write "
                    "Object.%s or Label.%s"
                    % (token, where, _object_summary(objects), token, token))
            add(objects[0], numbers, token)
            continue
        if is_doc:
            obj = _find_object(objects, token)
            if obj is not None:
                add(obj, range(1, len(obj.faces) + 1), token)
                continue
            if "." in token:
                qual, rest = token.rsplit(".", 1)
                obj = _find_object(objects, qual.strip())
                numbers = _face_numbers(rest.strip())
                if obj is not None and numbers is not None:
                    add(obj, numbers, token)
                    continue
                if obj is None:
                    raise MicroPatternError(
                        "%s: no object named or labelled %r in %s; its objects with faces "
                        "are %s; %s"
                        % (token, qual.strip(), where, _object_summary(objects), syntax))
        raise MicroPatternError("cannot read the face selection %r: %s; %s"
                                % (token, _count_summary(objects, where, is_doc), syntax))

    out = []
    for (i, k) in sorted(chosen):
        obj = objects[i]
        label = ("%s.Face%d" % (obj.name, k)) if obj.name else "Face%d" % k
        out.append((label, obj.faces[k - 1]))
    return out


def _count_summary(objects, where, is_doc):
    if is_doc and (len(objects) > 1 or objects[0].name):
        return "%s holds %s" % (where, _object_summary(objects))
    return _count_text(objects[0], where)

"""The VRML tokenizer and recursive-descent parser: text to a tree of nodes.

A small tokenizer and a recursive-descent parser with a depth limit build a tree
of the nodes that matter for geometry (see :mod:`.vrml` for the nodes read);
every other node is skipped by bracket matching (a regex jump from bracket to
bracket, so it is fast and needs no recursion).  Number lists are read in one
pass (commas are whitespace; fused numbers are split with a regex).
"""

import re

import numpy as np

from .errors import MeshReadError

MAX_DEPTH = 100             # nodes nested deeper than this are refused
MAX_NESTING = 100000        # brackets nested deeper than this, in skipped text

_NUM = r"[+-]?(?:0[xX][0-9a-fA-F]+|(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?)"
_ID = r"[^\x00-\x20\"#'+,\-.0-9\[\\\]{}()|\x7f][^\x00-\x20\"#',\[\\\]{}()|\x7f]*"
_STR = r'"[^"\\]*(?:\\.[^"\\]*)*"'
_NUM_RE = re.compile(_NUM)
_TOKEN_RE = re.compile(r"(?P<skip>(?:[\s,]|#[^\n\r]*)+)|(?P<num>%s)|(?P<id>%s)|(?P<str>%s)"
                       r"|(?P<punct>[\[\]{}()|])|(?P<bad>.)" % (_NUM, _ID, _STR), re.S)
_STR_RE = re.compile(_STR, re.S)
_SKIP_RE = re.compile(r"[{}\[\]\"#]|(?<![^\s,{}\[\]])DEF(?=[\s,])")
_DEF_RE = re.compile(r"DEF[\s,]+(?P<name>%s)(?:[\s,]+(?P<type>Coordinate3?)[\s,]*(?=\{))?" % _ID)
_LIST_END_RE = re.compile(r"[\]#]")
_EOL_RE = re.compile(r"[\n\r]")
_WORD_RE = re.compile(r"[^\s,]+")
_HEADER_RE = re.compile(r"#VRML[ \t]+V(\d+)\.(\d+)")
_PAIRS = {"}": "{", "]": "["}
_WHAT = {"{": "node body", "[": "list"}

_GROUPS = ("Separator", "Group", "TransformSeparator", "WWWAnchor", "Anchor", "Collision",
           "Billboard", "Switch", "LOD", "Transform")
_TRANSFORMS_V1 = ("Transform", "Translation", "Rotation", "Scale", "MatrixTransform")
_CHILDREN = {"children": "nodes"}
# Fields read per node type: an int is a fixed count of numbers.
_FIELDS = {
    "Transform": {"translation": 3, "rotation": 4, "scale": 3, "scaleFactor": 3,
                  "scaleOrientation": 4, "center": 3, "children": "nodes"},
    "Translation": {"translation": 3}, "Rotation": {"rotation": 4},
    "Scale": {"scaleFactor": 3}, "MatrixTransform": {"matrix": 16},
    "Switch": {"choice": "nodes", "whichChoice": "int", "whichChild": "int"},
    "LOD": {"level": "nodes"},
    "Shape": {"geometry": "node"},
    "IndexedFaceSet": {"coord": "node", "coordIndex": "ints", "ccw": "bool"},
    "Coordinate": {"point": "points"}, "Coordinate3": {"point": "points"},
}
for _group in _GROUPS:
    _FIELDS.setdefault(_group, _CHILDREN)


class _Node:
    __slots__ = ("type", "pos", "fields", "children", "skipped", "cache")

    def __init__(self, type_, pos, skipped=False):
        self.type, self.pos, self.skipped = type_, pos, skipped
        self.fields, self.children, self.cache = {}, [], None


class _List:
    """A number list read from the file: values and where it starts."""
    __slots__ = ("values", "pos", "bracketed")

    def __init__(self, values, pos, bracketed):
        self.values, self.pos, self.bracketed = values, pos, bracketed


class Parser:
    """Tokens and nodes of one VRML text; :mod:`.vrml` adds the geometry walk."""

    def __init__(self, text, source):
        self.text, self.source, self.pos, self._peeked = text, source, 0, None
        self.defs, self.skipped_defs, self.skipped = {}, set(), {}

    # -- errors and tokens -------------------------------------------------
    def line(self, pos):
        return self.text.count("\n", 0, pos) + 1

    def fail(self, problem, pos):
        raise MeshReadError(self.source, problem, "line %d" % self.line(pos))

    def next(self):
        """The next token as (kind, text, position); kind is num/id/str/punct/eof."""
        if self._peeked is not None:
            token, self._peeked = self._peeked, None
            return token
        text, pos = self.text, self.pos
        while True:
            match = _TOKEN_RE.match(text, pos)
            if match is None:
                self.pos = len(text)
                return ("eof", "end of file", len(text))
            pos = match.end()
            kind = match.lastgroup
            if kind != "skip":
                break
        self.pos = pos
        if kind == "bad":
            char = match.group()
            self.fail("unterminated string" if char == '"' else
                      "unexpected character %r" % char, match.start())
        return (kind, match.group(), match.start())

    def peek(self):
        if self._peeked is None:
            self._peeked = self.next()
        return self._peeked

    def peek_is(self, text):
        kind, value, _ = self.peek()
        return kind == "punct" and value == text

    def expect_id(self, what):
        kind, value, pos = self.next()
        if kind != "id":
            self.fail("expected %s, found %s" % (what, _show(value)), pos)
        return value, pos

    # -- grammar -----------------------------------------------------------
    def scene(self):
        roots = []
        while self.peek()[0] != "eof":
            node = self.statement(self.next(), 0)
            if node is not None:
                roots.append(node)
        return roots

    def statement(self, token, depth):
        """A node, ``DEF name node``, ``USE name``, ``NULL``, or a skipped PROTO/ROUTE."""
        kind, value, pos = token
        if depth > MAX_DEPTH:
            self.fail("nodes are nested more than %d levels deep" % MAX_DEPTH, pos)
        if kind != "id":
            self.fail("expected a node, found %s" % _show(value), pos)
        if value == "DEF":
            name, _ = self.expect_id("a name after DEF")
            node = self.statement(self.next(), depth + 1)
            if node is not None:
                self.defs[name] = node
            return node
        if value == "USE":
            name, where = self.expect_id("a name after USE")
            if name in self.defs:
                return self.defs[name]
            if name in self.skipped_defs:
                return None
            self.fail("USE %s, but no node before it is named DEF %s" % (name, name), where)
        if value == "NULL":
            return None
        if value in ("PROTO", "EXTERNPROTO"):
            self.expect_id("a name after %s" % value)
            self.expect_punct("[", value)
            self.skip_nested("[", depth)
            if value == "PROTO":
                self.expect_punct("{", value)
                self.skip_nested("{", depth)
            else:
                self.skip_value(depth)
            return None
        if value == "ROUTE":
            for what in ("a source after ROUTE", "TO", "a destination after TO"):
                self.expect_id(what)
            return None
        return self.node(value, pos, depth)

    def expect_punct(self, char, after):
        kind, value, pos = self.next()
        if kind != "punct" or value != char:
            self.fail("expected '%s' after %s, found %s" % (char, after, _show(value)), pos)

    def node(self, type_, pos, depth):
        self.expect_punct("{", type_)
        fields = _FIELDS.get(type_)
        if fields is None:
            self.skipped[type_] = self.skipped.get(type_, 0) + 1
            self.skip_nested("{", depth)
            return _Node(type_, pos, skipped=True)
        node = _Node(type_, pos)
        while True:
            token = self.next()
            kind, value, where = token
            if kind == "punct" and value == "}":
                return node
            if kind == "eof":
                self.fail("file ends inside the %s node that starts at line %d"
                          % (type_, self.line(pos)), where)
            if kind != "id":
                self.fail("expected a field name or a node inside %s, found %s"
                          % (type_, _show(value)), where)
            if value in ("DEF", "USE", "PROTO", "EXTERNPROTO", "ROUTE") or self.peek_is("{"):
                child = self.statement(token, depth + 1)   # VRML 1.0 child node
                if child is not None:
                    node.children.append(child)
                continue
            spec = fields.get(value)
            if spec is None:
                self.skip_value(depth)
                continue
            result = self.field(value, spec, depth)
            if spec == "nodes":
                node.children.extend(result)
            elif result is not None:
                node.fields[value] = result

    def field(self, name, spec, depth):
        kind, value, pos = self.peek()
        if kind == "id" and value == "IS":
            self.next()
            self.expect_id("a name after IS")
            return None
        if isinstance(spec, int):
            values = np.array([self.number(name) for _ in range(spec)])
            if not np.isfinite(values).all():
                self.fail("%s has a NaN or infinite value" % name, pos)
            return values
        if spec == "int":
            return int(self.number(name, integer=True))
        if spec == "bool":
            kind, value, pos = self.next()
            if value in ("TRUE", "1"):
                return True
            if value in ("FALSE", "0"):
                return False
            self.fail("expected TRUE or FALSE for %s, found %s" % (name, _show(value)), pos)
        if spec == "node":
            return self.statement(self.next(), depth + 1)
        if spec == "nodes":
            if not self.peek_is("["):
                child = self.statement(self.next(), depth + 1)
                return [] if child is None else [child]
            self.next()
            children = []
            while True:
                token = self.next()
                if token[0] == "punct" and token[1] == "]":
                    return children
                if token[0] == "eof":
                    self.fail("file ends inside the %s list that starts at line %d"
                              % (name, self.line(pos)), token[2])
                child = self.statement(token, depth + 1)
                if child is not None:
                    children.append(child)
        return self.number_list(name, integer=(spec == "ints"), per=(3 if spec == "points" else 1))

    def number(self, name, integer=False):
        kind, value, pos = self.next()
        if kind == "num" or (kind == "id" and value.lower() in ("nan", "inf", "-inf")):
            try:
                return _to_int(value) if integer else float(value)
            except ValueError:
                pass
        self.fail("expected %s for %s, found %s"
                  % ("an integer" if integer else "a number", name, _show(value)), pos)

    def number_list(self, name, integer, per):
        """An MF number field ``[ ... ]`` or a single value -> _List."""
        kind, value, pos = self.next()
        if kind == "punct" and value == "[":
            start = self.pos
            end, content = self.list_text(start, pos)
            self.pos = end + 1
            values = _convert(content, integer)
            if values is None:
                self._raise_bad_number(content, start, integer, name)
            result = _List(values, start, True)
        elif kind == "num":
            self._peeked = (kind, value, pos)
            values = [self.number(name, integer) for _ in range(per)]
            result = _List(np.array(values, dtype=np.int64 if integer else np.float64), pos, False)
        else:
            self.fail("expected '[' or a number after %s, found %s" % (name, _show(value)), pos)
        if result.values.size % per:
            self.fail("%s has %d numbers, which is not a multiple of %d"
                      % (name, result.values.size, per), pos)
        if not integer:
            result.values = result.values.reshape(-1, 3)
            bad = ~np.isfinite(result.values).all(axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                self.fail("point %d of %s has a NaN or infinite coordinate" % (k, name),
                          self.item_pos(result, 3 * k))
        return result

    def list_text(self, start, open_pos):
        """(index of the closing ']', the list's text with comments blanked out)."""
        text = self.text
        match = _LIST_END_RE.search(text, start)
        if match is not None and match.group() == "]":
            return match.start(), text[start:match.start()]
        parts, pos = [], start
        while True:
            if match is None:
                self.fail("file ends inside the list that starts at line %d"
                          % self.line(open_pos), len(text))
            parts.append(text[pos:match.start()])
            if match.group() == "]":
                return match.start(), "".join(parts)
            eol = _EOL_RE.search(text, match.end())
            pos = eol.start() if eol else len(text)
            parts.append(" " * (pos - match.start()))
            match = _LIST_END_RE.search(text, pos)

    def item_pos(self, lst, k):
        """Position in the text of the k-th number of a _List."""
        if not lst.bracketed:
            return lst.pos
        content = self.list_text(lst.pos, lst.pos)[1]
        words = list(_WORD_RE.finditer(content))
        if len(words) != lst.values.size:      # the list was read with the fused-number regex
            words = list(_NUM_RE.finditer(content))
        return lst.pos + (words[k].start() if k < len(words) else 0)

    def _raise_bad_number(self, content, start, integer, name):
        for word in _WORD_RE.finditer(content):
            token = word.group()
            if _NUM_RE.sub("", token):
                self.fail("expected a number in %s, found %s" % (name, _show(token)),
                          start + word.start())
            for number in _NUM_RE.findall(token):
                try:
                    if not integer:
                        float(number)
                    elif abs(_to_int(number)) >= 1 << 62:
                        raise ValueError
                except ValueError:
                    self.fail("%s must hold %s, found %s" % (
                        name, "integers of sensible size" if integer else "decimal numbers",
                        _show(number)), start + word.start())
        self.fail("cannot read the numbers of %s" % name, start)

    def skip_value(self, depth):
        """Skip the value of a field this reader does not use."""
        kind, value, pos = self.peek()
        if kind == "num":
            while self.peek()[0] == "num":
                self.next()
        elif kind == "str":
            self.next()
        elif kind == "punct" and value == "[":
            self.next()
            self.skip_nested("[", depth)
        elif kind == "punct" and value == "(":      # VRML 1.0 bit mask: ( A | B )
            self.next()
            while True:
                kind, value, where = self.next()
                if kind == "eof":
                    self.fail("file ends inside '(' that starts at line %d" % self.line(pos),
                              where)
                if kind == "punct" and value == ")":
                    break
        elif kind == "id":
            if value in ("DEF", "USE", "NULL"):
                self.statement(self.next(), depth + 1)
                return
            token = self.next()
            if self.peek_is("{"):
                self.statement(token, depth + 1)
            elif value == "IS":
                self.expect_id("a name after IS")
        else:
            self.fail("expected a field value, found %s" % _show(value), pos)

    def skip_nested(self, opener, depth):
        """Skip to the bracket closing ``opener`` (just read), by regex jumps.

        Names given by ``DEF`` in the skipped text are remembered, and a
        ``DEF name Coordinate`` is read, so a later ``USE`` still works.
        """
        text, pos, stack = self.text, self.pos, [opener]
        self._peeked = None
        open_pos = pos - 1
        while stack:
            match = _SKIP_RE.search(text, pos)
            if match is None:
                self.fail("file ends inside the %s that starts at line %d"
                          % (_WHAT[stack[0]], self.line(open_pos)), len(text))
            char, pos = match.group(), match.end()
            if char in "{[":
                stack.append(char)
                if len(stack) > MAX_NESTING:
                    self.fail("brackets are nested more than %d levels deep" % MAX_NESTING,
                              match.start())
            elif char in "}]":
                if stack[-1] != _PAIRS[char]:
                    self.fail("'%s' does not match the '%s' before it" % (char, stack[-1]),
                              match.start())
                stack.pop()
            elif char == '"':
                string = _STR_RE.match(text, match.start())
                if string is None:
                    self.fail("unterminated string", match.start())
                pos = string.end()
            elif char == "#":
                eol = _EOL_RE.search(text, pos)
                pos = eol.start() if eol else len(text)
            else:
                pos = self._skipped_def(match.start(), pos, depth)
        self.pos = pos

    def _skipped_def(self, start, pos, depth):
        match = _DEF_RE.match(self.text, start)
        if match is None:
            return pos
        self.skipped_defs.add(match.group("name"))
        if match.group("type") is None:
            return match.end("name")
        self.pos, self._peeked = match.end("type"), None
        try:
            node = self.node(match.group("type"), match.start("type"), depth + 1)
        except MeshReadError:
            return match.end("name")
        finally:
            self._peeked = None
        self.defs[match.group("name")] = node
        return self.pos


def _convert(content, integer):
    """Numbers of a list's text -> 1-D array, or None if they cannot all be read."""
    words = content.replace(",", " ").split()
    try:
        return np.array(list(map(int if integer else float, words)),
                        dtype=np.int64 if integer else np.float64)
    except (ValueError, OverflowError):
        pass
    found = _NUM_RE.findall(content)
    if _NUM_RE.sub(" ", content).replace(",", " ").split():
        return None
    try:
        return np.array([_to_int(t) for t in found] if integer else list(map(float, found)),
                        dtype=np.int64 if integer else np.float64)
    except (ValueError, OverflowError):
        return None


def _to_int(token):
    if "x" in token or "X" in token:
        return int(token, 16)
    return int(token)


def _show(token):
    text = str(token)
    return repr(text if len(text) <= 30 else text[:27] + "...")

"""Every G-code program a test session wrote, read back through rs274 and held to its limits.

Issue 14: "no G-code line written by any test leaves its profile's limits (checked by
reading programs back through rs274)".  ``conftest.py`` calls :func:`check_tree` on the
session's temporary folder (every ``tmp_path`` and ``tmp_path_factory`` folder, and the
``TMPDIR`` the FreeCAD suites run with) when the session ends.

A program is a file there whose first line starts with ``(MicroPattern``.  Its limits
come from its own header line ``(machine limits: X[lo, hi] ... B[lo, hi] C[lo, hi] ...)``;
for a built-in profile they are also read from ``resources/machines/NAME.json``, and the
header must agree with that file.  LinuxCNC's interpreter (``rs274 -g``) expands the
program, canned cycles included, into the moves a controller makes; every end point of
every move must lie within the limits (3+2 programs: X, Y, Z and the rotaries; TCP
programs, whose X/Y/Z are part coordinates: the rotaries).  The Fanuc-style ``tcp``
dialect is read with ``G43.4`` taken as ``G43`` (rs274 does not know it; the positions
it reports are the words either way).

Nothing here imports the package: the check does not trust the code it checks.
"""

import json
import math
import os
import re
import shutil
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MACHINES = os.path.join(ROOT, "resources", "machines")
EXTENSIONS = (".ngc", ".nc", ".gcode", ".tap")
#: rs274 prints 4 decimals; the program's own words may have more.
SLACK = 1e-3

_MOVE = re.compile(r"^\s*\d+\s+N\S*\s+(STRAIGHT_TRAVERSE|STRAIGHT_FEED|ARC_FEED)\((.*)\)\s*$")
_RANGE = re.compile(r"([A-Z])\[([^,\]]+), ([^\]]+)\]")
_AXES = "XYZABC"


def header_facts(text):
    """(profile name, {letter: (lo, hi)}, tcp) from a program's header comments."""
    name, limits, tcp = None, None, False
    for line in text.splitlines()[:40]:
        if line.startswith("(machine profile: "):
            name = line[len("(machine profile: "):].split(" - ")[0].strip()
        elif line.startswith("(machine limits: "):
            limits = {m.group(1): (float(m.group(2)), float(m.group(3)))
                      for m in _RANGE.finditer(line)}
            tcp = "[TCP]" in line
    return name, limits, tcp


def builtin_limits(name):
    """{letter: (lo, hi)} of a built-in profile's own JSON file, or None."""
    path = os.path.join(MACHINES, "%s.json" % name)
    if not name or not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as handle:
        data = json.load(handle)
    out = {}
    for group in ("limits", "linear_limits"):
        for letter, pair in (data.get(group) or {}).items():
            out[letter] = tuple(-math.inf if v is None and i == 0 else
                                math.inf if v is None else float(v)
                                for i, v in enumerate(pair))
    return out


def moves(path, rs274):
    """[(line number, name, (x, y, z, a, b, c))] of rs274's reading of ``path``."""
    with open(path, encoding="utf-8", errors="replace") as handle:
        text = handle.read()
    with tempfile.TemporaryDirectory(prefix="micropattern-limits-") as work:
        copy = os.path.join(work, "program.ngc")
        with open(copy, "w", encoding="utf-8") as handle:
            handle.write(text.replace("G43.4", "G43"))
        proc = subprocess.run([rs274, "-g", copy], stdin=subprocess.DEVNULL, cwd=work,
                              capture_output=True, text=True, timeout=600)
    out = []
    for line in proc.stdout.splitlines():
        m = _MOVE.match(line)
        if m:
            args = [a.strip() for a in m.group(2).split(",")]
            if m.group(1) == "ARC_FEED":      # (first end, second end, ..., z, a, b, c)
                vals = [float(args[0]), float(args[1])] + [float(a) for a in args[-4:]]
            else:
                vals = [float(a) for a in args[:6]]
            out.append((int(line.split()[0]), m.group(1), tuple(vals)))
    if proc.returncode != 0 and not out:
        raise RuntimeError("rs274 rejected %s: %s" % (path, proc.stderr.strip()[-300:]))
    return out


def check_program(path, rs274):
    """Problems (list of str) of one program: limits missing, disagreeing, or left."""
    with open(path, encoding="utf-8", errors="replace") as handle:
        text = handle.read()
    name, limits, tcp = header_facts(text)
    if limits is None:
        return ["%s: no '(machine limits: ...)' header line" % path]
    problems = []
    own = builtin_limits(name)
    if own is not None:
        for letter, (lo, hi) in limits.items():
            if letter in own and own[letter] != (lo, hi):
                problems.append("%s: header limits %s[%g, %g] differ from profile %s's file "
                                "%s" % (path, letter, lo, hi, name, own[letter]))
    checked = {k: v for k, v in limits.items() if not (tcp and k in "XYZ")}
    for number, call, pos in moves(path, rs274):
        for letter, (lo, hi) in checked.items():
            if letter not in _AXES:
                continue
            value = pos[_AXES.index(letter)]
            if not lo - SLACK <= value <= hi + SLACK:
                problems.append("%s: rs274 call %d (%s) moves %s to %g, outside [%g, %g] of "
                                "profile %s" % (path, number, call, letter, value, lo, hi, name))
                break
        if len(problems) > 5:
            break
    return problems


def programs_under(folder):
    """Paths of the MicroPattern programs in ``folder`` and below, sorted."""
    found = []
    for base, _dirs, files in os.walk(folder):
        for f in files:
            if not f.lower().endswith(EXTENSIONS):
                continue
            path = os.path.join(base, f)
            try:
                with open(path, "rb") as handle:
                    first = handle.read(14)
            except OSError:
                continue
            if first.startswith(b"(MicroPattern"):
                found.append(path)
    return sorted(found)


def check_tree(folder):
    """(number of programs, problems) for every program under ``folder``."""
    rs274 = shutil.which("rs274")
    paths = programs_under(folder)
    if not paths:
        return 0, []
    if rs274 is None:
        return len(paths), ["rs274 is not installed (apt-get install linuxcnc-uspace): the "
                            "%d programs written were not read back" % len(paths)]
    problems = []
    for path in paths:
        try:
            problems.extend(check_program(path, rs274))
        except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
            problems.append("%s: %s" % (path, exc))
    return len(paths), problems

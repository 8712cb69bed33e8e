"""Formatting neutral G-code moves in a dialect (the post-processor half of ``gcode``).

:mod:`.gcode_moves` plans a program as a list of move records (tuples whose first
item is the kind); :class:`Post` prints them for one dialect, the way FreeCAD CAM
separates path generation from its post-processors.  Kinds::

    ("comment", text)                 ("start",)            safe start block
    ("blend", tolerance_mm)           ("tool", number)      T M6 and G43 H
    ("spindle", rpm)                  ("spindle_off",)
    ("dwell", seconds)                ("end",)              M2
    ("rapid", ((letter, value), ...))                       G0
    ("feed", ((letter, value), ...), feed_mm_min)           G1
    ("cycle", code, ((letter, value), ...), dwell_s, peck_mm, feed_mm_min)   G98 G81/2/3
    ("cycle_repeat", ((letter, value), ...))                the next hole of a cycle
    ("cycle_cancel",)                                       G80
    ("tcp", on)                       TCP on/off: the dialect's blocks
    ("output", on, synced, number)    digital output: M64/M65 (immediate), M62/M63 (synced)

Axis words and G64 P have ``decimals`` places; feeds and dwells 3, the spindle 1.
"""

#: TCP on/off blocks per TCP dialect (docs/kinematics.md, "LinuxCNC program rules").
TCP_SWITCH = {
    "linuxcnc-tcp": (("M68 E3 Q1", "M66 E0 L0"), ("M68 E3 Q0", "M66 E0 L0")),
    "tcp": (("G43.4 H{tool}",), ("G49",)),
}


class NumberFormat:
    """A number with at most ``decimals`` places, trailing zeros and -0 removed."""

    def __init__(self, decimals):
        self.d = decimals

    def __call__(self, value):
        text = "%.*f" % (self.d, value)
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        if text in ("-0", ""):
            text = "0"
        return text


def comment(text):
    """A LinuxCNC comment: no nested parentheses, no msg/debug/print/log prefixes."""
    clean = str(text).replace("(", "[").replace(")", "]").replace("\n", " ")
    low = clean.strip().lower()
    for word in ("msg,", "debug,", "print,", "log,", "logopen,", "logappend,", "logclose"):
        if low.startswith(word):
            clean = "- " + clean
    return "(" + clean + ")"


class Post:
    """Prints move records for ``dialect`` ("linuxcnc", "linuxcnc-tcp" or "tcp")."""

    def __init__(self, dialect, decimals, tool):
        self.dialect = dialect
        self.tool = tool
        self.fmt = NumberFormat(decimals)
        self.f3 = NumberFormat(3)

    def lines(self, moves):
        """The program lines (without newlines) of a list of move records."""
        out = []
        for move in moves:
            out.extend(getattr(self, "_" + move[0])(*move[1:]))
        return out

    def _axes(self, axes):
        return " ".join("%s%s" % (letter, self.fmt(value)) for letter, value in axes)

    def _comment(self, text):
        return [comment(text)]

    def _start(self):
        return ["G17 G21 G40 G49 G54 G80 G90 G94"]

    def _blend(self, tolerance):
        return ["G64 P%s" % self.fmt(tolerance)]

    def _tool(self, number):
        return ["T%d M6" % number, "G43 H%d" % number]

    def _spindle(self, rpm):
        return ["S%s M3" % NumberFormat(1)(rpm)]

    def _spindle_off(self):
        return ["M5"]

    def _dwell(self, seconds):
        return ["G4 P%s" % self.f3(seconds)]

    def _end(self):
        return ["M2"]

    def _rapid(self, axes):
        return ["G0 %s" % self._axes(axes)]

    def _feed(self, axes, feed):
        return ["G1 %s F%s" % (self._axes(axes), self.f3(feed))]

    def _cycle(self, code, axes, dwell, peck, feed):
        extra = {"G81": "", "G82": " P%s" % self.f3(dwell),
                 "G83": " Q%s" % self.fmt(peck)}[code]
        return ["G98 %s %s%s F%s" % (code, self._axes(axes), extra, self.f3(feed))]

    def _cycle_repeat(self, axes):
        return [self._axes(axes)]

    def _cycle_cancel(self):
        return ["G80"]

    def _tcp(self, on):
        blocks = TCP_SWITCH[self.dialect][0 if on else 1]
        return [blk.format(tool=self.tool) for blk in blocks]

    def _output(self, on, synced, number):
        code = ("M62" if on else "M63") if synced else ("M64" if on else "M65")
        return ["%s P%d" % (code, number)]

"""The engine's exception types.

Every error a designer can cause (a bad file, a bad setting) is one of these,
with a message that names the file or the setting and says what to fix.
"""


class MicroPatternError(Exception):
    """Base class of every error the product raises on purpose."""


class MeshReadError(MicroPatternError, ValueError):
    """A mesh file could not be read.

    ``path`` names the file, ``where`` the line (``"line 12"``) or byte
    offset (``"byte 84"``) of the problem, or ``None`` when it concerns the
    whole file.  ``str(err)`` reads ``"<path>: <problem> (at <where>)"``.
    """

    def __init__(self, path, problem, where=None):
        self.path = str(path)
        self.problem = problem
        self.where = where
        text = "%s: %s" % (self.path, problem)
        if where:
            text += " (at %s)" % where
        super().__init__(text)


class SettingsError(MicroPatternError, ValueError):
    """A pattern setting is invalid (``"pitch must be > 0 mm, got -0.2"``)."""


class TopologyError(MicroPatternError, ValueError):
    """A mesh cannot be patterned as it is (e.g. it has no triangles left)."""

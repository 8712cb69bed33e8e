"""The engine's exception types.

Every error a designer can cause (a bad file, a bad setting) is one of these,
with a message that names the file or the setting and says what to fix.
"""

import math
import numbers


class MicroPatternError(Exception):
    """Base class of every error the product raises on purpose.

    ``setting`` names the setting the error is about (``"pitch"``,
    ``"max_a"``, a texture's ``"depth"``) or is ``None``.  Messages use the
    setting's own name; a front end that calls it something else (the
    command line's ``--pitch``) adds its word from ``setting``.
    """

    def __init__(self, *args, setting=None):
        super().__init__(*args)
        self.setting = setting


def check_number(name, value, unit=None, error=MicroPatternError, setting=None, finite=True):
    """``value`` as a float, or ``error`` naming ``name``: it must be a real number (not a
    bool or a text) and, with ``finite``, not ``inf`` or ``nan``.

    ``unit`` is said in the message (``"pitch must be a number in mm, got 'x'"``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error("%s must be a number%s, got %r" % (name, " in " + unit if unit else "", value),
                    setting=setting)
    value = float(value)
    if finite and not math.isfinite(value):
        raise error("%s must be a finite number, got %r" % (name, value), setting=setting)
    return value


def check_choice(name, value, choices, error=MicroPatternError, setting=None):
    """Raise ``error("<name> must be one of <choices>, got <value>")`` unless ``value in choices``.

    Parameters
    ----------
    name : str
        What the value is, as the message says it (``"layout"``, ``"G-code dialect"``).
    value : object
    choices : sequence of str
    error : type
        A :class:`MicroPatternError` class, raised with ``setting=setting``.
    setting : str or None

    Raises
    ------
    MicroPatternError
        Of class ``error``, when ``value`` is not one of ``choices``.
    """
    if value not in choices:
        raise error("%s must be one of %s, got %r" % (name, ", ".join(choices), value),
                    setting=setting)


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

    def __reduce__(self):
        return (type(self), (self.path, self.problem, self.where))


class CadReadError(MicroPatternError):
    """A CAD file (STEP, IGES, BREP, FCStd) that OpenCASCADE or FreeCAD could not read."""


class SettingsError(MicroPatternError, ValueError):
    """A pattern setting is invalid (``"pitch must be > 0 mm, got -0.2"``)."""


class TopologyError(MicroPatternError, ValueError):
    """A mesh cannot be patterned as it is (e.g. it has no triangles left)."""

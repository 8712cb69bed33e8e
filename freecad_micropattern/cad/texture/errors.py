"""The texture's exception types (all :class:`~...engine.errors.MicroPatternError`)."""

from ...engine.errors import MicroPatternError


class TextureError(MicroPatternError):
    """A texture cannot be made as asked (bad size, pattern not on the solid, ...)."""


class TextureCancelled(TextureError):
    """The user cancelled a texture run; nothing was changed."""


class TextureCheckError(RuntimeError):
    """The textured solid failed its own checks (a bug: please report).

    ``report`` holds the figures.  A ``RuntimeError``, not a
    :class:`TextureError`: the input was fine, the result is not.
    """

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report

"""MicroPattern: uniform micro-patterns of points on CAD faces."""

from ._version import __version__  # noqa: F401  (the public version string)


def make_pattern(faces, **settings):
    """Create a parametric MicroPattern feature on faces and compute it (inside FreeCAD).

    faces: ``[(obj, ("Face1", "Face6")), ...]``; settings: the
    :class:`engine.Settings` fields (``pitch=0.35``, ``direction="x"``, ...),
    plus ``doc``, ``name`` and ``machine={"signs": ..., "offset": ...,
    "header": ...}``.  Returns the feature; raises ``MicroPatternError`` (and
    adds nothing to the document) for bad faces or settings.  FreeCAD is
    imported only here, so this package imports without it.
    """
    import sys

    from .cad import feature

    app = sys.modules.get("FreeCAD")
    view_provider = None
    if app is not None and getattr(app, "GuiUp", False):
        from .gui.view_provider import ViewProviderMicroPattern as view_provider
    return feature.make_pattern(faces, view_provider=view_provider, **settings)

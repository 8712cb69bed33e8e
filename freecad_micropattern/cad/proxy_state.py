"""What a FeaturePython proxy saves in the document: its type name and version.

FreeCAD 0.20 pickles a proxy through ``__getstate__``/``__setstate__``, 0.21
and later through ``dumps``/``loads``; both store ``{"Type", "Version"}``.
A subclass sets ``TYPE`` and ``VERSION``.  The stored class name is the
subclass's own, so documents saved before this mixin existed still open.
"""


class ProxyState:
    """Mixin: ``self.Type`` and ``self.Version`` saved with the document.

    A subclass sets ``TYPE``, ``VERSION`` and ``add_properties`` (a
    staticmethod adding the object's missing properties); ``__init__`` attaches the
    proxy to a new object, ``onDocumentRestored`` adds what an older document lacks.
    """

    TYPE = ""
    VERSION = 1

    @staticmethod
    def add_properties(obj):
        raise NotImplementedError

    def __init__(self, obj):
        self.Type = self.TYPE
        self.Version = self.VERSION
        obj.Proxy = self
        self.add_properties(obj)
        obj.Status = "not computed yet"

    def onDocumentRestored(self, obj):
        """After a document is read: ``Type`` again, and the properties a newer version added."""
        self.Type = self.TYPE
        self.add_properties(obj)

    def __getstate__(self):
        return {"Type": self.TYPE, "Version": self.VERSION}

    def __setstate__(self, state):
        state = state or {}
        if isinstance(state, str):      # a Draft-style plain type string
            state = {"Type": state}
        self.Type = state.get("Type", self.TYPE)
        self.Version = state.get("Version", self.VERSION)
        return None

    def dumps(self):
        return self.__getstate__()

    def loads(self, state):
        return self.__setstate__(state)


class StatelessViewProxy:
    """Mixin for view providers that save nothing (all their state is rebuilt in attach)."""

    def __getstate__(self):
        return None

    def __setstate__(self, state):
        return None

    def dumps(self):
        return None

    def loads(self, state):
        return None

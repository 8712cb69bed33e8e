"""Lazy export tables for package ``__init__`` modules (PEP 562).

A package lists ``{submodule: (name, ...)}`` and gets a module ``__getattr__``
that imports the submodule on the first use of a name, so importing the package
stays cheap (no FreeCAD, no scipy) and the package never imports the
submodules that import it back::

    __getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)
"""

import importlib


def lazy_exports(package, namespace, exports):
    """``(__getattr__, __dir__, __all__)`` for the package ``package`` with globals ``namespace``.

    exports: ``{submodule: (name, ...)}`` (submodules relative to the package).
    A name, once looked up, is stored in ``namespace`` so the next use is a plain
    lookup.  ``__all__`` is the sorted list of the exported names.
    """
    module_of = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name):
        module = module_of.get(name)
        if module is None:
            raise AttributeError("module %r has no attribute %r" % (package, name))
        value = getattr(importlib.import_module("." + module, package), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(list(namespace) + list(module_of))

    return __getattr__, __dir__, sorted(module_of)

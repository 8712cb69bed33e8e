"""The shape of the code: import graph, layers, module and function sizes.

Every module of ``freecad_micropattern`` is parsed (not imported) and every
import statement is read, at module level and inside functions alike, so an
import hidden in a function still counts.  See docs/architecture.md for the
layers these tests hold the code to.
"""

import ast
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = "freecad_micropattern"
ROOT = os.path.join(REPO, PACKAGE)

#: Third-party modules each layer must never import.
FORBIDDEN = {
    "engine": ("FreeCAD", "FreeCADGui", "Part", "Mesh", "MeshPart", "Points", "Path", "PathApp",
               "PySide", "PySide2", "PySide6", "pivy", "Import"),
    "cad": ("FreeCADGui", "PySide", "PySide2", "PySide6", "pivy"),
}
#: Layers each layer may import from the package (the root package is the top).
ALLOWED = {
    "engine": {"engine", "_version", "_lazy"},
    "cad": {"engine", "cad", "_version", "_lazy", "micropattern_post"},
    "micropattern_post": {"engine", "_version"},
    "gui": {"engine", "cad", "gui", "_version", "_lazy"},
    "cli": {"engine", "cad", "cli", "_version", "_lazy"},
}

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80


def _modules():
    """{dotted name: (path, is_package)} of every module of the package."""
    out = {}
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for name in files:
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            rel = os.path.relpath(path, REPO)[:-3].replace(os.sep, ".")
            is_package = rel.endswith(".__init__")
            out[rel[:-len(".__init__")] if is_package else rel] = (path, is_package)
    return out


MODULES = _modules()


def _trees():
    return {name: ast.parse(open(path, encoding="utf-8").read(), path)
            for name, (path, _) in MODULES.items()}


TREES = _trees()


def _resolve(module, node):
    """The absolute module a ``from ... import`` names (relative levels resolved)."""
    if not node.level:
        return node.module or ""
    path, is_package = MODULES[module]
    parts = module.split(".")
    base = parts if is_package else parts[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module):
    """Set of (target, lineno): package modules and outside top-level names ``module`` imports."""
    found = set()
    for node in ast.walk(TREES[module]):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.add((alias.name, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            for alias in node.names:
                sub = target + "." + alias.name
                found.add((sub if sub in MODULES else target, node.lineno))
    return found


def _graph():
    """{module: {package module it imports}}: an edge to a package means a name of its __init__."""
    graph = {}
    for module in MODULES:
        edges = set()
        for target, _ in _imports(module):
            if target.startswith(PACKAGE):
                while target not in MODULES:          # a name defined in a package __init__
                    target = target.rsplit(".", 1)[0]
                if target != module:
                    edges.add(target)
        graph[module] = edges
    return graph


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_the_import_reader_sees_imports_inside_functions():
    graph = _graph()
    # cli imports the CAD layer only inside functions (so --help stays fast): still an edge.
    assert any(_layer(t) == "cad" for m in graph if _layer(m) == "cli" for t in graph[m])
    assert len(MODULES) > 40


def test_no_two_modules_import_each_other():
    assert _cycles(_graph()) == []


def test_no_upward_edges_between_layers():
    bad = []
    for module, targets in _graph().items():
        layer = _layer(module)
        allowed = ALLOWED.get(layer)
        if allowed is None:
            continue
        for target in targets:
            if target == PACKAGE or _layer(target) not in allowed:
                bad.append("%s -> %s" % (module, target))
    assert bad == []


def test_layers_never_import_what_is_above_them():
    bad = []
    for module in MODULES:
        forbidden = FORBIDDEN.get(_layer(module), ())
        for target, line in _imports(module):
            if target.split(".")[0] in forbidden:
                bad.append("%s:%d imports %s" % (module, line, target))
    assert bad == []


def test_modules_and_functions_are_small():
    big_modules, big_functions = [], []
    for module, (path, _) in MODULES.items():
        with open(path, encoding="utf-8") as handle:
            lines = sum(1 for _ in handle)
        if lines > MAX_MODULE_LINES:
            big_modules.append("%s (%d lines)" % (module, lines))
        for node in ast.walk(TREES[module]):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    big_functions.append("%s.%s (%d lines)" % (module, node.name, length))
    assert big_modules == [] and big_functions == []


def test_no_submodule_hides_a_lazy_export():
    # Importing a submodule binds it on its package: a submodule named like one of the
    # package's lazily exported names would replace that name (engine.pattern did).
    for package in ("engine", "cad", "cad.texture"):
        tree = TREES["%s.%s" % (PACKAGE, package)]
        exports = next(ast.literal_eval(node.value) for node in ast.walk(tree)
                       if isinstance(node, ast.Assign)
                       and getattr(node.targets[0], "id", None) == "_EXPORTS")
        # {submodule: (name, ...)}: every submodule named must exist, no name may be one.
        assert all("%s.%s.%s" % (PACKAGE, package, m) in MODULES for m in exports), package
        names = [name for group in exports.values() for name in group]
        clashes = [name for name in names if "%s.%s.%s" % (PACKAGE, package, name) in MODULES]
        assert clashes == [], package


@pytest.mark.parametrize("module", ["freecad_micropattern.engine.errors",
                                    "freecad_micropattern.engine.settings"])
def test_light_modules_load_neither_scipy_nor_freecad(module):
    code = ("import sys, %s; heavy = [m for m in ('scipy', 'FreeCAD', 'matplotlib') "
            "if m in sys.modules]; print(heavy)" % module)
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"

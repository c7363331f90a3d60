"""The packages import in floors: no module imports, directly or through others, a module
that imports it back, and the engine (``continuation/``) imports nothing inside a function.

Read from the source with :mod:`ast` (nothing is imported), so the test takes milliseconds.
"""

from __future__ import annotations

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _modules(package: str) -> dict[str, str]:
    """``{dotted module name: file path}`` of every module of ``package`` (its ``__init__`` as the package)."""
    out = {}
    for folder, _, files in os.walk(os.path.join(ROOT, package)):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = os.path.join(folder, f)
    return out


def _imported(node: ast.AST, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that the import statement ``node`` in ``module`` names."""
    names = set()
    if isinstance(node, ast.Import):
        names = {a.name for a in node.names}
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        names = {prefix} | {f"{prefix}.{a.name}" for a in node.names}
    out = set()
    for name in names:
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name and name != module:
            out.add(name)
    return out


def _graph(packages):
    modules = {}
    for package in packages:
        modules.update(_modules(package))
    known = set(modules)
    top, inner = {}, {}
    for module, path in modules.items():
        tree = ast.parse(open(path, encoding="utf-8").read(), path)
        is_package = path.endswith("__init__.py")
        top[module] = set().union(*[_imported(n, module, is_package, known) for n in tree.body
                                    if isinstance(n, (ast.Import, ast.ImportFrom))] or [set()])
        inner[module] = [(n.lineno, n) for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
                         for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]
    return top, inner


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (a list of modules, first == last), or ``None``."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_engine_imports_at_the_top_of_its_files_in_floors():
    top, inner = _graph(["continuation"])
    assert _cycle({m: {d for d in deps if d.startswith("continuation")} for m, deps in top.items()}) is None
    lazy = {m: [line for line, _ in found] for m, found in inner.items() if found}
    assert lazy == {}, f"imports inside functions of continuation/: {lazy}"


# What rodnet may import inside a function: pyplot only after a backend is chosen (the CLI's
# Agg, a notebook's own), Dask only for a Dask sweep. Each such line says why in a comment.
LAZY_ALLOWED = ("matplotlib", "distributed", "dask")


def test_rodnet_imports_inside_functions_only_matplotlib_and_dask_each_with_its_reason():
    _, inner = _graph(["rodnet"])
    paths = _modules("rodnet")
    found = []
    for module, imports in inner.items():
        path = paths[module]
        lines = open(path, encoding="utf-8").read().splitlines()
        for line, node in imports:
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            allowed = all(n.split(".")[0] in LAZY_ALLOWED for n in names)
            reasoned = "#" in lines[line - 1] or "#" in lines[line - 2] or (line >= 4 and "#" in lines[line - 4])
            if not (allowed and reasoned):
                found.append(f"{module}:{line} {names}")
    assert found == [], f"imports inside functions of rodnet/: {found}"


def test_no_circle_of_top_level_imports_in_rodnet_and_the_engine():
    top, _ = _graph(["continuation", "rodnet"])
    # a package's __init__ re-exporting its modules is not a circle of its modules
    graph = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in top.items()}
    assert _cycle(graph) is None


@pytest.mark.parametrize("graph, cyclic", [({"a": {"b"}, "b": {"c"}, "c": {"a"}}, True),
                                           ({"a": {"b"}, "b": {"c"}, "c": set()}, False)])
def test_the_cycle_finder_finds_cycles(graph, cyclic):
    assert (_cycle(graph) is not None) == cyclic

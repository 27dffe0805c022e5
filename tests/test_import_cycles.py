"""The packages import each other one way, and no module of a package imports itself round.

Every ``import`` counts, also one inside a function: such an import only postpones a cycle to
the first call, where a partly initialised module can still fail. The graph is read from the
sources (``ast``), so no module is imported and a cycle is found on any path, not only on the
one a test happens to exercise.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The layers, lowest first: a package may import only the ones before it (DESIGN.md).
PACKAGES = ("threecc", "arm", "rl", "validation")

#: Cycles still being taken apart on other branches of the same change (issue 13, step 4):
#: each is allowed only with exactly these edges, and goes when its branch lands. None is left.
PENDING: set[frozenset[tuple[str, str]]] = set()


def _modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules `name` imports anywhere in its source, by their full names."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]

    def known(target: str) -> str | None:
        while target and target not in modules:
            target = target.rpartition(".")[0]
        return target or None

    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            # `from rl import snapshot` imports the module rl.snapshot; `from rl import Zone`
            # a name of rl's __init__.
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                for alias in node.names
            ]
        else:
            continue
        found |= {t for t in map(known, targets) if t is not None and t != name}
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[frozenset[tuple[str, str]]]:
    """The edges of each strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph[node]):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [
        frozenset((a, b) for a in component for b in graph[a] if b in component)
        for component in components
    ]


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import():
    graph = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p.a"}}
    assert _cycles(graph) == [frozenset({("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a")})]
    assert _cycles({"p.a": {"p.b"}, "p.b": set()}) == []


def test_imports_inside_functions_and_of_submodules_are_edges(tmp_path):
    source = "from rl import snapshot, Zone\n\ndef f():\n    from rl.env import PointingEnv\n"
    path = tmp_path / "x.py"
    path.write_text(source)
    modules = {"rl": path, "rl.snapshot": path, "rl.env": path, "rl.x": path}
    assert _imports("rl.x", path, modules) == {"rl", "rl.snapshot", "rl.env"}


def test_no_package_imports_a_higher_layer():
    upward = [
        (module, target)
        for module, targets in _graph().items()
        for target in targets
        if PACKAGES.index(target.split(".")[0]) > PACKAGES.index(module.split(".")[0])
    ]
    assert upward == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycles(package):
    cycles = [
        sorted(edges)
        for edges in _cycles(_graph())
        if next(iter(edges))[0].split(".")[0] == package and edges not in PENDING
    ]
    assert cycles == []


def test_every_pending_cycle_still_exists():
    # A cycle taken apart leaves PENDING with it, so that the allowance never outlives it.
    gone = [sorted(edges) for edges in PENDING if edges not in _cycles(_graph())]
    assert gone == [], "remove these cycles from PENDING: they no longer exist"

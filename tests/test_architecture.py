"""The layout's rules, read from the imports of ``src/safewing`` (ast, nothing is imported).

* no import cycle between modules of the package;
* nothing outside :mod:`safewing.cli` imports it or one of its modules;
* the core (``dynamics``, ``alpha``, ``sensing``, ``controllers``, ``errors``, ``barriers``,
  ``filters``) imports nothing above it (``scenarios``, ``sim``, ``results``, ``metrics``,
  ``runs``, ``campaign``, ``experiments``, ``plots``, the adapters ...).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "safewing"
CORE = ("_validate", "_version", "errors", "dynamics", "alpha", "sensing", "controllers", "barriers", "filters")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def resolve(module: str, is_package: bool, node: ast.ImportFrom) -> list[str]:
    if node.level == 0:
        base = node.module or ""
    else:
        parts = module.split(".")
        keep = len(parts) - node.level + (1 if is_package else 0)
        base = ".".join(parts[:keep] + ([node.module] if node.module else []))
    names = [f"{base}.{alias.name}" for alias in node.names]
    return [base, *names]


def internal_imports() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                candidates = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                candidates = resolve(name, path.name == "__init__.py", node)
            else:
                continue
            targets.update(c for c in candidates if c in modules and c != name)
        graph[name] = targets
    return graph


GRAPH = internal_imports()


def test_the_graph_sees_the_package():
    assert "safewing.sim" in GRAPH and "safewing.filters.safety_filter" in GRAPH
    assert "safewing.filters.qp" in GRAPH["safewing.filters.safety_filter"]


def test_no_import_cycles():
    # Package __init__ files re-export their children; an edge parent -> child is not a cycle
    # through the child's own import of a sibling, so cycles are searched between modules that
    # are not each other's package.
    def is_parent(a: str, b: str) -> bool:
        return b.startswith(a + ".")

    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(GRAPH[node]):
            if is_parent(target, node):  # a module importing its own package's __init__
                continue
            if state.get(target) == 1:
                cycle = stack[stack.index(target) :] + [target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(GRAPH):
        if node not in state:
            visit(node)


def test_nothing_imports_the_command_line():
    def in_cli(module: str) -> bool:
        return module == "safewing.cli" or module.startswith("safewing.cli.")

    importers = sorted(name for name, targets in GRAPH.items() if not in_cli(name) and any(map(in_cli, targets)))
    assert importers == ["safewing.__main__"]
    assert "safewing.cli" in GRAPH["safewing.__main__"]


@pytest.mark.parametrize("layer", CORE)
def test_the_core_imports_nothing_above_it(layer):
    allowed = {f"safewing.{name}" for name in CORE} | {"safewing"}
    for name, targets in GRAPH.items():
        if name != f"safewing.{layer}" and not name.startswith(f"safewing.{layer}."):
            continue
        above = sorted(t for t in targets if t != "safewing" and t.split(".")[1] not in CORE)
        assert not above, f"{name} imports {above}, which sit above the core ({', '.join(sorted(allowed))})"

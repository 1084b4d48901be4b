"""The layout's rules, read from the imports of ``src/safewing`` (ast, nothing is imported).

* no import cycle between modules of the package (function-local imports count);
* no two packages that import each other (function-local imports count);
* nothing outside :mod:`safewing.cli` imports it or one of its modules;
* the core (``dynamics``, ``alpha``, ``sensing``, ``missions``, ``controllers``,
  ``errors``, ``barriers``, ``filters``, ``engine``) imports nothing above it (``scenarios``,
  ``sim``, ``results``, ``metrics``, ``runs``, ``campaign``, ``experiments``, ``plots``, the
  adapters ...);
* the simulator's loop, steppers and recorders read plans, never scenarios (they do not import
  :mod:`safewing.scenarios`; only the entry points of ``sim/api.py`` build plans);
* the applications (``campaign``, ``compare``, ``experiments``, ``envs``, ``replay``, ``adapters``,
  ``cli``) stand on the public face: the documented modules of the floors below and of the
  extension tier (``sim``, ``methods``, ``executors``, ``scenarios``), and of another
  application only its package (``safewing.campaign``, not ``safewing.campaign.driver``); never
  a private module of another package (``_validate``, ``_version`` and ``_atomic``, the package-private
  helpers every floor shares, aside);
* no module calls another object's private method.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "safewing"
CORE = (
    "_validate",
    "_version",
    "errors",
    "dynamics",
    "alpha",
    "sensing",
    "missions",
    "controllers",
    "barriers",
    "filters",
    "engine",
)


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


def _type_checking_blocks(tree: ast.AST) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (annotations only, never run)."""
    hidden: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            hidden.update(id(child) for part in node.body for child in ast.walk(part))
    return hidden


def internal_imports() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        hidden = _type_checking_blocks(tree)
        for node in ast.walk(tree):
            if id(node) in hidden:
                continue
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


def _room(module: str) -> str:
    """The package (or top-level module) a module belongs to: ``safewing.sim.loop`` -> ``sim``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_no_two_packages_import_each_other():
    edges = {(_room(a), _room(b)) for a, targets in GRAPH.items() for b in targets}
    edges = {(a, b) for a, b in edges if a and b and a != b}
    both = sorted({tuple(sorted(edge)) for edge in edges if edge[::-1] in edges})
    assert not both, f"packages that import each other (function-local imports count): {both}"


@pytest.mark.parametrize("module", ["safewing.sim.loop", "safewing.sim.step", "safewing.sim.recorders"])
def test_the_simulator_reads_plans_not_scenarios(module):
    scenarios = sorted(t for t in GRAPH[module] if t == "safewing.scenarios" or t.startswith("safewing.scenarios."))
    assert not scenarios, f"{module} imports {scenarios}: it must read the Plan, never a scenario"


def test_only_the_entry_points_build_plans():
    builders = []
    for path in (PACKAGE / "sim").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and ast.unparse(node.func) in ("plan", "build.plan"):
                builders.append(path.name)
    assert set(builders) == {"api.py"}, f"plan() is called in {sorted(set(builders))}"


def test_no_module_calls_another_objects_private_method():
    calls = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
                continue
            attr, owner = node.func.attr, node.func.value
            if not attr.startswith("_") or attr.startswith("__"):
                continue
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if isinstance(owner, ast.Call) and ast.unparse(owner.func) == "super":
                continue
            calls.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {ast.unparse(node.func)}")
    assert not calls, "private methods called from outside their object: " + ", ".join(calls)


def test_import_safewing_is_light():
    # No compiled code and no process-wide setting at import: numba, the engine and the OpenMP
    # wait policy come with the first compiled step.
    import os
    import subprocess
    import sys

    code = (
        "import os, sys, safewing; "
        "print(sorted(m for m in ('numba', 'safewing.engine', 'matplotlib') if m in sys.modules), "
        "'OMP_WAIT_POLICY' in os.environ)"
    )
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "[] False"


APPLICATIONS = ("campaign", "compare", "experiments", "envs", "replay", "adapters", "cli")


@pytest.mark.parametrize("application", APPLICATIONS)
def test_applications_stand_on_the_public_face(application):
    shared = {"safewing._validate", "safewing._version", "safewing._atomic"}
    wrong = set()
    for name, targets in GRAPH.items():
        if _room(name) != application:
            continue
        for target in targets:
            room = _room(target)
            if room == application or target in shared or target == "safewing":
                continue
            private = any(part.startswith("_") for part in target.split(".")[1:])
            other_application = room in APPLICATIONS and target != f"safewing.{room}"
            if private or other_application:
                wrong.add(f"{name} -> {target}")
    assert not wrong, "applications reaching past the public face: " + ", ".join(sorted(wrong))

"""Every public name has a numpydoc docstring and a page in the API reference.

The Sphinx build (``bash .ci/docs``) renders these docstrings with numpydoc and fails on any
unresolved reference; this test fails earlier, in the ordinary test run, when a public name has
no docstring, when a callable that takes arguments documents none of them, or when a name of
``safewing.__all__`` is missing from ``docs/api.rst``.
"""

from __future__ import annotations

import enum
import importlib
import inspect
import re
from pathlib import Path

import pytest

import safewing

ROOT = Path(__file__).resolve().parents[1]
API_PAGE = ROOT / "docs" / "api.rst"

# The main modules whose public names are documented on their own pages (docs/api.rst, Modules).
MODULES = [
    "safewing.alpha",
    "safewing.barriers",
    "safewing.controllers",
    "safewing.dynamics",
    "safewing.errors",
    "safewing.filters",
    "safewing.metrics",
    "safewing.results",
    "safewing.runs",
    "safewing.scenarios",
    "safewing.sensing",
    "safewing.sensing.models",
    "safewing.sensing.worlds",
    "safewing.sim",
]
SECTIONS = ("Parameters", "Attributes", "Other Parameters")
NOT_DOCUMENTED = {"__version__"}  # a string; documented on the API page itself


def public_names(module) -> list[str]:
    """``__all__`` where defined, else the module's own public functions and classes."""
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [
        name
        for name, obj in vars(module).items()
        if not name.startswith("_")
        and (inspect.isfunction(obj) or inspect.isclass(obj))
        and getattr(obj, "__module__", None) == module.__name__
    ]


def documented_objects():
    seen = {}
    for module_name in ["safewing", *MODULES]:
        module = importlib.import_module(module_name)
        for name in public_names(module):
            if name in NOT_DOCUMENTED:
                continue
            obj = getattr(module, name)
            if inspect.ismodule(obj) or not (callable(obj) or inspect.isclass(obj)):
                continue  # constants are documented in their module's docstring
            seen.setdefault(id(obj), (f"{module_name}.{name}", obj))
    return sorted(seen.values(), key=lambda item: item[0])


OBJECTS = documented_objects()


def takes_arguments(obj) -> bool:
    """Whether calling (or constructing) ``obj`` takes any argument besides ``self``."""
    target = obj
    if inspect.isclass(obj):
        if issubclass(obj, (BaseException, enum.Enum)) or getattr(obj, "_is_protocol", False):
            return False  # exceptions take one message, enums one value; protocols are not built
        if obj.__init__ is object.__init__ and getattr(obj, "__new__", object.__new__) is object.__new__:
            return False
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):
        return False
    return any(p.name != "self" for p in signature.parameters.values())


def has_section(doc: str, sections=SECTIONS) -> bool:
    return any(re.search(rf"^\s*{name}\n\s*-{{3,}}\s*$", doc, re.MULTILINE) for name in sections)


def test_the_public_api_is_walked():
    names = {qualified for qualified, _ in OBJECTS}
    assert len(OBJECTS) >= 40
    assert {"safewing.SafetyFilter", "safewing.simulate", "safewing.TurnBarrier"} <= names


@pytest.mark.parametrize(("name", "obj"), OBJECTS, ids=[name for name, _ in OBJECTS])
def test_public_name_has_a_numpydoc_docstring(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), f"{name}: no docstring"
    summary = doc.strip().splitlines()[0]
    assert len(summary) > 10, f"{name}: the docstring's first line should say what it is, got {summary!r}"
    if takes_arguments(obj):
        assert has_section(doc), f"{name}: takes arguments, so its docstring needs a Parameters or Attributes section"


@pytest.mark.parametrize("name", [n for n in safewing.__all__ if n != "__version__"])
def test_every_curated_name_has_an_api_page(name):
    text = API_PAGE.read_text(encoding="utf-8")
    assert re.search(rf"^   {re.escape(name)}$", text, re.MULTILINE), f"{name}: missing from docs/api.rst"


def test_version_is_documented():
    assert "__version__" in API_PAGE.read_text(encoding="utf-8")


def test_the_checker_catches_a_missing_section():
    def undocumented(x, y):
        """Add two numbers together, but say nothing about them."""

    def documented(x, y):
        """Add two numbers.

        Parameters
        ----------
        x, y : float
        """

    assert takes_arguments(undocumented) and not has_section(inspect.getdoc(undocumented))
    assert has_section(inspect.getdoc(documented))


# --------------------------------------------------------------------------- generated references


#: Modules that are not imported by the package: BlueSky loads its plugin file itself (with
#: bluesky-simulator installed); docs/comparison.md documents it.
NOT_IMPORTED = {"adapters.bluesky_plugin"}


def public_modules() -> list[str]:
    """Every module of the package whose dotted path has no private part, without the CLI's."""
    import pkgutil

    names = []
    for info in pkgutil.walk_packages(safewing.__path__, "safewing."):
        parts = info.name.split(".")[1:]
        if any(part.startswith("_") for part in parts) or parts[0] == "cli" or ".".join(parts) in NOT_IMPORTED:
            continue  # private modules; the command line is documented by docs/cli.md
        names.append(".".join(parts))
    return names


def test_the_module_walk_sees_the_package():
    modules = public_modules()
    assert {"sim.loop", "campaign.report", "envs.single", "adapters.bluesky_bridge"} <= set(modules)
    assert not any(name.startswith(("cli", "_")) or "._" in name for name in modules)


@pytest.mark.parametrize("module", public_modules())
def test_every_public_module_has_an_api_page(module):
    text = API_PAGE.read_text(encoding="utf-8")
    assert re.search(rf"^   {re.escape(module)}$", text, re.MULTILINE), f"safewing.{module}: missing from docs/api.rst"


def test_every_scenario_key_is_described():
    from safewing.scenarios.io import AIRCRAFT_KEYS, FLOW_KEYS, GEOFENCE_KEYS, JSBSIM_KEYS, SECTION_KEYS
    from safewing.scenarios.keys import scenario_keys

    rows = scenario_keys()
    listed = {(row.table, row.key) for row in rows}
    expected = {(section, key) for section, keys in SECTION_KEYS.items() for key in keys}
    expected |= {("aircraft", key) for key in AIRCRAFT_KEYS} | {("flow", key) for key in FLOW_KEYS}
    expected |= {("geofence", key) for key in GEOFENCE_KEYS}
    expected |= {("vehicle.jsbsim", key) for key in JSBSIM_KEYS} | {("vehicle", "model"), ("", "name")}
    assert expected <= listed, f"keys the reference misses: {sorted(expected - listed)}"
    for row in rows:
        where = f"{row.table}.{row.key}".lstrip(".")
        assert row.type, f"{where}: no type line in its class's docstring"
        assert len(row.description.split()) >= 4, f"{where}: describe it (unit, bounds), got {row.description!r}"


def test_the_key_reader_splits_grouped_entries():
    from safewing.scenarios.keys import field_descriptions

    class Documented:
        """Something.

        Parameters
        ----------
        a, b : float
            Both lengths, m.
        c : {"x", "y"}
            A choice
            over two lines.

        Notes
        -----
        d : int
            Not a field.
        """

    found = field_descriptions(Documented)
    assert found == {
        "a": ("float", "Both lengths, m."),
        "b": ("float", "Both lengths, m."),
        "c": ('{"x", "y"}', "A choice over two lines."),
    }


def test_the_docs_typeset_maths_offline():
    pytest.importorskip("sphinx")
    import sys

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import safewing_docs
    finally:
        sys.path.remove(str(ROOT / "docs" / "_ext"))
    source = safewing_docs.mathjax_source()
    for part in safewing_docs.MATHJAX_PARTS:
        assert (source / part).exists(), part
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    match = re.search(r'^mathjax_path = "([^"]+)"', conf, re.MULTILINE)
    assert match and not match[1].startswith(("http:", "https:", "//")), "mathjax_path must be local"
    assert match[1] == f"{safewing_docs.MATHJAX_TARGET}/tex-chtml.js"


@pytest.mark.parametrize("module", public_modules())
def test_no_package_name_shadows_one_of_its_modules(module):
    # ``safewing.experiments.identify`` was the function re-exported by the package, so autodoc
    # documented the function as the module: an empty API page.
    head, _, leaf = module.rpartition(".")
    package = importlib.import_module(f"safewing.{head}" if head else "safewing")
    shadow = getattr(package, leaf, None)
    assert shadow is None or inspect.ismodule(shadow), f"safewing.{module}: the package's {leaf!r} is not the module"

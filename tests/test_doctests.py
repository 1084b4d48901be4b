"""The examples in the library's docstrings run and print what they show.

Every module of the installed package is walked (so the examples run against what ``pip
install`` put in place, not against the source tree, which ``--doctest-modules`` would import a
second time); the modules listed in :data:`WITH_EXAMPLES` must have examples.
"""

import doctest
import importlib
import pkgutil

import pytest

import safewing

WITH_EXAMPLES = {
    "safewing.engine.compiled",
    "safewing.filters.qp",
    "safewing.filters.safety_filter",
    "safewing.replay.recorder",
    "safewing.scenarios.io",
    "safewing.scenarios.checks",
}
MODULES = sorted(
    info.name
    for info in pkgutil.walk_packages(safewing.__path__, prefix="safewing.")
    if info.name != "safewing.__main__"
)


def test_the_walk_sees_the_package():
    assert WITH_EXAMPLES <= set(MODULES) and len(MODULES) > 40


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
    if name in WITH_EXAMPLES:
        assert result.attempted > 0

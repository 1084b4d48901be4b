"""The examples in the library's docstrings run and print what they show."""

import doctest
import importlib

import pytest

MODULES = [
    "safewing.engine.compiled",
    "safewing.filters.qp",
    "safewing.filters.safety_filter",
    "safewing.replay.recorder",
    "safewing.scenarios.io",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0

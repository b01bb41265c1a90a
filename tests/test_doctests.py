"""Run the docstring examples of every module of the *installed* package."""

import doctest
import importlib
import pkgutil

import pytest

import compas_pneuform

MODULES = sorted(
    name
    for _, name, _ in pkgutil.walk_packages(compas_pneuform.__path__, prefix="compas_pneuform.")
    if not name.split(".")[-1].startswith("_")
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} docstring example(s) failed in {name}"

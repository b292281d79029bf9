"""Run the examples in every module's docstrings: they are part of the specification."""

import doctest
import importlib
import pkgutil

import pytest
from test_packages import PACKAGES

MODULES = sorted(
    {f"{p}.{m.name}" for p in PACKAGES for m in pkgutil.iter_modules(importlib.import_module(p).__path__)
     if not m.ispkg}
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} doctest(s) failed in {name}"

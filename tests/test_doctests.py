"""Docstring examples run as doctests, against the installed package."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import exploratory

MODULES = sorted(m.name for m in pkgutil.walk_packages(exploratory.__path__, "exploratory."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_every_public_name_is_documented():
    for name in exploratory.__all__:
        obj = getattr(exploratory, name)
        assert obj.__doc__ and obj.__doc__.strip(), f"{name} has no docstring"

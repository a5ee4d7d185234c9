"""The refine package's front door: every name in ``__all__`` is the defining module's."""

from __future__ import annotations

import importlib

import pytest


def test_every_export_is_the_one_its_module_defines():
    package = importlib.import_module("dockrl.pipeline.refine")
    assert sorted(package.__all__) == sorted(package._EXPORTS)
    for name in package.__all__:
        module = importlib.import_module(package._EXPORTS[name])
        assert getattr(package, name) is getattr(module, name), name
        assert getattr(module, name).__module__ == module.__name__, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = package.nope

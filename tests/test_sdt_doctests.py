"""The runnable examples in the sdt_kg docstrings stay true."""
from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["sdt_kg", "sdt_kg.namespaces", "sdt_kg.store", "sdt_kg.reasoning", "sdt_kg.abox", "sdt_kg.sdt",
           "sdt_kg.action_graph", "sdt_kg.edits", "sdt_kg.validate", "sdt_kg.query_reads",
           "sdt_kg.write_behind"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0

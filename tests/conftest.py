"""Shared fixtures: a clean py_trees blackboard for every test."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import py_trees
import pytest

# The synthetic RGB-D renderer of the skill tests is shared with the behaviour tests.
sys.path.insert(0, str(Path(__file__).resolve().parent / "skills"))


@pytest.fixture(autouse=True)
def clear_blackboard() -> Iterator[None]:
    """Every test starts and ends with an empty blackboard (keys, values and clients)."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: takes minutes (whole SAPIEN episodes); deselect with -m 'not slow'")

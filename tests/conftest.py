"""Shared fixtures: a clean py_trees blackboard for every test."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import py_trees
import pytest

# The synthetic RGB-D renderer of the skill tests is shared with the behaviour tests.
sys.path.insert(0, str(Path(__file__).resolve().parent / "skills"))

# Under pytest-xdist (`make test` runs one worker per core) every worker renders on one CPU
# thread: lavapipe otherwise starts a rasteriser thread per core in every worker, and the
# workers' threads fight over the same cores (measured on 2 cores: two e2e runs at once took
# 107 s with the default threads, 80 s with one each, 99 s one after the other). Read when
# the Vulkan instance is made, so it must be set before any test creates a scene.
if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ.setdefault("LP_NUM_THREADS", "1")


@pytest.fixture(autouse=True)
def clear_blackboard() -> Iterator[None]:
    """Every test starts and ends with an empty blackboard (keys, values and clients)."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: takes minutes (whole SAPIEN episodes); deselect with -m 'not slow'")

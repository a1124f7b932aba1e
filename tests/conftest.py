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


def _shared_fixtures(item: pytest.Item) -> set[str]:
    """The module-scoped fixtures of the item's own module that it uses, as module::name."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return set()
    return {
        f"{d.baseid}::{d.argname}"
        for defs in info.name2fixturedefs.values()
        for d in defs
        if d.scope == "module" and d.baseid and item.nodeid.startswith(d.baseid)
    }


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist's ``--dist loadgroup`` (``make test``), the tests that share a
    module-scoped fixture (an episode several tests check) go to one worker, so that the
    fixture runs once: fixtures used by one test are joined into one group (union-find).
    Every other test is scheduled on its own."""
    parent: dict[str, str] = {}

    def root(name: str) -> str:
        while parent.setdefault(name, name) != name:
            name = parent[name]
        return name

    uses = [(item, sorted(_shared_fixtures(item))) for item in items]
    for _, names in uses:
        for other in names[1:]:
            parent[root(other)] = root(names[0])
    for item, names in uses:
        if names:
            item.add_marker(pytest.mark.xdist_group(root(names[0])))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: takes minutes (whole SAPIEN episodes); deselect with -m 'not slow'")

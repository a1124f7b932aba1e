"""Fixtures for tests against real SAPIEN: worlds are built once per session and reset per test."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from sim_sapien.world import SapienWorld

_WORLDS: dict[str, SapienWorld] = {}


def _world(name: str) -> SapienWorld:
    if name not in _WORLDS:
        _WORLDS[name] = SapienWorld(load_scenario(resolve_scenario(name)))
    world = _WORLDS[name]
    world.reset()
    return world


@pytest.fixture
def world_factory() -> Iterator[Callable[[str], SapienWorld]]:
    """``world_factory("damaged_building")``: the scenario's world, freshly reset."""
    yield _world


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/sim" in str(item.fspath):
            item.add_marker(pytest.mark.sim)

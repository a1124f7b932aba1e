"""Map furniture as the carry sees it: a carried board passes above a low table, never a
tall shelf; a point on a table's top is on furniture, one beside it is not."""

from __future__ import annotations

import math

from bt_envtool.scenario import MapBox
from bt_envtool.skills.map.furniture import furniture_below, on_furniture
from bt_envtool.skills.map.grid import GridSpec

GRID = GridSpec(0.0, 0.0, 0.05, width=80, height=60)  # 4 x 3 m
TABLE = MapBox(center=(1.0, 1.5), size=(0.6, 0.4, 0.45))
SHELF = MapBox(center=(3.0, 1.5), size=(0.6, 0.4, 1.2))


def test_a_board_carried_above_a_low_table_passes_over_it_and_not_over_a_tall_shelf() -> None:
    below = furniture_below(GRID, [TABLE, SHELF], load_bottom=0.6, clearance=0.08)
    assert below[GRID.world_to_cell(1.0, 1.5)]  # the table's middle
    assert below[GRID.world_to_cell(1.29, 1.5)]  # its edge cell, which the map rasterises too
    assert not below[GRID.world_to_cell(1.4, 1.5)]  # floor beside it
    assert not below[GRID.world_to_cell(3.0, 1.5)]  # the shelf stands above the load


def test_no_furniture_is_passed_above_when_the_load_is_too_low() -> None:
    assert not furniture_below(GRID, [TABLE], load_bottom=0.5, clearance=0.08).any()


def test_a_point_on_a_turned_table_is_on_furniture_and_one_beside_it_is_not() -> None:
    turned = MapBox(center=(2.0, 1.5), size=(1.0, 0.2, 0.5), yaw=math.pi / 2)  # long along y
    assert on_furniture((2.0, 1.9), [turned])
    assert not on_furniture((2.4, 1.5), [turned])
    assert not on_furniture((2.0, 1.5), [])

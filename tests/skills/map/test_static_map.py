"""The static occupancy map: walls and map boxes block, free space stays free, thin walls
leave no diagonal gap, and the ROS map_server files round-trip exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from scipy import ndimage

from bt_envtool.scenario import MapBox, Scenario, StaticMap, Wall
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.static_map import build_occupancy, load_map_server, save_map_server

EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@pytest.fixture(scope="module")
def building() -> Scenario:
    return load_scenario(resolve_scenario("damaged_building"))


def _cell(grid: GridSpec, x: float, y: float) -> tuple[int, int]:
    row, col = grid.world_to_cell(x, y)
    assert grid.in_bounds(row, col)
    return row, col


def test_grid_covers_the_floor(building: Scenario) -> None:
    grid, occupied = build_occupancy(building.map)
    assert (grid.origin_x, grid.origin_y, grid.resolution) == (0.0, 0.0, 0.05)
    assert occupied.shape == grid.shape == (160, 240)
    assert occupied.dtype == np.bool_


def test_every_wall_cell_is_occupied(building: Scenario) -> None:
    grid, occupied = build_occupancy(building.map)
    sx, sy = building.map.size
    for wall in building.map.walls:
        t = np.linspace(0.0, 1.0, 400)[:, None]
        points = (1 - t) * np.array(wall.start) + t * np.array(wall.end)
        points = np.clip(points, 0.0, [sx - 1e-6, sy - 1e-6])  # the shell lies on the floor's edge
        rows, cols, ok = grid.points_to_cells(points)
        assert ok.all()
        assert occupied[rows, cols].all(), f"a cell on {wall} is free"


def test_wall_occupies_its_thickness_and_no_more(building: Scenario) -> None:
    """The partition x = 7 (0.1 m thick) covers x in [6.95, 7.05]: exactly two cell columns."""
    grid, occupied = build_occupancy(building.map)
    row = _cell(grid, 7.0, 2.5)[0]
    cols = np.flatnonzero(occupied[row, 100:200]) + 100
    assert list(cols) == [139, 140]


def test_start_and_goal_are_free_and_boxes_occupied(building: Scenario) -> None:
    grid, occupied = build_occupancy(building.map)
    assert not occupied[_cell(grid, building.robot.x, building.robot.y)]
    assert not occupied[_cell(grid, *building.goal.position)]
    for box in building.map.boxes:
        assert occupied[_cell(grid, *box.center)]


def test_holes_and_objects_are_not_in_the_map(building: Scenario) -> None:
    grid, occupied = build_occupancy(building.map)
    assert not occupied[_cell(grid, 9.25, 6.0)]  # the hole: unknown to the robot
    assert not occupied[_cell(grid, 3.5, 5.5)]  # the pedestal


def test_rotated_box_is_rasterised_at_its_yaw() -> None:
    box = MapBox(center=(1.0, 1.0), size=(1.2, 0.2, 0.5), yaw=np.pi / 2)
    grid, occupied = build_occupancy(StaticMap(size=(2.0, 2.0), walls=(), resolution=0.1, boxes=(box,)))
    assert occupied[_cell(grid, 1.0, 1.5)]  # along the rotated long side
    assert not occupied[_cell(grid, 1.5, 1.0)]  # where the unrotated box would be


@pytest.mark.parametrize(
    ("start", "end"),
    [((1.03, 0.0), (1.03, 2.0)), ((0.0, 0.0), (2.0, 2.0)), ((0.0, 0.25), (2.0, 1.9)), ((0.0, 1.77), (2.0, 0.13))],
    ids=["vertical", "diagonal_through_corners", "shallow", "falling"],
)
def test_thin_wall_leaves_no_diagonal_gap(start: tuple[float, float], end: tuple[float, float]) -> None:
    """A 0.02 m wall on a 0.1 m grid still splits the free space, even for 8-connected motion."""
    static_map = StaticMap(size=(2.0, 2.0), walls=(Wall(start, end, thickness=0.02),), resolution=0.1)
    grid, occupied = build_occupancy(static_map)
    labels, count = ndimage.label(~occupied, structure=EIGHT_CONNECTED)
    assert count == 2
    # Cells either side of the wall's midpoint lie in different components.
    mid = (np.array(start) + np.array(end)) / 2
    normal = np.array([start[1] - end[1], end[0] - start[0]])
    normal /= np.linalg.norm(normal)
    left, right = labels[_cell(grid, *(mid + 0.3 * normal))], labels[_cell(grid, *(mid - 0.3 * normal))]
    assert left and right and left != right


def test_save_load_round_trip(tmp_path: Path, building: Scenario) -> None:
    grid, occupied = build_occupancy(building.map)
    save_map_server(tmp_path / "building.yaml", grid, occupied)
    loaded_grid, loaded = load_map_server(tmp_path / "building.yaml")
    assert loaded_grid == grid
    assert loaded.dtype == np.bool_ and np.array_equal(loaded, occupied)


def test_round_trip_with_offset_origin_from_another_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    grid = GridSpec(origin_x=-1.5, origin_y=2.25, resolution=0.1, width=7, height=5)
    occupied = np.random.default_rng(0).random(grid.shape) < 0.4
    (tmp_path / "maps").mkdir()
    save_map_server(tmp_path / "maps" / "m.yaml", grid, occupied, image_name="m_image.pgm")
    monkeypatch.chdir(tmp_path)  # the image path is relative to the YAML, not the cwd
    loaded_grid, loaded = load_map_server(Path("maps/m.yaml"))
    assert loaded_grid == grid and np.array_equal(loaded, occupied)


def test_map_server_files_follow_ros_conventions(tmp_path: Path) -> None:
    grid = GridSpec(0.0, 0.0, 0.05, width=4, height=3)
    occupied = np.zeros(grid.shape, dtype=bool)
    occupied[grid.height - 1, 0] = True  # the map's top-left cell: x = 0, y = max
    save_map_server(tmp_path / "map.yaml", grid, occupied)
    meta = yaml.safe_load((tmp_path / "map.yaml").read_text())
    assert meta["image"] == "map.pgm"
    assert meta["resolution"] == 0.05 and meta["origin"] == [0.0, 0.0, 0.0]
    assert (meta["negate"], meta["occupied_thresh"], meta["free_thresh"]) == (0, 0.65, 0.196)
    assert (tmp_path / "map.pgm").read_bytes().startswith(b"P5")
    with Image.open(tmp_path / "map.pgm") as img:
        pixels = np.asarray(img)
    assert pixels.shape == (3, 4) and pixels.dtype == np.uint8
    assert pixels[0, 0] == 0  # image top-left = map top-left, black = occupied
    assert (pixels.ravel()[1:] == 254).all()


def test_load_applies_map_server_thresholds(tmp_path: Path) -> None:
    """p = (255 - v) / 255; occupied when p > occupied_thresh (unknown grey is not occupied)."""
    Image.fromarray(np.array([[0, 80, 100, 205, 254]], dtype=np.uint8)).save(tmp_path / "t.pgm")
    meta = {"image": "t.pgm", "resolution": 0.5, "origin": [1.0, 2.0, 0.0], "negate": 0}
    meta |= {"occupied_thresh": 0.65, "free_thresh": 0.196}
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(meta))
    grid, occupied = load_map_server(tmp_path / "t.yaml")
    assert grid == GridSpec(1.0, 2.0, 0.5, width=5, height=1)
    assert occupied.tolist() == [[True, True, False, False, False]]

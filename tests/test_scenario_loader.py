"""The scenario loader: shipped scenarios load and mean what they say; broken files are refused
with one sentence naming the file, the field path and the problem."""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from bt_envtool.errors import ScenarioError, UserInputError
from bt_envtool.scenario import Hole, SceneObject, Spill
from bt_envtool.scenario_loader import load_scenario, parse_scenario, resolve_scenario, shipped_scenarios

# The first five share the damaged building's shell; issue 12 added five more layouts.
DAMAGED_BUILDING_FAMILY = ["damaged_building", "detour", "no_tool", "oil_spill", "open_corridor"]
SHIPPED = sorted(
    [*DAMAGED_BUILDING_FAMILY, "board_near_wall", "corridor_north", "goal_near_wall", "narrow_door", "spill_then_hole"]
)

# A valid scenario that uses every section; each malformed case mutates one field of it.
VALID: dict[str, Any] = {
    "format": 1,
    "name": "valid_case",
    "seed": 3,
    "description": "every section once",
    "map": {
        "size": [6.0, 4.0],
        "resolution": 0.05,
        "walls": [{"from": [0.0, 0.0], "to": [6.0, 0.0]}, {"from": [3.0, 0.0], "to": [3.0, 2.5], "thickness": 0.1}],
        "boxes": [{"center": [5.0, 3.0], "size": [0.6, 0.6, 0.8]}],
    },
    "robot": {"start": [1.0, 1.0, 0.0], "torso": 0.1},
    "goal": {"position": [5.0, 1.0], "tolerance": 0.3},
    "unknown": {
        "holes": [{"polygon": [[4.0, 0.5], [4.5, 0.5], [4.5, 1.5], [4.0, 1.5]], "depth": 1.0}],
        "spills": [{"polygon": [[1.0, 3.0], [2.0, 3.0], [1.5, 3.8]], "friction": 0.05, "color": [0.1, 0.1, 0.1]}],
        "objects": [
            {"name": "board", "shape": "box", "size": [0.8, 1.0, 0.03], "pose": [2.0, 2.5, 0.0, 0.0]},
            {"name": "crate", "shape": "box", "size": [0.3, 0.3, 0.3], "pose": [2.5, 1.0, 0.0, 0.3], "mass": 3.0},
        ],
    },
}

MINIMAL: dict[str, Any] = {
    "format": 1,
    "name": "minimal",
    "map": {"size": [4.0, 3.0], "walls": []},
    "robot": {"start": [1.0, 1.0, 0.0]},
    "goal": {"position": [3.0, 2.0]},
}

DELETE = object()


def _mutated(base: dict[str, Any], path: str, value: object) -> dict[str, Any]:
    """A deep copy of ``base`` with the field at ``path`` (``a.b[1].c``) set or deleted."""
    data = copy.deepcopy(base)
    keys: list[str | int] = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]
    parent: Any = data
    for key in keys[:-1]:
        parent = parent[key]
    if value is DELETE:
        del parent[keys[-1]]
    elif isinstance(parent, list) and keys[-1] == len(parent):
        parent.append(value)
    else:
        parent[keys[-1]] = value
    return data


def _write(tmp_path: Path, data: object, name: str = "case.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _pentagram(cx: float, cy: float, r: float) -> list[list[float]]:
    angles = [math.pi / 2 + k * 4 * math.pi / 5 for k in range(5)]
    return [[cx + r * math.cos(a), cy + r * math.sin(a)] for a in angles]


# --- shipped scenarios --------------------------------------------------------------
def test_shipped_scenarios_are_the_ten_assets() -> None:
    assert list(shipped_scenarios()) == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_under_its_own_name(name: str) -> None:
    path = resolve_scenario(name)
    scenario = load_scenario(path)
    assert scenario.name == name
    assert scenario.source == str(path)
    assert scenario.description


@pytest.mark.parametrize("name", DAMAGED_BUILDING_FAMILY)
def test_the_damaged_building_family_shares_its_shell(name: str) -> None:
    scenario = load_scenario(resolve_scenario(name))
    assert scenario.map.size == (12.0, 8.0)
    assert len(scenario.map.walls) == 8
    assert (scenario.robot.x, scenario.robot.y, scenario.robot.yaw) == (1.5, 2.0, 0.0)
    assert scenario.goal.position == (11.2, 6.0)


def test_damaged_building_means_what_it_says() -> None:
    s = load_scenario(resolve_scenario("damaged_building"))
    assert s.unknown.holes == (Hole(((9.0, 5.0), (9.5, 5.0), (9.5, 7.0), (9.0, 7.0)), depth=1.0),)
    assert s.unknown.spills == ()
    objects = {o.name: o for o in s.unknown.objects}
    assert list(objects) == ["pedestal", "board_a", "crate"]
    board = objects["board_a"]
    assert board.size == (0.8, 1.0, 0.03)
    assert board.pose == (3.5, 5.5, 0.45, 0.0)
    assert (board.mass, board.friction, board.static) == (2.5, 1.0, False)
    assert objects["pedestal"].static
    assert s.map.boxes[0].center == (5.0, 1.0) and s.map.boxes[0].size == (1.2, 0.6, 0.75)
    assert s.map.walls[4].start == (7.0, 0.0) and s.map.walls[4].end == (7.0, 5.0)
    assert s.map.walls[4].thickness == 0.1  # the default
    assert s.description.startswith("The paper's Figure 1")


def test_other_shipped_scenarios_mean_what_they_say() -> None:
    oil = load_scenario(resolve_scenario("oil_spill"))
    assert oil.unknown.holes == () and len(oil.unknown.spills) == 1
    assert oil.unknown.spills[0].friction == 0.02
    assert load_scenario(resolve_scenario("open_corridor")).unknown.holes == ()
    detour = load_scenario(resolve_scenario("detour"))
    assert detour.unknown.holes[0].polygon[0] == (3.6, 2.4)
    no_tool = load_scenario(resolve_scenario("no_tool"))
    assert "board_a" not in {o.name for o in no_tool.unknown.objects}
    assert {o.name: o for o in no_tool.unknown.objects}["short_board"].size == (0.5, 0.45, 0.03)


# --- defaults -----------------------------------------------------------------------
def test_defaults_are_filled(tmp_path: Path) -> None:
    data = copy.deepcopy(MINIMAL)
    data["map"]["walls"] = [{"from": [0.0, 0.0], "to": [4.0, 0.0]}]
    data["map"]["boxes"] = [{"center": [3.0, 1.0], "size": [0.4, 0.4, 0.4]}]
    data["unknown"] = {
        "holes": [{"polygon": [[2.0, 2.0], [2.5, 2.0], [2.5, 2.5]]}],
        "spills": [{"polygon": [[0.2, 2.2], [0.6, 2.2], [0.6, 2.6]]}],
        "objects": [{"name": "box_1", "shape": "box", "size": [0.2, 0.2, 0.2], "pose": [3.5, 2.5, 0.0, 0.0]}],
    }
    s = load_scenario(_write(tmp_path, data))
    assert (s.seed, s.description, s.format) == (0, "", 1)
    assert (s.map.resolution, s.map.wall_height) == (0.05, 1.2)
    assert s.map.walls[0].thickness == 0.1
    assert s.map.boxes[0].yaw == 0.0
    assert s.robot.torso == 0.0
    assert s.goal.tolerance == 0.3
    assert s.unknown.holes[0].depth == 1.0
    assert s.unknown.spills[0] == Spill(((0.2, 2.2), (0.6, 2.2), (0.6, 2.6)), friction=0.02, color=(0.08, 0.07, 0.03))
    assert s.unknown.objects[0] == SceneObject(
        "box_1", (0.2, 0.2, 0.2), (3.5, 2.5, 0.0, 0.0), "box", 2.0, 1.0, (0.70, 0.55, 0.35), False
    )


def test_minimal_file_has_no_unknown_world(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, MINIMAL))
    assert s.unknown.holes == s.unknown.spills == s.unknown.objects == ()
    assert s.map.walls == () and s.map.boxes == ()


def test_valid_case_loads(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, VALID))
    assert s.seed == 3 and s.robot.torso == 0.1 and len(s.unknown.objects) == 2


def test_unknown_fields_are_accepted_and_logged(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    data = _mutated(VALID, "unknown.objects[0].texture", "wood")
    data["extra_section"] = {"a": 1}
    with caplog.at_level(logging.DEBUG, logger="bt_envtool.scenario_loader"):
        s = load_scenario(_write(tmp_path, data))
    plain = load_scenario(_write(tmp_path, VALID, "plain.yaml"))
    assert dataclasses.replace(s, source=plain.source) == plain
    assert "unknown.objects[0].texture" in caplog.text and "extra_section" in caplog.text


def test_parse_scenario_takes_parsed_data() -> None:
    s = parse_scenario(copy.deepcopy(MINIMAL), "<test>")
    assert s.source == "<test>" and s.name == "minimal"


def test_touching_is_not_overlapping(tmp_path: Path) -> None:
    """A start footprint touching a wall face, and a hole touching a wall, are allowed."""
    half = 0.668 / 2
    data = _mutated(VALID, "robot.start", [2.95 - half, 1.0, 0.0])  # wall x = 3, thickness 0.1
    data = _mutated(data, "unknown.objects[1].pose", [5.0, 2.0, 0.0, 0.0])  # the crate out of the way
    data = _mutated(data, "unknown.holes[0].polygon", [[3.05, 0.5], [3.6, 0.5], [3.6, 1.5], [3.05, 1.5]])
    assert load_scenario(_write(tmp_path, data)).robot.x == pytest.approx(2.95 - half)


# --- malformed files: one rule each -------------------------------------------------
MALFORMED: list[tuple[str, str, object, str, str]] = [
    # (id, mutated path, value, expected field path, message fragment)
    ("bad_format", "format", 2, "format", "must be 1"),
    ("format_bool", "format", True, "format", "must be 1"),
    ("missing_format", "format", DELETE, "format", "is required"),
    ("bad_name", "name", "Damaged Building", "name", "[a-z0-9_]+"),
    ("seed_float", "seed", 1.5, "seed", "must be an integer"),
    ("seed_bool", "seed", True, "seed", "must be an integer"),
    ("description_number", "description", 5, "description", "must be a string"),
    ("duplicate_object_names", "unknown.objects[1].name", "board", "unknown.objects[1].name", "unique"),
    ("missing_object_name", "unknown.objects[0].name", DELETE, "unknown.objects[0].name", "is required"),
    ("negative_size", "unknown.objects[1].size", [0.3, -0.3, 0.3], "unknown.objects[1].size", "positive finite"),
    ("nan_thickness", "map.walls[1].thickness", math.nan, "map.walls[1].thickness", "positive finite number, got nan"),
    ("inf_map_size", "map.size", [math.inf, 4.0], "map.size", "2 positive finite numbers"),
    ("zero_resolution", "map.resolution", 0.0, "map.resolution", "positive finite"),
    ("zero_depth", "unknown.holes[0].depth", 0, "unknown.holes[0].depth", "positive finite"),
    ("zero_mass", "unknown.objects[1].mass", 0.0, "unknown.objects[1].mass", "positive finite"),
    ("negative_wall_height", "map.wall_height", -1.2, "map.wall_height", "positive finite"),
    ("negative_tolerance", "goal.tolerance", -0.3, "goal.tolerance", "positive finite"),
    ("colour_out_of_range", "unknown.spills[0].color", [1.2, 0.0, 0.0], "unknown.spills[0].color", "in [0, 1]"),
    ("colour_two_components", "unknown.objects[0].color", [0.5, 0.5], "unknown.objects[0].color", "3 numbers"),
    ("friction_3", "unknown.objects[0].friction", 3, "unknown.objects[0].friction", "in [0, 2]"),
    ("spill_friction_negative", "unknown.spills[0].friction", -0.1, "unknown.spills[0].friction", "in [0, 2]"),
    (
        "non_convex_polygon",
        "unknown.holes[0].polygon",
        [[4.0, 0.5], [4.5, 0.5], [4.2, 1.0], [4.5, 1.5], [4.0, 1.5]],
        "unknown.holes[0].polygon",
        "convex",
    ),
    ("star_polygon", "unknown.spills[0].polygon", _pentagram(1.5, 3.2, 0.4), "unknown.spills[0].polygon", "convex"),
    (
        "two_point_polygon",
        "unknown.holes[0].polygon",
        [[4.0, 0.5], [4.5, 0.5]],
        "unknown.holes[0].polygon",
        "at least 3",
    ),
    (
        "repeated_point_polygon",
        "unknown.holes[0].polygon",
        [[4.0, 0.5], [4.5, 0.5], [4.5, 0.5]],
        "unknown.holes[0].polygon",
        "at least 3 distinct points, got 2",
    ),
    (
        "collinear_polygon",
        "unknown.holes[0].polygon",
        [[4.0, 0.5], [4.2, 0.7], [4.4, 0.9]],
        "unknown.holes[0].polygon",
        "collinear",
    ),
    ("bad_polygon_point", "unknown.holes[0].polygon[1]", [4.5], "unknown.holes[0].polygon[1]", "2 finite numbers"),
    (
        "polygon_outside_floor",
        "unknown.spills[0].polygon",
        [[5.5, 3.0], [6.5, 3.0], [6.0, 3.8]],
        "unknown.spills[0].polygon",
        "inside the floor [0, 6] x [0, 4]",
    ),
    ("start_outside", "robot.start", [7.0, 1.0, 0.0], "robot.start", "inside the floor"),
    ("goal_outside", "goal.position", [5.0, -1.0], "goal.position", "inside the floor"),
    ("object_outside", "unknown.objects[0].pose", [2.0, 4.5, 0.0, 0.0], "unknown.objects[0].pose", "inside the floor"),
    ("start_on_wall", "robot.start", [2.8, 1.0, 0.0], "robot.start", "overlaps map.walls[1]"),
    ("start_rotated_onto_wall", "robot.start", [2.6, 1.5, math.pi / 4], "robot.start", "overlaps map.walls[1]"),
    (
        "start_on_hole",
        "unknown.holes[0].polygon",
        [[1.2, 1.2], [1.8, 1.2], [1.8, 1.8], [1.2, 1.8]],
        "robot.start",
        "overlaps unknown.holes[0]",
    ),
    ("start_on_object", "unknown.objects[1].pose", [1.4, 1.0, 0.0, 0.0], "robot.start", "overlaps unknown.objects[1]"),
    (
        "overlapping_holes",
        "unknown.holes[1]",
        {"polygon": [[4.2, 1.0], [4.8, 1.0], [4.8, 2.0], [4.2, 2.0]]},
        "unknown.holes[1].polygon",
        "overlaps unknown.holes[0]",
    ),
    ("missing_start", "robot.start", DELETE, "robot.start", "is required"),
    ("missing_goal_position", "goal.position", DELETE, "goal.position", "is required"),
    ("missing_map_size", "map.size", DELETE, "map.size", "is required"),
    ("missing_walls", "map.walls", DELETE, "map.walls", "is required"),
    ("missing_map", "map", DELETE, "map", "is required"),
    ("walls_not_a_list", "map.walls", "none", "map.walls", "must be a list"),
    ("wall_not_a_mapping", "map.walls[0]", [0.0, 0.0], "map.walls[0]", "must be a mapping"),
    ("string_for_number", "goal.tolerance", "abc", "goal.tolerance", "must be a positive finite number, got 'abc'"),
    ("bool_for_number", "map.resolution", True, "map.resolution", "got a boolean"),
    ("bool_in_vector", "map.boxes[0].size", [0.6, True, 0.8], "map.boxes[0].size", "3 positive finite numbers"),
    ("short_pose", "unknown.objects[0].pose", [2.0, 2.5, 0.0], "unknown.objects[0].pose", "4 finite numbers"),
    ("short_start", "robot.start", [1.0, 1.0], "robot.start", "3 finite numbers"),
    ("shape_sphere", "unknown.objects[0].shape", "sphere", "unknown.objects[0].shape", "must be 'box'"),
    ("torso_too_high", "robot.torso", 0.5, "robot.torso", "in [0, 0.31]"),
    ("static_not_bool", "unknown.objects[0].static", "yes", "unknown.objects[0].static", "true or false"),
    ("unknown_not_mapping", "unknown", [1, 2], "unknown", "must be a mapping"),
]


@pytest.mark.parametrize(
    ("path", "value", "field", "fragment"), [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED]
)
def test_malformed_file_is_refused(tmp_path: Path, path: str, value: object, field: str, fragment: str) -> None:
    file = _write(tmp_path, _mutated(VALID, path, value))
    with pytest.raises(ScenarioError) as caught:
        load_scenario(file)
    err = caught.value
    assert isinstance(err, UserInputError)
    assert (err.source, err.field) == (str(file), field)
    assert fragment in err.problem
    assert str(err).startswith(f"{file}: {field}: ")
    assert "\n" not in str(err)


def test_yaml_syntax_error(tmp_path: Path) -> None:
    file = tmp_path / "broken.yaml"
    file.write_text("format: 1\nname: [unclosed\nmap: {size: [1, 2]}\n")
    with pytest.raises(ScenarioError, match=r"broken\.yaml: is not valid YAML: .* line \d+, column \d+"):
        load_scenario(file)


def test_missing_file(tmp_path: Path) -> None:
    file = tmp_path / "nowhere.yaml"
    with pytest.raises(ScenarioError, match=r"nowhere\.yaml: file not found"):
        load_scenario(file)


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read the file"):
        load_scenario(tmp_path)  # a directory


@pytest.mark.parametrize(
    ("content", "fragment"),
    [("", "is empty"), ("- 1\n- 2\n", "must be a YAML mapping at the top level, got list")],
    ids=["empty", "top_level_list"],
)
def test_not_a_scenario_document(tmp_path: Path, content: str, fragment: str) -> None:
    file = tmp_path / "odd.yaml"
    file.write_text(content)
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        load_scenario(file)


# --- resolving names ----------------------------------------------------------------
def test_resolve_shipped_name_and_existing_path(tmp_path: Path) -> None:
    assert resolve_scenario("detour").name == "detour.yaml"
    file = _write(tmp_path, MINIMAL)
    assert resolve_scenario(str(file)) == file


def test_unknown_scenario_name_lists_shipped_names() -> None:
    with pytest.raises(ScenarioError) as caught:
        resolve_scenario("flooded_basement")
    message = str(caught.value)
    assert message.startswith("flooded_basement: unknown scenario")
    assert all(name in message for name in SHIPPED)


def test_assets_dir_can_be_overridden(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "scenarios").mkdir()
    _write(tmp_path / "scenarios", MINIMAL, "mini.yaml")
    monkeypatch.setenv("BT_ENVTOOL_ASSETS", str(tmp_path))
    assert list(shipped_scenarios()) == ["mini"]
    assert load_scenario(resolve_scenario("mini")).name == "minimal"

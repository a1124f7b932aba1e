"""The building generator (issue 11): deterministic, every file loads and is fair, and each
family has the property it is named for. Pure: no SAPIEN."""

from __future__ import annotations

import json
import re
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import LineString

from bt_envtool.cli import main
from bt_envtool.generation import FAMILIES, MANIFEST, GeneratedScenario, generate, write_suite
from bt_envtool.generation.fairness import detour_gap, fairness_problems
from bt_envtool.generation.floor import Floor, chord, component_of
from bt_envtool.generation.footprints import BoardAxis
from bt_envtool.generation.intent import Intent
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import Scenario, SceneObject
from bt_envtool.scenario_loader import load_scenario
from bt_envtool.skills.affordance.inverse_affordance import ObstructionInfo, inverse_affordance_query
from bt_envtool.skills.manipulation.grasp_geometry import GraspConfig
from bt_envtool.skills.navigation.relaxed_planner import Violation

DRAWS = 200


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[dict[str, Any], Scenario]]:
    """200 draws over all families, written and read back from disk: (manifest line, scenario)."""
    out = tmp_path_factory.mktemp("suite")
    manifest = write_suite(out, generate(11, DRAWS))
    lines = [json.loads(line) for line in manifest.read_text().splitlines()]
    return [(line, load_scenario(out / line["file"])) for line in lines]


def _of(suite: list[tuple[dict[str, Any], Scenario]], family: str) -> list[tuple[Intent, Scenario]]:
    found = [(_intent(m), s) for m, s in suite if m["family"] == family]
    assert found, f"no {family} in the suite"
    return found


def _intent(line: dict[str, Any]) -> Intent:
    return Intent.from_params(line["intended_outcome"], line["params"]["intent"])


def _axis(intent: Intent) -> tuple[np.ndarray, np.ndarray]:
    mouth, end = (np.asarray(p, dtype=float) for p in intent.corridor_axis)
    return mouth, (end - mouth) / np.linalg.norm(end - mouth)


def _spans_corridor(floor: Floor, intent: Intent, polygon: Any) -> bool:
    """The obstruction covers the corridor's whole width, wall face to wall face."""
    mouth, u = _axis(intent)
    c = np.asarray(polygon.centroid.coords[0])
    s = float((c - mouth) @ u)
    for t in (-0.1, 0.0, 0.1):  # a few cross-sections inside the obstruction
        p = mouth + (s + t * polygon.length / 4) * u
        across = np.array([-u[1], u[0]])
        line = LineString([p - 3 * across, p + 3 * across])
        free = floor.free(floor.static).intersection(line)
        piece = next(g for g in getattr(free, "geoms", (free,)) if g.distance(LineString([p, p])) < 1e-6)
        if piece.difference(polygon).length > 1e-6:
            return False
    return True


def _query(floor: Floor, intent: Intent, kind: str, index: int) -> Any:
    """The project's own affordance query for driving along the corridor over the obstruction."""
    mouth, u = _axis(intent)
    polygon = (floor.holes if kind == "hole" else floor.spills)[index]
    s = float((np.asarray(polygon.centroid.coords[0]) - mouth) @ u)
    entry, exit_ = mouth + (s - 1.0) * u, mouth + (s + 1.0) * u
    info = ObstructionInfo(0, kind, tuple(map(tuple, polygon.exterior.coords[:-1])))
    return inverse_affordance_query(info, Violation(0, 0, 1, tuple(entry), tuple(exit_)))


def test_the_same_seed_gives_the_same_bytes_and_another_seed_others(tmp_path: Path) -> None:
    first, again, other = generate(5, 14), generate(5, 14), generate(6, 14)
    assert [s.yaml_text for s in first] == [s.yaml_text for s in again]
    a, b = write_suite(tmp_path / "a", first), write_suite(tmp_path / "b", again)
    assert a.read_bytes() == b.read_bytes()
    assert all(x.yaml_text != y.yaml_text for x, y in zip(first, other, strict=True))


def test_families_are_dealt_round_robin_and_named_by_seed_and_number_only() -> None:
    scenarios = generate(3, 9, ["spill", "bridge"])
    assert [s.family for s in scenarios] == ["spill", "bridge"] * 4 + ["spill"]
    assert all(isinstance(s, GeneratedScenario) for s in scenarios)
    assert scenarios[4].name == "gen_s3_0004"  # the family is in the manifest, not the name
    assert all(re.fullmatch(r"[a-z0-9_]+", s.name) for s in scenarios)


def test_bad_requests_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown family"):
        generate(1, 2, ["bridge", "maze"])
    with pytest.raises(ValueError, match="count"):
        generate(1, 0)


def test_every_draw_loads_is_fair_and_is_labelled_by_its_family(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    assert len(suite) == DRAWS
    assert Counter(m["family"] for m, _ in suite) == Counter(
        {f: DRAWS // len(FAMILIES) + (i < DRAWS % len(FAMILIES)) for i, f in enumerate(FAMILIES)}
    )
    for line, scenario in suite:
        expected = "infeasible_no_object" if line["family"] == "unsolvable" else "reached_goal"
        assert line["intended_outcome"] == expected
        assert line["file"] == f"{line['name']}.yaml" and scenario.name == line["name"]
        intent = _intent(line)
        assert fairness_problems(Floor(scenario), intent) == [], line["name"]
        text = Path(scenario.source).read_text()
        assert "reached_goal" not in text and "infeasible" not in text and "decoy" not in text


def test_the_corridor_leaves_in_every_direction(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    assert {m["params"]["exit"] for m, _ in suite} == {"east", "north", "west", "south"}
    for line, scenario in suite:
        mouth, u = _axis(_intent(line))
        assert abs(u[0]) + abs(u[1]) == pytest.approx(1.0)  # axis-aligned
        goal = np.asarray(scenario.goal.position)
        assert (goal - mouth) @ u > 0  # the goal lies down the corridor
        assert 1.7 - 1e-9 <= line["params"]["corridor_clear"] <= 2.4 + 1e-9


@pytest.mark.parametrize(
    "family, kind", [("bridge", "hole"), ("spill", "spill"), ("clutter", "hole"), ("unsolvable", "hole")]
)
def test_the_obstruction_spans_the_corridor_wall_to_wall(
    suite: list[tuple[dict[str, Any], Scenario]], family: str, kind: str
) -> None:
    for intent, scenario in _of(suite, family):
        floor = Floor(scenario)
        shapes = floor.holes if kind == "hole" else floor.spills
        assert len(shapes) == 1 and _spans_corridor(floor, intent, shapes[0]), scenario.name
        if intent.tasks:
            board = floor.defs[intent.tasks[0].board]
            axis = BoardAxis.of(board)
            ok, why = _query(floor, intent, kind, 0).accepts(axis.length, axis.width, board.size[2], board.mass)
            assert ok, f"{scenario.name}: {why}"


def test_a_detour_leaves_a_gap_the_base_drives_through(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    for intent, scenario in _of(suite, "detour"):
        floor = Floor(scenario)
        assert not intent.tasks and intent.outcome == "reached_goal"
        assert detour_gap(floor, intent) > PR2_BASE.body_width + 0.2
        free = floor.free(floor.obstacles()).buffer(-PR2_BASE.body_radius)
        region = component_of(free, (scenario.robot.x, scenario.robot.y))
        assert region is not None and region.distance(LineString([scenario.goal.position] * 2)) < 0.3


def test_a_sequence_has_a_spill_then_a_hole_with_a_board_for_each(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    for intent, scenario in _of(suite, "sequence"):
        floor = Floor(scenario)
        mouth, u = _axis(intent)
        spill, hole = floor.spills[0], floor.holes[0]
        along = [float((np.asarray(shape.centroid.coords[0]) - mouth) @ u) for shape in (spill, hole)]
        assert along[0] < along[1]  # the hole lies further along the way
        assert _spans_corridor(floor, intent, spill) and _spans_corridor(floor, intent, hole)
        assert [(t.kind, t.index) for t in intent.tasks] == [("spill", 0), ("hole", 0)]
        assert intent.tasks[0].board != intent.tasks[1].board
        for task in intent.tasks:
            board = floor.defs[task.board]
            axis = BoardAxis.of(board)
            ok, why = _query(floor, intent, task.kind, 0).accepts(axis.length, axis.width, board.size[2], board.mass)
            assert ok, f"{scenario.name} {task.board}: {why}"


def test_a_side_rooms_board_lies_behind_a_door(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    for intent, scenario in _of(suite, "side_room"):
        floor = Floor(scenario)
        assert intent.door is not None and intent.side_room is not None
        x0, y0, x1, y1 = intent.side_room
        board = floor.defs[intent.tasks[0].board]
        assert x0 < board.pose[0] < x1 and y0 < board.pose[1] < y1
        a, b = np.asarray(intent.door.a), np.asarray(intent.door.b)
        along = (b - a) / np.linalg.norm(b - a)
        width = chord(floor.free(floor.static), intent.door.centre, (float(along[0]), float(along[1])))
        assert 1.2 - 1e-6 <= width <= 1.8 + 1e-6
        assert [name for name in floor.boards] == [intent.tasks[0].board]  # the only board


def test_an_unsolvable_buildings_boards_are_too_short_or_lie_flat(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    low = GraspConfig().min_bottom_height
    for intent, scenario in _of(suite, "unsolvable"):
        floor = Floor(scenario)
        assert intent.outcome == "infeasible_no_object" and not intent.tasks and floor.boards
        query = _query(floor, intent, "hole", 0)
        for name in floor.boards:
            board = floor.defs[name]
            axis = BoardAxis.of(board)
            flat = board.pose[2] < low
            too_short = all(
                not query.accepts(a, b, board.size[2], board.mass)[0] and a < query.min_length
                for a, b in ((axis.length, axis.width), (axis.width, axis.length))
            )
            assert flat or too_short, f"{scenario.name} {name}"
        assert sum(floor.defs[n].pose[2] < low for n in floor.boards) <= 1


def test_clutter_has_furniture_and_decoys(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    for intent, scenario in _of(suite, "clutter"):
        floor = Floor(scenario)
        objects = scenario.unknown.objects
        assert len(scenario.map.boxes) >= 2
        assert any(o.mass >= 40 and not o.static and o.size[2] > 0.3 for o in objects)
        query = _query(floor, intent, "hole", 0)
        flat = [b for b in floor.boards if floor.defs[b].pose[2] == 0]
        assert len(flat) == 1 and BoardAxis.of(floor.defs[flat[0]]).length >= query.min_length
        short = [b for b in floor.boards if max(floor.defs[b].size[:2]) < query.min_length]
        assert all(floor.pedestal_of(b) is not None for b in short)
        if query.crossing_length >= 0.4:  # long enough a hole for a short board that still fits a pedestal
            assert short, scenario.name


def test_the_cli_writes_n_files_and_a_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "suite"
    assert main(["generate", "--seed", "2", "--count", "3", "--out", str(out), "--family", "detour"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "gen_s2_0000.yaml",
        "gen_s2_0001.yaml",
        "gen_s2_0002.yaml",
        MANIFEST,
    ]
    assert len((out / MANIFEST).read_text().splitlines()) == 3
    assert "3" in capsys.readouterr().out


def test_the_cli_refuses_a_bad_family_in_one_sentence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "--seed", "2", "--count", "3", "--out", str(tmp_path), "--family", "maze"]) == 2
    err = capsys.readouterr().err
    assert "maze" in err and err.count("\n") == 1 and "Traceback" not in err
    assert main(["generate", "--seed", "2", "--count", "0", "--out", str(tmp_path)]) == 2
    assert not any(tmp_path.iterdir())


def _start_clear_of_the_stances(case: tuple[Any, Scenario]) -> bool:
    intent, fair = case
    axis = BoardAxis.of(Floor(fair).defs[intent.tasks[0].board])
    start = np.array([fair.robot.x, fair.robot.y])
    return all(np.linalg.norm(axis.stance(h) - start) > 1.5 for h in axis.headings())


def test_the_fairness_checks_catch_unfair_changes(suite: list[tuple[dict[str, Any], Scenario]]) -> None:
    # A building whose start is clear of the stances: boxes put there block the stances only.
    intent, fair = next(c for c in _of(suite, "bridge") if _start_clear_of_the_stances(c))
    floor = Floor(fair)
    tool = floor.defs[intent.tasks[0].board]
    hole = fair.unknown.holes[0]
    mouth, u = _axis(intent)
    across = np.array([-u[1], u[0]])
    pts = np.asarray(hole.polygon, dtype=float)
    pts[(pts - mouth) @ across > 0] -= 0.8 * across  # the hole leaves 0.8 m free on one side
    narrowed = replace(hole, polygon=tuple((float(x), float(y)) for x, y in pts))
    axis = BoardAxis.of(tool)
    blockers = tuple(
        SceneObject(f"block_{i}", (0.3, 0.3, 0.3), (*map(float, axis.stance(h)), 0.0, 0.0), mass=3.0)
        for i, h in enumerate(axis.headings())
    )
    cases = {
        "does not lie across the way": replace(fair, unknown=replace(fair.unknown, holes=(narrowed,))),
        "under the": _with_object(fair, replace(tool, size=(0.6, tool.size[1], tool.size[2]))),
        "from a wall": replace(
            fair, goal=replace(fair.goal, position=tuple(np.asarray(intent.corridor_axis[1]) - 0.2 * u))
        ),
        "cannot reach and stand at either end": replace(
            fair, unknown=replace(fair.unknown, objects=fair.unknown.objects + blockers)
        ),
    }
    for expected, broken in cases.items():
        problems = fairness_problems(Floor(broken), intent)
        assert any(expected in p for p in problems), (expected, problems)


def _with_object(s: Scenario, obj: Any) -> Scenario:
    objects = tuple(obj if o.name == obj.name else o for o in s.unknown.objects)
    return replace(s, unknown=replace(s.unknown, objects=objects))

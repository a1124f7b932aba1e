"""Candidate objects: a board on a pedestal is one board (not the pedestal), measured within
3 cm and 3 degrees; queries reject with reasons; views fuse into one candidate that can go
missing and be found again elsewhere."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.candidates import (
    CandidateTracker,
    ClusterConfig,
    EvaluationConfig,
    FusionConfig,
    evaluate_candidates,
    find_object_clusters,
)
from bt_envtool.skills.perception.observations import CandidateQuery, ObjectCluster
from bt_envtool.skills.perception.self_filter import robot_self_filter
from tests.skills.synthetic_frames import KINECT, Box, Scene, board_on_pedestal, head_view, room_walls, static_grid

GRID = GridSpec.covering(12.0, 8.0, 0.05)
WALLS = room_walls(12.0, 8.0)
STATIC = static_grid(GRID, WALLS)
BOARD_CENTER, BOARD_YAW = (6.0, 4.0), 0.4
CRATE = Box((8.5, 5.5, 0.175), (0.35, 0.35, 0.35))
SCENE = Scene(boxes=[*board_on_pedestal(BOARD_CENTER, BOARD_YAW), CRATE, *WALLS])


@dataclass(frozen=True)
class Query:
    """Stands in for ``affordance.AffordanceQuery`` (same fields)."""

    min_length: float = 0.7
    min_width: float = 0.6
    max_thickness: float = 0.1
    max_length: float = 1.5
    max_width: float = 1.0
    max_mass: float = 10.0
    require_flat_top: bool = True


def _view(
    angle: float, distance: float, target_z: float = 0.45, scene: Scene = SCENE, stamp: float = 0.0
) -> CameraFrame:
    base = (BOARD_CENTER[0] + distance * math.cos(angle), BOARD_CENTER[1] + distance * math.sin(angle))
    return head_view(scene, base, (BOARD_CENTER[0], BOARD_CENTER[1], target_z), stamp=stamp)


def _near(clusters: list[ObjectCluster], xy: tuple[float, float], radius: float = 0.6) -> list[ObjectCluster]:
    return [c for c in clusters if math.dist(c.center_xy, xy) < radius]


def _yaw_error(a: float, b: float) -> float:
    """Difference of two axis directions [rad], modulo pi."""
    return abs(wrap_angle(2.0 * (a - b)) / 2.0)


@pytest.mark.parametrize(("angle", "distance"), [(0.0, 1.5), (2.0, 2.0), (3.5, 2.5), (5.0, 1.8)])
def test_board_on_pedestal_is_one_board_measured_within_3cm(angle: float, distance: float) -> None:
    clusters = find_object_clusters(_view(angle, distance), GRID, STATIC)
    (board,) = _near(clusters, BOARD_CENTER)  # one object there: the board, not the pedestal
    assert board.length == pytest.approx(1.0, abs=0.03)
    assert board.width == pytest.approx(0.8, abs=0.03)
    assert board.thickness == pytest.approx(0.03, abs=0.01)
    assert math.dist(board.center_xy, BOARD_CENTER) < 0.03
    assert board.bottom_height == pytest.approx(0.45, abs=0.03)
    assert math.degrees(_yaw_error(board.yaw, BOARD_YAW)) < 3.0
    assert board.rests_on == "support" and board.support_height == pytest.approx(0.45, abs=0.02)
    assert board.flatness_rms < 0.002
    assert not board.clipped


def test_crate_on_the_floor_is_measured_and_rests_on_the_floor() -> None:
    frame = head_view(SCENE, (7.0, 4.5), (8.5, 5.5, 0.2))
    (crate,) = _near(find_object_clusters(frame, GRID, STATIC), (8.5, 5.5), 0.3)
    assert crate.rests_on == "floor"
    assert crate.thickness == pytest.approx(0.35, abs=0.02)
    assert crate.length == pytest.approx(0.35, abs=0.02) and crate.width == pytest.approx(0.35, abs=0.02)


def test_walls_and_floor_are_not_clusters() -> None:
    frame = head_view(Scene(boxes=list(WALLS)), (2.0, 2.0), (0.0, 4.0, 0.5))
    assert find_object_clusters(frame, GRID, STATIC) == []


def test_self_filter_hides_a_carried_board() -> None:
    frame = _view(0.0, 2.0)
    carried = OrientedBox((BOARD_CENTER[0], BOARD_CENTER[1], 0.465), (1.05, 1.05, 0.04), BOARD_YAW)
    pedestal_only = _near(find_object_clusters(frame, GRID, STATIC, exclude=[carried]), BOARD_CENTER)
    assert all(c.length < 0.5 for c in pedestal_only)


def test_robot_self_filter_covers_the_base_a_carried_board_and_the_arms_between() -> None:
    base = Pose2D(2.0, 3.0, 0.5)

    def world(x: float, y: float, z: float) -> tuple[float, float, float]:
        wx, wy = base.to_world((x, y))
        return (float(wx), float(wy), z)

    (body,) = robot_self_filter(base)
    assert body.contains(world(0.3, -0.3, 0.35)) and body.contains(world(-0.1, 0.2, 1.3))  # base top, head
    assert not body.contains(world(0.5, 0.0, 0.0)) and not body.contains(world(0.0, 0.0, 1.6))
    held = world(0.9, 0.0, 0.6)
    carried = OrientedBox(held, (0.8, 1.0, 0.03), base.yaw)
    boxes = robot_self_filter(base, carried)
    inside = inside_any_box(np.array([held, world(0.9, 0.55, 0.6), world(0.5, 0.3, 0.8), world(0.9, 0.0, 0.68)]), boxes)
    assert inside.all()  # the board, a gripper on its edge, a forearm, a wrist above it
    assert not inside_any_box(np.array([world(0.9, 0.0, 0.0), world(1.5, 0.0, 0.6)]), boxes).any()  # floor, beyond


def test_query_rejects_with_reasons_and_ranks_the_rest() -> None:
    board = _near(find_object_clusters(_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    crate = _near(find_object_clusters(head_view(SCENE, (7.0, 4.5), (8.5, 5.5, 0.2)), GRID, STATIC), (8.5, 5.5))[0]
    assert isinstance(Query(), CandidateQuery)

    fits = evaluate_candidates([board, crate], Query(min_length=0.3, min_width=0.3), robot_xy=(4.0, 4.0))
    assert fits.best is board
    (rejected,) = fits.rejected
    # Every failed check is named: 0.35 m thick, and 0.35^3 m^3 * 300 kg/m^3 = 12.9 kg.
    assert rejected.item is crate and rejected.codes == ("too_thick", "too_heavy")
    assert "thickness 0.350 m > max_thickness 0.100 m" in rejected.reason

    too_short = evaluate_candidates([board], Query(min_length=1.2))
    assert too_short.accepted == () and too_short.rejected[0].codes == ("too_short",)
    assert "length 1.00 m < min_length 1.20 m" in too_short.rejected[0].reason

    heavy = evaluate_candidates([board], Query(max_mass=5.0))
    assert heavy.rejected[0].codes == ("too_heavy",)  # 1.0 * 0.8 * 0.03 m^3 * 300 kg/m^3 = 7.2 kg


def test_an_object_that_fits_only_turned_round_is_accepted_turned() -> None:
    board = _near(find_object_clusters(_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    result = evaluate_candidates([board], Query(min_length=0.75, min_width=0.9, max_width=1.2))
    (scored,) = result.accepted
    assert scored.turned


def test_cost_prefers_smooth_near_supported_objects() -> None:
    base = _near(find_object_clusters(_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    rough = replace(base, flatness_rms=0.008, center_xy=(6.0, 4.5))
    far = replace(base, center_xy=(11.0, 7.0))
    on_floor = replace(base, rests_on="floor", center_xy=(6.0, 3.5))
    ranked = evaluate_candidates([rough, far, on_floor, base], Query(), robot_xy=(4.0, 4.0), config=EvaluationConfig())
    assert ranked.best is base
    costs = {id(c.item): c.cost for c in ranked.accepted}
    assert costs[id(base)] < min(costs[id(rough)], costs[id(far)], costs[id(on_floor)])
    rejected = evaluate_candidates([replace(base, flatness_rms=0.02)], Query())
    assert rejected.rejected[0].codes == ("not_flat",)


def test_views_fuse_into_one_refined_candidate() -> None:
    tracker = CandidateTracker()
    # Five poses; the first two see the board cut by the image border.
    views = [_view(0.3, 1.5, target_z=1.1), _view(1.5, 1.5, target_z=1.0)]
    views += [_view(a, d, stamp=float(i)) for i, (a, d) in enumerate([(2.5, 2.0), (4.0, 2.2), (5.5, 1.8)])]
    partial = _near(find_object_clusters(views[0], GRID, STATIC), BOARD_CENTER, 1.0)
    assert partial and partial[0].clipped and partial[0].length * partial[0].width < 0.9 * 0.8
    for frame in views:
        tracker.update(_near(find_object_clusters(frame, GRID, STATIC), BOARD_CENTER, 1.0))
    (candidate,) = tracker.candidates()
    assert candidate.views == 5 and candidate.candidate_id == 1
    assert candidate.length == pytest.approx(1.0, abs=0.03) and candidate.width == pytest.approx(0.8, abs=0.03)
    assert math.dist(candidate.center_xy, BOARD_CENTER) < 0.03
    assert math.degrees(_yaw_error(candidate.yaw, BOARD_YAW)) < 3.0


def test_a_candidate_seen_gone_goes_missing_and_is_found_again_elsewhere() -> None:
    tracker = CandidateTracker(FusionConfig())
    tracker.update(_near(find_object_clusters(_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER))
    (before,) = tracker.candidates()
    assert tracker.check_absence(_view(0.5, 2.0)) == []  # still there
    empty = Scene(boxes=[Box((6.0, 4.0, 0.225), (0.4, 0.4, 0.45), BOARD_YAW), *WALLS])  # pedestal only
    assert tracker.check_absence(_view(0.5, 2.0, scene=empty)) == [before.candidate_id]
    assert tracker.candidates() == [] and tracker.get(before.candidate_id).status == "missing"
    # The same board, now lying across somewhere else on the floor.
    moved = Scene(boxes=[Box((3.0, 6.0, 0.015), (1.0, 0.8, 0.03), 1.2), *WALLS])
    frame = head_view(moved, (1.5, 5.0), (3.0, 6.0, 0.0))
    (again,) = tracker.update(_near(find_object_clusters(frame, GRID, STATIC), (3.0, 6.0)))
    assert again.candidate_id == before.candidate_id and again.moves == 1 and again.status == "present"
    assert math.dist(again.center_xy, (3.0, 6.0)) < 0.03 and again.rests_on == "floor"


@pytest.mark.parametrize(
    ("depth", "points"),
    [
        (np.ones((480, 640), np.float32), np.full((480, 640, 3), np.nan, np.float32)),
        (np.zeros((480, 640), np.float32), np.zeros((480, 640, 3), np.float32)),
        (np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)),
    ],
    ids=["all-nan", "zero-depth", "empty"],
)
def test_bad_frames_give_no_clusters(depth: np.ndarray, points: np.ndarray, caplog: pytest.LogCaptureFixture) -> None:
    frame = CameraFrame(0.0, np.zeros((*depth.shape, 3), np.uint8), depth, points, KINECT, np.eye(4), Pose2D(0, 0))
    with caplog.at_level(logging.WARNING, logger="bt_envtool.skills.perception.candidates"):
        assert find_object_clusters(frame, GRID, STATIC) == []
    assert any("skipped" in r.getMessage() for r in caplog.records)
    assert CandidateTracker().check_absence(frame) == []


@pytest.mark.parametrize(
    "make",
    [
        lambda: ClusterConfig(voxel_size=0.0),
        lambda: ClusterConfig(floor_tol=-0.01),
        lambda: ClusterConfig(layer_fraction=1.5),
        lambda: EvaluationConfig(density=0.0),
        lambda: EvaluationConfig(w_width=-1.0),
        lambda: FusionConfig(association_distance=0.0),
        lambda: OrientedBox((0.0, 0.0, 0.0), (-1.0, 1.0, 1.0)),
    ],
)
def test_invalid_config_is_refused(make: Callable[[], object]) -> None:
    with pytest.raises(ValueError):
        make()

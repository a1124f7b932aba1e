"""The perception skills on frames rendered by SAPIEN: what a user of the executive checks.

Holes and spills are detected, told apart, tracked and reported with edges within 3 cm of
the scenario's polygons; a clean floor gives no false obstruction; a board on a pedestal is
one candidate measured within 3 cm and 3 degrees, fused over views, and a too-short board
is rejected with its reason; the scanned layer never marks unseen floor free; bad frames
give empty results. Ground truth (the scenario, ``world.object_pose``) is used for scoring
only. The robot is placed with ``world.pr2.reset`` (away from the loose objects, which it
would push) and its head aimed before each capture.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import pytest
from scipy import ndimage

from bt_envtool.geometry import (
    Pose2D,
    convex_polygons_overlap,
    points_in_convex_polygon,
    rectangle_corners,
    wrap_angle,
)
from bt_envtool.robot import CameraFrame, JointGroup
from bt_envtool.scenario import Hole, Scenario, Spill
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.affordance.inverse_affordance import ObstructionInfo, inverse_affordance_query
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.static_map import build_occupancy
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from bt_envtool.skills.navigation.relaxed_planner import Violation
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.candidate_evaluation import evaluate_candidates
from bt_envtool.skills.perception.candidate_fusion import CandidateTracker
from bt_envtool.skills.perception.clusters import find_object_clusters
from bt_envtool.skills.perception.depth_filter import filter_depth_frame
from bt_envtool.skills.perception.observations import ObjectCluster
from bt_envtool.skills.perception.obstruction_detection import detect_obstructions
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker
from bt_envtool.skills.perception.polygons import polygon_extent
from bt_envtool.skills.perception.scanned_space import update_scanned_space
from bt_envtool.skills.perception.self_filter import robot_self_filter
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld
from tests.skills.synthetic_frames import polygon_edge_error

WorldFactory = Callable[[str], SapienWorld]
Target = tuple[float, float, float]

# damaged_building / oil_spill / no_tool: the corridor obstruction spans x 9.0..9.5 across
# the corridor y 5..7, whose walls (0.1 m thick, centred on y = 5 and 7) hide its ends.
CORRIDOR_HOLE = rectangle_corners((9.25, 6.0), (0.5, 2.0), 0.0)
WALL_FACES = (5.05, 6.95)
BOARD_XY = (3.5, 5.5)
BOARD_TOP = (3.5, 5.5, 0.48)


def _view(
    world: SapienWorld, base: Pose2D, target: Target | None = None, head: tuple[float, float] | None = None
) -> CameraFrame:
    """Place the robot, aim the head (at ``target`` or to ``head`` = (pan, tilt) [rad]),
    let it settle for 1 s, render and clean the depth (as the robot does)."""
    if head is None:
        if target is None:
            raise ValueError("give a target or head angles")
        head = head_angles_to_look_at(base, target)
    world.pr2.reset(base)
    robot = SapienRobot(world)
    pan, tilt = head
    robot.set_joint_targets(JointGroup.HEAD, np.array([pan, tilt]))
    robot.step(1.0)
    frame = robot.capture_head()
    assert frame is not None
    return filter_depth_frame(frame)  # as CaptureHeadFrame does


def _facing(x: float, y: float, target: Target) -> Pose2D:
    return Pose2D(x, y, math.atan2(target[1] - y, target[0] - x))


def _assert_corridor_hole(polygon: np.ndarray) -> None:
    """x edges within 3 cm of 9.0 and 9.5; y ends within 3 cm of what can be seen.

    The opening runs under the corridor walls (y 5.0..7.0); its floor-level outline is
    visible only between the wall faces (5.05..6.95), but the pit's side walls at y = 5.0
    and 7.0 are seen below the walls' bottom edges. Either is a correct end, so an end must
    lie within 3 cm of the span between them.
    """
    xmin, ymin, xmax, ymax = polygon_extent(polygon)
    assert xmin == pytest.approx(9.0, abs=0.03) and xmax == pytest.approx(9.5, abs=0.03)
    assert 5.0 - 0.03 <= ymin <= WALL_FACES[0] + 0.03
    assert WALL_FACES[1] - 0.03 <= ymax <= 7.0 + 0.03
    # Every edge, not only the bounds (a cut corner would keep them): against the truth
    # with its ends where this estimate put them within the admissible span.
    y0, y1 = min(max(ymin, 5.0), WALL_FACES[0]), min(max(ymax, WALL_FACES[1]), 7.0)
    truth = rectangle_corners((9.25, (y0 + y1) / 2), (0.5, y1 - y0), 0.0)
    assert polygon_edge_error(polygon, truth) <= 0.03


def _yaw_error(a: float, b: float) -> float:
    """Difference [rad] of two axis directions, modulo pi (a box's yaw has no sign)."""
    return abs(wrap_angle(2.0 * (a - b)) / 2.0)


def _near(clusters: Sequence[ObjectCluster], xy: tuple[float, float], radius: float = 0.6) -> list[ObjectCluster]:
    return [c for c in clusters if math.dist(c.center_xy, xy) < radius]


def _board_truth(world: SapienWorld, name: str) -> tuple[tuple[float, float], float, float, float, float]:
    """(centre xy, yaw of the long side, length, width, top height) from ground truth."""
    pose = world.object_pose(name)
    size = next(o.size for o in world.scenario.unknown.objects if o.name == name)
    yaw = math.atan2(pose[1, 0], pose[0, 0])
    long_yaw = yaw if size[0] >= size[1] else yaw + math.pi / 2
    return (float(pose[0, 3]), float(pose[1, 3])), long_yaw, max(size[:2]), min(size[:2]), pose[2, 3] + size[2] / 2


# --- obstructions ------------------------------------------------------------------------
CLEAN_VIEWS: list[tuple[Pose2D, Target | None, tuple[float, float] | None]] = [
    (Pose2D(1.5, 2.0, 0.0), None, (0.0, 0.7)),  # the start: open room floor
    (_facing(2.6, 1.6, (5.0, 1.0, 0.0)), (4.4, 1.2, 0.0), None),  # the desk's foot
    (_facing(2.0, 5.0, (*BOARD_XY, 0.0)), (3.5, 5.5, 0.45), None),  # board on its pedestal
    (_facing(4.8, 5.5, (*BOARD_XY, 0.0)), (3.5, 5.5, 0.2), None),  # pedestal's foot, other side
    (_facing(1.8, 5.5, (0.6, 6.8, 0.0)), (0.9, 6.3, 0.0), None),  # the cabinet and a corner
    (Pose2D(6.0, 6.0, 0.0), None, (0.0, 0.6)),  # through the doorway into the corridor
    (Pose2D(9.0, 6.0, 0.0), None, (0.0, 0.5)),  # the corridor's far end and side walls
    (Pose2D(3.0, 3.0, 0.0), None, (1.2, 0.9)),  # panned far left: a shoulder in view
    (Pose2D(5.5, 4.0, -1.5), None, (0.0, 1.25)),  # steep: the base top in view
    (Pose2D(5.6, 3.0, 0.0), None, (0.5, 0.45)),  # shallow, the partition wall and its foot
]


def test_clean_floor_gives_no_obstruction_from_ten_viewpoints(world_factory: WorldFactory) -> None:
    world = world_factory("open_corridor")
    for base, target, head in CLEAN_VIEWS:
        frame = _view(world, base, target, head)
        floor = np.abs(frame.points_world[..., 2]) < 0.01
        assert floor.mean() > 0.2, f"view from {base} must show floor"
        found = detect_obstructions(frame, exclude=robot_self_filter(base))
        assert found == [], (
            f"false obstruction seen from {base}: {[(o.kind, polygon_extent(o.polygon)) for o in found]}"
        )


def test_hole_is_detected_from_two_views_tracked_and_reported_within_3cm(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    tracker = ObstructionTracker()
    views = [
        (Pose2D(6.5, 6.0, 0.0), (0.0, 0.55)),  # from the doorway, 2.5 m away
        (Pose2D(7.5, 6.0, 0.0), (0.0, 0.7)),
        (Pose2D(8.0, 5.6, 0.0), (0.0, 0.7)),
        (Pose2D(7.8, 6.3, 0.0), (-0.2, 0.8)),
    ]
    seen_in = 0
    first_report: np.ndarray | None = None
    for base, head in views:
        frame = _view(world, base, head=head)
        found = detect_obstructions(frame, exclude=robot_self_filter(base))
        assert [o.kind for o in found] in ([], ["hole"]), f"from {base}: {[o.kind for o in found]}"
        seen_in += len(found)
        tracker.update(found, base.xy, frame.stamp)
        if first_report is None and tracker.reported():
            first_report = tracker.reported()[0].polygon
    assert seen_in >= 2
    (track,) = tracker.reported()
    assert track.kind == "hole" and track.observations >= 2 and len(tracker.tracks()) == 1
    assert first_report is not None
    _assert_corridor_hole(first_report)  # right as soon as planning hears of it
    _assert_corridor_hole(track.polygon)


def test_spill_is_detected_as_a_spill_within_3cm(world_factory: WorldFactory) -> None:
    world = world_factory("oil_spill")
    visible = rectangle_corners((9.25, 6.0), (0.5, WALL_FACES[1] - WALL_FACES[0]), 0.0)
    for base, head in ((Pose2D(7.5, 6.0, 0.0), (0.0, 0.7)), (Pose2D(7.2, 5.7, 0.15), (0.0, 0.6))):
        frame = _view(world, base, head=head)
        (spill,) = detect_obstructions(frame, exclude=robot_self_filter(base))
        assert spill.kind == "spill"
        assert spill.clipped_fraction == 0.0  # the view shows all of it, so all of it must be found
        assert polygon_edge_error(spill.polygon, visible) <= 0.03  # flush with the floor: the walls hide its ends


@pytest.fixture(scope="module")
def hole_and_spill_world() -> Iterator[SapienWorld]:
    """damaged_building plus a hole and a spill side by side in the room, south of the desk's row."""
    base = load_scenario(resolve_scenario("damaged_building"))
    unknown = dataclasses.replace(
        base.unknown,
        holes=(*base.unknown.holes, Hole(((4.5, 3.0), (5.1, 3.0), (5.1, 3.8), (4.5, 3.8)), 1.0)),
        spills=(Spill(((5.4, 3.0), (6.0, 3.0), (6.0, 3.8), (5.4, 3.8))),),
    )
    scenario: Scenario = dataclasses.replace(base, name="hole_and_spill", unknown=unknown)
    yield SapienWorld(scenario)


def test_a_spill_and_a_hole_in_one_frame_are_told_apart(hole_and_spill_world: SapienWorld) -> None:
    world = hole_and_spill_world
    world.reset()
    hole_truth = np.asarray(world.scenario.unknown.holes[1].polygon)
    spill_truth = np.asarray(world.scenario.unknown.spills[0].polygon)
    for base in (Pose2D(5.25, 1.9, math.pi / 2), _facing(3.5, 3.4, (5.25, 3.4, 0.0))):
        frame = _view(world, base, (5.25, 3.4, 0.0))
        found = detect_obstructions(frame, exclude=robot_self_filter(base))
        assert sorted(o.kind for o in found) == ["hole", "spill"], f"from {base}"
        hole = next(o for o in found if o.kind == "hole")
        spill = next(o for o in found if o.kind == "spill")
        assert polygon_edge_error(hole.polygon, hole_truth) <= 0.03
        assert polygon_edge_error(spill.polygon, spill_truth) <= 0.03
        assert not convex_polygons_overlap(hole.polygon, spill.polygon)


# --- candidates ----------------------------------------------------------------------------
def test_board_on_pedestal_is_one_candidate_measured_within_3cm_and_3deg(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    grid, occupied = build_occupancy(world.scenario.map)
    base = _facing(3.5 + 2.0 * math.cos(-0.9), 5.5 + 2.0 * math.sin(-0.9), BOARD_TOP)
    frame = _view(world, base, (3.5, 5.5, 0.45))
    clusters = find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base))
    center, long_yaw, length, width, top = _board_truth(world, "board_a")
    (board,) = _near(clusters, center)  # one object there: the board, not the pedestal too
    assert board.length == pytest.approx(length, abs=0.03) and board.width == pytest.approx(width, abs=0.03)
    assert board.thickness == pytest.approx(0.03, abs=0.03)
    assert math.dist(board.center_xy, center) <= 0.03
    assert board.top_height == pytest.approx(top, abs=0.03)
    assert math.degrees(_yaw_error(board.yaw, long_yaw)) <= 3.0
    assert board.rests_on == "support" and board.support_height == pytest.approx(0.45, abs=0.03)


def test_five_views_fuse_into_one_candidate_with_refined_dimensions(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    grid, occupied = build_occupancy(world.scenario.map)
    center, long_yaw, length, width, _ = _board_truth(world, "board_a")
    # The first two stand close and aim past the board: the image border cuts it.
    views = [
        (_facing(3.5, 4.25, BOARD_TOP), (3.5, 6.6, 0.45)),
        (_facing(4.75, 5.5, BOARD_TOP), (2.4, 5.5, 0.45)),
        (_facing(1.9, 5.6, BOARD_TOP), BOARD_TOP),
        (_facing(3.5 + 2.0 * math.cos(-0.9), 5.5 + 2.0 * math.sin(-0.9), BOARD_TOP), BOARD_TOP),
        (_facing(3.5 + 1.7 * math.cos(2.4), 5.5 + 1.7 * math.sin(2.4), BOARD_TOP), BOARD_TOP),
    ]
    tracker = CandidateTracker()
    per_view: list[ObjectCluster] = []
    for base, target in views:
        frame = _view(world, base, target)
        (board,) = _near(find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base)), center)
        per_view.append(board)
        tracker.update([board])
    assert per_view[0].clipped and per_view[0].length * per_view[0].width < 0.9 * length * width
    (fused,) = tracker.candidates()
    assert fused.views == 5 and fused.candidate_id == 1
    assert fused.length == pytest.approx(length, abs=0.03) and fused.width == pytest.approx(width, abs=0.03)
    assert math.dist(fused.center_xy, center) <= 0.03
    assert math.degrees(_yaw_error(fused.yaw, long_yaw)) <= 3.0
    # Refined: at least as close to the true footprint as the worst single view.
    worst = max(abs(c.length - length) + abs(c.width - width) for c in per_view)
    assert abs(fused.length - length) + abs(fused.width - width) < worst


def test_a_board_too_short_for_the_detected_hole_is_rejected_as_too_short(world_factory: WorldFactory) -> None:
    world = world_factory("no_tool")
    grid, occupied = build_occupancy(world.scenario.map)
    # The query comes from the hole as detected, crossed straight along the corridor.
    hole_view = Pose2D(7.5, 6.0, 0.0)
    (hole,) = detect_obstructions(_view(world, hole_view, head=(0.0, 0.7)), exclude=robot_self_filter(hole_view))
    info = ObstructionInfo(1, hole.kind, tuple((float(x), float(y)) for x, y in hole.polygon))
    query = inverse_affordance_query(info, Violation(1, 0, 1, (8.7, 6.0), (9.8, 6.0)))
    assert query.min_length == pytest.approx(0.8, abs=0.03)  # 0.5 m hole + 2 x 0.15 m bearing
    base = _facing(3.5 + 2.0 * math.cos(-0.9), 5.5 + 2.0 * math.sin(-0.9), BOARD_TOP)
    frame = _view(world, base, (3.5, 5.5, 0.45))
    (short,) = _near(find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base)), BOARD_XY)
    assert short.length == pytest.approx(0.5, abs=0.03) and short.width == pytest.approx(0.45, abs=0.03)
    result = evaluate_candidates([short], query, robot_xy=(base.x, base.y))
    assert result.accepted == () and result.best is None
    (rejected,) = result.rejected
    assert "too_short" in rejected.codes
    assert f"needs {query.min_length:.2f} m along the crossing, measures {short.length:.2f} m" in rejected.reason


# --- scanned space -------------------------------------------------------------------------
def _segment_hits_box(camera: np.ndarray, points: np.ndarray, box: OrientedBox) -> np.ndarray:
    """Which segments camera -> point (N, 3) pass through the box before their end."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    rel_o = camera - np.asarray(box.center)
    d = points - camera
    o_local = np.array([c * rel_o[0] + s * rel_o[1], -s * rel_o[0] + c * rel_o[1], rel_o[2]])
    d_local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    t_in, t_out = np.zeros(len(points)), np.ones(len(points))
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            h = box.size[k] / 2
            t1, t2 = (-h - o_local[k]) / d_local[:, k], (h - o_local[k]) / d_local[:, k]
            lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
            parallel = d_local[:, k] == 0
            inside = abs(o_local[k]) <= h
            lo = np.where(parallel, np.where(inside, -np.inf, np.inf), lo)
            hi = np.where(parallel, np.where(inside, np.inf, -np.inf), hi)
            t_in, t_out = np.maximum(t_in, lo), np.minimum(t_out, hi)
    return np.asarray((t_in <= t_out) & (t_in < 1.0 - 1e-6))


def _hidden_cells(frame: CameraFrame, grid: GridSpec, occluders: Sequence[OrientedBox], max_range: float) -> np.ndarray:
    """Cells this frame provably cannot see any of: all four corners outside one side of the
    view frustum or beyond range, or in the (convex) shadow of one occluder box."""
    gx, gy = grid.cell_centers()
    half = grid.resolution / 2
    corners = [
        np.stack([gx + dx, gy + dy, np.zeros_like(gx)], axis=-1).reshape(-1, 3)
        for dx in (-half, half)
        for dy in (-half, half)
    ]
    pose = frame.camera_to_world
    k = frame.intrinsics
    cam = [(p - pose[:3, 3]) @ pose[:3, :3] for p in corners]
    hidden = np.zeros(len(corners[0]), dtype=bool)
    all_ahead = np.all([q[:, 2] > 0.05 for q in cam], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = [k.fx * q[:, 0] / q[:, 2] + k.cx for q in cam]
        v = [k.fy * q[:, 1] / q[:, 2] + k.cy for q in cam]
    for side in (
        np.all([x < 0 for x in u], axis=0),
        np.all([x > k.width for x in u], axis=0),
        np.all([y < 0 for y in v], axis=0),
        np.all([y > k.height for y in v], axis=0),
        np.all([q[:, 2] > max_range for q in cam], axis=0),
    ):
        hidden |= all_ahead & side
    hidden |= np.all([q[:, 2] <= 0.05 for q in cam], axis=0)
    camera = pose[:3, 3]
    for box in occluders:
        hidden |= np.all([_segment_hits_box(camera, p, box) for p in corners], axis=0)
    return hidden.reshape(grid.shape)


def _object_box(world: SapienWorld, name: str) -> OrientedBox:
    pose = world.object_pose(name)
    size = next(o.size for o in world.scenario.unknown.objects if o.name == name)
    return OrientedBox((pose[0, 3], pose[1, 3], pose[2, 3]), size, math.atan2(pose[1, 0], pose[0, 0]))


def _cells_overlapping(grid: GridSpec, polygon: np.ndarray, fully_inside: bool = False) -> np.ndarray:
    """Cells sharing area with a convex polygon [m] (or lying wholly inside it)."""
    gx, gy = grid.cell_centers()
    res = grid.resolution
    out = np.zeros(gx.shape, dtype=bool)
    lo, hi = polygon.min(axis=0) - res, polygon.max(axis=0) + res
    rows, cols = np.nonzero((gx >= lo[0]) & (gx <= hi[0]) & (gy >= lo[1]) & (gy <= hi[1]))
    for r, c in zip(rows, cols, strict=True):
        cell = rectangle_corners((gx[r, c], gy[r, c]), (res, res), 0.0)
        if fully_inside:
            out[r, c] = bool(points_in_convex_polygon(cell, polygon, margin=1e-9).all())
        else:
            out[r, c] = convex_polygons_overlap(cell, polygon)
    return out


def test_scanned_layer_never_marks_unseen_floor_free(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    grid, occupied = build_occupancy(world.scenario.map)
    costmap = LayeredCostmap(grid, occupied)
    objects = {name: _object_box(world, name) for name in ("pedestal", "board_a", "crate")}
    views = [
        (_facing(1.8, 3.4, (3.0, 5.0, 0.0)), (3.0, 5.0, 0.2)),  # crate in front, pedestal behind
        (_facing(2.4, 6.6, BOARD_TOP), (3.5, 5.5, 0.3)),
        (_facing(4.9, 4.4, (2.2, 4.2, 0.0)), (2.6, 4.6, 0.0)),  # pedestal and crate side by side
        (Pose2D(7.6, 6.0, 0.0), None),  # the pit
    ]
    hidden_everywhere = np.ones(grid.shape, dtype=bool)
    for base, target in views:
        frame = _view(world, base, target, None if target else (0.0, 0.6))
        update_scanned_space(costmap, frame, exclude=robot_self_filter(base))
        hidden_everywhere &= _hidden_cells(frame, grid, list(objects.values()), max_range=5.0)
    scanned = costmap.scanned
    assert scanned.sum() > 2000  # a real scan, so that what follows can fail
    # Nothing the camera cannot have seen: outside every frustum, behind the objects. The
    # Kinect's noise (about a pixel sideways at an edge, 1.4 cm deep at 3 m) may put a
    # floor point seen just beside a shadow's edge into the first cell of the shadow, so
    # the claim is made one cell inside every hidden region: a cell whose neighbours are all
    # hidden too is never scanned.
    deep_hidden = ndimage.binary_erosion(hidden_everywhere, structure=np.ones((3, 3), dtype=bool), border_value=1)
    assert not (scanned & deep_hidden).any(), np.argwhere(scanned & deep_hidden)[:5]
    # No free floor in the pit or under an object.
    assert not (scanned & _cells_overlapping(grid, CORRIDOR_HOLE)).any()
    for name in ("pedestal", "crate"):
        box = objects[name]
        # The footprint less 2.5 cm (half a cell) all round: whether a cell that shares only
        # a sliver with the object's edge holds a floor point or a side-face point depends
        # on where the object settled and on the Kinect's noise (about a pixel sideways at
        # the edge, a few millimetres deep), which moves a point beside the edge by a cm.
        core = rectangle_corners(box.center[:2], (box.size[0] - 0.05, box.size[1] - 0.05), box.yaw)
        assert not (scanned & _cells_overlapping(grid, core)).any(), name
        inside = _cells_overlapping(grid, core, fully_inside=True)
        assert inside.any() and costmap.obstacles[inside].all(), f"{name} cells must be obstacles"
    # The check above covered real shadows, not only space far outside every view.
    gx, gy = grid.cell_centers()
    near_objects = np.zeros(grid.shape, dtype=bool)
    for name in ("pedestal", "crate"):
        near_objects |= np.hypot(gx - objects[name].center[0], gy - objects[name].center[1]) < 1.5
    assert (deep_hidden & near_objects & ~occupied).sum() > 20


# --- the robot itself and bad frames -------------------------------------------------------
def test_self_filter_hides_the_base_and_a_carried_board(world_factory: WorldFactory) -> None:
    import sapien

    world = world_factory("open_corridor")
    grid, occupied = build_occupancy(world.scenario.map)
    base = Pose2D(3.0, 3.0, 0.3)
    frame = _view(world, base, head=(0.0, 1.25))  # steep: the base top fills the image bottom
    bare = LayeredCostmap(grid, occupied)
    assert update_scanned_space(bare, frame).obstacle_cells > 0  # the robot would block itself
    filtered = LayeredCostmap(grid, occupied)
    assert update_scanned_space(filtered, frame, exclude=robot_self_filter(base)).obstacle_cells == 0
    assert find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base)) == []
    # A board held 0.25 m above the floor in front of the base (posed for one frame).
    _view(world, base, head=(0.0, 0.9))
    held = base.to_world((0.75, 0.0))
    quat = [math.cos(base.yaw / 2), 0.0, 0.0, math.sin(base.yaw / 2)]
    world.objects["board_a"].set_pose(sapien.Pose([float(held[0]), float(held[1]), 0.25], quat))
    frame = filter_depth_frame(SapienRobot(world).capture_head())
    carried = OrientedBox((held[0], held[1], 0.25), (0.8, 1.0, 0.03), base.yaw)
    held_xy = (float(held[0]), float(held[1]))
    assert _near(find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base)), held_xy)
    assert find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base, carried)) == []


@pytest.mark.parametrize("kind", ["all-nan", "empty"])
def test_bad_frames_give_empty_results_without_raising(world_factory: WorldFactory, kind: str) -> None:
    world = world_factory("damaged_building")
    grid, occupied = build_occupancy(world.scenario.map)
    base = Pose2D(7.5, 6.0, 0.0)
    real = _view(world, base, head=(0.0, 0.7))
    if kind == "all-nan":
        frame = dataclasses.replace(
            real, depth=np.zeros_like(real.depth), points_world=np.full_like(real.points_world, np.nan)
        )
    else:
        frame = dataclasses.replace(
            real, rgb=real.rgb[:0, :0], depth=real.depth[:0, :0], points_world=real.points_world[:0, :0]
        )
    assert detect_obstructions(frame) == []
    assert find_object_clusters(frame, grid, occupied) == []
    costmap = LayeredCostmap(grid, occupied)
    update = update_scanned_space(costmap, frame)
    assert update.skipped and not costmap.known().any() and not costmap.obstacles.any()
    tracker = ObstructionTracker()
    assert tracker.update(detect_obstructions(frame), base.xy, frame.stamp) == []
    assert CandidateTracker().check_absence(frame) == []

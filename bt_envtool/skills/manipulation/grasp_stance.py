"""Where the base stands to pinch an object (paper IV-D): the stance at either end of the
object's length axis (:func:`grasp_stance`, :func:`approach_yaws`), and which end to dock
at (:func:`choose_stance`), and what blocks an end (:func:`dock_blocker`).

The base faces along the object's length, ``near_edge_ahead`` (:class:`GraspConfig`) short
of its near edge, and reaches that pose by a straight dock from an approach pose behind
it. The global planner keeps the body disc (0.47 m + padding) off every obstacle, but the
stance puts the base front 4.6 cm from the board, so the dock is checked with the base's
real rectangle (:func:`base_footprint_world`) along the straight segment
(:func:`straight_move_clear`), the object's own cells and its support's exempt
(:func:`object_cells`).

Pure. Units: metres, radians; world frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.errors import InvalidCandidate
from bt_envtool.geometry import BoolGrid, Pose2D, points_in_convex_polygon, rectangle_corners, wrap_angle
from bt_envtool.robot_model import base_footprint_world
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig, check_graspable, turned
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspStance:
    """Where the base stands for an edge pinch (world frame).

    Attributes:
        base_pose: the base pose for the grasp, facing along the object's length.
        approach_pose: ``approach_distance`` straight behind it: where navigation ends and
            the straight dock starts.
        object_ahead: base centre to the object's centre along the base x [m].
        across: the base stands at a side, facing along the object's width axis (the
            hands pinch the ends of its length: :func:`~bt_envtool.skills.manipulation.grasp_geometry.turned`).
    """

    base_pose: Pose2D
    approach_pose: Pose2D
    object_ahead: float
    across: bool = False


def approach_yaws(box: BoxEstimate) -> tuple[float, float]:
    """The two base headings that face along the object's length axis."""
    return (wrap_angle(box.yaw), wrap_angle(box.yaw + math.pi))


def grasp_stance(box: BoxEstimate, base_yaw: float, config: GraspConfig | None = None) -> GraspStance:
    """Where to stand to pinch ``box`` with the base heading ``base_yaw`` [rad] (one of
    :func:`approach_yaws`). Raises :class:`InvalidCandidate` when it cannot be pinched."""
    c = config or GraspConfig()
    check_graspable(box, c)
    ahead = c.near_edge_ahead + box.length / 2
    u = np.array([math.cos(base_yaw), math.sin(base_yaw)])
    base_xy = np.asarray(box.center_xy) - ahead * u
    approach_xy = base_xy - c.approach_distance * u
    yaw = wrap_angle(base_yaw)
    return GraspStance(
        Pose2D(float(base_xy[0]), float(base_xy[1]), yaw),
        Pose2D(float(approach_xy[0]), float(approach_xy[1]), yaw),
        ahead,
    )


def choose_stance(
    costmap: LayeredCostmap,
    box: BoxEstimate,
    crossing_yaw: float | None,
    config: GraspConfig | None = None,
    leads_on: Callable[[GraspStance], bool] | None = None,
    side_config: GraspConfig | None = None,
) -> GraspStance:
    """Of the two ends of the object's length axis, the one whose straight dock is clear;
    when both are, the one facing closer to the crossing direction (less turning with the
    load). An end blocked only by floor not seen yet (often a strip beside the object that
    no view so far has covered) is a stance too, taken when no end is clear: the approach
    looks at it, and :class:`~bt_envtool.behaviours.grasp.Dock` checks the dock again
    before driving in. With ``leads_on`` (does a carry route lead on from this stance to
    the crossing?), the stances it accepts come before all others: the stances are ranked
    by the carry they lead to. With ``side_config`` (the caller has checked that the
    object's width spans the crossing), the two sides are stances too (``across``: the
    hands pinch the ends of its length, :func:`~bt_envtool.skills.manipulation.grasp_geometry.turned`),
    ranked after the ends that lead to as good a carry (generated gen_s1_0018: a 0.97 x
    0.89 m board with a wall beyond one end and a crate beyond the other). Raises
    InvalidCandidate when the object cannot be pinched or no stance can be docked at;
    then its message says what blocks each and how far beyond it (:func:`dock_blocker`),
    and its ``verdict`` detail is ``no_stance``."""
    exempt = object_cells(costmap.grid, box, 0.075)
    options: list[tuple[int, int, int, float, GraspStance]] = []
    blocked: list[str] = []
    candidates = [(grasp_stance(box, yaw, config), 0) for yaw in approach_yaws(box)]
    if side_config is not None:
        try:
            side = turned(box)
            candidates += [(replace(grasp_stance(side, y, side_config), across=True), 1) for y in approach_yaws(side)]
        except InvalidCandidate as exc:  # not pinchable across its length
            _log.debug("no side stances: %s", exc)
    for stance, at_side in candidates:
        yaw = stance.base_pose.yaw
        turn = 0.0 if crossing_yaw is None else abs(wrap_angle(yaw - crossing_yaw))
        if straight_move_clear(costmap, stance.approach_pose, stance.base_pose, exempt):
            options.append((0, at_side, 0, turn, stance))
        elif straight_move_clear(costmap, stance.approach_pose, stance.base_pose, exempt, unscanned_blocks=False):
            options.append((0, at_side, 1, turn, stance))
        else:
            blocked.append(dock_blocker(costmap, turned(box) if at_side else box, stance, exempt))
    if not options:
        what = "every end and side" if any(at_side for _, at_side in candidates) else "both ends"
        raise InvalidCandidate(f"{what} blocked ({'; '.join(blocked)})", verdict="no_stance")
    if leads_on is not None and len(options) > 1:
        options = [(0 if leads_on(o[4]) else 1, *o[1:]) for o in options]
    return min(options, key=lambda o: o[:4])[4]


def stance_options(
    costmap: LayeredCostmap, box: BoxEstimate, config: GraspConfig | None = None, margin: float = 0.075
) -> list[GraspStance]:
    """The stances at either end of the object's length axis whose straight dock is clear
    of lethal cells (floor not seen yet does not block: a stance planned ahead, for an
    object not yet lying there); the object's own cells grown by ``margin`` [m] are exempt.
    Empty when it cannot be pinched."""
    try:
        stances = [grasp_stance(box, yaw, config) for yaw in approach_yaws(box)]
    except InvalidCandidate:
        return []
    exempt = object_cells(costmap.grid, box, margin)
    return [
        s for s in stances if straight_move_clear(costmap, s.approach_pose, s.base_pose, exempt, unscanned_blocks=False)
    ]


# What a lethal cell is, in plain words, by the layer that makes it lethal (first wins).
_BLOCKER_WORDS = (("static", "a wall or mapped furniture"), ("obstacles", "an obstacle"))
_UNSEEN_WORDS = "floor not seen yet"


def compass(yaw: float) -> str:
    """The compass word for a world direction [rad] (x east, y north): ``north-east`` etc."""
    names = ("east", "north-east", "north", "north-west", "west", "south-west", "south", "south-east")
    return names[round(wrap_angle(yaw) / (math.pi / 4)) % 8]


def dock_blocker(
    costmap: LayeredCostmap,
    box: BoxEstimate,
    stance: GraspStance,
    exempt: BoolGrid | None = None,
    margin: float = 0.03,
    step: float = 0.05,
) -> str:
    """What stops the straight dock of ``stance``, in plain words with the distance [m] of
    the nearest blocking cell beyond the object's end, e.g. ``a wall or mapped furniture
    0.21 m beyond the north end`` (the end named by the compass direction from the object's
    centre to it)."""
    end_dir = stance.base_pose.yaw + math.pi  # from the object's centre toward the docking end
    where = f"the {compass(end_dir)} end"
    points, layers = _swept_lethal(costmap, stance.approach_pose, stance.base_pose, exempt, margin, step)
    if not len(points):
        return f"nothing blocks {where}"
    u = np.array([math.cos(end_dir), math.sin(end_dir)])
    end_xy = np.asarray(box.center_xy, dtype=float) + 0.5 * box.length * u
    beyond = np.maximum((points - end_xy) @ u, 0.0)
    nearest = int(np.argmin(beyond))
    distance = float(beyond[nearest])
    what = layers[nearest]
    return f"{what} {distance:.2f} m beyond {where}" if distance > 0.005 else f"{what} at {where}"


def _swept_lethal(
    costmap: LayeredCostmap, start: Pose2D, end: Pose2D, exempt: BoolGrid | None, margin: float, step: float
) -> tuple[np.ndarray, list[str]]:
    """The lethal cell centres (K, 2) [m] the base rectangle (grown by ``margin``) covers on
    the straight move, and for each what it is (:data:`_BLOCKER_WORDS`)."""
    lethal = costmap.lethal(True)
    if exempt is not None:
        lethal = lethal & ~exempt
    rows, cols = np.nonzero(lethal)
    xs, ys = costmap.grid.cell_centers()
    cells = np.column_stack([xs[rows, cols], ys[rows, cols]])
    hit = np.zeros(len(cells), dtype=bool)
    steps = max(2, math.ceil(start.distance_to(end) / step) + 1)
    for a in np.linspace(0.0, 1.0, steps):
        p = Pose2D(start.x + a * (end.x - start.x), start.y + a * (end.y - start.y), end.yaw)
        hit |= points_in_convex_polygon(cells, base_footprint_world(p, margin))
    rows, cols = rows[hit], cols[hit]
    words = []
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        layer = next((w for name, w in _BLOCKER_WORDS if getattr(costmap, name)[r, c]), _UNSEEN_WORDS)
        words.append(layer)
    return cells[hit], words


def straight_move_clear(
    costmap: LayeredCostmap,
    start: Pose2D,
    end: Pose2D,
    exempt: BoolGrid | None = None,
    margin: float = 0.03,
    step: float = 0.05,
    unscanned_blocks: bool = True,
) -> bool:
    """The base rectangle (grown by ``margin``) swept along the segment stays off lethal
    cells (unscanned counts, unless ``unscanned_blocks`` is False) except the ``exempt`` ones."""
    cells = costmap.lethal_points(exempt, unscanned=unscanned_blocks)
    if not len(cells):
        return True
    steps = max(2, math.ceil(start.distance_to(end) / step) + 1)
    for a in np.linspace(0.0, 1.0, steps):
        p = Pose2D(start.x + a * (end.x - start.x), start.y + a * (end.y - start.y), end.yaw)
        if points_in_convex_polygon(cells, base_footprint_world(p, margin)).any():
            return False
    return True


def object_cells(grid: GridSpec, box: BoxEstimate, margin: float) -> BoolGrid:
    """The cells of an object's footprint grown by ``margin`` [m] (its own cells, and its
    support's, which the base may approach or the carried object pass over)."""
    return cells_inside(
        grid, rectangle_corners(box.center_xy, (box.length + 2 * margin, box.width + 2 * margin), box.yaw)
    )


def cells_inside(grid: GridSpec, polygon: ArrayLike) -> BoolGrid:
    """Cells whose centres lie in a convex world polygon."""
    xs, ys = grid.cell_centers()
    return points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), polygon).reshape(grid.shape)

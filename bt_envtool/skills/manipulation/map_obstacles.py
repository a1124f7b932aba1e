"""The building's static structure (walls, furniture) as obstacles for the arms.

The arms' collision checks took only the object and the column under it; beside a wall the
elbow swinging out to a pre-grasp met the wall, the arm stopped there and the grasp closed
on nothing (generated gen_s1_0031: the left hand held 0.26 m short of its pre-grasp, the
wall 0.7 m to the left of the base; two failed grasps, the board given up). The walls and
map boxes near the base, as boxes in its frame, go to the arm planners as obstacles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.scenario import MapBox, Wall
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.perception.boxes import OrientedBox


def map_obstacles_near(
    base: Pose2D,
    walls: Sequence[Wall],
    boxes: Sequence[MapBox],
    wall_height: float,
    reach: float = 1.5,
) -> tuple[OrientedBox, ...]:
    """The walls and map boxes within ``reach`` [m] of the base centre, as boxes in the base
    frame (a wall's segment clipped to the part within reach)."""
    out: list[OrientedBox] = []
    for wall in walls:
        piece = _clip(np.asarray(wall.start, dtype=float), np.asarray(wall.end, dtype=float), base, reach)
        if piece is None:
            continue
        a, b = piece
        length = float(np.hypot(*(b - a)))
        mid = base.to_local(tuple((a + b) / 2))
        yaw = math.atan2(b[1] - a[1], b[0] - a[0]) - base.yaw
        out.append(
            OrientedBox((float(mid[0]), float(mid[1]), wall_height / 2), (length, wall.thickness, wall_height), yaw)
        )
    for box in boxes:
        half = 0.5 * math.hypot(box.size[0], box.size[1])
        if math.hypot(box.center[0] - base.x, box.center[1] - base.y) > reach + half:
            continue
        c = base.to_local(box.center)
        sx, sy, sz = float(box.size[0]), float(box.size[1]), float(box.size[2])
        out.append(OrientedBox((float(c[0]), float(c[1]), sz / 2), (sx, sy, sz), box.yaw - base.yaw))
    return tuple(out)


def untouched_at(
    kinematics: ArmKinematics, arm: JointGroup, torso: float, obstacles: Sequence[OrientedBox], q: FloatArray
) -> tuple[OrientedBox, ...]:
    """The obstacles the arm at ``q`` does not touch: one it already touches (an arm against
    a wall, or a box drawn a little larger than the wall is) would make every plan from here
    start in collision, so the planner goes on without it from there."""
    return tuple(box for box in obstacles if ArmCollisionChecker(kinematics, arm, torso, (box,))(q))


def _clip(a: np.ndarray, b: np.ndarray, base: Pose2D, reach: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of segment a-b within ``reach`` of the base centre (None: none)."""
    p = np.array([base.x, base.y])
    d = b - a
    dd = float(d @ d)
    if dd <= 1e-12:
        return (a, b) if float(np.hypot(*(a - p))) <= reach else None
    # |a + t d - p|^2 = reach^2
    f = a - p
    bq, cq = 2.0 * float(f @ d), float(f @ f) - reach**2
    disc = bq * bq - 4.0 * dd * cq
    if disc < 0.0:
        return None
    r = math.sqrt(disc)
    t0, t1 = max((-bq - r) / (2.0 * dd), 0.0), min((-bq + r) / (2.0 * dd), 1.0)
    if t0 >= t1:
        return None
    return a + t0 * d, a + t1 * d

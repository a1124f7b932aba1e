"""Seeing the floor where the base will stand to drop the object, before it holds one.

Carried in front, a board hides the floor ahead of the base: over a 1.38 m board held at
0.7 m the head camera sees the floor only from about 4 m ahead (the line from the camera
over the board's far edge). So floor before the obstruction that was never seen when the
hands were free stays unseen until the carry stops before it, and the drop cannot be made
(generated gen_s1_0017: the carry stood before the drop stance's floor for 20 s, the board
was put down on the floor where the PR2 cannot pick it up again, and the run ended
``infeasible_no_object``).

:func:`unseen_drop_stance` finds the floor the bare base may stand on at the drop, for any
object the affordance query admits: the base's rectangle swept along the crossing's axis
between the nearest and the farthest drop pose; :func:`survey_poses` the poses to look at
it from: facing the crossing, a little behind that strip, on floor the base may stand on.

Units: metres, radians; poses in the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bt_envtool.geometry import BoolGrid, Pose2D, rectangle_corners
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import bare_base, footprint_mask, pose_is_free


@dataclass(frozen=True)
class DropSurveyConfig:
    """Parameters of the drop stance's survey.

    Attributes:
        standoffs: base centre to the held object's near edge [m], nearest and farthest
            (the behaviours pass ``ReachConfig.standoffs``' range; navigation does not
            import manipulation).
        side_margin: the strip is this much wider than the base on each side [m] (the
            drop pose slides sideways where the loaded robot does not fit).
        min_unseen: fewer unseen cells than this in the strip need no survey.
        distances: the survey poses stand this far behind the strip's far end [m], tried
            in order (the head camera sees the floor from 0.38 m ahead of the base centre).
    """

    standoffs: tuple[float, float] = (0.38, 0.50)
    side_margin: float = 0.1
    min_unseen: int = 4
    distances: tuple[float, ...] = (0.3, 0.6, 1.0, 1.5, 2.0)


def drop_strip(crossing: Pose2D, lengths: tuple[float, float], config: DropSurveyConfig) -> tuple[float, float, float]:
    """The strip the base may stand on at the drop, along the crossing's axis: how far
    behind the crossing centre its near and far ends lie [m], and its half width [m], for
    objects ``lengths`` (shortest, longest) [m] long."""
    half_base = PR2_BASE.body_length / 2
    near = config.standoffs[0] + lengths[0] / 2 - half_base
    far = config.standoffs[1] + lengths[1] / 2 + half_base
    return near, far, PR2_BASE.body_width / 2 + config.side_margin


def unseen_drop_stance(
    costmap: LayeredCostmap, crossing: Pose2D, lengths: tuple[float, float], config: DropSurveyConfig
) -> BoolGrid:
    """The cells of the drop strip (:func:`drop_strip`) that are floor not seen yet (not
    known, not map, not a seen obstacle)."""
    near, far, half = drop_strip(crossing, lengths, config)
    centre = _behind(crossing, (near + far) / 2)
    strip = rectangle_corners((0.0, 0.0), (far - near, 2 * half), 0.0)
    cells = footprint_mask(costmap.grid, strip, [centre])
    unscanned = ~(costmap.known() | costmap.static | costmap.obstacles)
    return cells & unscanned


def survey_poses(
    costmap: LayeredCostmap, crossing: Pose2D, lengths: tuple[float, float], config: DropSurveyConfig
) -> list[Pose2D]:
    """Poses to see the drop strip from, nearest first: on the crossing's axis, facing the
    crossing, ``config.distances`` behind the strip's far end, where the bare base fits
    (unscanned floor allowed: the path there is planned as exploration's is) and stands
    on no obstruction still open."""
    _, far, _ = drop_strip(crossing, lengths, config)
    body = bare_base()
    open_obstructions = (costmap.obstructions > 0) & ~costmap.traversable
    out = []
    for d in config.distances:
        pose = _behind(crossing, far + d)
        if not pose_is_free(costmap, body, pose, unscanned_is_lethal=False):
            continue
        if np.any(footprint_mask(costmap.grid, body.support_polygon(), [pose]) & open_obstructions):
            continue
        out.append(pose)
    return out


def _behind(crossing: Pose2D, back: float) -> Pose2D:
    """The pose ``back`` [m] behind ``crossing`` along its axis, facing the same way."""
    return Pose2D(crossing.x - back * math.cos(crossing.yaw), crossing.y - back * math.sin(crossing.yaw), crossing.yaw)

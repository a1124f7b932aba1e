"""How far behind an object's near edge the base stands for the arms to pinch it: the
stance's standoff (``GraspConfig.near_edge_ahead``), chosen per object with the arms' own
kinematics before the base docks, so that a grasp is not docked for that cannot be executed.

The pinch grips the near corners ``grip_along`` beyond the near edge with the tool pointing
forward, so the standoff sets how far ahead of the shoulders the wrists are. Measured on
the PR2 (SAPIEN's model, torso down; ``tests/sim/test_grasp_reach.py``):

* close: a board resting high (top 0.55-0.58 m, a 0.50-0.55 m pedestal) brings the wrist
  so near the shoulder (it is 0.79 m up) that the move-in or the 15 cm lift needs the
  elbow to flex past its limit (-2.32 rad). With the base 0.38 m behind the edge 16 of 48
  such poses failed; no choice of IK branch helps, the elbow angle is set by the wrist's
  distance from the shoulder.
* far: the arm lowers the object to the drop height (0.18 m) from the posture it lifted
  with; 0.50 m behind the edge it is stretched so far that it cannot lower a board resting
  low that far.

No one standoff serves the 0.40-0.55 m pedestals with a margin for the dock's error, so
:func:`choose_standoff` takes the first of ``ReachConfig.standoffs`` at which both arms
pinch, lift and lower the object (:func:`~bt_envtool.skills.manipulation.grasp_planning.plan_pinches`),
at the nominal stance and with the base off by ``dock_along`` [m] and ``dock_yaw`` [rad].

Pure. Units: metres, radians.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

from bt_envtool.errors import InvalidCandidate, SkillError
from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig, hand_poses
from bt_envtool.skills.manipulation.grasp_planning import GraspPlanningConfig, plan_pinches
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)
_AT_ORIGIN = Pose2D(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ReachConfig:
    """Parameters of the standoff choice.

    Attributes:
        standoffs: base centre to the object's near edge [m], in order of preference (the
            nearest first: the carry's footprint is shortest and the drop reaches lowest).
        dock_along: how far the docked base may stand off its stance along its heading [m].
        dock_yaw: how far the docked base may be turned off its stance heading [rad].
    """

    standoffs: tuple[float, ...] = (0.38, 0.42, 0.46, 0.50)
    dock_along: float = 0.02
    dock_yaw: float = 0.035

    def __post_init__(self) -> None:
        if not self.standoffs or not all(math.isfinite(s) and s > 0.0 for s in self.standoffs):
            raise ValueError(f"ReachConfig.standoffs must be positive lengths, got {self.standoffs!r}")
        if not (self.dock_along >= 0.0 and self.dock_yaw >= 0.0):
            raise ValueError("ReachConfig.dock_along and dock_yaw must be >= 0")


def pinch_failure(
    kinematics: ArmKinematics,
    box: BoxEstimate,
    standoff: float,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    grasp: GraspConfig,
    planning: GraspPlanningConfig,
    along: float = 0.0,
    yaw: float = 0.0,
) -> str | None:
    """Why the arms cannot pinch ``box`` (its size and height; where it lies is ignored)
    with the base ``standoff`` + ``along`` [m] behind its near edge and turned by ``yaw``
    [rad] off its length axis, or None when both arms can move in, lift it and lower it to
    the drop height. The object and its support are obstacles, as in
    :func:`~bt_envtool.skills.manipulation.grasp_planning.plan_grasp`."""
    centre = (standoff + along + box.length / 2, 0.0)
    here = dataclasses.replace(box, center_xy=centre, yaw=-yaw)
    hands = hand_poses(here, _AT_ORIGIN, grasp)
    z = here.top_height - here.thickness / 2
    object_box = OrientedBox((*centre, z), (box.length, box.width, box.thickness), hands.held_box.yaw)
    try:
        pinches = plan_pinches(kinematics, hands, current, torso, object_box, planning)
    except SkillError as exc:
        return str(exc)
    low = [arm.value for arm, (branch, _) in pinches.items() if not branch.lowers]
    return f"{' and '.join(low)} cannot lower it to {planning.drop_height:.2f} m" if low else None


def choose_standoff(
    kinematics: ArmKinematics,
    box: BoxEstimate,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    grasp: GraspConfig | None = None,
    planning: GraspPlanningConfig | None = None,
    reach: ReachConfig | None = None,
) -> GraspConfig:
    """``grasp`` with ``near_edge_ahead`` set to the first of ``reach.standoffs`` at which
    the arms (at joint positions ``current``, torso lift ``torso`` [m]) can pinch, lift and
    lower ``box`` with the dock on its stance and off it by the dock's tolerance in either
    direction; failing that, the first that works on the stance itself; failing that,
    ``grasp`` unchanged (the grasp planner then says why it cannot). An object that cannot
    be pinched at all (:func:`~bt_envtool.skills.manipulation.grasp_geometry.check_graspable`)
    also leaves ``grasp`` unchanged: the stance's choice reports it."""
    g, p, r = grasp or GraspConfig(), planning or GraspPlanningConfig(), reach or ReachConfig()
    offsets = [(-r.dock_along, r.dock_yaw), (-r.dock_along, -r.dock_yaw), (r.dock_along, r.dock_yaw)]
    offsets.append((r.dock_along, -r.dock_yaw))
    nominal: float | None = None
    why: list[str] = []
    try:
        for standoff in r.standoffs:
            failure = pinch_failure(kinematics, box, standoff, current, torso, g, p)
            if failure is not None:
                why.append(f"{standoff:.2f} m: {failure}")
                continue
            nominal = standoff if nominal is None else nominal
            off = next(
                (
                    f"{standoff:.2f} m with the dock off by {100 * a:+.0f} cm, {math.degrees(y):+.0f} deg: {f}"
                    for a, y in offsets
                    if (f := pinch_failure(kinematics, box, standoff, current, torso, g, p, a, y)) is not None
                ),
                None,
            )
            if off is None:
                _log.info("grasp standoff %.2f m (object %.2f m wide, top %.2f m)", standoff, box.width, box.top_height)
                return dataclasses.replace(g, near_edge_ahead=standoff)
            why.append(off)
    except InvalidCandidate:
        return g
    _log.info("no grasp standoff with the dock's margin (%s)", "; ".join(why))
    return g if nominal is None else dataclasses.replace(g, near_edge_ahead=nominal)

"""Planning a drop (:func:`plan_drop`) on the toy arms stood upright, so that lowering and
retracting the hands are moves in the arms' plane and the arms' reach bounds how low they go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import IKFailed
from bt_envtool.robot import ARMS, JointGroup
from bt_envtool.skills.manipulation.grasp_geometry import HandPoses
from bt_envtool.skills.manipulation.grasp_planning import GraspPlanningConfig, plan_drop, plan_grasp
from bt_envtool.skills.manipulation.ik import solve_ik
from bt_envtool.skills.perception.boxes import OrientedBox
from tests.skills.manipulation.planar_arms import HEIGHT, LEFT, PlanarArms, planar_pose

SHOULDER = 0.6  # [m] height of both arms' first joint
HAND_X = 0.75  # [m] the hands hold the object this far ahead of the shoulders


def _upright(group: JointGroup) -> np.ndarray:
    """The toy's plane (z = HEIGHT, arm mounted at y = +-0.3) turned to stand upright: planar
    x stays x, the planar offset from the mount becomes height above the shoulder."""
    side = 0.3 if group is LEFT else -0.3
    to_mount = np.eye(4)
    to_mount[:3, 3] = (0.0, -side, -HEIGHT)
    rx = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    shoulder = np.eye(4)
    shoulder[:3, 3] = (0.0, side, SHOULDER)
    return shoulder @ rx @ to_mount


class UprightArms:
    """Two 3-link arms (:class:`PlanarArms`) each moving in the vertical plane of its
    shoulder: a hand pointing forward 0.75 m ahead reaches down to about 0.17 m. The body
    is a box behind the shoulders. ``shoulder_lower`` [rad] narrows the first joint's
    lower limit (negative: the upper arm pointing down)."""

    def __init__(self, shoulder_lower: float | None = None) -> None:
        self._planar = PlanarArms()
        self.shoulder_lower = shoulder_lower

    def joint_limits(self, group: JointGroup) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self._planar.joint_limits(group)
        if self.shoulder_lower is not None:
            lower[0] = self.shoulder_lower
        return lower, upper

    def tool_pose(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> np.ndarray:
        return _upright(group) @ self._planar.tool_pose(group, arm_q, torso)

    def link_poses(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> dict[str, np.ndarray]:
        return {k: _upright(group) @ T for k, T in self._planar.link_poses(group, arm_q, torso).items()}

    def link_hulls(self, group: JointGroup) -> dict[str, list[np.ndarray]]:
        return self._planar.link_hulls(group)

    def body_hulls(self, torso: float) -> list[np.ndarray]:
        x, y, z = np.meshgrid((-0.4, -0.05), (-0.35, 0.35), (0.0, 0.8), indexing="ij")
        return [np.column_stack([x.ravel(), y.ravel(), z.ravel()])]

    def inverse(
        self, group: JointGroup, tool_pose: np.ndarray, torso: float, seed: np.ndarray, max_iterations: int = 200
    ) -> tuple[np.ndarray, bool, float]:
        planar = np.linalg.inv(_upright(group)) @ np.asarray(tool_pose, dtype=float)
        return self._planar.inverse(group, planar, torso, seed, max_iterations)


def _holding(kin: UprightArms, height: float) -> dict[JointGroup, np.ndarray]:
    """Both arms with the hand pointing forward at ``HAND_X``, ``height`` [m] up (elbow down)."""
    out = {}
    for arm in ARMS:
        side = 0.3 if arm is LEFT else -0.3
        target = _upright(arm) @ planar_pose(HAND_X, side + height - SHOULDER, 0.0)
        out[arm] = solve_ik(kin, arm, target, 0.0, seed=np.array([0.3, -0.6, 0.3]), rng=np.random.default_rng(0))
    return out


def _tool(kin: UprightArms, arm: JointGroup, q: np.ndarray) -> np.ndarray:
    return kin.tool_pose(arm, q, 0.0)[:3, 3]


def test_the_toy_stands_upright_and_reaches_down_to_its_arm_length():
    kin = UprightArms()
    q = _holding(kin, 0.55)
    for arm in ARMS:
        assert np.allclose(_tool(kin, arm, q[arm]), (HAND_X, 0.3 if arm is LEFT else -0.3, 0.55), atol=1e-3)
    with pytest.raises(IKFailed):
        _holding(kin, 0.10)  # the wrist would be 0.5 m below and 0.55 m ahead: beyond 0.7 m


def test_the_drop_lowers_to_the_drop_height_retracts_and_raises_clear():
    kin = UprightArms()
    config = GraspPlanningConfig(drop_height=0.30, clear_height=0.55)
    drop = plan_drop(kin, _holding(kin, 0.55), 0.0, config)
    for arm in ARMS:
        low, back = _tool(kin, arm, drop.lower[arm][-1]), _tool(kin, arm, drop.retract[arm][-1])
        assert low == pytest.approx((HAND_X, low[1], 0.30), abs=5e-3)
        assert back == pytest.approx((HAND_X - config.retract_distance, low[1], 0.30), abs=5e-3)
        assert _tool(kin, arm, drop.raise_clear[arm][-1])[2] > 0.45


def test_hands_that_cannot_reach_the_drop_height_release_at_the_lowest_height_they_reach():
    kin = UprightArms()
    config = GraspPlanningConfig(drop_height=0.05)
    drop = plan_drop(kin, _holding(kin, 0.55), 0.0, config)
    heights = []
    for arm in ARMS:
        low, back = _tool(kin, arm, drop.lower[arm][-1]), _tool(kin, arm, drop.retract[arm][-1])
        heights.append(low[2])
        assert back[0] == pytest.approx(HAND_X - config.retract_distance, abs=5e-3)
        assert back[2] == pytest.approx(low[2], abs=5e-3)
        # Straight down: the hand keeps its x and its pointing while it lowers.
        for q in drop.lower[arm]:
            pose = kin.tool_pose(arm, q, 0.0)
            assert pose[0, 3] == pytest.approx(HAND_X, abs=5e-3)
            assert math.degrees(math.acos(min(1.0, pose[0, 0]))) < 2.0
    # Both release at the same height: the first height on the 0.05 m grid the reach allows.
    assert heights[0] == pytest.approx(heights[1], abs=1e-3)
    assert heights[0] == pytest.approx(0.20, abs=5e-3)


def test_a_drop_whose_retract_is_out_of_reach_at_every_height_is_refused():
    kin = UprightArms()
    # "Retracting" 0.5 m forward puts the hands 1.25 m ahead: beyond the 0.9 m arms.
    with pytest.raises(IKFailed):
        plan_drop(kin, _holding(kin, 0.55), 0.0, GraspPlanningConfig(drop_height=0.05, retract_distance=-0.5))


def _hand(arm: JointGroup, x: float, z: float) -> np.ndarray:
    """The tool pose pointing forward at ``x`` ahead and ``z`` up [m], in the arm's plane."""
    side = 0.3 if arm is LEFT else -0.3
    return _upright(arm) @ planar_pose(x, side + z - SHOULDER, 0.0)


def test_the_grasp_picks_an_arm_posture_that_can_also_lower_the_object_to_the_drop_height():
    # The upper arm may point at most 0.7 rad down: with the elbow below the hand, the arm
    # reaches the grasp (0.65 rad down) and lifts, but stops on the way down to the drop
    # height (0.78 rad); with the elbow above, it goes all the way (0.53 rad).
    kin = UprightArms(shoulder_lower=-0.7)
    hands = HandPoses(
        pregrasp={a: _hand(a, HAND_X, 0.62) for a in ARMS},
        grasp={a: _hand(a, HAND_X, 0.55) for a in ARMS},
        lift={a: _hand(a, HAND_X, 0.62) for a in ARMS},
        held_box=OrientedBox((0.95, 0.0, 0.62), (0.4, 0.4, 0.03), 0.0),
    )
    elbow_down = np.array([-0.3, 1.2, -0.9])
    current = {a: solve_ik(kin, a, hands.pregrasp[a], 0.0, seed=elbow_down, rng=np.random.default_rng(0)) for a in ARMS}
    assert all(current[a][1] > 0 for a in ARMS)  # the arms start elbow down, at the pre-grasp
    config = GraspPlanningConfig()
    board = OrientedBox((0.95, 0.0, 0.55), (0.4, 0.4, 0.03), 0.0)
    grasp = plan_grasp(kin, hands, current, 0.0, board, config)
    lifted = {a: grasp.motion.lift[a][-1] for a in ARMS}
    drop = plan_drop(kin, lifted, 0.0, config)
    for arm in ARMS:
        assert _tool(kin, arm, drop.lower[arm][-1])[2] == pytest.approx(config.drop_height, abs=5e-3)

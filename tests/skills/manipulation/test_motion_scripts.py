"""The grasp and drop scripts, driven by a scripted robot (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from bt_envtool.errors import GraspFailed, ManipulationTimeout, ObjectSlipped
from bt_envtool.robot import ARMS, GRIPPERS, JointGroup
from bt_envtool.skills.manipulation.motion_scripts import (
    ArmState,
    DropMotion,
    ExecutionConfig,
    GraspMotion,
    Trajectory,
    drop_script,
    grasp_script,
    timed,
)

L, R = JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM


class ScriptedArms:
    """Arms reach their targets at once; fingers close onto an object of a given angle."""

    def __init__(self, object_angle: float | None = 0.165, touch_at: int = 3, drops_after_lift: bool = False) -> None:
        self.time = 0.0
        self.q = {a: np.zeros(7) for a in ARMS}
        self.fingers = {g: 0.1 for g in GRIPPERS}
        self.finger_target = {g: 0.1 for g in GRIPPERS}
        self.object_angle = object_angle
        self.touch_at = touch_at
        self.drops_after_lift = drops_after_lift
        self.lifted = False
        self.twists: list[tuple[float, float, float]] = []
        self.phases: list[str] = []

    def observe(self) -> ArmState:
        contact = {}
        for g, a in zip(GRIPPERS, ARMS, strict=True):
            near = self.q[a][0] >= self.touch_at  # joint 0 encodes how far the hand moved in
            holding = self.object_angle is not None and near and self.fingers[g] <= self.object_angle + 1e-9
            contact[g] = bool(near and self.object_angle is not None) or holding
            if self.drops_after_lift and self.lifted:
                contact[g] = False
        return ArmState(self.time, dict(self.q), dict(self.fingers), contact)

    def apply(self, cmd) -> None:
        self.phases.append(cmd.phase)
        for a, q in cmd.arms.items():
            self.q[a] = np.asarray(q, dtype=float)
            if self.q[a][1] > 0.5:
                self.lifted = True
        for g, t in cmd.grippers.items():
            self.finger_target[g] = t
        if cmd.base_twist is not None:
            self.twists.append(cmd.base_twist)
        for g in GRIPPERS:  # fingers move 0.05 rad per tick toward the target, stop on the object
            t = self.finger_target[g]
            step = np.clip(t - self.fingers[g], -0.05, 0.05)
            new = self.fingers[g] + step
            if self.object_angle is not None and self.q[ARMS[GRIPPERS.index(g)]][0] >= self.touch_at:
                if self.lifted and self.drops_after_lift:
                    pass
                else:
                    new = max(new, self.object_angle)
            self.fingers[g] = float(new)
        self.time += 0.05


def run(script, robot: ScriptedArms, max_ticks: int = 5000):
    cmd = next(script)
    for _ in range(max_ticks):
        robot.apply(cmd)
        try:
            cmd = script.send(robot.observe())
        except StopIteration as stop:
            return stop.value
    raise AssertionError("script did not finish")


def _motion() -> GraspMotion:
    reach = {a: timed(np.linspace(np.zeros(7), np.full(7, 0.0), 5), 1.0) for a in ARMS}
    move_in = {a: np.array([[i, 0, 0, 0, 0, 0, 0] for i in range(8)], dtype=float) for a in ARMS}
    lift = {a: np.array([[7, z, 0, 0, 0, 0, 0] for z in np.linspace(0, 1.0, 6)], dtype=float) for a in ARMS}
    return GraspMotion(reach=reach, reach_order=(L, R), move_in=move_in, lift=lift)


def test_grasp_stops_moving_in_at_contact_closes_and_lifts():
    robot = ScriptedArms(object_angle=0.165, touch_at=3)
    out = run(grasp_script(_motion()), robot)
    assert out.finger_angles[JointGroup.LEFT_GRIPPER] == pytest.approx(0.165)
    # The hands stopped where the fingers touched (index 3 of 7), not at the end of the path.
    assert out.move_in_fraction[L] == pytest.approx(3 / 7)
    assert robot.q[L][1] == pytest.approx(1.0)  # lifted to the top of the lift path
    assert "closing" in robot.phases and "lifting" in robot.phases


def test_closing_on_nothing_is_a_failed_grasp():
    robot = ScriptedArms(object_angle=None)
    with pytest.raises(GraspFailed, match="closed on nothing"):
        run(grasp_script(_motion()), robot)


def test_losing_contact_after_the_lift_is_a_slip():
    robot = ScriptedArms(object_angle=0.165, drops_after_lift=True)
    with pytest.raises(ObjectSlipped, match="lifting"):
        run(grasp_script(_motion()), robot)


def test_every_phase_has_a_budget():
    class StuckFingers(ScriptedArms):
        def apply(self, cmd) -> None:  # the grippers never open
            super().apply(cmd)
            self.fingers = {g: 0.1 for g in GRIPPERS}

    with pytest.raises(ManipulationTimeout, match="opening"):
        run(grasp_script(_motion(), ExecutionConfig(phase_budget_s=2.0)), StuckFingers())


def test_drop_releases_then_nudges_the_base_forward_and_stops_it():
    robot = ScriptedArms(object_angle=0.165)
    path = {a: np.array([[7, 1.0 - z, 0, 0, 0, 0, 0] for z in np.linspace(0, 1, 5)]) for a in ARMS}
    motion = DropMotion(lower=path, retract=path, raise_clear=path)
    run(drop_script(motion), robot)
    assert all(robot.finger_target[g] == pytest.approx(0.5) for g in GRIPPERS)
    assert robot.twists[0][0] > 0.0  # toward the obstruction
    assert robot.twists[-1] == (0.0, 0.0, 0.0)


def test_trajectory_timing_starts_and_ends_at_rest_and_respects_the_speed():
    path = np.linspace(np.zeros(7), np.ones(7), 50)
    tr: Trajectory = timed(path, max_velocity=0.5)
    t = np.linspace(0, tr.duration, 400)
    q = np.array([tr.sample(x) for x in t])
    v = np.abs(np.diff(q[:, 0])) / np.diff(t)
    assert v.max() <= 0.5 * 1.02
    assert v[0] < 0.3 * v.max() and v[-1] < 0.3 * v.max()  # eases in and out
    np.testing.assert_allclose(tr.sample(tr.duration), np.ones(7))

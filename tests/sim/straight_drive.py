"""A test tree: drive the base straight ahead at a constant speed, forever.

For runs whose only question is what the world does to a robot that drives on (into an
open hole, over a board): ``--tree tests.sim.straight_drive:create_root``. It never
succeeds or fails, so the run ends by the runner's checks (``fell``, the time limit).
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from bt_envtool.robot import Robot


class DriveStraight(py_trees.behaviour.Behaviour):
    """Command the body twist (``speed``, 0, 0) [m/s] every tick."""

    def __init__(self, speed: float) -> None:
        super().__init__(name=f"DriveStraight({speed:.2f} m/s)")
        self.speed = speed
        self.robot: Robot | None = None

    def setup(self, **kwargs: Any) -> None:
        self.robot = kwargs["robot"]

    def update(self) -> Status:
        assert self.robot is not None
        self.robot.set_base_velocity(self.speed, 0.0, 0.0)
        self.feedback_message = f"driving at {self.speed:.2f} m/s"
        return Status.RUNNING


def create_root(speed: float = 0.3) -> py_trees.behaviour.Behaviour:
    return DriveStraight(speed)

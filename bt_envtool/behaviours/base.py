"""What every behaviour of the escape tree shares: setup with the robot and services,
blackboard access with defaults, error reporting, and polling one background job.

Lifecycle (py_trees' skeleton behaviour): ``__init__`` takes configuration only and
registers blackboard keys; :meth:`RobotBehaviour.setup` receives ``robot`` and
``services`` and fails fast when either is missing; ``update`` never blocks.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from typing import Any, Generic, TypeVar

import numpy as np
import py_trees
from py_trees.common import Access, Status

from bt_envtool.behaviours import keys
from bt_envtool.errors import ErrorCode, SkillError
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup, Robot
from bt_envtool.robot_model import PR2_HEAD
from bt_envtool.services import Services
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at

T = TypeVar("T")
_log = logging.getLogger(__name__)


class SetupError(RuntimeError):
    """A behaviour was set up without what it needs (a programming error)."""


class RobotBehaviour(py_trees.behaviour.Behaviour):
    """A behaviour that talks to the robot and the shared services.

    Subclasses call :meth:`reads` / :meth:`writes` in ``__init__``; after :meth:`setup`
    the robot and services are :attr:`robot` and :attr:`services`.
    """

    def __init__(self, name: str) -> None:
        super().__init__(name=name)
        self.blackboard = self.attach_blackboard_client(name=name)
        self._robot: Robot | None = None
        self._services: Services | None = None
        self.writes(keys.ERROR)
        self.reads(keys.TICK)

    # --- configuration -----------------------------------------------------------------
    def reads(self, *names: str) -> None:
        for name in names:
            if not self.blackboard.is_registered(name, Access.WRITE):
                self.blackboard.register_key(key=name, access=Access.READ)

    def writes(self, *names: str) -> None:
        for name in names:
            if self.blackboard.is_registered(name, Access.READ):
                self.blackboard.unregister_key(name, clear=False)
            self.blackboard.register_key(key=name, access=Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        """Take ``robot`` and ``services`` from the tree's setup; raise when missing."""
        robot, services = kwargs.get("robot"), kwargs.get("services")
        if robot is None or services is None:
            missing = [n for n, v in (("robot", robot), ("services", services)) if v is None]
            raise SetupError(
                f"{self.name}: setup() needs {' and '.join(missing)} (tree.setup(robot=..., services=...))"
            )
        if not isinstance(robot, Robot):
            raise SetupError(f"{self.name}: robot {type(robot).__name__} does not implement bt_envtool.robot.Robot")
        if not isinstance(services, Services):
            raise SetupError(
                f"{self.name}: services must be bt_envtool.services.Services, got {type(services).__name__}"
            )
        self._robot, self._services = robot, services

    @property
    def robot(self) -> Robot:
        if self._robot is None:
            raise SetupError(f"{self.name}: ticked before setup(robot=..., services=...)")
        return self._robot

    @property
    def services(self) -> Services:
        if self._services is None:
            raise SetupError(f"{self.name}: ticked before setup(robot=..., services=...)")
        return self._services

    # --- blackboard ---------------------------------------------------------------------
    def read(self, name: str, default: Any = None) -> Any:
        """The value of a registered key, or ``default`` when it was never written."""
        return self.blackboard.get(name) if self.blackboard.exists(name) else default

    def write(self, name: str, value: Any) -> None:
        self.blackboard.set(name, value, overwrite=True)

    def increment(self, name: str, by: int = 1) -> int:
        value = int(self.read(name, 0)) + by
        self.write(name, value)
        return value

    def fail(self, code: ErrorCode, message: str, verdict: str | None = None, log: bool = True) -> Status:
        """Record a failure (code + message, and what it says about the target candidate)
        on ``/task/error`` and return FAILURE; ``log=False`` for a condition checked every
        tick that logs only when what it says changes."""
        tick = int(self.read(keys.TICK, 0))
        self.write(keys.ERROR, keys.TaskError(code, message, self.name, tick, verdict))
        self.feedback_message = f"{code}: {message}"
        if log:
            _log.info("%s failed: %s: %s", self.name, code, message)
        return Status.FAILURE

    def fail_from(self, error: SkillError) -> Status:
        verdict = error.details.get("verdict")
        return self.fail(error.code, str(error), None if verdict is None else str(verdict))


class Job(Generic[T]):
    """One background computation at a time: start, poll, cancel.

    ``poll()`` returns None while it runs and the finished future otherwise; a job
    replaced or cancelled before it finished is ignored (a running job cannot be stopped,
    its result is dropped).
    """

    def __init__(self) -> None:
        self._future: Future[T] | None = None

    @property
    def running(self) -> bool:
        return self._future is not None

    def start(self, services: Services, fn: Callable[..., T], *args: Any) -> None:
        self.cancel()
        self._future = services.executor.submit(fn, *args)

    def poll(self) -> Future[T] | None:
        if self._future is None or not self._future.done():
            return None
        future, self._future = self._future, None
        return future

    def cancel(self) -> None:
        if self._future is not None:
            self._future.cancel()
            self._future = None


def result_or_error(future: Future[T]) -> tuple[T, None] | tuple[None, SkillError]:
    """A finished job's result, or the :class:`SkillError` it raised (anything else raises)."""
    try:
        return future.result(), None
    except SkillError as exc:
        return None, exc


def look_at(behaviour: RobotBehaviour, pose: Pose2D, xyz: tuple[float, float, float]) -> None:
    """Point the head at the world point ``xyz`` [m] for the base at ``pose``."""
    torso = float(behaviour.robot.joint_positions(JointGroup.TORSO)[0])
    pan, tilt = head_angles_to_look_at(pose, xyz, PR2_HEAD.tilt_axis_height(torso))
    behaviour.robot.set_joint_targets(JointGroup.HEAD, np.array([pan, tilt]))


def stop_base(robot: Robot) -> None:
    robot.set_base_velocity(0.0, 0.0, 0.0)


def registered_keys(behaviours: Iterable[py_trees.behaviour.Behaviour]) -> dict[str, dict[str, list[str]]]:
    """``{key: {"read": [behaviour names], "write": [...]}}`` over a tree, for documentation."""
    out: dict[str, dict[str, list[str]]] = {}
    for b in behaviours:
        for client in b.blackboards:
            for key in sorted(client.read):
                out.setdefault(key, {"read": [], "write": []})["read"].append(b.name)
            for key in sorted(client.write):
                out.setdefault(key, {"read": [], "write": []})["write"].append(b.name)
    return dict(sorted(out.items()))

"""Executing grasp, lift and drop motions: pure scripts over observations (paper IV-D).

A script is a generator. Each control tick the caller (a behaviour) sends the robot's
current :class:`ArmState` and gets back a :class:`MotionCommand` to apply; the script
returns its outcome (``StopIteration.value``) or raises a typed
:class:`~bt_envtool.errors.ManipulationError`. Nothing here talks to a simulator, so the
scripts are tested with scripted observations, and one tick never blocks.

The motions themselves (joint paths) are planned beforehand
(:mod:`bt_envtool.skills.manipulation.grasp_planning`); the scripts stream them and react
to what the fingers sense:

* grasp: open the grippers, reach each arm's pre-grasp (planned paths), move both hands
  inward until a finger touches the object (or the planned inset is reached), close,
  check the finger angles (closed on nothing / on something), lift with both hands in
  lockstep, check the grip still holds.
* drop (the grasp reversed): lower, open, retract the hands backwards off the object
  while the base nudges toward the obstruction so the object falls the right way, raise
  the hands clear.

Every phase has a budget in simulated time; running out raises
:class:`~bt_envtool.errors.ManipulationTimeout`. Units: seconds, radians, metres.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Generator, Mapping
from dataclasses import dataclass, field

import numpy as np

from bt_envtool.errors import GraspFailed, ManipulationTimeout, ObjectSlipped
from bt_envtool.geometry import FloatArray
from bt_envtool.robot import GRIPPER_OF, GRIPPERS, JointGroup

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArmState:
    """What the robot senses of its arms this tick.

    Attributes:
        time: simulated time [s].
        arms: per arm group, joint positions [rad].
        fingers: per gripper group, the finger angle [rad] (0 closed, ~0.55 fully open).
        contact: per gripper group, whether its fingers touch something.
    """

    time: float
    arms: Mapping[JointGroup, FloatArray]
    fingers: Mapping[JointGroup, float]
    contact: Mapping[JointGroup, bool]


@dataclass(frozen=True)
class MotionCommand:
    """Targets for this tick; groups not named keep their previous targets.

    Attributes:
        arms: per arm group, joint position targets [rad].
        grippers: per gripper group, finger angle target [rad].
        gripper_effort: per gripper group, finger force limit [N m].
        base_twist: (vx, vy, wz) in the base frame [m/s, rad/s], or None to leave it.
        phase: what the script is doing (for feedback messages).
    """

    arms: Mapping[JointGroup, FloatArray] = field(default_factory=dict)
    grippers: Mapping[JointGroup, float] = field(default_factory=dict)
    gripper_effort: Mapping[JointGroup, float] = field(default_factory=dict)
    base_twist: tuple[float, float, float] | None = None
    phase: str = ""


@dataclass(frozen=True)
class Trajectory:
    """A timed joint path: ``positions[i]`` [rad] at ``times[i]`` [s] from its start."""

    times: FloatArray
    positions: FloatArray

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0

    def sample(self, t: float) -> FloatArray:
        """Linear interpolation at ``t`` [s] (clamped to the ends)."""
        if len(self.times) == 1 or t <= 0.0:
            return np.asarray(self.positions[0], dtype=float)
        if t >= self.times[-1]:
            return np.asarray(self.positions[-1], dtype=float)
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        t0, t1 = self.times[i], self.times[i + 1]
        a = (t - t0) / max(t1 - t0, 1e-9)
        return np.asarray(self.positions[i] + a * (self.positions[i + 1] - self.positions[i]), dtype=float)

    @property
    def end(self) -> FloatArray:
        return np.asarray(self.positions[-1], dtype=float)


def timed(path: FloatArray, max_velocity: float, min_duration: float = 0.2) -> Trajectory:
    """Time a dense joint path at a constant speed bounded by ``max_velocity`` [rad/s] on
    the fastest joint, easing in and out (raised cosine) so it starts and ends at rest."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) == 1:
        return Trajectory(np.array([0.0]), path)
    seg = np.max(np.abs(np.diff(path, axis=0)), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    # The raised cosine peaks at pi/2 times the mean speed.
    total = max(min_duration, float(s[-1]) * math.pi / 2 / max_velocity)
    frac = s / max(s[-1], 1e-12)
    times = np.arccos(1.0 - 2.0 * frac) / math.pi * total
    return Trajectory(times, path)


@dataclass(frozen=True)
class ExecutionConfig:
    """Parameters of the scripts.

    Attributes:
        dt: control period [s] (one script step per tick).
        open_angle: finger angle target to open [rad]; ``open_ok`` counts as open.
        grip_effort: finger force limit while holding [N m] (the PR2 drive's limit in sim).
        min_hold_angle: below this the fingers closed on nothing [rad] (3 cm board ~0.16).
        max_hold_angle: above this they closed on something too thick [rad].
        settle_velocity: finger angle change per tick below which the fingers have settled.
        phase_budget_s: simulated-time budget of any one phase [s].
        move_in_rate: move-in path samples advanced per tick (a 1 cm path: 0.2 m/s).
        cartesian_rate: lift / lower / retract path samples per tick.
        nudge_speed: base speed toward the obstruction during the drop [m/s].
    """

    dt: float = 0.05
    open_angle: float = 0.5
    open_ok: float = 0.45
    grip_effort: float = 20.0
    min_hold_angle: float = 0.05
    max_hold_angle: float = 0.40
    settle_velocity: float = 0.002
    phase_budget_s: float = 20.0
    move_in_rate: int = 1
    cartesian_rate: int = 1
    nudge_speed: float = 0.05


@dataclass(frozen=True)
class GraspMotion:
    """The planned motions of one grasp (joint paths per arm)."""

    reach: dict[JointGroup, Trajectory]  # to the pre-grasp, collision-free (RRT-Connect)
    reach_order: tuple[JointGroup, ...]  # arms reach one after the other
    move_in: dict[JointGroup, FloatArray]  # dense straight-line paths inward
    lift: dict[JointGroup, FloatArray]  # dense straight-line paths up (from the move-in end)


@dataclass(frozen=True)
class GraspOutcome:
    finger_angles: dict[JointGroup, float]
    move_in_fraction: dict[JointGroup, float]  # how far along the move-in each hand stopped
    duration_s: float


@dataclass(frozen=True)
class DropMotion:
    lower: dict[JointGroup, FloatArray]
    retract: dict[JointGroup, FloatArray]
    raise_clear: dict[JointGroup, FloatArray]


Script = Generator[MotionCommand, ArmState, object]


def _budget(start: float, now: float, config: ExecutionConfig, phase: str) -> None:
    if now - start > config.phase_budget_s:
        raise ManipulationTimeout(
            f"{phase} did not finish within {config.phase_budget_s:.0f} s of simulated time", phase=phase
        )


def open_grippers(config: ExecutionConfig) -> Generator[MotionCommand, ArmState, None]:
    """Open both grippers and wait until they are open."""
    state = yield MotionCommand(grippers={g: config.open_angle for g in GRIPPERS}, phase="opening the grippers")
    start = state.time
    while not all(state.fingers[g] >= config.open_ok for g in GRIPPERS):
        _budget(start, state.time, config, "opening the grippers")
        state = yield MotionCommand(phase="opening the grippers")


def follow_trajectories(
    trajectories: Mapping[JointGroup, Trajectory], config: ExecutionConfig, phase: str
) -> Generator[MotionCommand, ArmState, ArmState]:
    """Stream timed trajectories (all given arms at once) to their ends."""
    state = yield MotionCommand(phase=phase)
    start = state.time
    duration = max(t.duration for t in trajectories.values())
    while True:
        t = state.time - start
        state = yield MotionCommand(arms={g: tr.sample(t + config.dt) for g, tr in trajectories.items()}, phase=phase)
        if t >= duration + config.dt:
            return state


def stream_paths(
    paths: Mapping[JointGroup, FloatArray],
    rate: int,
    config: ExecutionConfig,
    phase: str,
    stop_on_contact: bool = False,
) -> Generator[MotionCommand, ArmState, dict[JointGroup, float]]:
    """Advance dense joint paths in lockstep, ``rate`` samples per tick. With
    ``stop_on_contact`` an arm stops where its gripper first touches something.

    Returns per arm the fraction of its path it went (1.0 = to the end)."""
    index = {g: 0 for g in paths}
    stopped: dict[JointGroup, float] = {}
    state = yield MotionCommand(phase=phase)
    start = state.time
    while len(stopped) < len(paths):
        _budget(start, state.time, config, phase)
        targets = {}
        for g, path in paths.items():
            if g in stopped:
                continue
            if stop_on_contact and state.contact[GRIPPER_OF[g]] and index[g] > 0:
                stopped[g] = index[g] / max(len(path) - 1, 1)
                _log.debug("%s: %s touched at %.0f%% of the move", phase, g.value, 100 * stopped[g])
                continue
            index[g] = min(index[g] + rate, len(path) - 1)
            targets[g] = path[index[g]]
            if index[g] == len(path) - 1:
                stopped[g] = 1.0
        state = yield MotionCommand(arms=targets, phase=phase)
    # Let the drives catch up with the last targets.
    for _ in range(4):
        state = yield MotionCommand(phase=phase)
    return stopped


def close_grippers(config: ExecutionConfig) -> Generator[MotionCommand, ArmState, dict[JointGroup, float]]:
    """Close both grippers with the grip effort and wait until the fingers stop moving."""
    state = yield MotionCommand(
        grippers={g: 0.0 for g in GRIPPERS}, gripper_effort={g: config.grip_effort for g in GRIPPERS}, phase="closing"
    )
    start = state.time
    last = dict(state.fingers)
    still = 0
    while still < 4:
        _budget(start, state.time, config, "closing the grippers")
        state = yield MotionCommand(phase="closing")
        moving = any(abs(state.fingers[g] - last[g]) > config.settle_velocity for g in GRIPPERS)
        still = 0 if moving else still + 1
        last = dict(state.fingers)
    return dict(state.fingers)


def check_hold(
    fingers: Mapping[JointGroup, float], contact: Mapping[JointGroup, bool], config: ExecutionConfig, when: str
) -> None:
    """Raise :class:`GraspFailed` unless both grippers hold something of a sensible size."""
    for g in GRIPPERS:
        angle = fingers[g]
        if angle < config.min_hold_angle:
            raise GraspFailed(
                f"{when}: the {g.value.replace('_', ' ')} closed on nothing (finger angle {angle:.3f} rad)",
                gripper=g.value,
                finger_angle=angle,
            )
        if angle > config.max_hold_angle:
            raise GraspFailed(
                f"{when}: the {g.value.replace('_', ' ')} closed on something too thick ({angle:.3f} rad)",
                gripper=g.value,
                finger_angle=angle,
            )
        if not contact[g]:
            raise GraspFailed(f"{when}: the {g.value.replace('_', ' ')} feels no contact", gripper=g.value)


def grasp_script(motion: GraspMotion, config: ExecutionConfig | None = None) -> Script:
    """Reach, move in until contact, close, check, lift, check (see the module docstring)."""
    c = config or ExecutionConfig()
    state = yield MotionCommand(phase="starting the grasp")
    t0 = state.time
    yield from open_grippers(c)
    for arm in motion.reach_order:
        yield from follow_trajectories({arm: motion.reach[arm]}, c, f"reaching the pre-grasp ({arm.value})")
    fraction = yield from stream_paths(motion.move_in, c.move_in_rate, c, "moving in", stop_on_contact=True)
    fingers = yield from close_grippers(c)
    state = yield MotionCommand(phase="checking the grip")
    check_hold(fingers, state.contact, c, "after closing")
    yield from stream_paths(motion.lift, c.cartesian_rate, c, "lifting")
    for _ in range(round(0.5 / c.dt)):
        state = yield MotionCommand(phase="holding")
    try:
        check_hold(state.fingers, state.contact, c, "after lifting")
    except GraspFailed as exc:
        raise ObjectSlipped(f"the object slipped while lifting: {exc}", **exc.details) from exc
    return GraspOutcome(dict(state.fingers), fraction, state.time - t0)


def drop_script(motion: DropMotion, config: ExecutionConfig | None = None) -> Script:
    """Lower, open, retract while nudging the base forward, raise the hands clear."""
    c = config or ExecutionConfig()
    state = yield MotionCommand(phase="starting the drop")
    t0 = state.time
    yield from stream_paths(motion.lower, c.cartesian_rate, c, "lowering")
    yield MotionCommand(grippers={g: c.open_angle for g in GRIPPERS}, phase="releasing")
    for _ in range(round(0.4 / c.dt)):
        state = yield MotionCommand(phase="releasing")
    nudge = MotionCommand(base_twist=(c.nudge_speed, 0.0, 0.0), phase="retracting")
    state = yield nudge
    yield from stream_paths(motion.retract, c.cartesian_rate, c, "retracting")
    state = yield MotionCommand(base_twist=(0.0, 0.0, 0.0), phase="retracting")
    yield from stream_paths(motion.raise_clear, c.cartesian_rate, c, "raising the hands")
    return state.time - t0


@dataclass(frozen=True)
class ReleaseMotion:
    """Letting go after a failed grasp or a slip: open, pull the hands back and up."""

    retract: dict[JointGroup, FloatArray]


def release_script(motion: ReleaseMotion, config: ExecutionConfig | None = None) -> Script:
    """Open both grippers, wait, then stream the retract paths."""
    c = config or ExecutionConfig()
    state = yield MotionCommand(
        grippers={g: c.open_angle for g in GRIPPERS}, base_twist=(0.0, 0.0, 0.0), phase="releasing"
    )
    t0 = state.time
    for _ in range(round(0.4 / c.dt)):
        state = yield MotionCommand(phase="releasing")
    yield from stream_paths(motion.retract, c.cartesian_rate, c, "pulling the hands back")
    return state.time - t0

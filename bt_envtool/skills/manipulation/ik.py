"""Inverse kinematics within joint limits, and straight-line Cartesian paths.

:meth:`ArmKinematics.inverse` is one local solve that ignores joint limits (values like
12.3 rad come back). :func:`solve_ik` turns it into a usable solver: it brings every joint
onto the 2*pi branch nearest a reference (continuous joints always; bounded joints when a
turn by 2*pi lands inside the limits), rejects results outside the limits, verifies the
tool pose by forward kinematics, restarts from random seeds, and returns the valid solution
nearest the reference among the first few found. :func:`cartesian_path` follows a straight
line (position) with a slerp (orientation) by seeded IK, step by step, and refuses a step
that makes any joint jump (a branch switch would make the hand flail).

Arm joints are revolute (a turn by 2*pi leaves the pose unchanged). Units: metres,
radians. Poses: 4x4 homogeneous transforms of the tool frame in the base frame (as
:meth:`ArmKinematics.tool_pose`).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from bt_envtool.errors import IKFailed
from bt_envtool.geometry import FloatArray, Validity
from bt_envtool.robot import ArmKinematics, JointGroup

_log = logging.getLogger(__name__)


TWO_PI = 2.0 * math.pi
_LIMIT_SLACK = 1e-6  # [rad] results this far outside a limit are clipped onto it


def pose_error(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """Position [m] and orientation [rad] difference of two 4x4 poses."""
    dp = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    cos = 0.5 * (float(np.trace(a[:3, :3].T @ b[:3, :3])) - 1.0)
    return dp, math.acos(max(-1.0, min(1.0, cos)))


def nearest_branch(q: FloatArray, reference: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray | None:
    """``q`` [rad] with each joint moved by a multiple of 2*pi to the value nearest
    ``reference`` that lies within [lower, upper] (continuous joints have infinite limits);
    None when some joint has no such value."""
    q = np.asarray(q, dtype=float)
    ref = np.asarray(reference, dtype=float)
    out = ref + (q - ref + math.pi) % TWO_PI - math.pi  # nearest to the reference
    for j in np.flatnonzero((out < lower - _LIMIT_SLACK) | (out > upper + _LIMIT_SLACK)):
        # The nearest branch is out of limits: the one just inside, if any.
        k_lo = math.ceil((lower[j] - _LIMIT_SLACK - out[j]) / TWO_PI)
        k_hi = math.floor((upper[j] + _LIMIT_SLACK - out[j]) / TWO_PI)
        if k_lo > k_hi:
            return None
        k = k_lo if out[j] < lower[j] else k_hi
        out[j] += k * TWO_PI
    return np.asarray(np.clip(out, lower, upper))


def _sample_seed(rng: np.random.Generator, lower: FloatArray, upper: FloatArray) -> FloatArray:
    lo = np.where(np.isfinite(lower), lower, -math.pi)
    hi = np.where(np.isfinite(upper), upper, math.pi)
    return np.asarray(rng.uniform(lo, hi))


def _position_text(pose: FloatArray) -> str:
    x, y, z = (float(v) for v in pose[:3, 3])
    return f"({x:.3f}, {y:.3f}, {z:.3f}) m"


class _Attempt:
    """Why local solves were rejected (counts per reason) and the best position error."""

    def __init__(self) -> None:
        self.best_position_error = math.inf
        self.reasons: dict[str, int] = {}

    def reject(self, reason: str) -> None:
        self.reasons[reason] = self.reasons.get(reason, 0) + 1

    def summary(self) -> str:
        return ", ".join(f"{n} {r}" for r, n in sorted(self.reasons.items(), key=lambda kv: -kv[1]))


def _verified(
    kinematics: ArmKinematics,
    group: JointGroup,
    tool_pose: FloatArray,
    torso: float,
    q_raw: FloatArray,
    reference: FloatArray,
    limits: tuple[FloatArray, FloatArray],
    position_tol: float,
    orientation_tol: float,
    is_valid: Validity | None,
    attempt: _Attempt,
) -> FloatArray | None:
    """``q_raw`` on the branch nearest ``reference``, if within limits, on target and valid."""
    if not np.all(np.isfinite(q_raw)):
        attempt.reject("not finite")
        return None
    q = nearest_branch(q_raw, reference, *limits)
    if q is None:
        attempt.reject("outside joint limits")
        return None
    dp, dr = pose_error(kinematics.tool_pose(group, q, torso), tool_pose)
    attempt.best_position_error = min(attempt.best_position_error, dp)
    if dp > position_tol or dr > orientation_tol:
        attempt.reject("off target")
        return None
    if is_valid is not None and not is_valid(q):
        attempt.reject("in collision")
        return None
    return q


def solve_ik(
    kinematics: ArmKinematics,
    group: JointGroup,
    tool_pose: FloatArray,
    torso: float,
    *,
    seed: FloatArray,
    rng: np.random.Generator,
    restarts: int = 30,
    is_valid: Validity | None = None,
    position_tol: float = 0.005,
    orientation_tol: float = math.radians(2.0),
    prefer_near: FloatArray | None = None,
    max_solutions: int = 3,
    max_iterations: int = 200,
) -> FloatArray:
    """A joint configuration [rad] that puts the tool at ``tool_pose``, within limits.

    Solves from ``seed`` first, then from up to ``restarts`` seeds drawn uniformly within
    the limits by ``rng`` (deterministic for a given generator state). A result counts when
    it is within the limits (after moving joints by multiples of 2*pi towards
    ``prefer_near``), its forward kinematics is within ``position_tol`` [m] and
    ``orientation_tol`` [rad] of the target, and ``is_valid`` (e.g. a collision checker)
    accepts it. Of the first ``max_solutions`` that count, the one nearest ``prefer_near``
    (default: ``seed``) in joint space is returned.

    Raises:
        IKFailed: no configuration counted; the message gives the target position.
    """
    if restarts < 0 or max_solutions < 1:
        raise ValueError(f"need restarts >= 0 and max_solutions >= 1, got {restarts}, {max_solutions}")
    tool_pose = np.asarray(tool_pose, dtype=float)
    lower, upper = kinematics.joint_limits(group)
    seed = np.asarray(seed, dtype=float)
    reference = seed if prefer_near is None else np.asarray(prefer_near, dtype=float)
    attempt = _Attempt()
    found: list[FloatArray] = []
    for i in range(restarts + 1):
        start = seed if i == 0 else _sample_seed(rng, lower, upper)
        q_raw, _, _ = kinematics.inverse(group, tool_pose, torso, start, max_iterations)
        q = _verified(
            kinematics,
            group,
            tool_pose,
            torso,
            q_raw,
            reference,
            (lower, upper),
            position_tol,
            orientation_tol,
            is_valid,
            attempt,
        )
        if q is not None:
            found.append(q)
            if len(found) >= max_solutions:
                break
    if not found:
        raise IKFailed(
            f"no IK solution for the {group.value} tool at {_position_text(tool_pose)} within joint limits"
            f"{' and collision free' if is_valid is not None else ''} from {restarts + 1} seeds "
            f"({attempt.summary()}; best position error {attempt.best_position_error:.3f} m)",
            group=group.value,
            target=tool_pose[:3, 3].tolist(),
        )
    return min(found, key=lambda q: float(np.linalg.norm(q - reference)))


def interpolate_pose(start: FloatArray, end: FloatArray, fractions: FloatArray) -> list[FloatArray]:
    """Poses along the straight line from ``start`` to ``end`` (slerp in orientation) at
    the given fractions in [0, 1]."""
    rotations = Rotation.from_matrix(np.stack([start[:3, :3], end[:3, :3]]))
    slerp = Slerp([0.0, 1.0], rotations)
    out = []
    for f, R in zip(fractions, slerp(fractions).as_matrix(), strict=True):
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = (1.0 - f) * start[:3, 3] + f * end[:3, 3]
        out.append(T)
    return out


def cartesian_path(
    kinematics: ArmKinematics,
    group: JointGroup,
    start_q: FloatArray,
    start_pose: FloatArray | None,
    end_pose: FloatArray,
    torso: float,
    *,
    step: float = 0.01,
    angle_step: float = math.radians(3.0),
    max_joint_step: float = 0.15,
    is_valid: Validity | None = None,
    position_tol: float = 0.005,
    orientation_tol: float = math.radians(2.0),
    max_iterations: int = 100,
) -> FloatArray:
    """Joint waypoints (N, n_joints) [rad] that move the tool on a straight line.

    The line runs from ``start_pose`` (None: the tool pose at ``start_q``) to ``end_pose``
    in steps of at most ``step`` [m] and ``angle_step`` [rad]; each step is solved by IK
    seeded with the previous one (no random restarts). The first row is ``start_q``.

    Raises:
        IKFailed: a step has no solution within limits (or ``is_valid`` rejects it), or some
            joint would move more than ``max_joint_step`` [rad] in one step (a branch
            switch); the message names the step and its position.
    """
    if step <= 0.0 or angle_step <= 0.0 or max_joint_step <= 0.0:
        raise ValueError("step, angle_step and max_joint_step must be > 0")
    q_prev = np.asarray(start_q, dtype=float)
    end_pose = np.asarray(end_pose, dtype=float)
    start = kinematics.tool_pose(group, q_prev, torso) if start_pose is None else np.asarray(start_pose, dtype=float)
    distance, angle = pose_error(start, end_pose)
    n = max(1, math.ceil(max(distance / step, angle / angle_step)))
    lower, upper = kinematics.joint_limits(group)
    path = [q_prev]
    for i, target in enumerate(interpolate_pose(start, end_pose, np.arange(1, n + 1) / n), start=1):
        attempt = _Attempt()
        q_raw, _, _ = kinematics.inverse(group, target, torso, q_prev, max_iterations)
        q = _verified(
            kinematics,
            group,
            target,
            torso,
            q_raw,
            q_prev,
            (lower, upper),
            position_tol,
            orientation_tol,
            is_valid,
            attempt,
        )
        where = f"step {i}/{n} of the straight {group.value} move to {_position_text(target)}"
        if q is None:
            raise IKFailed(f"{where}: {attempt.summary()}", group=group.value, step=i, target=target[:3, 3].tolist())
        jump = float(np.max(np.abs(q - q_prev)))
        if jump > max_joint_step:
            raise IKFailed(
                f"{where}: a joint would jump {jump:.2f} rad (> {max_joint_step:.2f}), a branch switch",
                group=group.value,
                step=i,
                target=target[:3, 3].tolist(),
            )
        path.append(q)
        q_prev = q
    _log.debug("cartesian path %s: %d steps over %.3f m, %.2f rad", group.value, n, distance, angle)
    return np.array(path)

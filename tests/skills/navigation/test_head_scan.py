"""Head pointing: the camera's optical axis passes through the target (checked by forward
kinematics written out here from the URDF offsets), angles follow the PR2 convention and
stay within limits, and the look-around sees all round."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import HEAD_CAMERA_FOVX, PR2_HEAD
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at, scan_sequence

HEAD_HEIGHT = PR2_HEAD.tilt_axis_height(0.1)  # torso lifted 0.1 m


def _camera_ray(base: Pose2D, pan: float, tilt: float, head_height: float) -> tuple[np.ndarray, np.ndarray]:
    """World position and unit optical axis of the camera (URDF chain: base -> pan -> tilt -> camera)."""
    g = PR2_HEAD
    # In the pan link (after turning by pan): tilt axis at (tilt_offset, 0, 0); camera offset
    # (forward, 0, up) rotated by tilt about +y (positive looks down).
    ct, st = math.cos(tilt), math.sin(tilt)
    cam_in_pan = np.array(
        [g.tilt_offset + ct * g.camera_forward + st * g.camera_up, 0.0, -st * g.camera_forward + ct * g.camera_up]
    )
    axis_in_pan = np.array([ct, 0.0, -st])
    heading = base.yaw + pan
    ch, sh = math.cos(heading), math.sin(heading)
    pan_xy = base.to_world((g.pan_axis_x, 0.0))
    position = np.array([pan_xy[0] + ch * cam_in_pan[0], pan_xy[1] + sh * cam_in_pan[0], head_height + cam_in_pan[2]])
    axis = np.array([ch * axis_in_pan[0], sh * axis_in_pan[0], axis_in_pan[2]])
    return position, axis


def _miss_distance(base: Pose2D, target: tuple[float, float, float], pan: float, tilt: float) -> float:
    origin, axis = _camera_ray(base, pan, tilt, HEAD_HEIGHT)
    v = np.asarray(target) - origin
    assert v @ axis > 0.0, "the target is behind the camera"
    return float(np.linalg.norm(v - (v @ axis) * axis))


@pytest.mark.parametrize(
    "base, target",
    [
        (Pose2D(0.0, 0.0, 0.0), (2.0, 0.0, 0.0)),
        (Pose2D(1.0, 2.0, 0.7), (3.0, 1.0, 0.0)),
        (Pose2D(-1.0, 0.5, -2.0), (-1.5, 2.5, 0.4)),
        (Pose2D(0.0, 0.0, 0.0), (1.0, -0.5, 1.8)),
        (Pose2D(2.0, 2.0, math.pi), (0.5, 2.2, 0.1)),
    ],
)
def test_the_optical_axis_passes_through_the_target(base: Pose2D, target: tuple[float, float, float]) -> None:
    pan, tilt = head_angles_to_look_at(base, target, HEAD_HEIGHT)
    assert _miss_distance(base, target, pan, tilt) < 1e-6


def test_pr2_sign_convention() -> None:
    base = Pose2D(0.0, 0.0, 0.0)
    pan, tilt = head_angles_to_look_at(base, (2.0, 0.0, 0.0), HEAD_HEIGHT)
    assert pan == pytest.approx(0.0, abs=1e-9) and 0.4 < tilt < 0.7  # floor 2 m ahead: look down
    pan_left, _ = head_angles_to_look_at(base, (0.0, 2.0, 0.0), HEAD_HEIGHT)
    assert pan_left == pytest.approx(math.atan2(2.0, -PR2_HEAD.pan_axis_x), abs=1e-9)  # left is positive
    _, tilt_up = head_angles_to_look_at(base, (2.0, 0.0, 2.5), HEAD_HEIGHT)
    assert tilt_up < 0.0  # above the head: look up
    # The base's pose is respected: the same world target from a turned base.
    pan_turned, _ = head_angles_to_look_at(Pose2D(0.0, 0.0, math.pi / 2), (0.0, 2.0, 0.0), HEAD_HEIGHT)
    assert pan_turned == pytest.approx(0.0, abs=1e-9)


def test_angles_are_clipped_to_the_joint_limits() -> None:
    base = Pose2D(0.0, 0.0, 0.0)
    pan, tilt = head_angles_to_look_at(base, (-3.0, 0.001, 0.0), HEAD_HEIGHT)  # straight behind
    assert pan == pytest.approx(2.8)
    pan, tilt = head_angles_to_look_at(base, (0.1, 0.0, 0.0), HEAD_HEIGHT)  # at its feet
    assert tilt == pytest.approx(1.3)
    _, tilt = head_angles_to_look_at(base, (0.5, 0.0, 5.0), HEAD_HEIGHT)  # the ceiling
    assert tilt == pytest.approx(-0.4)
    with pytest.raises(ValueError):
        head_angles_to_look_at(base, (math.nan, 0.0, 0.0), HEAD_HEIGHT)


def test_look_around_sees_all_round_at_two_tilts() -> None:
    poses = scan_sequence("rotate")
    pans = sorted({p for p, _ in poses})
    tilts = sorted({t for _, t in poses})
    assert len(tilts) == 2 and 0.45 <= tilts[0] <= 0.65 and 0.85 <= tilts[1] <= 1.05
    assert pans[0] == pytest.approx(-2.6) and pans[-1] == pytest.approx(2.6)
    assert max(np.diff(pans)) <= 0.7 < HEAD_CAMERA_FOVX  # neighbouring views overlap
    # With the field of view the pans cover every direction but a sliver behind.
    half = HEAD_CAMERA_FOVX / 2
    directions = np.linspace(-math.pi, math.pi, 721)
    seen = np.zeros_like(directions, dtype=bool)
    for p in pans:
        seen |= np.abs(np.angle(np.exp(1j * (directions - p)))) <= half
    assert seen[np.abs(directions) < math.pi - 0.1].all()
    # Back and forth: the head never swings across its whole range in one move.
    steps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(poses)]
    assert max(steps) < 0.75
    for p, t in poses:
        assert -2.8 <= p <= 2.8 and -0.4 <= t <= 1.3
    assert scan_sequence("wall") == poses == scan_sequence("frontier")


def test_look_ahead_and_unknown_kinds() -> None:
    ((pan, tilt),) = scan_sequence("look_ahead")
    assert pan == 0.0 and 0.6 <= tilt <= 0.9
    with pytest.raises(ValueError, match="unknown scan kind"):
        scan_sequence("spin")  # type: ignore[arg-type]

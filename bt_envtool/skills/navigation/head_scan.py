"""Where to point the PR2's head: look-at angles and scan sequences.

Convention (PR2 URDF): ``head_pan_joint`` turns about +z, positive to the left;
``head_tilt_joint`` turns about the pan link's +y, positive looks DOWN. The camera's
optical axis is the tilt link's +x.

Head geometry (``pr2_description``, base frame ``base_footprint``): the pan axis stands at
x = -0.067 m; the tilt axis lies 0.068 m in front of it, 1.172 m + torso lift above the
floor; the camera (``head_plate_frame`` + 0.05 m, as ``sim_sapien`` mounts it) sits
0.0232 m in front of and 0.1145 m above the tilt axis. :func:`head_angles_to_look_at`
solves for these offsets exactly, so the optical axis passes through the target.

Units: metres, radians.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_HEAD, HeadGeometry

ScanKind = Literal["rotate", "wall", "frontier", "look_ahead"]


# Look-around for a 'rotate' waypoint: pans at two tilts (near floor, then far floor),
# swept back and forth so the head never jumps across the whole range.
ROTATE_PANS = tuple(float(p) for p in np.linspace(-2.6, 2.6, 9))  # 0.65 rad apart (57 deg FOV: overlap)
# Floor seen at the image's centre column, torso down (vertical half-FOV 0.387 rad):
NEAR_TILT = 0.95  # floor about 0.3-1.9 m from the camera
FAR_TILT = 0.55  # floor about 0.9-6 m (the depth camera's far limit)
LOOK_AHEAD = (0.0, 0.75)  # straight ahead, floor about 0.6-3.3 m: what the base drives into


def head_angles_to_look_at(
    base_pose: Pose2D, target_xyz: ArrayLike, head_height: float | None = None, geometry: HeadGeometry = PR2_HEAD
) -> tuple[float, float]:
    """Pan and tilt [rad] that put ``target_xyz`` (world [m]) on the camera's optical axis,
    clipped to the joint limits.

    ``head_height``: height [m] of the tilt axis above the floor (``geometry.tilt_axis_height
    (torso)``); None means torso down. A target too close to the head to be centred (within
    the camera's 0.11 m offset) gets the nearest feasible tilt.
    """
    target = np.asarray(target_xyz, dtype=float).reshape(3)
    if not np.all(np.isfinite(target)):
        raise ValueError(f"target must be finite, got {target}")
    height = geometry.tilt_axis_height() if head_height is None else float(head_height)
    local = base_pose.to_local(target[:2])
    dx, dy = local[0] - geometry.pan_axis_x, local[1]
    pan = math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-9 else 0.0
    # In the pan link's vertical plane: target at (u, w) from the tilt axis.
    u = math.hypot(dx, dy) - geometry.tilt_offset
    w = target[2] - height
    rho = math.hypot(u, w)
    # The optical axis is the line z = camera_up in the tilt frame: sin(tilt + phi) rho = camera_up.
    phi = math.atan2(w, u)
    ratio = geometry.camera_up / rho if rho > 0.0 else 1.0
    tilt = math.asin(min(max(ratio, -1.0), 1.0)) - phi
    tilt = math.atan2(math.sin(tilt), math.cos(tilt))
    pan = min(max(pan, geometry.pan_limits[0]), geometry.pan_limits[1])
    tilt = min(max(tilt, geometry.tilt_limits[0]), geometry.tilt_limits[1])
    return pan, tilt


def scan_sequence(kind: ScanKind) -> list[tuple[float, float]]:
    """Head (pan, tilt) [rad] poses to visit in order.

    * ``rotate``, ``wall``, ``frontier``: the look-around at an exploration waypoint: pans
      -2.6..2.6 rad in 9 steps at the near tilt, then back at the far tilt. With the 57 deg
      field of view this sees all round except +-0.05 rad straight behind, which the
      exploration sensor model assumes for every waypoint kind.
    * ``look_ahead``: one pose, straight ahead and down, for driving.
    """
    if kind in ("rotate", "wall", "frontier"):
        return [(p, NEAR_TILT) for p in ROTATE_PANS] + [(p, FAR_TILT) for p in reversed(ROTATE_PANS)]
    if kind == "look_ahead":
        return [LOOK_AHEAD]
    raise ValueError(f"unknown scan kind {kind!r}; expected one of rotate, wall, frontier, look_ahead")

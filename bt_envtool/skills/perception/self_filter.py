"""The robot's own body as the camera sees it, as boxes for the self filter: points inside
them are the robot, not the world, for every function that turns camera points into map
knowledge (the ``exclude`` argument of the perception skills).

* :func:`robot_self_filter`: the base box and, while carrying, the carried object grown by
  the grip and the arms reaching out to it (sizes in :class:`SelfFilterConfig`).
* :func:`arm_boxes`: both arms at their joint positions. Perception must not take the
  robot's arms for obstacles or candidate objects (in the "ready" posture they stand out
  half a metre to each side, in view). From the robot's own kinematic model each arm
  becomes two boxes in the world (the upper arm with the shoulder, the forearm with the
  gripper): the axis-aligned boxes, in the base frame, of their links' collision hulls,
  grown by a margin.

Units: metres, radians; world frame.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D, rectangle_corners
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.skills.perception.boxes import OrientedBox


@dataclass(frozen=True)
class SelfFilterConfig:
    """Sizes of the robot's self-filter boxes (:func:`robot_self_filter`) [m].

    Attributes:
        base_size: the base box (x, y, z extents), centred on the base and standing on
            the floor: the PR2's 0.67 m square base, its torso, shoulders and tucked arms
            (the camera sees the base top, ~0.35 m high, at steep tilts, and the shoulders
            and upper arms when it pans far round).
        grip_margin: the carried box grows by this on every side: the fingers and wrists
            holding its edges.
        shoulder_height: top of the arms box (the shoulders with the torso down, plus room).
        max_pitch_deg: the carried box reaches down by its length times the tangent of
            this [deg]: pinched at its near corners, a board's far end droops and swings
            (gen_s1_0017: a 0.98 m board's far end seen at 0.59 m, 0.10 m under its held
            height, and lower while driving, where the box grown by ``grip_margin`` ended
            at 0.57 m: its points became obstacles under the board, where the camera
            never sees the floor again, on the drop stance).
    """

    base_size: tuple[float, float, float] = (0.70, 0.70, 1.5)
    grip_margin: float = 0.10
    shoulder_height: float = 1.0
    max_pitch_deg: float = 12.0

    def __post_init__(self) -> None:
        if len(self.base_size) != 3 or min(self.base_size) <= 0.0:
            raise ValueError(f"base_size must be three positive extents, got {self.base_size}")
        if self.grip_margin < 0.0 or self.shoulder_height <= 0.0:
            raise ValueError("grip_margin must be >= 0 and shoulder_height > 0")


def robot_self_filter(
    base_pose: Pose2D, carried: OrientedBox | None = None, config: SelfFilterConfig | None = None
) -> list[OrientedBox]:
    """World boxes around the robot's own body, for the ``exclude`` argument of the
    perception skills: points inside them are the robot, not the world.

    Always the base box (:attr:`SelfFilterConfig.base_size`, around the base centre). With a
    ``carried`` object (its world box, e.g. ``Candidate.as_box()`` moved to where the
    grippers hold it) also that box grown by ``grip_margin`` (the grippers on its edges)
    and reaching down as far as its far end droops (``max_pitch_deg``), and an arms box:
    in the base frame, the span from the base centre to the far side of the grown carried
    box, as wide as the wider of the two, from the grown box's bottom up to
    ``shoulder_height`` (the forearms reaching out to the grip). Floor points inside them
    are lost while a board is held low, which only hides floor, never invents any (and
    under the board the camera sees no floor anyway).
    """
    cfg = config or SelfFilterConfig()
    sx, sy, sz = cfg.base_size
    boxes = [OrientedBox.in_base_frame(base_pose, (0.0, 0.0, sz / 2), (sx, sy, sz))]
    if carried is None:
        return boxes
    m = cfg.grip_margin
    grown = OrientedBox(
        carried.center, (carried.size[0] + 2 * m, carried.size[1] + 2 * m, carried.size[2] + 2 * m), carried.yaw
    )
    boxes.append(grown)
    corners = rectangle_corners(grown.center[:2], grown.size[:2], grown.yaw)
    local = np.array([base_pose.to_local(c) for c in corners])
    x0, x1 = 0.0, max(float(local[:, 0].max()), 0.0)
    y0, y1 = min(float(local[:, 1].min()), -sy / 2), max(float(local[:, 1].max()), sy / 2)
    z0 = max(grown.center[2] - grown.size[2] / 2, 0.0)
    z1 = max(cfg.shoulder_height, z0)
    # Its far half, down to where the far end droops.
    near, far = float(local[:, 0].min()), float(local[:, 0].max())
    droop = (far - near - 2 * m) * math.tan(math.radians(cfg.max_pitch_deg))
    if droop > 0.0 and z0 > 0.0:
        mid, bottom = (near + far) / 2, max(z0 - droop, 0.0)
        centre = ((mid + far) / 2, (local[:, 1].min() + local[:, 1].max()) / 2, (bottom + z0) / 2)
        size = (far - mid, float(local[:, 1].max() - local[:, 1].min()), z0 - bottom)
        boxes.append(OrientedBox.in_base_frame(base_pose, centre, size))
    if x1 > x0:
        boxes.append(
            OrientedBox.in_base_frame(
                base_pose, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), (x1 - x0, y1 - y0, z1 - z0)
            )
        )
    return boxes


# Links whose names hold one of these go in the upper-arm box; the rest in the forearm box.
_UPPER = ("shoulder", "upper_arm", "elbow")


def arm_boxes(
    kinematics: ArmKinematics, base: Pose2D, arm_q: Mapping[JointGroup, FloatArray], torso: float, margin: float = 0.05
) -> list[OrientedBox]:
    """World boxes around both arms at ``arm_q`` (two per arm), grown by ``margin`` [m]."""
    out = []
    for group in ARMS:
        hulls = kinematics.link_hulls(group)
        poses = kinematics.link_poses(group, np.asarray(arm_q[group], dtype=float), torso)
        parts: dict[bool, list[FloatArray]] = {True: [], False: []}
        for link, pose in poses.items():
            upper = any(tag in link for tag in _UPPER)
            for v in hulls.get(link, []):
                parts[upper].append(v @ pose[:3, :3].T + pose[:3, 3])
        for pts in parts.values():
            if not pts:
                continue
            p = np.concatenate(pts)
            lo, hi = p.min(axis=0) - margin, p.max(axis=0) + margin
            centre, size = (lo + hi) / 2, hi - lo
            out.append(OrientedBox.in_base_frame(base, tuple(centre), tuple(size)))  # type: ignore[arg-type]
    return out

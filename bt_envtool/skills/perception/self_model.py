"""The robot's own body as the camera sees it: boxes around the arms for the self filter.

Perception must not take the robot's arms for obstacles or candidate objects (in the
"ready" posture they stand out half a metre to each side, in view). From the arms' joint
positions and the robot's own kinematic model, each arm becomes two boxes in the world
(the upper arm with the shoulder, the forearm with the gripper): the axis-aligned boxes,
in the base frame, of their links' collision hulls, grown by a margin.

Units: metres.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.skills.perception.types import OrientedBox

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

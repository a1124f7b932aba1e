"""The PR2's own kinematic model (SAPIEN's bundled Pinocchio), as :class:`bt_envtool.robot.ArmKinematics`.

Poses are in the base frame: the model is evaluated with the virtual base joints (x, y,
yaw, z, roll, pitch) at zero, so the articulation root coincides with ``base_footprint``.
No world state is involved.
"""

from __future__ import annotations

import threading

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray
from bt_envtool.robot import JointGroup
from sim_sapien.pr2 import GROUP_JOINTS, PR2
from sim_sapien.pr2_description import SUSPENSION_JOINTS, VIRTUAL_JOINTS

TOOL_LINKS = {JointGroup.LEFT_ARM: "l_gripper_tool_frame", JointGroup.RIGHT_ARM: "r_gripper_tool_frame"}


class PinocchioKinematics:
    """FK/IK of the arms; thread-safe (one lock), so planners may run in an executor."""

    def __init__(self, pr2: PR2) -> None:
        self._pr2 = pr2
        self._model = pr2.articulation.create_pinocchio_model()
        self._lock = threading.Lock()
        self._dof = pr2.articulation.dof
        self._link_index = {link.name: i for i, link in enumerate(pr2.articulation.links)}
        self._torso = pr2.joint_index["torso_lift_joint"]
        self._arm_idx = {g: np.array([pr2.joint_index[n] for n in GROUP_JOINTS[g]]) for g in TOOL_LINKS}
        limits = np.asarray(pr2.articulation.get_qlimits(), dtype=float).reshape(-1, 2)
        self._limits = limits
        self._arm_links = {
            g: tuple(
                link.name
                for link in pr2.articulation.links
                if link.name.startswith("l_" if g is JointGroup.LEFT_ARM else "r_") and len(link.collision_shapes) > 0
            )
            for g in TOOL_LINKS
        }
        self._rest = np.zeros(self._dof)
        # Stay near the tucked posture for joints outside the solved group.
        self._rest[:] = pr2.qpos()
        self._rest[[pr2.joint_index[n] for n in VIRTUAL_JOINTS + SUSPENSION_JOINTS]] = 0.0

    def joint_limits(self, group: JointGroup) -> tuple[FloatArray, FloatArray]:
        idx = [self._pr2.joint_index[n] for n in GROUP_JOINTS[group]]
        lim = self._limits[idx]
        return lim[:, 0].copy(), lim[:, 1].copy()

    def arm_link_names(self, group: JointGroup) -> tuple[str, ...]:
        """Links of an arm that have collision geometry."""
        return self._arm_links[group]

    def link_hulls(self, group: JointGroup) -> dict[str, list[FloatArray]]:
        return {name: _shape_vertices(self._pr2.links[name]) for name in self._arm_links[group]}

    def body_hulls(self, torso: float) -> list[FloatArray]:
        arm_links = set(self._arm_links[JointGroup.LEFT_ARM]) | set(self._arm_links[JointGroup.RIGHT_ARM])
        body = [
            link.name
            for link in self._pr2.articulation.links
            if link.name not in arm_links and len(link.collision_shapes) > 0
        ]
        q = self._rest.copy()
        q[self._torso] = torso
        out: list[FloatArray] = []
        with self._lock:
            self._model.compute_forward_kinematics(q)
            poses = {
                n: np.asarray(self._model.get_link_pose(self._link_index[n]).to_transformation_matrix()) for n in body
            }
        for name in body:
            T = poses[name]
            out.extend(v @ T[:3, :3].T + T[:3, 3] for v in _shape_vertices(self._pr2.links[name]))
        return out

    def _full_q(self, group: JointGroup, arm_q: FloatArray, torso: float) -> FloatArray:
        q = self._rest.copy()
        q[self._torso] = torso
        q[self._arm_idx[group]] = arm_q
        return q

    def tool_pose(self, group: JointGroup, arm_q: FloatArray, torso: float) -> FloatArray:
        with self._lock:
            self._model.compute_forward_kinematics(self._full_q(group, arm_q, torso))
            return np.asarray(
                self._model.get_link_pose(self._link_index[TOOL_LINKS[group]]).to_transformation_matrix(), dtype=float
            )

    def link_poses(self, group: JointGroup, arm_q: FloatArray, torso: float) -> dict[str, FloatArray]:
        with self._lock:
            self._model.compute_forward_kinematics(self._full_q(group, arm_q, torso))
            return {
                name: np.asarray(
                    self._model.get_link_pose(self._link_index[name]).to_transformation_matrix(), dtype=float
                )
                for name in self._arm_links[group]
            }

    def inverse(
        self, group: JointGroup, tool_pose: FloatArray, torso: float, seed: FloatArray, max_iterations: int = 200
    ) -> tuple[FloatArray, bool, float]:
        mask = np.zeros(self._dof, dtype=np.int32)
        mask[self._arm_idx[group]] = 1
        with self._lock:
            q, ok, err = self._model.compute_inverse_kinematics(
                self._link_index[TOOL_LINKS[group]],
                sapien.Pose(np.asarray(tool_pose, dtype=float)),
                initial_qpos=self._full_q(group, seed, torso),
                active_qmask=mask,
                max_iterations=max_iterations,
            )
        return np.asarray(q, dtype=float)[self._arm_idx[group]], bool(ok), float(np.linalg.norm(err))


def _shape_vertices(link: sapien.physx.PhysxArticulationLinkComponent) -> list[FloatArray]:
    """Each collision shape of a link as (N, 3) vertices in the link frame."""
    out: list[FloatArray] = []
    for shape in link.collision_shapes:
        local = shape.local_pose.to_transformation_matrix()
        if isinstance(shape, sapien.physx.PhysxCollisionShapeConvexMesh):
            v = np.asarray(shape.get_vertices(), dtype=float) * np.asarray(shape.scale, dtype=float)
        elif isinstance(shape, sapien.physx.PhysxCollisionShapeBox):
            h = np.asarray(shape.half_size, dtype=float)
            v = np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        else:
            continue
        out.append(v @ local[:3, :3].T + local[:3, 3])
    return out

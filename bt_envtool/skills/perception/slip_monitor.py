"""Watching a carried object for slip (paper V-B: "the object occasionally slipped during
locomotion").

Two senses, both the robot's own:

* the fingers: each gripper must keep touching something with its fingers at the angle
  they settled at when the object was lifted; fingers that close further, or a lost
  contact, mean the object is sliding out;
* the head camera: the object is in view in front of the robot. The height of its top
  face at its far end and its sideways position, in the base frame, must stay where they
  were after the lift; a shift beyond ``slip_distance`` is a slip (the object pitched in the
  grip, or slid sideways).

The monitor reports :class:`~bt_envtool.errors.ObjectSlipped` with the object's last seen
pose. Units: metres, radians.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bt_envtool.errors import ObjectSlipped
from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import GRIPPERS, CameraFrame, JointGroup
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SlipConfig:
    """Parameters of the slip monitor.

    Attributes:
        finger_closing: fingers closing this much beyond their hold angle [rad] = slipping.
        contact_grace_ticks: contact may flicker for this many consecutive ticks.
        slip_distance: camera-measured shift of the object [m] that counts as a slip (its far
            end dropping or rising, or its sideways position).
        view_margin: the object's top is searched in its expected footprint grown by this [m],
        band: within this height [m] of its expected top.
        min_points: fewer top points than this in a frame: not seen (no verdict).
        view_edge_px: the far edge and the mid-length sides must project this far [px]
            inside the image for a verdict.
    """

    finger_closing: float = 0.04
    contact_grace_ticks: int = 6
    slip_distance: float = 0.05
    view_margin: float = 0.10
    band: float = 0.10
    min_points: int = 150
    view_edge_px: float = 2.0


def min_far_end_rise(
    length: float, lift: float, grip_along: float, max_pitch_deg: float = 5.0, floor: float = 0.03
) -> float:
    """How far [m] the top of a lifted object's far end must rise above where it lay for the
    grasp to count as holding it: the ``lift`` [m] less what a pitch of ``max_pitch_deg`` in
    the grip lowers the far end, ``length - grip_along`` [m] beyond the hands, and never
    under ``floor`` (clear of the sensor's noise: an object left lying rises 0).

    A board pinched at its near end pitches in the grip by its weight's moment: a 1.0 m
    board needs 0.066 m (the old fixed 0.07), and a 1.39 m, 2.7 kg one, held and pitched by
    4-5 deg, whose far end rose 0.05 m, was judged slipped and let go (generated
    gen_s1_0007), then refused as having no stance where it fell back."""
    lever = max(length - grip_along, 0.0)
    return max(floor, lift - lever * math.tan(math.radians(max_pitch_deg)))


@dataclass(frozen=True)
class HeldView:
    """The held object as one frame saw it (base frame): the height of its top face at its
    far end (a plane fitted to the top's points, extrapolated), its lateral centre, and
    how many top points were seen."""

    far_top_z: float
    center_y: float
    n_points: int


def base_frame_points(frame: CameraFrame, base: Pose2D) -> FloatArray:
    """The frame's valid points expressed in the base frame (x forward, y left, z up), the
    base tilted by the frame's ``base_tilt`` (roll about x, then pitch about y, on the floor
    under the base centre): what the robot holds stays put in this frame while a wheel
    climbs a board, where in a level frame a load's far end would rise by centimetres."""
    flat = np.asarray(frame.points_world).reshape(-1, 3)
    # Index arrays per column: a boolean row mask over an (N, 3) array gathers ~10x slower.
    keep = np.flatnonzero(np.isfinite(flat[:, 0]))
    x, y, z = (flat[keep, k].astype(float) for k in range(3))
    c, s = np.cos(base.yaw), np.sin(base.yaw)
    dx, dy = x - base.xy[0], y - base.xy[1]
    level = np.column_stack([c * dx + s * dy, -s * dx + c * dy, z])
    roll, pitch = frame.base_tilt
    if roll == 0.0 and pitch == 0.0:
        return level
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]]) @ np.array(
        [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]]
    )
    return np.asarray(level @ tilt)  # row vectors: (tilt^T p)^T = p^T tilt


def measure_held(frame: CameraFrame, expected: OrientedBox, config: SlipConfig | None = None) -> HeldView | None:
    """The held object's top face near where it should be (base frame), or None when the
    view cannot judge it: its far edge or the sides at mid-length, where it should be, are
    outside the image (the head looks elsewhere: the points in view are a part of the
    object, whose centre and far end a fit would misjudge), or too few points are seen."""
    c = config or SlipConfig()
    top = expected.center[2] + expected.size[2] / 2
    half_l, half_w = expected.size[0] / 2, expected.size[1] / 2
    cy, sy = np.cos(expected.yaw), np.sin(expected.yaw)
    marks = np.array([(half_l, -half_w), (half_l, half_w), (0.0, -half_w), (0.0, half_w)])
    marks_base = np.asarray(expected.center[:2]) + marks @ np.array([[cy, sy], [-sy, cy]])
    marks_world = np.column_stack([frame.base_pose.to_world(marks_base), np.full(len(marks), top)])
    if not frame.in_image(marks_world, c.view_edge_px).all():
        return None
    pts = base_frame_points(frame, frame.base_pose)
    sx, sy = expected.size[0] + 2 * c.view_margin, expected.size[1] + 2 * c.view_margin
    region = OrientedBox((expected.center[0], expected.center[1], top), (sx, sy, 2 * c.band), expected.yaw)
    pts = pts[region.contains(pts)]
    if len(pts) < c.min_points:
        return None
    # Along the object's axis: a plane z = a + b u through the top's points, read at the far end.
    cu, su = np.cos(expected.yaw), np.sin(expected.yaw)
    u = (pts[:, 0] - expected.center[0]) * cu + (pts[:, 1] - expected.center[1]) * su
    b, a = np.polyfit(u, pts[:, 2], 1)
    far = float(a + b * expected.size[0] / 2)
    return HeldView(far, float(np.median(pts[:, 1])), len(pts))


class HeldObjectMonitor:
    """Watches a lifted object; call :meth:`check_grip` every tick, :meth:`check_view` per frame."""

    def __init__(
        self, expected: OrientedBox, hold_angles: Mapping[JointGroup, float], config: SlipConfig | None = None
    ) -> None:
        self.config = config or SlipConfig()
        self.expected = expected
        self.hold_angles = dict(hold_angles)
        self.reference: HeldView | None = None
        self.last_seen_world: Pose2D | None = None
        self._no_contact = {g: 0 for g in GRIPPERS}

    def check_grip(self, fingers: Mapping[JointGroup, float], contact: Mapping[JointGroup, bool]) -> None:
        """Raise :class:`ObjectSlipped` when the fingers say the object is sliding out."""
        for g in GRIPPERS:
            self._no_contact[g] = 0 if contact[g] else self._no_contact[g] + 1
            closing = self.hold_angles[g] - fingers[g]
            if closing > self.config.finger_closing:
                self._slipped(f"the {g.value.replace('_', ' ')} closed by {closing:.3f} rad: the object slides out")
            if self._no_contact[g] > self.config.contact_grace_ticks:
                self._slipped(f"the {g.value.replace('_', ' ')} lost contact with the object")

    def check_view(self, frame: CameraFrame) -> HeldView | None:
        """Measure the object in ``frame``; raise :class:`ObjectSlipped` when it moved."""
        view = measure_held(frame, self.expected, self.config)
        if view is None:
            return None
        base = frame.base_pose
        cx, cy = base.to_world((self.expected.center[0], view.center_y))
        self.last_seen_world = Pose2D(float(cx), float(cy), base.yaw + self.expected.yaw)
        if self.reference is None:
            self.reference = view
            return view
        shift = max(abs(view.far_top_z - self.reference.far_top_z), abs(view.center_y - self.reference.center_y))
        if shift > self.config.slip_distance:
            self._slipped(f"the camera sees the object {shift:.3f} m from where it was held")
        return view

    def _slipped(self, why: str) -> None:
        pose = self.last_seen_world
        where = f"; last seen at ({pose.x:.2f}, {pose.y:.2f})" if pose is not None else ""
        raise ObjectSlipped(f"{why}{where}", last_seen=None if pose is None else (pose.x, pose.y, pose.yaw))

"""Dual-arm grasp geometry for a box-like candidate (paper IV-D), from perception only.

The PR2 cannot pick a thin board off the floor; it pinches a board resting on a raised
support at its two side edges, one gripper per edge. Measured in SAPIEN
(``shared/notes/sapien-pr2.md`` and this project's prototype runs):

* The grippers point *forward* (tool x along the base's x) with their jaws vertical
  (tool y up), so the flat pads lie on the board's top and bottom faces and their length
  runs along the board: the pinch then resists the board's weight moment about the line
  through both grips. Grippers pointing inward act as a hinge and the board pivots out.
* The palm and wrist must stay clear of the board, so the pads grip the board's *near*
  corners: ``grip_along`` (4 cm) beyond its near edge, ``grip_inset`` (2.5 cm) inside each
  side edge. The board's centre of mass then lies ahead of the grips, so when released it
  falls forward, away from the robot (the paper's drop direction).
* The shoulders' hulls reach 0.18 m ahead of the base centre at board height and the base
  front is at 0.334 m, so the board's near edge stands ``near_edge_ahead`` (0.38 m) ahead
  of the base centre: the base front 4.6 cm short of the board, its support further away.
  For a board resting high that is too close for the elbow, and the stance stands further
  back (:mod:`bt_envtool.skills.manipulation.grasp_reach`).
* The robot approaches along the board's length axis, so the board's width lies between
  the hands (W/2 <= ~0.5 m is within reach) and its length points along the base's x,
  which is the direction it must lie across the obstruction.

This module holds the pinch itself (:class:`GraspConfig`, :func:`check_graspable`, the hand
poses and the "ready" posture); where the base stands for it, and which end of the object
it docks at, is :mod:`bt_envtool.skills.manipulation.grasp_stance`.

Hand poses are in the base frame (``base_footprint``: x forward, y left, z up); a
:class:`BoxEstimate` is in the world frame. Units: metres, radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from bt_envtool.errors import InvalidCandidate, ManipulationError
from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle
from bt_envtool.robot import ARMS, JointGroup
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.perception.boxes import OrientedBox, TopFaceBox

_SIDE = {JointGroup.LEFT_ARM: 1.0, JointGroup.RIGHT_ARM: -1.0}
# [m]: an object whose bottom is this close to z = 0 lies on the floor (perception's
# ``ClusterConfig.floor_contact_tol``); one resting higher, but too low, is on a low support.
FLOOR_CONTACT = 0.04


@dataclass(frozen=True)
class GraspConfig:
    """Parameters of the edge pinch.

    Attributes:
        near_edge_ahead: base centre to the object's near edge, along the approach [m]
            (the stance's standoff: ``grasp_reach.choose_standoff`` sets it per object).
        grip_along: tool frame beyond the near edge, along the approach [m].
        grip_inset: tool frame inside each side edge [m].
        pregrasp_clearance: pre-grasp tool frame outside each side edge [m] (paper: 5 cm
            from the edges; 6 cm leaves room for the finger pads' width).
        lift_height: how far the hands lift the object [m].
        approach_distance: the approach pose stands this far behind the grasp pose [m].
        ready_tool: tool position of the left hand in the "ready" posture (the right hand
            mirrors it): hands high and out, so the base can dock under nothing [m].
        min_bottom_height: lowest object bottom the arms can pinch [m] (the notes: floor
            level is out of reach; a 0.45 m support worked).
        max_top_height: highest object top [m].
        max_width: widest object between the hands [m].
        max_length: longest object the arms can hold forward [m].
        max_thickness: thickest edge the jaws open around [m] (jaw gap ~8 cm open).
        min_size: smallest extent accepted as a real object [m].
        max_axis_turn: the object's length axis may point at most this far off the base
            heading for the pinch [rad]; further, the base does not stand at its end.
    """

    near_edge_ahead: float = 0.38
    grip_along: float = 0.04
    grip_inset: float = 0.025
    pregrasp_clearance: float = 0.06
    lift_height: float = 0.15
    approach_distance: float = 0.6
    ready_tool: tuple[float, float, float] = (0.30, 0.60, 0.85)
    min_bottom_height: float = 0.30
    max_top_height: float = 1.0
    max_width: float = 1.0
    max_length: float = 1.6
    max_thickness: float = 0.06
    min_size: float = 0.01
    max_axis_turn: float = math.radians(20.0)

    def __post_init__(self) -> None:
        for name in (
            "near_edge_ahead",
            "grip_along",
            "grip_inset",
            "pregrasp_clearance",
            "lift_height",
            "approach_distance",
            "max_width",
            "max_length",
            "max_thickness",
            "min_size",
            "max_axis_turn",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"GraspConfig.{name} must be a positive finite number, got {value!r}")
        if self.near_edge_ahead <= PR2_BASE.body_length / 2:
            raise ValueError("GraspConfig.near_edge_ahead must leave the object ahead of the base front")


@dataclass(frozen=True)
class BoxEstimate(TopFaceBox):
    """A perceived box-like object, as the grasp needs it (world frame).

    Attributes:
        center_xy: centre of the top face [m]; yaw: direction of the length axis [rad];
        length >= width: top-face extents [m]; thickness [m]; top_height: z of the top [m].
    """

    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float


def turned(box: BoxEstimate) -> BoxEstimate:
    """``box`` as pinched from a side: its width axis taken as the one the base faces along
    (``yaw`` + 90 deg), so ``length`` is its width (the extent laid along the crossing) and
    ``width`` its length (between the hands); ``length >= width`` no longer holds."""
    return replace(box, yaw=box.yaw + math.pi / 2, length=box.width, width=box.length)


def can_pinch(box: BoxEstimate, config: GraspConfig) -> bool:
    """Whether :func:`check_graspable` passes."""
    try:
        check_graspable(box, config)
    except InvalidCandidate:
        return False
    return True


def nearest_axis(box: BoxEstimate, base_yaw: float) -> BoxEstimate:
    """``box``, or :func:`turned` ``box`` where its width axis is nearer the base heading
    ``base_yaw`` [rad] than its length axis: the box as the hands pinch it for a base
    standing there. A nearly square board's length and width can swap between views (0.97
    x 0.89 m in gen_s1_0018: chosen from a side, seen at the dock with its axes swapped)."""
    along = abs(math.cos(box.yaw - base_yaw))
    return box if along >= abs(math.sin(box.yaw - base_yaw)) else turned(box)


@dataclass(frozen=True)
class HandPoses:
    """Tool poses (4x4, base frame) of one edge pinch, per arm, for the base where it is.

    Attributes:
        pregrasp, grasp, lift: per arm.
        held_box: the object's expected box in the base frame once lifted.
    """

    pregrasp: dict[JointGroup, FloatArray]
    grasp: dict[JointGroup, FloatArray]
    lift: dict[JointGroup, FloatArray]
    held_box: OrientedBox


def forward_pinch_rotation() -> FloatArray:
    """Tool orientation of the pinch: tool x forward, jaws (tool y) vertical."""
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    return np.column_stack([x, y, np.cross(x, y)])


def tool_pose(position: Sequence[float], rotation: FloatArray | None = None) -> FloatArray:
    """A 4x4 tool pose at ``position`` [m] (base frame) with the pinch orientation."""
    out = np.eye(4)
    out[:3, :3] = forward_pinch_rotation() if rotation is None else rotation
    out[:3, 3] = position
    return out


def check_graspable(box: BoxEstimate, config: GraspConfig) -> None:
    """Raise :class:`InvalidCandidate` (one sentence, with the numbers) when the arms cannot
    pinch this object: degenerate, too big, too thick, or on a support too low or high. Its
    ``verdict`` detail names the case for the run report: ``degenerate``,
    ``too_wide_to_hold``, ``too_long_to_hold``, ``too_thick_for_the_jaws``, ``on_the_floor``
    (bottom within :data:`FLOOR_CONTACT` of the floor), ``too_low``, ``too_high``."""
    dims = (box.length, box.width, box.thickness)
    if not all(math.isfinite(v) for v in (*dims, box.top_height, *box.center_xy, box.yaw)):
        raise InvalidCandidate(f"candidate has non-finite dimensions or pose: {dims}", dims=dims, verdict="degenerate")
    if min(dims) < config.min_size:
        raise InvalidCandidate(
            f"candidate is degenerate: dimensions {tuple(round(v, 3) for v in dims)} m", dims=dims, verdict="degenerate"
        )
    low = "on_the_floor" if box.bottom_height <= FLOOR_CONTACT else "too_low"
    checks = (
        (
            box.width > config.max_width,
            "too_wide_to_hold",
            f"too wide to hold between the hands: {box.width:.2f} m > {config.max_width}",
        ),
        (
            box.length > config.max_length,
            "too_long_to_hold",
            f"too long to hold: {box.length:.2f} m > {config.max_length}",
        ),
        (
            box.thickness > config.max_thickness,
            "too_thick_for_the_jaws",
            f"too thick for the jaws: {box.thickness:.3f} m > {config.max_thickness}",
        ),
        (
            box.bottom_height < config.min_bottom_height,
            low,
            f"rests too low to pinch: bottom at {box.bottom_height:.2f} m < {config.min_bottom_height} m "
            "(the PR2 cannot pick a thin board off the floor)",
        ),
        (box.top_height > config.max_top_height, "too_high", f"rests too high: top at {box.top_height:.2f} m"),
    )
    for failed, verdict, message in checks:
        if failed:
            raise InvalidCandidate(f"candidate out of reach: {message}", dims=dims, verdict=verdict)


def hand_poses(box: BoxEstimate, base: Pose2D, config: GraspConfig | None = None) -> HandPoses:
    """The pinch's tool poses for the base at ``base`` (where it really stands after
    docking, not where it was meant to): computed in the object's frame, facing along the
    object's length axis nearest the base heading, and expressed in the base frame.

    Raises :class:`ManipulationError` when that axis is turned more than
    ``max_axis_turn`` off the base heading: the base stands beside the object, not at its
    end (a stance chosen from a first view that saw only part of it, with its length
    across), and the hands would be sent across its length."""
    c = config or GraspConfig()
    check_graspable(box, c)
    axis = box.yaw if math.cos(box.yaw - base.yaw) >= 0 else box.yaw + math.pi
    rel = wrap_angle(axis - base.yaw)  # the object's axis in the base frame
    if abs(rel) > c.max_axis_turn:
        raise ManipulationError(
            f"the base does not face along the object: its length axis, as seen now, is "
            f"{math.degrees(abs(rel)):.0f} deg off the base heading (at most {math.degrees(c.max_axis_turn):.0f})",
            axis_turn_deg=math.degrees(rel),
        )
    centre = base.to_local(box.center_xy)
    cr, sr = math.cos(rel), math.sin(rel)
    u, v = np.array([cr, sr]), np.array([-sr, cr])  # along and across the object, base frame
    rot = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]]) @ forward_pinch_rotation()
    near = centre - (box.length / 2) * u
    z_mid = box.top_height - box.thickness / 2
    half = box.width / 2
    pre, grip, lift = {}, {}, {}
    for arm in ARMS:
        s = _SIDE[arm]
        at = near + c.grip_along * u
        pre[arm] = tool_pose((*(at + s * (half + c.pregrasp_clearance) * v), z_mid), rot)
        grip[arm] = tool_pose((*(at + s * (half - c.grip_inset) * v), z_mid), rot)
        lift[arm] = tool_pose((*(at + s * (half - c.grip_inset) * v), z_mid + c.lift_height), rot)
    held = OrientedBox(
        (float(centre[0]), float(centre[1]), z_mid + c.lift_height), (box.length, box.width, box.thickness), rel
    )
    return HandPoses(pre, grip, lift, held)


def ready_poses(config: GraspConfig | None = None) -> dict[JointGroup, FloatArray]:
    """Tool poses (base frame) of the "ready" posture: hands high and out, pads forward."""
    c = config or GraspConfig()
    rx, ry, rz = c.ready_tool
    return {arm: tool_pose((rx, _SIDE[arm] * ry, rz)) for arm in ARMS}

"""Collision checking for one arm, for IK and motion planning (:class:`ArmCollisionChecker`).

A check runs in two phases:

1. Spheres (broad phase, vectorised): every sphere of the arm
   (:mod:`~bt_envtool.skills.manipulation.arm_spheres`) keeps its clearance from the
   obstacle boxes (:class:`OrientedBox` in the base frame; exact sphere-box distance), the
   robot's own body (base, torso, head: face planes of the hulls of
   :meth:`ArmKinematics.body_hulls`, a lower bound of the distance) and the other arm's
   spheres at a fixed configuration.
2. Hulls (narrow phase, only for the pairs that failed phase 1): a face-plane separating
   test of the link's hull and the other shape
   (:mod:`~bt_envtool.skills.manipulation.convex_pieces`).

Clearances: ``margin`` [m] to obstacles; ``self_margin`` [m] to the robot's own body and the
other arm. ``self_margin`` is negative by default because the convex hulls over-fill the
robot's concave meshes: in the PR2's standard tuck the upper arm sits 2.8 cm inside the
base's hull and the two tucked arms 2.8 cm inside each other's (the simulation does not
collide the robot with itself, so this only keeps planned motions plausible).
:meth:`ArmCollisionChecker.escaping` relaxes the self checks near a start posture that is
nested in (or even through) the robot's own hulls, so that the arm can get out of it.

Pairs mounted together are not checked, and links moved by one joint are looked up on a
grid of that joint (:mod:`~bt_envtool.skills.manipulation.arm_pair_filter`). The arm's own
links are not checked against each other.

Cost on the PR2 (2-core machine): ~50-60 us per check away from contact (~30 us of it the
forward kinematics), +10-25 us per narrow-phase pair; building a checker ~20-50 ms (the
single-joint grid, whose body part is cached per kinematics object).

Units: metres, radians. Frame: the robot's base frame (x forward, y left, z up, floor at 0).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import BoolArray, FloatArray, IntArray, Validity
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.arm_pair_filter import (
    SWEEP_STEP,
    JointTable,
    arms_mounted_pairs,
    body_mounted_pairs,
    other_arm_group,
    single_joint_links,
    single_joint_sweep,
)
from bt_envtool.skills.manipulation.arm_spheres import arm_sphere_model
from bt_envtool.skills.manipulation.convex_pieces import (
    BoxArrays,
    ConvexPiece,
    PlaneSet,
    body_pieces,
    hull_separation,
)
from bt_envtool.skills.manipulation.kinematics_cache import cache_get, cache_put
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)


class ArmCollisionChecker:
    """``checker(q) -> bool``: True when an arm configuration [rad] is collision free.

    Args:
        kinematics: the robot's kinematic model.
        group: the arm to check.
        torso: torso lift [m] (fixed while the arm moves).
        obstacles: boxes in the base frame that no arm link may come within ``margin`` of.
        include_body: check against the robot's base, torso and head.
        other_arm_q: the other arm's joint positions [rad], held fixed; None: not checked.
        margin: required clearance [m] to obstacles and ``touchable``.
        self_margin: required clearance [m] to the robot's body and other arm; negative
            allows that much overlap of the (over-filling) convex hulls.
        ignore_links: links that may touch ``touchable`` (e.g. the finger links that
            straddle the edge of the board being grasped); they still avoid ``obstacles``.
        touchable: boxes in the base frame that every link except ``ignore_links`` avoids.
        tolerate_self_contacts_at: a configuration [rad]; the body pieces and other-arm
            hulls that the arm touches there, or comes within ``tolerance_distance`` [m] of
            its clearance to, are not checked at all (obstacles always are). Prefer
            :meth:`escaping`, which limits this to the neighbourhood of a start posture.

    ``min_clearance(q)`` gives a lower bound of the smallest clearance [m] to the boxes;
    ``colliding_links(q)`` names the links that violate their clearance.

    Targets (boxes, then body pieces) are stacked as face planes so that the broad phase for
    all of them is one matrix product. No mutable state: thread-safe if the kinematics is.
    """

    def __init__(
        self,
        kinematics: ArmKinematics,
        group: JointGroup,
        torso: float,
        obstacles: Sequence[OrientedBox],
        *,
        include_body: bool = True,
        other_arm_q: FloatArray | None = None,
        margin: float = 0.01,
        self_margin: float = -0.04,
        ignore_links: frozenset[str] = frozenset(),
        touchable: Sequence[OrientedBox] = (),
        tolerate_self_contacts_at: FloatArray | None = None,
        tolerance_distance: float = 0.05,
    ) -> None:
        if not math.isfinite(margin) or margin < 0.0:
            raise ValueError(f"margin must be >= 0 [m], got {margin}")
        if not math.isfinite(self_margin):
            raise ValueError(f"self_margin must be finite [m], got {self_margin}")
        self._arguments = {
            "obstacles": tuple(obstacles),
            "include_body": include_body,
            "other_arm_q": None if other_arm_q is None else np.array(other_arm_q, dtype=float),
            "margin": margin,
            "self_margin": self_margin,
            "ignore_links": ignore_links,
            "touchable": tuple(touchable),
        }
        self.kinematics = kinematics
        self.group = group
        self.torso = float(torso)
        self.margin = float(margin)
        self.self_margin = float(self_margin)
        self.model = model = arm_sphere_model(kinematics, group)
        unknown = set(ignore_links) - set(model.link_names)
        if unknown:
            raise ValueError(f"ignore_links not among {group.value}'s links: {sorted(unknown)}")
        targets: list[ConvexPiece] = []
        reaches: list[FloatArray] = []
        thresholds: list[float] = []
        self._add_boxes(obstacles, touchable, ignore_links, targets, reaches, thresholds)
        if include_body:  # the robot's body pieces, less the pairs mounted together
            pieces = body_pieces(kinematics, self.torso)
            mounted = body_mounted_pairs(kinematics, group, self.torso)[model.hull_index]
            targets.extend(pieces)
            reaches.append(np.where(mounted, -np.inf, model.radii[:, None] + self.self_margin))
            thresholds.extend([self.self_margin] * len(pieces))
        self._n_planar = len(targets)
        self._planes = PlaneSet.of(targets)
        self._reach = np.hstack(reaches)
        self._other_c: FloatArray | None = None
        if other_arm_q is not None:
            self._add_other_arm(np.asarray(other_arm_q, dtype=float), targets, thresholds)
        self._targets = tuple(targets)
        self._thresholds = np.array(thresholds, dtype=float)
        self.tolerated: tuple[int, ...] = ()  # indices of tolerated targets
        if tolerate_self_contacts_at is not None:
            self._tolerate_self_contacts(np.asarray(tolerate_self_contacts_at, dtype=float), tolerance_distance)
        self._tables = self._single_joint_tables()
        if self._other_c is not None:
            self._other_reach2_1: FloatArray = self._other_reach2 + 1.0  # for homogeneous centres

    # --- construction ---------------------------------------------------------------
    def _add_boxes(
        self,
        obstacles: Sequence[OrientedBox],
        touchable: Sequence[OrientedBox],
        ignore_links: frozenset[str],
        targets: list[ConvexPiece],
        reaches: list[FloatArray],
        thresholds: list[float],
    ) -> None:
        """Boxes (obstacles, then touchable) as targets; unchecked pairs get reach -inf."""
        model = self.model
        boxes = [*obstacles, *touchable]
        self._n_boxes = len(boxes)
        self._boxes = BoxArrays.of(boxes)
        targets.extend(self._boxes.pieces())
        box_reach = np.repeat(model.radii[:, None] + self.margin, len(boxes), axis=1)
        ignored = np.array([name in ignore_links for name in model.sphere_links()], dtype=bool)
        box_reach[np.ix_(ignored, np.arange(len(obstacles), len(boxes)))] = -np.inf
        self._box_checked = np.isfinite(box_reach)
        reaches.append(box_reach)
        thresholds.extend([self.margin] * len(boxes))

    def _add_other_arm(self, other_arm_q: FloatArray, targets: list[ConvexPiece], thresholds: list[float]) -> None:
        """The other arm at ``other_arm_q``: fixed spheres (squared reach, -inf for mounted
        pairs) for the broad phase and its hulls as targets."""
        model, kinematics = self.model, self.kinematics
        other = other_arm_group(self.group)
        theirs = arm_sphere_model(kinematics, other)
        poses = theirs.stack_poses(kinematics.link_poses(other, other_arm_q, self.torso))
        self._other_c = theirs.world_centers(poses)
        self._other_c2 = np.einsum("ok,ok->o", self._other_c, self._other_c)
        self._other_t_m2 = np.ascontiguousarray(-2.0 * self._other_c.T)
        self._other_h = np.ascontiguousarray(np.r_[self._other_t_m2, self._other_c2[None, :]])
        self._other_hull = theirs.hull_index
        targets.extend(theirs.world_hulls(poses))
        thresholds.extend([self.self_margin] * len(theirs.hulls))
        mounted = arms_mounted_pairs(kinematics, self.group, self.torso)[np.ix_(model.hull_index, theirs.hull_index)]
        reach = np.maximum(model.radii[:, None] + theirs.radii[None, :] + self.self_margin, 0.0)
        self._other_reach2 = np.where(mounted, -np.inf, reach**2)

    def _tolerate_self_contacts(self, q: FloatArray, distance: float) -> None:
        """Stop checking the body pieces and other-arm hulls that the arm comes within
        ``distance`` [m] of its clearance to at ``q`` (for every link: an arm tucked
        against the other one needs all of its links to get out)."""
        poses = self._poses(q)
        targets = sorted(
            {
                target
                for hull, target in self._candidate_pairs(self.model.world_centers(poses), slack=distance)
                if target >= self._n_boxes
                and self._pair_separation(poses, hull, target, distance) <= self._thresholds[target] + distance
            }
        )
        for target in targets:
            if target < self._n_planar:
                self._reach[:, target] = -np.inf
            else:
                self._other_reach2[:, self._other_hull == target - self._n_planar] = -np.inf
        self.tolerated = tuple(targets)
        if targets:
            _log.info(
                "%s: not checking %d body pieces and %d other-arm hulls that it touches at the start",
                self.group.value,
                sum(t < self._n_planar for t in targets),
                sum(t >= self._n_planar for t in targets),
            )

    def _single_joint_tables(self) -> tuple[JointTable, ...]:
        """Sweep each single-joint link over its joint's range, then take its spheres out of
        the per-check broad phase. A grid sample stands for angles up to half a step away,
        so the clearance it needs grows by what a hull vertex moves in half a step (URDF
        joint axes pass through the child link's origin). The body part of a table depends
        on the robot only and is cached."""
        model = self.model
        lower, upper = self.kinematics.joint_limits(self.group)
        n_body = self._n_planar - self._n_boxes
        box_columns = np.arange(self._n_planar) < self._n_boxes
        tolerated = tuple(t - self._n_boxes for t in self.tolerated if t < self._n_planar)  # body pieces
        tables = []
        for link, joint in single_joint_links(self.kinematics, self.group, self.torso).items():
            angles, poses = single_joint_sweep(self.kinematics, self.group, self.torso, link, joint)
            spheres = np.flatnonzero(model.link_index == link)
            hulls = np.unique(model.hull_index[spheres])
            slack = 0.5 * SWEEP_STEP * max(float(np.linalg.norm(model.hulls[h].vertices, axis=1).max()) for h in hulls)
            valid = self._sweep_valid(spheres, poses, box_columns, True, slack)
            if n_body:
                key = ("body_table", self.group, round(self.torso, 4), round(self.self_margin, 4), link, tolerated)
                body_valid: BoolArray | None = cache_get(self.kinematics, key)
                if body_valid is None:
                    body_valid = self._sweep_valid(spheres, poses, ~box_columns, False, slack)
                    cache_put(self.kinematics, key, body_valid)
                valid = valid & body_valid
            continuous = not (math.isfinite(lower[joint]) and math.isfinite(upper[joint]))
            step = float(angles[1] - angles[0])
            tables.append(JointTable(link, joint, float(angles[0]), step, valid, continuous))
            _log.debug(
                "%s: %s tabulated over joint %d: valid at %d of %d angles",
                self.group.value,
                model.link_names[link],
                joint,
                int(valid.sum()),
                len(valid),
            )
        for table in tables:
            spheres = np.flatnonzero(model.link_index == table.link)
            self._reach[spheres] = -np.inf
            if self._other_c is not None:
                self._other_reach2[spheres] = -np.inf
        return tuple(tables)

    def _sweep_valid(
        self, spheres: IntArray, link_poses: FloatArray, planar_columns: BoolArray, use_other: bool, slack: float
    ) -> BoolArray:
        """(A,) whether the link carrying ``spheres`` keeps its clearances (+ ``slack``) at
        each of its poses (A, 4, 4), against the planar targets selected by
        ``planar_columns`` and, if ``use_other``, the other arm."""
        model = self.model
        n_angles, k = len(link_poses), len(spheres)
        c = np.swapaxes(link_poses[:, :3, :] @ model._centers_h_t[:, spheres], 1, 2).reshape(-1, 3)
        row_sphere = np.tile(spheres, n_angles)
        row_angle = np.repeat(np.arange(n_angles), k)
        angle_list: list[IntArray] = []
        target_list: list[IntArray] = []
        if self._n_planar and planar_columns.any():
            reach = np.tile(np.where(planar_columns, self._reach[spheres], -np.inf) + slack, (n_angles, 1))
            r, t = np.nonzero(self._planes.bounds(c) <= reach)
            r, t = self._boxes.drop_far_hits(c, r, t, reach)
            angle_list.append(row_angle[r])
            target_list.append(model.hull_index[row_sphere[r]] * len(self._targets) + t)
        if use_other and self._other_c is not None:
            reach2 = self._other_reach2[spheres]
            reach2 = np.where(np.isfinite(reach2), (np.sqrt(np.maximum(reach2, 0.0)) + slack) ** 2, reach2)
            d2 = np.sum((c[:, None, :] - self._other_c[None, :, :]) ** 2, axis=-1)
            r, o = np.nonzero(d2 <= np.tile(reach2, (n_angles, 1)))
            angle_list.append(row_angle[r])
            target_list.append(
                model.hull_index[row_sphere[r]] * len(self._targets) + self._other_hull[o] + self._n_planar
            )
        valid = np.ones(n_angles, dtype=bool)
        if not angle_list:
            return valid
        triples = np.unique(np.c_[np.concatenate(angle_list), np.concatenate(target_list)], axis=0)
        for angle, key in triples.tolist():
            if not valid[angle]:
                continue
            hull, target = divmod(key, len(self._targets))
            threshold = self._thresholds[target] + slack
            if hull_separation(model.hulls[hull], link_poses[angle], self._targets[target], threshold) <= threshold:
                valid[angle] = False
        return valid

    # --- phases -------------------------------------------------------------------
    def _poses(self, q: FloatArray) -> FloatArray:
        return self.model.stack_poses(self.kinematics.link_poses(self.group, np.asarray(q, dtype=float), self.torso))

    def _candidate_pairs(self, c: FloatArray, slack: float = 0.0) -> list[tuple[int, int]]:
        """(arm hull, target) pairs whose spheres (centres ``c``, (S, 3)) come within their
        clearance (+ ``slack``): plane bounds first, exact sphere-box distance for the boxes
        among them (broad phase)."""
        s_list: list[IntArray] = []
        t_list: list[IntArray] = []
        if self._n_planar:
            reach = self._reach + slack
            hit = self._planes.bounds(c) <= reach
            if hit.any():
                s, t = np.nonzero(hit)
                s, t = self._boxes.drop_far_hits(c, s, t, reach)
                s_list.append(s)
                t_list.append(t)
        if self._other_c is not None:
            d2 = np.einsum("sk,sk->s", c, c)[:, None] + (c @ self._other_t_m2 + self._other_c2)
            reach2 = self._other_reach2
            if slack:
                reach2 = np.where(reach2 >= 0.0, (np.sqrt(np.maximum(reach2, 0.0)) + slack) ** 2, reach2)
            hit = d2 <= reach2
            if hit.any():
                s, o = np.nonzero(hit)
                s_list.append(s)
                t_list.append(self._other_hull[o] + self._n_planar)
        if not s_list:
            return []
        s_all = np.concatenate(s_list)
        n = len(self._targets)
        keys = np.unique(self.model.hull_index[s_all] * n + np.concatenate(t_list))
        return [divmod(int(k), n) for k in keys]

    def _pair_separation(self, poses: FloatArray, hull: int, target: int, slack: float = 0.0) -> float:
        T = poses[self.model.hull_link[hull]]
        return hull_separation(self.model.hulls[hull], T, self._targets[target], self._thresholds[target] + slack)

    def _failures(self, q: FloatArray, first_only: bool) -> list[int]:
        """Hulls violating their clearance at ``q`` (only the first found if ``first_only``)."""
        bad = []
        for table in self._tables:
            if not table.accepts(q):
                bad.extend(np.flatnonzero(self.model.hull_link == table.link).tolist())
                if first_only:
                    return bad
        poses = self._poses(q)
        for hull, target in self._candidate_pairs(self.model.world_centers(poses)):
            if self._pair_separation(poses, hull, target) <= self._thresholds[target]:
                bad.append(hull)
                if first_only:
                    return bad
        return bad

    # --- queries ------------------------------------------------------------------
    def __call__(self, q: FloatArray) -> bool:
        for table in self._tables:
            if not table.accepts(q):
                return False
        poses = self._poses(q)
        ch = self.model.world_centers_h(poses)
        # Fast path: no sphere comes near anything.
        near = bool(self._n_planar) and bool(np.any(self._planes.bounds(ch) <= self._reach))
        if not near and self._other_c is not None:
            d2 = (ch @ self._other_h) + np.einsum("sk,sk->s", ch, ch)[:, None]  # |c - o|^2 + 1
            near = bool(np.any(d2 <= self._other_reach2_1))
        if not near:
            return True
        c = ch[:, :3]
        for hull, target in self._candidate_pairs(c):
            if self._pair_separation(poses, hull, target) <= self._thresholds[target]:
                return False
        return True

    def escaping(self, start_q: FloatArray, *, radius: float = 1.0, tolerance_distance: float = 0.05) -> Validity:
        """A validity function for leaving ``start_q``: this checker, except within
        ``radius`` [rad] (largest joint difference) of ``start_q``, where the body pieces and
        other-arm hulls that the arm touches or nearly touches (within
        ``tolerance_distance`` [m] of its clearance) at ``start_q`` are not checked.

        The convex hulls over-fill the robot's concave meshes, so a posture nested against
        the robot itself (the tuck: the left hand under the right shoulder's hull) can be
        a near-trap for the planner or even invalid. Obstacles are always checked. Returns
        this checker itself when nothing is near at ``start_q``.
        """
        start = np.asarray(start_q, dtype=float)
        tolerant = ArmCollisionChecker(
            self.kinematics,
            self.group,
            self.torso,
            tolerate_self_contacts_at=start,
            tolerance_distance=tolerance_distance,
            **self._arguments,  # type: ignore[arg-type]
        )
        if not tolerant.tolerated:
            return self
        return _StartEscape(self, tolerant, start, radius)

    def colliding_links(self, q: FloatArray) -> list[str]:
        """Names of the links that violate their clearance at ``q`` [rad] (for messages)."""
        return sorted({self.model.link_names[self.model.hull_link[h]] for h in self._failures(q, first_only=False)})

    def min_clearance(self, q: FloatArray) -> float:
        """A lower bound of the smallest clearance [m] of the arm at ``q`` [rad] to the
        boxes (``touchable`` included, except for ``ignore_links``): <= 0 when touching,
        inf without boxes. Spheres bound it; hulls refine the pairs closer than
        ``margin``, so ``min_clearance(q) > margin`` agrees with the box part of
        ``checker(q)`` (single-joint links included here with their exact poses)."""
        if not self._n_boxes:
            return math.inf
        poses = self._poses(q)
        c = self.model.world_centers(poses)
        s, b = np.meshgrid(np.arange(len(c)), np.arange(self._n_boxes), indexing="ij")
        gap = self._boxes.distances(c[s.ravel()], b.ravel()).reshape(s.shape) - self.model.radii[:, None]
        gap = np.where(self._box_checked, gap, np.inf)
        bounds = np.minimum.reduceat(gap, self.model.hull_starts, axis=0)  # (H_arm, B)
        for hull, box in zip(*np.nonzero(bounds <= self.margin), strict=True):
            T = poses[self.model.hull_link[hull]]
            sep = hull_separation(self.model.hulls[hull], T, self._targets[box], math.inf)
            bounds[hull, box] = max(bounds[hull, box], sep)
        return float(bounds.min())


class _StartEscape:
    """Valid where the strict checker says so, or near the start where the tolerant one does."""

    def __init__(
        self, strict: ArmCollisionChecker, tolerant: ArmCollisionChecker, start: FloatArray, radius: float
    ) -> None:
        self.strict, self.tolerant, self.start, self.radius = strict, tolerant, start, radius

    def __call__(self, q: FloatArray) -> bool:
        if self.strict(q):
            return True
        near = float(np.max(np.abs(np.asarray(q, dtype=float) - self.start))) <= self.radius
        return near and self.tolerant(q)

"""Arm collision checking on the toy planar arms: boxes, margins, touchable boxes, the
body and its mount, escaping a start inside the body, the single-joint table, the other arm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import ArmPlanningFailed
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.manipulation.arm_planning import (
    plan_arm_motion,
)
from bt_envtool.skills.perception.boxes import OrientedBox
from tests.skills.manipulation.planar_arms import HEIGHT, LEFT


def test_checker_rejects_an_arm_through_a_box_and_accepts_it_elsewhere(kin):
    box = OrientedBox((0.2, 0.3, HEIGHT), (0.1, 0.1, 0.3))  # straddles the straight arm's link0
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [box])
    straight = np.zeros(3)
    assert not checker(straight)
    assert checker.colliding_links(straight) == ["l_link0"]
    assert checker.min_clearance(straight) <= 0.0
    swung = np.array([1.2, 0.0, 0.0])  # pointing up and to the left
    assert checker(swung)
    assert checker.colliding_links(swung) == []
    assert checker.min_clearance(swung) > checker.margin


def test_checker_margin_is_the_clearance_to_a_box(kin):
    # The straight arm's top face is at y = 0.33; a box whose bottom face is `gap` above it.
    def checker_for(gap: float) -> ArmCollisionChecker:
        box = OrientedBox((0.5, 0.33 + gap + 0.05, HEIGHT), (0.2, 0.1, 0.2))
        return ArmCollisionChecker(kin, LEFT, 0.0, [box], margin=0.01)

    straight = np.zeros(3)
    assert checker_for(0.015)(straight)
    assert not checker_for(0.005)(straight)
    assert checker_for(0.015).min_clearance(straight) == pytest.approx(0.015, abs=1e-6)


def test_ignored_links_may_touch_touchable_boxes_only(kin):
    board = OrientedBox((0.9, 0.3, HEIGHT), (0.05, 0.2, 0.02))  # at the tip of the straight arm
    straight = np.zeros(3)
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [board])(straight)
    grasping = ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[board])
    assert grasping(straight)
    # The same box as an ordinary obstacle still counts for the ignored link.
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [board], ignore_links=frozenset({"l_link2"}))(straight)
    # ...and a link that is not ignored may not touch the touchable box.
    deep = OrientedBox((0.75, 0.3, HEIGHT), (0.05, 0.2, 0.02))  # over link1 (0.4-0.7 m) and link2
    reach_in = ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[deep])
    assert reach_in(straight)
    deeper = OrientedBox((0.65, 0.3, HEIGHT), (0.05, 0.2, 0.02))
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[deeper])(
        straight
    )
    with pytest.raises(ValueError, match="ignore_links"):
        ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_finger"}))


def test_checker_rejects_folding_into_the_body_but_not_the_mount(kin):
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [], self_margin=0.0)
    assert checker(np.zeros(3))  # link0 overlaps the body at its mount in every posture
    assert checker(np.array([2.0, 0.0, 0.0]))
    folded = np.array([2.0, 2.0, 0.71])  # swung back over the body, the hand pointing down into it
    assert not checker(folded)
    assert checker.colliding_links(folded) == ["l_link2"]
    assert ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False)(folded)


def test_escaping_lets_an_arm_leave_a_start_inside_the_body_but_nothing_else(kin):
    strict = ArmCollisionChecker(kin, LEFT, 0.0, [OrientedBox((0.6, 0.0, HEIGHT), (0.1, 0.1, 0.2))], self_margin=0.0)
    folded, goal = np.array([2.0, 2.0, 0.71]), np.array([0.3, 0.2, 0.0])
    lower, upper = kin.joint_limits(LEFT)
    with pytest.raises(ArmPlanningFailed, match="start configuration"):
        plan_arm_motion(folded, goal, lower, upper, strict)
    escaping = strict.escaping(folded, radius=0.5)
    path = plan_arm_motion(folded, goal, lower, upper, escaping)
    far = np.max(np.abs(path - folded), axis=1) > 0.5
    assert far.any() and all(strict(q) for q in path[far])  # strict again away from the start
    assert not escaping(np.array([-0.4, 0.0, 0.0]))  # the obstacle box is never tolerated
    assert strict.escaping(goal) is strict  # nothing to tolerate at a free posture


def test_checker_tabulates_the_single_joint_link_exactly(kin):
    # link0 moves with joint 0 only: the checker tabulates it on a 1-degree grid.
    box = OrientedBox((0.0, 0.75, HEIGHT), (0.1, 0.1, 0.2))  # 0.4-0.5 m above the left mount
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [box], include_body=False)
    assert not checker(np.array([math.pi / 2, 0.0, 0.0]))  # link0 points straight at it
    assert checker(np.array([0.8, -1.2, 0.0]))
    # Agrees with a checker that sees only the box, away from the grid's half-step slack.
    for q0 in np.linspace(-2.0, 2.0, 41):
        q = np.array([q0, -2.0, 0.0])
        clearance = checker.min_clearance(q)
        if abs(clearance - checker.margin) > 0.01:
            assert checker(q) == (clearance > checker.margin), q0


def test_checker_sees_the_other_arm(kin):
    right_reaching_over = np.array([1.2, 0.0, 0.0])  # right arm swings up across the left mount
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False, other_arm_q=right_reaching_over)
    assert not checker(np.zeros(3))  # the straight left arm crosses it
    assert checker(np.array([1.5, 0.0, 0.0]))  # the left arm swung away above it
    parallel = ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False, other_arm_q=np.zeros(3))
    assert parallel(np.zeros(3))  # both straight ahead, 0.6 m apart

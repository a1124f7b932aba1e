"""Using the object (paper IV-D): the manipulation behaviours, gathered for the trees.

They live by phase in :mod:`~bt_envtool.behaviours.motion` (shared script runner, arm
postures), :mod:`~bt_envtool.behaviours.grasp`, :mod:`~bt_envtool.behaviours.carry` and
:mod:`~bt_envtool.behaviours.drop`.
"""

from bt_envtool.behaviours.carry import CarryToCrossing, PlanCarry, drop_pose_for
from bt_envtool.behaviours.drop import BackOff, DropObject, IsHolding, VerifyPlacement
from bt_envtool.behaviours.grasp import (
    CountGraspFailure,
    Dock,
    GraspObject,
    PlanGraspApproach,
    ReleaseObject,
    VerifyGrasp,
)
from bt_envtool.behaviours.motion import HeldObject, MoveArmsTo, ScriptBehaviour

__all__ = [
    "BackOff",
    "CarryToCrossing",
    "CountGraspFailure",
    "Dock",
    "DropObject",
    "GraspObject",
    "HeldObject",
    "IsHolding",
    "MoveArmsTo",
    "PlanCarry",
    "PlanGraspApproach",
    "ReleaseObject",
    "ScriptBehaviour",
    "VerifyGrasp",
    "VerifyPlacement",
    "drop_pose_for",
]

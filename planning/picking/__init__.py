"""Picking: fruit targets -> timed, verified, collision-certified picking motions.

A pick is a sequence of named stages (MoveIt Task Constructor style), each a small object with
its own inspectable :class:`StageResult`: grasp candidates, pre-grasp IK, approach, transit,
grasp, detach, retreat, place, release. Failures are values with a DESIGN.md status
(``planned``, ``unreachable``, ``in_collision``, ``rejected``, ``failed``) and a reason.

>>> from arm.model import load_arm
>>> from planning.picking import plan_fruits          # doctest: +SKIP
>>> plan, context = plan_fruits(load_arm("ur5e"), scene)  # doctest: +SKIP
"""

from planning.picking.gripper import GRAPE_CUTTER, Gripper
from planning.picking.options import PickOptions, SequenceOptions
from planning.picking.pick import PickResult
from planning.picking.planner import plan_fruits
from planning.picking.session import FruitPlan, PickPlan, plan_picks
from planning.picking.stage import PickState, StageResult
from planning.picking.status import STATUSES

__all__ = [
    "GRAPE_CUTTER",
    "FruitPlan",
    "Gripper",
    "PickOptions",
    "PickPlan",
    "PickResult",
    "PickState",
    "STATUSES",
    "SequenceOptions",
    "StageResult",
    "plan_fruits",
    "plan_picks",
]

"""One call from an arm, a scene and fruit targets to a :class:`PickPlan`."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from arm.errors import InvalidInput
from planning.picking.context import PickContext
from planning.picking.drop import (
    connected_first,
    drop_configurations,
    reference_configuration,
    roll_variants,
    start_configuration,
)
from planning.picking.gripper import GRAPE_CUTTER, Gripper
from planning.picking.options import PickOptions, SequenceOptions
from planning.picking.session import FruitPlan, PickPlan, plan_picks
from planning.picking.status import REJECTED
from planning.picking.validate import check_scene_joints, fruit_problems

#: Bin configurations every transit to the bin may end at (nearest straight one first).
DROP_GOALS = 2


def plan_fruits(
    arm,
    scene,
    fruits: list | None = None,
    *,
    gripper: Gripper | None = None,
    options: PickOptions | None = None,
    sequence: SequenceOptions | None = None,
    q_start: np.ndarray | None = None,
    strict: bool = True,
    progress: Callable[[FruitPlan], None] | None = None,
) -> tuple[PickPlan, PickContext]:
    """Plan picking ``fruits`` (default: the scene's) in ``scene`` with ``arm``.

    When ``fruits`` is given (targets from vision), they replace the scene's fruits as the
    collision spheres: the planner knows only what was seen. Fruits below the confidence
    threshold are rejected (not picked) but stay collision spheres.

    Args:
        arm: the arm model.
        scene: obstacles (and fruits).
        fruits: fruit targets, or None for the scene's fruits.
        gripper: default: a soft-finger gripper, or the grape cutter when every fruit is a grape;
            either is taken as the arm's own tool when the arm spec's ``tool:`` already ends
            at its grasp point (:func:`planning.picking.gripper_file.resolve_in_tool`).
        options: per-fruit options. sequence: ordering options.
        q_start: start configuration [rad] (6,); default the scene's home, else the bin.
        strict: a fruit inside an obstacle is bad input (InvalidInput naming it); when False it
            is ``rejected`` with that reason and the others are planned.
        progress: called with each fruit's outcome.

    Raises:
        InvalidInput: no fruits, a scene ``home`` / ``bin.q`` that does not fit ``arm``, or
            (strict) a fruit inside an obstacle.
        NoSolution: the bin has no collision-free configuration.
    """
    fruits = list(scene.fruits if fruits is None else fruits)
    if not fruits:
        raise InvalidInput("fruits", [], "at least one fruit to plan")
    check_scene_joints(scene, arm)
    problems = fruit_problems(fruits, scene.obstacles)
    if problems and strict:
        k, field, expected = problems[0]
        raise InvalidInput(field, np.asarray(fruits[k].center), expected)
    o = options or PickOptions()
    # Fruits below the confidence threshold are rejected (not picked) but stay collision
    # spheres: whatever was seen there may be solid, and `harvest-arm execute` re-checks the
    # plan against the scene file, which holds them.
    scene = dataclasses.replace(scene, fruits=fruits)
    if gripper is None:
        from planning.picking.gripper_file import resolve_in_tool

        gripper = GRAPE_CUTTER if all(f.kind == "grape" for f in fruits) else Gripper()
        gripper = resolve_in_tool(gripper, getattr(arm, "X_FT", None))
    context = PickContext(arm, scene, gripper, o)
    bad = {k: why for k, _, why in problems}
    good = [f for k, f in enumerate(fruits) if k not in bad]
    q_ref = reference_configuration(context, good)
    context.q_ref = q_ref
    # The bin's IK branches: the scene's pose at its own roll (chosen over 8 rolls: 4.66 vs
    # 4.44 s per fruit, bench orchard seeds 0-4), the default poses over DROP_ROLLS rolls as
    # before (seeds 0-3 without the scene bin: 4.69 s; at one roll 4.73 s); then each kept
    # branch at every roll, so each transit to the bin ends where it arrives first (a fruit
    # falls out at any roll).
    own_pose = scene.bin is not None and scene.bin.X_BD is not None
    drop = drop_configurations(
        context,
        good,
        q_ref=q_ref if q_ref is not None else np.zeros(arm.dof),
        keep=16,
        rolls=1 if own_pose else None,
    )
    drop = connected_first(context, drop, q_ref)[:DROP_GOALS]
    if scene.bin is None or scene.bin.q is None:
        drop = roll_variants(context, drop)
    start = (
        np.asarray(q_start, dtype=float)
        if q_start is not None
        else start_configuration(context, drop)
    )
    plan = plan_picks(
        context, good, q_start=start, drop_goal=drop, options=sequence, progress=progress
    )
    if bad:
        by_id = {f.fruit.id: f for f in plan.fruits}
        merged = []
        for k, f in enumerate(fruits):
            if k in bad:
                merged.append(FruitPlan(f, REJECTED, f"center {bad[k].replace('a point ', '')}"))
            else:
                merged.append(by_id[f.id])
        plan.fruits = merged
    return plan, context

"""A plan JSON as the viewer shows it: every fruit with its status, and the motions checked
against the arm and the scene they are drawn with.

The plan is read by :mod:`arm.plan_document` (the one reader of the plan contract). Unlike
:func:`arm.controller.plan.load_plan` (which runs plans, so refuses one with nothing to run),
any plan ``harvest-arm plan`` writes can be viewed, even one where no fruit was planned. A plan
that does not fit the arm (joint count, joint limits) or the scene (fruit ids, fruit
positions) is refused with one line naming the field: drawing it would show a wrong picture.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import InvalidInput
from arm.model import ArmModel
from arm.plan_document import (
    FruitsFrom,
    PlanDocument,
    load_plan_document,
    read_plan_document,
)
from planning.scene import Scene

#: A plan fruit whose target lies farther than this from the scene fruit of the same id was
#: planned for another scene [m] (generated scenes reuse ids such as ``apple3``).
POSITION_TOLERANCE = 0.01
#: Joint values this far outside the limits mean a plan for another arm [rad].
LIMIT_TOLERANCE = 1e-6


def load_plan_data(path: str | Path) -> PlanDocument:
    """Read a plan JSON (or a bare trajectory JSON) for viewing."""
    return load_plan_document(path)


def plan_data_from_dict(doc: Any, *, where: str = "plan", path: Path | None = None) -> PlanDocument:
    """The plan records of a plan mapping or a bare trajectory ``{t, q, ...}``."""
    return read_plan_document(doc, where=where, path=path)


def check_plan_fits(plan: PlanDocument, arm: ArmModel, scene: Scene | None, where: str) -> None:
    """Refuse a plan made for another arm or another scene (InvalidInput naming the field).

    Args:
        plan: the plan.
        arm: the arm it is drawn with: every segment must have its joint count and stay
            inside its limits.
        scene: the scene it is drawn in, or None; when the plan's fruits came from the scene,
            each must be a scene fruit (same id, centre within :data:`POSITION_TOLERANCE`).
        where: the plan's file name for messages.
    """
    lo, hi = arm.limits.lower, arm.limits.upper
    for i, fruit in enumerate(plan.fruits):
        for k, seg in enumerate(fruit.segments):
            at = f"{where}:fruits[{i}].segments[{k}].q"
            q = seg.trajectory.sample(seg.trajectory.breaks).q
            if q.shape[1] != arm.dof:
                raise InvalidInput(
                    at, q.shape[1], f"{arm.dof} joints, one per joint of {arm.name} (give --arm)"
                )
            bad = np.argwhere((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE))
            if len(bad):
                j = int(bad[0][1])
                raise InvalidInput(
                    f"{at}[{int(bad[0][0])}][{j}]",
                    round(float(q[bad[0][0], j]), 4),
                    f"joint {j + 1} of {arm.name} within [{lo[j]:.4g}, {hi[j]:.4g}] rad "
                    "(a plan for another arm? give --arm)",
                )
    if scene is None or plan.fruits_from != FruitsFrom.SCENE:
        return
    centres = {f.id: f.center for f in scene.fruits}
    for i, fruit in enumerate(plan.fruits):
        if fruit.id not in centres:
            known = ", ".join(sorted(centres)[:8]) + (", ..." if len(centres) > 8 else "")
            raise InvalidInput(
                f"{where}:fruits[{i}].id",
                fruit.id,
                f"a fruit of scene {scene.name} ({known or 'it has none'}); another scene?",
            )
        if fruit.center is not None:
            off = float(np.linalg.norm(fruit.center - centres[fruit.id]))
            if off > POSITION_TOLERANCE:
                raise InvalidInput(
                    f"{where}:fruits[{i}].target.center",
                    np.round(fruit.center, 3).tolist(),
                    f"fruit {fruit.id} of scene {scene.name} (it is {off:.3f} m away); "
                    "a plan for another scene?",
                )

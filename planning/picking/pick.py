"""One pick as a sequence of named stages, and its result.

:func:`pick_stages` builds the stages for one fruit; the session
(:func:`planning.picking.session.plan_picks`) runs them in planning order with
:func:`run_stage`, backtracking over grasp options, and returns a :class:`PickResult` whose
status and reason are the failing stage's (prefixed with the stage name), or ``planned`` with
the timed segments in execution order. Two join stages re-time the transit and the approach, and the
detach (or retreat) and the place, to meet at speed where that is faster and passes every check.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from planning.picking.context import PickContext, fruit_name
from planning.picking.join import JoinAtSpeed
from planning.picking.stage import PickState, StageResult
from planning.picking.stages import (
    Approach,
    GraspCandidates,
    GripperAction,
    PreGraspIK,
    PullBack,
    Transit,
)
from planning.picking.status import FAILED, PLANNED

log = logging.getLogger(__name__)

#: Execution order of the segments a pick adds to the plan.
SEGMENT_ORDER = ("transit", "approach", "grasp", "detach", "retreat", "place", "release")


@dataclass
class PickResult:
    """The outcome of planning one fruit.

    Attributes:
        fruit: the fruit.
        status: a DESIGN.md status.
        reason: one line (the failing stage's reason, or a summary when planned).
        stages: every stage result, in planning order (inspectable).
        planning_time_s: wall time [s].
        q_end: configuration at the end of the pick [rad] (6,), or None when not planned.
        soft_contacts: the soft bodies its motions push into, measured
            (:func:`planning.picking.soft_contacts.pick_contacts`; set when planned).
    """

    fruit: object
    status: str
    reason: str
    stages: list[StageResult] = field(default_factory=list)
    planning_time_s: float = 0.0
    q_end: np.ndarray | None = None
    soft_contacts: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """The fruit is planned."""
        return self.status == PLANNED

    @property
    def segments(self) -> list[StageResult]:
        """Stage results that carry motion, in execution order (the last try of each)."""
        last: dict[str, StageResult] = {}
        for s in self.stages:
            if s.trajectory is not None and s.ok:
                last[s.name] = s
        return sorted(last.values(), key=lambda s: SEGMENT_ORDER.index(s.name))

    @property
    def motion_time_s(self) -> float:
        """Arm time of the pick's segments [s]."""
        return float(sum(s.trajectory.duration for s in self.segments))

    def stage(self, name: str) -> StageResult | None:
        """The (last) result of the stage called ``name``, or None if it did not run."""
        return next((s for s in reversed(self.stages) if s.name == name), None)


def pick_stages(context: PickContext, fruit, *, drop_goal: np.ndarray | None) -> list:
    """The stages picking ``fruit``, in planning order.

    Args:
        context: the planning context.
        fruit: the fruit (a :class:`planning.scene.Fruit`).
        drop_goal: bin configurations (M, 6) to transit to and release at after the pick, or
            None to keep the fruit (the next pick starts from the retreat).
    """
    o = context.options
    target = fruit_name(fruit.id)
    stages = [
        GraspCandidates(fruit),
        PreGraspIK(fruit),
        Approach(fruit),
        Transit("transit", lambda s: s.chosen.q_pre, from_start=True),
        JoinAtSpeed("transit", "approach", cartesian="approach"),
        GripperAction("grasp", "close", allowed=(target,)),
        PullBack("detach", fruit, distance=o.detach_distance, speed=o.detach_speed),
        PullBack(
            "retreat",
            fruit,
            distance=o.retreat_distance,
            speed=o.retreat_speed,
            direct_to=None if drop_goal is None else (lambda s: drop_goal),
            clear_end=True,
        ),
    ]
    if drop_goal is not None:
        stages += [
            Transit(
                "place",
                lambda s: drop_goal,
                from_start=False,
                held=(fruit.radius,),
                attached=(fruit.id,),
            ),
            JoinAtSpeed("detach", "place", cartesian="detach", unless="retreat"),
            JoinAtSpeed("retreat", "place", cartesian="retreat"),
            GripperAction("release", "open", attached=(fruit.id,)),
        ]
    return stages


def run_stage(stage, context: PickContext, state: PickState) -> StageResult:
    """``stage.run(context, state)``, with an unexpected error returned as a ``failed`` result.

    One bad fruit never stops the others: the error is logged and becomes the reason.
    """
    try:
        result = stage.run(context, state)
    except Exception as error:  # noqa: BLE001 - one bad fruit never stops the others
        log.warning("fruit %s: stage %s raised %r", state.fruit_id, stage.name, error)
        log.debug("traceback", exc_info=True)
        result = StageResult(stage.name, FAILED, f"{type(error).__name__}: {error}")
    state.done[result.name] = result
    return result


def finished(context: PickContext, pick: PickResult) -> PickResult:
    """A planned pick with its reason and its measured soft contacts."""
    from planning.picking.soft_contacts import pick_contacts

    pick.soft_contacts = pick_contacts(context, pick.segments)
    # pick.segments are stage results; the plan file joins them into fewer segments
    pick.reason = f"{len(pick.segments)} stages, {pick.motion_time_s:.2f} s arm time"
    if pick.soft_contacts:
        deepest = max(c["depth_m"] for c in pick.soft_contacts)
        pick.reason += (
            f", {len(pick.soft_contacts)} soft contact(s), deepest {deepest * 1e3:.1f} mm"
        )
    return pick

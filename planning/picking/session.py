"""Planning many fruits: screening, ordering, picking in order, deferring occluded fruits.

:func:`plan_picks` is the library entry point behind ``harvest-arm plan``:

1. Screen every fruit (input order): the confidence / maturity filters, then the grasp
   candidates and pre-grasp IK stages from the drop configuration. A fruit that no grasp
   reaches is ``unreachable``; one whose every approach is blocked only by fruits still to be
   picked is *deferred*; otherwise blocked fruits are ``in_collision``.
2. Order the screened fruits by a tour over estimated transit times between their pre-grasp
   configurations (nearest neighbour, then 2-opt).
3. Plan each pick in that order from where the arm is; a picked fruit leaves the scene, and
   deferred fruits whose blockers are all picked are screened again and picked next. A pick
   that fails because a fruit still to be picked is in the way (named in its reason) is
   deferred the same way: its blockers go first, then it is planned again.

Every reason names what blocks it with its contact class (``blocked by branch3 (hard)``).

Every input fruit appears exactly once in the result, with a status and a reason.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planning.picking.checking import label_reason
from planning.picking.context import PickContext, fruit_name
from planning.picking.options import SequenceOptions
from planning.picking.pick import PickResult, finished, pick_stages, run_stage
from planning.picking.sequence import move_time, order_picks
from planning.picking.stage import PickState, StageResult
from planning.picking.status import IN_COLLISION, PLANNED, REJECTED

log = logging.getLogger(__name__)


@dataclass
class FruitPlan:
    """The outcome for one input fruit.

    Attributes:
        fruit: the fruit.
        status: DESIGN.md status.
        reason: one line a person understands.
        order: position in the picking sequence (0-based), or None when not planned.
        pick: the pick's stage results (None when the fruit never reached the pick stages).
        planning_time_s: planning wall time spent on this fruit [s] (screening included).
        time_capped: a planner query for this fruit ran past its wall-clock safety cap, so
            its outcome may depend on the machine's load (every other budget is a count of
            work: the same input gives the same outcome).
    """

    fruit: object
    status: str
    reason: str
    order: int | None = None
    pick: PickResult | None = None
    planning_time_s: float = 0.0
    time_capped: bool = False

    @property
    def segments(self) -> list[StageResult]:
        """Timed segments in execution order (empty when not planned)."""
        return self.pick.segments if (self.pick is not None and self.status == PLANNED) else []

    @property
    def motion_time_s(self) -> float:
        """Arm time of this fruit's segments [s]."""
        return float(sum(s.trajectory.duration for s in self.segments))


@dataclass
class PickPlan:
    """A whole picking run: one :class:`FruitPlan` per input fruit, in input order."""

    fruits: list[FruitPlan] = field(default_factory=list)
    q_start: np.ndarray | None = None
    drop_goal: np.ndarray | None = None
    planning_time_s: float = 0.0
    time_caps: int = 0

    @property
    def planned(self) -> list[FruitPlan]:
        """Planned fruits, in picking order."""
        done = [f for f in self.fruits if f.status == PLANNED]
        return sorted(done, key=lambda f: f.order)

    @property
    def motion_time_s(self) -> float:
        """Total arm time [s]."""
        return float(sum(f.motion_time_s for f in self.fruits))

    def summary(self) -> dict:
        """``planned``, ``not_planned``, planning and motion times [s], per-status counts."""
        counts: dict[str, int] = {}
        for f in self.fruits:
            counts[f.status] = counts.get(f.status, 0) + 1
        n = len(self.planned)
        return {
            "planned": n,
            "not_planned": len(self.fruits) - n,
            "planning_time_s": self.planning_time_s,
            "motion_time_s": self.motion_time_s,
            "motion_time_per_fruit_s": self.motion_time_s / n if n else None,
            "planning_time_per_fruit_s": self.planning_time_s / len(self.fruits)
            if self.fruits
            else None,
            "statuses": counts,
            "time_capped": self.time_caps,
        }


def filter_reason(fruit, context: PickContext) -> str | None:
    """Why ``fruit`` is rejected before planning (confidence, maturity), or None."""
    o = context.options
    if fruit.confidence is not None and fruit.confidence < o.min_confidence:
        return f"confidence {fruit.confidence:.2f} below {o.min_confidence:g}"
    if (
        o.min_maturity is not None
        and fruit.maturity is not None
        and fruit.maturity < o.min_maturity
    ):
        return f"maturity {fruit.maturity:.2f} below {o.min_maturity:g}"
    return None


@dataclass
class _Screen:
    state: PickState
    results: list[StageResult]
    status: str
    reason: str
    blockers: set[str]  # fruits that alone block some grasp (picking them may free it)
    time_s: float


def _screen(context: PickContext, fruit, q_from: np.ndarray) -> _Screen:
    """Run the grasp-candidate and pre-grasp IK stages of ``fruit`` from ``q_from``."""
    start = time.perf_counter()
    state = PickState(q_start=np.asarray(q_from, dtype=float), fruit_id=fruit.id)
    results = []
    for stage in pick_stages(context, fruit, drop_goal=None)[:2]:
        result = run_stage(stage, context, state)
        results.append(result)
        if not result.ok:
            blockers = set(result.info.get("occluders", ()))
            return _Screen(
                state,
                results,
                result.status,
                f"{stage.name}: {result.reason}",
                blockers,
                time.perf_counter() - start,
            )
    return _Screen(state, results, PLANNED, "", set(), time.perf_counter() - start)


#: Weight of the way out (:func:`return_time`) in the ranking of a fruit's grasp options
#: when the pick ends at the bin: the place runs from about the pre-grasp (where the retreat
#: ends) to the bin, so an option near the start but far from the bin only moves time from
#: the transit to the place.
RETURN_WEIGHT = 1.0


def return_time(context: PickContext, q_pre: np.ndarray, drop_goal) -> float:
    """Estimated time [s] of the way out after the pre-grasp ``q_pre`` (6,): the fastest
    straight move (:func:`planning.picking.sequence.move_time`, each joint's rest-to-rest
    floor) to one of the bin configurations ``drop_goal`` (M, 6), plus on from it to
    ``context.next_q`` when known; 0 without a bin."""
    if drop_goal is None:
        return 0.0
    goals = np.atleast_2d(np.asarray(drop_goal, dtype=float))
    cost = move_time(q_pre, goals, context.arm.limits)
    if context.next_q is not None:
        cost = cost + move_time(goals, context.next_q, context.arm.limits)
    return float(np.min(cost))


#: Other grasp options tried when a motion of the chosen one fails.
MAX_TRANSIT_RETRIES = 2
#: ... when that motion is one after the grasp (detach, retreat, place): they fail fast (a
#: straight line that leaves the reach or meets a link, a singular joint jump), where a
#: failing transit has spent its planner budget (bench orchard seeds 1 and 15: apple9's
#: retreat left the reach, apple2's jumped near a singularity, with 2 other options; the
#: 3rd and 4th were free).
MAX_MOTION_RETRIES = 4
#: Stages whose failure makes the pick backtrack to the next grasp option: the transit, and
#: the motions after the grasp (bench orchard seed 17: a pre-grasp 1 mm from the arm's own
#: link 6 let the transit in but no timed place out; the next option was fine).
BACKTRACK_STAGES = ("transit", "detach", "retreat", "place")


def _run_pick(
    context: PickContext, fruit, screen: _Screen, q_start: np.ndarray, drop_goal
) -> PickResult:
    """The remaining stages of a screened fruit from ``q_start``."""
    start = time.perf_counter()
    state = PickState(q_start=np.asarray(q_start, dtype=float), fruit_id=fruit.id)
    state.candidates = screen.state.candidates
    state.options = sorted(
        screen.state.options,
        key=lambda o: (
            o.cost
            - float(move_time(screen.state.q_start, o.q_pre, context.arm.limits))
            + float(move_time(q_start, o.q_pre, context.arm.limits))
            + RETURN_WEIGHT * return_time(context, o.q_pre, drop_goal)
        ),
    )
    results = list(screen.results)
    stages = pick_stages(context, fruit, drop_goal=drop_goal)[2:]
    k, retries, attempt = 0, 0, len(results)
    while k < len(stages):
        stage = stages[k]
        # a transit that times out tries the other options before a longer query (seed 1 of
        # bench orchard: two options at 1 + 3 s each before the third went straight)
        state.long_retry = retries >= MAX_TRANSIT_RETRIES or len(state.options) <= 1
        result = run_stage(stage, context, state)
        results.append(result)
        limit = MAX_TRANSIT_RETRIES if stage.name == "transit" else MAX_MOTION_RETRIES
        if not result.ok and stage.name in BACKTRACK_STAGES and retries < limit:
            # backtrack: drop the option whose motions failed, approach the next one; the
            # failed attempt leaves only its failing result (no motion of it may reach the plan)
            state.options = [o for o in state.options if o is not state.chosen]
            if state.options:
                retries += 1
                k = 0
                del results[attempt:-1]
                attempt = len(results)
                state.paths.clear()
                continue
        if not result.ok:
            return PickResult(
                fruit,
                result.status,
                f"{stage.name}: {result.reason}",
                results,
                time.perf_counter() - start,
            )
        k += 1
    pick = PickResult(fruit, PLANNED, "", results, time.perf_counter() - start, state.q)
    return finished(context, pick)


#: Fruit names in a reason (``fruit:a3`` as collision reports give them, ``fruit a3``).
_FRUIT = re.compile(r"fruit[: ]([\w\-.]*\w)")


def fruit_blockers(reason: str) -> set[str]:
    """Scene names (``fruit:<id>``) of the fruits a failure reason names."""
    return {fruit_name(m.group(1)) for m in _FRUIT.finditer(reason or "")}


def plan_picks(
    context: PickContext,
    fruits: list,
    *,
    q_start: np.ndarray,
    drop_goal: np.ndarray | None,
    options: SequenceOptions | None = None,
    progress: Callable[[FruitPlan], None] | None = None,
) -> PickPlan:
    """Plan the picking of ``fruits`` (see the module docstring).

    Args:
        context: the planning context (arm, scene, gripper, per-fruit options). Its
            ``removed`` set grows as fruits are picked.
        fruits: the fruits to pick (their ids name spheres ``fruit:<id>`` in the scene).
        q_start: arm configuration at the start [rad], shape (6,).
        drop_goal: bin configurations (M, 6) [rad]; None keeps every fruit (no place stage).
        options: sequencing options.
        progress: called with each fruit's final outcome as it is decided.

    Returns:
        a :class:`PickPlan` with exactly one entry per input fruit, in input order.
    """
    options = options or SequenceOptions()
    start = time.perf_counter()
    q_start = np.asarray(q_start, dtype=float)
    outcome: dict[int, FruitPlan] = {}
    spent: dict[int, float] = {k: 0.0 for k in range(len(fruits))}
    capped: set[int] = set()  # fruits a planner query of which ran into its time cap
    # a capped query before the picks (the bin configurations' order) bears on every fruit
    setup_capped = context.time_caps > 0

    def decide(k: int, plan: FruitPlan) -> None:
        plan.planning_time_s = spent[k]
        plan.time_capped = setup_capped or k in capped
        plan.reason = label_reason(plan.reason, context.classes)
        outcome[k] = plan
        if progress is not None:
            progress(plan)

    q_screen = drop_goal[0] if drop_goal is not None and len(drop_goal) else q_start
    screens: dict[int, _Screen] = {}
    deferred: dict[int, _Screen] = {}
    pending_names = {fruit_name(f.id) for f in fruits}
    for k, fruit in enumerate(fruits):
        why = filter_reason(fruit, context)
        if why is not None:
            decide(k, FruitPlan(fruit, REJECTED, why))
            pending_names.discard(fruit_name(fruit.id))
    for k, fruit in enumerate(fruits):
        if k in outcome:
            continue
        caps = context.time_caps
        screen = _screen(context, fruit, q_screen)
        spent[k] += screen.time_s
        if context.time_caps > caps:
            capped.add(k)
        if screen.status == PLANNED:
            screens[k] = screen
        elif (
            options.defer_occluded
            and screen.status == IN_COLLISION
            and screen.blockers
            and screen.blockers <= (pending_names - {fruit_name(fruit.id)})
        ):
            deferred[k] = screen
        else:
            decide(k, FruitPlan(fruit, screen.status, screen.reason))
            pending_names.discard(fruit_name(fruit.id))

    keys = list(screens)
    Q = np.array([screens[k].state.options[0].q_pre for k in keys]).reshape(-1, q_start.shape[0])
    queue = [
        keys[i] for i in order_picks(q_start, Q, context.arm.limits, rounds=options.two_opt_rounds)
    ]

    q_now = q_start
    order = 0
    held = 0
    while queue:
        k = queue.pop(0)
        fruit = fruits[k]
        held_after = held + 1
        is_last = not queue and not deferred
        drop = (
            drop_goal
            if (drop_goal is not None and (held_after >= options.drop_every or is_last))
            else None
        )
        pick_start = time.perf_counter()
        after = screens.get(queue[0]) if queue else None
        context.next_q = after.state.options[0].q_pre if after is not None else None
        context.holding = held > 0
        caps = context.time_caps
        pick = _run_pick(context, fruit, screens[k], q_now, drop)
        spent[k] += time.perf_counter() - pick_start
        if context.time_caps > caps:
            capped.add(k)
        pending_names.discard(fruit_name(fruit.id))
        if pick.ok:
            decide(k, FruitPlan(fruit, PLANNED, pick.reason, order, pick))
            order += 1
            q_now = pick.q_end
            held = 0 if drop is not None else held_after
            context.removed.add(fruit_name(fruit.id))
        else:
            waiting = (fruit_blockers(pick.reason) & pending_names) - {fruit_name(fruit.id)}
            if options.defer_occluded and pick.status == IN_COLLISION and waiting:
                # a fruit still to be picked is in the way: pick it first, then try again
                deferred[k] = _Screen(screens[k].state, [], pick.status, pick.reason, waiting, 0.0)
                pending_names.add(fruit_name(fruit.id))
            else:
                decide(k, FruitPlan(fruit, pick.status, pick.reason, None, pick))
        # Deferred fruits whose blockers are all gone (picked or given up) are screened again.
        for j in list(deferred):
            if deferred[j].blockers & pending_names:
                continue
            screen = deferred.pop(j)
            context.forget_picked()
            caps = context.time_caps
            again = _screen(context, fruits[j], q_now)
            spent[j] += again.time_s
            if context.time_caps > caps:
                capped.add(j)
            if again.status == PLANNED:
                screens[j] = again
                queue.insert(0, j)
            else:
                decide(j, FruitPlan(fruits[j], again.status, again.reason))
                pending_names.discard(fruit_name(fruits[j].id))
        if not queue and deferred:
            # Only fruits blocking each other remain: each is as blocked as it was.
            for j, screen in deferred.items():
                decide(j, FruitPlan(fruits[j], screen.status, screen.reason))
            deferred.clear()
    for j, screen in deferred.items():
        decide(j, FruitPlan(fruits[j], screen.status, screen.reason))
    plan = PickPlan(
        [outcome[k] for k in range(len(fruits))],
        q_start,
        drop_goal,
        time.perf_counter() - start,
        context.time_caps,
    )
    return plan

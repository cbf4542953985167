"""The stages of one pick, in the order they are planned.

Planning order: grasp candidates -> pre-grasp IK -> approach (tried per ranked option) ->
transit -> grasp -> detach -> retreat -> place (transit to the bin) -> release. The plan's
segments come out in execution order (transit, approach, grasp, detach, retreat, place,
release) whatever the planning order.

Every motion stage time-parameterises its path and checks the result with the trajectory
verifier and the certified collision check (:func:`planning.picking.checking.check_motion`)
before it enters the plan. Cartesian stages take the faster of the minimum-jerk quintic and
the jerk-limited time-optimal profile (:func:`time_line`); the join stages of
:mod:`planning.picking.join` then let the arm run on through the pre-grasp and from the detach
into the transit to the bin.
"""

from __future__ import annotations

import logging
import re
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from arm.trajectory import Trajectory
from planning.contact import SOFT_SPEED_CAP
from planning.fruit_kinds import ROUND_KINDS, STEM_KINDS
from planning.picking import timing
from planning.picking.checking import MIN_CLEARANCE, check_motion, describe_blockers
from planning.picking.context import PickContext, fruit_name
from planning.picking.corridor import Corridors
from planning.picking.detour import detour_candidates
from planning.picking.grasps import (
    GraspCandidate,
    nominal_direction,
    round_fruit_grasps,
    stem_cut_grasps,
)
from planning.picking.line_timing import LinePath, line_trajectory
from planning.picking.motion import line_path, transit_path
from planning.picking.resting import pulls_clear
from planning.picking.sequence import move_time
from planning.picking.shorten import path_cost, shorten_path
from planning.picking.stage import PickState, StageResult
from planning.picking.status import FAILED, IN_COLLISION, PLANNED, REJECTED, UNREACHABLE

log = logging.getLogger(__name__)

#: Most certification steps per edge spent on a speculative shortcut (a direct or via path
#: tried before the planner); an edge that needs more is left to the planner.
SPECULATIVE_STEPS = 150
#: Blocker name of options whose pre-grasp or grasp is closer than MIN_CLEARANCE to something.
TIGHT = f"clearances under {MIN_CLEARANCE * 1e3:g} mm"
#: Clearance [m] beyond which a grasp option's ranking gains nothing more.
CLEARANCE_CAP = 0.1
#: Blocked candidates whose colliding pairs are looked up (for the reason and occluders).
MAX_BLOCKER_LOOKUPS = 8

_BEYOND = re.compile(r"([0-9.eE+-]+) m beyond reach")


@dataclass
class GraspOption:
    """A feasible way to grasp: a candidate with collision-free pre-grasp and grasp IK.

    Attributes:
        candidate: the grasp candidate.
        q_pre: pre-grasp configuration [rad], shape (6,).
        q_grasp: grasp configuration [rad], shape (6,) (same IK branch as ``q_pre``).
        clearance: smallest clearance of the two configurations [m].
        cost: ranking cost (joint distance from the start, less a clearance bonus).
    """

    candidate: GraspCandidate
    q_pre: np.ndarray
    q_grasp: np.ndarray
    clearance: float
    cost: float


def _timed(result: StageResult, start: float) -> StageResult:
    result.planning_time_s = time.perf_counter() - start
    return result


class GraspCandidates:
    """Stage 1: grasp poses for the fruit (cone of approach directions, free roll)."""

    name = "grasp_candidates"

    def __init__(self, fruit):
        self.fruit = fruit

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        f, o = self.fruit, context.options
        if f.kind in STEM_KINDS and f.stem is None:
            return _timed(
                StageResult(self.name, REJECTED, f"{f.kind} without a stem cut point"), start
            )
        if f.kind not in ROUND_KINDS + STEM_KINDS:
            log.info("fruit %s: kind %r grasped as a round fruit", f.id, f.kind)
        state.candidates = grasp_candidates(
            context,
            f,
            half_angle=o.cone_half_angle,
            n_directions=o.n_directions,
            n_rolls=o.n_rolls,
        )
        result = StageResult(self.name, PLANNED, f"{len(state.candidates)} grasp candidates")
        result.info = {"candidates": len(state.candidates)}
        return _timed(result, start)


def grasp_candidates(
    context: PickContext, fruit, *, half_angle: float, n_directions: int, n_rolls: int
) -> list[GraspCandidate]:
    """Grasp candidates of ``fruit``: stem cuts for grapes, round-fruit grasps otherwise."""
    g, o = context.gripper, context.options
    if fruit.kind in STEM_KINDS and fruit.stem is not None:
        return stem_cut_grasps(
            fruit.stem.point,
            fruit.stem.axis,
            g,
            nominal=nominal_direction(fruit.stem.point, context.approach_from),
            half_angle=half_angle,
            n_directions=n_directions,
            standoff=o.standoff,
        )
    return round_fruit_grasps(
        fruit.center,
        fruit.radius,
        g,
        nominal=nominal_direction(fruit.center, context.approach_from),
        half_angle=half_angle,
        n_directions=n_directions,
        n_rolls=n_rolls,
        standoff=o.standoff,
    )


class PreGraspIK:
    """Stage 2: IK (all solutions) of pre-grasp and grasp; collision-free ones, ranked.

    A pre-grasp keeps at least :data:`planning.picking.checking.MIN_CLEARANCE` from
    everything (the shared checker); the grasp's clearance (with the target ignored) is
    checked by the approach stage, which has that checker: building one per screened fruit
    here cost 5 ms each (bench orchard --scenes 20: median planning per fruit 20 ms with the
    check here, 12 ms with it in the approach).

    A pre-grasp solution pairs with the grasp solution nearest to it in joint space (the
    approach must stay on one IK branch). Options are ranked by the estimated move time [s]
    from the start configuration (:func:`planning.picking.sequence.move_time`), plus
    ``approach_weight`` [s/rad] x the largest joint change of the approach (near a wrist
    singularity a short TCP line needs large, slow joint motions), minus ``clearance_weight``
    [s/m] x clearance (capped at ``CLEARANCE_CAP``). Candidates are evaluated in order of
    angle from the nominal direction until ``enough`` collision-free pairs are found (IK and
    collision tests); their clearances, the costly part, are then measured in order of the
    cost they could at best reach, until the ``keep`` cheapest options are known exactly
    (bench orchard seeds 0-4: keeping the first 6 pairs found, as before, 4.08 s arm time per
    fruit; ranking up to 40, 3.85 s).
    """

    name = "pre_grasp_ik"

    def __init__(
        self,
        fruit,
        *,
        enough: int = 40,
        keep: int = 12,
        clearance_weight: float = 2.0,
        approach_weight: float = 2.0,
    ):
        self.fruit = fruit
        self.enough = enough
        self.keep = keep
        self.clearance_weight = clearance_weight
        self.approach_weight = approach_weight

    def _evaluate(self, context: PickContext, state: PickState, candidates: list, held=None):
        """(options, candidates with IK, blocker counts, occluders, IK failure reasons).

        ``held``: when given, the checker the grasp's clearance is measured with (see
        :meth:`Approach.run`); options whose grasp is nearer than MIN_CLEARANCE are left out.
        """
        target = fruit_name(self.fruit.id)
        # at the grasp the gripper may rest pushed into soft bodies (a touching neighbour);
        # the target is ignored: with it an obstacle (the shared checker, as before) every
        # grasp needed the exact check and a colliding-pairs query to tell it apart (bench
        # orchard seed 1: 40% of the planning time). Built at its first use: a checker of
        # its own costs about 8 ms, which fruits out of reach (most of a row) never need.
        free_soft = None
        n_ik = 0
        blockers: Counter = Counter()
        feasible: list[tuple] = []  # (cost before the clearance bonus, candidate, q_pre, q_grasp)
        ik_reasons: Counter = Counter()
        occluders: set[str] = set()  # fruits that alone block some candidate
        lookups = 0
        for cand in candidates:
            Q_pre, why = context.ik(cand.X_BT_pre, state.q_start)
            if Q_pre.shape[0] == 0:
                ik_reasons[why] += 1
                continue
            any_grasp = False
            pre_hit = _pre_grasp_hits(context, Q_pre)
            if pre_hit.all():
                n_ik += 1
                lookups += 1
                names = (
                    _pre_grasp_blockers(context, Q_pre[:1])
                    if lookups <= MAX_BLOCKER_LOOKUPS
                    else []
                )
                for name in names:
                    blockers[name] += 1
                if names and all(n.startswith("fruit:") for n in names):
                    occluders.update(names)
                continue
            for q_pre in Q_pre[~pre_hit]:
                Q_grasp, why = context.ik(cand.X_BT, q_pre)
                if Q_grasp.shape[0] == 0:
                    ik_reasons[why] += 1
                    continue
                any_grasp = True
                distance = np.max(np.abs(Q_grasp[0] - q_pre))
                if distance > 1.0:  # no grasp solution on this IK branch
                    continue
                q_grasp = Q_grasp[0]
                if free_soft is None:
                    free_soft = context.target_checker(self.fruit.id, soft=True)
                if free_soft.in_collision(q_grasp):  # touching the target is expected here
                    others = [n for n in _blocker_names(free_soft, q_grasp[None]) if n != target]
                    if others:
                        for name in others:
                            blockers[name] += 1
                        if all(n.startswith("fruit:") for n in others):
                            occluders.update(others)
                        continue
                cost = float(
                    move_time(state.q_start, q_pre, context.arm.limits)
                ) + self.approach_weight * float(np.max(np.abs(q_grasp - q_pre)))
                feasible.append((cost, cand, q_pre, q_grasp))
            n_ik += any_grasp
            if len(feasible) >= self.enough:
                break
        options = self._ranked(feasible, context, held, blockers)
        return options, n_ik, blockers, occluders, ik_reasons

    def _ranked(self, feasible: list, context, held, blockers: Counter) -> list[GraspOption]:
        """The ``keep`` cheapest options of ``feasible``, sorted, their clearances measured
        best-first (a pair's cost is at least its cost before the bonus, less the largest
        bonus); pairs nearer than MIN_CLEARANCE are counted as :data:`TIGHT` blockers."""
        bonus = self.clearance_weight * CLEARANCE_CAP
        options: list[GraspOption] = []
        for base, cand, q_pre, q_grasp in sorted(feasible, key=lambda f: f[0]):
            if len(options) >= self.keep and options[self.keep - 1].cost <= base - bonus:
                break
            clearance = _pre_grasp_clearance(context, q_pre)
            if clearance < MIN_CLEARANCE or (
                held is not None and held.clearance(q_grasp) < MIN_CLEARANCE
            ):
                blockers[TIGHT] += 1
                continue
            cost = base - self.clearance_weight * min(clearance, CLEARANCE_CAP)
            options.append(GraspOption(cand, q_pre, q_grasp, clearance, cost))
            options.sort(key=lambda o: o.cost)
        return options[: self.keep]

    def _wide(self, context: PickContext, state: PickState, n_directions: int, n_rolls: int):
        """Evaluate ``n_directions`` x ``n_rolls`` candidates of the wide cone (they replace
        ``state.candidates``)."""
        state.candidates = grasp_candidates(
            context,
            self.fruit,
            half_angle=context.options.wide_half_angle,
            n_directions=n_directions,
            n_rolls=n_rolls,
        )
        return self._evaluate(context, state, state.candidates)

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        target = fruit_name(self.fruit.id)
        found = self._evaluate(context, state, state.candidates)
        o = context.options
        if not found[0] and o.wide_directions > 0:
            # nothing in the cone: search the wide cone before giving up
            found = self._wide(context, state, o.wide_directions, o.wide_rolls)
        if not found[0] and found[1] > 0 and o.blocked_directions > 0 and o.blocked_rolls > 0:
            # reachable but every candidate blocked: a gap between branches may lie between
            # the wide cone's samples
            found = self._wide(context, state, o.blocked_directions, o.blocked_rolls)
        options, n_ik, blockers, occluders, ik_reasons = found

        state.options = options
        info = {"candidates": len(state.candidates), "with_ik": n_ik, "feasible": len(options)}
        if options:
            result = StageResult(
                self.name, PLANNED, f"{len(options)} collision-free grasp/pre-grasp options"
            )
        elif n_ik == 0:
            result = StageResult(
                self.name, UNREACHABLE, self._no_ik_reason(context, state, ik_reasons)
            )
        else:
            info["blockers"] = dict(blockers.most_common(5))
            info["occluders"] = sorted(occluders)
            result = StageResult(
                self.name,
                IN_COLLISION,
                f"every approach blocked by {describe_blockers(blockers, target, context.classes)}",
            )
            result.info = info
            return _timed(result, start)
        result.info = info
        return _timed(result, start)

    def _no_ik_reason(self, context: PickContext, state: PickState, reasons: Counter) -> str:
        excess = [float(m.group(1)) for why in reasons if (m := _BEYOND.search(why)) is not None]
        if excess:
            e = min(excess)
            if e >= 0.01:
                return f"no IK: {e:.2f} m beyond reach"
            if e >= 0.001:
                return f"no IK: {1000 * e:.0f} mm beyond reach"
            return "no IK: just beyond reach (< 1 mm)"
        if reasons:
            why = reasons.most_common(1)[0][0].replace("no solution: ", "")
            return f"no IK for any of {len(state.candidates)} grasp poses: {why}"
        d = min(float(np.linalg.norm(c.X_BT[:3, 3] - context.shoulder)) for c in state.candidates)
        beyond = d - context.reach
        if beyond > 0:
            return f"no IK: {beyond:.2f} m beyond reach"
        return (
            f"no IK within joint limits for any of {len(state.candidates)} grasp poses "
            f"({d:.2f} m from the shoulder, reach {context.reach:.2f} m)"
        )


def _pre_grasp_hits(context: PickContext, Q: np.ndarray) -> np.ndarray:
    """(N,) True where pre-grasp configurations ``Q`` (N, 6) [rad] collide by the rules of
    both motions meeting there: the transit in (an empty gripper, clear of everything) and
    the approach out (the held-fruit sphere in front of the gripper, soft contact allowed).
    The shared checker (held-fruit sphere, nothing soft) decides first: what it clears is
    clear by both rules."""
    hit = np.asarray(context.free_checker().in_collision_batch(Q), dtype=bool).copy()
    idx = np.flatnonzero(hit)
    if idx.size:
        soft = context.free_checker(soft=True)  # its plain part is the shared checker
        beyond = soft.beyond_rules_batch(Q[idx])
        rest = np.flatnonzero(~beyond)
        if rest.size:
            empty = context.free_checker(holding=False)
            beyond[rest] = np.asarray(empty.in_collision_batch(Q[idx[rest]]), dtype=bool)
        hit[idx] = beyond
    return hit


def _pre_grasp_blockers(context: PickContext, Q: np.ndarray) -> list[str]:
    """What blocks pre-grasp configurations ``Q`` by the rules of :func:`_pre_grasp_hits`."""
    names = set(_blocker_names(context.free_checker(holding=False), Q))
    return sorted(names | set(_blocker_names(context.free_checker(soft=True), Q)))


def _pre_grasp_clearance(context: PickContext, q: np.ndarray) -> float:
    """Clearance [m] of a pre-grasp ``q`` (6,) by the rules of :func:`_pre_grasp_hits`: the
    shared checker's when at least MIN_CLEARANCE, else the smaller of the two rules'."""
    clearance = context.free_checker().clearance(q)
    if clearance >= MIN_CLEARANCE:
        return clearance
    return min(
        context.free_checker(holding=False).clearance(q),
        context.free_checker(soft=True).clearance(q),
    )


def _blocker_names(checker, Q: np.ndarray) -> list[str]:
    names = set()
    for q in Q:
        for a, b in checker.colliding_pairs(q):
            names.add(_obstacle_of_pair(a, b))
    return sorted(names)


def _obstacle_of_pair(a: str, b: str) -> str:
    """The scene side of an (arm part, obstacle) pair, or 'self' for self-collisions."""
    scene_a = not _is_robot_part(a)
    scene_b = not _is_robot_part(b)
    if scene_a and not scene_b:
        return a
    if scene_b and not scene_a:
        return b
    if not scene_a and not scene_b:
        return "the arm itself"
    return a


def _is_robot_part(name: str) -> bool:
    return name.startswith(("link", "arm", "gripper", "held_fruit", "tool", "flange", "robot"))


class Approach:
    """Stage: straight TCP line from pre-grasp to grasp, slow, the target fruit may touch.

    Tries the ranked options in order and keeps the first whose grasp keeps
    :data:`planning.picking.checking.MIN_CLEARANCE` from everything but the target (with the
    held-fruit sphere of the detach) and whose approach line is collision-free; that option
    is the one the pick uses (``state.chosen``).
    """

    name = "approach"

    def __init__(self, fruit, *, tries: int = 6, fallback: int = 12, dense: int = 24):
        self.fruit = fruit
        self.tries = tries
        self.fallback = fallback
        self.dense = dense

    def _fallback_options(
        self, context: PickContext, state: PickState, tried: list, held, dense: bool = False
    ):
        """More options from the wide cone when every kept one failed on its approach line
        (``dense``: from its dense sampling, ``blocked_directions`` x ``blocked_rolls``, up
        to ``self.dense`` of them, screened by their swept corridor first).

        Near a wrist singularity, or beside a neighbouring fruit or a branch, the few options
        nearest the nominal direction can all fail on the line while another direction is
        free; this is the planner's counterpart of the benchmark's exhaustive search (bench
        orchard seeds 0-19: 14 reachable fruits refused with every one of the 6 + 12 lines
        blocked, by the held fruit's corridor meeting a branch or a leaf).
        """
        o = context.options
        n_dir, n_roll, count = o.wide_directions, o.wide_rolls, self.fallback
        if dense:
            n_dir, n_roll, count = o.blocked_directions, o.blocked_rolls, self.dense
        if n_dir <= 0 or n_roll <= 0 or count <= 0:
            return []
        wide = grasp_candidates(
            context,
            self.fruit,
            half_angle=o.wide_half_angle,
            n_directions=n_dir,
            n_rolls=n_roll,
        )
        if dense:  # only the lines whose swept corridor is free go on to IK and checks
            corridors = Corridors(context, self.fruit.id)
            wide = [c for c in wide if corridors.free(c)]
        ik = PreGraspIK(self.fruit, enough=count, keep=count)
        more, *_ = ik._evaluate(context, state, wide, held=held)
        done = [t.q_pre for t in tried]
        return [m for m in more if all(np.max(np.abs(m.q_pre - q)) > 1e-6 for q in done)]

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        # soft contact allowed: the gripper may push into neighbours and leaves on the line
        checker = context.target_checker(self.fruit.id, holding=False, soft=True)
        # the grasp against everything but the target, with the held-fruit sphere of the
        # detach (it contains the smaller sphere the approach ends with)
        held = context.target_checker(self.fruit.id, holding=True, soft=True)
        reasons = []
        first = list(state.options[: self.tries])
        result = self._try(context, state, checker, first, reasons, start, held)
        if result is None and self.fallback > 0:
            # (the kept options can all be one direction's IK branches, all too near)
            more = self._fallback_options(context, state, first, held)
            result = self._try(context, state, checker, more, reasons, start, held)
            if result is None and self.dense > 0:
                dense = self._fallback_options(context, state, first + more, held, dense=True)
                result = self._try(context, state, checker, dense, reasons, start, held)
            if result is not None:
                result.info["fallback"] = True
        if result is not None:
            return result
        reason = reasons[0] if reasons else "no option to approach from"
        return _timed(
            StageResult(self.name, IN_COLLISION, f"approach line blocked: {reason}"), start
        )

    def _try(self, context, state, checker, options, reasons, start, held) -> StageResult | None:
        """The first of ``options`` with a free, verified approach line (state updated).

        When the straight transit from the start to that option's pre-grasp is blocked, up
        to ``DIRECT_TRIES`` more options whose cost is within ``DIRECT_MARGIN`` [s] are
        tried and the first whose approach is free and whose straight transit certifies is
        used instead (a planned transit with corners costs about 0.5-1 s more arm time).
        """
        o = context.options
        first, extra = None, 0
        for option in options:
            if first is not None:
                if extra >= DIRECT_TRIES or option.cost - first[0].cost > DIRECT_MARGIN:
                    break
                extra += 1
            if held.clearance(option.q_grasp) < MIN_CLEARANCE:
                reasons.append(_too_near(held, option.q_grasp))
                continue
            toward = pulls_clear(context.resting(self.fruit.id), option.candidate.direction)
            if toward:
                reasons.append(f"the pull back would drag the fruit along {toward[0]}")
                continue
            straight = _straight_free(context, state.q_start, option.q_pre)
            if first is not None and not straight:
                continue  # the first option stays the choice unless this one goes straight
            plan = line_path(checker, option.q_pre, option.candidate.X_BT, step=o.cartesian_step)
            if plan.status != "ok":
                reasons.append(plan.reason)
                continue
            path = np.asarray(plan.path)
            speed = min(o.approach_speed, SOFT_SPEED_CAP)
            check, line = time_line(context, checker, path, o.standoff, speed)
            if not check.ok:
                reasons.append(check.reason)
                continue
            if straight:
                return self._chosen(context, state, checker, option, path, check, line, start)
            if first is None:
                first = (option, path, check, line)
        if first is None:
            return None
        return self._chosen(context, state, checker, *first, start)

    def _chosen(self, context, state, checker, option, path, check, line, start) -> StageResult:
        o = context.options
        state.chosen = option
        state.q = check.trajectory.q_end
        result = StageResult(
            self.name,
            PLANNED,
            f"{o.standoff * 100:.0f} cm straight approach",
            trajectory=check.trajectory,
            allowed=context.target_ignores(self.fruit.id),
            held_radius=context.radius_of(self.fruit.id, holding=False),
            soft=True,
        )
        result.info = {
            "min_clearance": check.min_clearance,
            "waypoints": path.shape[0],
            "option": option,
            "line": line,
            "speed": min(o.approach_speed, SOFT_SPEED_CAP),
            "checker": checker,
        }
        return _timed(result, start)


def _too_near(checker, q: np.ndarray) -> str:
    """Why a grasp ``q`` [rad] (6,) nearer than MIN_CLEARANCE to something is refused, naming
    the pair (the certificate of the one-point path with that margin says which)."""
    cert = checker.certify_path(np.vstack([q, q]), margin=MIN_CLEARANCE)
    m = re.search(r"between (\S+) and (\S+)", cert.reason)
    what = f"{m.group(2)} (from the {m.group(1)})" if m else "an obstacle"
    return f"the grasp is within {MIN_CLEARANCE * 1e3:g} mm of {what}"


#: Options tried beyond the first with a free approach, for one with a straight transit
#: (bench orchard seeds 0-4, with up to 40 options ranked: 2 tries 3.89 s arm time per fruit,
#: 6 tries 3.85 s).
DIRECT_TRIES = 6
#: ... whose ranking cost is at most this much above the first's [s].
DIRECT_MARGIN = 0.5


def _straight_free(context: PickContext, q_from: np.ndarray, q_to: np.ndarray) -> bool:
    """The straight transit ``q_from -> q_to`` certifies (the test :func:`plan_transit` makes)."""
    checker = context.transit_checker()
    return bool(context.certify_straight(checker, q_from, q_to, SPECULATIVE_STEPS).ok)


class Transit:
    """Stage: collision-free joint motion (plan_motion + toppra) between two configurations.

    Args:
        name: stage name (``transit`` to the pre-grasp, ``place`` to the bin).
        goal: callable ``state -> q_goal`` (6,) or a goal set (M, 6).
        from_start: start at the pick's start configuration (else where the last motion
            ended); a transit from the start leaves ``state.q`` alone, since it is planned
            after the approach but runs before it.
        held: radii of fruits held during the motion [m].
        attached: ids of the held fruits (for the plan file).
    """

    def __init__(
        self, name: str, goal, *, from_start: bool, held: tuple[float, ...] = (), attached=()
    ):
        self.name = name
        self.goal = goal
        self.from_start = from_start
        self.held = held
        self.attached = tuple(attached)

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        q_from = state.q_start if self.from_start else state.q
        goal = np.asarray(self.goal(state), dtype=float)
        # a transit from the start holds fruit only when the last pick kept its fruit; the
        # place holds this one (an empty gripper above the bin must not count as holding)
        holding = bool(self.held) or bool(self.attached) or not self.from_start
        checker = context.free_checker() if holding else context.transit_checker()
        allowed = context.free_ignores()
        held_radius = None
        if self.attached or state.paths.get(self.name) is not None:
            # the place: this fruit in the gripper, its own sphere and the fruits picked
            # before it gone (the shared checker still holds those, and a held fruit that
            # retreated beside a picked neighbour's place started "in collision" with it)
            checker = context.target_checker(state.fruit_id)
            allowed = context.target_ignores(state.fruit_id)
            held_radius = context.radius_of(state.fruit_id)
        direct = state.paths.get(self.name)
        if direct is not None:  # a straight segment certified by the stage before
            motion = time_path(context, checker, direct)
        else:
            extra = []
            way_in = state.paths.get("transit_path")
            if not self.from_start and way_in is not None:
                # the way in, reversed, then straight on to the goal
                back = np.vstack([q_from, way_in[::-1]])
                goals = np.atleast_2d(goal)
                k = int(np.argmin(np.linalg.norm(goals - back[-1], axis=1)))
                if np.max(np.abs(goals[k] - back[-1])) > 1e-9:
                    back = np.vstack([back, goals[k]])
                extra.append(back)
            onward = None if self.from_start else context.next_q
            motion = plan_transit(
                context,
                checker,
                q_from,
                goal,
                extra=extra,
                onward=onward,
                long_retry=state.long_retry or not self.from_start,
            )
            if not motion.ok and self.from_start and context.removed - context.forgotten:
                # the shared checker still holds fruits picked since it was built (cheaper
                # than a new checker per pick); one of them may be what closes the way
                # (bench orchard --canopy sparse seed 19 apple1: no path within 3000, or
                # 12000, RRT-Connect iterations with them, straight with them gone)
                context.forget_picked()
                checker, allowed = context.transit_checker(), context.free_ignores()
                motion = plan_transit(context, checker, q_from, goal, long_retry=state.long_retry)
        if not motion.ok:
            return _timed(StageResult(self.name, motion.status, motion.reason), start)
        result = StageResult(
            self.name,
            PLANNED,
            f"{motion.path.shape[0]} waypoints, {motion.trajectory.duration:.2f} s",
            trajectory=motion.trajectory,
            allowed=allowed,
            attached=self.attached,
            held_radius=held_radius,
        )
        result.info = {
            "min_clearance": motion.min_clearance,
            "waypoints": motion.path.shape[0],
            "path": motion.path,
            "checker": checker,
        }
        if not self.from_start:
            state.q = motion.trajectory.q_end
        else:
            state.paths["transit_path"] = motion.path
        return _timed(result, start)


#: Extra pull-back distances [m] a retreat that ends in soft contact tries, to end clear.
CLEAR_EXTENSIONS = (0.05, 0.1, 0.15)
#: Bin configurations (nearest in estimated move time first) a retreat tries to skip to.
DIRECT_GOALS = 4
#: Goals (nearest in estimated move time first) handed to the sampling-based planner.
PLANNER_GOALS = 4
#: A transit query that ran out of work is repeated once with this planner and
#: ``PickOptions.retry_iterations`` (OMPL's RRT-Connect: the default sphere-cover search can
#: run out where the covers' conservatism closes a narrow passage; bench orchard seeds 1, 15
#: and 19 each lost a fruit to "timeout: no path within 3 s" once it had the whole budget),
#: under this many times the query's wall-clock safety cap.
TIME_CAP_RETRY_FACTOR = 3.0
RETRY_PLANNER = "rrtconnect"
#: Planner statuses of a query that ran out of budget (work, or the safety cap).
OUT_OF_BUDGET = ("exhausted", "timeout")
#: A blocked straight transit also tries one-waypoint detours around its blocked point
#: (:mod:`planning.picking.detour`; bench orchard seeds 0-4: 4.17 -> 4.09 s arm time per
#: fruit, the 11 blocked transits that went to the planner or through the ready posture
#: became 9-10 detours, 2-3 via the ready posture).
DETOURS = True


@dataclass
class TransitResult:
    """A planned, timed and checked transit (or why not)."""

    ok: bool
    status: str
    reason: str
    path: np.ndarray | None = None
    trajectory: Trajectory | None = None
    min_clearance: float = float("nan")


def plan_transit(
    context: PickContext,
    checker,
    q_from: np.ndarray,
    goal: np.ndarray,
    *,
    extra: list[np.ndarray] = (),
    onward: np.ndarray | None = None,
    long_retry: bool = True,
) -> TransitResult:
    """A transit from ``q_from`` to ``goal`` (one q or a goal set), timed and checked.

    Tried in order: the straight joint segment to each goal (the two with the smallest
    estimated move time first, :func:`planning.picking.sequence.move_time`); the two
    straight segments through the context's reference configuration (the arm's "ready"
    posture facing the canopy: in an orchard most transits that cannot go straight can go
    through it) and the ``extra`` candidate paths (e.g. the way in, reversed), the cheapest in
    the time metric of :mod:`planning.picking.shorten` that certifies; then the
    sampling-based planner (plan_motion). With ``onward`` (where the arm goes next [rad],
    (6,)), goals are ranked by the estimated time of both moves, to the goal and on from it
    (a bin configuration nearest the fruit just picked can be far from the next one). A
    planner query that times out is repeated once with a longer budget when ``long_retry``
    (else the caller tries another grasp option first). A path with corners is shortened in
    the time metric (:func:`planning.picking.shorten.shorten_path`) and the faster of the two,
    under the same timing and checks, is kept.
    """
    goals = np.atleast_2d(np.asarray(goal, dtype=float))
    cost = move_time(q_from, goals, context.limits)
    if onward is not None:
        cost = cost + move_time(goals, np.asarray(onward, dtype=float), context.limits)
    order = np.argsort(cost, kind="stable")
    blocked = []
    for k in order[:2]:
        edge = context.certify_straight(checker, q_from, goals[k], SPECULATIVE_STEPS)
        if edge.ok:
            return time_path(context, checker, np.vstack([q_from, goals[k]]))
        blocked.append((k, edge.t))
    vmax = context.limits.velocity
    vias = []
    if DETOURS:
        lim = context.limits
        for k, t in blocked:
            vias += detour_candidates(
                checker, q_from, goals[k], t, vmax, lower=lim.lower, upper=lim.upper
            )
    if context.q_ref is not None:
        vias += [np.vstack([q_from, context.q_ref, goals[k]]) for k in order[:2]]
    vias += [np.asarray(p) for p in extra]
    for path in sorted(vias, key=lambda p: path_cost(p, vmax)):
        if context.certify_polyline(checker, path, SPECULATIVE_STEPS):
            return time_shortened(context, checker, path)
    goal = goals[order[:PLANNER_GOALS]]
    o = context.options
    plan = transit_path(
        checker, q_from, goal, iterations=o.transit_iterations, time_cap=o.transit_time_cap
    )
    context.time_caps += plan.time_capped
    if plan.status in OUT_OF_BUDGET and long_retry:
        # a narrow passage: one more query with a longer budget and the other planner (rare,
        # so the median planning time per fruit is unaffected) before the pick backtracks to
        # another grasp option
        plan = transit_path(
            checker,
            q_from,
            goal,
            iterations=o.retry_iterations,
            time_cap=TIME_CAP_RETRY_FACTOR * o.transit_time_cap,
            planner=RETRY_PLANNER,
        )
        context.time_caps += plan.time_capped
    if plan.status != "ok":
        status = IN_COLLISION if "collision" in plan.status else FAILED
        return TransitResult(False, status, f"{plan.status}: {plan.reason}")
    return time_shortened(context, checker, np.asarray(plan.path))


def time_shortened(context: PickContext, checker, path: np.ndarray) -> TransitResult:
    """:func:`time_path` of the time-metric shortening of ``path``, else of ``path``.

    ``path`` itself is timed only when its shortening fails its checks: timing both and
    keeping the faster (as before) saved 0.05 s of arm time in 13 shortened transits of bench
    orchard seeds 0-4 (2 were faster unshortened, by 0.015 and 0.036 s) and cost up to 0.4 s
    of planning each (the planning p95).
    """
    path = np.asarray(path, dtype=float)
    short = shorten_path(checker, path, context.limits.velocity, context.options.shorten)
    if short.shape == path.shape and np.allclose(short, path):
        return time_path(context, checker, path)
    fast = time_path(context, checker, short)
    return fast if fast.ok else time_path(context, checker, path)


#: Least clearance [m] of a transit certified through its samples rather than along its
#: straight segments (seed 15 of bench orchard: a place grazing at 0.02 mm when sampled every
#: 20 ms could not be certified when re-checked at 100 Hz).
SAMPLED_CLEARANCE = 1e-3


#: End conditions of the splines a transit with corners is timed along: clamped (zero path
#: tangent at the ends), not-a-knot and natural (zero curvature at the ends: the spline
#: leaves the first corner straighter, so toppra keeps more speed through it). With natural
#: added, bench orchard seeds 2, 3, 5 and 8 planned the same fruits in 4.716, 4.283, 3.841
#: and 4.961 s of arm time per fruit (4.754, 4.285, 3.841 and 4.974 s without it).
CORNER_ENDS = ("clamped", "not-a-knot", "natural")


def time_path(context: PickContext, checker, path: np.ndarray) -> TransitResult:
    """Time a certified joint path with toppra and check the result.

    A path with corners is timed along three splines (:data:`CORNER_ENDS`); the fastest
    one that passes the verifier and the collision certificate is kept, else the fastest
    fallback that passes (:func:`planning.picking.checking.check_motion`).
    """
    path = np.asarray(path)
    bc_types = CORNER_ENDS if path.shape[0] > 2 else ("clamped",)
    trajs = [timing.transit_trajectory(path, context.limits, bc_type=bc) for bc in bc_types]
    check = check_motion(
        context,
        trajs[0],
        checker,
        path,
        check_jerk=False,
        min_sampled_clearance=SAMPLED_CLEARANCE,
        alternatives=tuple(trajs[1:]),
    )
    if not check.ok:
        return TransitResult(False, FAILED, check.reason)
    return TransitResult(True, PLANNED, "", path, check.trajectory, check.min_clearance)


class GripperAction:
    """Stage: close (grasp) or open (release) the gripper; the arm holds still."""

    def __init__(self, name: str, action: str, *, allowed=(), attached=()):
        self.name = name
        self.action = action
        self.allowed = tuple(allowed)
        self.attached = tuple(attached)

    def run(self, context: PickContext, state: PickState) -> StageResult:
        g = context.gripper
        duration = g.close_time if self.action == "close" else g.open_time
        traj = Trajectory.hold(state.q, duration)
        return StageResult(
            self.name,
            PLANNED,
            f"gripper {self.action} {duration:.2f} s",
            trajectory=traj,
            gripper=self.action,
            allowed=self.allowed,
            attached=self.attached,
        )


class PullBack:
    """Stage: straight TCP line back along the approach axis with the fruit held.

    Used twice: ``detach`` (slow, breaks the stem) and ``retreat`` (back to the stand-off).

    Args:
        direct_to: for the retreat: ``state -> goal set (M, 6)`` of the next transit (the bin).
            When the straight joint segment from here to one of them is certified
            collision-free, the retreat is not needed: it is skipped and the next transit
            (named ``then``) takes that straight segment, without stopping in between.
        then: name of the transit stage that uses the direct segment.
        clear_end: the motion must end clear of everything (a transit starts there): a pull
            back that needed soft contact and ends in it runs on, by up to
            :data:`CLEAR_EXTENSIONS` [m] more, until its end is clear.
    """

    def __init__(
        self,
        name: str,
        fruit,
        *,
        distance: float,
        speed: float,
        held: bool = True,
        direct_to=None,
        then: str = "place",
        clear_end: bool = False,
    ):
        self.name = name
        self.fruit = fruit
        self.distance = distance
        self.speed = speed
        self.held = held
        self.direct_to = direct_to
        self.then = then
        self.clear_end = clear_end

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        if self.distance <= 0:
            return StageResult(self.name, PLANNED, "no motion (distance 0)")
        if self.direct_to is not None:
            checker = context.target_checker(self.fruit.id)
            goals = np.atleast_2d(self.direct_to(state))
            cost = np.linalg.norm(goals - state.q, axis=1)
            for k in np.argsort(cost, kind="stable")[:DIRECT_GOALS]:
                path = np.vstack([state.q, goals[k]])
                if context.certify_straight(checker, state.q, goals[k], SPECULATIVE_STEPS).ok:
                    state.paths[self.then] = path
                    return _timed(
                        StageResult(
                            self.name, PLANNED, f"not needed: straight {self.then} is free"
                        ),
                        start,
                    )
        X_now = context.arm.fk(state.q)
        axis = X_now[:3, 2]
        # clear of everything at the stage's own speed when it can be; else (it pulls back
        # through what the approach pushed into) with soft contact, at most SOFT_SPEED_CAP,
        # and (clear_end) on until it ends clear
        tries = [(False, self.speed, self.distance)]
        if self.speed <= SOFT_SPEED_CAP:
            tries = [(True, self.speed, self.distance)]
        else:
            tries.append((True, SOFT_SPEED_CAP, self.distance))
        if self.clear_end:
            tries += [(True, tries[-1][1], self.distance + e) for e in CLEAR_EXTENSIONS]
        hard = context.target_checker(self.fruit.id)
        failed = StageResult(self.name, FAILED, "no pull back tried")
        for soft, speed, distance in tries:
            X_goal = X_now.copy()
            X_goal[:3, 3] -= distance * axis
            checker = context.target_checker(self.fruit.id, soft=soft)
            plan = line_path(checker, state.q, X_goal, step=context.options.cartesian_step)
            if plan.status != "ok":
                failed = StageResult(self.name, IN_COLLISION, f"{self.name} blocked: {plan.reason}")
                continue
            path = np.asarray(plan.path)
            if soft and self.clear_end and hard.in_collision(path[-1]):
                pairs = hard.colliding_pairs(path[-1])[:1]
                failed = StageResult(
                    self.name, IN_COLLISION, f"{self.name} ends in soft contact: {pairs}"
                )
                continue
            check, line = time_line(context, checker, path, distance, speed)
            if not check.ok:
                failed = StageResult(self.name, FAILED, check.reason)
                continue
            break
        else:
            return _timed(failed, start)
        state.q = check.trajectory.q_end
        result = StageResult(
            self.name,
            PLANNED,
            f"{distance * 100:.0f} cm pull back",
            trajectory=check.trajectory,
            allowed=context.target_ignores(self.fruit.id),
            attached=(self.fruit.id,) if self.held else (),
            held_radius=context.radius_of(self.fruit.id),
            soft=soft,
        )
        result.info = {
            "min_clearance": check.min_clearance,
            "line": line,
            "speed": speed,
            "checker": checker,
        }
        return _timed(result, start)


def time_line(context: PickContext, checker, path: np.ndarray, length: float, speed: float):
    """Rest-to-rest timing of a Cartesian stage's joint path (K, 6), checked: (check, line).

    Two profiles are timed and checked: the minimum-jerk quintic scaling
    (:func:`planning.picking.timing.cartesian_trajectory`) and the jerk-limited time-optimal
    one (:func:`planning.picking.line_timing.line_trajectory`); the shorter that passes
    :func:`check_motion` is kept. ``line`` is the path's spline (for a later join).
    """
    line = LinePath.through(path, length)
    quintic = timing.cartesian_trajectory(path, length, speed, context.limits)
    options = [quintic]
    fast = line_trajectory(line, speed, context.limits, context.arm.limits)
    if fast is not None and fast.duration < quintic.duration:
        options.insert(0, fast)
    check = None
    for traj in options:
        check = check_motion(context, traj, checker, path)
        if check.ok:
            return check, line
    return check, line

"""``harvest-arm bench orchard``: picking on generated orchards, measured honestly.

Canopies: ``orchard`` (the default: :mod:`planning.canopy`, fruit in clusters, against
branches, behind leaves) and ``sparse`` (the scenes of earlier versions). Per fruit category
(:mod:`planning.picking.bench_categories`): reachable, planned, hard contacts on the re-check
(must be 0), soft contacts (:mod:`planning.picking.bench_contacts`), arm and planning time.

*Reachable* (the orchard canopy): the exhaustive search below finds a grasp with every other
fruit removed and every soft body allowed, the fruit's own held sphere attached, whose
straight approach line is free as well (:func:`approach_free`; so it is an upper bound of
what any planner that keeps the hard rules can pick). The sparse canopy keeps its figures'
*pickable*: the same search with the other fruits present as obstacles (grasp and pre-grasp).

Per scene: every fruit is classified *pickable* by an exhaustive search, independent of the
planner's own (narrower) candidate set: 120 approach directions in an 85 deg cone around the
nominal direction, 4 rotations about each, every IK solution of pre-grasp and grasp, with the
other fruits present as obstacles; a fruit is pickable when some candidate has a
collision-free pre-grasp and a collision-free grasp (only the target touching) on one IK
branch. The planner then plans the scene; every planned segment is re-checked with the
trajectory verifier (1 kHz, exact peaks) and for collisions with a checker built afresh from
the plan file's geometry, each stage of a joined segment with its own rules
(:mod:`planning.picking.recheck`): the straight segments between samples every 10 ms are
certified (a failure is a collision failure: a hard contact), then certified with the margin
that bounds the curve's deviation from them (:func:`planning.picking.checking.certify_trajectory`;
a segment that only fails this is counted as unproven). The rules are the product's, those
``harvest-arm execute`` applies (:func:`recheck_plan`): the gripper and the held fruit may push
into soft bodies by their budgets only on slow Cartesian stages, the arm's links never. The
arm time is also broken down per stage.
Timing is pinned to one core after a warm-up run (imports, JIT caches).
"""

from __future__ import annotations

import logging
import platform
import time
from dataclasses import asdict, dataclass

import numpy as np

from arm.benchmark import format_table, median, percentile, pin_to_one_core

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BenchOptions:
    """Options of :func:`run_orchard_bench` (see the ``bench orchard`` flags)."""

    arm: str = "ur5e"
    scenes: int = 3
    seed: int = 0
    trees: int = 3
    fruits: int = 72
    drop_every: int = 1
    exhaustive_directions: int = 120
    exhaustive_rolls: int = 4
    exhaustive_half_angle_deg: float = 85.0
    canopy: str = "orchard"
    kind: str = "apple"
    form: str = ""
    gripper: str | None = None

    def __post_init__(self) -> None:
        from arm.errors import InvalidInput, UnknownName
        from planning.orchard import CANOPIES

        if self.canopy not in CANOPIES:
            raise UnknownName("options.canopy", self.canopy, CANOPIES)

        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise InvalidInput("options.seed", self.seed, "an integer >= 0")
        for name in (
            "scenes",
            "trees",
            "fruits",
            "drop_every",
            "exhaustive_directions",
            "exhaustive_rolls",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise InvalidInput(f"options.{name}", value, "an integer >= 1")
        if not 0.0 < self.exhaustive_half_angle_deg < 90.0:
            raise InvalidInput(
                "options.exhaustive_half_angle_deg",
                self.exhaustive_half_angle_deg,
                "an angle in (0, 90) deg",
            )


#: Points of the straight approach line (pre-grasp to grasp) *reachable* tests.
LINE_POINTS = 11


def approach_free(context, candidate, q_pre: np.ndarray, checker) -> bool:
    """The straight TCP line from ``candidate``'s pre-grasp (at ``q_pre`` [rad] (6,)) to its
    grasp is free at :data:`LINE_POINTS` evenly spaced points, each the IK solution nearest
    the last (on one branch: no joint moving more than 0.5 rad between points). Points, not
    a certificate: an upper bound of what a certified line can do."""
    X0, X1 = candidate.X_BT_pre, candidate.X_BT
    q, Q = np.asarray(q_pre, dtype=float), []
    for s in np.linspace(0.0, 1.0, LINE_POINTS)[1:]:
        X = X1.copy()
        X[:3, 3] = X0[:3, 3] + s * (X1[:3, 3] - X0[:3, 3])
        sols, _ = context.ik(X, q)
        if sols.shape[0] == 0 or np.max(np.abs(sols[0] - q)) > 0.5:
            return False
        q = sols[0]
        Q.append(q)
    return not np.asarray(checker.in_collision_batch(np.array(Q)), dtype=bool).any()


def pickable(context, fruit, options: BenchOptions, checker=None) -> bool:
    """Exhaustive grasp search for ``fruit`` (see the module docstring); ``checker``: the
    collision checker to search with (default: the context's, every fruit an obstacle).

    With ``checker`` (*reachable*, the orchard canopy) the straight approach line must be
    free as well (:func:`approach_free`): a grasp the gripper can reach only through a hard
    branch is no grasp (the search of earlier versions tested its two ends only, and counted
    fruit behind a branch reachable that no straight approach gets to)."""
    from planning.picking.context import fruit_name
    from planning.picking.grasps import nominal_direction, round_fruit_grasps, stem_cut_grasps

    target = fruit_name(fruit.id)
    free = context.free_checker() if checker is None else checker
    nominal = nominal_direction(fruit.center, context.approach_from)
    half = np.radians(options.exhaustive_half_angle_deg)
    if fruit.kind == "grape" and fruit.stem is not None:
        cands = stem_cut_grasps(
            fruit.stem.point,
            fruit.stem.axis,
            context.gripper,
            nominal=nominal,
            half_angle=half,
            n_directions=options.exhaustive_directions,
            standoff=context.options.standoff,
        )
    else:
        cands = round_fruit_grasps(
            fruit.center,
            fruit.radius,
            context.gripper,
            nominal=nominal,
            half_angle=half,
            n_directions=options.exhaustive_directions,
            n_rolls=options.exhaustive_rolls,
            standoff=context.options.standoff,
        )
    for c in cands:
        Q_pre, _ = context.ik(c.X_BT_pre)
        if Q_pre.shape[0] == 0:
            continue
        for q_pre in Q_pre[~free.in_collision_batch(Q_pre)]:
            Q_g, _ = context.ik(c.X_BT, q_pre)
            if Q_g.shape[0] == 0 or np.max(np.abs(Q_g[0] - q_pre)) > 1.0:
                continue
            grasp_ok = not free.in_collision(Q_g[0]) or all(
                target in pair for pair in free.colliding_pairs(Q_g[0])
            )
            if grasp_ok and (checker is None or approach_free(context, c, q_pre, free)):
                return True
    return False


def stage_times(fruit_plan) -> dict[str, float]:
    """Arm time [s] of each stage of a planned fruit, in execution order.

    Stages joined at speed (:mod:`planning.picking.join`) keep their own motions, so each
    counts its own time.
    """
    out: dict[str, float] = {}
    for segment in fruit_plan.segments:
        out[segment.name] = out.get(segment.name, 0.0) + segment.trajectory.duration
    return out


#: The stages that swing between the canopy and the bin.
SWING_STAGES = ("transit", "place")


def swing_floor(fruit_plan, limits) -> float:
    """Least possible arm time [s] of a planned fruit's transit and place: for each, the
    slowest joint's time-optimal rest-to-rest move between its ends at the arm's full
    ``limits`` (:func:`planning.picking.floor.motion_floor`, no jerk limit), whatever the
    path; a transit joined at speed into the approach still has to cover the same joint
    distances, so the floor bounds it too up to the junction speed."""
    from planning.picking.floor import motion_floor

    return float(
        sum(
            motion_floor(s.trajectory.q_start, s.trajectory.q_end, limits, jerk=False)
            for s in fruit_plan.segments
            if s.name in SWING_STAGES
        )
    )


def reach_checker(context, radius: float | None = None):
    """The checker of *reachable*: gripper and a held-fruit sphere of ``radius`` [m] (None:
    the largest fruit's) attached, every fruit and every soft body allowed."""
    from planning.picking.checking import make_checker

    scene = context.scene
    allowed = sorted(
        {o.name for o in scene.obstacles if o.soft} | {f"fruit:{f.id}" for f in scene.fruits}
    )
    return make_checker(
        context.arm, scene, attached=context.attached_geometry(radius), allowed=tuple(allowed)
    )


def recheck_plan(doc: dict, scene, arm, *, per_fruit: dict | None = None):
    """(segments, verifier failures, collision failures, unproven) of a plan, re-checked.

    The collision rules are the product's (those of ``harvest-arm execute``): each stage span
    attaches its own held fruit (a sphere of its ``held_radius``, else the plan's
    ``gripper.held``) where it holds one and ignores its own ``allowed`` names; where
    :func:`planning.picking.recheck.soft_allowed` says so (a slow Cartesian stage at or
    below the TCP speed cap) the gripper and held fruit may push into soft bodies by their
    ``max_depth`` (:class:`planning.collision.soft.SoftContactChecker`, the arm's links
    always clear), everywhere else nothing is touched. A collision failure (a hard contact,
    or a soft body pushed past its budget or touched outside those stages): a chord between
    the 100 Hz samples cannot be certified (the motion is, or comes within 0.1 mm of,
    breaking those rules). Unproven: the chords certify but not with the margin that bounds
    the curve's deviation from them (a tight clearance, or a motion that runs along straight
    joint segments, whose deviation is zero though the bound cannot know it).
    ``per_fruit``: filled with fruit id -> collision failures.
    """
    from planning.collision import Attached, CollisionChecker
    from planning.collision.soft import SoftContactChecker
    from planning.picking.checking import certify_trajectory
    from planning.picking.recheck import soft_allowed, stage_spans, verify_segment
    from planning.scene import capsule, sphere

    body, held = doc["gripper"]["body"], doc["gripper"]["held"]
    shape = Attached(
        body["name"], "tcp", capsule(body["name"], body["from"], body["to"], body["radius"])
    )

    def attached(radius: float):
        if held is None or radius <= 0:  # a cutter, or nothing held yet
            return (shape,)
        fingers = held["center"][2] - held["radius"]  # where the held sphere meets the gripper
        ball = sphere(held["name"], [0.0, 0.0, fingers + radius], radius)
        return (shape, Attached(held["name"], "tcp", ball))

    known = set(scene.names())
    cache: dict = {}

    def checker(allowed: tuple[str, ...], radius: float, soft: bool):
        key = (allowed, radius, soft)
        if key not in cache:
            bodies = attached(radius)
            names = tuple(n for n in allowed if n in known)
            hard = cache.get((allowed, radius, False))
            if hard is None:
                hard = cache[(allowed, radius, False)] = CollisionChecker(
                    arm, scene, attached=bodies, allowed=names
                )
            cache[key] = SoftContactChecker(hard, scene, bodies, names) if soft else hard
        return cache[key]

    n = bad_verify = bad_collision = unproven = 0
    for fruit in doc["fruits"]:
        before = bad_collision
        for seg in fruit["segments"]:
            n += 1
            if verify_segment(seg, arm.limits):
                bad_verify += 1
            # each stage span with its own rules, sampled at 100 Hz (the planner samples at
            # 50 Hz): the chords first, then the proof with the chord margin, whose pass
            # proves the timed curve free, not only its samples
            free = proven = True
            for span, traj in stage_spans(seg):
                radius = 0.0
                if held and span.attached:
                    radius = float(span.held_radius or held["radius"])
                soft = soft_allowed(arm, span.name, traj, 0.0, traj.duration)
                c = checker(tuple(sorted(span.allowed)), radius, soft)
                Q = traj.sample(traj.sample_times(100.0)).q
                free = free and c.certify_path(Q).ok
                proven = proven and free and certify_trajectory(c, traj, 0.01).ok
            bad_collision += not free
            unproven += free and not proven
        if per_fruit is not None:
            per_fruit[fruit["id"]] = bad_collision - before
    return n, bad_verify, bad_collision, unproven


def bench_gripper(arm, options: BenchOptions):
    """The gripper of the run: ``options.gripper``'s file, else the planner's default."""
    from planning.picking.gripper import GRAPE_CUTTER, Gripper
    from planning.picking.gripper_file import load_gripper, resolve_in_tool

    if options.gripper:
        return load_gripper(options.gripper, X_FT=arm.X_FT)
    default = GRAPE_CUTTER if options.kind == "grape" else Gripper()
    return resolve_in_tool(default, arm.X_FT)


def run_orchard_bench(options: BenchOptions, png: str | None = None) -> dict:
    """Run the benchmark; returns ``{"table": str, "json": dict}``; ``png``: where to write
    the success-by-category plot (None: none)."""
    from arm.model import load_arm
    from planning.picking.bench_categories import (
        by_category,
        category_table,
        fruit_record,
        plot_categories,
    )
    from planning.picking.bench_contacts import soft_contacts
    from planning.picking.context import PickContext
    from planning.picking.options import PickOptions, SequenceOptions
    from planning.picking.orchard import orchard_scene
    from planning.picking.plan_io import plan_document
    from planning.picking.planner import plan_fruits

    arm = load_arm(options.arm)
    gripper = bench_gripper(arm, options)  # a bad gripper file fails before any work
    core = pin_to_one_core()
    canopy = dict(canopy=options.canopy, kind=options.kind, form=options.form)
    sparse = options.canopy == "sparse"
    sequence = SequenceOptions(drop_every=options.drop_every)
    plan_fruits(
        arm,
        orchard_scene(10_000 + options.seed, trees=1, fruits=4, **canopy),
        gripper=gripper,
        strict=False,
    )
    rows, per_scene, records = [], [], []
    all_plan_ms, all_arm_s = [], []
    by_stage: dict[str, list[float]] = {}
    swing_floors: list[float] = []
    totals = dict(
        fruits=0,
        pickable=0,
        planned_pickable=0,
        planned=0,
        segments=0,
        verify_fail=0,
        collision_fail=0,
        unproven=0,
        motion_s=0.0,
        planning_s=0.0,
    )
    for k in range(options.scenes):
        seed = options.seed + k
        scene = orchard_scene(seed, trees=options.trees, fruits=options.fruits, **canopy)
        probe = PickContext(arm, scene, gripper, PickOptions())
        t0 = time.perf_counter()
        # the held-fruit sphere of each fruit is its own (as the planner's): the largest
        # fruit's, used before, reached into the branch a smaller fruit rests on
        searches: dict[float, object] = {}
        can = {}
        for f in scene.fruits:
            search = None
            if not sparse:
                search = searches.get(float(f.radius))
                if search is None:
                    search = searches[float(f.radius)] = reach_checker(probe, float(f.radius))
            can[f.id] = pickable(probe, f, options, search)
        t_pickable = time.perf_counter() - t0
        t0 = time.perf_counter()
        plan, context = plan_fruits(arm, scene, gripper=gripper, sequence=sequence, strict=False)
        wall = time.perf_counter() - t0
        doc = plan_document(
            plan,
            arm=options.arm,
            scene=None,
            gripper=context.gripper,
            held_radius=context.held_radius,
        )
        hard: dict[str, int] = {}
        n_seg, bad_v, bad_c, unproven = recheck_plan(doc, scene, arm, per_fruit=hard)
        entries = {f["id"]: f for f in doc["fruits"]}
        for fruit in scene.fruits:
            entry = entries[fruit.id]
            soft = soft_contacts(arm, scene, doc, entry) if entry["segments"] else []
            records.append(fruit_record(fruit, entry, can[fruit.id], hard[fruit.id], soft))
            records[-1]["seed"] = seed
        planned = {f.fruit.id for f in plan.fruits if f.status == "planned"}
        n_pickable = sum(can.values())
        planned_pickable = sum(1 for i in planned if can[i])
        plan_ms = [1000 * f.planning_time_s for f in plan.fruits]
        arm_s = [f.motion_time_s for f in plan.fruits if f.status == "planned"]
        all_plan_ms += plan_ms
        all_arm_s += arm_s
        for f in plan.fruits:
            if f.status == "planned":
                for name, duration in stage_times(f).items():
                    by_stage.setdefault(name, []).append(duration)
                swing_floors.append(swing_floor(f, arm.limits))
        missed = [
            {"id": f.fruit.id, "status": f.status, "reason": f.reason}
            for f in plan.fruits
            if can[f.fruit.id] and f.status != "planned"
        ]
        per_scene.append(
            {
                "seed": seed,
                "fruits": len(scene.fruits),
                "pickable": n_pickable,
                "planned": len(planned),
                "planned_pickable": planned_pickable,
                "planned_not_pickable": len(planned) - planned_pickable,
                "planning_ms_median": median(plan_ms),
                "planning_ms_p95": percentile(plan_ms, 95),
                "planning_wall_s": wall,
                "pickable_search_s": t_pickable,
                "arm_s_per_fruit": (sum(arm_s) / len(arm_s)) if arm_s else None,
                "segments": n_seg,
                "verify_failures": bad_v,
                "collision_failures": bad_c,
                "unproven_segments": unproven,
                "statuses": plan.summary()["statuses"],
                "missed_pickable": missed,
            }
        )
        rows.append(
            [
                seed,
                len(scene.fruits),
                n_pickable,
                len(planned),
                f"{100 * planned_pickable / n_pickable:.1f}%" if n_pickable else "-",
                f"{median(plan_ms):.0f}",
                f"{percentile(plan_ms, 95):.0f}",
                f"{sum(arm_s) / len(arm_s):.2f}" if arm_s else "-",
                bad_v,
                bad_c,
                unproven,
            ]
        )
        totals["fruits"] += len(scene.fruits)
        totals["pickable"] += n_pickable
        totals["planned_pickable"] += planned_pickable
        totals["planned"] += len(planned)
        totals["segments"] += n_seg
        totals["verify_fail"] += bad_v
        totals["collision_fail"] += bad_c
        totals["unproven"] += unproven
        totals["motion_s"] += sum(arm_s)
        totals["planning_s"] += wall
    fraction = totals["planned_pickable"] / totals["pickable"] if totals["pickable"] else None
    arm_per_fruit = totals["motion_s"] / totals["planned"] if totals["planned"] else None
    rows.append(
        [
            "all",
            totals["fruits"],
            totals["pickable"],
            totals["planned"],
            f"{100 * fraction:.1f}%" if fraction is not None else "-",
            f"{median(all_plan_ms):.0f}",
            f"{percentile(all_plan_ms, 95):.0f}",
            f"{arm_per_fruit:.2f}" if arm_per_fruit else "-",
            totals["verify_fail"],
            totals["collision_fail"],
            totals["unproven"],
        ]
    )
    can_word = "pickable" if sparse else "reachable"
    headers = [
        "scene",
        "fruits",
        can_word,
        "planned",
        f"planned/{can_word}",
        "plan ms p50",
        "plan ms p95",
        "arm s/fruit",
        "verify fails",
        "hard contacts",
        "unproven",
    ]
    categories = by_category(records)
    soft_all = categories["all"]
    goals = (
        f"goals: >= 95% of {can_word} planned in every category (got "
        + ", ".join(
            f"{name} {100 * c['planned_fraction_of_reachable']:.1f}%"
            for name, c in categories.items()
            if name != "all" and c["planned_fraction_of_reachable"] is not None
        )
        + f"; all {100 * (fraction or 0):.1f}%), "
        f"<= 100 ms planning mean per fruit (mean "
        f"{float(np.mean(all_plan_ms)) if all_plan_ms else float('nan'):.0f} ms, median "
        f"{median(all_plan_ms):.0f} ms), "
        f"<= 3.5 s arm time per planned fruit (got {arm_per_fruit or float('nan'):.2f} s), "
        f"0 verifier failures and hard contacts (got {totals['verify_fail']}/"
        f"{totals['collision_fail']}; {totals['unproven']} segments free at 100 Hz but not "
        f"proven with the curve margin), soft contacts within their rules (got "
        f"{soft_all['soft_contacts']}, {soft_all['soft_breaking_rules']} breaking them, deepest "
        f"{1000 * soft_all['soft_max_depth_m']:.1f} mm, fastest "
        f"{soft_all['soft_max_tcp_speed_m_s']:.2f} m/s)"
    )
    n_planned = max(1, totals["planned"])
    stages = {
        name: {"mean_per_fruit_s": sum(v) / n_planned, "median_s": median(v), "count": len(v)}
        for name, v in by_stage.items()
    }
    breakdown = "arm time per stage (mean per planned fruit / median when present): " + ", ".join(
        f"{name} {st['mean_per_fruit_s']:.2f}/{st['median_s']:.2f} s" for name, st in stages.items()
    )
    swing = sum(stages[n]["mean_per_fruit_s"] for n in SWING_STAGES if n in stages)
    floor = float(np.mean(swing_floors)) if swing_floors else float("nan")
    breakdown += (
        f"; transit + place {swing:.2f} s, their floor {floor:.2f} s (each the slowest "
        f"joint's rest-to-rest time between its ends at the full limits): with both at "
        f"their floor a pick would still take {floor + (arm_per_fruit or 0.0) - swing:.2f} s"
    )
    table = "\n".join(
        [
            format_table(headers, rows),
            goals,
            breakdown,
            "",
            f"per category ({can_word}; hard: segments with a hard contact; soft: contacts, "
            "deepest [mm], fastest TCP [m/s], breaking the rules):",
            category_table(categories),
        ]
    )
    payload = {
        "benchmark": "orchard",
        "options": asdict(options),
        "gripper": {"name": gripper.name, "kind": gripper.kind, "in_tool": gripper.in_tool},
        "core": core,
        "machine": platform.platform(),
        "reachable_definition": can_word,
        "planned_fraction_of_pickable": fraction,
        "planning_ms_median": median(all_plan_ms),
        "planning_ms_p95": percentile(all_plan_ms, 95),
        "planning_ms_mean": float(np.mean(all_plan_ms)) if all_plan_ms else None,
        "arm_s_per_planned_fruit": arm_per_fruit,
        "arm_s_per_fruit_median": median(all_arm_s) if all_arm_s else None,
        "arm_s_by_stage": stages,
        "swing_floor_s_per_planned_fruit": float(np.mean(swing_floors)) if swing_floors else None,
        "totals": totals,
        "categories": categories,
        "scenes": per_scene,
        "fruits": records,
    }
    if png is not None:
        title = f"bench orchard: {options.canopy} {options.kind} {options.form}".rstrip()
        payload["png"] = str(plot_categories(categories, png, f"{title}, {options.scenes} scenes"))
    return {"table": table, "json": payload}

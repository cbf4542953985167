"""``harvest-arm bench orchard``: picking on generated orchards, measured honestly.

Per scene: every fruit is classified *pickable* by an exhaustive search, independent of the
planner's own (narrower) candidate set: 120 approach directions in an 85 deg cone around the
nominal direction, 4 rotations about each, every IK solution of pre-grasp and grasp, with the
other fruits present as obstacles; a fruit is pickable when some candidate has a
collision-free pre-grasp and a collision-free grasp (only the target touching) on one IK
branch. The planner then plans the scene; every planned segment is re-checked with the
trajectory verifier (1 kHz, exact peaks) and for collisions with a checker built afresh from
the plan file's geometry, each stage of a joined segment with its own rules
(:mod:`planning.picking.recheck`): the straight segments between samples every 10 ms are
certified (a failure is a collision failure), then certified with the margin that bounds the
curve's deviation from them (:func:`planning.picking.checking.certify_trajectory`; a segment
that only fails this is counted as unproven). The arm time is also broken down per stage.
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

    def __post_init__(self) -> None:
        from arm.errors import InvalidInput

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


def pickable(context, fruit, options: BenchOptions) -> bool:
    """Exhaustive grasp search for ``fruit`` (see the module docstring)."""
    from planning.picking.context import fruit_name
    from planning.picking.grasps import nominal_direction, round_fruit_grasps, stem_cut_grasps

    target = fruit_name(fruit.id)
    free = context.free_checker()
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
            if not free.in_collision(Q_g[0]):
                return True
            pairs = free.colliding_pairs(Q_g[0])
            if all(target in pair for pair in pairs):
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


def recheck_plan(doc: dict, scene, arm) -> tuple[int, int, int, int]:
    """(segments, verifier failures, collision failures, unproven) of a plan, re-checked.

    A collision failure: a chord between the 100 Hz samples cannot be certified (the motion
    is, or comes within 0.1 mm of, touching something). Unproven: the chords certify but not
    with the margin that bounds the curve's deviation from them (a tight clearance, or a
    motion that runs along straight joint segments, whose deviation is zero though the bound
    cannot know it).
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

    cache: dict = {}
    n = bad_verify = bad_collision = unproven = 0
    for fruit in doc["fruits"]:
        for seg in fruit["segments"]:
            n += 1
            if verify_segment(seg, arm.limits):
                bad_verify += 1
            # the plan's largest held-fruit sphere on the stages that hold a fruit (stricter
            # than `harvest-arm execute`, which uses each segment's own held_radius), none on
            # the others; each stage of a joined segment with its own allowed names. Sampled
            # at 100 Hz (the planner samples at 50 Hz): the chords first, then the proof with
            # the chord margin, whose pass proves the timed curve free, not only its samples.
            free = proven = True
            for span in stage_spans(seg):
                radius = float(held["radius"]) if held and span.attached else 0.0
                traj = span.trajectory
                soft = soft_allowed(arm, span.name, traj, traj.t_start, traj.t_end)
                key = (tuple(sorted(span.allowed)), radius, soft)
                if key not in cache:
                    cache[key] = CollisionChecker(
                        arm, scene, attached=attached(radius), allowed=key[0]
                    )
                    if soft:  # the gripper and held fruit within the soft bodies' budgets
                        cache[key] = SoftContactChecker(cache[key], scene, attached(radius), key[0])
                traj = span.trajectory
                Q = traj.sample(traj.sample_times(100.0)).q
                free = free and cache[key].certify_path(Q).ok
                proven = proven and free and certify_trajectory(cache[key], traj, 0.01).ok
            bad_collision += not free
            unproven += free and not proven
    return n, bad_verify, bad_collision, unproven


def run_orchard_bench(options: BenchOptions) -> dict:
    """Run the benchmark; returns ``{"table": str, "json": dict}``."""
    from arm.model import load_arm
    from planning.picking.context import PickContext
    from planning.picking.gripper import Gripper
    from planning.picking.options import PickOptions, SequenceOptions
    from planning.picking.orchard import orchard_scene
    from planning.picking.plan_io import plan_document
    from planning.picking.planner import plan_fruits

    core = pin_to_one_core()
    arm = load_arm(options.arm)
    sequence = SequenceOptions(drop_every=options.drop_every)
    plan_fruits(arm, orchard_scene(10_000 + options.seed, trees=1, fruits=4), strict=False)
    rows, per_scene = [], []
    all_plan_ms, all_arm_s = [], []
    by_stage: dict[str, list[float]] = {}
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
        scene = orchard_scene(seed, trees=options.trees, fruits=options.fruits)
        probe = PickContext(arm, scene, Gripper(), PickOptions())
        t0 = time.perf_counter()
        can = {f.id: pickable(probe, f, options) for f in scene.fruits}
        t_pickable = time.perf_counter() - t0
        t0 = time.perf_counter()
        plan, context = plan_fruits(arm, scene, sequence=sequence, strict=False)
        wall = time.perf_counter() - t0
        doc = plan_document(
            plan,
            arm=options.arm,
            scene=None,
            gripper=context.gripper,
            held_radius=context.held_radius,
        )
        n_seg, bad_v, bad_c, unproven = recheck_plan(doc, scene, arm)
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
    headers = [
        "scene",
        "fruits",
        "pickable",
        "planned",
        "planned/pickable",
        "plan ms p50",
        "plan ms p95",
        "arm s/fruit",
        "verify fails",
        "collision fails",
        "unproven",
    ]
    goals = (
        f"goals: >= 99.5% of pickable planned (got {100 * (fraction or 0):.1f}%), "
        f"<= 100 ms planning per fruit (median {median(all_plan_ms):.0f} ms, "
        f"mean {float(np.mean(all_plan_ms)) if all_plan_ms else float('nan'):.0f} ms), "
        f"<= 4 s arm time per fruit (got {arm_per_fruit or float('nan'):.2f} s), "
        f"0 verifier/collision failures (got {totals['verify_fail']}/{totals['collision_fail']}; "
        f"{totals['unproven']} segments free at 100 Hz but not proven with the curve margin)"
    )
    n_planned = max(1, totals["planned"])
    stages = {
        name: {"mean_per_fruit_s": sum(v) / n_planned, "median_s": median(v), "count": len(v)}
        for name, v in by_stage.items()
    }
    breakdown = "arm time per stage (mean per planned fruit / median when present): " + ", ".join(
        f"{name} {st['mean_per_fruit_s']:.2f}/{st['median_s']:.2f} s" for name, st in stages.items()
    )
    table = format_table(headers, rows) + "\n" + goals + "\n" + breakdown
    payload = {
        "benchmark": "orchard",
        "options": asdict(options),
        "core": core,
        "machine": platform.platform(),
        "planned_fraction_of_pickable": fraction,
        "planning_ms_median": median(all_plan_ms),
        "planning_ms_p95": percentile(all_plan_ms, 95),
        "planning_ms_mean": float(np.mean(all_plan_ms)) if all_plan_ms else None,
        "arm_s_per_planned_fruit": arm_per_fruit,
        "arm_s_per_fruit_median": median(all_arm_s) if all_arm_s else None,
        "arm_s_by_stage": stages,
        "totals": totals,
        "scenes": per_scene,
    }
    return {"table": table, "json": payload}

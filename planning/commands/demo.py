"""``harvest-arm demo``: the whole chain on built-in defaults, in under a minute.

A generated orchard; the arm moves an eye-in-hand camera to planned views of the canopy; a
simulated depth camera turns the fruits it sees into detections (with noise and a false
detection); ``locate`` turns them into targets in the base frame; the picking planner plans
every target; the plan runs on the simulated arm (the controller re-checks every segment);
a summary, the files and plots go into the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from arm.errors import InvalidInput
from arm.io.sizes import MAX_DEMO_FRUITS, check_count
from arm.io.write import write_text
from planning.commands._common import add_json_flag, check_output_path, print_json, to_jsonable

#: Camera on the tool, 6 cm beside the approach axis, looking along it (tool z).
DEMO_X_TC = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, -0.06], [0.0, 0.0, 1.0, 0.04], [0.0, 0.0, 0.0, 1.0]]
)
DEPTH_RANGE = (0.2, 3.0)  # [m], RealSense D435i working range (DESIGN's papers)
#: Height [m] of the platform deck the arm stands on above the ground: the generated tree's
#: fruits hang 1-2 m up, so with the deck at 1.1 m most of them are within a UR5e's reach of
#: some stop (on seeds 0-3, 17-20 of 20; a higher deck reaches more but puts low fruits below
#: the base, where the picks need long shoulder swings).
PLATFORM_HEIGHT = 1.1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``demo``."""
    p = subparsers.add_parser(
        "demo",
        help="run the whole chain on a generated orchard (camera -> targets -> plan -> sim arm)",
        description="Generated orchard, simulated eye-in-hand camera with noise, localisation, "
        "picking plan, execution on the simulated arm; writes a summary, the files and plots "
        "into --out.",
    )
    p.add_argument("--out", default="harvest-demo", help="output folder (default ./harvest-demo)")
    p.add_argument("--seed", type=int, default=1, help="orchard and noise seed")
    p.add_argument(
        "--fruits", type=int, default=20, help=f"fruits on the tree (at most {MAX_DEMO_FRUITS})"
    )
    p.add_argument(
        "--platform-height",
        type=float,
        default=PLATFORM_HEIGHT,
        help=f"arm base height above the ground [m] (default {PLATFORM_HEIGHT})",
    )
    p.add_argument("--no-execute", action="store_true", help="plan only, do not run the sim arm")
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    add_json_flag(p)
    p.set_defaults(run=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    import yaml

    from arm.model import load_arm
    from planning.orchard import generate_orchard
    from planning.picking.stops import StopOptions, platform_stops
    from planning.scene import scene_to_dict

    if args.seed < 0:
        raise InvalidInput("--seed", args.seed, "an integer >= 0")
    if args.fruits < 1:
        raise InvalidInput("--fruits", args.fruits, "an integer >= 1")
    check_count("--fruits", args.fruits, MAX_DEMO_FRUITS, "fruits")
    if not 0.0 <= args.platform_height <= 3.0:
        raise InvalidInput("--platform-height", args.platform_height, "a height in [0, 3] m")
    check_output_path("--out", args.out, folder=True)
    height = float(args.platform_height)
    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    arm = load_arm("ur5e")
    # The world frame W is the generator's: the tree 1.7 m ahead, the ground PLATFORM_HEIGHT
    # below the platform deck the arm stands on.
    world = generate_orchard(args.seed, fruits=args.fruits, base_height=height)
    write_text(out / "truth.yaml", yaml.safe_dump(scene_to_dict(world), sort_keys=False))
    step = _Steps(quiet=args.json)
    step(
        f"orchard {world.name}: {len(world.fruits)} fruits, seed {args.seed}; UR5e on a "
        f"{height:.1f} m platform"
    )
    centres_W = np.array([f.center for f in world.fruits])
    stops = platform_stops(centres_W, world.obstacles, StopOptions(column=(-height, 0.25)))
    step(
        f"platform stops: {len(stops)} covering {sum(len(s.covers) for s in stops)} of "
        f"{len(world.fruits)} fruits within reach ("
        + ", ".join(f"{np.round(s.p_WB[:2], 1).tolist()}" for s in stops)
        + ")"
    )
    outcome: dict[str, dict] = {
        f.id: {"fruit": f.id, "outcome": "never seen"} for f in world.fruits
    }
    remaining = list(world.fruits)
    stop_docs, stop_summaries, false_detections = [], [], 0
    for k, stop in enumerate(stops):
        folder = out / f"stop{k}"
        folder.mkdir(exist_ok=True)
        result = _run_stop(
            arm, world, remaining, stop, folder, rng=rng, step=step, args=args, label=f"s{k}"
        )
        stop_summaries.append(result["summary"])
        if result["doc"] is None:
            continue
        stop_docs.append((k, result["doc"], result["matches"]))
        false_detections += result["summary"]["false_detections"]
        executed = result["summary"]["execution"] is not None and (
            result["summary"]["execution"]["status"] == "completed"
        )
        for target_id, truth_id in result["matches"].items():
            f = next(f for f in result["doc"]["fruits"] if f["id"] == target_id)
            entry = outcome[truth_id]
            if f["status"] == "planned" and (executed or args.no_execute):
                entry.update(outcome="picked", stop=k, target=target_id, reason=f["reason"])
            elif entry["outcome"] != "picked":
                entry.update(outcome=f["status"], stop=k, target=target_id, reason=f["reason"])
        picked = {t for t, e in outcome.items() if e["outcome"] == "picked"}
        remaining = [f for f in remaining if f.id not in picked]
    in_reach = {world.fruits[i].id for s in stops for i in s.covers}
    for fid, entry in outcome.items():
        if entry["outcome"] != "never seen":
            continue
        if fid in in_reach:
            entry["reason"] = "hidden from every view (leaves, fruit or branches in front)"
        else:
            entry["outcome"] = "out of reach"
            entry["reason"] = "no platform stop has it within the arm's reach"
    picked = [e for e in outcome.values() if e["outcome"] == "picked"]
    arm_time = sum(s["plan"]["motion_time_s"] for s in stop_summaries if s["plan"])
    planning_time = sum(s["plan"]["planning_time_s"] for s in stop_summaries if s["plan"])
    counts: dict[str, int] = {}
    for e in outcome.values():
        counts[e["outcome"]] = counts.get(e["outcome"], 0) + 1
    plots = []
    if not args.no_plots:
        from planning.picking.demo_plots import plot_demo_scene, plot_demo_times

        plot_demo_scene(world, stops, outcome, out / "scene.png")
        plot_demo_times(stop_docs, out / "times.png")
        plots = ["scene.png", "times.png"]
    summary = {
        "out": str(out),
        "fruits_in_orchard": len(world.fruits),
        "platform_height_m": height,
        "stops": stop_summaries,
        "picked": len(picked),
        "executed": not args.no_execute,
        "outcomes": counts,
        "false_detections": false_detections,
        "arm_time_s": arm_time,
        "arm_time_per_picked_fruit_s": arm_time / len(picked) if picked else None,
        "planning_time_s": planning_time,
        "fruits": list(outcome.values()),
        "total_wall_s": time.perf_counter() - t_start,
    }
    write_text(out / "summary.json", json.dumps(to_jsonable(summary), indent=2) + "\n")
    if args.json:
        print_json(summary)
    else:
        print(_summary_text(summary, plots))
    failed = any(
        s["execution"] is not None and s["execution"]["status"] != "completed"
        for s in stop_summaries
    )
    return 1 if failed else 0


def _run_stop(arm, world, remaining: list, stop, folder: Path, *, rng, step, args, label: str):
    """Views, detections, targets, plan and execution at one platform stop (files in folder)."""
    import yaml

    from hand_eye.frames import invert
    from hand_eye.locate import LocateOptions, locate
    from planning.picking.camera_sim import simulate_detections
    from planning.picking.context import PickContext
    from planning.picking.drop import reference_configuration
    from planning.picking.gripper import Gripper
    from planning.picking.plan_io import plan_document, write_plan
    from planning.picking.planner import plan_fruits
    from planning.picking.view import plan_view
    from planning.scene import Scene, fruits_from_dict, scene_to_dict

    t_views = time.perf_counter()
    X_BW = invert(stop.X_WB)
    # what is still on the tree, in this stop's base frame B
    truth = Scene(world.obstacles, remaining, None, None, world.name).transformed(X_BW)
    ids = {f.id for f in remaining}
    covered = [world.fruits[i] for i in stop.covers if world.fruits[i].id in ids]
    looks_at = [f for f in truth.fruits if f.id in {c.id for c in covered}] or truth.fruits
    context = PickContext(arm, truth, Gripper())
    context.q_ref = reference_configuration(context, looks_at)
    centres = np.array([f.center for f in looks_at])
    looks = _groups(centres)
    targets: list[dict] = []
    views = []
    for v, look in enumerate(looks):
        view = plan_view(context, look, X_TC=DEMO_X_TC, distance=0.45, depth_range=DEPTH_RANGE)
        if view is None:
            step(f"{label} view {v}: no reachable collision-free view of {np.round(look, 2)}")
            continue
        doc, seen = simulate_detections(
            truth,
            X_BC=view.X_BC,
            X_TC=DEMO_X_TC,
            q=view.q,
            depth_range=DEPTH_RANGE,
            false_detections=1 if not views else 0,  # one spurious detection per stop
            rng=rng,
        )
        write_text(folder / f"detections_view{v}.json", json.dumps(doc, indent=1))
        located = locate(
            doc,
            tool_pose=arm.fk,
            options=LocateOptions(surface_to_centre=True, depth_range=DEPTH_RANGE),
        )
        new = _merge(targets, located.fruits, prefix=f"{label}v{v}")
        views.append(
            {
                "view": v,
                "q": view.q.tolist(),
                "detections": len(doc["detections"]),
                "seen": len(seen),
                "new_targets": new,
            }
        )
    write_text(folder / "targets.json", json.dumps({"frame": "base", "fruits": targets}, indent=1))
    fruits = fruits_from_dict(targets, "fruits") if targets else []
    t_views = time.perf_counter() - t_views
    errors = _localisation_errors(fruits, truth)
    summary = {
        "stop": label,
        "p_WB": stop.p_WB.tolist(),
        "within_reach": len(covered),
        "views": views,
        "targets": len(fruits),
        "localisation_error_mm": {
            "median": 1000 * float(np.median(errors)) if errors else None,
            "max": 1000 * float(np.max(errors)) if errors else None,
        },
        "false_detections": 0,
        "views_wall_s": t_views,
        "plan": None,
        "execution": None,
    }
    if not fruits:
        step(f"{label} at {np.round(stop.p_WB[:2], 2).tolist()}: no fruit seen")
        return {"summary": summary, "doc": None, "matches": {}}
    planning_scene = Scene(truth.obstacles, fruits, None, None, f"demo-{label}")
    # The scene file (the executor re-checks against it) holds what the planner treats as
    # solid: detections below the confidence threshold are no fruit and no obstacle.
    from planning.picking.options import PickOptions

    solid = [
        f for f in fruits if f.confidence is None or f.confidence >= PickOptions().min_confidence
    ]
    scene_path = folder / "scene.yaml"
    write_text(
        scene_path,
        yaml.safe_dump(
            scene_to_dict(Scene(truth.obstacles, solid, None, None, f"demo-{label}")),
            sort_keys=False,
        )
    )
    t0 = time.perf_counter()
    plan, ctx = plan_fruits(arm, planning_scene, strict=False)
    t_plan = time.perf_counter() - t0
    doc = plan_document(
        plan,
        arm="ur5e",
        scene=scene_path.name,
        gripper=ctx.gripper,
        fruits_from="detections",
        held_radius=ctx.held_radius,
    )
    plan_path = write_plan(folder / "plan.json", doc)
    matches = _match_truth(fruits, truth)
    summary["false_detections"] = len(fruits) - len(matches)
    summary["plan"] = doc["summary"]
    summary["planning_wall_s"] = t_plan
    s = doc["summary"]
    line = (
        f"{label} at {np.round(stop.p_WB[:2], 2).tolist()}: {len(views)} views, "
        f"{len(matches)} fruits seen (+{summary['false_detections']} false detections), "
        f"{s['planned']} planned in {t_plan:.1f} s, arm time {s['motion_time_s']:.1f} s"
    )
    if not args.no_execute and s["planned"]:
        t_exec = time.perf_counter()
        summary["execution"] = _execute(arm, plan_path, folder, plots=not args.no_plots)
        summary["execution_wall_s"] = time.perf_counter() - t_exec
        e = summary["execution"]
        line += f"; sim arm: {e['status']}, TCP tracking max {e['tcp_max_mm']:.2f} mm"
    if not args.no_plots:  # the stop in 3D, a file that opens in a browser without Python
        from planning.view import export_html

        export_html(folder / "view.html", scene_path, plan=plan_path, arm=arm)
    step(line)
    return {"summary": summary, "doc": doc, "matches": matches}


def _match_truth(fruits: list, truth, tolerance: float = 0.02) -> dict[str, str]:
    """Target id -> id of the true fruit within ``tolerance`` [m] (false detections left out)."""
    matches = {}
    for f in fruits:
        d = [np.linalg.norm(np.asarray(f.center) - t.center) for t in truth.fruits]
        if d and min(d) < tolerance:
            matches[f.id] = truth.fruits[int(np.argmin(d))].id
    return matches


def _summary_text(summary: dict, plots: list[str]) -> str:
    """The demo's closing lines: what was picked, and why the other fruits were not."""
    n = summary["fruits_in_orchard"]
    verb = "picked (planned and executed on the simulated arm)"
    if not summary["executed"]:
        verb = "planned (execution skipped)"
    lines = [
        f"{summary['picked']} of {n} fruits {verb} from {len(summary['stops'])} platform stops"
    ]
    if summary["arm_time_per_picked_fruit_s"]:
        lines.append(
            f"arm time {summary['arm_time_s']:.1f} s ({summary['arm_time_per_picked_fruit_s']:.2f}"
            f" s per fruit), planning {summary['planning_time_s']:.1f} s"
        )
    others = [e for e in summary["fruits"] if e["outcome"] != "picked"]
    if others:
        lines.append(f"not picked ({len(others)}):")
        for e in others:
            where = f" at stop {e['stop']}" if "stop" in e else ""
            lines.append(f"  {e['fruit']}: {e['outcome']}{where}: {e.get('reason', '')}")
    if summary["false_detections"]:
        lines.append(
            f"{summary['false_detections']} false detections (low confidence) were rejected"
        )
    files = "summary.json, truth.yaml, stop*/ (plan.json, targets.json, scene.yaml"
    files += ", execution.png" if plots and summary["executed"] else ""
    files += ", view.html)" if plots else ")"
    if plots:
        files += ", " + ", ".join(plots)
    lines.append(f"wrote {summary['out']}/ ({files}) in {summary['total_wall_s']:.1f} s")
    return "\n".join(lines)


class _Steps:
    """Progress lines on stderr (quiet under --json)."""

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def __call__(self, line: str) -> None:
        if not self.quiet:
            sys.stderr.write(line + "\n")


def _groups(points: np.ndarray, radius: float = 0.12) -> list[np.ndarray]:
    """View targets: centroids of groups of ``points`` (N, 3) within ``radius`` [m] of a seed.

    A D435-like camera 0.45 m away sees about +-0.23 m x +-0.17 m, so every group fits in one
    image with its fruits whole.
    """
    left = list(range(len(points)))
    centres = []
    while left:
        seed = points[left[0]]
        group = [i for i in left if np.linalg.norm(points[i] - seed) <= radius]
        centres.append(points[group].mean(axis=0))
        left = [i for i in left if i not in group]
    return centres


def _merge(targets: list[dict], new: list[dict], *, prefix: str, radius: float = 0.03) -> int:
    """Add located fruits not within ``radius`` [m] of a target already known; count them."""
    added = 0
    for f in new:
        p = np.asarray(f["center"])
        if any(np.linalg.norm(p - np.asarray(t["center"])) < radius for t in targets):
            continue
        f = dict(f)
        f["id"] = f"{prefix}-{f['id']}"
        targets.append(f)
        added += 1
    return added


def _localisation_errors(fruits: list, truth) -> list[float]:
    """Distance [m] from each target to the nearest true fruit (false detections excluded)."""
    errors = []
    for f in fruits:
        d = min(np.linalg.norm(np.asarray(f.center) - t.center) for t in truth.fruits)
        if d < 0.05:
            errors.append(float(d))
    return errors


def _execute(arm, plan_path: Path, out: Path, *, plots: bool) -> dict:
    from arm.controller import Executor, SimOptions, SimulatedArm
    from arm.controller.plan import load_plan, run_plan
    from planning.commands.execute import collision_checks

    plan = load_plan(plan_path)
    backend = SimulatedArm(arm, q0=plan.q_start, options=SimOptions(mode="dynamic"))
    factory, note = collision_checks(arm, plan)
    try:
        backend.connect()
        run = run_plan(Executor(backend, arm), plan, collision_for=factory)
    finally:
        backend.close()
    result = run.result
    if plots and result.log is not None and len(result.log):
        from arm.controller.plots import plot_execution

        plot_execution(
            result.log, out / "execution.png", title=f"demo {out.name}: plan on the simulated arm"
        )
    return {
        "status": result.status,
        "reason": result.reason,
        "segments": len(run.segments),
        "duration_s": result.duration,
        "tcp_max_mm": 1000 * result.tracking.max_tcp,
        "collision_check": note,
    }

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

    _check_args(args)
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
    outcome, stop_docs, stop_summaries, false_detections = _run_stops(
        args, arm, world, stops, out, rng, step
    )
    _settle_unseen(outcome, world, stops)
    plots = []
    if not args.no_plots:
        from planning.picking.demo_plots import plot_demo_scene, plot_demo_times

        plot_demo_scene(world, stops, outcome, out / "scene.png")
        plot_demo_times(stop_docs, out / "times.png")
        plots = ["scene.png", "times.png"]
    summary = _summary(out, world, height, stop_summaries, outcome, false_detections, args)
    summary["total_wall_s"] = time.perf_counter() - t_start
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


def _check_args(args: argparse.Namespace) -> None:
    """InvalidInput naming the flag for a bad seed, fruit count, platform height or --out."""
    if args.seed < 0:
        raise InvalidInput("--seed", args.seed, "an integer >= 0")
    if args.fruits < 1:
        raise InvalidInput("--fruits", args.fruits, "an integer >= 1")
    check_count("--fruits", args.fruits, MAX_DEMO_FRUITS, "fruits")
    if not 0.0 <= args.platform_height <= 3.0:
        raise InvalidInput("--platform-height", args.platform_height, "a height in [0, 3] m")
    check_output_path("--out", args.out, folder=True)


def _run_stops(args, arm, world, stops, out: Path, rng, step):
    """Plan (and execute) every stop in turn, each on the fruits not picked before it;
    returns the outcome by fruit id, the stops' plan documents, their summaries and the
    number of false detections."""
    from planning.picking.stop_run import run_stop

    outcome: dict[str, dict] = {
        f.id: {"fruit": f.id, "outcome": "never seen"} for f in world.fruits
    }
    remaining = list(world.fruits)
    stop_docs, stop_summaries, false_detections = [], [], 0
    for k, stop in enumerate(stops):
        folder = out / f"stop{k}"
        folder.mkdir(exist_ok=True)
        result = run_stop(
            arm,
            world,
            remaining,
            stop,
            folder,
            rng=rng,
            step=step,
            label=f"s{k}",
            execute=not args.no_execute,
            plots=not args.no_plots,
            view=not args.no_plots,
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
    return outcome, stop_docs, stop_summaries, false_detections


def _settle_unseen(outcome: dict[str, dict], world, stops) -> None:
    """Say why each fruit no stop saw was missed: hidden from every view, or out of reach."""
    in_reach = {world.fruits[i].id for s in stops for i in s.covers}
    for fid, entry in outcome.items():
        if entry["outcome"] != "never seen":
            continue
        if fid in in_reach:
            entry["reason"] = "hidden from every view (leaves, fruit or branches in front)"
        else:
            entry["outcome"] = "out of reach"
            entry["reason"] = "no platform stop has it within the arm's reach"


def _summary(out: Path, world, height: float, stop_summaries, outcome, false_detections, args):
    """The demo's summary.json (without its wall time)."""
    picked = [e for e in outcome.values() if e["outcome"] == "picked"]
    arm_time = sum(s["plan"]["motion_time_s"] for s in stop_summaries if s["plan"])
    planning_time = sum(s["plan"]["planning_time_s"] for s in stop_summaries if s["plan"])
    counts: dict[str, int] = {}
    for e in outcome.values():
        counts[e["outcome"]] = counts.get(e["outcome"], 0) + 1
    return {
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
    }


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

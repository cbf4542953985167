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
from planning.commands._common import add_json_flag, print_json, to_jsonable

#: Camera on the tool, 6 cm beside the approach axis, looking along it (tool z).
DEMO_X_TC = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, -0.06], [0.0, 0.0, 1.0, 0.04], [0.0, 0.0, 0.0, 1.0]]
)
DEPTH_RANGE = (0.2, 3.0)  # [m], RealSense D435i working range (DESIGN's papers)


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
    p.add_argument("--fruits", type=int, default=20, help="fruits on the tree")
    p.add_argument("--no-execute", action="store_true", help="plan only, do not run the sim arm")
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    add_json_flag(p)
    p.set_defaults(run=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    import yaml

    from arm.model import load_arm
    from hand_eye.locate import LocateOptions, locate
    from planning.picking.camera_sim import simulate_detections
    from planning.picking.context import PickContext
    from planning.picking.drop import reference_configuration
    from planning.picking.gripper import Gripper
    from planning.picking.orchard import orchard_scene
    from planning.picking.plan_io import plan_document, write_plan
    from planning.picking.planner import plan_fruits
    from planning.picking.view import plan_view
    from planning.scene import fruits_from_dict, scene_to_dict

    if args.fruits < 1:
        raise InvalidInput("--fruits", args.fruits, "an integer >= 1")
    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    arm = load_arm("ur5e")
    truth = orchard_scene(args.seed, fruits=args.fruits)
    (out / "truth.yaml").write_text(yaml.safe_dump(scene_to_dict(truth), sort_keys=False))
    step = _Steps(quiet=args.json)
    step(f"orchard {truth.name}: {len(truth.fruits)} fruits, seed {args.seed}")

    # 1. views of the canopy and detections from the simulated camera
    context = PickContext(arm, truth, Gripper())
    context.q_ref = reference_configuration(context, truth.fruits)
    centres = np.array([f.center for f in truth.fruits])
    looks = _clusters(centres, min(6, max(2, int(np.ceil(len(centres) / 3)))), rng)
    targets: list[dict] = []
    views = []
    for k, look in enumerate(looks):
        view = plan_view(context, look, X_TC=DEMO_X_TC, distance=0.5, depth_range=DEPTH_RANGE)
        if view is None:
            step(f"view {k}: no reachable collision-free view of {np.round(look, 2).tolist()}")
            continue
        doc, seen = simulate_detections(
            truth, X_BC=view.X_BC, X_TC=DEMO_X_TC, q=view.q, depth_range=DEPTH_RANGE, rng=rng
        )
        (out / f"detections_view{k}.json").write_text(json.dumps(doc, indent=1))
        located = locate(
            doc,
            tool_pose=arm.fk,
            options=LocateOptions(surface_to_centre=True, depth_range=DEPTH_RANGE),
        )
        new = _merge(targets, located.fruits, prefix=f"v{k}")
        views.append(
            {
                "view": k,
                "q": view.q.tolist(),
                "detections": len(doc["detections"]),
                "seen": len(seen),
                "new_targets": new,
            }
        )
        step(
            f"view {k}: camera {np.round(view.X_BC[:3, 3], 2).tolist()}, "
            f"{len(doc['detections'])} detections, {new} new targets"
        )
    (out / "targets.json").write_text(json.dumps({"frame": "base", "fruits": targets}, indent=1))
    fruits = fruits_from_dict(targets, "fruits")
    errors = _localisation_errors(fruits, truth)
    if errors:
        step(
            f"localisation: {len(fruits)} targets, error median {1000 * np.median(errors):.1f}"
            f" mm, max {1000 * np.max(errors):.1f} mm"
        )
    if not fruits:
        raise InvalidInput("targets", [], "at least one located fruit (no fruit seen)")

    # 2. plan against what was seen
    planning_scene = truth.__class__(truth.obstacles, fruits, None, None, "demo-planning-scene")
    scene_path = out / "scene.yaml"
    scene_path.write_text(yaml.safe_dump(scene_to_dict(planning_scene), sort_keys=False))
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
    plan_path = write_plan(out / "plan.json", doc)
    s = doc["summary"]
    step(
        f"plan: {s['planned']} of {len(fruits)} targets planned in {t_plan:.1f} s, "
        f"arm time {s['motion_time_s']:.1f} s"
    )

    # 3. execute on the simulated arm
    execution = None
    if not args.no_execute and s["planned"]:
        execution = _execute(arm, plan_path, out, plots=not args.no_plots)
        step(
            f"execution: {execution['status']} ({execution['reason']}), "
            f"TCP tracking max {execution['tcp_max_mm']:.2f} mm"
        )
    if not args.no_plots:
        _plot_scene(truth, fruits, doc, out / "scene.png")
        _plot_times(doc, out / "times.png")
    summary = {
        "out": str(out),
        "fruits_in_orchard": len(truth.fruits),
        "views": views,
        "targets": len(fruits),
        "localisation_error_mm": {
            "median": 1000 * float(np.median(errors)) if errors else None,
            "max": 1000 * float(np.max(errors)) if errors else None,
        },
        "plan": s,
        "planning_wall_s": t_plan,
        "execution": execution,
        "fruits": [
            {k: f[k] for k in ("id", "status", "reason", "order", "motion_time_s")}
            for f in doc["fruits"]
        ],
        "total_wall_s": time.perf_counter() - t_start,
    }
    (out / "summary.json").write_text(json.dumps(to_jsonable(summary), indent=2) + "\n")
    if args.json:
        print_json(summary)
    else:
        from planning.commands.pick import plan_table

        print(plan_table(doc))
        print(
            f"wrote {out}/ (summary.json, plan.json, targets.json, scene.yaml, truth.yaml"
            + (", scene.png, times.png" if not args.no_plots else "")
            + (", execution.png" if execution and not args.no_plots else "")
            + f") in {summary['total_wall_s']:.1f} s"
        )
    return 0 if execution is None or execution["status"] == "completed" else 1


class _Steps:
    """Progress lines on stderr (quiet under --json)."""

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def __call__(self, line: str) -> None:
        if not self.quiet:
            sys.stderr.write(line + "\n")


def _clusters(points: np.ndarray, k: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``k`` cluster centres of ``points`` (N, 3) by a few rounds of k-means: the view targets."""
    k = min(k, len(points))
    centres = points[rng.choice(len(points), size=k, replace=False)]
    for _ in range(20):
        label = np.argmin(np.linalg.norm(points[:, None] - centres[None], axis=2), axis=1)
        centres = np.array(
            [
                points[label == j].mean(axis=0) if np.any(label == j) else centres[j]
                for j in range(k)
            ]
        )
    return list(centres)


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

        plot_execution(result.log, out / "execution.png", title="demo plan on the simulated arm")
    return {
        "status": result.status,
        "reason": result.reason,
        "segments": len(run.segments),
        "duration_s": result.duration,
        "tcp_max_mm": 1000 * result.tracking.max_tcp,
        "collision_check": note,
    }


def _plot_scene(truth, fruits: list, doc: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {
        "planned": "tab:green",
        "unreachable": "tab:gray",
        "in_collision": "tab:red",
        "rejected": "tab:orange",
        "failed": "tab:purple",
    }
    status = {f["id"]: f["status"] for f in doc["fruits"]}
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    for ax, (i, j), title in zip(
        axes, ((0, 1), (0, 2)), ("top view (x, y)", "side view (x, z)"), strict=True
    ):
        for o in truth.obstacles:
            if o.type == "capsule":
                half = o.X_BO[:3, 2] * o.length / 2
                a, b = o.center - half, o.center + half
                ax.plot([a[i], b[i]], [a[j], b[j]], color="saddlebrown", lw=2)
            elif o.type == "cylinder":
                if j == 1:
                    ax.add_patch(plt.Circle((o.center[i], o.center[j]), o.radius, color="sienna"))
                else:
                    ax.add_patch(
                        plt.Rectangle(
                            (o.center[i] - o.radius, o.center[j] - o.length / 2),
                            2 * o.radius,
                            o.length,
                            color="sienna",
                        )
                    )
        for t in truth.fruits:
            ax.add_patch(
                plt.Circle((t.center[i], t.center[j]), t.radius, fill=False, color="k", lw=0.8)
            )
        for f in fruits:
            ax.plot(
                f.center[i], f.center[j], "o", ms=6, color=colours.get(status.get(f.id, ""), "k")
            )
        ax.plot(0, 0 if j == 1 else 0.0, "ks", ms=10)
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=s) for s, c in colours.items()]
    axes[1].legend(handles=handles, loc="upper left", fontsize=8)
    fig.suptitle("demo orchard: true fruits (circles), targets by status (dots), arm base (square)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_times(doc: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planned = sorted(
        (f for f in doc["fruits"] if f["status"] == "planned"), key=lambda f: f["order"]
    )
    names = ["transit", "approach", "detach", "retreat", "place"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    bottom = np.zeros(len(planned))
    for name in names:
        values = np.array(
            [sum(s["t"][-1] for s in f["segments"] if s["name"] == name) for f in planned]
        )
        ax.bar([f["id"] for f in planned], values, bottom=bottom, label=name)
        bottom += values
    gripper = np.array([f["motion_time_s"] for f in planned]) - bottom
    ax.bar([f["id"] for f in planned], gripper, bottom=bottom, label="gripper")
    ax.axhline(4.0, color="k", ls="--", lw=1, label="goal 4 s")
    ax.set_ylabel("arm time per fruit [s]")
    ax.set_title("arm time per planned fruit, by stage (picking order)")
    ax.legend(fontsize=8, ncol=3)
    plt.setp(ax.get_xticklabels(), rotation=45, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

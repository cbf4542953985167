"""``harvest-arm plan``: fruit targets -> a timed, collision-checked picking plan (JSON).

Also registers ``harvest-arm bench orchard`` (see :mod:`planning.picking.bench`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arm.benchmark import format_table
from arm.errors import InvalidInput
from arm.io.sizes import (
    MAX_BENCH_SCENES,
    MAX_BENCH_TREES,
    MAX_DETECTIONS,
    MAX_FRUITS,
    MAX_OBSTACLES,
    check_count,
    file_limit,
)
from planning.commands._common import add_json_flag, check_output_path, print_json
from planning.commands._meshes import add_mesh_flags, mesh_options
from planning.fruit_kinds import FRUIT_KINDS

if TYPE_CHECKING:
    from arm.model import ArmModel
    from hand_eye.locate import LocateOptions
    from planning.scene import Fruit

#: Detection classes ``plan --detections`` keeps without ``--classes``: the fruit kinds.
FRUIT_CLASSES = FRUIT_KINDS


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``plan``."""
    p = subparsers.add_parser(
        "plan",
        help="plan picking motions for fruit targets in a scene (writes the plan JSON)",
        description="Every fruit gets a status (planned, unreachable, in_collision, rejected, "
        "failed) and a reason; planned fruits get timed joint trajectories per stage "
        "(transit, approach, grasp, detach, retreat, place, release), each verified against "
        "the joint limits and certified collision-free before it enters the plan.",
    )
    p.add_argument("--arm", required=True, help="shipped arm name, spec YAML or URDF")
    p.add_argument(
        "--scene",
        required=True,
        help=f"scene YAML (obstacles, fruits, home, bin; at most {file_limit('scene')}, "
        f"{MAX_OBSTACLES:,} obstacles, {MAX_FRUITS:,} fruits)",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--targets",
        help="targets JSON (what `locate` writes; at most "
        f"{file_limit('targets')}); default: the scene's fruits",
    )
    src.add_argument(
        "--detections",
        help="detections JSON (located with --arm's FK first; at most "
        f"{file_limit('detections')}, {MAX_DETECTIONS:,} detections)",
    )
    p.add_argument("--out", required=True, help="plan JSON to write")
    p.add_argument(
        "--gripper",
        help="gripper YAML (kind, length, radius, times; see planning/picking/gripper_file.py); "
        "default: 16 cm soft fingers, or the grape cutter for grapes",
    )
    p.add_argument(
        "--classes",
        help="with --detections: comma-separated classes to plan (default: the fruit kinds "
        "the planner grasps, " + ", ".join(FRUIT_CLASSES) + "); others are dropped as locate "
        "drops them",
    )
    p.add_argument(
        "--known-classes", help="with --detections: the detector's label set; others unknown"
    )
    p.add_argument(
        "--surface-to-centre",
        action="store_true",
        help="with --detections: the measured point is the fruit's front surface: move it "
        "one radius deeper (as locate does)",
    )
    p.add_argument(
        "--drop-every", type=int, default=1, help="fruits picked per bin trip (default 1)"
    )
    p.add_argument("--min-confidence", type=float, default=0.5, help="reject fruits below this")
    p.add_argument("--min-maturity", type=float, default=None, help="reject fruits below this")
    p.add_argument("--standoff", type=float, default=0.12, help="pre-grasp stand-off [m]")
    p.add_argument(
        "--lenient",
        action="store_true",
        help="a fruit inside an obstacle is rejected instead of failing the whole input",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_mesh_flags(p)
    add_json_flag(p)
    p.set_defaults(run=run_plan)


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench orchard``."""
    p = topics.add_parser(
        "orchard",
        help="picking on generated orchards: fraction of pickable fruit planned, times",
        description="Generated scenes: a row of trees 1.5 m apart, the first in front of the "
        "arm (default 3 trees, up to 72 fruits). The default orchard canopy grows fruit in "
        "clusters, against branches and behind leaves (soft), each with its category; "
        "--canopy sparse gives the scenes of earlier versions. A fruit is reachable when an "
        "exhaustive search over approach directions and IK solutions finds a grasp, a "
        "pre-grasp and the straight line between them clear of the hard bodies (sparse: "
        "pickable, grasp and pre-grasp clear of everything). Reports per scene and per "
        "category the fraction planned, planning and arm time per fruit, hard contacts "
        "(must be 0; re-checked by the rules of execute) and soft contacts of the planned "
        "segments (measured independently), and writes a PNG of success by category next "
        "to the JSON.",
    )
    p.add_argument("--arm", default="ur5e", help="arm (default ur5e)")
    p.add_argument(
        "--scenes",
        type=int,
        default=3,
        help=f"number of generated scenes (at most {MAX_BENCH_SCENES:,})",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument(
        "--trees", type=int, default=3, help=f"trees in a row per scene (at most {MAX_BENCH_TREES})"
    )
    p.add_argument(
        "--fruits",
        type=int,
        default=72,
        help=f"fruits per scene, shared out among the trees (at most {MAX_FRUITS:,})",
    )
    p.add_argument("--drop-every", type=int, default=1, help="fruits per bin trip")
    p.add_argument(
        "--canopy", default="orchard", help="orchard (default) or sparse (earlier versions')"
    )
    p.add_argument("--kind", default="apple", help="apple (default), citrus or grape")
    p.add_argument(
        "--form", default="", help="orchard canopy tree form: apple spindle|planar, citrus round"
    )
    p.add_argument("--gripper", help="gripper YAML (as plan --gripper)")
    p.add_argument(
        "--out",
        default="bench-orchard.json",
        help="result JSON, or a folder for bench-orchard.json; the PNG goes next to the JSON",
    )
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def _read_json(path: str, what: str) -> Any:
    from arm.io.read import load_json

    return load_json(path, what)


def load_targets(path: str) -> list:
    """Fruits of a targets JSON (``frame: base``, ``fruits: [...]``)."""
    from planning.scene import fruits_from_dict

    doc = _read_json(path, "targets")
    if not isinstance(doc, dict):
        raise InvalidInput("targets", type(doc).__name__, "a JSON object with frame and fruits")
    frame = doc.get("frame", "base")
    if frame != "base":
        raise InvalidInput("frame", frame, "base (targets in the arm base frame)")
    if "fruits" not in doc:
        raise InvalidInput("fruits", None, "a list of fruit targets")
    return fruits_from_dict(doc["fruits"], "fruits")


def locate_detections(
    path: str, arm: ArmModel, options: LocateOptions | None = None
) -> tuple[list[Fruit], list[dict]]:
    """Fruits located from a detections JSON, and the dropped detections' records.

    Args:
        path: the detections JSON.
        arm: the arm model (``fk`` gives X_BT at capture for eye-in-hand mounts).
        options: :class:`hand_eye.locate.LocateOptions` (class filter, depth convention);
            default: keep the classes in :data:`FRUIT_CLASSES`.
    """
    from hand_eye.locate import LocateOptions, locate
    from planning.scene import fruits_from_dict

    doc = _read_json(path, "detections")
    if options is None:
        options = LocateOptions(classes=FRUIT_CLASSES)
    result = locate(doc, tool_pose=arm.fk, options=options)
    dropped = [r.to_dict() for r in result.records if r.status != "kept"]
    return fruits_from_dict(result.fruits, "fruits"), dropped


def _locate_options(args: argparse.Namespace):
    """``LocateOptions`` from ``--classes``, ``--known-classes``, ``--surface-to-centre``;
    those flags without ``--detections`` are bad input (they would be ignored)."""
    from hand_eye.locate import LocateOptions
    from planning.commands.vision import _names

    if not args.detections:
        for flag, given in (
            ("--classes", args.classes is not None),
            ("--known-classes", args.known_classes is not None),
            ("--surface-to-centre", args.surface_to_centre),
        ):
            if given:
                raise InvalidInput(flag, "given", "--detections (it applies to detections)")
        return None
    classes = _names(args.classes) if args.classes is not None else FRUIT_CLASSES
    return LocateOptions(
        classes=classes,
        known_classes=_names(args.known_classes, "--known-classes"),
        surface_to_centre=args.surface_to_centre,
    )


def _flag_error(error: InvalidInput) -> InvalidInput:
    """``options.min_confidence: ...`` from the options classes, as ``--min-confidence: ...``."""
    if not error.field.startswith("options."):
        return error
    name = error.field.removeprefix("options.")
    return error.renamed(error.field, "--" + name.replace("_", "-"))


def _close_bar(bar, failed: bool) -> None:
    """Close the progress bar; after a failure, end its line so the error gets its own."""
    if bar is None:
        return
    bar.close()
    if failed and not sys.stderr.isatty():  # a log file keeps the bar's text: end that line
        sys.stderr.write("\n")
        sys.stderr.flush()


def run_plan(args: argparse.Namespace) -> int:
    from arm.model import load_arm
    from planning.collision.chain_capsules import collision_header
    from planning.picking.plan_io import plan_document, write_plan
    from planning.picking.validate import check_scene_joints
    from planning.scene import load_scene

    options, sequence = _pick_options(args)
    locate_options = _locate_options(args)
    inputs = [("--arm", args.arm), ("--scene", args.scene)]
    inputs += [("--targets", args.targets), ("--detections", args.detections)]
    inputs += [("--gripper", args.gripper)]
    check_output_path("--out", args.out, inputs=inputs)
    arm = load_arm(args.arm, meshes=mesh_options(args))
    collision = collision_header(arm)
    if collision and collision.get("warning"):
        sys.stderr.write(f"warning: {collision['warning']}\n")
    gripper = None
    if args.gripper:
        from planning.picking.gripper_file import load_gripper

        gripper = load_gripper(args.gripper, X_FT=arm.X_FT)
    scene = load_scene(args.scene)
    check_scene_joints(scene, arm)
    fruits, dropped, fruits_from = _plan_inputs(args, arm, scene, locate_options)
    plan, context = _plan_with_progress(
        args, arm, scene, fruits, gripper=gripper, options=options, sequence=sequence
    )
    doc = plan_document(
        plan,
        arm=args.arm,
        scene=str(Path(args.scene)),
        gripper=context.gripper,
        fruits_from=fruits_from,
        held_radius=context.held_radius,
    )
    if collision:
        doc["collision"] = collision
    if dropped:
        doc["dropped_detections"] = dropped
    write_plan(args.out, doc)
    if args.json:
        print_json(_plan_json(args.out, doc, dropped))
        return 0
    print(plan_table(doc))
    return 0


def _pick_options(args: argparse.Namespace):
    """``PickOptions`` and ``SequenceOptions`` from the flags (errors name the flag)."""
    from planning.picking.options import PickOptions, SequenceOptions

    try:
        options = PickOptions(
            min_confidence=args.min_confidence,
            min_maturity=args.min_maturity,
            standoff=args.standoff,
        )
        sequence = SequenceOptions(drop_every=args.drop_every)
    except InvalidInput as error:
        raise _flag_error(error) from None
    return options, sequence


def _plan_inputs(args: argparse.Namespace, arm, scene, locate_options):
    """The fruits to plan (from --targets, --detections or the scene), the dropped
    detections' records, and where the fruits came from."""
    if args.targets:
        return load_targets(args.targets), [], "targets"
    if args.detections:
        fruits, dropped = locate_detections(args.detections, arm, locate_options)
        return fruits, dropped, "detections"
    return list(scene.fruits), [], "scene"


def _plan_with_progress(args: argparse.Namespace, arm, scene, fruits, **planning):
    """``plan_fruits`` with a progress bar on stderr (unless --no-progress)."""
    from planning.picking.planner import plan_fruits

    bar = None
    if not args.no_progress and fruits:
        from tqdm import tqdm

        bar = tqdm(total=len(fruits), desc="planning", unit="fruit", file=sys.stderr, leave=False)

    def progress(fruit_plan) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{fruit_plan.fruit.id}: {fruit_plan.status}")

    try:
        result = plan_fruits(
            arm, scene, fruits, strict=not args.lenient, progress=progress, **planning
        )
    except BaseException:
        _close_bar(bar, failed=True)
        raise
    _close_bar(bar, failed=False)
    return result


def _plan_json(out: str, doc: dict, dropped: list[dict]) -> dict:
    """What ``plan --json`` prints: the plan's path, each fruit's outcome and the summary."""
    keys = ("id", "status", "reason", "order", "planning_time_s", "motion_time_s")
    return {
        "plan": str(out),
        "fruits": [{k: f[k] for k in keys} for f in doc["fruits"]],
        "summary": doc["summary"],
        **({"dropped_detections": dropped} if dropped else {}),
    }


def plan_table(doc: dict) -> str:
    """The per-fruit table and the summary lines of a plan document.

    Detections that ``locate`` dropped (``dropped_detections``, with ``--detections``) follow,
    one line each with the reason, so every input appears once in the output.
    """
    rows = [
        [
            f["id"],
            f["kind"],
            f["status"],
            "-" if f["order"] is None else f["order"],  # as in the JSON: 0 is picked first
            f"{1000 * f['planning_time_s']:.0f}",
            f"{f['motion_time_s']:.2f}" if f["segments"] else "-",
            f["reason"],
        ]
        for f in doc["fruits"]
    ]
    s = doc["summary"]
    lines = [
        format_table(["fruit", "kind", "status", "order", "plan ms", "arm s", "reason"], rows),
        "",
        f"planned {s['planned']} of {s['planned'] + s['not_planned']} fruits; "
        f"planning {s['planning_time_s']:.2f} s; arm time {s['motion_time_s']:.2f} s"
        + (
            f" ({s['motion_time_per_fruit_s']:.2f} s per planned fruit)"
            if s["motion_time_per_fruit_s"]
            else ""
        ),
    ]
    dropped = doc.get("dropped_detections") or []
    if dropped:
        n = len(dropped)
        lines.append(f"{n} detection{'s' * (n != 1)} dropped by locate (not planned):")
        for d in dropped:
            lines.append(f"  {d['id']} (detections[{d['index']}]): {d['reason']}")
    return "\n".join(lines)


def run_bench(args: argparse.Namespace) -> int:
    from planning.picking.bench import BenchOptions, run_orchard_bench

    check_count("--scenes", args.scenes, MAX_BENCH_SCENES, "scenes")
    check_count("--trees", args.trees, MAX_BENCH_TREES, "trees")
    check_count("--fruits", args.fruits, MAX_FRUITS, "fruits")
    try:
        options = BenchOptions(
            arm=args.arm,
            scenes=args.scenes,
            seed=args.seed,
            trees=args.trees,
            fruits=args.fruits,
            drop_every=args.drop_every,
            canopy=args.canopy,
            kind=args.kind,
            form=args.form,
            gripper=args.gripper,
        )
        _check_canopy(options)
    except InvalidInput as error:
        raise _flag_error(error) from None
    out = Path(args.out)
    if out.is_dir() or args.out.endswith(("/", "\\")):
        out = out / "bench-orchard.json"
    check_output_path("--out", str(out))
    result = run_orchard_bench(options, png=str(out.with_suffix(".png")))
    from arm.benchmark import write_json

    write_json(out, result["json"])
    if args.json:
        print_json(result["json"])
    else:
        print(result["table"])
        print(f"wrote {out} and {result['json']['png']}")
    return 0


def _check_canopy(options) -> None:
    """The canopy, kind and form flags name a scene the generator makes (before any work)."""
    from planning.orchard import generate_orchard

    try:
        generate_orchard(0, canopy=options.canopy, kind=options.kind, form=options.form, fruits=0)
    except InvalidInput as error:
        raise error.renamed(error.field, "--" + error.field) from None

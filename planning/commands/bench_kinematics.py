"""``harvest-arm bench kinematics``: FK throughput and IK timing (the measurement is
:mod:`arm.kinematics_bench`)."""

from __future__ import annotations

import argparse

from arm.errors import InvalidInput
from planning.commands._common import add_json_flag, check_output_path, print_json


def register_bench(bench_subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench kinematics``."""
    p = bench_subparsers.add_parser(
        "kinematics",
        help="FK throughput (numba / numpy / Pinocchio), analytic and numeric IK timing",
    )
    p.add_argument("--arm", default="ur5", help="arm to measure (default ur5)")
    p.add_argument("--fk-samples", type=int, default=1_000_000, help="configurations per FK run")
    p.add_argument("--numeric-poses", type=int, default=1_000, help="poses for numeric IK")
    p.add_argument("--repeats", type=int, default=7, help="timed repeats per measurement")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    p.add_argument("--out", default="bench-kinematics.json", help="JSON output path")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from arm.benchmark import format_table, pin_to_one_core, write_json
    from arm.kinematics_bench import KinematicsBenchOptions, run_kinematics_bench, summary_rows
    from arm.model import load_arm

    for name in ("fk_samples", "numeric_poses", "repeats"):
        if getattr(args, name) < 1:
            raise InvalidInput(f"--{name.replace('_', '-')}", getattr(args, name), ">= 1")
    if args.seed < 0:
        raise InvalidInput("--seed", args.seed, "an integer >= 0")
    check_output_path("--out", args.out)
    core = pin_to_one_core()
    arm = load_arm(args.arm)
    if args.quick:
        options = KinematicsBenchOptions(
            fk_samples=20_000, loop_samples=2_000, ik_single=200, ik_batch=5_000,
            numeric_poses=50, repeats=3, seed=args.seed,
        )  # fmt: skip
    else:
        options = KinematicsBenchOptions(
            fk_samples=args.fk_samples, numeric_poses=args.numeric_poses,
            repeats=args.repeats, seed=args.seed,
        )  # fmt: skip
    result = run_kinematics_bench(arm, options)
    result["arm"] = arm.name
    result["core"] = core
    result["options"] = options.__dict__
    write_json(args.out, result)
    if args.json:
        print_json(result)
        return 0
    print(f"bench kinematics: {arm.name}, pinned to core {core}")
    headers = ["measurement", "wall median", "cpu median", "unit", "goal"]
    print(format_table(headers, summary_rows(result)))
    print(f"wrote {args.out}")
    return 0

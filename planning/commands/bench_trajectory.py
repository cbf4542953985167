"""``harvest-arm bench trajectory``: toppra retiming time, ruckig time per calculation and
motion durations (the measurement is :mod:`arm.trajectory.bench`)."""

from __future__ import annotations

import argparse
import os
import sys

from arm.errors import InvalidInput
from planning.commands._common import add_json_flag, check_output_path, print_json


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench trajectory``."""
    p = topics.add_parser(
        "trajectory",
        help="toppra retiming time vs grid/solver, ruckig us per calculation, motion durations",
        description="toppra retiming of 2, 8, 32 random waypoints (UR5e limits) at toppra's "
        "default settings and ours over grid sizes and in-interval checks; ruckig time per "
        "calculation; motion durations of every profile vs the time-optimal bound. One core, "
        "medians.",
    )
    p.add_argument("--repeats", type=int, default=7, help="timed repeats per case (median)")
    p.add_argument("--paths", type=int, default=5, help="random paths per waypoint count")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--core", type=int, default=None, help="CPU core to pin to (default: last)")
    p.add_argument("--out", default="bench_trajectory.json", help="JSON result file")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from arm.benchmark import pin_to_one_core, write_json
    from arm.trajectory.bench import BenchOptions, run_benchmark

    if args.repeats < 1 or args.paths < 1:
        raise InvalidInput("--repeats/--paths", [args.repeats, args.paths], "at least 1")
    check_output_path("--out", args.out)
    script = sys.argv[0] if sys.argv else ""
    if (
        os.environ.get("OPENBLAS_NUM_THREADS") != "1"
        and os.environ.get("HARVEST_BENCH_EXEC") != "1"
        and os.path.basename(script) == "harvest-arm"
        and os.access(script, os.X_OK)
    ):
        # BLAS reads its thread count when numpy loads (already done): re-run this command once
        # with single-threaded BLAS, or its worker threads fight the pinned core.
        env = dict(
            os.environ,
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
            HARVEST_BENCH_EXEC="1",
        )
        sys.stdout.flush()
        os.execve(script, sys.argv, env)
    core = pin_to_one_core(args.core)
    result = run_benchmark(BenchOptions(repeats=args.repeats, paths=args.paths, seed=args.seed))
    result["core"] = core
    if args.json:
        write_json(args.out, result)
        print_json(result)
        return 0

    out = sys.stdout
    _print_bench(out, result, args.paths, args.repeats, core)
    path = write_json(args.out, result)
    out.write(f"wrote {path}\n")
    return 0


def _fmt(value, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def _print_bench(out, result: dict, paths: int, repeats: int, core: int) -> None:
    """The bench's tables: toppra retiming, ruckig, and durations against the time bound."""
    from arm.benchmark import format_table

    rows = [
        [
            r["waypoints"],
            r["config"],
            r["grid"],
            r["checks"],
            _fmt(r["retime_ms"], ".2f"),
            _fmt(r["retime_cpu_ms"], ".2f"),
            _fmt(r["with_verify_cpu_ms"], ".2f"),
            _fmt(r["max_velocity_ratio"], ".5f"),
            _fmt(r["max_acceleration_ratio"], ".5f"),
            r["violations"],
            _fmt(r["duration_vs_bound"], ".4f"),
            _fmt(r["worst_duration_vs_bound"], ".4f"),
        ]
        for r in result["toppra"]
    ]
    out.write(
        f"toppra retiming, UR5e limits, {paths} random paths per row, medians of "
        f"{repeats} repeats, core {core}; solvers available: "
        f"{', '.join(result['toppra_solvers_available'])}\n"
    )
    out.write(
        format_table(
            [
                "wp",
                "config",
                "grid",
                "checks",
                "wall ms",
                "cpu ms",
                "cpu ms+verify",
                "max v ratio",
                "max a ratio",
                "violations",
                "T/bound",
                "worst T/bound",
            ],
            rows,
        )
        + "\n\n"
    )
    r = result["ruckig"]
    out.write(
        f"ruckig: {r['calculate_us']:.1f} us per calculation (cpu {r['calculate_cpu_us']:.1f} us; "
        f"{r['cases']} cases, half moving), "
        f"{r['online_update_us']:.1f} us per online update, "
        f"{r['verified_motion_ms']:.2f} ms per verified motion (convert + 1 kHz check)\n\n"
    )
    out.write(
        "motion durations on straight rest-to-rest moves / straight-line time-optimal bound\n"
    )
    out.write(
        format_table(
            ["profile", "median", "min", "max", "verified"],
            [
                [
                    d["profile"],
                    _fmt(d["median_vs_bound"]),
                    _fmt(d["min_vs_bound"]),
                    _fmt(d["max_vs_bound"]),
                    d["verified"],
                ]
                for d in result["durations"]
            ],
        )
        + "\n"
    )

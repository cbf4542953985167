"""``harvest-arm bench mbm``: the MotionBenchMaker UR5 problems, planned and re-checked."""

from __future__ import annotations

import argparse
import sys

from planning.commands._common import add_json_flag, print_json


def register_bench(bench_subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench mbm``."""
    p = bench_subparsers.add_parser(
        "mbm",
        help="MotionBenchMaker UR5: success, planning time, paths re-checked against the meshes",
        description="Plans every MotionBenchMaker UR5 problem (whole joint-space problems) with "
        "plan_motion, pinned to one core. A problem is valid when its start and goal are "
        "collision-free under the URDF meshes (coal, SRDF pairs disabled); every returned path "
        "is re-checked densely with coal, independently of the planner's checker.",
    )
    p.add_argument("--problems", default=None, help="problem folder or problems.tar.bz2")
    p.add_argument("--families", nargs="+", default=None, help="families to run (default all)")
    p.add_argument("--limit", type=int, default=None, help="first N problems of each family")
    p.add_argument("--timeout", type=float, default=1.0, help="planning time limit per problem [s]")
    p.add_argument(
        "--planner", default="spheres", help="spheres | rrtconnect | bitstar | prm | kpiece"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--recheck-step", type=float, default=0.002, help="dense re-check step [rad] (max joint)"
    )
    p.add_argument("--out", default="bench-mbm.json", help="JSON output path")
    p.add_argument("--progress", action="store_true", help="one line per problem on stderr")
    p.add_argument(
        "--paths", action="store_true", help="keep each returned path's waypoints in the JSON"
    )
    p.add_argument(
        "--compare-paths",
        default=None,
        metavar="JSON",
        help="a bench mbm --paths JSON: count the problems whose path is the same, waypoint "
        "for waypoint (same code, same seed: all of them)",
    )
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from pathlib import Path

    from arm.benchmark import pin_to_one_core, write_json
    from arm.errors import InvalidInput
    from arm.model import load_arm
    from planning.mbm import (
        DEFAULT_DIR,
        list_problems,
        problems_root,
        run_problem,
        same_paths,
        summarize,
    )
    from planning.motion import PLANNERS, PlannerOptions

    if args.limit is not None and args.limit < 1:
        raise InvalidInput("--limit", args.limit, "a positive number of problems")
    if not args.timeout > 0:
        raise InvalidInput("--timeout", args.timeout, "a positive time [s]")
    if args.planner not in PLANNERS:
        raise InvalidInput("--planner", args.planner, "one of " + ", ".join(PLANNERS))
    reference = None if args.compare_paths is None else _reference(args.compare_paths)
    core = pin_to_one_core()
    root = problems_root(args.problems)
    robot_dir = DEFAULT_DIR if args.problems is None else Path(args.problems)
    urdf = next(
        (d / "ur5.urdf" for d in (robot_dir, root, root.parent) if (d / "ur5.urdf").exists()),
        DEFAULT_DIR / "ur5.urdf",
    )
    arm = load_arm(urdf)
    srdf = urdf.with_suffix(".srdf")
    problems = list_problems(root, args.families, args.limit)
    options = PlannerOptions(planner=args.planner, timeout=args.timeout, seed=args.seed)
    rates = _rates(arm, problems)
    records = []
    for k, problem in enumerate(problems):
        rec = run_problem(arm, problem, options, args.recheck_step, srdf)
        records.append(rec)
        if args.progress:
            sys.stderr.write(
                f"[{k + 1}/{len(problems)}] {problem.family} {problem.index}: "
                f"{'invalid' if not rec['valid'] else rec['status']} "
                f"{1e3 * rec.get('time_s', 0):.1f} ms"
                f"{' IN COLLISION' if rec.get('recheck_hit') else ''}\n"
            )
    rows = summarize(records, args.timeout)
    compared = None
    if reference is not None:
        same, differ = same_paths(records, reference)
        compared = {"file": str(args.compare_paths), "same": same, "different": differ}
    if not args.paths:
        for rec in records:
            rec.pop("path", None)
    payload = {
        "benchmark": "mbm-ur5",
        "core": core,
        "options": {
            "planner": args.planner,
            "timeout": args.timeout,
            "seed": args.seed,
            "recheck_step": args.recheck_step,
        },
        "rates": rates,
        "compared_paths": compared,
        "summary": rows,
        "problems": records,
    }
    write_json(args.out, payload)
    if args.json:
        print_json(payload)
    else:
        _print_table(payload, args.out)
    return 0


def _print_table(payload: dict, out: str) -> None:
    """The rate header, the per-family table and the path comparison, as text."""
    from arm.benchmark import format_table

    rates, rows, compared = payload["rates"], payload["summary"], payload["compared_paths"]
    print(
        f"cover screen, one core: {rates['state_checks_per_s']:,.0f} state checks/s "
        f"({rates['free_states_pct']:.0f}% of random states free), "
        f"{rates['edge_checks_per_s']:,.0f} edge checks/s (0.5 rad from free states, "
        f"{rates['free_edges_pct']:.0f}% free; first scene of each family)"
    )
    print(format_table(list(rows[0]), [list(r.values()) for r in rows]))
    print(f"(times: solve + simplify + certify of solved problems; wrote {out})")
    if compared is not None:
        print(
            f"paths as in {compared['file']}: {compared['same']} same, "
            f"{len(compared['different'])} different {compared['different'][:10]}"
        )


def _rates(arm, problems) -> dict:
    """The cover screen's check rates on the first problem's scene of each family."""
    from planning.collision import CollisionChecker
    from planning.mbm_rates import check_rates
    from planning.moveit_import import load_moveit_scene

    firsts = {}
    for problem in problems:
        firsts.setdefault(problem.family, problem)
    checkers = [CollisionChecker(arm, load_moveit_scene(p.scene)) for p in firsts.values()]
    return check_rates(checkers)


def _reference(path: str) -> list[dict]:
    """The problem records of a ``bench mbm --paths`` JSON (checked before any planning)."""
    from arm.errors import FileFormatError
    from arm.io.read import load_json

    doc = load_json(path, "--compare-paths", expected="a bench mbm JSON", limit=1 << 29)
    problems = doc.get("problems") if isinstance(doc, dict) else None
    if not isinstance(problems, list) or not all(
        isinstance(r, dict) and "family" in r and "index" in r for r in problems
    ):
        raise FileFormatError(str(path), "no problem records", "a bench mbm JSON")
    if not any("path" in r for r in problems):
        raise FileFormatError(str(path), "no paths", "a bench mbm JSON written with --paths")
    return problems

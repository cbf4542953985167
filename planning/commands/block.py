"""``harvest-arm block``: an orchard block's harvest simulation (``bench block`` is
:mod:`planning.commands.bench_block`)."""

from __future__ import annotations

import argparse

from arm.errors import InvalidInput
from planning.commands._common import add_json_flag, check_output_path, print_json


def _engine_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler (tcp://HOST:8786); default a local cluster",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``block``."""
    p = subparsers.add_parser(
        "block",
        help="simulate harvesting an orchard block (rows of trees), stops run in parallel",
        description="Lays out the platform stops along every row (as demo chooses them), then "
        "plans each stop (views, simulated detections, localisation, picking plan) as one task "
        "on Dask distributed: a local cluster of one worker per core, an existing cluster "
        "(--scheduler), or this process (--workers 1). Writes the journal stops.jsonl as stops "
        "finish (--resume continues it), block.json, report.md, report.html and misses.png.",
    )
    p.add_argument(
        "block",
        nargs="?",
        default=None,
        help="block YAML, or a folder of scene files (one per row); default a 2 x 10 apple block",
    )
    p.add_argument("--out", default="harvest-block", help="output folder (default ./harvest-block)")
    p.add_argument(
        "--workers", type=int, default=None, help="local workers (default one per core; 1: no Dask)"
    )
    _engine_flags(p)
    p.add_argument(
        "--execute-every",
        type=int,
        default=0,
        help="run every N-th stop's plan on the simulated arm (default 0: none)",
    )
    p.add_argument("--resume", action="store_true", help="keep the stops --out already finished")
    p.add_argument("--no-plots", action="store_true", help="write no PNG")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_json_flag(p)
    p.set_defaults(run=run_block_command)


def _spec(path: str | None):
    from planning.block.spec import BlockSpec, load_block

    return BlockSpec() if path is None else load_block(path)


def run_block_command(args: argparse.Namespace) -> int:
    from planning.block.run import run_block

    spec = _spec(args.block)
    if args.workers is not None and args.workers < 1:
        raise InvalidInput("--workers", args.workers, "an integer >= 1")
    check_output_path("--out", args.out, folder=True)
    doc = run_block(
        spec,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        execute_every=args.execute_every,
        resume=args.resume,
        progress=not (args.json or args.no_progress),
        plots=not args.no_plots,
    )
    figures = {k: v for k, v in doc["figures"].items() if k != "fruits_detail"}
    if args.json:
        print_json({"out": args.out, "engine": doc["engine"], **figures, "files": doc["files"]})
    else:
        print(_text(doc, args.out))
    return 1 if figures["stops_failed"] else 0


def _text(doc: dict, out: str) -> str:
    f, e = doc["figures"], doc["engine"]
    tp = f["throughput_fruit_per_h"]
    lines = [
        f"{f['stops']} stops ({f['stops_done']} planned, {len(f['stops_failed'])} failed, "
        f"{len(f['stops_retried'])} retried) on {e['workers']} worker(s) ({e['engine']}) "
        f"in {e['wall_s']:.0f} s",
        f"fruits {f['fruits']}, reachable {f['reachable']}, planned {f['planned']}, "
        f"picked {f['picked_at_executed_stops']} of {f['planned_at_executed_stops']} planned "
        f"at {f['executed_stops']} executed stops",
    ]
    if f["arm_time_per_fruit_s"] is not None:
        lines.append(
            f"per planned fruit: arm {f['arm_time_per_fruit_s']:.2f} s, platform "
            f"{f['platform_time_per_fruit_s']:.2f} s, planning {f['planning_time_per_fruit_s']:.2f}"
            f" s; throughput {tp['sequential']:.0f} fruit/h (planning not overlapped), "
            f"{tp['overlapped']:.0f} fruit/h (overlapped)"
        )
    for s in f["stops_failed"]:
        lines.append(f"  failed {s['stop']}: {s['reason']}")
    lines.append(f"wrote {out}/ ({', '.join(['stops.jsonl', *doc['files']])})")
    return "\n".join(lines)


def fruit_results(doc: dict) -> list[tuple]:
    """The per-fruit results two runs of one block must share (no timing figures)."""
    keys = ("row", "fruit", "stop", "target", "outcome", "reason", "arm_time_s")
    return [tuple(f.get(k) for k in keys) for f in doc["figures"]["fruits_detail"]]

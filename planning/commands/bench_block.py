"""``harvest-arm bench block``: one block planned in this process and on N Dask workers; wall
times, parallel efficiency and whether the per-fruit results are identical."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from arm.errors import InvalidInput
from planning.commands._common import add_json_flag, check_output_path, print_json
from planning.commands.block import _engine_flags, _spec, fruit_results


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench block``."""
    p = topics.add_parser(
        "block",
        help="wall time of one block with 1 and 2 workers, parallel efficiency, same results",
        description="Plans the same block in this process (1 worker, no Dask) and on a local "
        "Dask cluster of N workers (or on --scheduler's cluster); prints the wall time of each "
        "(cluster start and warm-up included), the parallel efficiency wall_1 / (N wall_N) "
        "and whether the per-fruit results are identical. Not pinned to one core: it needs N.",
    )
    p.add_argument("block", nargs="?", default=None, help="block YAML (default 2 x 10 apple)")
    p.add_argument("--workers", type=int, default=2, help="workers of the parallel run (2)")
    _engine_flags(p)
    p.add_argument("--out", default="bench-block.json", help="result JSON")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def _differing(one: dict, par: dict, label: str) -> list[dict]:
    """The fruits whose results differ, each with whether a planner query for it ran into
    its wall-clock safety cap in either run (the only way a result can depend on the load)."""
    out = []
    details = zip(one["figures"]["fruits_detail"], par["figures"]["fruits_detail"], strict=True)
    for a, b, (fa, fb) in zip(fruit_results(one), fruit_results(par), details, strict=True):
        if a != b:
            capped = bool(fa.get("time_capped")) or bool(fb.get("time_capped"))
            out.append({"in_process": a, label: b, "time_capped": capped})
    return out


def _cpu_bound(one: dict, par: dict) -> dict:
    """What the runs would take on free cores: the CPU time of every stop in one process, and
    the parallel run's busiest worker's (its stops' CPU times summed); a model, not a wall
    clock, for a shared machine where the second core is rarely free."""
    busy: dict[str, float] = {}
    for s in par["stops"]:
        if s["status"] == "done":
            busy[s["worker"]] = busy.get(s["worker"], 0.0) + s["cpu_s"]
    total = sum(s.get("cpu_s", 0.0) for s in one["stops"])
    makespan = max(busy.values()) if busy else None
    return {
        "cpu_s_1": total,
        "busiest_worker_cpu_s": makespan,
        "ratio": makespan / total if makespan and total else None,
    }


def run_bench(args: argparse.Namespace) -> int:
    import json

    from planning.block.engine import default_workers
    from planning.block.run import run_block
    from planning.commands._common import to_jsonable

    spec = _spec(args.block)
    if args.workers < 2 and args.scheduler is None:
        raise InvalidInput("--workers", args.workers, "an integer >= 2 (the parallel run)")
    check_output_path("--out", args.out)
    runs = {}
    with tempfile.TemporaryDirectory(prefix="bench-block-") as tmp:
        for label, workers, scheduler in (("1", 1, None), ("N", args.workers, args.scheduler)):
            quiet = args.json
            if not quiet:
                where = "in this process" if label == "1" else (scheduler or "a local cluster")
                sys.stderr.write(f"block on {workers} worker(s), {where}...\n")
            doc = run_block(
                spec,
                Path(tmp) / label,
                workers=workers,
                scheduler=scheduler,
                progress=not quiet,
                plots=False,
            )
            key = "1" if label == "1" else str(doc["engine"]["workers"])
            runs[key if key not in runs else f"{key}-cluster"] = doc
    n = next(k for k in runs if k != "1")
    par_doc = runs[n]
    wall = {k: v["engine"]["wall_s"] for k, v in runs.items()}
    result = {
        "wall_s": wall,
        "ratio": wall[n] / wall["1"],
        "efficiency": wall["1"] / (par_doc["engine"]["workers"] * wall[n]),
        "identical": fruit_results(runs["1"]) == fruit_results(par_doc),
        "differing_fruits": _differing(runs["1"], par_doc, n),
        "stops": runs["1"]["figures"]["stops"],
        "fruits": runs["1"]["figures"]["fruits"],
        "planned": {k: v["figures"]["planned"] for k, v in runs.items()},
        "startup_s": {k: v["engine"]["startup_s"] for k, v in runs.items()},
        "engine": {k: v["engine"]["engine"] for k, v in runs.items()},
        "cores": default_workers(),
        "cpu_bound": _cpu_bound(runs["1"], par_doc),
    }
    Path(args.out).write_text(json.dumps(to_jsonable(result), indent=1) + "\n")
    if args.json:
        print_json(result)
    else:
        print(
            f"block: {result['stops']} stops, {result['fruits']} fruits\n"
            f"  1 worker (in-process): {wall['1']:.1f} s\n"
            f"  {n} workers ({result['engine'][n]}): {wall[n]:.1f} s "
            f"(startup {result['startup_s'][n]:.1f} s)\n"
            f"  ratio {result['ratio']:.2f}, parallel efficiency {result['efficiency']:.2f}, "
            f"per-fruit results identical: {result['identical']} "
            f"({len(result['differing_fruits'])} fruits differ, "
            f"{sum(d['time_capped'] for d in result['differing_fruits'])} of them time-capped)"
            f"\nwrote {args.out}"
        )
    return 0

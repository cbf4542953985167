"""``harvest-arm bench view``: the viewer's load time and frame rate in headless Chromium
(the measurement is :mod:`planning.view.bench`)."""

from __future__ import annotations

import argparse

from planning.commands._common import check_output_path


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench view``."""
    p = topics.add_parser(
        "view",
        help="viewer load time and frame rate in headless Chromium (500 obstacles, 72 fruits)",
        description="A 3-tree orchard (502 obstacles with --leaves 158, 72 fruits) and its "
        "plan, served and exported, loaded and played in headless Chromium (needs chromium on "
        "PATH and playwright: pip install -e '.[test]'). Prints medians; writes JSON.",
    )
    p.add_argument("--work", default="bench_view", help="folder for the scene, plan and HTML")
    p.add_argument("--seed", type=int, default=0, help="orchard seed")
    p.add_argument("--fruits", type=int, default=72, help="fruits (default 72)")
    p.add_argument("--leaves", type=int, default=158, help="leaves per tree (default 158)")
    p.add_argument("--repeats", type=int, default=3, help="repeats (medians reported)")
    p.add_argument("--seconds", type=float, default=5.0, help="seconds of play measured")
    p.add_argument("--viewport", default="1280x720", help="browser viewport WxH (default 1280x720)")
    p.add_argument("--out", default="bench_view.json", help="JSON result file")
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from pathlib import Path

    from arm.benchmark import format_table, write_json
    from arm.errors import InvalidInput
    from planning.view.bench import run_view_bench

    check_output_path("--out", args.out)
    try:
        width, height = (int(v) for v in args.viewport.lower().split("x"))
    except ValueError:
        raise InvalidInput("--viewport", args.viewport, "WIDTHxHEIGHT, e.g. 1280x720") from None
    if args.seed < 0 or args.fruits < 1 or args.leaves < 0 or min(width, height) < 100:
        raise InvalidInput(
            "--seed/--fruits/--leaves/--viewport",
            (args.seed, args.fruits, args.leaves, args.viewport),
            "seed >= 0, fruits >= 1, leaves >= 0, a viewport of at least 100x100",
        )
    result = run_view_bench(
        work=Path(args.work),
        seed=args.seed,
        fruits=args.fruits,
        leaves=args.leaves,
        repeats=args.repeats,
        seconds=args.seconds,
        viewport=(width, height),
    )
    m, s = result["medians"], result["scene"]
    load = ", ".join(f"{v:.1f}" for v in result["load_average"])
    print(
        f"scene: {s['obstacles']} obstacles, {s['fruits']} fruits; plan: {s['plan_fruits']} "
        f"fruits, {s['planned']} planned; viewport {result['viewport']}, medians of "
        f"{result['repeats']} (SwiftShader: software WebGL; load average {load})"
    )
    rows = [
        ["served", m["build_s"], m["load_s"], m["fps_forced"], m["cpu_ms_forced"],
         m["fps_drawn"], m["fps_moving"], m["longest_frame_ms"]],
        ["exported file", m["export_s"], m["file_load_s"], m["file_fps_forced"],
         m["file_cpu_ms_forced"], m["file_fps_drawn"], m["file_fps_moving"],
         m["file_longest_frame_ms"]],
        ["empty viewer page", "", m["empty_load_s"], m["empty_fps"], m["empty_cpu_ms"], "", "",
         ""],
        ["bare WebGL clear", "", "", m["bare_fps"], "", "", "", ""],
    ]  # fmt: skip
    heads = ["page", "build/export s", "load s", "forced fps", "CPU ms/frame", "play fps",
             "moving fps", "longest frame ms"]  # fmt: skip
    print(format_table(heads, rows))
    print(
        "shader programs compiled while playing: "
        f"{m['programs_compiled_playing']:g} served, {m['file_programs_compiled_playing']:g} file"
    )
    print(
        "goals: load <= 3 s, play >= 30 fps (forced: frames drawn back to back with nothing "
        "moving, and the browser's CPU time per frame; bare WebGL is capped at 60 Hz); "
        f"export {result['export_mb']:.1f} MB"
    )
    if result["console_errors"]:
        print(f"console errors: {result['console_errors'][:3]}")
    write_json(args.out, result)
    return 0

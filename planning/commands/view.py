"""``harvest-arm view``: the browser 3D viewer (and ``bench view``, its load and frame rate)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from planning.commands._common import add_json_flag, check_output_path, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``view``."""
    p = subparsers.add_parser(
        "view",
        help="3D viewer in the browser: scene, plan, execution log or workspace",
        description="Serve a 3D view (viser) of a scene with a plan on a timeline, an execution "
        "log's reference and measured TCP paths, or a workspace report's reachability voxels; "
        "or write it to a self-contained HTML file with --export.",
    )
    p.add_argument("--scene", help="scene YAML (arm base frame)")
    p.add_argument("--plan", help="plan JSON from harvest-arm plan (or a trajectory JSON)")
    p.add_argument("--arm", help="arm name, spec or URDF (default: the plan's arm, else ur5e)")
    p.add_argument("--execution", metavar="CSV", help="execution log from execute --log")
    p.add_argument("--workspace", metavar="JSON", help="workspace.json from harvest-arm workspace")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; next free if taken)")
    p.add_argument("--export", metavar="HTML", help="write a self-contained HTML file and exit")
    p.add_argument(
        "--rate", type=float, default=30.0, help="arm poses per second in --export (default 30)"
    )
    add_json_flag(p)
    p.set_defaults(run=run_view)


def run_view(args: argparse.Namespace) -> int:
    from arm.errors import InvalidInput
    from planning.view.api import export_html, load_inputs, serve

    if args.export:
        check_output_path("--export", args.export)
        if not args.rate > 0:
            raise InvalidInput("--rate", args.rate, "a rate > 0 [Hz]")
    if not 0 <= args.port <= 65535:
        raise InvalidInput("--port", args.port, "a port in [0, 65535]")
    inputs = load_inputs(
        args.scene,
        plan=args.plan,
        arm=args.arm,
        execution=args.execution,
        workspace=args.workspace,
    )
    if args.export:
        path = export_html(args.export, inputs=inputs, rate=args.rate)
        size = path.stat().st_size / 1e6
        if args.json:
            print_json({"export": str(path), "bytes": path.stat().st_size})
        else:
            sys.stdout.write(f"wrote {path} ({size:.1f} MB): open it in a browser, no Python\n")
        return 0
    try:
        viewer = serve(inputs, args.host, args.port)
    except OSError as error:
        raise InvalidInput("--host", args.host, f"an address to serve on ({error})") from None
    url = viewer.url
    if args.json:
        print_json({"url": url, "duration_s": viewer.duration})
    else:
        sys.stdout.write(f"viewer: {url} (Ctrl-C stops)\n")
    sys.stdout.flush()
    # A process started in the background by a non-interactive shell inherits SIGINT ignored,
    # and Python then raises no KeyboardInterrupt: this command promises that Ctrl-C stops it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        sys.stdout.write("stopped\n")
    finally:
        viewer.close()
    return 0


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
        "goals: load <= 3 s, play >= 30 fps (forced: frames drawn back to back with nothing "
        "moving, and the browser's CPU time per frame; bare WebGL is capped at 60 Hz); "
        f"export {result['export_mb']:.1f} MB"
    )
    if result["console_errors"]:
        print(f"console errors: {result['console_errors'][:3]}")
    write_json(args.out, result)
    return 0

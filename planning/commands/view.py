"""``harvest-arm view``: the browser 3D viewer (``bench view``, its load time and frame rate, is
:mod:`planning.commands.bench_view`)."""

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

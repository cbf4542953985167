"""``harvest-arm sim-ur``: run the loopback UR controller simulator until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from planning.commands._common import check_joint_limits, parse_joint_vector


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sim-ur`` subcommand."""
    parser = subparsers.add_parser(
        "sim-ur",
        help="run the loopback UR controller simulator (dashboard, RTDE, script ports)",
        description=(
            "Serve a simulated UR controller on a loopback address (ports 29999, 30004, 30003) "
            "for the real ur_rtde client, until Ctrl-C or SIGTERM."
        ),
    )
    parser.add_argument("--host", default="127.0.0.1", help="loopback address (127.x.y.z)")
    parser.add_argument(
        "--version", default="5.11.0.0", help="PolyScope version; major 5 = e-Series (500 Hz)"
    )
    parser.add_argument("--arm", default="ur5e", help="arm model name or spec/URDF path")
    parser.add_argument("--q0", help="initial joint positions, six numbers (rad unless --deg)")
    parser.add_argument("--deg", action="store_true", help="--q0 is in degrees")
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=None,
        metavar="N",
        help="run the simulator's threads SCHED_FIFO at priority N, as a UR controller runs "
        "its own cycle (default 20; without the privilege: one warning, normal scheduling; "
        "0: normal)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted; returns the exit code."""
    from arm.loopback import check_loopback

    args.host = check_loopback(args.host)  # before the controller's imports: a refusal is quick
    from arm.controller.ursim import SimOptions, SimServer
    from arm.errors import InvalidInput
    from arm.model import load_arm

    if args.realtime_priority is None:
        args.realtime_priority = SimOptions().realtime_priority
    if not 0 <= args.realtime_priority <= 99:
        raise InvalidInput(
            "--realtime-priority", args.realtime_priority, "1..99, or 0 for normal scheduling"
        )
    q0 = None
    if args.q0 is not None:
        arm = load_arm(args.arm)
        q = parse_joint_vector("--q0", args.q0, arm.dof, args.deg)
        q0 = tuple(check_joint_limits("--q0", q, arm.limits.lower, arm.limits.upper, args.deg))
    options = SimOptions(
        version=args.version, arm=args.arm, q0=q0, realtime_priority=args.realtime_priority
    )
    server = SimServer(args.host, options)
    done = threading.Event()

    def _finish(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
        done.set()

    previous = {s: signal.signal(s, _finish) for s in (signal.SIGINT, signal.SIGTERM)}
    server.start()
    try:
        sys.stdout.write(
            f"sim-ur: UR controller simulator (PolyScope {args.version}, {args.arm}) on "
            f"{args.host}: dashboard 29999, RTDE 30004, script 30003; Ctrl-C stops it\n"
        )
        sys.stdout.flush()
        while not done.wait(0.5):
            pass
    finally:
        server.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    sys.stdout.write("sim-ur: stopped\n")
    return 0

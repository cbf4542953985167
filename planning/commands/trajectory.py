"""``trajectory``: a verified joint trajectory from the command line (``bench trajectory`` is
:mod:`planning.commands.bench_trajectory`)."""

from __future__ import annotations

import argparse
import logging
import math
import re
import sys
from pathlib import Path

import numpy as np

from arm.errors import InvalidInput, NoSolution
from arm.io.sizes import (
    MAX_TRAJECTORY_DURATION,
    MAX_TRAJECTORY_RATE,
    MAX_TRAJECTORY_SAMPLES,
    MAX_VIA_POINTS,
    check_count,
)
from planning.commands._common import (
    add_json_flag,
    check_joint_limits,
    check_output_paths,
    parse_joint_vector,
    print_json,
)

log = logging.getLogger(__name__)

PROFILES = ("cubic", "quintic", "lspb", "toppra", "ruckig")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``trajectory`` subcommand."""
    p = subparsers.add_parser(
        "trajectory",
        help="joint trajectory from --from to --to (via --via) with a profile, verified",
        description="Builds a rest-to-rest joint trajectory, checks it against the arm's limits "
        "(velocity, acceleration, position; jerk for ruckig) at 1 kHz and writes it as the "
        "trajectory JSON ({t, q, qd, qdd}) or CSV. A trajectory that fails the check is not "
        "written (exit 1, the reasons on stderr).",
    )
    # Let joint vectors start with a minus sign (--from -1.2,0,...): argparse takes only plain
    # negative numbers for values, so widen its test to comma-separated ones.
    p._negative_number_matcher = re.compile(r"^-\.?\d[\d.,eE+-]*$")
    p.add_argument("arm", help="shipped name, spec YAML or URDF")
    p.add_argument(
        "--from",
        dest="q_from",
        required=True,
        metavar="Q",
        help="start 'q1,...,q6' [rad, deg with --deg]",
    )
    p.add_argument(
        "--to",
        dest="q_to",
        required=True,
        metavar="Q",
        help="goal 'q1,...,q6' [rad, deg with --deg]",
    )
    p.add_argument(
        "--via",
        action="append",
        default=[],
        metavar="Q",
        help=f"via point 'q1,...,q6' (repeatable, in order; at most {MAX_VIA_POINTS:,})",
    )
    p.add_argument("--profile", required=True, choices=PROFILES, help="interpolation profile")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="total duration [s] (default: the fastest the limits allow; at most "
        f"{MAX_TRAJECTORY_DURATION:g} s)",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="write samples at this rate (default: the pieces' breaks, lossless; at most "
        f"{MAX_TRAJECTORY_RATE:g} Hz and {MAX_TRAJECTORY_SAMPLES:,} samples, rate x duration)",
    )
    p.add_argument("--deg", action="store_true", help="joint values are in degrees")
    p.add_argument("--out", required=True, help="output file, .json or .csv (.yaml for ros)")
    p.add_argument(
        "--format",
        choices=("auto", "ros"),
        default="auto",
        help="auto: by --out's suffix (trajectory JSON or CSV); ros: a ROS "
        "trajectory_msgs/JointTrajectory YAML with the arm's joint names",
    )
    p.add_argument("--plot", default=None, metavar="PNG", help="also write a PNG plot")
    add_json_flag(p)
    p.set_defaults(run=run_trajectory)


def run_trajectory(args: argparse.Namespace) -> int:
    from arm.model import load_arm
    from arm.trajectory import plan_profile, plot_trajectory
    from arm.trajectory.io import SUFFIXES

    out = Path(args.out)
    if args.format == "ros" and out.suffix.lower() not in (".yaml", ".yml"):
        raise InvalidInput("--out", args.out, "a .yaml file name with --format ros")
    if args.format != "ros" and out.suffix.lower() not in SUFFIXES:
        raise InvalidInput("--out", args.out, "a .json or .csv file name")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise InvalidInput("--plot", args.plot, "a .png file name")
    check_output_paths([("--out", args.out), ("--plot", args.plot)], inputs=[("arm", args.arm)])
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise InvalidInput("--rate", args.rate, "a positive rate [Hz]")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InvalidInput("--duration", args.duration, "a positive duration [s]")
    if args.rate is not None and args.rate > MAX_TRAJECTORY_RATE:
        raise InvalidInput("--rate", args.rate, f"a rate of at most {MAX_TRAJECTORY_RATE:g} Hz")
    if args.duration is not None:
        if args.duration > MAX_TRAJECTORY_DURATION:
            expected = f"a duration of at most {MAX_TRAJECTORY_DURATION:g} s"
            raise InvalidInput("--duration", args.duration, expected)
        _check_samples(args.rate, args.duration)
    check_count("--via", len(args.via), MAX_VIA_POINTS, "via points")
    arm = load_arm(args.arm)
    limits = arm.limits
    points = [parse_joint_vector("--from", args.q_from, arm.dof, args.deg)]
    points += [parse_joint_vector("--via", v, arm.dof, args.deg) for v in args.via]
    points.append(parse_joint_vector("--to", args.q_to, arm.dof, args.deg))
    flags = ["--from"] + ["--via"] * len(args.via) + ["--to"]
    for flag, q in zip(flags, points, strict=True):
        check_joint_limits(flag, q, limits.lower, limits.upper, args.deg)
    result = plan_profile(args.profile, np.array(points), limits, duration=args.duration)
    if result.trajectory is None or not result.ok:
        raise NoSolution(f"{args.profile} trajectory rejected: {result.reason}")
    traj = result.trajectory
    _check_samples(args.rate, traj.duration)
    if args.format == "ros":
        from arm.trajectory.ros import joint_trajectory_msg, write_ros_yaml

        msg = joint_trajectory_msg(traj.to_dict(rate_hz=args.rate), arm.joint_names)
        write_ros_yaml(out, [(f"{arm.name} {args.profile} trajectory", msg)])
    else:
        traj.save(out, rate_hz=args.rate)
    if args.plot:
        plot_trajectory(
            traj,
            args.plot,
            limits=limits,
            title=f"{arm.name}: {args.profile}, {traj.duration:.3f} s",
        )
    report = result.report
    if args.json:
        print_json(
            {
                "arm": arm.name,
                "profile": args.profile,
                "waypoints": len(points),
                "duration_s": traj.duration,
                "out": str(out),
                "plot": args.plot,
                "verification": report.summary(),
            }
        )
    else:
        jerk = "" if report.max_jerk_ratio is None else f", jerk {report.max_jerk_ratio:.4f}"
        sys.stdout.write(
            f"{args.profile}: {traj.duration:.4f} s through {len(points)} points -> {out}\n"
            f"peak / limit: velocity {report.max_velocity_ratio:.4f}, acceleration "
            f"{report.max_acceleration_ratio:.4f}{jerk}; verified at "
            f"{report.sample_rate_hz:g} Hz: ok\n"
        )
    return 0


def _check_samples(rate: float | None, duration: float) -> None:
    """Refuse a fixed-rate file of more than ``MAX_TRAJECTORY_SAMPLES`` samples."""
    if rate is not None and rate * duration > MAX_TRAJECTORY_SAMPLES:
        raise InvalidInput(
            "--rate",
            rate,
            f"at most {MAX_TRAJECTORY_SAMPLES:,} samples (rate x duration; {duration:g} s "
            f"here: a rate <= {MAX_TRAJECTORY_SAMPLES / duration:g} Hz)",
        )

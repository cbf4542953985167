"""``harvest-arm export``: a plan's segments (or a trajectory file) in the formats ROS uses.

``--format ros`` writes one ``trajectory_msgs/JointTrajectory`` per plan segment, in plan
order (each fruit's segments by pick order), as a multi-document YAML; each document follows a
``# fruit/segment`` comment line. Joint names are the arm's (the plan's ``arm`` or ``--arm``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from arm.errors import InvalidInput
from planning.commands._common import add_json_flag, check_output_path, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``export``."""
    p = subparsers.add_parser(
        "export",
        help="write a plan's segments or a trajectory as ROS JointTrajectory YAML",
        description="Reads a plan JSON (or a trajectory JSON/CSV) and writes every segment as a "
        "trajectory_msgs/JointTrajectory message (multi-document YAML) with the arm's joint "
        "names; times from each segment's start, joints in rad.",
    )
    p.add_argument("source", help="plan JSON, or a trajectory .json/.csv")
    p.add_argument("--format", choices=("ros",), default="ros", help="output format (ros)")
    p.add_argument("--out", required=True, help="output .yaml file")
    p.add_argument("--arm", default=None, help="arm for the joint names (default: the plan's)")
    add_json_flag(p)
    p.set_defaults(run=run_export)


def run_export(args: argparse.Namespace) -> int:
    from arm.controller.plan import load_plan
    from arm.model import load_arm
    from arm.trajectory.ros import joint_trajectory_msg, write_ros_yaml

    if Path(args.out).suffix.lower() not in (".yaml", ".yml"):
        raise InvalidInput("--out", args.out, "a .yaml file name")
    check_output_path("--out", args.out)
    plan = load_plan(args.source)
    arm = load_arm(args.arm or plan.arm or "ur5e")
    messages = []
    for segment in plan.segments:
        if segment.trajectory.dof != arm.dof:
            raise InvalidInput(
                f"{args.source}: segment {segment.name} q", segment.trajectory.dof,
                f"{arm.dof} joints, one per joint of {arm.name}",
            )  # fmt: skip
        title = f"{segment.fruit}/{segment.name}" if segment.fruit else segment.name
        msg = joint_trajectory_msg(segment.trajectory.to_dict(), arm.joint_names)
        messages.append((title, msg))
    write_ros_yaml(args.out, messages)
    if args.json:
        print_json({"out": args.out, "messages": [t for t, _ in messages]})
    else:
        print(f"wrote {args.out}: {len(messages)} JointTrajectory messages ({arm.name} joints)")
    return 0

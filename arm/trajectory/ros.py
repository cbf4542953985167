"""ROS ``trajectory_msgs/JointTrajectory`` messages as YAML (what ``ros2 topic pub`` and
``rosbag`` tools read): joint names from the arm, one point per sample with positions [rad],
velocities [rad/s], accelerations [rad/s^2] and ``time_from_start`` as ``{sec, nanosec}``.

Where the acceleration steps at a sample (toppra, LSPB) the point holds the value just after
it, as the trajectory JSON's ``qdd`` does.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from arm.errors import InvalidInput


def duration_msg(t: float) -> dict[str, int]:
    """``builtin_interfaces/Duration`` of ``t`` [s] >= 0, rounded to the nanosecond."""
    total = round(float(t) * 1e9)
    return {"sec": total // 1_000_000_000, "nanosec": total % 1_000_000_000}


def joint_trajectory_msg(
    data: dict[str, Any], joint_names: list[str], frame_id: str = ""
) -> dict[str, Any]:
    """A JointTrajectory mapping of a trajectory JSON layout ``{t, q, qd, qdd}``.

    Args:
        data: times [s] from 0 and joint samples (N, dof) as in :meth:`Trajectory.to_dict`.
        joint_names: one name per joint, in the order of ``q``'s columns.
        frame_id: the header's frame (empty: none, as joint trajectories usually have).
    """
    check_finite_times(data)
    dof = len(joint_names)
    for key in ("q", "qd", "qdd"):
        if any(len(row) != dof for row in data[key]):
            raise InvalidInput(f"trajectory.{key}", f"rows of {len(data[key][0])}", f"{dof}")
    points = [
        {
            "positions": [float(v) for v in q],
            "velocities": [float(v) for v in qd],
            "accelerations": [float(v) for v in qdd],
            "effort": [],
            "time_from_start": duration_msg(t),
        }
        for t, q, qd, qdd in zip(data["t"], data["q"], data["qd"], data["qdd"], strict=True)
    ]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id},
        "joint_names": list(joint_names),
        "points": points,
    }


def trajectory_from_msg(msg: dict[str, Any]) -> dict[str, list]:
    """The trajectory JSON layout ``{t, q, qd, qdd}`` of a JointTrajectory mapping."""
    points = msg["points"]
    return {
        "t": [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
              for p in points],  # fmt: skip
        "q": [list(p["positions"]) for p in points],
        "qd": [list(p["velocities"]) for p in points],
        "qdd": [list(p["accelerations"]) for p in points],
    }


def write_ros_yaml(path: str | Path, messages: list[tuple[str, dict[str, Any]]]) -> Path:
    """Write messages as a multi-document YAML, each after a ``# <title>`` comment line."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = []
    for title, msg in messages:
        body = yaml.safe_dump(msg, sort_keys=False, default_flow_style=None, width=10_000)
        parts.append(f"# {title}\n{body}")
    path.write_text("---\n".join(parts))
    return path


def check_finite_times(data: dict[str, Any]) -> None:
    """InvalidInput when a time is negative or not finite (a Duration cannot hold it)."""
    for t in data["t"]:
        if not (math.isfinite(t) and t >= 0):
            raise InvalidInput("trajectory.t", t, "finite times >= 0 [s]")

"""ROS formats: JointTrajectory YAML from `trajectory --format ros` and `export`."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM

from arm.trajectory.ros import duration_msg, trajectory_from_msg

MOVE = ["ur5e", "--from=0,-90,90,-90,-90,0", "--to=60,-60,30,-120,-90,45", "--deg"]


def run(*args, cwd=None):
    return subprocess.run([*HARVEST_ARM, *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)  # fmt: skip


def test_duration_splits_seconds_and_nanoseconds():
    assert duration_msg(0.0) == {"sec": 0, "nanosec": 0}
    assert duration_msg(1.5) == {"sec": 1, "nanosec": 500_000_000}
    assert duration_msg(2.000000001) == {"sec": 2, "nanosec": 1}


@pytest.mark.parametrize("profile", ["quintic", "toppra"])
def test_trajectory_ros_yaml_holds_the_json_samples(tmp_path, profile):
    as_json = run("trajectory", *MOVE, "--profile", profile, "--out", str(tmp_path / "m.json"))
    as_ros = run("trajectory", *MOVE, "--profile", profile, "--format", "ros",
                 "--out", str(tmp_path / "m.yaml"))  # fmt: skip
    assert as_json.returncode == 0 and as_ros.returncode == 0, as_json.stderr + as_ros.stderr
    reference = json.loads((tmp_path / "m.json").read_text())
    (msg,) = list(yaml.safe_load_all((tmp_path / "m.yaml").read_text()))
    assert msg["joint_names"] == [f"joint{j}" for j in range(1, 7)]
    back = trajectory_from_msg(msg)
    np.testing.assert_allclose(back["t"], reference["t"], atol=1e-9)
    for key in ("q", "qd", "qdd"):
        np.testing.assert_allclose(back[key], reference[key], rtol=0, atol=1e-12)


def test_ros_format_needs_a_yaml_name(tmp_path):
    done = run("trajectory", *MOVE, "--profile", "quintic", "--format", "ros",
               "--out", str(tmp_path / "m.json"))  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "--out" in done.stderr


def test_export_writes_one_message_per_plan_segment(tmp_path):
    seg = {"t": [0.0, 0.5, 1.0], "q": [[0.0] * 6, [0.1] * 6, [0.2] * 6],
           "qd": [[0.0] * 6, [0.2] * 6, [0.0] * 6], "qdd": [[0.0] * 6] * 3}  # fmt: skip
    plan = {
        "arm": "ur5e",
        "fruits": [
            {"id": "a", "status": "planned", "order": 1, "segments": [{"name": "s1", **seg}]},
            {"id": "b", "status": "planned", "order": 0,
             "segments": [{"name": "s2", **seg}, {"name": "s3", **seg}]},
            {"id": "c", "status": "unreachable", "order": None, "segments": []},
        ],
    }  # fmt: skip
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    done = run("export", "plan.json", "--out", "plan.yaml", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    text = (tmp_path / "plan.yaml").read_text()
    messages = list(yaml.safe_load_all(text))
    assert [line for line in text.splitlines() if line.startswith("# ")] == [
        "# b/s2", "# b/s3", "# a/s1"
    ]  # pick order
    for msg in messages:
        back = trajectory_from_msg(msg)
        np.testing.assert_allclose(back["q"], seg["q"], atol=0)
        np.testing.assert_allclose(back["t"], seg["t"], atol=1e-9)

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


CAMERA_INFO = """\
image_width: 640
image_height: 480
camera_name: color
camera_matrix:
  rows: 3
  cols: 3
  data: [605.0, 0.0, 318.0, 0.0, 604.0, 236.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [605.0, 0.0, 318.0, -36.3, 0.0, 604.0, 236.0, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_locate_camera_info_replaces_the_intrinsics(tmp_path):
    """Eye-to-hand at the identity: the kept point is the pinhole deprojection with the YAML's
    K (not the file's), and the stereo depth uses the baseline from P: b = -P[3] / fx."""
    (tmp_path / "info.yaml").write_text(CAMERA_INFO)
    depth_doc = {
        "camera": {"fx": 500.0, "fy": 500.0, "cx": 300.0, "cy": 200.0},
        "mount": {"type": "eye_to_hand", "X_BC": np.eye(4).tolist()},
        "detections": [{"id": "a", "class": "apple", "confidence": 0.9,
                        "bbox": [380, 260, 420, 300], "depth": 0.9}],
    }  # fmt: skip
    stereo_doc = {
        **depth_doc,
        "detections": [{"id": "s", "class": "apple", "confidence": 0.9,
                        "left": [380, 260, 420, 300], "right": [350, 260, 390, 300]}],
    }  # fmt: skip
    for name, doc in (("depth", depth_doc), ("stereo", stereo_doc)):
        (tmp_path / f"{name}.json").write_text(json.dumps(doc))
        done = run("locate", f"{name}.json", "--out", f"{name}-t.json", "--camera-info",
                   "info.yaml", cwd=tmp_path)  # fmt: skip
        assert done.returncode == 0, done.stderr
    (fruit,) = json.loads((tmp_path / "depth-t.json").read_text())["fruits"]
    z = 0.9
    expected = [z * (400 - 318.0) / 605.0, z * (280 - 236.0) / 604.0, z]
    np.testing.assert_allclose(fruit["center"], expected, atol=1e-9)
    (fruit,) = json.loads((tmp_path / "stereo-t.json").read_text())["fruits"]
    assert fruit["center"][2] == pytest.approx(605.0 * (36.3 / 605.0) / 30.0, abs=1e-9)


def test_camera_info_without_k_is_refused_in_one_line(tmp_path):
    (tmp_path / "info.yaml").write_text("image_width: 640\nimage_height: 480\n")
    (tmp_path / "d.json").write_text(json.dumps({"camera": {}, "detections": []}))
    done = run("locate", "d.json", "--out", "t.json", "--camera-info", "info.yaml", cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "camera_matrix" in done.stderr

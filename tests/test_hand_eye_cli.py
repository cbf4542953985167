"""End to end: ``harvest-arm locate``, ``calibrate`` and ``bench handeye`` in a subprocess."""

import json
import math
import re
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM

from hand_eye.frames import make_transform, rotation_from_rpy

X_TC = make_transform(rotation_from_rpy([0.0, 0.0, math.pi / 2]), [0.0, 0.05, 0.04])
Q = [0.2, -1.3, 1.6, -1.9, -1.57, 0.4]
CAMERA = {"fx": 615.3, "fy": 615.9, "cx": 322.1, "cy": 241.7, "width": 640, "height": 480}


def run(*args):
    return subprocess.run([*HARVEST_ARM, *args], capture_output=True, text=True, timeout=120)


def test_locate_prints_every_detection_and_writes_targets(tmp_path):
    detections = [
        {
            "id": "a",
            "class": "apple",
            "confidence": 0.92,
            "bbox": [300, 200, 340, 240],
            "depth": 0.8,
        },
        {
            "id": "b",
            "class": "apple",
            "confidence": 0.3,
            "bbox": [100, 100, 140, 140],
            "depth": 0.8,
        },
        {"id": "c", "class": "leaf", "confidence": 0.9, "bbox": [100, 100, 140, 140], "depth": 0.8},
        {"id": "d", "class": "apple", "confidence": 0.9, "bbox": [100, 100, 140, 140], "depth": -1},
        {"id": "e", "class": "apple", "confidence": 0.9, "bbox": [600, 100, 700, 140], "depth": 1},
    ]
    doc = {
        "camera": CAMERA,
        "mount": {"type": "eye_in_hand", "X_TC": X_TC.tolist(), "q": Q},
        "detections": detections,
    }
    path, out = tmp_path / "det.json", tmp_path / "targets.json"
    path.write_text(json.dumps(doc))
    proc = run(
        "locate",
        str(path),
        "--arm",
        "ur5e",
        "--out",
        str(out),
        "--min-confidence",
        "0.5",
        "--classes",
        "apple",
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines[:5]] == ["kept"] + ["dropped"] * 4
    assert "confidence 0.300 < 0.500" in lines[1] and "not selected" in lines[2]
    assert "<= 0" in lines[3] and "outside" in lines[4]
    targets = json.loads(out.read_text())
    (fruit,) = targets["fruits"]
    from arm.model import load_arm

    X_BC = load_arm("ur5e").fk(np.array(Q)) @ X_TC  # explicit composition
    p_C = np.array([0.8 * (320 - 322.1) / 615.3, 0.8 * (220 - 241.7) / 615.9, 0.8])
    np.testing.assert_allclose(fruit["center"], X_BC[:3, :3] @ p_C + X_BC[:3, 3], atol=1e-9)
    assert len(targets["detections"]) == 5
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(out), "--json")
    assert proc.returncode == 0 and json.loads(proc.stdout)["summary"]["kept"] == 3


def test_locate_bad_files_exit_2_with_one_line(tmp_path):
    doc = {
        "camera": CAMERA,
        "detections": [],
        "mount": {"type": "eye_in_hand", "X_TC": np.diag([1, 2, 1, 1]).tolist(), "q": Q},
    }
    path = tmp_path / "det.json"
    path.write_text(json.dumps(doc))
    proc = run("locate", str(path), "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 2 and proc.stderr.startswith("error: mount.X_TC:")
    assert len(proc.stderr.strip().splitlines()) == 1
    path.write_text("{not json")
    proc = run("locate", str(path), "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 2 and "valid JSON" in proc.stderr


def _samples(n=12, seed=0):
    from arm.model import load_arm

    arm = load_arm("ur5e")
    rng = np.random.default_rng(seed)
    X_BM = make_transform(rotation_from_rpy([math.pi, 0, 0.3]), [0.5, 0.1, 0.0])
    samples = []
    for _ in range(n):
        q = np.array(Q) + rng.uniform(-0.3, 0.3, 6)
        X_BT = arm.fk(q)
        X_CM = np.linalg.inv(X_BT @ X_TC) @ X_BM
        samples.append({"q": q.tolist(), "X_CM": X_CM.tolist()})
    return {"mount": "eye_in_hand", "samples": samples}


def test_calibrate_with_joint_vectors_and_arm(tmp_path):
    path, out = tmp_path / "samples.json", tmp_path / "cal.json"
    path.write_text(json.dumps(_samples()))
    proc = run("calibrate", str(path), "--arm", "ur5e", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    # noiseless samples; the verdict judges the pose spread under the stated noise model
    assert re.search(r"verdict (GOOD|FAIR)", proc.stdout) and "sample  rot [deg]" in proc.stdout
    result = json.loads(out.read_text())
    np.testing.assert_allclose(result["X_TC"], X_TC, atol=1e-8)
    assert len(result["residuals"]) == 12
    # the calibration feeds locate: its X_TC replaces a wrong one in the detections file
    doc = {
        "camera": CAMERA,
        "detections": [
            {
                "id": "a",
                "class": "apple",
                "confidence": 0.9,
                "bbox": [300, 200, 340, 240],
                "depth": 0.8,
            }
        ],
        "mount": {"type": "eye_in_hand", "X_TC": np.eye(4).tolist(), "q": Q},
    }
    det, targets = tmp_path / "det.json", tmp_path / "targets.json"
    det.write_text(json.dumps(doc))
    proc = run(
        "locate", str(det), "--arm", "ur5e", "--calibration", str(out), "--out", str(targets)
    )
    assert proc.returncode == 0, proc.stderr
    from arm.model import load_arm

    X_BC = load_arm("ur5e").fk(np.array(Q)) @ X_TC
    p_C = np.array([0.8 * (320 - 322.1) / 615.3, 0.8 * (220 - 241.7) / 615.9, 0.8])
    center = json.loads(targets.read_text())["fruits"][0]["center"]
    np.testing.assert_allclose(center, X_BC[:3, :3] @ p_C + X_BC[:3, 3], atol=1e-7)


def test_calibrate_degenerate_exits_1_and_writes_nothing(tmp_path):
    doc = _samples(4)
    from arm.model import load_arm

    arm = load_arm("ur5e")
    for s in doc["samples"]:  # keep only translations: same orientation everywhere
        X_BT = arm.fk(np.array(Q))
        X_BT[:3, 3] += np.random.default_rng(len(s["q"])).uniform(-0.1, 0.1, 3)
        s.pop("q")
        s["X_BT"] = X_BT.tolist()
    path, out = tmp_path / "samples.json", tmp_path / "cal.json"
    path.write_text(json.dumps(doc))
    proc = run("calibrate", str(path), "--out", str(out))
    assert proc.returncode == 1 and "degenerate" in proc.stderr and not out.exists()
    proc = run("calibrate", str(path), "--out", str(out), "--board-sigma", "x")
    assert proc.returncode == 2 and "--board-sigma" in proc.stderr


def test_bench_handeye_runs_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = run("bench", "handeye", "--trials", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(out.read_text())
    assert payload["results"][0]["method"].startswith("ours joint")
    assert payload["results"][0]["failures"] == 0
    for case in payload["degenerate_cases"].values():
        assert case["ours joint (AX=ZB, whitened LSQ)"] == "refused: degenerate"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--distance", "0.6,0.3"],
            "--distance: got '0.6,0.3', expected LO,HI [m] with 0 < LO < HI",
        ),
        (["--distance", "0,0.3"], "--distance: got '0,0.3', expected LO,HI [m] with 0 < LO < HI"),
    ],
)
def test_bench_handeye_refuses_an_empty_distance_range(tmp_path, args, message):
    # numpy's uniform(lo, hi) raised "high - low < 0" with a traceback
    proc = run("bench", "handeye", "--trials", "1", *args, "--out", str(tmp_path / "b.json"))
    assert proc.returncode == 2
    assert proc.stderr == f"error: {message}\n"
    assert not (tmp_path / "b.json").exists()


LIMITS = "limits [-6.28319, 6.28319] rad (these look like degrees: convert to rad)"


def _detections(**mount):
    good = {"id": "a", "class": "apple", "confidence": 0.9, "bbox": [300, 200, 340, 240]}
    return {
        "camera": CAMERA,
        "mount": {"type": "eye_in_hand", "X_TC": X_TC.tolist(), **mount},
        "detections": [dict(good, depth=0.8), dict(good, id="b", depth=0.9)],
    }


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (Q[:5], "mount.q: got [ 0.2 , -1.3 , 1.6 , -1.9 , -1.57], expected a vector of 6 numbers"),
        ([10, -80, 90, -100, -90, 20], f"mount.q[1]: got 10.0, expected within joint 1's {LIMITS}"),
    ],
)
def test_locate_a_capture_q_no_detection_can_use_exits_2(tmp_path, q, message):
    # before: every detection was dropped (wrong length) or placed with fk of q in degrees read
    # as radians (kept at a wrong point), exit 0
    path = tmp_path / "det.json"
    path.write_text(json.dumps(_detections(q=q)))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 2
    assert proc.stderr == f"error: {message}\n"
    assert not (tmp_path / "t.json").exists()


def test_locate_drops_only_the_detection_whose_own_q_is_in_degrees(tmp_path):
    doc = _detections()
    doc["detections"][0]["q"] = Q
    doc["detections"][1]["q"] = np.degrees(Q).round(3).tolist()
    path, out = tmp_path / "det.json", tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    kept, dropped = proc.stdout.splitlines()[:2]
    assert kept.startswith("kept     a ")
    assert dropped == (
        f"dropped  b            detections[1].q[1]: got 11.459, expected within joint 1's {LIMITS}"
    )
    assert [f["source"] for f in json.loads(out.read_text())["fruits"]] == ["a"]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--min-confidence", "50"], "--min-confidence: got 50.0, expected a confidence in [0, 1]"),
        (["--depth-range", "2,1"], "--depth-range: got '2,1', expected LO,HI [m] with LO < HI"),
        (
            ["--classes", ","],
            "--classes: got ',', expected one or more comma-separated class names",
        ),
    ],
)
def test_locate_filters_that_drop_everything_are_refused(tmp_path, flags, message):
    # before: each was accepted and every detection was dropped, exit 0
    path = tmp_path / "det.json"
    path.write_text(json.dumps(_detections(q=Q)))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "t.json"), *flags)
    assert proc.returncode == 2
    assert proc.stderr == f"error: {message}\n"


def test_calibrate_names_the_sample_whose_q_is_wrong(tmp_path):
    doc = _samples()
    doc["samples"][2]["q"] = np.degrees(doc["samples"][2]["q"]).tolist()
    doc["samples"][4]["q"] = [0.0, 1.0, 2.0]
    path = tmp_path / "samples.json"
    path.write_text(json.dumps(doc))
    proc = run("calibrate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "cal.json"))
    # before: the degrees sample was silently rejected as an outlier and X_TC written
    assert proc.returncode == 2
    value = round(float(np.degrees(_samples()["samples"][2]["q"][0])), 6)
    assert proc.stderr.startswith(f"error: samples[2].q[1]: got {value}, expected within")
    doc["samples"][2]["q"] = _samples()["samples"][2]["q"]
    path.write_text(json.dumps(doc))
    proc = run("calibrate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "cal.json"))
    assert proc.stderr == "error: samples[4].q: got [0., 1., 2.], expected a vector of 6 numbers\n"


def test_calibrate_refuses_board_poses_in_millimetres(tmp_path):
    doc = _samples()
    X_CM = np.array(doc["samples"][3]["X_CM"])
    X_CM[:3, 3] *= 1000.0
    doc["samples"][3]["X_CM"] = X_CM.tolist()
    path = tmp_path / "samples.json"
    path.write_text(json.dumps(doc))
    proc = run("calibrate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "cal.json"))
    # before: rejected as an outlier (or, all in mm, X_TC written with a 290 m translation)
    assert proc.returncode == 2
    distance = np.linalg.norm(X_CM[:3, 3])
    assert proc.stderr == (
        f"error: samples[3].X_CM: got 'translation {distance:.4g} m', expected metres, within "
        "10 m (millimetres? divide by 1000)\n"
    )
    assert not (tmp_path / "cal.json").exists()


def test_an_empty_or_truncated_detections_file_says_where(tmp_path):
    path = tmp_path / "det.json"
    path.write_text("")
    proc = run("locate", str(path), "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 2
    assert proc.stderr == f"error: {path}: got 'an empty file', expected a JSON document\n"
    path.write_text('{"camera": {')
    proc = run("calibrate", str(path), "--out", str(tmp_path / "c.json"))
    assert proc.stderr == (
        f"error: {path}: got 'line 1 column 13: Expecting property name enclosed in double "
        "quotes', expected valid JSON\n"
    )


def test_locate_drops_a_depth_in_millimetres_and_keeps_the_others(tmp_path):
    # before: depth 800 (mm) was kept as a fruit 800 m in front of the camera
    doc = _detections(q=Q)
    doc["detections"][1]["depth"] = 800
    path, out = tmp_path / "det.json", tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    kept, dropped = proc.stdout.splitlines()[:2]
    assert kept.startswith("kept     a ")
    assert dropped == "dropped  b            depth 800 m beyond 20 m (millimetres?)"
    assert [f["source"] for f in json.loads(out.read_text())["fruits"]] == ["a"]


@pytest.mark.parametrize(
    ("mount", "message"),
    [
        (
            {"type": "eye_in_hand", "q": Q, "X_TC": make_transform(np.eye(3), [0, 50, 40])},
            "mount.X_TC: got 'translation 64.03 m', expected a camera on the tool within 1 m "
            "(millimetres?)",
        ),
        (
            {"type": "eye_to_hand", "X_BC": make_transform(np.eye(3), [1500, 0, 1200])},
            "mount.X_BC: got 'translation 1921 m', expected a camera near the arm within 10 m "
            "(millimetres?)",
        ),
    ],
)
def test_locate_refuses_a_camera_mount_in_millimetres(tmp_path, mount, message):
    doc = _detections()
    doc["mount"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in mount.items()}
    path = tmp_path / "det.json"
    path.write_text(json.dumps(doc))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 2
    assert proc.stderr == f"error: {message}\n"


def test_locate_with_the_other_mounts_calibration_says_so(tmp_path):
    # before: "X_TC: got None, expected X_TC for a eye_in_hand mount"
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"mount": "eye_to_hand", "X_BC": np.eye(4).tolist()}))
    det = tmp_path / "det.json"
    det.write_text(json.dumps(_detections(q=Q)))
    proc = run("locate", str(det), "--arm", "ur5e", "--out", str(tmp_path / "t.json"),
               "--calibration", str(cal))  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr == (
        f"error: {cal}: X_TC: got 'an eye_to_hand calibration (X_BC)', expected X_TC: the "
        "detections' mount is eye_in_hand\n"
    )


@pytest.mark.parametrize(
    ("baseline", "right", "reason"),
    [
        # before: 60 (mm) gave a fruit 3.7 km away, blamed on a tiny disparity
        (60, [290, 200, 330, 240], "camera.baseline 60 m beyond 2 m (millimetres?)"),
        # a real sub-pixel disparity is still named as such: 615.3 px * 0.06 m / 0.5 px
        (0.06, [299.5, 200, 339.5, 240],
         "stereo depth 73.836 m beyond 20 m (a disparity of a pixel or less)"),
    ],
)  # fmt: skip
def test_locate_stereo_unit_slips_drop_only_that_pair(tmp_path, baseline, right, reason):
    doc = _detections(q=Q)
    doc["camera"] = dict(CAMERA, baseline=baseline)
    pair = {"id": "s", "class": "apple", "confidence": 0.9, "left": [300, 200, 340, 240]}
    doc["detections"][1] = dict(pair, right=right)
    path = tmp_path / "det.json"
    path.write_text(json.dumps(doc))
    proc = run("locate", str(path), "--arm", "ur5e", "--out", str(tmp_path / "t.json"))
    assert proc.returncode == 0, proc.stderr
    kept, dropped = proc.stdout.splitlines()[:2]
    assert kept.startswith("kept     a ")
    assert dropped == f"dropped  s            {reason}"

"""``plan --detections``: classes filtered as ``locate`` filters them, and ``--surface-to-centre``.

The camera is fixed (eye-to-hand) 0.3 m above the base looking along +x_B, so the expected
fruit centre is worked out by hand below: the pinhole deprojection of the box centre at the
depth, the radius from the box size (``r = z (w / fx + h / fy) / 4``), and with
``--surface-to-centre`` the point moved one radius further along the viewing ray.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.skipif(shutil.which("harvest-arm") is None, reason="no console script")

CAMERA = {"fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}
# camera axes in B: z_C = x_B (looking forward), x_C = -y_B, y_C = -z_B; origin 0.3 m up
R_BC = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
p_BC = np.array([0.0, 0.0, 0.3])
APPLE_BOX, APPLE_DEPTH = [370.0, 160.0, 420.0, 210.0], 0.5
SCENE = {"obstacles": [{"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3}]}


def _detections(path):
    X_BC = np.eye(4)
    X_BC[:3, :3], X_BC[:3, 3] = R_BC, p_BC
    doc = {
        "camera": CAMERA,
        "mount": {"type": "eye_to_hand", "X_BC": X_BC.tolist()},
        "detections": [
            {"id": "a", "class": "apple", "confidence": 0.9, "bbox": APPLE_BOX,
             "depth": APPLE_DEPTH},
            {"id": "l", "class": "leaf", "confidence": 0.95, "bbox": [100, 300, 160, 340],
             "depth": 0.45},
        ],
    }  # fmt: skip
    path.write_text(json.dumps(doc))


def _expected_centre(surface_to_centre: bool) -> np.ndarray:
    u1, v1, u2, v2 = APPLE_BOX
    u, v, z = (u1 + u2) / 2, (v1 + v2) / 2, APPLE_DEPTH
    p_C = np.array([(u - 320.0) * z / 600.0, (v - 240.0) * z / 600.0, z])
    r = z * ((u2 - u1) / 600.0 + (v2 - v1) / 600.0) / 4
    if surface_to_centre:
        p_C = p_C + r * p_C / np.linalg.norm(p_C)
    return R_BC @ p_C + p_BC


def _plan(tmp_path, *extra):
    scene, det, out = tmp_path / "scene.yaml", tmp_path / "det.json", tmp_path / "plan.json"
    scene.write_text(yaml.safe_dump(SCENE))
    _detections(det)
    cmd = ["harvest-arm", "plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(out)]
    proc = subprocess.run(
        [*cmd, "--detections", str(det), "--no-progress", "--json", *extra],
        capture_output=True,
        text=True,
        timeout=240,
    )
    return proc, out


@pytest.mark.parametrize("surface", [False, True])
def test_leaf_dropped_and_apple_centre_by_hand(tmp_path, surface):
    proc, out = _plan(tmp_path, *(["--surface-to-centre"] if surface else []))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert [f["id"] for f in doc["fruits"]] == ["a"]  # the leaf is not planned
    (dropped,) = doc["dropped_detections"]
    assert dropped["id"] == "l" and "class 'leaf' not selected" in dropped["reason"]
    target = doc["fruits"][0]["target"]
    np.testing.assert_allclose(target["center"], _expected_centre(surface), atol=1e-9)
    assert [d["id"] for d in json.loads(proc.stdout)["dropped_detections"]] == ["l"]


def test_classes_flag_selects_like_locate(tmp_path):
    """``--classes leaf`` plans the leaf (the user asked for it) and drops the apple."""
    proc, out = _plan(tmp_path, "--classes", "leaf")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert [f["id"] for f in doc["fruits"]] == ["l"]
    assert [d["id"] for d in doc["dropped_detections"]] == ["a"]


def test_detection_flags_without_detections_are_refused(tmp_path):
    scene, out = tmp_path / "scene.yaml", tmp_path / "plan.json"
    scene.write_text(yaml.safe_dump({**SCENE, "fruits": [{"id": "x", "center": [0.5, 0, 0.4]}]}))
    proc = subprocess.run(
        ["harvest-arm", "plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(out),
         "--surface-to-centre"],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.startswith("error: --surface-to-centre")
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()

"""Regenerate the example inputs beside this file from ``orchard.yaml`` (hand-written).

    python examples/make_examples.py

- ``detections.json``: what an eye-in-hand camera (the demo's mount, 6 cm beside the tool
  axis) sees of the scene's apples from a planned view, with pixel and depth noise and one
  spurious low-confidence detection (``planning.picking.camera_sim``).
- ``stereo.json``: the same apples seen by a fixed (eye-to-hand) stereo pair, 6 cm baseline,
  boxes from the pinhole projection of each apple in both images, rounded to pixels.
- ``calibration.json``: eye-in-hand calibration samples from ``hand_eye.synthetic`` (a board
  seen from 12 tool poses, the default noise) for the same camera mount.
Seeded: the files only change when the generators do.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from arm.model import load_arm
from hand_eye.calibration import NoiseModel
from hand_eye.camera import Intrinsics
from hand_eye.frames import invert, make_transform
from hand_eye.synthetic import random_eye_in_hand
from planning.commands.demo import DEMO_X_TC, DEPTH_RANGE
from planning.picking.camera_sim import DEMO_CAMERA, simulate_detections
from planning.picking.context import PickContext
from planning.picking.drop import reference_configuration
from planning.picking.gripper import Gripper
from planning.picking.view import look_at, plan_view
from planning.scene import load_scene

HERE = Path(__file__).resolve().parent
STEREO_BASELINE = 0.06  # [m]


def _round(value, digits: int = 6):
    return np.round(np.asarray(value, dtype=float), digits).tolist()


def eye_in_hand_detections(scene) -> dict:
    arm = load_arm("ur5e")
    context = PickContext(arm, scene, Gripper())
    context.q_ref = reference_configuration(context, scene.fruits)
    target = np.mean([f.center for f in scene.fruits], axis=0)
    # 0.7 m back the view holds four apples (apple5 hides behind apple4); 0.45 m holds none
    view = plan_view(context, target, X_TC=DEMO_X_TC, distance=0.7, depth_range=DEPTH_RANGE)
    if view is None:
        raise SystemExit("no collision-free view of the example tree")
    doc, _ = simulate_detections(
        scene, X_BC=view.X_BC, X_TC=DEMO_X_TC, q=view.q, depth_range=DEPTH_RANGE,
        false_detections=1, rng=np.random.default_rng(0),
    )  # fmt: skip
    doc["mount"]["q"] = _round(doc["mount"]["q"], 9)
    return doc


def stereo_detections(scene, camera: Intrinsics) -> dict:
    # the left camera 1.2 m behind-left of the tree, looking at it; the right one b along x_C
    X_BC = look_at(np.array([-0.25, 0.55, 0.75]), np.array([0.55, 0.0, 0.6]))
    X_CR = make_transform(np.eye(3), [STEREO_BASELINE, 0.0, 0.0])
    detections = []
    for k, fruit in enumerate(scene.fruits):
        boxes = []
        for X_BK in (X_BC, X_BC @ X_CR):
            X_KB = invert(X_BK)
            p = X_KB[:3, :3] @ np.asarray(fruit.center) + X_KB[:3, 3]
            u, v = camera.project(p[None, :])[0]
            half = round(camera.fx * fruit.radius / p[2])  # same depth in both: same box size
            boxes.append([round(u) - half, round(v) - half, round(u) + half, round(v) + half])
        detections.append(
            {"id": f"s{k + 1}", "class": "apple", "confidence": 0.9, "left": boxes[0],
             "right": boxes[1]}
        )  # fmt: skip
    cam = {k: getattr(camera, k) for k in ("fx", "fy", "cx", "cy", "width", "height")}
    return {
        "camera": {**cam, "baseline": STEREO_BASELINE},
        "mount": {"type": "eye_to_hand", "X_BC": _round(X_BC, 9)},
        "detections": detections,
    }


def calibration_samples() -> dict:
    """Samples whose true X_TC is the demo's camera mount: the generator's tool poses and board,
    the board poses re-expressed for that mount with the generator's own measurement noise."""
    made = random_eye_in_hand(12, NoiseModel(), seed=3)
    samples = []
    for X_BT, X_CM, X_CM_true in zip(made.X_BT, made.X_CM, made.X_CM_true, strict=True):
        X_CM_mount = invert(DEMO_X_TC) @ invert(X_BT) @ made.Z  # exact for the demo mount
        noise = invert(X_CM_true) @ X_CM  # the generator's board-pose error, in the camera
        samples.append({"X_BT": _round(X_BT, 9), "X_CM": _round(X_CM_mount @ noise, 9)})
    return {"mount": "eye_in_hand", "samples": samples}


def main() -> None:
    scene = load_scene(HERE / "orchard.yaml")
    files = {
        "detections.json": eye_in_hand_detections(scene),
        "stereo.json": stereo_detections(scene, DEMO_CAMERA),
        "calibration.json": calibration_samples(),
    }
    for name, doc in files.items():
        (HERE / name).write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote examples/{name}")


if __name__ == "__main__":
    main()

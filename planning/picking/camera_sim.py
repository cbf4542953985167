"""A simulated eye-in-hand depth camera that turns a scene's fruits into detections JSON.

Each fruit whose centre projects inside the image, lies inside the depth range and is not
hidden (the line of sight from the camera to the fruit's front surface passes through no
obstacle and no other fruit) becomes one detection: the bounding box of its projected disc,
the depth of the front surface along the ray (with Gaussian noise), a confidence. Optional
false detections (low confidence) are added. The document follows DESIGN.md's detections
format, so :func:`hand_eye.locate.locate` reads it like a real detector's output.
"""

from __future__ import annotations

import numpy as np

from hand_eye.camera import Intrinsics
from hand_eye.frames import invert
from planning.picking.validate import inside

#: A RealSense D435-like colour camera (640 x 480) used by the demo.
DEMO_CAMERA = Intrinsics(fx=615.0, fy=615.0, cx=320.0, cy=240.0, width=640, height=480)


def hidden(scene, fruit, p_camera: np.ndarray, samples: int = 40) -> bool:
    """True when the line of sight to ``fruit``'s front surface crosses another solid."""
    c = np.asarray(fruit.center, dtype=float)
    ray = c - p_camera
    length = float(np.linalg.norm(ray))
    end = length - fruit.radius * 1.05
    others = [f.primitive() for f in scene.fruits if f.id != fruit.id]
    solids = list(scene.obstacles) + others
    for s in np.linspace(0.02, end, samples) / length:
        p = p_camera + s * ray
        if any(inside(o, p) for o in solids):
            return True
    return False


def simulate_detections(
    scene,
    *,
    X_BC: np.ndarray,
    X_TC: np.ndarray,
    q: np.ndarray,
    camera: Intrinsics = DEMO_CAMERA,
    depth_range: tuple[float, float] = (0.2, 3.0),
    pixel_sigma: float = 1.0,
    depth_sigma: float = 0.004,
    false_detections: int = 1,
    rng: np.random.Generator | None = None,
) -> tuple[dict, list[str]]:
    """Detections JSON of what the camera at ``X_BC`` sees, and the ids of the seen fruits.

    Args:
        scene: obstacles and (true) fruits in B.
        X_BC: camera pose at capture, 4x4.
        X_TC: camera pose in the tool frame (written to the mount), 4x4.
        q: joint configuration at capture [rad] (6,) (written to the mount).
        camera: intrinsics.
        depth_range: (near, far) [m].
        pixel_sigma: noise of the box centre [px].
        depth_sigma: noise of the depth [m].
        false_detections: spurious low-confidence detections to add.
        rng: random generator (default seeded 0).
    """
    rng = rng or np.random.default_rng(0)
    X_CB = invert(X_BC)
    p_camera = X_BC[:3, 3]
    detections, seen = [], []
    for fruit in scene.fruits:
        p_C = X_CB[:3, :3] @ np.asarray(fruit.center) + X_CB[:3, 3]
        if not depth_range[0] < p_C[2] < depth_range[1]:
            continue
        uv = camera.project(p_C)
        half = camera.fx * fruit.radius / p_C[2]
        box = np.array([uv[0] - half, uv[1] - half, uv[0] + half, uv[1] + half])
        if not np.all(np.isfinite(box)) or box[0] < 0 or box[1] < 0:
            continue
        if box[2] > camera.width or box[3] > camera.height:
            continue
        if hidden(scene, fruit, p_camera):
            continue
        distance = float(np.linalg.norm(p_C))
        surface_z = (distance - fruit.radius) * p_C[2] / distance
        noise = rng.normal(0.0, pixel_sigma, 2)
        detections.append(
            {
                "id": f"d{len(detections)}",
                "class": fruit.kind,
                "confidence": round(float(rng.uniform(0.75, 0.99)), 3),
                "bbox": (box + np.concatenate([noise, noise])).tolist(),
                "depth": float(surface_z + rng.normal(0.0, depth_sigma)),
                "truth": fruit.id,
            }
        )
        seen.append(fruit.id)
    for _ in range(false_detections):
        u, v = rng.uniform(60, camera.width - 60), rng.uniform(60, camera.height - 60)
        half = rng.uniform(10, 25)
        detections.append(
            {
                "id": f"d{len(detections)}",
                "class": "apple",
                "confidence": round(float(rng.uniform(0.2, 0.45)), 3),
                "bbox": [u - half, v - half, u + half, v + half],
                "depth": float(rng.uniform(0.5, 0.9)),
                "truth": None,
            }
        )
    doc = {
        "camera": camera.to_dict(),
        "mount": {
            "type": "eye_in_hand",
            "X_TC": np.asarray(X_TC).tolist(),
            "q": list(map(float, q)),
        },
        "detections": detections,
    }
    return doc, seen

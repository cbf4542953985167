"""Fruit centres from an aligned 16-bit depth PNG (millimetres), on a frame rendered here.

The frame: spheres (apples, r 3.5-4.5 cm, about 1 m away) in front of a background plane,
ray-traced per pixel, with a D435-like depth noise (sigma 2.5 mm at 1 m, growing with z^2),
millimetre quantisation and 2% holes. References: the true centres, and the per-detection
depth path (one depth at the box centre, moved one radius back: `--surface-to-centre`) on the
same frame, which the fit must not do worse than by more than 1.5x.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM
from PIL import Image

from hand_eye.camera import Intrinsics
from hand_eye.depth_centre import centre_from_depth

CAM = Intrinsics(fx=615.0, fy=615.0, cx=320.0, cy=240.0, width=640, height=480)
SIGMA_1M = 0.0025  # [m] D435 depth RMS at 1 m (grows with z^2)


def render(spheres, background: float, rng, sigma: float = SIGMA_1M, holes: float = 0.02):
    """Depth [m] (480, 640) of spheres [(centre (3,), radius)] before a plane at z = background."""
    U, V = np.meshgrid(np.arange(640), np.arange(480))
    d = np.stack([(U - CAM.cx) / CAM.fx, (V - CAM.cy) / CAM.fy, np.ones(U.shape)], -1)
    Z = np.full(U.shape, float(background))
    for c, R in spheres:
        c = np.asarray(c, dtype=float)
        a, b, k = (d * d).sum(-1), -2.0 * (d @ c), c @ c - R * R
        disc = b * b - 4 * a * k
        hit = disc >= 0
        t = np.where(hit, (-b - np.sqrt(np.where(hit, disc, 0.0))) / (2 * a), np.inf)
        Z = np.where(hit & (t < Z), t, Z)  # d has z = 1: t is the depth
    Z = Z + rng.normal(0.0, 1.0, Z.shape) * sigma * Z**2
    Z = np.round(Z * 1000.0) / 1000.0
    Z[rng.random(Z.shape) < holes] = 0.0
    return Z


def box_of(c, R) -> list[float]:
    u, v = CAM.project(np.asarray(c, dtype=float)[None])[0]
    half = CAM.fx * R / c[2]
    return [u - half, v - half, u + half, v + half]


def scene(rng, n: int = 6):
    spheres = []
    for k in range(n):
        x = -0.3 + 0.6 * k / max(n - 1, 1)
        c = np.array([x, rng.uniform(-0.15, 0.15), rng.uniform(0.95, 1.05)])
        spheres.append((c, rng.uniform(0.035, 0.045)))
    return spheres


def single_pixel_centre(Z, box) -> np.ndarray | None:
    """The per-detection path: the depth at the box centre, one radius back along the ray."""
    uv = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    z = Z[int(round(uv[1])), int(round(uv[0]))]
    if z <= 0:
        return None
    p = CAM.deproject(uv, z)
    r = 0.25 * z * ((box[2] - box[0]) / CAM.fx + (box[3] - box[1]) / CAM.fy)
    return p + r * p / np.linalg.norm(p)


@pytest.mark.parametrize("background", [1.3, 1.0 + 0.05 + 0.045])  # far; 5 cm behind
def test_fit_beats_the_single_depth_and_ignores_the_background(background):
    rng = np.random.default_rng(7)
    ours, single, naive, normalized = [], [], [], []
    for _ in range(5):
        spheres = scene(rng)
        Z = render(spheres, background, rng)
        for c, R in spheres:
            box = box_of(c, R)
            est = centre_from_depth(Z, CAM, np.array(box))
            assert est.p_C is not None, est.reason
            e = est.p_C - c
            ours.append(np.linalg.norm(e))
            normalized.append(e @ np.linalg.solve(est.covariance, e))
            p = single_pixel_centre(Z, box)
            if p is not None:
                single.append(np.linalg.norm(p - c))
            u1, v1, u2, v2 = (int(round(x)) for x in box)
            patch = Z[v1:v2, u1:u2]
            naive.append(abs(patch[patch > 0].mean() - (c[2] - R)))  # mean of the whole box
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    assert rms(ours) <= 1.5 * rms(single)
    assert rms(ours) < 1.0e-3 and max(ours) < 2.5e-3  # [m]
    assert min(naive) > 5e-3  # the box's background pixels would pull a plain mean off
    assert np.mean(normalized) < 3.0 * 3  # covariance not overconfident (chi^2 with 3 dof)


def test_mask_picks_its_fruit_when_a_nearer_one_shares_the_box():
    rng = np.random.default_rng(3)
    far = (np.array([0.0, 0.0, 1.05]), 0.04)
    near = (np.array([0.06, 0.0, 0.93]), 0.04)  # in front, overlapping the far one's box
    Z = render([far, near], 1.4, rng)
    box = np.array(box_of(*far))
    U, V = np.meshgrid(np.arange(640), np.arange(480))
    d = np.stack([(U - CAM.cx) / CAM.fx, (V - CAM.cy) / CAM.fy, np.ones(U.shape)], -1)

    def silhouette(c, R):
        t = (d @ c) / (d * d).sum(-1)
        return np.linalg.norm(d * t[..., None] - c, axis=-1) < R

    mask = silhouette(*far) & ~silhouette(*near)
    unmasked = centre_from_depth(Z, CAM, box)
    masked = centre_from_depth(Z, CAM, box, mask=mask)
    assert np.linalg.norm(masked.p_C - far[0]) < 3e-3
    assert np.linalg.norm(unmasked.p_C - far[0]) > 2e-2  # without it the nearer fruit wins


def test_locate_reads_the_png_and_mask(tmp_path):
    rng = np.random.default_rng(11)
    spheres = scene(rng, 4)
    Z = render(spheres, 1.3, rng)
    Image.fromarray(np.round(Z * 1000).astype(np.uint16)).save(tmp_path / "depth.png")
    full = np.full(Z.shape, 255, np.uint8)
    Image.fromarray(full).save(tmp_path / "mask.png")
    detections = [
        {"id": f"f{k}", "class": "apple", "confidence": 0.9, "bbox": box_of(c, R),
         "depth_image": "depth.png", **({"mask": "mask.png"} if k == 0 else {})}
        for k, (c, R) in enumerate(spheres)
    ]  # fmt: skip
    detections.append({"id": "gone", "class": "apple", "confidence": 0.9,
                       "bbox": [10, 10, 30, 30], "depth_image": "missing.png"})  # fmt: skip
    doc = {
        "camera": {k: getattr(CAM, k) for k in ("fx", "fy", "cx", "cy", "width", "height")},
        "mount": {"type": "eye_to_hand", "X_BC": np.eye(4).tolist()},
        "detections": detections,
    }
    (tmp_path / "frame" ).mkdir()
    (tmp_path / "frame" / "det.json").write_text(json.dumps(doc))
    for name in ("depth.png", "mask.png"):
        (tmp_path / name).rename(tmp_path / "frame" / name)  # read beside the detections file
    done = subprocess.run(
        [*HARVEST_ARM, "locate", "frame/det.json", "--out", "t.json", "--surface-to-centre"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "centre fitted to the depth image" in done.stdout
    gone = next(line for line in done.stdout.splitlines() if " gone " in f" {line} ")
    assert gone.startswith("dropped") and "missing.png" in gone
    fruits = {f["source"]: f for f in json.loads((tmp_path / "t.json").read_text())["fruits"]}
    for k, (c, _) in enumerate(spheres):
        fruit = fruits[f"f{k}"]
        assert np.linalg.norm(np.array(fruit["center"]) - c) < 2.5e-3  # not moved a radius
        assert np.all(np.linalg.eigvalsh(np.array(fruit["covariance"])) > 0)

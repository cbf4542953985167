"""Synthetic hand-eye data: robot poses looking at a board, with seeded noise.

Used by ``harvest-arm bench handeye`` and the tests. The noise model matches
:func:`hand_eye.calibration.perturb_pose`: per-axis Gaussian rotation noise applied on the left
(in the parent frame) and per-axis Gaussian translation noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hand_eye.calibration import NoiseModel, perturb_pose
from hand_eye.frames import invert, make_transform, rotation_from_rotvec

__all__ = ["HandEyeScene", "degenerate_eye_in_hand", "random_eye_in_hand", "random_eye_to_hand"]


@dataclass(frozen=True)
class HandEyeScene:
    """Ground truth and (noisy) samples.

    Attributes:
        X: true X_TC (eye-in-hand) or X_BC (eye-to-hand), 4x4.
        Z: true X_BM (eye-in-hand) or X_TM (eye-to-hand), 4x4.
        X_BT: measured tool poses, (N, 4, 4).
        X_CM: measured board poses in the camera, (N, 4, 4).
        X_BT_true, X_CM_true: the noiseless ones.
    """

    X: np.ndarray
    Z: np.ndarray
    X_BT: np.ndarray
    X_CM: np.ndarray
    X_BT_true: np.ndarray
    X_CM_true: np.ndarray


def _look_at(eye: np.ndarray, target: np.ndarray, roll: float) -> np.ndarray:
    """Camera pose (z toward the target) at ``eye``, rolled about its optical axis [rad]."""
    z = target - eye
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z]) @ rotation_from_rotvec([0.0, 0.0, roll])
    return make_transform(R, eye)


def _noisy(X: np.ndarray, rot: float, trans: Any, rng: np.random.Generator) -> np.ndarray:
    """``trans`` is one sigma [m] or three (per axis of X's parent frame)."""
    sigma_t = np.broadcast_to(np.asarray(trans, dtype=float), (3,))
    return perturb_pose(X, np.concatenate([rng.normal(0, rot, 3), rng.normal(0, 1, 3) * sigma_t]))


def random_eye_in_hand(
    n: int = 15,
    noise: NoiseModel | None = None,
    seed: int = 0,
    distance: tuple[float, float] = (0.3, 0.6),
    cone: float = np.radians(35.0),
    roll: float = np.pi,
) -> HandEyeScene:
    """Eye-in-hand samples: the camera views a board at X_BM from ``n`` random poses.

    Args:
        n: number of samples.
        noise: input noise (None: noiseless).
        seed: random seed.
        distance: camera-to-board distance range [m].
        cone: largest angle [rad] between the viewing direction and the board normal.
        roll: largest rotation [rad] of the camera about its optical axis.
    """
    rng = np.random.default_rng(seed)
    X_TC = make_transform(
        rotation_from_rotvec(rng.normal(0, 0.3, 3)) @ rotation_from_rotvec([0, 0, np.pi / 2]),
        rng.uniform(-0.08, 0.08, 3) + [0.0, 0.05, 0.06],
    )
    X_BM = make_transform(
        rotation_from_rotvec(rng.normal(0, 0.1, 3)) @ rotation_from_rotvec([np.pi, 0, 0]),
        [0.55, 0.1, 0.0],
    )
    X_BT, X_CM = [], []
    normal = X_BM[:3, :3] @ np.array([0.0, 0.0, -1.0])  # the board's visible side
    for _ in range(n):
        theta = cone * np.sqrt(rng.uniform())
        phi = rng.uniform(0, 2 * np.pi)
        tangent = np.cross(normal, [1.0, 0.0, 0.0])
        tangent /= np.linalg.norm(tangent)
        direction = rotation_from_rotvec(normal * phi) @ tangent
        view = rotation_from_rotvec(direction * theta) @ normal
        eye = X_BM[:3, 3] + rng.uniform(*distance) * view + rng.normal(0, 0.03, 3)
        X_BC = _look_at(eye, X_BM[:3, 3] + rng.normal(0, 0.03, 3), rng.uniform(-roll, roll))
        X_BT.append(X_BC @ invert(X_TC))
        X_CM.append(invert(X_BC) @ X_BM)
    X_BT, X_CM = np.array(X_BT), np.array(X_CM)
    return _with_noise(X_TC, X_BM, X_BT, X_CM, noise, rng)


def random_eye_to_hand(n: int = 15, noise: NoiseModel | None = None, seed: int = 0) -> HandEyeScene:
    """Eye-to-hand samples: a fixed camera X_BC views a board X_TM carried by the tool."""
    rng = np.random.default_rng(seed)
    X_BC = _look_at(np.array([1.2, 0.4, 0.8]), np.array([0.5, 0.0, 0.3]), 0.3)
    X_TM = make_transform(rotation_from_rotvec(rng.normal(0, 0.2, 3)), [0.0, 0.02, 0.08])
    X_BT, X_CM = [], []
    for _ in range(n):
        R = (
            rotation_from_rotvec(rng.normal(0, 0.5, 3))
            @ X_BC[:3, :3]
            @ rotation_from_rotvec([np.pi, 0, 0])
        )
        X_BM = make_transform(R, [0.5, 0.0, 0.3] + rng.normal(0, 0.08, 3))
        X_BT.append(X_BM @ invert(X_TM))
        X_CM.append(invert(X_BC) @ X_BM)
    return _with_noise(X_BC, X_TM, np.array(X_BT), np.array(X_CM), noise, rng)


def degenerate_eye_in_hand(
    kind: str, n: int = 8, noise: NoiseModel | None = None, seed: int = 0
) -> HandEyeScene:
    """Eye-in-hand samples whose motions cannot determine X_TC.

    Args:
        kind: ``"pure_translation"`` (the tool never rotates) or ``"single_axis"`` (every
            motion rotates about the same tool axis, so the offset along it is unobservable).
        n: number of samples.
        noise: input noise (None: noiseless).
        seed: random seed.
    """
    base = random_eye_in_hand(n, None, seed)
    rng = np.random.default_rng(seed + 1000)
    X_BT = []
    for k in range(n):
        if kind == "pure_translation":
            step = make_transform(np.eye(3), rng.uniform(-0.1, 0.1, 3))
        elif kind == "single_axis":
            step = make_transform(
                rotation_from_rotvec([0.0, 0.0, 0.25 * k - 0.9]), rng.uniform(-0.05, 0.05, 3)
            )
        else:
            raise ValueError(f"unknown degenerate kind {kind!r}")
        X_BT.append(base.X_BT_true[0] @ step)
    X_BT = np.array(X_BT)
    X_CM = np.array([invert(T @ base.X) @ base.Z for T in X_BT])
    return _with_noise(base.X, base.Z, X_BT, X_CM, noise, rng)


def _with_noise(
    X: np.ndarray,
    Z: np.ndarray,
    X_BT: np.ndarray,
    X_CM: np.ndarray,
    noise: NoiseModel | None,
    rng: np.random.Generator,
) -> HandEyeScene:
    if noise is None:
        return HandEyeScene(X, Z, X_BT.copy(), X_CM.copy(), X_BT, X_CM)
    noisy_BT = np.array(
        [_noisy(T, noise.robot_rotation, noise.robot_translation, rng) for T in X_BT]
    )
    noisy_CM = np.array(
        [_noisy(T, noise.board_rotation, noise.board_translation, rng) for T in X_CM]
    )
    return HandEyeScene(X, Z, noisy_BT, noisy_CM, X_BT, X_CM)

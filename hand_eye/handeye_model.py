"""The measurement model of hand-eye calibration: residuals, their noise, the refinement.

Over the samples i, ``A_i X B_i = Z`` (see :mod:`hand_eye.calibration` for what A, X, B, Z are
for each mount). The residual of sample i compares the predicted board pose in the camera
``B^_i = X^-1 A_i^-1 Z`` with the measured ``B_i``: ``[log(R^ R_B^T), p^ - p_B]`` (rotation
[rad], translation [m], both in the camera frame). :func:`whiteners` turns each residual into a
standard normal one using the input noise (:class:`NoiseModel`, applied as in
:func:`perturb_pose`) carried through the chain to first order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hand_eye.frames import (
    invert,
    make_transform,
    rotation_from_rotvec,
    rotvecs_from_rotations,
)
from hand_eye.handeye_closed_form import project_to_rotation

__all__ = [
    "NoiseModel",
    "cramer_rao_bound",
    "perturb_pose",
    "refine",
    "residuals",
    "to_model",
    "unpack",
    "whiteners",
    "z_from_x",
]


@dataclass(frozen=True)
class NoiseModel:
    """Per-axis 1-sigma noise of the inputs (see :func:`perturb_pose` for how it applies).

    Attributes:
        board_rotation: board pose X_CM rotation [rad].
        board_translation: board pose X_CM translation [m]: one sigma for every axis, or
            three (x, y, z of the camera frame; pose estimates from a board are usually worse
            along the optical axis z).
        robot_rotation: tool pose X_BT rotation [rad].
        robot_translation: tool pose X_BT translation [m].
    """

    board_rotation: float = math.radians(0.1)
    board_translation: float | tuple[float, float, float] = 0.001
    robot_rotation: float = math.radians(0.02)
    robot_translation: float = 0.0001


def perturb_pose(X: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """The noise model's perturbation: ``R' = exp([dtheta]x) R``, ``p' = p + dp``.

    Args:
        X: pose (4, 4).
        delta: (dtheta [rad], dp [m]), shape (6,), both in the pose's parent frame.
    """
    return make_transform(rotation_from_rotvec(delta[:3]) @ X[:3, :3], X[:3, 3] + delta[3:])


def to_model(mount: str, X_BT: np.ndarray) -> np.ndarray:
    """The model's A_i from the tool poses: X_BT (eye-in-hand) or X_TB (eye-to-hand).

    Args:
        mount: ``eye_in_hand`` or ``eye_to_hand``.
        X_BT: tool poses in the base [m], shape (N, 4, 4).
    """
    return X_BT if mount == "eye_in_hand" else invert(X_BT)


def residuals(A: np.ndarray, B: np.ndarray, X: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """(N, 6) residuals [log(R^_B R_B^T), t^_B - t_B] of the predicted B^ = X^-1 A^-1 Z."""
    B_hat = invert(X) @ invert(A) @ Z
    R_err = B_hat[:, :3, :3] @ np.swapaxes(B[:, :3, :3], 1, 2)
    rot = rotvecs_from_rotations(R_err)
    return np.concatenate([rot, B_hat[:, :3, 3] - B[:, :3, 3]], axis=1)


def whiteners(
    mount: str,
    X_BT: np.ndarray,
    X_CM: np.ndarray,
    X: np.ndarray,
    Z: np.ndarray,
    noise: NoiseModel,
) -> np.ndarray:
    """(N, 6, 6) matrices W_i with W_i r_i ~ N(0, I): inverse Cholesky factors of each
    sample's residual covariance, from the input noise carried through at (X, Z).

    First order in the noise of :func:`perturb_pose`: the board noise enters the residual with
    Jacobian -I; the tool pose noise (dtheta, dp in B) with, for eye-in-hand,
    ``[[-G, 0], [G [p_BM - p_BT]x, -G]]``, ``G = R_CB = R_TC^T R_BT^T``; for eye-to-hand
    ``[[G, 0], [-G [R_BT p_TM]x, G]]``, ``G = R_CB = R_BC^T``.
    """
    n = len(X_BT)
    R_X, R_BT = X[:3, :3], X_BT[:, :3, :3]
    J_A = np.zeros((n, 6, 6))
    if mount == "eye_in_hand":
        G = R_X.T @ np.swapaxes(R_BT, 1, 2)
        lever = Z[:3, 3] - X_BT[:, :3, 3]
        J_A[:, :3, :3] = -G
        J_A[:, 3:, :3] = G @ _skew_batch(lever)
        J_A[:, 3:, 3:] = -G
    else:
        G = np.broadcast_to(R_X.T, (n, 3, 3))
        lever = np.einsum("nij,j->ni", R_BT, Z[:3, 3])
        J_A[:, :3, :3] = G
        J_A[:, 3:, :3] = -G @ _skew_batch(lever)
        J_A[:, 3:, 3:] = G
    sig_A = np.array([noise.robot_rotation] * 3 + [noise.robot_translation] * 3) ** 2
    board_t = np.broadcast_to(np.asarray(noise.board_translation, dtype=float), (3,))
    sig_B = np.concatenate([[noise.board_rotation] * 3, board_t]) ** 2
    cov = np.einsum("nij,j,nkj->nik", J_A, sig_A, J_A) + np.diag(sig_B)
    cov += np.eye(6) * 1e-24
    return np.linalg.inv(np.linalg.cholesky(0.5 * (cov + np.swapaxes(cov, 1, 2))))


def _skew_batch(v: np.ndarray) -> np.ndarray:
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def unpack(x: np.ndarray, X0: np.ndarray, Z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X and Z from the refinement's parameters about the start (X0, Z0), each (4, 4).

    Args:
        x: (dtheta_X [rad], dp_X [m], dtheta_Z [rad], dp_Z [m]), shape (12,); rotations
            applied on the right (in the transform's own frame), translations added.
    """
    X = make_transform(X0[:3, :3] @ rotation_from_rotvec(x[0:3]), X0[:3, 3] + x[3:6])
    Z = make_transform(Z0[:3, :3] @ rotation_from_rotvec(x[6:9]), Z0[:3, 3] + x[9:12])
    return X, Z


def z_from_x(A: np.ndarray, B: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The Z that best fits ``A_i X B_i = Z`` for a given X: the chordal mean of the
    rotations of ``A_i X B_i`` and the mean of their translations [m].

    Args:
        A, B: (N, 4, 4) sample poses; X: (4, 4).
    """
    Zs = A @ X @ B
    return make_transform(project_to_rotation(Zs[:, :3, :3].sum(axis=0)), Zs[:, :3, 3].mean(0))


def refine(
    A: np.ndarray,
    B: np.ndarray,
    W: np.ndarray,
    X0: np.ndarray,
    Z0: np.ndarray,
    loss: str = "linear",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint least squares over (X, Z); returns X, Z and the whitened Jacobian (6N, 12)."""

    def fun(x: np.ndarray) -> np.ndarray:
        X, Z = unpack(x, X0, Z0)
        return np.einsum("nij,nj->ni", W, residuals(A, B, X, Z)).reshape(-1)

    solution = least_squares(
        fun,
        np.zeros(12),
        method="trf",
        loss=loss,
        f_scale=3.0,
        jac="2-point",
        x_scale=np.array([1e-3] * 3 + [1e-3] * 3 + [1e-3] * 3 + [1e-3] * 3),
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=200,
    )
    X, Z = unpack(solution.x, X0, Z0)
    return X, Z, solution.jac


def cramer_rao_bound(
    X_BT: np.ndarray,
    X_CM: np.ndarray,
    X: np.ndarray,
    Z: np.ndarray,
    mount: str = "eye_in_hand",
    noise: NoiseModel | None = None,
) -> np.ndarray:
    """The Cramer-Rao lower bound on the covariance of (X, Z), 12x12, at the given truth.

    Rows/columns: X rotation [rad] (in X's frame), X translation [m], then the same for Z.
    No unbiased estimator has a smaller covariance on samples with this geometry and noise;
    ``sqrt(trace(bound[3:6, 3:6]))`` is the least achievable RMS translation error of X [m].
    """
    noise = noise or NoiseModel()
    A = to_model(mount, X_BT)
    W = whiteners(mount, X_BT, X_CM, X, Z, noise)

    def fun(x: np.ndarray) -> np.ndarray:
        Xx, Zx = unpack(x, X, Z)
        return np.einsum("nij,nj->ni", W, residuals(A, X_CM, Xx, Zx)).reshape(-1)

    h = 1e-7
    J = np.stack([(fun(h * e) - fun(-h * e)) / (2 * h) for e in np.eye(12)], axis=1)
    return np.linalg.inv(J.T @ J)

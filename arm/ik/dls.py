"""Damped least squares: the pose error and the step that every iterative pose solver here takes.

``dq = J^T (J J^T + lambda^2 I)^-1 e`` with ``e = [p_BG - p_BA; log(R_BG R_BA^T)]`` (base-aligned
[m, rad]). Cartesian lines (:mod:`planning.cartesian`), the simulated controller's ``movel``
(:mod:`arm.controller.ursim.linear`) and the workspace spot check
(:mod:`arm.workspace.spot_check`, batched) use these; numeric IK (:mod:`arm.ik.numeric`) is the
compiled Levenberg-Marquardt variant with an adaptive lambda and joint-limit handling.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from arm.transforms import rotvec_from_rotation

if TYPE_CHECKING:
    from arm.model import ArmModel


def pose_error(X_BA: np.ndarray, X_BG: np.ndarray) -> np.ndarray:
    """[p_BG - p_BA; rotation vector of R_BG R_BA^T] [m, rad] in B, shape (6,)."""
    return np.concatenate(
        [X_BG[:3, 3] - X_BA[:3, 3], rotvec_from_rotation(X_BG[:3, :3] @ X_BA[:3, :3].T)]
    )


def dls_step(J: np.ndarray, e: np.ndarray, damping: float) -> np.ndarray:
    """The damped least-squares joint step for Jacobians J (..., 6, n) and errors e (..., 6).

    ``damping`` is lambda [m] (the step stays bounded near singularities); returns (..., n).
    """
    JJt = J @ np.swapaxes(J, -1, -2) + damping**2 * np.eye(J.shape[-2])
    y = np.linalg.solve(JJt, e[..., None])
    return (np.swapaxes(J, -1, -2) @ y)[..., 0]


def converge_to_pose(
    arm: ArmModel,
    q: np.ndarray,
    X_BG: np.ndarray,
    *,
    damping: float,
    iterations: int,
    tolerance: float,
) -> tuple[np.ndarray, bool]:
    """Damped least-squares steps from ``q`` [rad] until the TCP is at ``X_BG``.

    Converged when the position error is below ``tolerance`` [m] and the rotation error below
    ``10 * tolerance`` [rad]; returns (q, converged) after at most ``iterations`` steps.
    """
    q = np.array(q, dtype=float)

    def close(e: np.ndarray) -> bool:
        return bool(np.linalg.norm(e[:3]) < tolerance and np.linalg.norm(e[3:]) < tolerance * 10)

    for _ in range(iterations):
        e = pose_error(arm.fk(q), X_BG)
        if close(e):
            return q, True
        q = q + dls_step(arm.jacobian(q), e, damping)
    return q, close(pose_error(arm.fk(q), X_BG))

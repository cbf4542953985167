"""Batched forward kinematics: (N, 6) joint arrays -> N poses.

Uses the chain constants of :class:`arm.model.ArmModel` (``X_BF = C0 Rz(q1) C1 ... Rz(q6) C6``),
so DH and URDF arms share one kernel.
"""

from __future__ import annotations

import numpy as np

from arm.errors import UnknownName, check_joint_batch
from arm.model import ArmModel


def fk_batch(arm: ArmModel, Q: np.ndarray, frame: str = "tcp") -> np.ndarray:
    """Poses X_B<frame> for many joint vectors.

    Args:
        arm: the arm.
        Q: joint positions [rad], shape (N, 6).
        frame: ``tcp`` or ``flange``.

    Returns:
        shape (N, 4, 4).
    """
    if frame not in ("tcp", "flange"):
        raise UnknownName("frame", frame, ["tcp", "flange"])
    Q = check_joint_batch("Q", Q, arm.dof)
    chain = arm.chain
    n = Q.shape[0]
    X = np.broadcast_to(chain.C[0], (n, 4, 4)).copy()
    c, s = np.cos(Q), np.sin(Q)
    for i in range(arm.dof):
        # X @ Rz(q_i): mix the first two columns, then apply the constant.
        x0 = X[:, :, 0].copy()
        X[:, :, 0] = x0 * c[:, i, None] + X[:, :, 1] * s[:, i, None]
        X[:, :, 1] = -x0 * s[:, i, None] + X[:, :, 1] * c[:, i, None]
        X = X @ chain.C[i + 1]
    if frame == "tcp":
        X = X @ chain.X_FT
    return X

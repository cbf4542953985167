"""``movel`` in the simulated controller: a straight TCP line turned into a joint path.

The line from the current TCP pose to the target (positions interpolated linearly, rotations
along the geodesic) is sampled every ``step`` [m] (and every 0.02 rad of rotation); each sample
is solved by damped least squares from the previous joint solution, so the joint path follows
the arm's current branch as a real UR does. The arm then runs along the samples with a
trapezoidal law on the TCP path length (speed [m/s], acceleration [m/s^2]), slowed so that no
joint exceeds its velocity limit.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from arm.ik.dls import converge_to_pose, pose_error
from arm.model import ArmModel


class LineUnreachable(Exception):
    """The straight line leaves the arm's reach (a real UR raises a protective stop)."""


def _solve(model: ArmModel, q: np.ndarray, X_goal: np.ndarray, tolerance: float) -> np.ndarray:
    q, converged = converge_to_pose(
        model, q, X_goal, damping=1e-3, iterations=30, tolerance=tolerance
    )
    if not converged:
        raise LineUnreachable("no joint solution along the line")
    return q


def line_joint_path(
    model: ArmModel,
    q0: np.ndarray,
    X_goal: np.ndarray,
    *,
    step: float = 0.005,
    tolerance: float = 1e-5,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint samples of the TCP line from FK(q0) to X_goal and their path lengths.

    Returns:
        (Q, s): joint samples [rad], shape (K, 6), and cumulative TCP distance [m], shape (K,).

    Raises:
        LineUnreachable: a sample has no joint solution, or the joints jump between samples.
    """
    X0 = model.fk(q0)
    length = float(np.linalg.norm(X_goal[:3, 3] - X0[:3, 3]))
    angle = float(np.linalg.norm(pose_error(X0, X_goal)[3:]))
    n = max(2, int(np.ceil(max(length / step, angle / 0.02))) + 1)
    rotations = Rotation.from_matrix(np.stack([X0[:3, :3], X_goal[:3, :3]]))
    slerp = Slerp([0.0, 1.0], rotations)
    Q = np.empty((n, 6))
    Q[0] = q0
    q = np.asarray(q0, dtype=float).copy()
    for k, f in enumerate(np.linspace(0.0, 1.0, n)[1:], start=1):
        X = np.eye(4)
        X[:3, :3] = slerp([f]).as_matrix()[0]
        X[:3, 3] = X0[:3, 3] + f * (X_goal[:3, 3] - X0[:3, 3])
        q_next = _solve(model, q, X, tolerance)
        if np.max(np.abs(q_next - q)) > 0.3:
            raise LineUnreachable("the joints jump along the line (a singularity)")
        Q[k] = q = q_next
    s = np.linspace(0.0, length, n) if length > 0 else np.linspace(0.0, angle, n)
    return Q, s

"""Straight-line tool motions (approach and retreat) with joint continuity, certified.

The TCP moves from its pose at ``q_start`` to ``X_BT_goal`` along the straight line (position
linear, rotation by the constant-axis rotation vector). Each waypoint is reached by damped
least-squares steps on the arm Jacobian from the previous joint vector, so the joint path is
continuous (no IK branch switch); a joint jump larger than ``max_joint_step`` between waypoints,
an unreachable waypoint or a joint limit ends the motion with a status. The joint path is then
certified collision-free between its waypoints exactly as :func:`planning.motion.plan_motion`'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput
from arm.ik.dls import converge_to_pose
from arm.transforms import rotation_from_rotvec, rotvec_from_rotation
from planning.collision.checker import CollisionChecker
from planning.motion import MotionPlan


@dataclass(frozen=True)
class CartesianOptions:
    """Options of :func:`cartesian_path`.

    Attributes:
        rotation_step: largest rotation between waypoints [rad].
        max_joint_step: largest joint change between waypoints [rad] (continuity).
        tolerance: position error allowed at each waypoint [m] (rotation: tolerance / 0.1 m).
        damping: damping of the least-squares steps [m].
        iterations: least-squares iterations per waypoint.
    """

    rotation_step: float = 0.05
    max_joint_step: float = 0.2
    tolerance: float = 1e-5
    damping: float = 1e-3
    iterations: int = 30


def follow(
    arm, q: np.ndarray, X_goal: np.ndarray, opt: CartesianOptions
) -> tuple[np.ndarray, bool]:
    """Damped least-squares from ``q`` to the pose ``X_goal``; returns (q, converged)."""
    return converge_to_pose(
        arm, q, X_goal, damping=opt.damping, iterations=opt.iterations, tolerance=opt.tolerance
    )


#: Joint-limit slack [rad] for the start of a line (numerical noise of IK solutions).
LIMIT_SLACK = 1e-6


def cartesian_path(
    checker: CollisionChecker,
    q_start: np.ndarray,
    X_BT_goal: np.ndarray,
    *,
    step: float = 0.005,
    options: CartesianOptions | None = None,
) -> MotionPlan:
    """Joint waypoints moving the TCP on the straight line to ``X_BT_goal``, certified.

    Args:
        checker: collision checker of the arm in its scene.
        q_start: start joints [rad], shape (6,).
        X_BT_goal: goal TCP pose in the base frame, shape (4, 4).
        step: largest TCP translation between waypoints [m].
        options: :class:`CartesianOptions`.

    Returns:
        a :class:`MotionPlan` (``ok`` with the path, or a failure status and reason).
    """
    t0 = time.perf_counter()
    opt = options or CartesianOptions()
    arm = checker.arm
    q_start = arm.check_q(q_start, "q_start")
    lo, hi = arm.limits.lower, arm.limits.upper
    outside = np.flatnonzero((q_start < lo - LIMIT_SLACK) | (q_start > hi + LIMIT_SLACK))
    if outside.size:  # degrees passed as radians, usually: no line can start there
        j = int(outside[0])
        raise InvalidInput(
            f"q_start[{j}]",
            float(q_start[j]),
            f"within the joint limits [{lo[j]:.6g}, {hi[j]:.6g}] rad",
        )
    X_goal = np.asarray(X_BT_goal, dtype=float)
    if X_goal.shape != (4, 4) or not np.all(np.isfinite(X_goal)):
        raise InvalidInput("X_BT_goal", X_goal, "a finite 4x4 pose")
    if not step > 0:
        raise InvalidInput("step", step, "a positive length [m]")

    def done(status: str, reason: str = "", path=None, clear=float("nan")) -> MotionPlan:
        return MotionPlan(
            status, reason, path, time.perf_counter() - t0, 0 if path is not None else -1, clear
        )

    pairs = checker.colliding_pairs(q_start)
    if pairs:
        return done("start_in_collision", f"start: {pairs[0][0]} touches {pairs[0][1]}")
    X0 = arm.fk(q_start)
    dp = X_goal[:3, 3] - X0[:3, 3]
    dr = rotvec_from_rotation(X_goal[:3, :3] @ X0[:3, :3].T)
    n = max(1, int(np.ceil(max(np.linalg.norm(dp) / step, np.linalg.norm(dr) / opt.rotation_step))))
    path = [q_start]
    for k in range(1, n + 1):
        s = k / n
        X = np.eye(4)
        X[:3, :3] = rotation_from_rotvec(s * dr) @ X0[:3, :3]
        X[:3, 3] = X0[:3, 3] + s * dp
        q, ok = follow(arm, path[-1], X, opt)
        if not ok:
            return done("no_solution", f"the line leaves the reachable set at {s:.0%} (no IK)")
        if np.max(np.abs(q - path[-1])) > opt.max_joint_step:
            return done("no_solution", f"joint jump at {s:.0%} of the line (near a singularity)")
        if not arm.limits.within(q):
            j = int(np.argmax((q < arm.limits.lower) | (q > arm.limits.upper)))
            return done("no_solution", f"joint {j + 1} leaves its limits at {s:.0%} of the line")
        path.append(q)
    Q = np.array(path)
    if checker.in_collision(Q[-1]):
        pairs = checker.colliding_pairs(Q[-1])
        return done("goal_in_collision", f"goal: {pairs[0][0]} touches {pairs[0][1]}")
    cert = checker.certify_path(Q)
    if not cert.ok:
        return done("no_solution", f"line blocked: {cert.reason}")
    return done("ok", "", Q, cert.min_clearance)

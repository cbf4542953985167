"""The shared damped least-squares step and pose error against independent formulas."""

import numpy as np
from scipy.spatial.transform import Rotation

from arm.ik.dls import converge_to_pose, dls_step, pose_error
from arm.model import load_arm


def test_step_tends_to_the_inverse_and_to_the_scaled_transpose():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 6)) + 3 * np.eye(6)
    e = rng.normal(size=6)
    np.testing.assert_allclose(dls_step(J, e, 1e-8), np.linalg.solve(J, e), rtol=1e-9)
    lam = 1e4  # lambda^2 I dominates: dq -> J^T e / lambda^2
    np.testing.assert_allclose(dls_step(J, e, lam), J.T @ e / lam**2, rtol=1e-6)


def test_batched_step_equals_one_at_a_time():
    rng = np.random.default_rng(4)
    J = rng.normal(size=(5, 6, 6))
    e = rng.normal(size=(5, 6))
    one = np.array([dls_step(J[k], e[k], 0.1) for k in range(5)])
    np.testing.assert_allclose(dls_step(J, e, 0.1), one, rtol=1e-12)


def test_pose_error_matches_scipy_rotation_vector():
    rng = np.random.default_rng(5)
    X_BA, X_BG = np.eye(4), np.eye(4)
    X_BA[:3, :3] = Rotation.random(random_state=1).as_matrix()
    X_BG[:3, :3] = Rotation.random(random_state=2).as_matrix()
    X_BA[:3, 3], X_BG[:3, 3] = rng.normal(size=3), rng.normal(size=3)
    e = pose_error(X_BA, X_BG)
    np.testing.assert_allclose(e[:3], X_BG[:3, 3] - X_BA[:3, 3])
    expected = Rotation.from_matrix(X_BG[:3, :3] @ X_BA[:3, :3].T).as_rotvec()
    np.testing.assert_allclose(e[3:], expected, atol=1e-12)


def test_converges_to_a_reachable_pose_from_nearby():
    arm = load_arm("ur5e")
    q_goal = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    X_BG = arm.fk(q_goal)
    q, ok = converge_to_pose(arm, q_goal + 0.05, X_BG, damping=1e-3, iterations=30, tolerance=1e-6)
    assert ok
    np.testing.assert_allclose(arm.fk(q), X_BG, atol=1e-5)  # Pinocchio FK, not the step's own

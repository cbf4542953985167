"""The fused workspace kernel against independent references: numpy fk_batch and Pinocchio."""

import numpy as np
import pytest

from arm.kinematics import fk_batch
from arm.model import load_arm
from arm.workspace import _kernel, direction_set, fibonacci_sphere


@pytest.fixture(scope="module")
def ur5e():
    return load_arm("ur5e")


def _random_q(arm, n, seed=3):
    rng = np.random.default_rng(seed)
    return arm.limits.lower + (arm.limits.upper - arm.limits.lower) * rng.random((n, 6))


@pytest.mark.parametrize("name", ["ur5e", "aubo_i5"])
def test_kernel_pose_and_axis_match_fk_batch(name):
    arm = load_arm(name)
    Q = _random_q(arm, 500)
    P, A, _ = _kernel.pose_axis_jacobian(Q, arm.chain.C, arm.chain.X_FT)
    X = fk_batch(arm, Q)
    np.testing.assert_allclose(P, X[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(A, X[:, :3, 2], atol=1e-12)


def test_kernel_jacobian_and_manipulability_match_pinocchio(ur5e):
    Q = _random_q(ur5e, 60)
    _, _, J = _kernel.pose_axis_jacobian(Q, ur5e.chain.C, ur5e.chain.X_FT)
    w = _kernel.manipulability_batch(Q, ur5e.chain.C, ur5e.chain.X_FT)
    for k, q in enumerate(Q):
        np.testing.assert_allclose(J[k], ur5e.jacobian(q), atol=1e-10)
        assert w[k] == pytest.approx(ur5e.manipulability(q), rel=1e-7, abs=1e-12)


def test_manipulability_vanishes_at_the_wrist_singularity(ur5e):
    # q5 = 0 aligns the joint 4 and joint 6 axes (UR wrist singularity)
    q = np.array([[0.3, -1.0, 1.2, -0.4, 0.0, 0.7]])
    assert _kernel.manipulability_batch(q, ur5e.chain.C, ur5e.chain.X_FT)[0] < 1e-12


def test_fibonacci_sphere_is_unit_and_balanced():
    v = fibonacci_sphere(150)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=0.01)


def test_cube_map_lookup_agrees_with_exact_nearest_direction():
    dirs = direction_set(100)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(20_000, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    looked_up = np.array([_kernel.direction_bin(x, y, z, dirs.table) for x, y, z in a[:4000]])
    exact = dirs.nearest(a[:4000])
    assert (looked_up == exact).mean() > 0.97
    # where they differ, the looked-up direction is still almost as close
    gap = np.einsum("ij,ij->i", a[:4000], dirs.vectors[exact] - dirs.vectors[looked_up])
    assert gap.max() < 0.01


def test_bit_sets_round_trip():
    dirs = direction_set(130)
    rng = np.random.default_rng(1)
    mask = rng.random((7, 130)) < 0.3
    np.testing.assert_array_equal(dirs.unpack(dirs.pack(mask)), mask)


def test_kernel_matches_roboticstoolbox_on_the_dh_table(ur5e):
    """A third, independent FK (Corke's Robotics Toolbox) from the same standard DH rows."""
    rtb = pytest.importorskip("roboticstoolbox")
    robot = rtb.DHRobot(
        [
            rtb.RevoluteDH(d=j.d, a=j.a, alpha=j.alpha, offset=j.theta_offset)
            for j in ur5e.spec.joints
        ]
    )
    Q = _random_q(ur5e, 50, seed=11)
    P, A, _ = _kernel.pose_axis_jacobian(Q, ur5e.chain.C, ur5e.chain.X_FT)
    for k, q in enumerate(Q):
        X = robot.fkine(q).A
        np.testing.assert_allclose(P[k], X[:3, 3], atol=1e-12)
        np.testing.assert_allclose(A[k], X[:3, 2], atol=1e-12)

"""Forward kinematics against independent references: the MBM UR5 URDF, UR's published UR5e
zero pose, hand-derived standard and modified DH products, and Pinocchio for the batched kernels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from arm._fk_kernel import sincos
from arm.errors import InvalidInput, UnknownName
from arm.kinematics import fk_batch, fk_positions
from arm.model import load_arm
from arm.spec import spec_from_dict
from arm.transforms import rotation_from_rotvec

MBM_UR5 = (
    Path(__file__).resolve().parents[2] / "shared/benchmarks/mbm-ur5/ur5.urdf"
)  # ../shared beside the checkout


def _spec(convention: str, rows: list[dict], tool: dict | None = None) -> dict:
    zero = {"d": 0.0, "a": 0.0, "alpha": 0.0}
    joints = [
        {**zero, **row, "limits": [-6, 6], "max_velocity": 3, "max_acceleration": 6}
        for row in rows + [{}] * (6 - len(rows))
    ]
    spec = {"name": "hand", "convention": convention, "units": {"length": "m", "angle": "rad"},
            "joints": joints}  # fmt: skip
    if tool:
        spec["tool"] = tool
    return spec


def test_ur5e_flange_at_zero_matches_published_pose():
    X = load_arm("ur5e").fk(np.zeros(6), "flange")
    assert X[:3, 3] == pytest.approx([-0.8172, -0.2329, 0.0628], abs=1e-12)


def test_standard_dh_two_joints_by_hand():
    # joint 1: d 0.3, a 0.2, alpha pi/2; joint 2: d 0.1, a 0.5, alpha 0; the rest zero.
    spec = _spec("standard", [{"d": 0.3, "a": 0.2, "alpha": np.pi / 2}, {"d": 0.1, "a": 0.5}])
    arm = load_arm(spec_from_dict(spec))
    q1, q2 = 0.3, -0.7
    c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    # T1 = [[c1, 0, s1, a1 c1], [s1, 0, -c1, a1 s1], [0, 1, 0, d1]]
    # T2 = [[c2, -s2, 0, a2 c2], [s2, c2, 0, a2 s2], [0, 0, 1, d2]]
    R = np.array([[c1 * c2, -c1 * s2, s1], [s1 * c2, -s1 * s2, -c1], [s2, c2, 0.0]])
    p = np.array(
        [
            c1 * 0.5 * c2 + s1 * 0.1 + 0.2 * c1,
            s1 * 0.5 * c2 - c1 * 0.1 + 0.2 * s1,
            0.5 * s2 + 0.3,
        ]
    )
    X = arm.fk(np.array([q1, q2, 0, 0, 0, 0]), "flange")
    assert np.allclose(X[:3, :3], R, atol=1e-14) and np.allclose(X[:3, 3], p, atol=1e-14)
    assert np.allclose(fk_batch(arm, [[q1, q2, 0, 0, 0, 0]], "flange")[0], X, atol=1e-14)


def test_modified_dh_three_joints_by_hand():
    # rows (alpha_{i-1}, a_{i-1}, d_i, offset): (0, 0, 0.3, 0), (pi/2, 0.2, 0.1, 0),
    # (0, 0.5, 0, pi/2); the rest zero.
    rows = [
        {"d": 0.3},
        {"alpha": np.pi / 2, "a": 0.2, "d": 0.1},
        {"a": 0.5, "theta_offset": np.pi / 2},
    ]
    arm = load_arm(spec_from_dict(_spec("modified", rows)))
    q1, q2, q3 = 0.4, 0.9, -0.5
    c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    phi = q3 + np.pi / 2
    Rz1 = np.array([[c1, -s1, 0], [s1, c1, 0], [0, 0, 1]])
    # Rx(pi/2) Rz(q2) = [[c2, -s2, 0], [0, 0, -1], [s2, c2, 0]]; its translation is
    # Rx(pi/2) (0.2, 0, 0) + Rx(pi/2) Rz(q2) (0, 0, 0.1) = (0.2, -0.1, 0)
    R2 = np.array([[c2, -s2, 0], [0, 0, -1], [s2, c2, 0]])
    R3 = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
    x, y, z = 0.2 + 0.5 * c2, -0.1, 0.5 * s2  # frame 3 origin in frame 1
    p = np.array([c1 * x - s1 * y, s1 * x + c1 * y, z + 0.3])
    X = arm.fk(np.array([q1, q2, q3, 0, 0, 0]), "flange")
    assert np.allclose(X[:3, :3], Rz1 @ R2 @ R3, atol=1e-14)
    assert np.allclose(X[:3, 3], p, atol=1e-14)


@pytest.mark.skipif(not MBM_UR5.exists(), reason="MBM UR5 benchmark data absent")
def test_ur5_dh_equals_mbm_urdf_up_to_base_and_tool():
    dh = load_arm("ur5")
    urdf = load_arm(MBM_UR5, tip="tool0")
    assert urdf.dof == 6

    def pose(params):
        X = np.eye(4)
        X[:3, :3] = rotation_from_rotvec(params[:3])
        X[:3, 3] = params[3:]
        return X

    fit_q = np.array(
        [[0.0] * 6, [0.3, -0.8, 1.1, -0.4, 0.9, 0.2], [-1.2, 0.4, -0.6, 2.0, -1.0, 1.4]]
    )

    def residual(x):
        A, B = pose(x[:6]), pose(x[6:])
        return np.concatenate(
            [(urdf.fk(q, "flange") - A @ dh.fk(q, "flange") @ B)[:3].ravel() for q in fit_q]
        )

    best = min(
        (least_squares(residual, np.r_[0, 0, yaw, 0, 0, 0, 0, 0, 0, 0, 0, 0], xtol=1e-15,
                       ftol=1e-15, gtol=1e-15) for yaw in (0.0, np.pi / 2, np.pi, -np.pi / 2)),
        key=lambda r: r.cost,
    )  # fmt: skip
    A, B = pose(best.x[:6]), pose(best.x[6:])
    rng = np.random.default_rng(5)
    for q in rng.uniform(-np.pi, np.pi, (200, 6)):
        diff = urdf.fk(q, "flange") - A @ dh.fk(q, "flange") @ B
        # the URDF rounds pi/2 to 10 digits (1.570796325): agreement to ~1e-9
        assert np.abs(diff[:3, 3]).max() < 1e-8
        assert np.abs(diff[:3, :3]).max() < 1e-8


@pytest.mark.parametrize("name", ["ur5e", "ur5", "aubo_i5", "tooled", "mbm"])
def test_batched_fk_equals_pinocchio(name):
    if name == "mbm":
        if not MBM_UR5.exists():
            pytest.skip("MBM UR5 benchmark data absent")
        arm = load_arm(MBM_UR5, tip="tool0")
    elif name == "tooled":
        rows = [{"d": 0.2, "alpha": 1.2}, {"a": 0.4, "d": 0.05}, {"a": 0.3, "alpha": -0.4},
                {"d": 0.1, "alpha": 1.5}, {"d": 0.1, "alpha": -1.5}, {"d": 0.08}]  # fmt: skip
        tool = {"xyz": [0.01, -0.02, 0.15], "rpy": [0.3, -0.2, 1.0]}
        arm = load_arm(spec_from_dict(_spec("modified", rows, tool)))
    else:
        arm = load_arm(name)
    Q = np.random.default_rng(11).uniform(-2 * np.pi, 2 * np.pi, (700, 6))  # > one block
    for frame in ("tcp", "flange"):
        ref = np.array([arm.fk(q, frame) for q in Q])
        assert np.abs(fk_batch(arm, Q, frame) - ref).max() < 1e-13
        assert np.abs(fk_batch(arm, Q, frame, backend="numpy") - ref).max() < 1e-13
        assert np.abs(fk_positions(arm, Q, frame) - ref[:, :3, 3]).max() < 1e-13
    out = np.empty((len(Q), 4, 4))
    assert fk_batch(arm, Q, out=out) is out


def test_sincos_matches_libm():
    x = np.concatenate([np.linspace(-60.0, 60.0, 2_001), np.linspace(-1e6, 1e6, 2_001)])
    got = np.array([sincos(v) for v in x])
    assert np.abs(got[:, 0] - np.sin(x)).max() < 3e-16
    assert np.abs(got[:, 1] - np.cos(x)).max() < 3e-16


def test_huge_angles_use_exact_sin_cos():
    arm = load_arm("ur5e")
    q = np.array([1e7, -3e8, 2.5, 0.1, 1e9, -7.0])
    assert np.allclose(fk_batch(arm, q)[0], arm.fk(q), atol=1e-9)


def test_fk_input_errors():
    arm = load_arm("ur5e")
    with pytest.raises(InvalidInput, match="Q"):
        fk_batch(arm, np.zeros((3, 5)))
    with pytest.raises(InvalidInput, match=r"Q\[1\]"):
        fk_batch(arm, [[0] * 6, [np.nan] * 6])
    with pytest.raises(UnknownName, match="frame"):
        fk_batch(arm, np.zeros((1, 6)), frame="elbow")
    with pytest.raises(InvalidInput, match="out"):
        fk_batch(arm, np.zeros((2, 6)), out=np.empty((3, 4, 4)))
    assert fk_batch(arm, np.zeros((0, 6))).shape == (0, 4, 4)

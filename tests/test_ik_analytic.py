"""Closed-form IK: every solution reproduces the pose (checked with Pinocchio FK), the original
configuration is among the solutions, singular and unreachable cases give values, not NaN."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.errors import InvalidInput
from arm.ik import NumericIkOptions, analytic_solver, ik, ik_batch, ur_geometry
from arm.model import URDF_DIR, load_arm
from arm.spec import spec_from_dict
from arm.transforms import rotation_from_rotvec

ARMS = ("ur5e", "ur5", "aubo_i5")
POSE_TOL = 1e-9  # [m] and [rad]


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    return load_arm(request.param)


def pinocchio_poses(arm, Q: np.ndarray) -> np.ndarray:
    """X_BT for each row of Q by Pinocchio (the independent reference), shape (N, 4, 4)."""
    out = np.empty((len(Q), 4, 4))
    tcp = arm.frame_id("tcp")
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(arm.model, arm.data, q)
        out[k] = arm.data.oMf[tcp].homogeneous
    return out


def pose_errors(X: np.ndarray, X_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error [m] and rotation angle error [rad] between pose stacks (N, 4, 4)."""
    dp = np.linalg.norm(X[:, :3, 3] - X_ref[:, :3, 3], axis=1)
    R = np.einsum("nji,njk->nik", X[:, :3, :3], X_ref[:, :3, :3])
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]])
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)
    angle = np.arctan2(np.linalg.norm(skew, axis=0) / 2, cos)
    return dp, angle


def random_q(arm, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(arm.limits.lower, arm.limits.upper, (n, 6))


def test_shipped_arms_are_recognised_as_ur_type(arm):
    geometry, why = ur_geometry(arm)
    assert geometry is not None, why
    assert ik(arm, arm.fk(np.zeros(6))).solver == "analytic"


def test_ten_thousand_random_configurations(arm):
    """10,000 seeded q within limits: all solutions reproduce the pose, q is among them."""
    Q = random_q(arm, 10_000, seed=2026)
    X = pinocchio_poses(arm, Q)
    batch = ik_batch(arm, X, Q)
    assert batch.solver == "analytic"
    assert np.all(batch.count >= 1)
    assert not np.isnan(batch.solutions[np.arange(8)[None, :] < batch.count[:, None]]).any()
    rows = np.concatenate([batch.solutions[k, : batch.count[k]] for k in range(len(Q))])
    owner = np.repeat(np.arange(len(Q)), batch.count)
    dp, dr = pose_errors(pinocchio_poses(arm, rows), X[owner])
    assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL
    assert np.all(arm.limits.within(rows))
    # with q_ref = q the original configuration is the nearest solution
    nearest = batch.solutions[:, 0, :]
    assert np.abs(nearest - Q).max() < 1e-6


_ARMS: dict = {}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(ARMS))
def test_hypothesis_round_trip(seed, name):
    if name not in _ARMS:
        _ARMS[name] = load_arm(name)
    arm = _ARMS[name]
    q = random_q(arm, 1, seed)[0]
    result = ik(arm, arm.fk(q), q)
    assert result.ok and result.solver == "analytic"
    X = pinocchio_poses(arm, result.solutions)
    dp, dr = pose_errors(X, np.repeat(arm.fk(q)[None], len(X), axis=0))
    assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL
    assert np.abs(result.solutions - q).max(axis=1).min() < 1e-6
    distances = np.linalg.norm(result.solutions - q, axis=1)
    assert np.all(np.diff(distances) >= 0)


def angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest joint difference modulo 2 pi between every row of a and every row of b."""
    d = a[:, None, :] - b[None, :, :]
    return np.abs(np.mod(d + np.pi, 2 * np.pi) - np.pi).max(axis=2)


def test_eight_solutions_match_an_exhaustive_numeric_search():
    """A second method: LM from 300 random starts finds the same 8 configurations."""
    arm = load_arm("ur5e")
    X = np.eye(4)
    X[:3, :3] = rotation_from_rotvec([np.pi, 0, 0])
    X[:3, 3] = (-0.5, -0.2, 0.3)
    closed = ik(arm, X)
    search = ik(arm, X, solver="numeric", options=NumericIkOptions(solutions=8, max_restarts=300))
    assert len(closed) == 8 and len(search) == 8
    gap = angle_gap(closed.solutions, search.solutions)
    assert np.all(gap.min(axis=1) < 1e-6) and np.all(gap.min(axis=0) < 1e-6)
    assert np.all(np.sort(gap, axis=1)[:, 1] > 1e-3)  # the 8 are distinct


def test_each_solution_is_the_representative_nearest_the_reference():
    arm = load_arm("ur5e")  # +-360 deg on most joints: two representatives exist
    q = np.array([0.4, -1.1, 1.3, -1.7, 1.2, 0.3])
    ref = q + np.array([2 * np.pi, -2 * np.pi, 0, 2 * np.pi, 0, -2 * np.pi]) * 0.9
    result = ik(arm, arm.fk(q), ref)
    for row in result.solutions:
        for j in range(6):
            others = row[j] + 2 * np.pi * np.array([-2, -1, 1, 2])
            inside = others[(others >= arm.limits.lower[j]) & (others <= arm.limits.upper[j])]
            assert np.all(np.abs(inside - ref[j]) >= abs(row[j] - ref[j]) - 1e-12)
    assert angle_gap(result.solutions, q[None]).min() < 1e-9
    assert np.all(arm.limits.within(result.solutions))


def test_wrist_singularity_takes_q6_from_reference():
    arm = load_arm("ur5e")
    q = np.array([0.3, -1.0, 1.2, -0.5, 0.0, 0.7])  # q5 = 0: axes 4 and 6 align
    for q6_ref in (0.7, 2.0, -1.0):
        ref = q.copy()
        ref[5] = q6_ref
        result = ik(arm, arm.fk(q), ref)
        assert result.ok
        assert result.solutions[0][5] == pytest.approx(q6_ref, abs=1e-12)
        dp, dr = pose_errors(pinocchio_poses(arm, result.solutions), arm.fk(q)[None])
        assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL


def d4_zero_spec() -> dict:
    """A UR-type arm without the shoulder offset (d4 = 0): the shoulder singularity exists."""
    rows = [
        (0.15, 0.0, 90),
        (0.0, -0.4, 0),
        (0.0, -0.35, 0),
        (0.0, 0.0, 90),
        (0.1, 0.0, -90),
        (0.08, 0.0, 0),
    ]
    joints = [
        {"d": d, "a": a, "alpha": al, "limits": [-360, 360], "max_velocity": 180,
         "max_acceleration": 400}
        for d, a, al in rows
    ]  # fmt: skip
    return {"name": "d4zero", "convention": "standard", "units": {"length": "m", "angle": "deg"},
            "joints": joints}  # fmt: skip


def test_shoulder_singularity_takes_q1_from_reference():
    arm = load_arm(spec_from_dict(d4_zero_spec()))
    assert ur_geometry(arm)[0] is not None
    # Wrist centre on axis 1 (by hand, in the arm plane): its distance from the axis is
    # a2 cos q2 + a3 cos(q2 + q3) + d5 sin(q2 + q3 + q4); make both terms vanish.
    a2, a3, q2 = -0.4, -0.35, -1.2
    q23 = -np.arccos(-a2 * np.cos(q2) / a3)
    q = np.array([0.5, q2, q23 - q2, -q23, 0.7, 0.2])
    p_wrist = arm.fk(q, "link6")[:3, 3]  # joint 6 sits at the wrist centre
    assert np.hypot(p_wrist[0], p_wrist[1]) < 1e-12
    X = arm.fk(q)
    for q1_ref in (0.5, -1.2):
        ref = q.copy()
        ref[0] = q1_ref
        result = ik(arm, X, ref)
        assert result.ok
        assert result.solutions[0][0] == pytest.approx(q1_ref, abs=1e-12)
        dp, dr = pose_errors(pinocchio_poses(arm, result.solutions), X[None])
        assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL


def test_unreachable_pose_says_how_far():
    arm = load_arm("ur5e")
    X = np.eye(4)
    X[:3, 3] = (3.0, 0.0, 0.2)
    result = ik(arm, X)
    assert not result.ok and result.solutions.shape == (0, 6)
    match = re.search(r"([0-9.]+) m beyond reach", result.reason)
    assert match, result.reason
    reach = 0.425 + 0.3922
    # the forearm end is at least 3 - d5 - d6 - hypot(d1, d4) - reach away from reach
    assert 3.0 - reach - 0.5 < float(match.group(1)) < 3.0
    with pytest.raises(Exception, match="beyond reach"):
        _ = result.best


def test_pose_inside_shoulder_cylinder_is_reported():
    arm = load_arm("ur5e")
    X = np.eye(4)
    X[:3, 3] = (0.0, 0.0, 0.3)
    X[:3, :3] = rotation_from_rotvec([np.pi, 0, 0])
    result = ik(arm, X)
    assert not result.ok
    assert "too close to the axis of joint 1" in result.reason


def test_joint_limits_exclude_solutions():
    spec = d4_zero_spec()
    for row in spec["joints"]:
        row["limits"] = [-20, 20]
    arm = load_arm(spec_from_dict(spec))
    q = np.radians([10, -15, 12, 5, 8, -3])
    result = ik(arm, arm.fk(q), q)
    assert result.ok and np.all(arm.limits.within(result.solutions))
    assert np.abs(result.solutions[0] - q).max() < 1e-9
    far = np.radians([170, -15, 12, 5, 8, -3])
    free = load_arm(spec_from_dict(d4_zero_spec()))
    result = ik(arm, free.fk(far))
    assert not result.ok and "outside the joint limits" in result.reason


def test_non_ur_arm_falls_back_to_numeric():
    spec = d4_zero_spec()
    spec["joints"][2]["alpha"] = 20  # axis 4 no longer parallel to axes 2 and 3
    arm = load_arm(spec_from_dict(spec))
    geometry, why = ur_geometry(arm)
    assert geometry is None and "not parallel" in why
    q = np.array([0.2, -0.9, 1.1, -0.6, 0.8, 0.1])
    result = ik(arm, arm.fk(q))
    assert result.solver == "numeric" and result.ok
    with pytest.raises(InvalidInput, match="solver"):
        ik(arm, arm.fk(q), solver="analytic")


def test_mbm_ur5_urdf_is_verified_ur_type():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "shared/benchmarks/mbm-ur5/ur5.urdf"
    if not path.exists():
        pytest.skip("MBM UR5 benchmark data absent")
    arm = load_arm(path, tip="tool0")
    assert analytic_solver(arm) is not None
    q = np.array([0.3, -1.2, 1.0, -1.4, -1.5, 0.4])
    result = ik(arm, arm.fk(q), q)
    assert result.solver == "analytic"
    assert np.abs(result.solutions[0] - q).max() < 1e-9


def test_bad_pose_is_invalid_input():
    arm = load_arm("ur5e")
    with pytest.raises(InvalidInput, match="X_BT"):
        ik(arm, np.full((4, 4), np.nan))
    with pytest.raises(InvalidInput, match="X_BT"):
        ik(arm, 2 * np.eye(4))
    with pytest.raises(InvalidInput, match="q_ref"):
        ik(arm, np.eye(4), q_ref=[0, 0, 0])


@pytest.mark.parametrize("joint, value", [(4, 0.0), (4, 1e-12), (4, 1e-9), (4, np.pi),
                                          (2, 0.0), (2, 1e-12), (2, np.pi)])  # fmt: skip
def test_poses_at_and_near_singularities_are_exact(joint, value):
    """Wrist (q5 = 0, pi) and elbow (q3 = 0, pi) singularities and their neighbourhoods."""
    arm = load_arm("ur5e")
    Q = random_q(arm, 40, seed=joint * 100 + int(value * 1e3))
    Q[:, joint] = value
    X = pinocchio_poses(arm, Q)
    batch = ik_batch(arm, X, Q)
    assert np.all(batch.count >= 1)
    rows = np.concatenate([batch.solutions[k, : batch.count[k]] for k in range(len(Q))])
    owner = np.repeat(np.arange(len(Q)), batch.count)
    dp, dr = pose_errors(pinocchio_poses(arm, rows), X[owner])
    assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL
    if value in (0.0, np.pi):  # exactly singular: q is recovered (q6 or the elbow from q_ref)
        assert angle_gap(batch.solutions[:, 0, :], Q).diagonal().max() < 1e-6


def test_analytic_flange_and_tcp_frames():
    spec = d4_zero_spec()
    spec["tool"] = {"xyz": [0.01, 0, 0.15], "rpy": [0.2, 0, 0.5]}
    arm = load_arm(spec_from_dict(spec))
    q = np.array([0.3, -1.0, 1.2, -0.5, 0.9, 0.7])
    for frame in ("tcp", "flange"):
        result = ik(arm, arm.fk(q, frame), q, frame=frame)
        assert result.solver == "analytic"
        assert np.abs(result.solutions[0] - q).max() < 1e-9
        for s in result.solutions:
            assert np.abs(arm.fk(s, frame) - arm.fk(q, frame)).max() < 1e-9


def test_reference_far_outside_the_limits_still_gives_solutions():
    arm = load_arm("aubo_i5")  # +-175 deg
    q = np.array([0.4, -1.1, 1.3, -1.7, 1.2, 0.3])
    result = ik(arm, arm.fk(q), q + 40 * np.pi)
    assert result.ok and np.all(arm.limits.within(result.solutions))
    assert angle_gap(result.solutions, q[None]).min() < 1e-9


@pytest.mark.parametrize("flipped", [(2,), (0, 3, 5), (0, 1, 2, 3, 4, 5)])
def test_urdf_with_reversed_joint_axes(tmp_path, flipped):
    """A URDF whose joints turn about -z (Pinocchio's unaligned revolute joints) is still
    recognised as UR-type, with the reversed joints as negative signs in the canonical table;
    its FK (batched) and IK agree with Pinocchio."""
    from arm.kinematics import fk_batch

    lines = (URDF_DIR / "ur5.urdf").read_text().splitlines()
    axis_lines = [k for k, line in enumerate(lines) if '<axis xyz="0 0 1"/>' in line]
    for j in flipped:
        lines[axis_lines[j]] = lines[axis_lines[j]].replace('"0 0 1"', '"0 0 -1"')
    path = tmp_path / "ur5_flipped.urdf"
    path.write_text("\n".join(lines) + "\n")
    arm = load_arm(path)
    Q = random_q(arm, 300, seed=len(flipped))
    X = pinocchio_poses(arm, Q)
    assert np.abs(fk_batch(arm, Q) - X).max() < 1e-13
    geometry, why = ur_geometry(arm)
    assert geometry is not None, why
    batch = ik_batch(arm, X, Q)
    assert batch.solver == "analytic" and np.all(batch.count >= 1)
    rows = np.concatenate([batch.solutions[k, : batch.count[k]] for k in range(len(Q))])
    owner = np.repeat(np.arange(len(Q)), batch.count)
    dp, dr = pose_errors(pinocchio_poses(arm, rows), X[owner])
    assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL
    assert np.abs(batch.solutions[:, 0, :] - Q).max() < 1e-6


def test_wrist_centre_on_the_shoulder_cylinder():
    """UR5e with the wrist centre exactly |d4| from axis 1 (the two shoulder branches merge)."""
    arm = load_arm("ur5e")
    a2, a3, q2 = -0.425, -0.3922, -1.0
    q23 = -np.arccos(-a2 * np.cos(q2) / a3)
    q = np.array([0.7, q2, q23 - q2, -q23, 0.8, -0.3])
    p = arm.fk(q, "link6")[:3, 3]  # the wrist centre
    assert np.hypot(p[0], p[1]) == pytest.approx(0.1333, abs=1e-12)
    result = ik(arm, arm.fk(q), q)
    assert result.ok
    dp, dr = pose_errors(pinocchio_poses(arm, result.solutions), arm.fk(q)[None])
    assert dp.max() <= POSE_TOL and dr.max() <= POSE_TOL
    assert np.abs(result.solutions[0] - q).max() < 1e-6

"""hand_eye.frames: SE(3) helpers against hand-built matrices, round trips, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.errors import InvalidInput
from hand_eye import frames


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


angles = st.floats(-math.pi, math.pi, allow_nan=False)
coords = st.floats(-5.0, 5.0, allow_nan=False)


def test_rpy_is_fixed_axis_zyx_product():
    roll, pitch, yaw = 0.3, -0.7, 2.1
    expected = Rz(yaw) @ Ry(pitch) @ Rx(roll)
    np.testing.assert_allclose(frames.rotation_from_rpy([roll, pitch, yaw]), expected, atol=1e-14)
    np.testing.assert_allclose(frames.rpy_from_rotation(expected), [roll, pitch, yaw], atol=1e-12)


def test_quaternion_order_is_xyzw():
    # 90 degrees about z: (x, y, z, w) = (0, 0, sin 45, cos 45)
    q = frames.quat_from_rotation(Rz(math.pi / 2))
    np.testing.assert_allclose(q, [0, 0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-14)
    np.testing.assert_allclose(frames.rotation_from_quat(q), Rz(math.pi / 2), atol=1e-14)


def test_rotvec_matches_axis_angle():
    np.testing.assert_allclose(frames.rotation_from_rotvec([0, 0.5, 0]), Ry(0.5), atol=1e-14)
    np.testing.assert_allclose(frames.rotvec_from_rotation(Rx(-1.2)), [-1.2, 0, 0], atol=1e-12)


def test_compose_invert_apply_against_explicit_arithmetic():
    X_AB = frames.make_transform(Rz(0.4) @ Rx(0.2), [1.0, -2.0, 0.5])
    X_BC = frames.make_transform(Ry(-0.9), [0.1, 0.2, 0.3])
    p_C = np.array([0.3, -0.1, 2.0])
    # p_A = R_AB (R_BC p_C + p_BC) + p_AB, written out by hand
    expected = Rz(0.4) @ Rx(0.2) @ (Ry(-0.9) @ p_C + [0.1, 0.2, 0.3]) + [1.0, -2.0, 0.5]
    np.testing.assert_allclose(frames.apply(frames.compose(X_AB, X_BC), p_C), expected, atol=1e-14)
    np.testing.assert_allclose(frames.invert(X_AB) @ X_AB, np.eye(4), atol=1e-14)
    batch = np.stack([X_AB, X_BC])
    np.testing.assert_allclose(
        frames.invert(batch) @ batch, np.broadcast_to(np.eye(4), (2, 4, 4)), atol=1e-14
    )


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles, coords, coords, coords)
def test_round_trips(roll, pitch, yaw, x, y, z):
    R = frames.rotation_from_rpy([roll, pitch, yaw])
    np.testing.assert_allclose(frames.rotation_from_rpy(frames.rpy_from_rotation(R)), R, atol=1e-12)
    np.testing.assert_allclose(
        frames.rotation_from_quat(frames.quat_from_rotation(R)), R, atol=1e-12
    )
    np.testing.assert_allclose(
        frames.rotation_from_rotvec(frames.rotvec_from_rotation(R)), R, atol=1e-12
    )
    X = frames.make_transform(R, [x, y, z])
    X = frames.check_transform("X", X)
    p = np.array([z, x, y])
    np.testing.assert_allclose(frames.apply(frames.invert(X), frames.apply(X, p)), p, atol=1e-12)


@pytest.mark.parametrize(
    "value, message",
    [
        (np.diag([1.0, 1.0, 1.1, 1.0]), "orthonormal"),
        (np.diag([1.0, -1.0, 1.0, 1.0]), "det"),
        (np.full((4, 4), np.nan), "finite"),
        (np.eye(3), r"shape \(4, 4\)"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], "bottom row"),
    ],
)
def test_check_transform_names_the_field(value, message):
    with pytest.raises(InvalidInput, match=rf"^mount\.X_TC: .*{message}"):
        frames.check_transform("mount.X_TC", value)


def test_hand_eye_imports_no_arm_model_or_planning():
    import subprocess
    import sys

    code = (
        "import sys, hand_eye, hand_eye.synthetic; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('pinocchio', 'planning') "
        "or m == 'arm.model']; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout


@pytest.mark.parametrize(
    "angle", [0.0, 1e-12, 1e-7, 0.3, 2.9, 3.05, math.pi - 1e-5, math.pi - 1e-9]
)
def test_rotvec_matches_scipy_near_zero_and_near_pi(angle):
    # scipy's quaternion route is the independent reference; near pi the axis sign is what a
    # trace/skew formula gets wrong
    from scipy.spatial.transform import Rotation

    axis = np.array([0.3, -0.8, 0.52])
    axis /= np.linalg.norm(axis)
    R = Rotation.from_rotvec(axis * angle).as_matrix()
    np.testing.assert_allclose(frames.rotvec_from_rotation(R), axis * angle, atol=1e-9)
    np.testing.assert_allclose(frames.rotation_from_rotvec(axis * angle), R, atol=1e-14)

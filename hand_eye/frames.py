"""SE(3) helpers in monogram notation: ``X_AB`` is the pose of frame B in frame A (4x4).

Conventions fixed once here:

- Homogeneous 4x4 matrices, active rotations, pre-multiplication: ``X_AC = X_AB @ X_BC`` and
  ``p_AF = X_AB @ p_BF`` (see :func:`apply`).
- Rotation vectors are axis * angle [rad], shape (3,).
- Quaternions are in **(x, y, z, w)** order (scalar last, as scipy), shape (4,), unit norm.
- RPY is (roll, pitch, yaw) [rad] about the fixed x, y, z axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``
  (the URDF convention).

Validation (:func:`check_rotation`, :func:`check_transform`) raises
:class:`arm.errors.InvalidInput` naming the field, so a bad ``X_TC`` in a file reads
``mount.X_TC: got ..., expected an orthonormal rotation (|R^T R - I| <= 1e-06, det +1)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from arm.errors import InvalidInput, numeric_array
from arm.transforms import (  # one implementation of these conversions, shared with arm/
    invert,
    rotation_from_rotvec,
    rotation_from_rpy,
    rotvec_from_rotation,
    rpy_from_rotation,
    skew,
)

#: Largest |R^T R - I| (max abs entry) accepted as orthonormal.
ORTHONORMAL_TOLERANCE = 1e-6

__all__ = [
    "ORTHONORMAL_TOLERANCE",
    "apply",
    "check_rotation",
    "check_transform",
    "compose",
    "invert",
    "make_transform",
    "quat_from_rotation",
    "rotation_angle",
    "rotation_from_quat",
    "rotation_from_rotvec",
    "rotation_from_rpy",
    "rotvec_from_rotation",
    "rotvecs_from_rotations",
    "rpy_from_rotation",
    "skew",
    "transform_from_pq",
]


def _as_array(field: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    array = numeric_array(field, value, f"an array of numbers of shape {shape}")
    if array.shape != shape:
        raise InvalidInput(field, f"shape {array.shape}", f"shape {shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInput(field, value, "finite numbers (no NaN or inf)")
    return array


def check_rotation(field: str, value: Any, tolerance: float = ORTHONORMAL_TOLERANCE) -> np.ndarray:
    """Return ``value`` as a 3x3 rotation matrix, or raise InvalidInput naming ``field``.

    Args:
        field: name used in the error message (``mount.X_TC``).
        value: array-like, shape (3, 3).
        tolerance: largest accepted max-abs entry of ``R^T R - I``.
    """
    R = _as_array(field, value, (3, 3))
    error = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if error > tolerance or np.linalg.det(R) <= 0.0:
        raise InvalidInput(
            field, R, f"an orthonormal rotation (|R^T R - I| <= {tolerance:g}, det +1)"
        )
    return R


def check_transform(field: str, value: Any, tolerance: float = ORTHONORMAL_TOLERANCE) -> np.ndarray:
    """Return ``value`` as a validated 4x4 rigid transform, or raise InvalidInput.

    Checks shape (4, 4), finite entries, bottom row ``[0, 0, 0, 1]`` and an orthonormal
    rotation block with determinant +1.
    """
    X = _as_array(field, value, (4, 4))
    if np.max(np.abs(X[3] - [0.0, 0.0, 0.0, 1.0])) > tolerance:
        raise InvalidInput(field, X[3], "bottom row [0, 0, 0, 1]")
    check_rotation(field, X[:3, :3], tolerance)
    return X


def make_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A 4x4 transform from rotation ``R`` (3, 3) and translation ``p`` (3,) [m]."""
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def compose(*transforms: np.ndarray) -> np.ndarray:
    """The product ``X_AB @ X_BC @ ...`` of 4x4 transforms (left to right)."""
    result = np.eye(4)
    for X in transforms:
        result = result @ X
    return result


def apply(X_AB: np.ndarray, p_B: np.ndarray) -> np.ndarray:
    """Points expressed in A from points in B: ``p_A = R_AB p_B + p_AB``.

    Args:
        X_AB: pose of B in A, shape (4, 4).
        p_B: points in B [m], shape (3,) or (N, 3).

    Returns:
        points in A [m], same shape as ``p_B``.
    """
    p_B = np.asarray(p_B, dtype=float)
    return p_B @ X_AB[:3, :3].T + X_AB[:3, 3]


def rotvecs_from_rotations(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of a batch of rotation matrices (N, 3, 3), fast near identity.

    Uses ``atan2(|v|, (tr R - 1) / 2)`` with v the skew part (accurate up to about 3 rad) and
    falls back to scipy's quaternion route for angles near pi.
    """
    R = np.asarray(R, dtype=float)
    v = 0.5 * np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1
    )
    s = np.linalg.norm(v, axis=1)
    c = 0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0)
    angle = np.arctan2(s, c)
    small = s < 1e-8
    scale = np.where(small, 1.0 + angle**2 / 6.0, angle / np.where(small, 1.0, s))
    out = v * scale[:, None]
    far = angle > 3.0
    if np.any(far):
        out[far] = _scipy_rotation().from_matrix(R[far]).as_rotvec()
    return out


def rotation_angle(R: np.ndarray) -> float:
    """Angle [rad] in [0, pi] of a rotation matrix (3, 3), accurate near 0 and near pi."""
    return float(np.linalg.norm(rotvec_from_rotation(R)))


def quat_from_rotation(R: np.ndarray) -> np.ndarray:
    """Unit quaternion in (x, y, z, w) order, shape (4,), with w >= 0."""
    q = _scipy_rotation().from_matrix(np.asarray(R, dtype=float)).as_quat()
    return q if q[3] >= 0 else -q


def rotation_from_quat(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) from a quaternion in (x, y, z, w) order (normalised here)."""
    q = _as_array("quaternion", quat_xyzw, (4,))
    norm = float(np.linalg.norm(q))
    if norm < 1e-12:
        raise InvalidInput("quaternion", q, "a non-zero quaternion (x, y, z, w)")
    return _scipy_rotation().from_quat(q / norm).as_matrix()


def transform_from_pq(p: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """4x4 transform from a position [m] (3,) and a quaternion (x, y, z, w) (4,)."""
    return make_transform(rotation_from_quat(quat_xyzw), _as_array("position", p, (3,)))


def _scipy_rotation():
    """scipy's ``Rotation`` class, imported on first use (scipy.spatial takes about 0.5 s to
    import: every command-line start would pay it)."""
    from scipy.spatial.transform import Rotation

    return Rotation

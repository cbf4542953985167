"""Elementary homogeneous transforms used to build arms (4x4 numpy arrays, SI units).

Conventions: active rotations, right-handed frames, ``X_AB @ X_BC = X_AC``. RPY is roll about
x, then pitch about y, then yaw about z in the fixed frame: R = Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

import numpy as np


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` [rad] as a 4x4 transform."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` [rad] as a 4x4 transform."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Translation by (x, y, z) [m] as a 4x4 transform."""
    X = np.eye(4)
    X[:3, 3] = (x, y, z)
    return X


def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """3x3 rotation R = Rz(yaw) Ry(pitch) Rx(roll) from ``rpy`` = (roll, pitch, yaw) [rad]."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_rotation(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of a 3x3 rotation, inverse of :func:`rotation_from_rpy`."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put all of the z rotation in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def transform_from_xyz_rpy(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """4x4 transform from a translation [m] and RPY angles [rad]."""
    X = np.eye(4)
    X[:3, :3] = rotation_from_rpy(np.asarray(rpy, dtype=float))
    X[:3, 3] = xyz
    return X


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``[w]x`` (``[w]x v = w x v``) of vectors (..., 3): (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    S = np.zeros(w.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -w[..., 2], w[..., 1]
    S[..., 1, 0], S[..., 1, 2] = w[..., 2], -w[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -w[..., 1], w[..., 0]
    return S


def rotation_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """3x3 rotation from a rotation vector (axis * angle [rad]), Rodrigues' formula.

    Written on the unnormalised vector (sin(a)/a and (1 - cos a)/a^2 factors, their Taylor
    series below 1e-8 rad) so it is smooth at zero, where optimisers differentiate it.
    """
    w = np.asarray(rotvec, dtype=float)
    angle = float(np.sqrt(w @ w))
    K = skew(w)
    if angle < 1e-8:
        return np.eye(3) + K + 0.5 * (K @ K)
    return np.eye(3) + (np.sin(angle) / angle) * K + ((1 - np.cos(angle)) / angle**2) * (K @ K)


def rotvec_from_rotation(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle [rad], angle in [0, pi]) of a 3x3 rotation."""
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(w))  # sin(angle)
    c = (np.trace(R) - 1.0) / 2.0  # cos(angle)
    angle = float(np.arctan2(s, c))
    if angle < 1e-8:
        return w * (1.0 + angle**2 / 6.0)
    if angle < 3.0:
        return w * (angle / s)
    # near pi the skew part vanishes: the axis is the dominant column of (R + I) / 2 = a a^T
    # (up to cos terms), its sign taken from the skew part where that is still measurable
    M = (R + R.T) / 2.0 - c * np.eye(3)
    axis = M[:, int(np.argmax(np.diag(M)))]
    axis = axis / np.linalg.norm(axis)
    if axis @ w < 0.0:
        axis = -axis
    return axis * angle


def invert(X_AB: np.ndarray) -> np.ndarray:
    """``X_BA`` from ``X_AB`` for rigid transforms (R^T, -R^T p), shape (4, 4) or (N, 4, 4)."""
    X_AB = np.asarray(X_AB, dtype=float)
    R_BA = np.swapaxes(X_AB[..., :3, :3], -1, -2)
    out = np.zeros_like(X_AB)
    out[..., :3, :3] = R_BA
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R_BA, X_AB[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def frame_along(p_from: np.ndarray, p_to: np.ndarray) -> np.ndarray:
    """A pose (4x4) at the midpoint of a segment whose local z points from ``p_from`` to ``p_to``.

    The x axis is any unit vector perpendicular to z; a zero-length segment gets z = (0, 0, 1).
    """
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    axis = p_to - p_from
    n = np.linalg.norm(axis)
    z = axis / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = (p_from + p_to) / 2
    return X

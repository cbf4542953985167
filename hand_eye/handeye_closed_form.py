"""Closed-form hand-eye solutions of ``A X = X B`` from relative motions.

The calibration model is ``A_i X B_i = Z`` for every sample i (see :mod:`hand_eye.calibration`);
two samples i, j give the motion pair ``A_ij X = X B_ij`` with ``A_ij = A_j^-1 A_i`` and
``B_ij = B_j B_i^-1``. Three solvers over any set of such pairs:

- :func:`park_martin`: rotation by orthogonal Procrustes on the rotation vectors
  (``alpha_k = R_X beta_k``; Park & Martin 1994), then translation by linear least squares on
  ``(R_A - I) t_X = R_X t_B - t_A``.
- :func:`tsai_lenz`: Tsai & Lenz 1989, rotation from modified Rodrigues vectors by linear least
  squares, translation as above.
- :func:`dual_quaternion`: Daniilidis 1999, rotation and translation together from the null
  space of the stacked dual-quaternion equations.

All need at least two motions with non-parallel rotation axes and do not check for it (on
degenerate motions they return garbage, as OpenCV's do): :func:`hand_eye.calibration.calibrate`
is the guarded entry point. :func:`motion_pairs` builds the pairs (all of them by default, not
only consecutive ones).
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

from arm.errors import InvalidInput
from hand_eye.frames import invert, make_transform

__all__ = [
    "dual_quaternion",
    "motion_pairs",
    "park_martin",
    "project_to_rotation",
    "tsai_lenz",
]


def project_to_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation matrix nearest to ``M`` (3, 3) in the Frobenius norm (SVD, det +1)."""
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


def motion_pairs(
    A: np.ndarray, B: np.ndarray, all_pairs: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Relative motions (A_ij, B_ij) with ``A_ij X = X B_ij``.

    Args:
        A, B: per-sample transforms of ``A_i X B_i = Z``, shape (N, 4, 4).
        all_pairs: every pair i < j (N(N-1)/2 motions); else consecutive pairs only.

    Returns:
        (A_ij, B_ij), each (M, 4, 4).
    """
    n = len(A)
    pairs = (
        itertools.combinations(range(n), 2)
        if all_pairs
        else zip(range(n - 1), range(1, n), strict=True)
    )
    idx = np.array(list(pairs), dtype=int).reshape(-1, 2)
    i, j = idx[:, 0], idx[:, 1]
    A_ij = invert(A[j]) @ A[i]
    B_ij = B[j] @ invert(B[i])
    return A_ij, B_ij


def _translation(A_ij: np.ndarray, B_ij: np.ndarray, R_X: np.ndarray) -> np.ndarray:
    C = (A_ij[:, :3, :3] - np.eye(3)).reshape(-1, 3)
    d = (np.einsum("ij,mj->mi", R_X, B_ij[:, :3, 3]) - A_ij[:, :3, 3]).reshape(-1)
    t, *_ = np.linalg.lstsq(C, d, rcond=None)
    return t


def park_martin(A_ij: np.ndarray, B_ij: np.ndarray) -> np.ndarray:
    """X (4x4) from motion pairs by Park-Martin (Procrustes rotation, least-squares translation).

    Args:
        A_ij, B_ij: motion pairs, shape (M, 4, 4), M >= 2.
    """
    if len(A_ij) < 2:
        raise InvalidInput("motions", len(A_ij), "at least 2 relative motions")
    alpha = Rotation.from_matrix(A_ij[:, :3, :3]).as_rotvec()
    beta = Rotation.from_matrix(B_ij[:, :3, :3]).as_rotvec()
    R_X = project_to_rotation(alpha.T @ beta)
    return make_transform(R_X, _translation(A_ij, B_ij, R_X))


def tsai_lenz(A_ij: np.ndarray, B_ij: np.ndarray) -> np.ndarray:
    """X (4x4) from motion pairs by Tsai-Lenz (modified Rodrigues vectors, 1989).

    With ``P = 2 sin(theta / 2) axis`` of each rotation, solves
    ``[P_A + P_B]x P' = P_B - P_A`` in least squares, then
    ``P_X = 2 P' / sqrt(1 + |P'|^2)`` gives R_X; translation as in :func:`park_martin`.
    """
    if len(A_ij) < 2:
        raise InvalidInput("motions", len(A_ij), "at least 2 relative motions")
    P_A = _modified_rodrigues(A_ij[:, :3, :3])
    P_B = _modified_rodrigues(B_ij[:, :3, :3])
    rows = np.concatenate([_skew(p) for p in P_A + P_B])
    P_prime, *_ = np.linalg.lstsq(rows, (P_B - P_A).reshape(-1), rcond=None)
    P_X = 2.0 * P_prime / np.sqrt(1.0 + P_prime @ P_prime)
    n2 = P_X @ P_X
    R_X = (1.0 - n2 / 2.0) * np.eye(3) + 0.5 * (
        np.outer(P_X, P_X) + np.sqrt(max(4.0 - n2, 0.0)) * _skew(P_X)
    )
    R_X = project_to_rotation(R_X)
    return make_transform(R_X, _translation(A_ij, B_ij, R_X))


def _modified_rodrigues(R: np.ndarray) -> np.ndarray:
    """2 sin(theta / 2) * axis of rotations (M, 3, 3) -> (M, 3)."""
    rotvec = Rotation.from_matrix(R).as_rotvec()
    angle = np.linalg.norm(rotvec, axis=1, keepdims=True)
    scale = np.where(angle > 1e-15, 2.0 * np.sin(angle / 2.0) / np.maximum(angle, 1e-300), 1.0)
    return rotvec * scale


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions in (w, x, y, z) order (internal to this module)."""
    pw, pv = p[0], p[1:]
    qw, qv = q[0], q[1:]
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def _dual_quats(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real and dual parts, (w, x, y, z) each, (M, 4), of the unit dual quaternions of (M, 4, 4)."""
    xyzw = Rotation.from_matrix(X[:, :3, :3]).as_quat()
    real = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    real[real[:, 0] < 0] *= -1.0
    t = X[:, :3, 3]
    # 0.5 * (0, t) * real, Hamilton product written out
    dual = 0.5 * np.concatenate(
        [-(t * real[:, 1:]).sum(1, keepdims=True), real[:, :1] * t + np.cross(t, real[:, 1:])],
        axis=1,
    )
    return real, dual


def _skew_batch(v: np.ndarray) -> np.ndarray:
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def dual_quaternion(A_ij: np.ndarray, B_ij: np.ndarray) -> np.ndarray:
    """X (4x4) from motion pairs by Daniilidis' dual-quaternion method.

    Args:
        A_ij, B_ij: motion pairs, shape (M, 4, 4), M >= 2, with non-parallel rotation axes.
    """
    if len(A_ij) < 2:
        raise InvalidInput("motions", len(A_ij), "at least 2 relative motions")
    a, a_d = _dual_quats(A_ij)
    b, b_d = _dual_quats(B_ij)
    # the same rotation angle: make the scalar parts agree in sign (both are >= 0 already)
    S = np.zeros((len(a), 6, 8))
    S[:, :3, 0] = a[:, 1:] - b[:, 1:]
    S[:, :3, 1:4] = _skew_batch(a[:, 1:] + b[:, 1:])
    S[:, 3:, 0] = a_d[:, 1:] - b_d[:, 1:]
    S[:, 3:, 1:4] = _skew_batch(a_d[:, 1:] + b_d[:, 1:])
    S[:, 3:, 4] = a[:, 1:] - b[:, 1:]
    S[:, 3:, 5:8] = _skew_batch(a[:, 1:] + b[:, 1:])
    _, _, Vt = np.linalg.svd(S.reshape(-1, 8), full_matrices=False)
    v1, v2 = Vt[-2], Vt[-1]
    u1, w1, u2, w2 = v1[:4], v1[4:], v2[:4], v2[4:]
    # lambda1 v1 + lambda2 v2 with |q| = 1 and q . q' = 0: quadratic in s = lambda1 / lambda2.
    a2, a1, a0 = u1 @ w1, u1 @ w2 + u2 @ w1, u2 @ w2
    if abs(a2) > 1e-12:
        disc = max(a1 * a1 - 4 * a2 * a0, 0.0)
        roots = [(-a1 + np.sqrt(disc)) / (2 * a2), (-a1 - np.sqrt(disc)) / (2 * a2)]
        candidates = []
        for s in roots:
            val = s * s * (u1 @ u1) + 2 * s * (u1 @ u2) + u2 @ u2
            candidates.append((val, s))
        val, s = max(candidates)
        lam2 = 1.0 / np.sqrt(val)
        lam1 = s * lam2
    else:  # s^2 term vanishes: either lambda2 = 0 or s = -a0 / a1
        if abs(a1) > 1e-12:
            s = -a0 / a1
            val = s * s * (u1 @ u1) + 2 * s * (u1 @ u2) + u2 @ u2
            lam2 = 1.0 / np.sqrt(val)
            lam1 = s * lam2
        else:
            lam1, lam2 = 1.0 / np.linalg.norm(u1), 0.0
    q = lam1 * u1 + lam2 * u2
    q_d = lam1 * w1 + lam2 * w2
    norm = np.linalg.norm(q)
    q, q_d = q / norm, q_d / norm
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    t = 2.0 * _qmul(q_d, conj)[1:]
    w, x, y, z = q
    R = Rotation.from_quat([x, y, z, w]).as_matrix()
    return make_transform(R, t)

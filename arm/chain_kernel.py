"""The scalar chain kernel: one joint vector through ``X_BT = C0 Rz(q1) C1 ... Rz(q6) C6 X_FT``.

One pass gives the TCP pose and, for free, each joint's axis z_i and origin o_i in the base
frame B, from which the geometric Jacobian ([v; w] in B at the TCP, columns
``[z_i x (p_BT - o_i); z_i]``) follows. Numeric IK and the workspace kernels call these
functions (inlined by numba); the batched, vectorised pose kernel for many configurations is
:mod:`arm._fk_kernel`.

Arrays: ``C`` (dof + 1, 4, 4) chain constants, ``X_FT`` (4, 4) flange -> TCP, ``T`` the top
(3, 4) block of the pose being built (rows of a (4, 4) work as well), ``Z`` and ``P_joint``
(dof, 3) joint axes [-] and origins [m] in B, ``J`` (6, dof).
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def times_constant(T: np.ndarray, M: np.ndarray) -> None:
    """T <- T @ M for a 3x4 top block T and a homogeneous 4x4 M."""
    for r in range(3):
        a0 = T[r, 0]
        a1 = T[r, 1]
        a2 = T[r, 2]
        a3 = T[r, 3]
        T[r, 0] = a0 * M[0, 0] + a1 * M[1, 0] + a2 * M[2, 0]
        T[r, 1] = a0 * M[0, 1] + a1 * M[1, 1] + a2 * M[2, 1]
        T[r, 2] = a0 * M[0, 2] + a1 * M[1, 2] + a2 * M[2, 2]
        T[r, 3] = a0 * M[0, 3] + a1 * M[1, 3] + a2 * M[2, 3] + a3


@nb.njit(cache=True, inline="always")
def chain_pass_trig(
    cs: np.ndarray, sn: np.ndarray, C: np.ndarray, X_FT: np.ndarray, T: np.ndarray,
    Z: np.ndarray, P_joint: np.ndarray,
) -> None:  # fmt: skip
    """T ends as X_BT (top 3x4 block) from cos q and sin q, shapes (dof,); Z, P_joint get the
    joint axes and origins in B."""
    for r in range(3):
        for c in range(4):
            T[r, c] = C[0, r, c]
    dof = cs.shape[0]
    for i in range(dof):
        for r in range(3):
            Z[i, r] = T[r, 2]
            P_joint[i, r] = T[r, 3]
        cq = cs[i]
        sq = sn[i]
        for r in range(3):
            x0 = T[r, 0]
            x1 = T[r, 1]
            T[r, 0] = x0 * cq + x1 * sq
            T[r, 1] = -x0 * sq + x1 * cq
        times_constant(T, C[i + 1])
    times_constant(T, X_FT)


@nb.njit(cache=True, inline="always")
def chain_pass(
    q: np.ndarray, C: np.ndarray, X_FT: np.ndarray, T: np.ndarray, Z: np.ndarray,
    P_joint: np.ndarray,
) -> None:  # fmt: skip
    """As :func:`chain_pass_trig` from joint positions q [rad], shape (dof,)."""
    cs = np.cos(q)
    sn = np.sin(q)
    chain_pass_trig(cs, sn, C, X_FT, T, Z, P_joint)


@nb.njit(cache=True, inline="always")
def fill_jacobian(T: np.ndarray, Z: np.ndarray, P_joint: np.ndarray, J: np.ndarray) -> None:
    """Geometric Jacobian at the TCP in B, rows [v; w], columns [z_i x (p - o_i); z_i]."""
    dof = Z.shape[0]
    for i in range(dof):
        dx = T[0, 3] - P_joint[i, 0]
        dy = T[1, 3] - P_joint[i, 1]
        dz = T[2, 3] - P_joint[i, 2]
        J[0, i] = Z[i, 1] * dz - Z[i, 2] * dy
        J[1, i] = Z[i, 2] * dx - Z[i, 0] * dz
        J[2, i] = Z[i, 0] * dy - Z[i, 1] * dx
        J[3, i] = Z[i, 0]
        J[4, i] = Z[i, 1]
        J[5, i] = Z[i, 2]

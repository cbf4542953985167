"""Compiled kernels for batched FK over chain constants (see :mod:`arm.kinematics`).

The kernel works on blocks of ``BLOCK`` configurations in structure-of-arrays form so that LLVM
vectorises every loop over the block (AVX2 / AVX-512). Sine and cosine are computed in the
same vectorised loops by :func:`sincos`: Cody-Waite reduction by pi/2 (the true pi/2 split
in three parts, the first two with 24-bit mantissas so that k * part is exact for |k| < 2**29)
and Taylor polynomials on [-pi/4, pi/4] to degree 15 (sine) and 16 (cosine), whose truncation
errors are below (pi/4)**17 / 17! < 5e-17; measured max error against libm 1.1e-16 for
|x| <= 1e6. Only FMA contraction is allowed (no reassociation, which would undo the reduction).
"""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
from numba import njit

BLOCK = 256
# FMA contraction only: reassociation would undo the Cody-Waite reduction.
FASTMATH = {"contract", "nsz"}
LARGE_ANGLE = 1e6  # [rad]: beyond this the caller uses numpy's sin/cos instead

_HALF_PI = Decimal("1.57079632679489661923132169163975144209858469968755291")  # true pi/2
_P1 = float(np.float32(np.pi / 2))
_P2 = float(np.float32(float(_HALF_PI - Decimal(_P1))))
_P3 = float(_HALF_PI - Decimal(_P1) - Decimal(_P2))
_TWO_OVER_PI = float(2 / np.pi)
_S = tuple((-1) ** j / math.factorial(2 * j + 1) for j in range(8))
_C = tuple((-1) ** j / math.factorial(2 * j) for j in range(9))
S0, S1, S2, S3, S4, S5, S6, S7 = _S
C0, C1, C2, C3, C4, C5, C6, C7, C8 = _C


@njit(inline="always", fastmath=FASTMATH, cache=True)
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) for |x| < LARGE_ANGLE, error ~1 ulp, branch-free (vectorisable)."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _P1) - k * _P2) - k * _P3
    z = r * r
    s = r * (S0 + z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * (S6 + z * S7)))))))
    c = C0 + z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * (C6 + z * (C7 + z * C8)))))))
    quadrant = int(k)
    odd = (quadrant & 1) == 1
    sn = c if odd else s
    cs = -s if odd else c
    if quadrant & 2:
        sn = -sn
        cs = -cs
    return sn, cs


@njit(fastmath=FASTMATH, cache=True)
def _chain_block(C, Q, start, m, a, sn, cs):
    """Rows 0-2 of X = C0 Rz(q1) C1 ... Rz(q_n) C_n for Q[start:start+m] into a (12, BLOCK)."""
    dof = Q.shape[1]
    for r in range(12):
        v = C[0, r // 4, r % 4]
        for k in range(m):
            a[r, k] = v
    for i in range(dof):
        for k in range(m):  # gather the joint's column first: the sincos loop is contiguous
            cs[k] = Q[start + k, i]
        for k in range(m):
            s_, c_ = sincos(cs[k])
            sn[k] = s_
            cs[k] = c_
        M = C[i + 1]
        m00, m01, m02, m03 = M[0, 0], M[0, 1], M[0, 2], M[0, 3]
        m10, m11, m12, m13 = M[1, 0], M[1, 1], M[1, 2], M[1, 3]
        m20, m21, m22, m23 = M[2, 0], M[2, 1], M[2, 2], M[2, 3]
        for row in range(3):
            r0 = 4 * row
            for k in range(m):
                x0, x1, x2, x3 = a[r0, k], a[r0 + 1, k], a[r0 + 2, k], a[r0 + 3, k]
                c_, s_ = cs[k], sn[k]
                y0 = x0 * c_ + x1 * s_  # X Rz(q): mix the first two columns
                y1 = x1 * c_ - x0 * s_
                a[r0, k] = y0 * m00 + y1 * m10 + x2 * m20
                a[r0 + 1, k] = y0 * m01 + y1 * m11 + x2 * m21
                a[r0 + 2, k] = y0 * m02 + y1 * m12 + x2 * m22
                a[r0 + 3, k] = y0 * m03 + y1 * m13 + x2 * m23 + x3


@njit(fastmath=FASTMATH, cache=True)
def fk_poses(C: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
    """out[k] = X (4, 4) for every row of Q (N, dof); C has shape (dof + 1, 4, 4)."""
    n = Q.shape[0]
    a = np.empty((12, BLOCK))
    sn = np.empty(BLOCK)
    cs = np.empty(BLOCK)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        _chain_block(C, Q, start, m, a, sn, cs)
        for k in range(m):
            o = out[start + k]
            for r in range(12):
                o[r // 4, r % 4] = a[r, k]
            o[3, 0] = 0.0
            o[3, 1] = 0.0
            o[3, 2] = 0.0
            o[3, 3] = 1.0


@njit(fastmath=FASTMATH, cache=True)
def fk_points(C: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
    """out[k] = translation (3,) of X for every row of Q (N, dof)."""
    n = Q.shape[0]
    a = np.empty((12, BLOCK))
    sn = np.empty(BLOCK)
    cs = np.empty(BLOCK)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        _chain_block(C, Q, start, m, a, sn, cs)
        for k in range(m):
            out[start + k, 0] = a[3, k]
            out[start + k, 1] = a[7, k]
            out[start + k, 2] = a[11, k]

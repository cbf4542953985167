"""Closed-form IK of UR-type arms: all (up to 8) solutions, single pose or batched.

Works on the canonical table of :mod:`arm.ik.geometry` (standard DH, alpha = (pi/2, 0, 0, pi/2,
-pi/2, 0), lengths d1, a2, a3, d4, d5). With n = (sin th1, -cos th1, 0) the common direction of
axes 2-4 in DH frame 0 and p the wrist centre (DH frame 6 origin):

- th1: p . n = d4, two branches th1 = phi + asin(d4 / r) and phi + pi - asin(d4 / r);
- th5, th6: n in frame 6 is (sin th5 cos th6, -sin th5 sin th6, cos th5), so
  th5 = atan2(+-hypot(x6 . n, y6 . n), z6 . n) (two branches; atan2 rather than acos keeps
  full accuracy near the singularity) and th6 = atan2(-y6 . n, x6 . n) / sin th5's sign;
  th6 is free when sin th5 = 0 (wrist singularity: taken from the reference configuration);
- th2, th3, th4: the planar 2R arm in DH frame 1 (elbow up / down) and th2 + th3 + th4 from the
  orientation of frame 4.

Every solution is converted to joint values, moved by multiples of 2 pi to the representative
nearest the reference q inside the joint limits (dropped when none is inside), deduplicated
(equal modulo 2 pi within DUPLICATE_TOL: the two elbow branches of a stretched arm, the two
wrist branches at a wrist singularity) and sorted by distance to the reference. Kernels are
numba-compiled (cache=True).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from arm.ik.geometry import UrGeometry
from arm.transforms import invert

# Status codes of one pose.
OK = 0
NEAR_AXIS1 = 1  # wrist centre closer to axis 1 than |d4|
TOO_FAR = 2  # beyond the stretched arm
TOO_CLOSE = 3  # inside the folded arm's inner radius
OUT_OF_LIMITS = 4  # solutions exist but none is inside the joint limits
INVALID_POSE = -1  # the target is not a finite rigid transform

REACH_TOL = 1e-10  # [m]: slack before a pose counts as out of reach
SINGULAR_TOL = 1e-10  # |sin th5| (or r for th1) below which the angle is free
DUPLICATE_TOL = 1e-7  # [rad]: solutions closer than this (modulo 2 pi) are one
RIGID_TOL = 1e-6  # largest |R^T R - I| entry accepted for a target rotation
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _matmul(A, B, out):
    for i in range(3):
        for j in range(4):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
        out[i, 3] += A[i, 3]
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@njit(cache=True)
def _wrap(value, ref, lo, hi):
    """The 2 pi representative of ``value`` nearest ``ref`` within [lo, hi], or NaN."""
    w = value + TWO_PI * math.floor((ref - value) / TWO_PI + 0.5)
    tol = 1e-12
    if w < lo - tol:  # the nearest representative inside is the lowest one above lo
        w += TWO_PI * math.ceil((lo - tol - w) / TWO_PI)
    elif w > hi + tol:  # ... or the highest one below hi
        w -= TWO_PI * math.ceil((w - hi - tol) / TWO_PI)
    if w < lo - tol or w > hi + tol:
        return math.nan
    return min(max(w, lo), hi)


@njit(cache=True)
def _solve_pose(X_06, par, sign, offset, lower, upper, q_ref, out, work, vec):
    """All solutions of one pose X_06 (DH frame 6 in DH frame 0).

    Writes up to 8 joint vectors into ``out`` (8, 6) sorted by distance to ``q_ref`` and returns
    (count, status, excess [m]).
    """
    d1, a2, a3, d4, d5 = par[0], par[1], par[2], par[3], par[4]
    px, py = X_06[0, 3], X_06[1, 3]
    r = math.sqrt(px * px + py * py)
    A, B, T = work[0], work[1], work[2]
    th, dist, row = vec[0], vec[1], vec[2]
    count = 0
    found_any = False
    best_excess = math.inf
    status = OK
    if r < abs(d4) - REACH_TOL:
        return 0, NEAR_AXIS1, abs(d4) - r
    th1_ref = sign[0] * q_ref[0] + offset[0]
    th6_ref = sign[5] * q_ref[5] + offset[5]
    if r < SINGULAR_TOL:  # shoulder singularity (d4 = 0, wrist centre on axis 1): th1 free
        th1s = (th1_ref, th1_ref + math.pi)
    else:
        phi = math.atan2(py, px)
        s = math.asin(min(max(d4 / r, -1.0), 1.0))
        th1s = (phi + s, phi + math.pi - s)
    reach_out = abs(a2) + abs(a3)
    reach_in = abs(abs(a2) - abs(a3))
    for b1 in range(2):
        th1 = th1s[b1]
        s1, c1 = math.sin(th1), math.cos(th1)
        # n = (s1, -c1, 0): axes 2-4 in frame 0
        c5 = X_06[0, 2] * s1 - X_06[1, 2] * c1
        xn = X_06[0, 0] * s1 - X_06[1, 0] * c1
        yn = X_06[0, 1] * s1 - X_06[1, 1] * c1
        s5_abs = math.sqrt(xn * xn + yn * yn)  # |sin th5|, accurate near the singularity
        for b5 in range(2):
            s5 = s5_abs if b5 == 0 else -s5_abs
            th5 = math.atan2(s5, c5)
            if s5_abs < SINGULAR_TOL:
                th6 = th6_ref
            elif b5 == 0:
                th6 = math.atan2(-yn, xn)
            else:
                th6 = math.atan2(yn, -xn)
            # T14 = T01^-1 T06 T56^-1 T45^-1
            # T01^-1 = Rx(-pi/2) Tz(-d1) Rz(-th1)
            for j in range(4):
                u = c1 * X_06[0, j] + s1 * X_06[1, j]
                v = -s1 * X_06[0, j] + c1 * X_06[1, j]
                w = X_06[2, j]
                if j == 3:
                    w -= d1
                # Rx(-pi/2): (x, y, z) -> (x, z, -y)
                A[0, j] = u
                A[1, j] = w
                A[2, j] = -v
                A[3, j] = 1.0 if j == 3 else 0.0
            # B = T56^-1 T45^-1 = Rz(-th6) Rx(pi/2) Tz(-d5) Rz(-th5)
            c6, s6 = math.cos(th6), math.sin(th6)
            c5v = math.cos(th5)
            for i in range(4):
                for j in range(4):
                    B[i, j] = 0.0
            # Rx(pi/2) Tz(-d5) Rz(-th5): rows of Rz(-th5) = [[c5, s5], [-s5, c5]]
            # M = Rx(pi/2) @ [Rz(-th5) with translation (0, 0, -d5)]
            # Rz(-th5) rows: (c5, s5, 0), (-s5, c5, 0), (0, 0, 1); t = (0, 0, -d5)
            # Rx(pi/2) maps rows (r0, r1, r2) -> (r0, -r2, r1)
            M00, M01, M02, M03 = c5v, s5, 0.0, 0.0
            M10, M11, M12, M13 = 0.0, 0.0, -1.0, d5
            M20, M21, M22, M23 = -s5, c5v, 0.0, 0.0
            # Rz(-th6) rows: (c6, s6, 0), (-s6, c6, 0), (0, 0, 1)
            B[0, 0] = c6 * M00 + s6 * M10
            B[0, 1] = c6 * M01 + s6 * M11
            B[0, 2] = c6 * M02 + s6 * M12
            B[0, 3] = c6 * M03 + s6 * M13
            B[1, 0] = -s6 * M00 + c6 * M10
            B[1, 1] = -s6 * M01 + c6 * M11
            B[1, 2] = -s6 * M02 + c6 * M12
            B[1, 3] = -s6 * M03 + c6 * M13
            B[2, 0], B[2, 1], B[2, 2], B[2, 3] = M20, M21, M22, M23
            B[3, 3] = 1.0
            # T = A @ B (both rigid): T14
            for i in range(3):
                for j in range(4):
                    T[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
                T[i, 3] += A[i, 3]
            # T is B^-1 ... careful: the product order is A @ B with B = (T45 T56)^-1
            qx, qy = T[0, 3], T[1, 3]
            rho = math.sqrt(qx * qx + qy * qy)
            if rho > reach_out + REACH_TOL:
                best_excess = min(best_excess, rho - reach_out)
                status = TOO_FAR
                continue
            if rho < reach_in - REACH_TOL:
                if status != TOO_FAR:
                    status = TOO_CLOSE
                best_excess = min(best_excess, reach_in - rho)
                continue
            c3 = (rho * rho - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            c3 = min(max(c3, -1.0), 1.0)
            th234 = math.atan2(T[1, 0], T[0, 0])
            for b3 in range(2):
                th3 = math.acos(c3) if b3 == 0 else -math.acos(c3)
                s3 = math.sin(th3)
                th2 = math.atan2(qy, qx) - math.atan2(a3 * s3, a2 + a3 * c3)
                th[0], th[1], th[2] = th1, th2, th3
                th[3], th[4], th[5] = th234 - th2 - th3, th5, th6
                found_any = True
                ok = True
                for j in range(6):
                    q = sign[j] * (th[j] - offset[j])
                    w = _wrap(q, q_ref[j], lower[j], upper[j])
                    if math.isnan(w):
                        ok = False
                        break
                    out[count, j] = w
                if not ok:
                    continue
                duplicate = False
                for k in range(count):
                    diff = 0.0
                    for j in range(6):
                        dj = out[k, j] - out[count, j]
                        dj -= TWO_PI * math.floor(dj / TWO_PI + 0.5)
                        diff = max(diff, abs(dj))
                    if diff < DUPLICATE_TOL:
                        duplicate = True
                        break
                if not duplicate:
                    count += 1
    if count == 0:
        if found_any:
            return 0, OUT_OF_LIMITS, 0.0
        return 0, status, best_excess
    # insertion sort by distance to q_ref
    for k in range(count):
        acc = 0.0
        for j in range(6):
            e = out[k, j] - q_ref[j]
            acc += e * e
        dist[k] = acc
    for k in range(1, count):
        dk = dist[k]
        for j in range(6):
            row[j] = out[k, j]
        m = k - 1
        while m >= 0 and dist[m] > dk:
            dist[m + 1] = dist[m]
            for j in range(6):
                out[m + 1, j] = out[m, j]
            m -= 1
        dist[m + 1] = dk
        for j in range(6):
            out[m + 1, j] = row[j]
    return count, OK, 0.0


@njit(cache=True)
def _to_frame0(X_0B, X_BT, X_T6, X_06, tmp):
    _matmul(X_0B, X_BT, tmp)
    _matmul(tmp, X_T6, X_06)


@njit(cache=True)
def _pose_invalid(X):
    """True unless X is a finite rigid transform (rotation orthonormal to RIGID_TOL)."""
    for i in range(4):
        for j in range(4):
            if not math.isfinite(X[i, j]):
                return True
    last = max(abs(X[3, 0]), abs(X[3, 1]), abs(X[3, 2]), abs(X[3, 3] - 1.0))
    if last > 1e-12:
        return True
    for i in range(3):
        for j in range(3):
            dot = X[0, i] * X[0, j] + X[1, i] * X[1, j] + X[2, i] * X[2, j]
            if abs(dot - (1.0 if i == j else 0.0)) > RIGID_TOL:
                return True
    det = (
        X[0, 0] * (X[1, 1] * X[2, 2] - X[1, 2] * X[2, 1])
        - X[0, 1] * (X[1, 0] * X[2, 2] - X[1, 2] * X[2, 0])
        + X[0, 2] * (X[1, 0] * X[2, 1] - X[1, 1] * X[2, 0])
    )
    return det < 0.0


@njit(cache=True)
def _solve_one(frames, table, X_BT, q_ref, out):
    if _pose_invalid(X_BT):
        return 0, INVALID_POSE, 0.0
    work = np.zeros((5, 4, 4))
    vec = np.empty((3, 8))
    X_06, tmp = work[3], work[4]
    _to_frame0(frames[0], X_BT, frames[1], X_06, tmp)
    return _solve_pose(
        X_06, table[0], table[1], table[2], table[3], table[4], q_ref, out, work, vec
    )


@njit(cache=True)
def _solve_many(frames, table, X_BT, Q_ref, out, count, status, excess):
    work = np.zeros((5, 4, 4))
    vec = np.empty((3, 8))
    X_06, tmp = work[3], work[4]
    n = X_BT.shape[0]
    one_ref = Q_ref.shape[0] == 1
    for k in range(n):
        if _pose_invalid(X_BT[k]):
            count[k] = 0
            status[k] = INVALID_POSE
            excess[k] = 0.0
            continue
        _to_frame0(frames[0], X_BT[k], frames[1], X_06, tmp)
        ref = Q_ref[0] if one_ref else Q_ref[k]
        c, s, e = _solve_pose(
            X_06, table[0], table[1], table[2], table[3], table[4], ref, out[k], work, vec
        )
        count[k] = c
        status[k] = s
        excess[k] = e


@dataclass(frozen=True)
class AnalyticSolver:
    """The closed-form solver bound to one arm's verified UR-type geometry and one frame.

    Build with :meth:`for_frame`; call :meth:`solve` (one pose) or :meth:`solve_batch`.

    Attributes:
        frames: (X_0B, X_T6) stacked, shape (2, 4, 4): base -> DH frame 0 inverse, and the
            target frame -> DH frame 6.
        table: rows (d1, a2, a3, d4, d5, 0) [m], sign, theta offset [rad], lower and upper
            joint limits [rad], shape (5, 6).
    """

    frames: np.ndarray
    table: np.ndarray

    @classmethod
    def for_frame(
        cls, geometry: UrGeometry, X_FT: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> AnalyticSolver:
        """Solver for the frame T = F * X_FT (pass identity for the flange)."""
        X_6T = geometry.X_6F @ X_FT
        frames = np.ascontiguousarray(np.stack([invert(geometry.X_B0), invert(X_6T)]))
        table = np.ascontiguousarray(
            np.stack(
                [np.r_[geometry.params, 0.0], geometry.sign, geometry.theta_offset, lower, upper]
            ),
            dtype=float,
        )
        return cls(frames=frames, table=table)

    def solve(self, X_BT: np.ndarray, q_ref: np.ndarray) -> tuple[np.ndarray, int, float]:
        """All solutions for one pose.

        Args:
            X_BT: target pose, shape (4, 4), float64.
            q_ref: reference joint positions [rad], shape (6,), float64.

        Returns:
            (solutions (K, 6) sorted by distance to q_ref, status code, excess [m]) where
            excess is how far the pose lies beyond reach when K = 0 (see the status codes;
            INVALID_POSE when X_BT is not a finite rigid transform).
        """
        out = np.empty((8, 6))
        count, status, excess = _solve_one(self.frames, self.table, X_BT, q_ref, out)
        return out[:count], status, excess

    def solve_batch(
        self, X_BT: np.ndarray, Q_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """All solutions for N poses.

        Args:
            X_BT: target poses, shape (N, 4, 4).
            Q_ref: reference joint positions [rad], shape (6,) or (N, 6).

        Returns:
            (Q (N, 8, 6) with the first count[k] rows valid for pose k and NaN after,
            count (N,) int, status (N,) int, excess (N,) [m]).
        """
        X_BT = np.ascontiguousarray(X_BT, dtype=float)
        Q_ref = np.ascontiguousarray(np.atleast_2d(Q_ref), dtype=float)
        n = X_BT.shape[0]
        out = np.full((n, 8, 6), np.nan)
        count = np.zeros(n, dtype=np.int64)
        status = np.zeros(n, dtype=np.int64)
        excess = np.zeros(n)
        _solve_many(self.frames, self.table, X_BT, Q_ref, out, count, status, excess)
        return out, count, status, excess


def describe_status(status: int, excess: float) -> str:
    """One-line reason for a status code of the analytic solver."""
    if status == OK:
        return "ok"
    if status == NEAR_AXIS1:
        return f"no solution: wrist centre {excess:.4g} m too close to the axis of joint 1"
    if status == TOO_FAR:
        return f"no solution: pose {excess:.4g} m beyond reach"
    if status == TOO_CLOSE:
        return f"no solution: pose {excess:.4g} m inside the arm's inner reach"
    return "no solution: every solution is outside the joint limits"

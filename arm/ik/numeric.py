"""Numeric IK for any 6-joint chain: Levenberg-Marquardt on the chain constants, with restarts.

The chain is ``X_BT = C0 Rz(q1) C1 ... Rz(q6) C6 X_FT`` (:class:`arm.model.ChainConstants`); the
kernel computes the pose and the geometric Jacobian ([v; w] in base axes at the TCP) in one pass,
takes damped Gauss-Newton steps ``dq = J^T (J J^T + lambda I)^-1 e`` on the error
``e = [p_target - p; log(R_target R^T)]``, accepts a step only when it lowers the error (raising
lambda otherwise) and clips every iterate to the joint limits. The first start is the reference
configuration, the others are drawn uniformly inside the limits from a seeded generator, so a
result depends only on its inputs and the seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from arm import chain_kernel
from arm.chain_kernel import chain_pass, fill_jacobian
from arm.errors import InvalidInput
from arm.ik import analytic as _analytic
from arm.ik.analytic import _wrap
from arm.numba_cache import refresh

# The kernels compile analytic._wrap and the chain pass in (see arm.numba_cache).
refresh(__file__, [_analytic, chain_kernel])


@dataclass(frozen=True)
class NumericIkOptions:
    """Options of the numeric solver.

    Attributes:
        tol_position: converged when the position error is below this [m].
        tol_rotation: ... and the rotation error below this [rad].
        max_iterations: LM iterations per start.
        max_restarts: random starts after the reference one.
        solutions: stop after this many distinct solutions (1 = the first found).
        step_limit: largest joint step per iteration [rad].
    """

    tol_position: float = 1e-9
    tol_rotation: float = 1e-9
    max_iterations: int = 40
    max_restarts: int = 100
    solutions: int = 1
    step_limit: float = 0.4

    def __post_init__(self) -> None:
        for name in ("tol_position", "tol_rotation", "step_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidInput(f"NumericIkOptions.{name}", value, "a positive number")
        for name, least in (("max_iterations", 1), ("max_restarts", 0), ("solutions", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidInput(f"NumericIkOptions.{name}", value, f"an integer >= {least}")


@njit(cache=True)
def _pose_jacobian(C, X_FT, q, X, J):
    """Pose X (4, 4) of the TCP and its Jacobian J (6, 6) at q."""
    n = q.shape[0]
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    chain_pass(q, C, X_FT, X, axes, origins)
    X[3, 0], X[3, 1], X[3, 2], X[3, 3] = 0.0, 0.0, 0.0, 1.0
    fill_jacobian(X, axes, origins, J)


@njit(cache=True)
def _error(X_target, X, e):
    """e = [p_target - p; log(R_target R^T)] and returns (|e_p| [m], |e_r| [rad])."""
    for r in range(3):
        e[r] = X_target[r, 3] - X[r, 3]
    # R_err = R_t R^T
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = X_target[i, 0] * X[j, 0] + X_target[i, 1] * X[j, 1] + X_target[i, 2] * X[j, 2]
    wx, wy, wz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    cos_a = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5, -1.0), 1.0)
    sin2 = math.sqrt(wx * wx + wy * wy + wz * wz)  # 2 sin(angle)
    angle = math.atan2(0.5 * sin2, cos_a)
    if sin2 < 1e-12 and cos_a > 0:
        k = 0.5
        e[3], e[4], e[5] = k * wx, k * wy, k * wz
    elif cos_a < -0.99:  # near pi: axis from the symmetric part
        best = 0
        for i in range(3):
            if R[i, i] > R[best, best]:
                best = i
        ax = np.empty(3)
        for i in range(3):
            ax[i] = 0.5 * (R[best, i] + R[i, best])
        ax[best] = 0.5 * (R[best, best] + 1.0)
        norm = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        if ax[0] * wx + ax[1] * wy + ax[2] * wz < 0:
            norm = -norm
        for i in range(3):
            e[3 + i] = ax[i] / norm * angle
    else:
        k = angle / sin2
        e[3], e[4], e[5] = k * wx, k * wy, k * wz
    ep = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
    return ep, angle


@njit(cache=True)
def _solve6(A, b, x):
    """Solve A x = b for a symmetric positive definite 6x6 A (Cholesky)."""
    L = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(max(acc, 1e-300))
            else:
                L[i, j] = acc / L[j, j]
    y = np.empty(6)
    for i in range(6):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(5, -1, -1):
        acc = y[i]
        for k in range(i + 1, 6):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]


@njit(cache=True)
def _lm(C, X_FT, X_target, q0, lower, upper, tol_p, tol_r, max_iter, step_limit, q_out):
    """One LM run from q0; writes the final q into q_out; returns (converged, e_p, e_r, iters)."""
    n = q0.shape[0]
    q = q0.copy()
    X = np.empty((4, 4))
    J = np.empty((6, n))
    e = np.empty(6)
    e_new = np.empty(6)
    A = np.empty((6, 6))
    y = np.empty(6)
    dq = np.empty(n)
    q_new = np.empty(n)
    free = np.ones(n, dtype=np.bool_)
    lam = 1e-3
    _pose_jacobian(C, X_FT, q, X, J)
    ep, er = _error(X_target, X, e)
    cost = ep * ep + er * er
    it = 0
    while it < max_iter:
        if ep < tol_p and er < tol_r:
            q_out[:] = q
            return True, ep, er, it
        it += 1
        # Active set: a joint at a limit whose step points outward is frozen and the step
        # is recomputed without it (at most one extra pass).
        for k in range(n):
            free[k] = True
        for attempt in range(2):
            for i in range(6):
                for j in range(6):
                    acc = 0.0
                    for k in range(n):
                        if free[k]:
                            acc += J[i, k] * J[j, k]
                    A[i, j] = acc
                A[i, i] += lam
            _solve6(A, e, y)
            frozen = False
            for k in range(n):
                acc = 0.0
                if free[k]:
                    for i in range(6):
                        acc += J[i, k] * y[i]
                dq[k] = acc
                if (q[k] <= lower[k] and acc < 0) or (q[k] >= upper[k] and acc > 0):
                    if free[k] and attempt == 0:
                        free[k] = False
                        frozen = True
            if not frozen:
                break
        biggest = 0.0
        for k in range(n):
            biggest = max(biggest, abs(dq[k]))
        scale = step_limit / biggest if biggest > step_limit else 1.0
        for k in range(n):
            q_new[k] = min(max(q[k] + scale * dq[k], lower[k]), upper[k])
        _pose_jacobian(C, X_FT, q_new, X, J)
        ep_new, er_new = _error(X_target, X, e_new)
        cost_new = ep_new * ep_new + er_new * er_new
        if cost_new < cost:
            q[:] = q_new
            e[:] = e_new
            ep, er, cost = ep_new, er_new, cost_new
            lam = max(lam * 0.1, 1e-12)
        else:
            lam = lam * 10.0
            if lam > 1e6:
                break
            _pose_jacobian(C, X_FT, q, X, J)
    q_out[:] = q
    return ep < tol_p and er < tol_r, ep, er, it


@njit(cache=True)
def _solve_restarts(
    C, X_FT, X_target, starts, q_ref, lower, upper, tol_p, tol_r, max_iter, step_limit, wanted, out
):
    """Run LM from each start until ``wanted`` distinct solutions; returns (count, best e_p,
    best e_r, starts used)."""
    n = q_ref.shape[0]
    q = np.empty(n)
    count = 0
    best_p, best_r = math.inf, math.inf
    used = 0
    for s in range(starts.shape[0]):
        used += 1
        ok, ep, er, _ = _lm(
            C, X_FT, X_target, starts[s], lower, upper, tol_p, tol_r, max_iter, step_limit, q
        )
        if ep * ep + er * er < best_p * best_p + best_r * best_r:
            best_p, best_r = ep, er
        if not ok:
            continue
        for j in range(n):
            w = _wrap(q[j], q_ref[j], lower[j], upper[j])
            out[count, j] = q[j] if math.isnan(w) else w
        duplicate = False
        for k in range(count):
            diff = 0.0
            for j in range(n):
                diff = max(diff, abs(out[k, j] - out[count, j]))
            if diff < 1e-6:
                duplicate = True
        if not duplicate:
            count += 1
            if count >= wanted:
                break
    return count, best_p, best_r, used


def solve_numeric(
    C: np.ndarray,
    X_FT: np.ndarray,
    X_BT: np.ndarray,
    q_ref: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    seed: int = 0,
    options: NumericIkOptions = NumericIkOptions(),
) -> tuple[np.ndarray, str]:
    """Numeric IK of one pose.

    Args:
        C: chain constants, shape (dof + 1, 4, 4).
        X_FT: flange -> target frame, 4x4.
        X_BT: target pose, 4x4.
        q_ref: reference and first start [rad], shape (dof,), inside the limits.
        lower, upper: joint limits [rad], shape (dof,).
        seed: seed of the random restarts.
        options: see :class:`NumericIkOptions`.

    Returns:
        (solutions (K, dof) sorted by distance to q_ref, reason).
    """
    rng = np.random.default_rng(seed)
    lo = np.maximum(lower, -np.pi)
    hi = np.minimum(upper, np.pi)
    lo, hi = np.where(lo <= hi, lo, lower), np.where(lo <= hi, hi, upper)
    starts = np.empty((options.max_restarts + 1, len(q_ref)))
    starts[0] = np.clip(q_ref, lower, upper)
    starts[1:] = rng.uniform(lo, hi, size=(options.max_restarts, len(q_ref)))
    out = np.empty((options.solutions, len(q_ref)))
    count, best_p, best_r, used = _solve_restarts(
        np.ascontiguousarray(C, dtype=float), np.ascontiguousarray(X_FT, dtype=float),
        np.ascontiguousarray(X_BT, dtype=float), starts, np.asarray(q_ref, dtype=float),
        np.asarray(lower, dtype=float), np.asarray(upper, dtype=float),
        options.tol_position, options.tol_rotation, options.max_iterations,
        options.step_limit, options.solutions, out,
    )  # fmt: skip
    solutions = out[:count]
    if count == 0:
        return solutions, (
            f"no solution found from {used} starts (closest: {best_p:.3g} m, {best_r:.3g} rad "
            "from the pose; unreachable or outside the joint limits)"
        )
    order = np.argsort(np.linalg.norm(solutions - q_ref, axis=1), kind="stable")
    return solutions[order], "ok"

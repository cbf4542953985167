"""Exact peaks of |q^(m)(t)| over a trajectory, per joint (sample, then Newton refinement).

Sampling alone misses a peak between samples; here each piece is sampled densely and the best
sample of every piece and joint is refined by Newton steps on the next derivative, so the peak
of a polynomial piece is found to rounding error. The verifier and the retimers use it so that a
limit touched is a limit touched, not a limit exceeded between samples.
"""

from __future__ import annotations

import numpy as np

from arm.trajectory import _poly
from arm.trajectory.trajectory import Trajectory


def _eval_grid(coeffs: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate every piece k at its own local times tau (K, S); returns (K, S, dof)."""
    value = np.broadcast_to(coeffs[:, None, -1, :], tau.shape + (coeffs.shape[2],)).copy()
    for m in range(coeffs.shape[1] - 2, -1, -1):
        value *= tau[:, :, None]
        value += coeffs[:, None, m, :]
    return value


def _eval_rows(coeffs: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate polynomial rows ``coeffs`` (P, n), ascending, at ``tau`` (P,)."""
    value = coeffs[:, -1].copy()
    for m in range(coeffs.shape[1] - 2, -1, -1):
        value *= tau
        value += coeffs[:, m]
    return value


def peak_abs(
    traj: Trajectory, order: int, samples_per_piece: int = 12, newton_steps: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Largest |d^order q / dt^order| of each joint and the time it occurs.

    Every piece is sampled at ``samples_per_piece`` times (ends included) and each sample that
    is a local maximum of the sampled |P| is refined by Newton steps on the next derivative
    towards its stationary point (a piece of degree <= 5 has at most 4 per derivative, so they
    are well separated by the samples). Every value reported is an evaluation inside the piece:
    the peak is never over-reported.

    Args:
        traj: the trajectory.
        order: 0 position, 1 velocity, 2 acceleration, 3 jerk.
        samples_per_piece: samples per piece before refinement.
        newton_steps: Newton iterations from each refined sample.

    Returns:
        (peaks, times): peaks in [rad], [rad/s], ... shape (dof,); times [s] shape (dof,).
    """
    c = _poly.derivative_coeffs(traj.coeffs, order)
    h = np.diff(traj.breaks)
    grid = np.linspace(0.0, 1.0, samples_per_piece)
    tau = h[:, None] * grid[None, :]  # (K, S)
    values = np.abs(_eval_grid(c, tau))  # (K, S, dof)
    tau_best = np.broadcast_to(tau[:, :, None], values.shape).copy()
    if c.shape[1] > 2:
        # Refine the samples that are local maxima of |P| along each piece (ends included):
        # every peak of |P| has one next to it, inside the basin of Newton's method on P'.
        left = np.concatenate([np.full_like(values[:, :1], -1.0), values[:, :-1]], axis=1)
        right = np.concatenate([values[:, 1:], np.full_like(values[:, :1], -1.0)], axis=1)
        kk, ss, jj = np.nonzero((values >= left) & (values >= right))
        c1 = _poly.derivative_coeffs(c, 1)[kk, :, jj]  # (P, n - 1)
        c2 = _poly.derivative_coeffs(c, 2)[kk, :, jj]
        c0 = c[kk, :, jj]
        t_now = tau[kk, ss]
        upper = h[kk]
        for _ in range(newton_steps):
            d1 = _eval_rows(c1, t_now)
            d2 = _eval_rows(c2, t_now)
            safe = np.abs(d2) > 1e-300
            step = np.where(safe, d1 / np.where(safe, d2, 1.0), 0.0)
            t_now = np.clip(t_now - step, 0.0, upper)
        refined = np.abs(_eval_rows(c0, t_now))
        better = refined > values[kk, ss, jj]
        values[kk[better], ss[better], jj[better]] = refined[better]
        tau_best[kk[better], ss[better], jj[better]] = t_now[better]
    flat = values.reshape(-1, values.shape[2])  # (K * S, dof)
    best = np.argmax(flat, axis=0)
    joints = np.arange(traj.dof)
    piece = best // samples_per_piece
    when = tau_best.reshape(-1, values.shape[2])[best, joints]
    return flat[best, joints], traj.breaks[piece] + when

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


def _eval_each(coeffs: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate piece k, joint j at tau (K, dof); returns (K, dof)."""
    value = coeffs[:, -1, :].copy()
    for m in range(coeffs.shape[1] - 2, -1, -1):
        value *= tau
        value += coeffs[:, m, :]
    return value


def peak_abs(
    traj: Trajectory, order: int, samples_per_piece: int = 16, newton_steps: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Largest |d^order q / dt^order| of each joint and the time it occurs.

    Args:
        traj: the trajectory.
        order: 0 position, 1 velocity, 2 acceleration, 3 jerk.
        samples_per_piece: samples per piece before refinement (endpoints included).
        newton_steps: Newton iterations on the next derivative at each piece's best sample.

    Returns:
        (peaks, times): peaks in [rad], [rad/s], ... shape (dof,); times [s] shape (dof,).
    """
    c = _poly.derivative_coeffs(traj.coeffs, order)
    c1 = _poly.derivative_coeffs(c, 1)
    c2 = _poly.derivative_coeffs(c, 2)
    h = np.diff(traj.breaks)
    grid = np.linspace(0.0, 1.0, samples_per_piece)
    tau = h[:, None] * grid[None, :]
    values = np.abs(_eval_grid(c, tau))  # (K, S, dof)
    best = np.argmax(values, axis=1)  # (K, dof)
    tau0 = tau[np.arange(h.size)[:, None], best]
    peak = np.take_along_axis(values, best[:, None, :], axis=1)[:, 0, :]
    if c.shape[1] > 2:
        t_now = tau0.copy()
        for _ in range(newton_steps):
            d1 = _eval_each(c1, t_now)
            d2 = _eval_each(c2, t_now)
            safe = np.abs(d2) > 1e-300
            step = np.where(safe, d1 / np.where(safe, d2, 1.0), 0.0)
            t_now = np.clip(t_now - step, 0.0, h[:, None])
        refined = np.abs(_eval_each(c, t_now))
        better = refined > peak
        peak = np.where(better, refined, peak)
        tau0 = np.where(better, t_now, tau0)
    k = np.argmax(peak, axis=0)
    joints = np.arange(traj.dof)
    return peak[k, joints], traj.breaks[k] + tau0[k, joints]

"""Piecewise-polynomial arithmetic shared by the trajectory modules (private).

Coefficients are in the local power basis of each piece, ascending: on piece k,
``q(t) = sum_m coeffs[k, m] * (t - breaks[k]) ** m``; ``coeffs`` has shape (K, degree + 1, dof).
"""

from __future__ import annotations

import numpy as np


def derivative_coeffs(coeffs: np.ndarray, order: int) -> np.ndarray:
    """Coefficients of the ``order``-th derivative, same layout, degree reduced by ``order``.

    Returns shape (K, max(degree + 1 - order, 1), dof); a derivative beyond the degree is zero.
    """
    n = coeffs.shape[1]
    if order >= n:
        return np.zeros((coeffs.shape[0], 1, coeffs.shape[2]))
    m = np.arange(order, n)
    factor = np.ones(n - order)
    for i in range(order):
        factor *= m - i
    return coeffs[:, order:, :] * factor[None, :, None]


def horner(coeffs: np.ndarray, index: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate pieces ``index`` (N,) at local times ``tau`` (N,); returns (N, dof)."""
    c = coeffs[index]
    value = c[:, -1, :].copy()
    tau = tau[:, None]
    for m in range(c.shape[1] - 2, -1, -1):
        value *= tau
        value += c[:, m, :]
    return value


def evaluate_derivatives(
    coeffs: np.ndarray, index: np.ndarray, tau: np.ndarray, orders: int = 4
) -> list[np.ndarray]:
    """Values of derivatives 0 .. orders-1 of pieces ``index`` (N,) at ``tau`` (N,).

    Returns a list of (N, dof) arrays. Many samples per piece with ``index`` sorted (a
    trajectory sampled at a rate) are evaluated piece by piece as small matrix products;
    otherwise each sample's coefficients are gathered once.
    """
    n_samples = index.shape[0]
    if n_samples >= 16 * coeffs.shape[0] and np.all(index[1:] >= index[:-1]):
        return _evaluate_by_piece(coeffs, index, tau, orders)
    c = coeffs[index]  # (N, n, dof)
    n = c.shape[1]
    powers = tau[:, None] ** np.arange(n)[None, :]  # (N, n)
    out = []
    for k in range(orders):
        if k >= n:
            out.append(np.zeros((c.shape[0], c.shape[2])))
            continue
        m = np.arange(k, n)
        factor = np.ones(n - k)
        for i in range(k):
            factor *= m - i
        weights = powers[:, : n - k] * factor[None, :]
        out.append(np.einsum("nm,nmj->nj", weights, c[:, k:, :]))
    return out


def _evaluate_by_piece(
    coeffs: np.ndarray, index: np.ndarray, tau: np.ndarray, orders: int
) -> list[np.ndarray]:
    """:func:`evaluate_derivatives` for sorted ``index``: one Vandermonde product per piece."""
    n = coeffs.shape[1]
    derivs = [derivative_coeffs(coeffs, k) if k else coeffs for k in range(orders)]
    out = [np.zeros((index.shape[0], coeffs.shape[2])) for _ in range(orders)]
    powers = tau[:, None] ** np.arange(n)[None, :]
    bounds = np.searchsorted(index, np.arange(coeffs.shape[0] + 1), side="left")
    for k in np.flatnonzero(bounds[1:] > bounds[:-1]):
        lo, hi = bounds[k], bounds[k + 1]
        block = powers[lo:hi]
        for d in range(orders):
            if d < n:
                out[d][lo:hi] = block[:, : n - d] @ derivs[d][k]
    return out


def quintic_hermite(
    h: np.ndarray,
    p0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    p1: np.ndarray,
    v1: np.ndarray,
    a1: np.ndarray,
) -> np.ndarray:
    """Quintics matching position, velocity and acceleration at both ends of each piece.

    Args:
        h: piece durations [s], shape (K,).
        p0, v0, a0: start position, velocity, acceleration, shape (K, dof).
        p1, v1, a1: end values, shape (K, dof).

    Returns:
        coefficients, shape (K, 6, dof).
    """
    h = np.asarray(h, dtype=float)[:, None]
    dp = p1 - p0
    c = np.empty((h.shape[0], 6, p0.shape[1]))
    c[:, 0] = p0
    c[:, 1] = v0
    c[:, 2] = 0.5 * a0
    c[:, 3] = (20 * dp - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h**2) / (2 * h**3)
    c[:, 4] = (-30 * dp + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h**2) / (2 * h**4)
    c[:, 5] = (12 * dp - 6 * (v1 + v0) * h + (a1 - a0) * h**2) / (2 * h**5)
    return c


def cubic_hermite(
    h: np.ndarray, p0: np.ndarray, v0: np.ndarray, p1: np.ndarray, v1: np.ndarray
) -> np.ndarray:
    """Cubics matching position and velocity at both ends of each piece; shape (K, 4, dof)."""
    h = np.asarray(h, dtype=float)[:, None]
    dp = p1 - p0
    c = np.empty((h.shape[0], 4, p0.shape[1]))
    c[:, 0] = p0
    c[:, 1] = v0
    c[:, 2] = (3 * dp - (2 * v0 + v1) * h) / h**2
    c[:, 3] = (-2 * dp + (v0 + v1) * h) / h**3
    return c


def pad_degree(coeffs: np.ndarray, n_coeffs: int) -> np.ndarray:
    """Zero-pad coefficient arrays to ``n_coeffs`` coefficients per piece."""
    if coeffs.shape[1] >= n_coeffs:
        return coeffs
    pad = np.zeros((coeffs.shape[0], n_coeffs - coeffs.shape[1], coeffs.shape[2]))
    return np.concatenate([coeffs, pad], axis=1)

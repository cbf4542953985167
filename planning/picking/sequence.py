"""Ordering many picks: estimated transit times, nearest-neighbour tour, 2-opt.

The cost between two picks is the estimated time of a straight joint-space move between their
pre-grasp configurations: each joint's rest-to-rest trapezoid (or triangle) under its velocity
and acceleration limits, the slowest joint deciding.
"""

from __future__ import annotations

import numpy as np

from arm.limits import JointLimits


def move_time(q_a: np.ndarray, q_b: np.ndarray, limits: JointLimits) -> np.ndarray:
    """Estimated rest-to-rest time [s] of straight moves between configurations.

    Args:
        q_a: shape (..., dof) [rad]. q_b: shape broadcastable with ``q_a``.
        limits: velocity and acceleration limits.

    Returns:
        times, shape of the broadcast without the last axis.
    """
    d = np.abs(np.asarray(q_b, dtype=float) - np.asarray(q_a, dtype=float))
    v, a = limits.velocity, limits.acceleration
    trapezoid = d / v + v / a
    triangle = 2.0 * np.sqrt(d / a)
    per_joint = np.where(d >= v * v / a, trapezoid, triangle)
    return per_joint.max(axis=-1)


def cost_matrix(Q: np.ndarray, limits: JointLimits) -> np.ndarray:
    """Pairwise :func:`move_time` of configurations ``Q`` (N, dof), shape (N, N)."""
    return move_time(Q[:, None, :], Q[None, :, :], limits)


def tour_cost(order: list[int], start_cost: np.ndarray, D: np.ndarray) -> float:
    """Cost of visiting ``order`` from the start: start_cost[first] + sum of D along it."""
    if not order:
        return 0.0
    return float(
        start_cost[order[0]] + sum(D[a, b] for a, b in zip(order[:-1], order[1:], strict=True))
    )


def nearest_neighbour(start_cost: np.ndarray, D: np.ndarray) -> list[int]:
    """Open tour from the start, always to the cheapest unvisited node."""
    n = D.shape[0]
    if n == 0:
        return []
    left = set(range(n))
    current = int(np.argmin(start_cost))
    order = [current]
    left.remove(current)
    while left:
        current = min(left, key=lambda j: D[current, j])
        order.append(current)
        left.remove(current)
    return order


def two_opt(order: list[int], start_cost: np.ndarray, D: np.ndarray, rounds: int = 50) -> list[int]:
    """Improve an open tour by reversing sub-sequences while that lowers its cost.

    Args:
        order: node indices.
        start_cost: cost from the start to each node, shape (N,).
        D: pairwise costs, shape (N, N), symmetric.
        rounds: most passes over all pairs.
    """
    best = list(order)
    n = len(best)

    def before(i: int, node: int) -> float:  # cost of the edge into position i
        return float(start_cost[node]) if i == 0 else float(D[best[i - 1], node])

    for _ in range(rounds):
        improved = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                old = before(i, best[i]) + (D[best[j], best[j + 1]] if j + 1 < n else 0.0)
                new = before(i, best[j]) + (D[best[i], best[j + 1]] if j + 1 < n else 0.0)
                if new < old - 1e-12:
                    best[i : j + 1] = best[i : j + 1][::-1]
                    improved = True
        if not improved:
            break
    return best


def order_picks(
    q_start: np.ndarray, Q: np.ndarray, limits: JointLimits, *, rounds: int = 50
) -> list[int]:
    """Order of picks at pre-grasp configurations ``Q`` (N, dof) from ``q_start`` (dof,).

    Nearest neighbour, then 2-opt on the estimated transit times.
    """
    if Q.shape[0] == 0:
        return []
    D = cost_matrix(Q, limits)
    start_cost = move_time(q_start[None, :], Q, limits)
    return two_opt(nearest_neighbour(start_cost, D), start_cost, D, rounds)

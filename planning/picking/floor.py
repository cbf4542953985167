"""Time floors of a motion between two configurations: no timing of any path can beat them.

Each joint must travel ``|q1 - q0|`` from rest to rest within its own limits, so the slowest
joint's time-optimal 1-D profile bounds any motion between the same ends, along any path:

- :func:`rest_to_rest_time` under velocity, acceleration and (optionally) jerk limits, in
  closed form: with a jerk limit the profile is the 7-phase (or shorter) constant-jerk one;
  without, the trapezoid (or triangle) of :func:`planning.picking.sequence.move_time`.
- :func:`motion_floor`: the largest of those over the joints [s].

Used to measure how far the picking transits are from what is possible (the transits are
timed by toppra without a jerk limit, so their floor is the one without jerk; the Cartesian
stages are jerk-limited).
"""

from __future__ import annotations

import numpy as np

from arm.limits import JointLimits


def rest_to_rest_time(d: float, v: float, a: float, j: float | None = None) -> float:
    """Shortest time [s] to move one joint ``d`` [rad] from rest to rest.

    Args:
        d: distance [rad] (its sign is ignored).
        v, a: velocity [rad/s] and acceleration [rad/s^2] limits, > 0.
        j: jerk limit [rad/s^3], > 0, or None for none.
    """
    d = abs(float(d))
    if d == 0.0:
        return 0.0
    if j is None:
        if d >= v * v / a:
            return d / v + v / a
        return 2.0 * np.sqrt(d / a)

    def ramp(peak: float) -> float:
        """Time to go from rest to velocity ``peak`` (and, mirrored, back to rest)."""
        if peak * j >= a * a:  # the acceleration limit is reached
            return peak / a + a / j
        return 2.0 * np.sqrt(peak / j)

    t_ramp = ramp(v)
    if d >= v * t_ramp:  # cruises at v: the ramps cover v * t_ramp together
        return t_ramp + d / v
    # v is not reached: the peak velocity p covers d = p * ramp(p)
    p = 0.5 * a * (np.sqrt((a / j) ** 2 + 4.0 * d / a) - a / j)
    if p * j < a * a:  # the acceleration limit is not reached either
        p = (0.25 * d * d * j) ** (1.0 / 3.0)
    return 2.0 * ramp(p)


def motion_floor(q0: np.ndarray, q1: np.ndarray, limits: JointLimits, *, jerk: bool) -> float:
    """Largest :func:`rest_to_rest_time` over the joints of the move ``q0 -> q1`` [s].

    Args:
        q0, q1: configurations [rad], shape (dof,).
        limits: the joint limits (use the scaled ones a planner times with).
        jerk: include the jerk limit (``limits.jerk`` must then be set).
    """
    delta = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    jerks = limits.jerk if jerk else [None] * delta.shape[0]
    return max(
        rest_to_rest_time(d, v, a, j)
        for d, v, a, j in zip(delta, limits.velocity, limits.acceleration, jerks, strict=True)
    )

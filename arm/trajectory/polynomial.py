"""Point-to-point cubic and quintic joint interpolation.

A cubic matches position and velocity at both ends; its acceleration at the ends is whatever
the cubic needs (6 D / T^2 from rest), so it steps from 0 when the arm starts: the shock to the
motors the apple-picking paper showed. A quintic also matches acceleration (zero by default),
so angle, velocity and acceleration are continuous.

Given no duration, the shortest duration is used under which every joint respects its velocity
and acceleration limit, all joints starting and finishing together. Rest to rest this is closed
form: a cubic over D [rad] in T [s] peaks at 1.5 D / T [rad/s] and 6 D / T^2 [rad/s^2], a quintic
at 1.875 D / T and 10 / sqrt(3) D / T^2 (5.7735); with boundary velocities the duration is found
by a search on the exact peaks.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from arm.errors import InvalidInput, NoSolution
from arm.limits import JointLimits
from arm.trajectory import _checks, _poly
from arm.trajectory.peaks import peak_abs
from arm.trajectory.trajectory import Trajectory

CUBIC_PEAK_VELOCITY = 1.5
CUBIC_PEAK_ACCELERATION = 6.0
QUINTIC_PEAK_VELOCITY = 1.875
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
ZERO_MOTION_DURATION = 1e-3  # [s] a motion of zero length is returned as a hold this long


def _single_piece(coeffs: np.ndarray, duration: float) -> Trajectory:
    return Trajectory([0.0, duration], coeffs)


def _build(kind: str, duration: float, q0, q1, v0, v1, a0, a1) -> Trajectory:
    h = np.array([duration])
    if kind == "cubic":
        c = _poly.cubic_hermite(h, q0[None], v0[None], q1[None], v1[None])
    else:
        c = _poly.quintic_hermite(h, q0[None], v0[None], a0[None], q1[None], v1[None], a1[None])
    return _single_piece(c, duration)


def _worst_ratio(traj: Trajectory, limits: JointLimits) -> float:
    v = peak_abs(traj, 1)[0] / limits.velocity
    a = peak_abs(traj, 2)[0] / limits.acceleration
    return float(max(v.max(), a.max()))


def _rest_duration(kind: str, distance: np.ndarray, limits: JointLimits) -> float:
    kv, ka = (
        (CUBIC_PEAK_VELOCITY, CUBIC_PEAK_ACCELERATION)
        if kind == "cubic"
        else (QUINTIC_PEAK_VELOCITY, QUINTIC_PEAK_ACCELERATION)
    )
    d = np.abs(distance)
    per_joint = np.maximum(kv * d / limits.velocity, np.sqrt(ka * d / limits.acceleration))
    return float(per_joint.max())


def _search_duration(kind: str, limits: JointLimits, q0, q1, v0, v1, a0, a1) -> float:
    """Smallest duration whose exact peaks respect the limits (scan, then bisection)."""
    reference = _rest_duration(kind, q1 - q0, limits) or 0.1
    grid = reference * 1.15 ** np.arange(-40, 70)
    previous = None
    for duration in grid:
        if _worst_ratio(_build(kind, duration, q0, q1, v0, v1, a0, a1), limits) <= 1.0:
            break
        previous = duration
    else:
        raise NoSolution(
            f"no {kind} duration up to {grid[-1]:.3g} s respects the velocity and acceleration "
            "limits with these boundary conditions"
        )
    if previous is None:
        return float(duration)
    lo, hi = previous, duration
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _worst_ratio(_build(kind, mid, q0, q1, v0, v1, a0, a1), limits) <= 1.0:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-12 * hi:
            break
    return float(hi)


def _point_to_point(
    kind: str,
    q_start: Any,
    q_goal: Any,
    duration: float | None,
    limits: JointLimits | None,
    qd_start: Any,
    qd_goal: Any,
    qdd_start: Any = None,
    qdd_goal: Any = None,
) -> Trajectory:
    q0 = _checks.joint_vector("q_start", q_start, limits.dof if limits else None, limits)
    q1 = _checks.joint_vector("q_goal", q_goal, q0.shape[0], limits)
    dof = q0.shape[0]
    vmax = limits.velocity if limits is not None else None
    amax = limits.acceleration if limits is not None else None
    v0 = _checks.boundary("qd_start", qd_start, dof, vmax)
    v1 = _checks.boundary("qd_goal", qd_goal, dof, vmax)
    a0 = _checks.boundary("qdd_start", qdd_start, dof, amax)
    a1 = _checks.boundary("qdd_goal", qdd_goal, dof, amax)
    if duration is not None:
        return _build(kind, _checks.duration(duration), q0, q1, v0, v1, a0, a1)
    if limits is None:
        raise InvalidInput("duration", None, "a duration [s], or limits to find the shortest one")
    at_rest = not (v0.any() or v1.any() or a0.any() or a1.any())
    if at_rest:
        shortest = _rest_duration(kind, q1 - q0, limits)
        if shortest == 0.0:
            return Trajectory.hold(q0, ZERO_MOTION_DURATION)
    else:
        shortest = _search_duration(kind, limits, q0, q1, v0, v1, a0, a1)
    return _build(kind, shortest, q0, q1, v0, v1, a0, a1)


def cubic_point_to_point(
    q_start: Any,
    q_goal: Any,
    *,
    duration: float | None = None,
    limits: JointLimits | None = None,
    qd_start: Any = None,
    qd_goal: Any = None,
) -> Trajectory:
    """A cubic from ``q_start`` to ``q_goal`` [rad], shape (dof,).

    Args:
        duration: [s]; None for the shortest synchronised duration under ``limits``.
        limits: joint limits; the endpoints must lie within them (checked when given).
        qd_start, qd_goal: boundary velocities [rad/s], shape (dof,), zero when None.

    Returns:
        a one-piece degree-3 :class:`Trajectory`.
    """
    return _point_to_point("cubic", q_start, q_goal, duration, limits, qd_start, qd_goal)


def quintic_point_to_point(
    q_start: Any,
    q_goal: Any,
    *,
    duration: float | None = None,
    limits: JointLimits | None = None,
    qd_start: Any = None,
    qd_goal: Any = None,
    qdd_start: Any = None,
    qdd_goal: Any = None,
) -> Trajectory:
    """A quintic from ``q_start`` to ``q_goal`` [rad], shape (dof,).

    Args:
        duration: [s]; None for the shortest synchronised duration under ``limits``.
        limits: joint limits; the endpoints must lie within them (checked when given).
        qd_start, qd_goal: boundary velocities [rad/s], shape (dof,), zero when None.
        qdd_start, qdd_goal: boundary accelerations [rad/s^2], shape (dof,), zero when None.

    Returns:
        a one-piece degree-5 :class:`Trajectory`.
    """
    return _point_to_point(
        "quintic", q_start, q_goal, duration, limits, qd_start, qd_goal, qdd_start, qdd_goal
    )

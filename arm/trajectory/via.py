"""Multi-point joint paths through via points: C2 cubic spline and quintic segments.

Both pass exactly through every waypoint at its knot time. Knot times are given, or chosen from
the limits: segment durations start proportional to each segment's rest-to-rest cubic time,
then the whole timing is scaled so that the tightest velocity or acceleration limit is touched
and none exceeded (an exact uniform time scaling when the ends are at rest, a bisection on the
scale otherwise).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from arm.errors import InvalidInput, NoSolution, check_finite_vector
from arm.limits import JointLimits
from arm.trajectory import _checks, _poly
from arm.trajectory.peaks import peak_abs
from arm.trajectory.polynomial import CUBIC_PEAK_ACCELERATION, CUBIC_PEAK_VELOCITY
from arm.trajectory.trajectory import Trajectory


def _knot_times(field: str, times: Any, m: int) -> np.ndarray:
    t = check_finite_vector(field, times, m) if times is not None else None
    if t is None:
        raise InvalidInput(field, None, f"{m} knot times [s]")
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InvalidInput(field, t, "strictly increasing knot times [s] starting at 0")
    return t


def default_knot_times(waypoints: np.ndarray, limits: JointLimits) -> np.ndarray:
    """Knot times [s], shape (M,): each segment its synchronised rest-to-rest cubic duration."""
    d = np.abs(np.diff(waypoints, axis=0))
    per_joint = np.maximum(
        CUBIC_PEAK_VELOCITY * d / limits.velocity,
        np.sqrt(CUBIC_PEAK_ACCELERATION * d / limits.acceleration),
    )
    segment = np.maximum(per_joint.max(axis=1), 1e-6)
    return np.concatenate([[0.0], np.cumsum(segment)])


def _worst(traj: Trajectory, limits: JointLimits) -> float:
    rv = peak_abs(traj, 1)[0] / limits.velocity
    ra = peak_abs(traj, 2)[0] / limits.acceleration
    return float(max(rv.max(), ra.max()))


def fit_time_scale(
    build: Callable[[float], Trajectory], limits: JointLimits, *, at_rest: bool
) -> Trajectory:
    """Scale the timing of ``build(scale)`` so the tightest limit is touched, none exceeded.

    Args:
        build: makes the trajectory with knot times multiplied by ``scale``.
        limits: joint limits (velocity, acceleration).
        at_rest: zero boundary velocities/accelerations, so that ``build(c)`` equals
            ``build(1).time_scaled(c)`` and the scale is found in closed form.
    """
    if at_rest:
        traj = build(1.0)
        rv = float((peak_abs(traj, 1)[0] / limits.velocity).max())
        ra = float((peak_abs(traj, 2)[0] / limits.acceleration).max())
        factor = max(rv, np.sqrt(ra))
        return traj.time_scaled(factor * (1 + 1e-12)) if factor > 0 else traj
    lo, hi = 1e-3, 1.0
    while _worst(build(hi), limits) > 1.0:
        lo, hi = hi, hi * 2.0
        if hi > 1e4:
            raise NoSolution("no timing of this path respects the limits with these boundaries")
    while _worst(build(lo), limits) <= 1.0 and lo > 1e-6:
        hi, lo = lo, lo / 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _worst(build(mid), limits) <= 1.0:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-12 * hi:
            break
    return build(hi)


def _spline_trajectory(times: np.ndarray, waypoints: np.ndarray, v0, v1) -> Trajectory:
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(times, waypoints, bc_type=((1, v0), (1, v1)))
    coeffs = np.transpose(spline.c[::-1], (1, 0, 2))  # (K, 4, dof), ascending powers
    return Trajectory(times, coeffs)


def _prepare(waypoints, limits, times, qd_start, qd_goal):
    path = _checks.waypoint_array("waypoints", waypoints, limits)
    dof = path.shape[1]
    vmax = limits.velocity if limits is not None else None
    v0 = _checks.boundary("qd_start", qd_start, dof, vmax)
    v1 = _checks.boundary("qd_goal", qd_goal, dof, vmax)
    if times is None:
        if limits is None:
            raise InvalidInput("times", None, "knot times [s], or limits to choose them")
        path = _checks.drop_repeats(path)
        if path.shape[0] == 1:
            path = np.vstack([path, path])
        times = default_knot_times(path, limits)
        return path, v0, v1, times, True
    return path, v0, v1, _knot_times("times", times, path.shape[0]), False


def cubic_spline(
    waypoints: Any,
    *,
    times: Any = None,
    limits: JointLimits | None = None,
    qd_start: Any = None,
    qd_goal: Any = None,
) -> Trajectory:
    """A C2 cubic spline through ``waypoints`` [rad], shape (M, dof), M >= 2.

    Args:
        times: knot times [s], shape (M,), from 0; None to choose them under ``limits``
            (consecutive repeated waypoints are then dropped).
        limits: joint limits; waypoints must lie within them.
        qd_start, qd_goal: boundary velocities [rad/s], shape (dof,), zero when None (clamped
            spline); the via velocities and accelerations follow from C2 continuity.
    """
    path, v0, v1, knots, choose = _prepare(waypoints, limits, times, qd_start, qd_goal)
    if not choose:
        return _spline_trajectory(knots, path, v0, v1)
    at_rest = not (v0.any() or v1.any())
    return fit_time_scale(
        lambda c: _spline_trajectory(knots * c, path, v0, v1), limits, at_rest=at_rest
    )


def via_velocities(
    times: np.ndarray, waypoints: np.ndarray, v0: np.ndarray, v1: np.ndarray
) -> np.ndarray:
    """Automatic via velocities [rad/s], shape (M, dof): the mean of the adjacent segment
    slopes, zero where the joint reverses (or pauses) at the via; ends as given."""
    slope = np.diff(waypoints, axis=0) / np.diff(times)[:, None]
    v = np.zeros_like(waypoints)
    v[0], v[-1] = v0, v1
    left, right = slope[:-1], slope[1:]
    same = np.sign(left) * np.sign(right) > 0
    v[1:-1] = np.where(same, 0.5 * (left + right), 0.0)
    return v


def via_accelerations(
    times: np.ndarray, velocities: np.ndarray, a0: np.ndarray, a1: np.ndarray
) -> np.ndarray:
    """Automatic via accelerations [rad/s^2], shape (M, dof): central difference of the via
    velocities; ends as given."""
    a = np.zeros_like(velocities)
    a[0], a[-1] = a0, a1
    if velocities.shape[0] > 2:
        span = (times[2:] - times[:-2])[:, None]
        a[1:-1] = (velocities[2:] - velocities[:-2]) / span
    return a


def _quintic_trajectory(times, waypoints, v0, v1, a0, a1) -> Trajectory:
    v = via_velocities(times, waypoints, v0, v1)
    a = via_accelerations(times, v, a0, a1)
    h = np.diff(times)
    coeffs = _poly.quintic_hermite(h, waypoints[:-1], v[:-1], a[:-1], waypoints[1:], v[1:], a[1:])
    return Trajectory(times, coeffs)


def quintic_via(
    waypoints: Any,
    *,
    times: Any = None,
    limits: JointLimits | None = None,
    qd_start: Any = None,
    qd_goal: Any = None,
    qdd_start: Any = None,
    qdd_goal: Any = None,
) -> Trajectory:
    """Quintic segments through ``waypoints`` [rad], shape (M, dof), with continuous
    acceleration; via velocities and accelerations chosen automatically.

    Args:
        times: knot times [s], shape (M,), from 0; None to choose them under ``limits``.
        limits: joint limits; waypoints must lie within them.
        qd_start, qd_goal, qdd_start, qdd_goal: boundary velocities [rad/s] and accelerations
            [rad/s^2], shape (dof,), zero when None.
    """
    path, v0, v1, knots, choose = _prepare(waypoints, limits, times, qd_start, qd_goal)
    dof = path.shape[1]
    amax = limits.acceleration if limits is not None else None
    a0 = _checks.boundary("qdd_start", qdd_start, dof, amax)
    a1 = _checks.boundary("qdd_goal", qdd_goal, dof, amax)
    if not choose:
        return _quintic_trajectory(knots, path, v0, v1, a0, a1)
    at_rest = not (v0.any() or v1.any() or a0.any() or a1.any())
    return fit_time_scale(
        lambda c: _quintic_trajectory(knots * c, path, v0, v1, a0, a1), limits, at_rest=at_rest
    )

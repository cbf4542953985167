"""Linear segments with parabolic blends (LSPB, trapezoidal velocity).

Point to point, each joint accelerates at its limit, cruises, and decelerates at its limit; all
joints are synchronised to the slowest one (the others cruise slower). Through via points the
classic construction (Craig, Introduction to Robotics, sec. 7.3) is used: straight segments
joined by parabolic blends at each via, at each joint's acceleration limit; the path passes
*near* the interior vias (the blend cuts the corner) and exactly through the first and last.
The acceleration steps at blend boundaries (a trapezoid has no jerk limit).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from arm.errors import InvalidInput, NoSolution
from arm.limits import JointLimits
from arm.trajectory import _checks
from arm.trajectory.trajectory import Trajectory


def _trapezoid_time(distance: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Per-joint shortest rest-to-rest trapezoid (or triangle) time [s]."""
    d = np.abs(distance)
    cruise = d >= vmax**2 / amax
    return np.where(cruise, d / vmax + vmax / amax, 2.0 * np.sqrt(d / amax))


def _from_schedules(
    start: np.ndarray, schedules: list[list[tuple[float, float, float]]], duration: float
) -> Trajectory:
    """Integrate per-joint piecewise-constant accelerations from rest at ``start``.

    Args:
        start: positions at t = 0 [rad], shape (dof,).
        schedules: per joint, (t0, t1, acceleration) intervals; zero acceleration elsewhere.
        duration: [s].
    """
    cuts = [0.0, duration]
    for schedule in schedules:
        for t0, t1, _ in schedule:
            cuts += [t0, t1]
    breaks = np.unique(np.clip(np.array(cuts), 0.0, duration))
    breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-12])]
    breaks[-1] = duration
    mid = 0.5 * (breaks[:-1] + breaks[1:])
    dof = start.shape[0]
    acc = np.zeros((mid.shape[0], dof))
    for j, schedule in enumerate(schedules):
        for t0, t1, a in schedule:
            acc[(mid > t0) & (mid < t1), j] = a
    h = np.diff(breaks)[:, None]
    p = np.empty((mid.shape[0] + 1, dof))
    v = np.empty_like(p)
    p[0], v[0] = start, 0.0
    for k in range(mid.shape[0]):
        v[k + 1] = v[k] + acc[k] * h[k]
        p[k + 1] = p[k] + v[k] * h[k] + 0.5 * acc[k] * h[k] ** 2
    coeffs = np.stack([p[:-1], v[:-1], 0.5 * acc], axis=1)
    return Trajectory(breaks, coeffs)


def lspb_point_to_point(
    q_start: Any, q_goal: Any, limits: JointLimits, *, duration: float | None = None
) -> Trajectory:
    """Synchronised trapezoidal-velocity motion from rest to rest.

    Args:
        q_start, q_goal: positions [rad], shape (dof,), within the position limits.
        limits: joint limits; each joint blends at its acceleration limit.
        duration: [s]; None for the shortest synchronised one. A longer duration lowers the
            cruise velocities; one shorter than the acceleration limit allows is refused.
    """
    q0 = _checks.joint_vector("q_start", q_start, limits.dof, limits)
    q1 = _checks.joint_vector("q_goal", q_goal, limits.dof, limits)
    d = q1 - q0
    shortest = float(_trapezoid_time(d, limits.velocity, limits.acceleration).max())
    if duration is None:
        if shortest == 0.0:
            return Trajectory.hold(q0, 1e-3)
        total = shortest
    else:
        total = _checks.duration(duration)
        if total < shortest * (1 - 1e-12):
            raise InvalidInput(
                "duration", total, f">= {shortest:.6g} s (the limits allow no faster LSPB)"
            )
    a = limits.acceleration
    # Cruise velocity of each joint so that it finishes at `total`: |D| = V (T - V / a).
    disc = np.maximum(a**2 * total**2 - 4.0 * a * np.abs(d), 0.0)
    cruise = 0.5 * (a * total - np.sqrt(disc))
    blend = cruise / a
    schedules = []
    for j in range(limits.dof):
        s = np.sign(d[j])
        if s == 0 or blend[j] == 0:
            schedules.append([])
            continue
        schedules.append([(0.0, blend[j], s * a[j]), (total - blend[j], total, -s * a[j])])
    traj = _from_schedules(q0, schedules, total)
    return _snap_end(traj, q1)


def _snap_end(traj: Trajectory, q_goal: np.ndarray) -> Trajectory:
    """Remove the rounding drift of the integration so the end is exactly ``q_goal``."""
    drift = q_goal - traj.q_end
    if np.max(np.abs(drift)) > 1e-9:
        raise NoSolution(f"LSPB integration missed the goal by {np.max(np.abs(drift)):.3g} rad")
    coeffs = np.array(traj.coeffs)
    weights = (traj.breaks[:-1] - traj.t_start) / traj.duration
    coeffs[:, 0, :] += weights[:, None] * drift[None, :]
    coeffs[-1, 1, :] += drift / traj.duration
    return Trajectory(traj.breaks, coeffs) if np.any(drift) else traj


def _via_blends(theta: np.ndarray, td: np.ndarray, amax: float):
    """Craig's LSPB through vias for one joint: blend durations, segment velocities, and
    whether the timing is feasible (per segment)."""
    n = theta.shape[0]
    delta = np.diff(theta)
    k = n - 1
    v = np.zeros(k)
    tb = np.zeros(n)
    bad = np.zeros(k, dtype=bool)
    first = td[0] ** 2 - 2.0 * abs(delta[0]) / amax
    last = td[-1] ** 2 - 2.0 * abs(delta[-1]) / amax
    if first < 0:
        bad[0] = True
    if last < 0:
        bad[-1] = True
    if bad[0] or bad[-1]:
        return tb, v, bad
    tb[0] = td[0] - np.sqrt(first)
    tb[-1] = td[-1] - np.sqrt(last)
    v[0] = delta[0] / (td[0] - 0.5 * tb[0]) if delta[0] else 0.0
    v[-1] = delta[-1] / (td[-1] - 0.5 * tb[-1]) if delta[-1] else 0.0
    if k > 2:
        v[1:-1] = delta[1:-1] / td[1:-1]
    tb[1:-1] = np.abs(np.diff(v)) / amax
    linear = td - 0.5 * tb[:-1] - 0.5 * tb[1:]
    linear[0] -= 0.5 * tb[0]
    linear[-1] -= 0.5 * tb[-1]
    bad |= linear < -1e-12
    return tb, v, bad


def lspb_via(
    waypoints: Any, limits: JointLimits, *, duration: float | None = None, max_rounds: int = 2000
) -> Trajectory:
    """LSPB through via points (M, dof), from rest to rest, passing near the interior vias.

    Segment durations start at each segment's cruise time at the velocity limits and grow
    (2% a round, per segment) until every blend fits and no velocity exceeds its limit.

    Args:
        waypoints: [rad], shape (M, dof), M >= 2, within the position limits.
        limits: joint limits; blends use each joint's acceleration limit.
        duration: total [s]; None for the durations found. A longer one stretches all segments
            proportionally; a shorter one is refused.
    """
    path = _checks.drop_repeats(_checks.waypoint_array("waypoints", waypoints, limits))
    if path.shape[0] <= 2:
        return lspb_point_to_point(path[0], path[-1], limits, duration=duration)
    delta = np.abs(np.diff(path, axis=0))
    td = np.maximum((delta / limits.velocity).max(axis=1), 1e-3)

    def solve(td: np.ndarray):
        results = [
            _via_blends(path[:, j], td, limits.acceleration[j]) for j in range(path.shape[1])
        ]
        bad = np.zeros(td.shape[0], dtype=bool)
        for j, (_, v, b) in enumerate(results):
            bad |= b | (np.abs(v) > limits.velocity[j] * (1 + 1e-12))
        return results, bad

    for _ in range(max_rounds):
        results, bad = solve(td)
        if not bad.any():
            break
        td = np.where(bad, td * 1.02, td)
    else:
        raise NoSolution("LSPB: no segment timing found that fits the blends within the limits")
    if duration is not None:
        total = _checks.duration(duration)
        if total < td.sum() * (1 - 1e-12):
            raise InvalidInput("duration", total, f">= {td.sum():.6g} s (LSPB with these limits)")
        td = td * total / td.sum()
        results, bad = solve(td)
        if bad.any():
            raise NoSolution("LSPB: stretched timing no longer fits the blends")
    knot_t = np.concatenate([[0.0], np.cumsum(td)])
    total = float(knot_t[-1])
    schedules = []
    for j, (tb, v, _) in enumerate(results):
        a = limits.acceleration[j]
        schedule = []
        if tb[0] > 0:
            schedule.append((0.0, tb[0], np.sign(v[0]) * a))
        for i in range(1, path.shape[0] - 1):
            if tb[i] > 0:
                dv = v[i] - v[i - 1]
                schedule.append((knot_t[i] - 0.5 * tb[i], knot_t[i] + 0.5 * tb[i], np.sign(dv) * a))
        if tb[-1] > 0:
            schedule.append((total - tb[-1], total, -np.sign(v[-1]) * a))
        schedules.append(schedule)
    traj = _from_schedules(path[0], schedules, total)
    return _snap_end(traj, path[-1])

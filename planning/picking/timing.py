"""Time parameterisation of the picking stages' geometric paths.

- :func:`straight_quintic`: rest-to-rest along a straight joint-space segment with the quintic
  minimum-jerk profile ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``; one exact polynomial piece whose
  duration meets every velocity, acceleration and jerk limit.
- :func:`transit_trajectory`: toppra (time-optimal under velocity and acceleration limits)
  through the waypoints of a planned transit.
- :func:`cartesian_trajectory`: a short Cartesian stage (approach, detach, retreat): a cubic
  spline through the joint waypoints, run with the quintic time scaling at a TCP speed cap and
  within the joint limits.

Each returns a :class:`arm.trajectory.Trajectory` starting and ending at rest.

Relation to :func:`arm.trajectory.toppra_retime` (not a duplicate, measured on the transits of
orchard seeds 0-1): on a straight segment both give the same time-optimal trapezoid, here in
closed form (0.1 ms vs 7 ms); through corners the clamped / not-a-knot choice here was 4%
faster (2.42 vs 2.52 s mean). ``toppra_retime`` takes non-zero boundary velocities, so the
motions joined at speed (:mod:`planning.picking.join`) use it.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.interpolate import CubicSpline

from arm.limits import JointLimits
from arm.trajectory import Trajectory

log = logging.getLogger(__name__)

# Peaks of the minimum-jerk time scaling s(tau), tau = t / T, for T = 1.
_PEAK_SD = 1.875
_PEAK_SDD = 10.0 / np.sqrt(3.0)
_PEAK_SDDD = 60.0
_MIN_DURATION = 0.02  # [s]


def _min_jerk(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dtau, d2s/dtau2, d3s/dtau3 of the minimum-jerk scaling at ``tau`` in [0, 1]."""
    t2, t3 = tau * tau, tau * tau * tau
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
    sd = 30.0 * t2 * (1.0 - tau) ** 2
    sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    sddd = 60.0 * (1.0 - 6.0 * tau + 6.0 * t2)
    return s, sd, sdd, sddd


def straight_quintic(q0: np.ndarray, q1: np.ndarray, limits: JointLimits) -> Trajectory:
    """Rest-to-rest minimum-jerk motion along the straight joint segment ``q0 -> q1``.

    Args:
        q0, q1: start and end joint positions [rad], shape (dof,).
        limits: the duration is the shortest meeting its velocity, acceleration and (when
            given) jerk limits.
    """
    q0 = np.asarray(q0, dtype=float)
    delta = np.asarray(q1, dtype=float) - q0
    span = np.abs(delta)
    duration = max(
        _MIN_DURATION,
        float(np.max(_PEAK_SD * span / limits.velocity)),
        float(np.sqrt(np.max(_PEAK_SDD * span / limits.acceleration))),
    )
    if limits.jerk is not None:
        duration = max(duration, float(np.cbrt(np.max(_PEAK_SDDD * span / limits.jerk))))
    T = duration
    coeffs = np.zeros((1, 6, q0.shape[0]))
    coeffs[0, 0] = q0
    coeffs[0, 3] = 10.0 * delta / T**3
    coeffs[0, 4] = -15.0 * delta / T**4
    coeffs[0, 5] = 6.0 * delta / T**5
    return Trajectory([0.0, T], coeffs)


def chain_of_quintics(path: np.ndarray, limits: JointLimits) -> Trajectory:
    """Rest-to-rest :func:`straight_quintic` along every segment of ``path`` (K, dof).

    Exactly on the straight segments (what the collision certificate proves), at the cost of
    stopping at every waypoint.
    """
    from arm.trajectory import concatenate

    pieces = [straight_quintic(a, b, limits) for a, b in zip(path[:-1], path[1:], strict=True)]
    return concatenate(pieces)


def chain_of_trapezoids(path: np.ndarray, limits: JointLimits) -> Trajectory:
    """Rest-to-rest time-optimal trapezoids (:func:`_toppra_straight`) along every segment of
    ``path`` (K, dof) [rad], for motions without a jerk limit (transits).

    Exactly on the straight segments like :func:`chain_of_quintics`, and faster: a quintic's
    duration meets the jerk limit too (UR5e: 0.76 s for 0.5 rad against the trapezoid's
    0.55 s).
    """
    from arm.trajectory import concatenate

    path = _dedupe(np.asarray(path, dtype=float))
    if path.shape[0] < 2:
        return Trajectory.hold(path[0], _MIN_DURATION)
    pieces = [_toppra_straight(a, b, limits) for a, b in zip(path[:-1], path[1:], strict=True)]
    return concatenate(pieces)


def transit_trajectory(
    path: np.ndarray,
    limits: JointLimits,
    *,
    gridpoints: int = 0,
    sample_dt: float = 0.01,
    bc_type: str = "clamped",
) -> Trajectory:
    """Time-optimal (toppra) rest-to-rest trajectory through the waypoints of ``path``.

    Args:
        path: joint waypoints [rad], shape (K, dof), K >= 2.
        limits: velocity and acceleration limits (scale them down for a margin).
        gridpoints: toppra grid size (0: chosen from the path length).
        sample_dt: the toppra solution is sampled at this interval [s] and rebuilt as
            piecewise quintic Hermite.
        bc_type: end conditions of the path spline through the waypoints: ``clamped`` (zero
            path tangent at the ends: hugs the straight segments, but toppra's grid can
            miss acceleration peaks there) or ``not-a-knot`` (faster, wider corners).

    Falls back to :func:`chain_of_quintics` if toppra fails.
    """
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = _dedupe(np.asarray(path, dtype=float))
    if path.shape[0] < 2:
        return Trajectory.hold(path[0], _MIN_DURATION)
    if path.shape[0] == 2:
        return _toppra_straight(path[0], path[1], limits)
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(lengths)])
    ss /= ss[-1]
    try:
        spline = ta.SplineInterpolator(ss, path, bc_type=bc_type)
        vlim = np.vstack([-limits.velocity, limits.velocity]).T
        alim = np.vstack([-limits.acceleration, limits.acceleration]).T
        constraints = [
            constraint.JointVelocityConstraint(vlim),
            constraint.JointAccelerationConstraint(
                alim, discretization_scheme=constraint.DiscretizationType.Interpolation
            ),
        ]
        n_grid = gridpoints or int(np.clip(40 * path.shape[0], 60, 300))
        inst = algo.TOPPRA(
            constraints,
            spline,
            parametrizer="ParametrizeConstAccel",
            gridpoints=np.linspace(0.0, 1.0, n_grid),
        )
        result = inst.compute_trajectory(0.0, 0.0)
    except Exception as error:  # noqa: BLE001 - toppra raises many kinds; fall back
        log.info("toppra failed (%s); quintic segments instead", error)
        result = None
    if result is None:
        return chain_of_quintics(path, limits)
    duration = float(result.duration)
    n = max(8, int(np.ceil(duration / sample_dt)) + 1)
    t = np.linspace(0.0, duration, n)
    q, qd, qdd = result.eval(t), result.evald(t), result.evaldd(t)
    q[0], q[-1] = path[0], path[-1]
    qd[0] = qd[-1] = 0.0
    # toppra starts and ends at rest with its (bang-bang) acceleration already on: keeping
    # that acceleration in the end samples keeps the rebuilt quintics consistent (forcing it
    # to zero made the first and last 10 ms overshoot the acceleration limit about 2x, and
    # the transit then fell back to stopping at every waypoint)
    return Trajectory.from_samples(t, q, qd, qdd)


def _toppra_straight(q0: np.ndarray, q1: np.ndarray, limits: JointLimits) -> Trajectory:
    """Time-optimal rest-to-rest along a straight segment: a trapezoid in s, exactly.

    The path is ``q0 + s (q1 - q0)``; the limits bound ds/dt and d2s/dt2 by the tightest joint.
    The trapezoid (or triangle) in s has piecewise-constant acceleration, so the result is
    three exact quadratic pieces on the straight segment.
    """
    delta = q1 - q0
    span = np.abs(delta)
    moving = span > 1e-12
    if not np.any(moving):
        return Trajectory.hold(q0, _MIN_DURATION)
    v = float(np.min(limits.velocity[moving] / span[moving]))
    a = float(np.min(limits.acceleration[moving] / span[moving]))
    t_acc = v / a
    if v * t_acc >= 1.0:  # triangle: never reaches v
        t_acc = float(np.sqrt(1.0 / a))
        v = a * t_acc
        t_cruise = 0.0
    else:
        t_cruise = (1.0 - v * t_acc) / v
    s1 = 0.5 * a * t_acc**2
    s2 = s1 + v * t_cruise
    pieces = [(t_acc, (0.0, 0.0, 0.5 * a)), (t_cruise, (s1, v, 0.0)), (t_acc, (s2, v, -0.5 * a))]
    breaks = [0.0]
    coeffs = []
    for duration, (c0, c1, c2) in pieces:
        if duration <= 1e-12:
            continue
        breaks.append(breaks[-1] + duration)
        piece = np.zeros((3, q0.shape[0]))
        piece[0] = q0 + c0 * delta
        piece[1] = c1 * delta
        piece[2] = c2 * delta
        coeffs.append(piece)
    return Trajectory(breaks, np.array(coeffs))


def cartesian_trajectory(
    path: np.ndarray,
    tcp_length: float,
    speed: float,
    limits: JointLimits,
    *,
    sample_dt: float = 0.01,
) -> Trajectory:
    """Rest-to-rest trajectory along the joint waypoints of a short Cartesian stage.

    A cubic spline through the waypoints (parameterised by TCP arc length) is run with the
    minimum-jerk scaling; the duration is the shortest keeping the TCP below ``speed`` and every
    joint within its velocity, acceleration and jerk limits.

    Args:
        path: joint waypoints [rad], shape (K, dof), K >= 2, evenly spaced along the TCP line.
        tcp_length: length of the TCP line [m].
        speed: top TCP speed [m/s].
        limits: joint limits (scaled for a margin).
        sample_dt: sampling interval of the rebuilt piecewise quintic [s].
    """
    path = _dedupe(np.asarray(path, dtype=float))
    if path.shape[0] == 2:
        return _stretched(straight_quintic(path[0], path[1], limits), tcp_length, speed)
    if path.shape[0] < 2:
        return Trajectory.hold(path[0], _MIN_DURATION)
    u = np.linspace(0.0, 1.0, path.shape[0])
    spline = CubicSpline(u, path, bc_type="not-a-knot")
    d1, d2, d3 = spline.derivative(1), spline.derivative(2), spline.derivative(3)
    tau = np.linspace(0.0, 1.0, 201)
    s, sd, sdd, sddd = _min_jerk(tau)
    P1, P2, P3 = d1(s), d2(s), d3(s)
    # At T = 1: joint rates; a duration T divides velocity by T, acceleration by T^2, jerk by T^3.
    qd1 = P1 * sd[:, None]
    qdd1 = P2 * (sd**2)[:, None] + P1 * sdd[:, None]
    qddd1 = P3 * (sd**3)[:, None] + 3.0 * P2 * (sd * sdd)[:, None] + P1 * sddd[:, None]
    T = max(
        _MIN_DURATION,
        _PEAK_SD * tcp_length / speed,
        float(np.max(np.abs(qd1) / limits.velocity)),
        float(np.sqrt(np.max(np.abs(qdd1) / limits.acceleration))),
    )
    if limits.jerk is not None:
        T = max(T, float(np.cbrt(np.max(np.abs(qddd1) / limits.jerk))))
    T *= 1.02  # the ratios above come from a grid; keep a little room between its points
    n = max(path.shape[0], int(np.ceil(T / sample_dt)) + 1)
    t = np.linspace(0.0, T, n)
    s, sd, sdd, _ = _min_jerk(t / T)
    P1, P2 = d1(s), d2(s)
    q = spline(s)
    qd = P1 * (sd / T)[:, None]
    qdd = P2 * ((sd / T) ** 2)[:, None] + P1 * (sdd / T**2)[:, None]
    q[0], q[-1] = path[0], path[-1]
    return Trajectory.from_samples(t, q, qd, qdd)


def _stretched(traj: Trajectory, tcp_length: float, speed: float) -> Trajectory:
    """``traj`` slowed down (if needed) so a straight TCP line of ``tcp_length`` stays <= speed."""
    need = _PEAK_SD * tcp_length / speed
    return traj.time_scaled(need / traj.duration) if need > traj.duration else traj


def _dedupe(path: np.ndarray) -> np.ndarray:
    """``path`` without consecutive repeated waypoints."""
    keep = [0]
    for k in range(1, path.shape[0]):
        if np.max(np.abs(path[k] - path[keep[-1]])) > 1e-9:
            keep.append(k)
    if len(keep) == 1 and path.shape[0] > 1:
        return path[[0]]
    return path[keep]

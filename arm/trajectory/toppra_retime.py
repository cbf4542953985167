"""Time-optimal retiming of a joint path under velocity and acceleration limits with toppra.

The geometric path is a cubic spline through the waypoints, parameterized by chord length
(so collinear waypoints stay on their line); consecutive repeated waypoints are dropped first,
and where the spline would leave the position limits between two waypoints, the midpoint of
their straight segment is added as a waypoint (repeatedly) until it does not.
toppra finds the fastest path velocity profile on a grid; the trajectory is rebuilt as a
piecewise quintic Hermite through the grid samples: position, velocity and toppra's one-sided
accelerations are exact at every grid point, so, as in toppra's solution, the acceleration
steps at grid points (bang-bang); the trajectory JSON carries both sides (``qdd_before``).

toppra enforces the limits only at its grid points, so the rebuilt trajectory can overshoot
slightly between them. The exact peaks of every piece are measured afterwards: from rest to
rest the trajectory is then uniformly time-scaled so that the tightest limit is touched and none
exceeded (this also removes any slack); with a non-zero boundary velocity, whose value a time
scaling would change, toppra is re-run with proportionally shrunk limits.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import _checks
from arm.trajectory.peaks import peak_abs
from arm.trajectory.result import TimingResult
from arm.trajectory.trajectory import Trajectory
from arm.trajectory.verify import verify_trajectory

log = logging.getLogger(__name__)

SOLVERS = ("seidel", "ecos", "cvxpy", "qpoases")


@dataclass(frozen=True)
class ToppraOptions:
    """Settings of :func:`toppra_retime`.

    Attributes:
        grid_points: None for ``points_per_segment`` grid points on each waypoint-to-waypoint
            segment of the path (knots on the grid, at least ``min_grid_points`` in all);
            N >= 3 for N points uniform in path length; 0 lets toppra propose its own grid
            (its default: hundreds of points, ~10x slower).
        points_per_segment: grid intervals per path segment when ``grid_points`` is None.
        min_grid_points: fewest grid points when ``grid_points`` is None.
        interval_checks: points per grid interval (ends included) where the limits are enforced;
            below 2, toppra's own joint-acceleration constraint (interpolation scheme) is used.
        solver: toppra solver wrapper (``seidel`` is the fast one shipped with toppra).
        limit_margin: fraction of each velocity/acceleration limit handed to toppra.
        max_passes: toppra runs allowed when boundary velocities forbid time scaling.
        verify_rate_hz: sampling rate of the final verification [Hz]; None skips it (the
            result then rests on the exact peaks measured for the rescaling, and on the
            waypoints lying within the position limits).
        touch_limits: from rest to rest, time-scale so that the tightest limit is touched exactly.
    """

    grid_points: int | None = None
    points_per_segment: int = 14
    min_grid_points: int = 30
    interval_checks: int = 4
    solver: str = "seidel"
    limit_margin: float = 1.0
    max_passes: int = 4
    verify_rate_hz: float | None = 1000.0
    touch_limits: bool = True

    def __post_init__(self) -> None:
        if self.grid_points is not None and self.grid_points != 0 and self.grid_points < 3:
            raise InvalidInput(
                "grid_points", self.grid_points, "None (per segment), 0 (toppra's) or >= 3"
            )
        if self.points_per_segment < 1 or self.min_grid_points < 3:
            raise InvalidInput(
                "points_per_segment/min_grid_points",
                [self.points_per_segment, self.min_grid_points],
                ">= 1 and >= 3",
            )
        if self.solver not in SOLVERS:
            raise InvalidInput("solver", self.solver, "one of " + ", ".join(SOLVERS))
        if not 0 < self.limit_margin <= 1:
            raise InvalidInput("limit_margin", self.limit_margin, "a fraction in (0, 1]")
        if self.max_passes < 1:
            raise InvalidInput("max_passes", self.max_passes, "at least 1")


def _spline_path(waypoints: np.ndarray, v0: np.ndarray, v1: np.ndarray):
    """A toppra spline path by chord length, tangent along the boundary velocities if any."""
    import toppra

    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    s0, s1 = float(np.linalg.norm(v0)), float(np.linalg.norm(v1))
    if s0 == 0.0 and s1 == 0.0:
        bc: Any = "not-a-knot" if waypoints.shape[0] > 2 else "natural"
    else:
        zero = np.zeros(waypoints.shape[1])
        start = (1, v0 / s0) if s0 > 0 else (2, zero)
        end = (1, v1 / s1) if s1 > 0 else (2, zero)
        bc = (start, end)
    return toppra.SplineInterpolator(ss, waypoints, bc_type=bc), ss, s0, s1


def _segment_ranges(path) -> tuple[np.ndarray, np.ndarray]:
    """Exact lowest and highest value of each joint on each spline segment, (K, dof) each.

    Each segment is a cubic in s: its extremes are at the ends or where the derivative (a
    quadratic) vanishes inside.
    """
    c = np.asarray(path.cspl.c)  # (4, K, dof), descending powers in (s - s_k)
    x = np.asarray(path.cspl.x)
    h = np.diff(x)[:, None]
    a3, a2, a1, a0 = c
    candidates = [a0, a0 + h * (a1 + h * (a2 + h * a3))]
    # derivative 3 a3 u^2 + 2 a2 u + a1 = 0
    qa, qb, qc = 3 * a3, 2 * a2, a1
    disc = qb * qb - 4 * qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        for u in ((-qb + root) / (2 * qa), (-qb - root) / (2 * qa), -qc / qb):
            inside = np.isfinite(u) & (u > 0) & (u < h) & (disc >= 0)
            u = np.where(inside, u, 0.0)
            value = a0 + u * (a1 + u * (a2 + u * a3))
            candidates.append(np.where(inside, value, a0))
    stack = np.stack(candidates)
    return stack.min(axis=0), stack.max(axis=0)


def _path_within_limits(waypoints: np.ndarray, v0, v1, limits: JointLimits, rounds: int = 8):
    """The spline path, with straight-segment midpoints inserted where it overshoots a
    position limit between waypoints (each insertion pulls the spline towards the segment)."""
    for _ in range(rounds):
        path, ss, s0, s1 = _spline_path(waypoints, v0, v1)
        low, high = _segment_ranges(path)
        outside = ((low < limits.lower) | (high > limits.upper)).any(axis=1)
        if not outside.any():
            break
        bad = np.flatnonzero(outside)
        midpoints = 0.5 * (waypoints[bad] + waypoints[bad + 1])
        waypoints = np.insert(waypoints, bad + 1, midpoints, axis=0)
        log.info("spline left the position limits on %d segments: midpoints added", bad.size)
    return path, ss, s0, s1, waypoints


def _interval_constraint_class():
    """toppra constraint enforcing the limits inside grid intervals, not only at grid points.

    On interval i, toppra's path acceleration u is constant and x = sd^2 is linear in s:
    x(s) = x_i + 2 (s - s_i) u. So at any s of the interval the joint acceleration
    q'(s) u + q''(s) x(s) and the squared joint velocity q'(s)^2 x(s) are linear in (u, x_i):
    the constraint is stacked at ``fractions`` of each interval (both ends included), which
    bounds the overshoot between grid points that plain collocation or interpolation leave.
    """
    import toppra.constraint as constraint

    class IntervalJointLimits(constraint.LinearConstraint):
        def __init__(self, vlim: np.ndarray, alim: np.ndarray, fractions: np.ndarray):
            super().__init__()
            self.vlim = np.asarray(vlim, dtype=float)
            self.alim = np.asarray(alim, dtype=float)
            self.fractions = np.asarray(fractions, dtype=float)
            self.dof = self.vlim.shape[0]
            self.identical = True
            self._format_string = "    Interval joint velocity and acceleration limits\n"

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            grid = np.asarray(gridpoints, dtype=float)
            delta = np.append(np.diff(grid), 0.0)  # (N + 1,)
            offsets = delta[:, None] * self.fractions[None, :]  # (N + 1, P)
            points = (grid[:, None] + offsets).ravel()
            dq = path(points, 1).reshape(grid.shape[0], -1, self.dof)
            ddq = path(points, 2).reshape(grid.shape[0], -1, self.dof)
            two_off = 2.0 * offsets[:, :, None]
            a_acc = dq + two_off * ddq
            b_acc = ddq
            dq2 = dq**2
            a_vel = two_off * dq2
            b_vel = dq2
            n = grid.shape[0]
            a = np.concatenate([a_acc.reshape(n, -1), a_vel.reshape(n, -1)], axis=1)
            b = np.concatenate([b_acc.reshape(n, -1), b_vel.reshape(n, -1)], axis=1)
            c = np.zeros_like(a)
            m_acc = a_acc.shape[1] * self.dof
            m = a.shape[1]
            eye_acc = np.eye(m_acc, m)
            F = np.vstack([eye_acc, -eye_acc, np.eye(m - m_acc, m, k=m_acc)])
            alim = np.tile(self.alim, a_acc.shape[1])
            vlim2 = np.tile(self.vlim**2, a_acc.shape[1])
            g = np.concatenate([alim, alim, vlim2])
            return a, b, c, F, g, None, None

    return IntervalJointLimits


@lru_cache(maxsize=64)
def _constraints(vlim: tuple[float, ...], alim: tuple[float, ...], checks: int) -> tuple:
    """toppra's constraint objects (cached: building toppra's ones formats strings, ~1 ms)."""
    import toppra.constraint as constraint

    v = np.array(vlim)
    a = np.array(alim)
    velocity = constraint.JointVelocityConstraint(np.column_stack([-v, v]))
    if checks < 2:
        return (velocity, constraint.JointAccelerationConstraint(np.column_stack([-a, a])))
    return (velocity, _interval_constraint_class()(v, a, np.linspace(0.0, 1.0, checks)))


def _grid(ss: np.ndarray, options: ToppraOptions) -> np.ndarray | None:
    """Grid points in path length (None: toppra proposes its own)."""
    if options.grid_points == 0:
        return None
    if options.grid_points is not None:
        return np.linspace(0.0, ss[-1], options.grid_points)
    segments = ss.shape[0] - 1
    per = max(options.points_per_segment, int(np.ceil((options.min_grid_points - 1) / segments)))
    fractions = np.arange(per) / per
    inner = (ss[:-1, None] + np.diff(ss)[:, None] * fractions[None, :]).ravel()
    return np.append(inner, ss[-1])


@lru_cache(maxsize=1)
def _install_solver_probe_cache() -> None:
    """toppra probes every solver package (importlib searches, ~1-2 ms) on each instance;
    the answer cannot change within a process, so remember it."""
    import toppra.solverwrapper as solverwrapper

    probe = solverwrapper.available_solvers
    if getattr(probe, "cache_info", None) is None:
        solverwrapper.available_solvers = lru_cache(maxsize=4)(probe)


def _parameterize(path, ss, limits: JointLimits, v_scale, a_scale, s0, s1, options):
    """One toppra run; returns (s, sd, sdd) at the grid or None with a reason."""
    import toppra.algorithm as algorithm

    _install_solver_probe_cache()
    constraints = list(
        _constraints(
            tuple((limits.velocity * v_scale).tolist()),
            tuple((limits.acceleration * a_scale).tolist()),
            options.interval_checks,
        )
    )
    grid = _grid(ss, options)
    instance = algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper=options.solver)
    sdd, sd, _ = instance.compute_parameterization(s0, s1)
    if sd is None or sdd is None or not np.all(np.isfinite(sd)):
        return None, f"toppra found no parameterization ({instance.problem_data.return_code})"
    s = np.asarray(instance.problem_data.gridpoints, dtype=float)
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    sdd = np.asarray(sdd, dtype=float)[: s.shape[0] - 1]
    return (s, sd, sdd), ""


def _rebuild(path, s, sd, sdd) -> Trajectory:
    """Piecewise quintic Hermite through the toppra grid samples.

    On each grid interval toppra's path acceleration is constant, so the joint acceleration
    steps at grid points: each piece takes the one-sided accelerations of its own interval
    (exact positions, velocities and accelerations at every grid point, both sides).
    """
    q = path(s)
    dq = path(s, 1)
    ddq = path(s, 2)
    speed = sd[:, None]
    qd = dq * speed
    curvature_term = ddq * speed**2
    after = np.empty_like(q)  # acceleration just after each grid point
    before = np.empty_like(q)  # and just before
    after[:-1] = curvature_term[:-1] + dq[:-1] * sdd[:, None]
    before[1:] = curvature_term[1:] + dq[1:] * sdd[:, None]
    after[-1] = before[-1]
    before[0] = after[0]
    ds = np.diff(s)
    dt = 2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-300)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return Trajectory.from_samples(t, q, qd, after, qdd_before=before)


def toppra_retime(
    waypoints: Any,
    limits: JointLimits,
    *,
    options: ToppraOptions | None = None,
    qd_start: Any = None,
    qd_goal: Any = None,
) -> TimingResult:
    """Time-optimal trajectory through ``waypoints`` under ``limits`` (velocity, acceleration).

    Args:
        waypoints: joint path [rad], shape (M, dof), M >= 2, within the position limits.
        limits: joint limits (jerk, if stated, is not limited by toppra and not checked).
        options: :class:`ToppraOptions`.
        qd_start, qd_goal: boundary velocities [rad/s], shape (dof,), zero when None; the path
            leaves and arrives along them.

    Returns:
        a :class:`TimingResult`; ``ok`` means the trajectory passed :func:`verify_trajectory`
        with every velocity and acceleration ratio <= 1 + 1e-6.
    """
    options = options or ToppraOptions()
    path_q = _checks.waypoint_array("waypoints", waypoints, limits)
    dof = limits.dof
    v0 = _checks.boundary("qd_start", qd_start, dof, limits.velocity)
    v1 = _checks.boundary("qd_goal", qd_goal, dof, limits.velocity)
    path_q = _checks.drop_repeats(path_q)
    if path_q.shape[0] == 1:
        if v0.any() or v1.any():
            raise InvalidInput("waypoints", "a path of zero length", "distinct waypoints")
        hold = Trajectory.hold(path_q[0], 1e-3)
        return TimingResult(True, hold, "", verify_trajectory(hold, limits, check_jerk=False))
    at_rest = not (v0.any() or v1.any())
    path, ss, s0, s1, path_q = _path_within_limits(path_q, v0, v1, limits)

    v_scale = a_scale = options.limit_margin
    info: dict[str, Any] = {"waypoints": int(path_q.shape[0]), "passes": 0}
    traj = None
    for _ in range(options.max_passes):
        info["passes"] += 1
        data, reason = _parameterize(path, ss, limits, v_scale, a_scale, s0, s1, options)
        if data is None:
            return TimingResult(False, None, reason, None, info)
        info["grid_points"] = int(data[0].shape[0])
        traj = _rebuild(path, *data)
        rv = float((peak_abs(traj, 1)[0] / limits.velocity).max())
        ra = float((peak_abs(traj, 2)[0] / limits.acceleration).max())
        info.update(velocity_ratio_before=rv, acceleration_ratio_before=ra)
        if at_rest:
            factor = max(rv, np.sqrt(ra))
            if factor > 1.0 or options.touch_limits:
                scale = factor * (1.0 + 1e-12)
                traj = traj.time_scaled(scale)
                info["time_scale"] = factor
                rv, ra = rv / scale, ra / scale**2  # exact: peaks scale with the time
            break
        if rv <= 1.0 and ra <= 1.0:
            break
        v_scale *= min(1.0, 1.0 / rv) * 0.9999
        a_scale *= min(1.0, 1.0 / ra) * 0.9999
    if options.verify_rate_hz is None:
        ok = max(rv, ra) <= 1.0 + 1e-6
        reason = "" if ok else f"velocity ratio {rv:.6g}, acceleration ratio {ra:.6g}"
        return TimingResult(ok, traj, reason, None, info)
    report = verify_trajectory(traj, limits, rate_hz=options.verify_rate_hz, check_jerk=False)
    reason = "" if report.ok else "; ".join(report.reasons)
    return TimingResult(report.ok, traj, reason, report, info)

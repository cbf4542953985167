"""Jerk-limited timing along the joint path of a short Cartesian stage, with moving ends.

A Cartesian stage (approach, detach, retreat) is a joint path P(u), u in [0, 1], through
waypoints evenly spaced along the TCP line (a not-a-knot cubic spline, as in
:func:`planning.picking.timing.cartesian_trajectory`). Its timing is a 1-D profile u(t) from
(u = 0, du/dt = ``u_rate_start``) to (u = 1, du/dt = ``u_rate_end``), time-optimal under
bounds on du/dt, d2u/dt2 and d3u/dt3 (ruckig, one degree of freedom): constant jerk between
switching times, instead of the minimum-jerk quintic whose peak jerk is 60 / T^3. The bounds
come from the TCP speed cap and from the joint limits divided by the largest |dP/du| on the
path; a profile that still misses a joint limit (the curvature terms) is recomputed with
tighter bounds, never time-scaled, so the boundary rates stay what the caller asked for.

``u_rate_start > 0`` lets a transit enter the approach line without stopping at the
pre-grasp; ``u_rate_end > 0`` lets the detach run on into the transit to the bin.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from arm.limits import JointLimits
from arm.trajectory import Trajectory, verify_trajectory

log = logging.getLogger(__name__)

#: Fraction of each bound handed to ruckig on the first try (the rest absorbs curvature; the
#: bounds come from the planning limits, already 0.95 of the arm's, and a profile that still
#: misses a limit of the arm is recomputed with tighter bounds: 0.9 cost bench orchard seeds
#: 0-4 0.02 s per fruit against 1.0).
FIRST_MARGIN = 1.0
#: Tries with tighter bounds before giving up.
TRIES = 4


@dataclass
class LinePath:
    """A Cartesian stage's joint path as a spline P(u), u in [0, 1].

    Attributes:
        spline: the cubic spline through the waypoints (evenly spaced in u).
        tcp_length: length of the TCP line [m].
        slope: largest |dP/du| of each joint along the path [rad], shape (dof,).
    """

    spline: CubicSpline
    tcp_length: float
    slope: np.ndarray

    @classmethod
    def through(cls, path: np.ndarray, tcp_length: float) -> LinePath:
        """The spline through ``path`` (K, dof), K >= 2, for a TCP line of ``tcp_length`` [m]."""
        path = np.asarray(path, dtype=float)
        u = np.linspace(0.0, 1.0, path.shape[0])
        bc = "not-a-knot" if path.shape[0] > 3 else "natural"
        spline = CubicSpline(u, path, bc_type=bc)
        grid = np.linspace(0.0, 1.0, 201)
        slope = np.max(np.abs(spline(grid, 1)), axis=0)
        return cls(spline, float(tcp_length), slope)

    def tangent(self, u: float) -> np.ndarray:
        """dP/du at ``u`` [rad], shape (dof,)."""
        return np.asarray(self.spline(u, 1), dtype=float)

    def max_rate(self, speed: float, limits: JointLimits) -> float:
        """Largest du/dt [1/s] keeping the TCP below ``speed`` [m/s] and joints within limits."""
        moving = self.slope > 1e-12
        joint = float(np.min(limits.velocity[moving] / self.slope[moving])) if moving.any() else 1e9
        return min(speed / self.tcp_length, joint)


def _profile_u(rate0, rate1, v_max, a_max, j_max):
    """1-D ruckig profile u: 0 -> 1 with rates rate0 -> rate1 (a 1-dof Trajectory) or None."""
    import ruckig

    from arm.trajectory.ruckig_motion import ruckig_to_trajectory

    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [float(rate0)]
    inp.current_acceleration = [0.0]
    inp.target_position = [1.0]
    inp.target_velocity = [float(rate1)]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [float(v_max)]
    inp.min_velocity = [0.0]
    inp.max_acceleration = [float(a_max)]
    inp.max_jerk = [float(j_max)]
    raw = ruckig.Trajectory(1)
    try:
        result = otg.calculate(inp, raw)
    except Exception as error:  # noqa: BLE001 - ruckig raises RuckigError (no public base)
        log.info("ruckig: %s", " ".join(str(error).split())[:200])
        return None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished) or raw.duration <= 0:
        return None
    return ruckig_to_trajectory(raw)


def line_trajectory(
    line: LinePath,
    speed: float,
    limits: JointLimits,
    verify_limits: JointLimits,
    *,
    u_rate_start: float = 0.0,
    u_rate_end: float = 0.0,
    sample_dt: float = 0.01,
    rate_hz: float = 1000.0,
) -> Trajectory | None:
    """Jerk-limited time-optimal trajectory along ``line`` (see the module docstring).

    Args:
        line: the stage's joint path.
        speed: top TCP speed [m/s].
        limits: joint limits the profile is planned with (scaled for a margin).
        verify_limits: the arm's limits the result must pass (velocity, acceleration, jerk).
        u_rate_start, u_rate_end: du/dt at the ends [1/s] (0: at rest).
        sample_dt: the joint trajectory is rebuilt as piecewise quintic from samples this far
            apart [s] (plus every switching time of the profile).
        rate_hz: verification rate [Hz].

    Returns:
        the trajectory, which starts at P(0) with joint velocity ``u_rate_start`` dP/du(0) and
        ends at P(1) with ``u_rate_end`` dP/du(1), or None when no profile passes.
    """
    moving = line.slope > 1e-12
    if not moving.any():
        return None
    v_max = line.max_rate(speed, limits)
    if max(u_rate_start, u_rate_end) > v_max * (1 + 1e-9):
        return None
    a_max = float(np.min(limits.acceleration[moving] / line.slope[moving]))
    j_lim = limits.jerk if limits.jerk is not None else 1e3 * limits.acceleration
    j_max = float(np.min(j_lim[moving] / line.slope[moving]))
    margin = FIRST_MARGIN
    for _ in range(TRIES):
        prof = _profile_u(u_rate_start, u_rate_end, v_max, margin * a_max, margin * j_max)
        if prof is None:
            return None
        traj = _compose(line, prof, sample_dt)
        report = verify_trajectory(traj, verify_limits, rate_hz=rate_hz, check_jerk=True)
        if report.ok:
            return traj
        worst = max(
            report.max_acceleration_ratio,
            report.max_jerk_ratio or 0.0,
            report.max_velocity_ratio,
        )
        if report.position_violation > 1e-6 or not np.isfinite(worst):
            return None
        log.debug("line profile misses a limit by %.3f: tighter bounds", worst)
        margin *= 0.97 / max(worst, 1.0 + 1e-3)
        if margin < 0.2:
            return None
    return None


def _compose(line: LinePath, prof: Trajectory, sample_dt: float) -> Trajectory:
    """q(t) = P(u(t)) sampled at ``sample_dt`` and at the profile's breaks, as quintics."""
    T = prof.duration
    grid = np.linspace(0.0, T, max(3, int(np.ceil(T / sample_dt)) + 1))
    breaks = prof.breaks
    # grid points very close to a switching time would make tiny, ill-conditioned pieces
    near = np.min(np.abs(grid[:, None] - breaks[None, :]), axis=1) < 0.2 * sample_dt
    t = np.union1d(grid[~near], breaks)
    s = prof.sample(t)
    u = np.clip(s.q[:, 0], 0.0, 1.0)
    ud, udd = s.qd[:, 0], s.qdd[:, 0]
    udd_before = prof.acceleration_before(t)[:, 0]
    P1, P2 = line.spline(u, 1), line.spline(u, 2)
    q = line.spline(u)
    qd = P1 * ud[:, None]
    qdd = P2 * (ud**2)[:, None] + P1 * udd[:, None]
    qdd_before = P2 * (ud**2)[:, None] + P1 * udd_before[:, None]
    q[0], q[-1] = line.spline(0.0), line.spline(1.0)
    return Trajectory.from_samples(t, q, qd, qdd, qdd_before=qdd_before)

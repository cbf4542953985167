"""Jerk-limited timing along the joint path of a short Cartesian stage, with moving ends.

A Cartesian stage (approach, detach, retreat) is a joint path P(u), u in [0, 1], through
waypoints evenly spaced along the TCP line (a not-a-knot cubic spline, as in
:func:`planning.picking.timing.cartesian_trajectory`). Its timing is a 1-D profile u(t) from
(u = 0, du/dt = ``u_rate_start``) to (u = 1, du/dt = ``u_rate_end``), time-optimal under
bounds on du/dt, d2u/dt2 and d3u/dt3 (ruckig, one degree of freedom): constant jerk between
switching times, instead of the minimum-jerk quintic whose peak jerk is 60 / T^3. The bounds
come from the TCP speed cap and from the joint limits divided by the largest |dP/du| on the
path, then (:func:`phase_bounds`) by the largest |dP/du| only where each bound acts: the
acceleration bound of the speeding-up phase over that phase's stretch of the line, the
slowing-down one over its own (a line whose joints move fastest per metre at the grasp end
may speed up harder at the other); a profile that still misses a joint limit (the curvature
terms) is recomputed with tighter bounds, never time-scaled, so the boundary rates stay what
the caller asked for. The TCP speed cap is the option's top speed, applied on the whole line.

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
#: Points of the slope profile |dP/du| kept per line (u evenly spaced).
SLOPE_GRID = 201
#: Rounds of phase-local bounds (:func:`phase_bounds`) tried after the whole-line ones.
PHASE_ROUNDS = 3


@dataclass
class LinePath:
    """A Cartesian stage's joint path as a spline P(u), u in [0, 1].

    Attributes:
        spline: the cubic spline through the waypoints (evenly spaced in u).
        tcp_length: length of the TCP line [m].
        slope: largest |dP/du| of each joint along the path [rad], shape (dof,).
        profile: |dP/du| of each joint at the ``SLOPE_GRID`` points u = k / (SLOPE_GRID - 1)
            [rad], shape (SLOPE_GRID, dof) (None: only ``slope`` is known).
    """

    spline: CubicSpline
    tcp_length: float
    slope: np.ndarray
    profile: np.ndarray | None = None

    @classmethod
    def through(cls, path: np.ndarray, tcp_length: float) -> LinePath:
        """The spline through ``path`` (K, dof), K >= 2, for a TCP line of ``tcp_length`` [m]."""
        path = np.asarray(path, dtype=float)
        u = np.linspace(0.0, 1.0, path.shape[0])
        bc = "not-a-knot" if path.shape[0] > 3 else "natural"
        spline = CubicSpline(u, path, bc_type=bc)
        grid = np.linspace(0.0, 1.0, SLOPE_GRID)
        profile = np.abs(spline(grid, 1))
        return cls(spline, float(tcp_length), np.max(profile, axis=0), profile)

    def slope_within(self, lo: float, hi: float) -> np.ndarray:
        """Largest |dP/du| of each joint over u in [lo, hi] [rad], shape (dof,): the grid
        points inside and one beyond each end (the whole-line ``slope`` without a profile)."""
        if self.profile is None:
            return self.slope
        n = self.profile.shape[0] - 1
        k0 = max(0, int(np.floor(lo * n)) - 1)
        k1 = min(n, int(np.ceil(hi * n)) + 1)
        return np.max(self.profile[k0 : k1 + 1], axis=0)

    def tangent(self, u: float) -> np.ndarray:
        """dP/du at ``u`` [rad], shape (dof,)."""
        return np.asarray(self.spline(u, 1), dtype=float)

    def max_rate(self, speed: float, limits: JointLimits) -> float:
        """Largest du/dt [1/s] keeping the TCP below ``speed`` [m/s] and joints within limits."""
        moving = self.slope > 1e-12
        joint = float(np.min(limits.velocity[moving] / self.slope[moving])) if moving.any() else 1e9
        return min(speed / self.tcp_length, joint)


def _profile_u(rate0, rate1, v_max, a_max, j_max, a_min=None):
    """1-D ruckig profile u: 0 -> 1 with rates rate0 -> rate1 (a 1-dof Trajectory) or None.

    ``a_max`` bounds d2u/dt2 while speeding up, ``a_min`` (default ``a_max``) while slowing
    down [1/s^2]."""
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
    inp.min_acceleration = [-float(a_max if a_min is None else a_min)]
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


@dataclass(frozen=True)
class RateBounds:
    """Bounds of a 1-D profile u(t) [1/s, 1/s^2, 1/s^3].

    Attributes:
        v: du/dt. a_up: d2u/dt2 while speeding up. a_down: -d2u/dt2 while slowing down.
        j: |d3u/dt3|.
    """

    v: float
    a_up: float
    a_down: float
    j: float

    def scaled(self, margin: float) -> RateBounds:
        """Acceleration and jerk bounds times ``margin`` (the velocity bound kept)."""
        return RateBounds(self.v, margin * self.a_up, margin * self.a_down, margin * self.j)

    def within(self, other: RateBounds) -> bool:
        """Every bound at most ``other``'s (up to rounding)."""
        tol = 1 + 1e-9
        return (
            self.a_up <= other.a_up * tol
            and self.a_down <= other.a_down * tol
            and self.j <= other.j * tol
        )


def _joint_bound(limit: np.ndarray, slope: np.ndarray) -> float:
    """min_j limit_j / slope_j over the joints that move (1e9 when none does)."""
    moving = slope > 1e-12
    return float(np.min(limit[moving] / slope[moving])) if moving.any() else 1e9


#: Samples of a profile in which its speeding-up and slowing-down phases are located.
PHASE_SAMPLES = 400


def phase_bounds(line: LinePath, prof: Trajectory, limits: JointLimits, v: float) -> RateBounds:
    """Bounds from the joint limits divided by the largest |dP/du| where each bound acts.

    d2u/dt2 > 0 only where ``prof`` speeds up and < 0 where it slows down (jerk only in
    those phases): each acceleration bound uses the slope over the u-range of its phase
    (:meth:`LinePath.slope_within`, widened by a sample each side), the jerk bound the
    slope over both phases; a phase the profile does not have gets the whole-line bound.
    The joint terms ``dP/du d2u/dt2`` and ``dP/du d3u/dt3`` then keep within the limits where
    they act; the curvature terms are left to the verifier (:func:`line_trajectory`).
    """
    t = np.linspace(prof.t_start, prof.t_end, PHASE_SAMPLES)
    smp = prof.sample(t)
    u, udd = smp.q[:, 0], smp.qdd[:, 0]
    scale = max(float(np.max(np.abs(udd))), 1e-12)
    j_lim = limits.jerk if limits.jerk is not None else 1e3 * limits.acceleration

    def hull(mask: np.ndarray) -> tuple[float, float] | None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return None
        lo, hi = max(0, idx[0] - 1), min(u.size - 1, idx[-1] + 1)
        return float(np.min(u[lo : hi + 1])), float(np.max(u[lo : hi + 1]))

    up = hull(udd > 1e-9 * scale)
    down = hull(udd < -1e-9 * scale)

    def slope(*spans) -> np.ndarray:
        spans = [sp for sp in spans if sp is not None]
        if not spans:
            return line.slope
        return np.max([line.slope_within(*sp) for sp in spans], axis=0)

    return RateBounds(
        v,
        _joint_bound(limits.acceleration, slope(up) if up else line.slope),
        _joint_bound(limits.acceleration, slope(down) if down else line.slope),
        _joint_bound(j_lim, slope(up, down)),
    )


def _profile(rate0: float, rate1: float, b: RateBounds):
    return _profile_u(rate0, rate1, b.v, b.a_up, b.j, a_min=b.a_down)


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
    phase_local: bool = True,
) -> Trajectory | None:
    """Jerk-limited time-optimal trajectory along ``line`` (see the module docstring).

    The first profile's bounds come from the largest slope |dP/du| anywhere on the line;
    with ``phase_local``, up to :data:`PHASE_ROUNDS` more profiles use the slopes only where
    each bound acts (:func:`phase_bounds`), and the fastest one whose own phases lie where
    its bounds hold is kept (the whole-line profile when none is faster, or when the faster
    one misses a limit of the arm after its retries).

    Args:
        line: the stage's joint path.
        speed: top TCP speed [m/s].
        limits: joint limits the profile is planned with (scaled for a margin).
        verify_limits: the arm's limits the result must pass (velocity, acceleration, jerk).
        u_rate_start, u_rate_end: du/dt at the ends [1/s] (0: at rest).
        sample_dt: the joint trajectory is rebuilt as piecewise quintic from samples this far
            apart [s] (plus every switching time of the profile).
        rate_hz: verification rate [Hz].
        phase_local: try the phase-local bounds.

    Returns:
        the trajectory, which starts at P(0) with joint velocity ``u_rate_start`` dP/du(0) and
        ends at P(1) with ``u_rate_end`` dP/du(1), or None when no profile passes.
    """
    plan = line_bounds(line, speed, limits, u_rate_start, u_rate_end, phase_local=phase_local)
    if plan is None:
        return None
    for bounds in plan[0]:
        traj = _fit(line, bounds, u_rate_start, u_rate_end, verify_limits, sample_dt, rate_hz)
        if traj is not None:
            return traj
    return None


def line_bounds(
    line: LinePath,
    speed: float,
    limits: JointLimits,
    u_rate_start: float = 0.0,
    u_rate_end: float = 0.0,
    *,
    phase_local: bool = True,
) -> tuple[list[RateBounds], float] | None:
    """The bounds :func:`line_trajectory` tries, in order, and the duration [s] of the first
    one's profile: no trajectory it returns is shorter (its retries only tighten bounds,
    and the later bounds' profiles are longer), so callers can rank by it. None when no
    profile exists."""
    if not (line.slope > 1e-12).any():
        return None
    v_max = line.max_rate(speed, limits)
    if max(u_rate_start, u_rate_end) > v_max * (1 + 1e-9):
        return None
    j_lim = limits.jerk if limits.jerk is not None else 1e3 * limits.acceleration
    a_all = _joint_bound(limits.acceleration, line.slope)
    whole = RateBounds(v_max, a_all, a_all, _joint_bound(j_lim, line.slope))
    prof = _profile(u_rate_start, u_rate_end, whole)
    if prof is None:
        return None
    if phase_local:
        best = _phase_local(line, prof, limits, v_max, u_rate_start, u_rate_end)
        if best is not None:
            return [best[0], whole], best[1]
    return [whole], prof.duration


def _phase_local(line, prof, limits, v_max, rate0, rate1) -> tuple[RateBounds, float] | None:
    """(bounds, duration [s]) of the fastest self-consistent phase-local profile faster than
    ``prof`` (the whole-line one), or None: each round re-derives the bounds from the last profile's
    phases (:func:`phase_bounds`); a profile whose phases reach slopes steeper than its
    bounds assumed is not kept, and the next round takes the tighter of both."""
    best, best_time = None, prof.duration - 1e-9
    used = None
    bounds = phase_bounds(line, prof, limits, v_max)
    for _ in range(PHASE_ROUNDS):
        if used is not None and used.within(bounds) and bounds.within(used):
            break
        nxt = _profile(rate0, rate1, bounds)
        if nxt is None:
            break
        own = phase_bounds(line, nxt, limits, v_max)
        if bounds.within(own):
            if nxt.duration < best_time:
                best, best_time = (bounds, nxt.duration), nxt.duration
            following = own
        else:
            following = RateBounds(
                v_max,
                min(bounds.a_up, own.a_up),
                min(bounds.a_down, own.a_down),
                min(bounds.j, own.j),
            )
        used, bounds = bounds, following
    return best


def _fit(line, bounds, rate0, rate1, verify_limits, sample_dt, rate_hz) -> Trajectory | None:
    """The profile under ``bounds`` composed with ``line``, verified against the arm's limits;
    recomputed with tighter acceleration and jerk bounds (up to :data:`TRIES` times) while it
    misses one (the curvature terms), or None."""
    margin = FIRST_MARGIN
    for _ in range(TRIES):
        prof = _profile(rate0, rate1, bounds.scaled(margin))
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

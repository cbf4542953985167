"""Jerk-limited motion with ruckig: point to point, and online re-targeting at the control rate.

ruckig's profiles have constant jerk between switching times, so a ruckig trajectory is exactly
piecewise cubic: it is converted to a :class:`Trajectory` with a break at every switching time
of every joint (positions, velocities and accelerations evaluated by ruckig at the breaks).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import _checks
from arm.trajectory.result import TimingResult
from arm.trajectory.trajectory import Trajectory, concatenate
from arm.trajectory.verify import verify_trajectory

MIN_PIECE = 1e-9  # [s] switching times closer than this are merged


def _require_jerk(limits: JointLimits) -> np.ndarray:
    if limits.jerk is None:
        raise InvalidInput("limits.jerk", None, "jerk limits [rad/s^3] (ruckig limits jerk)")
    return limits.jerk


def _input(limits: JointLimits, q0, v0, a0, q1, v1, a1):
    import ruckig

    inp = ruckig.InputParameter(limits.dof)
    inp.current_position = q0.tolist()
    inp.current_velocity = v0.tolist()
    inp.current_acceleration = a0.tolist()
    inp.target_position = q1.tolist()
    inp.target_velocity = v1.tolist()
    inp.target_acceleration = a1.tolist()
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = _require_jerk(limits).tolist()
    inp.max_position = limits.upper.tolist()
    inp.min_position = limits.lower.tolist()
    return inp


def _switch_times(trajectory) -> np.ndarray:
    """Every joint's switching times in a ruckig trajectory [s], sorted, from 0 to duration."""
    times = [0.0, float(trajectory.duration)]
    offset = 0.0
    for section, duration in zip(
        trajectory.profiles, trajectory.intermediate_durations, strict=False
    ):
        for profile in section:
            brake = profile.brake
            start = offset + float(brake.duration)
            times += (offset + np.cumsum(brake.t)).tolist()
            times += (start + np.cumsum(profile.t)).tolist()
        offset = float(duration)
    times = np.clip(np.array(times), 0.0, float(trajectory.duration))
    times.sort()
    keep = np.concatenate([[True], np.diff(times) > MIN_PIECE])
    times = times[keep]
    times[-1] = float(trajectory.duration)
    return times


def ruckig_to_trajectory(trajectory: Any) -> Trajectory:
    """Convert a calculated ``ruckig.Trajectory`` to a piecewise-cubic :class:`Trajectory`."""
    breaks = _switch_times(trajectory)
    states = [trajectory.at_time(float(t)) for t in breaks]
    p = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    a = np.array([s[2] for s in states])
    h = np.diff(breaks)[:, None]
    # Evaluate the acceleration just inside each piece's end, so a jerk step at the break does
    # not leak in; the jerk of a piece is its constant slope of acceleration.
    inner = np.array([trajectory.at_time(float(t))[2] for t in breaks[1:] - 0.25 * h[:, 0]])
    jerk = (inner - a[:-1]) / (0.75 * h)
    coeffs = np.stack([p[:-1], v[:-1], 0.5 * a[:-1], jerk / 6.0], axis=1)
    return Trajectory(breaks, coeffs)


def ruckig_point_to_point(
    q_start: Any,
    q_goal: Any,
    limits: JointLimits,
    *,
    qd_start: Any = None,
    qdd_start: Any = None,
    qd_goal: Any = None,
    qdd_goal: Any = None,
    verify_rate_hz: float = 1000.0,
) -> TimingResult:
    """Time-optimal jerk-limited motion from a state to a state, joints synchronised.

    Args:
        q_start, q_goal: positions [rad], shape (dof,), within the position limits.
        limits: joint limits with jerk limits.
        qd_start, qdd_start, qd_goal, qdd_goal: boundary velocities [rad/s] and accelerations
            [rad/s^2], shape (dof,), zero when None.
        verify_rate_hz: sampling rate of the verification [Hz].

    Returns:
        a :class:`TimingResult` whose trajectory passed :func:`verify_trajectory` (jerk
        included) when ``ok``.
    """
    import ruckig

    dof = limits.dof
    _require_jerk(limits)
    q0 = _checks.joint_vector("q_start", q_start, dof, limits)
    q1 = _checks.joint_vector("q_goal", q_goal, dof, limits)
    v0 = _checks.boundary("qd_start", qd_start, dof, limits.velocity)
    a0 = _checks.boundary("qdd_start", qdd_start, dof, limits.acceleration)
    v1 = _checks.boundary("qd_goal", qd_goal, dof, limits.velocity)
    a1 = _checks.boundary("qdd_goal", qdd_goal, dof, limits.acceleration)
    # the checks let a boundary value exceed its limit by 1e-12 (rounding); ruckig does not
    v0, v1 = (np.clip(v, -limits.velocity, limits.velocity) for v in (v0, v1))
    a0, a1 = (np.clip(a, -limits.acceleration, limits.acceleration) for a in (a0, a1))
    otg = ruckig.Ruckig(dof)
    raw = ruckig.Trajectory(dof)
    try:
        result = otg.calculate(_input(limits, q0, v0, a0, q1, v1, a1), raw)
    except (RuntimeError, ruckig.RuckigError) as error:
        # RuckigError is no RuntimeError: a boundary velocity equal to its limit, as a
        # junction at the line's top rate gives, may be refused to rounding ("target
        # velocity -2.984513 ... undercuts its minimum velocity limit -2.984513")
        return TimingResult(False, None, f"ruckig: {' '.join(str(error).split())}")
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        return TimingResult(False, None, f"ruckig: {result}")
    if raw.duration <= 0.0:
        traj = Trajectory.hold(q0, 1e-3)
    else:
        traj = ruckig_to_trajectory(raw)
    report = verify_trajectory(traj, limits, rate_hz=verify_rate_hz)
    reason = "" if report.ok else "; ".join(report.reasons)
    return TimingResult(report.ok, traj, reason, report, {"duration": float(raw.duration)})


def ruckig_through(
    waypoints: Any, limits: JointLimits, *, verify_rate_hz: float = 1000.0
) -> TimingResult:
    """Jerk-limited motion through waypoints (M, dof), stopping at each (ruckig community
    edition has no intermediate waypoints); repeated waypoints are skipped."""
    path = _checks.drop_repeats(_checks.waypoint_array("waypoints", waypoints, limits))
    if path.shape[0] == 1:
        return ruckig_point_to_point(path[0], path[0], limits, verify_rate_hz=verify_rate_hz)
    parts = []
    for i in range(path.shape[0] - 1):
        part = ruckig_point_to_point(path[i], path[i + 1], limits, verify_rate_hz=verify_rate_hz)
        if part.trajectory is None:
            return TimingResult(False, None, f"segment {i}: {part.reason}")
        parts.append(part.trajectory)
    traj = concatenate(parts)
    report = verify_trajectory(traj, limits, rate_hz=verify_rate_hz)
    reason = "" if report.ok else "; ".join(report.reasons)
    return TimingResult(report.ok, traj, reason, report, {"segments": len(parts)})


class FollowerState(NamedTuple):
    """One control step of :class:`JerkLimitedFollower`.

    Attributes:
        t: time since start [s].
        q, qd, qdd: commanded position [rad], velocity [rad/s], acceleration [rad/s^2], (dof,).
        finished: the target is reached (at rest there unless a target velocity was given).
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    finished: bool


class JerkLimitedFollower:
    """Online jerk-limited motion: step at the control rate, re-target at any time.

    Each :meth:`step` advances one control period along a time-optimal jerk-limited motion
    from the current commanded state to the current target; :meth:`set_target` may be called
    between steps (e.g. when the fruit estimate moves while the arm approaches) and the motion
    continues smoothly, within the limits, to the new target.

    Args:
        limits: joint limits with jerk limits.
        q: initial position [rad], shape (dof,).
        rate_hz: control rate [Hz] (125 for CB3, 500 for e-Series).
        qd, qdd: initial velocity and acceleration, zero when None.
    """

    def __init__(
        self,
        limits: JointLimits,
        q: Any,
        *,
        rate_hz: float = 500.0,
        qd: Any = None,
        qdd: Any = None,
    ):
        import ruckig

        _require_jerk(limits)
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InvalidInput("rate_hz", rate_hz, "a positive control rate [Hz]")
        self.limits = limits
        self.rate_hz = float(rate_hz)
        dof = limits.dof
        q0 = _checks.joint_vector("q", q, dof, limits)
        v0 = _checks.boundary("qd", qd, dof, limits.velocity)
        a0 = _checks.boundary("qdd", qdd, dof, limits.acceleration)
        self._otg = ruckig.Ruckig(dof, 1.0 / self.rate_hz)
        self._inp = _input(limits, q0, v0, a0, q0, np.zeros(dof), np.zeros(dof))
        self._out = ruckig.OutputParameter(dof)
        self._finished = True
        self._t = 0.0
        self._history = [(0.0, q0, v0, a0)]
        self._segments: list[tuple[float, Trajectory]] = []

    @property
    def state(self) -> FollowerState:
        """The current commanded state."""
        t, q, qd, qdd = self._history[-1]
        return FollowerState(t, q, qd, qdd, self._finished)

    def set_target(self, q_goal: Any, qd_goal: Any = None, qdd_goal: Any = None) -> None:
        """Move towards a new target from the current state (takes effect at the next step)."""
        dof = self.limits.dof
        q1 = _checks.joint_vector("q_goal", q_goal, dof, self.limits)
        v1 = _checks.boundary("qd_goal", qd_goal, dof, self.limits.velocity)
        a1 = _checks.boundary("qdd_goal", qdd_goal, dof, self.limits.acceleration)
        self._inp.target_position = q1.tolist()
        self._inp.target_velocity = v1.tolist()
        self._inp.target_acceleration = a1.tolist()
        self._finished = False

    def step(self) -> FollowerState:
        """Advance one control period and return the new commanded state."""
        import ruckig

        if not self._finished:
            result = self._otg.update(self._inp, self._out)
            if result not in (ruckig.Result.Working, ruckig.Result.Finished):
                raise InvalidInput("target", self._inp.target_position, f"reachable ({result})")
            if self._out.new_calculation and self._out.trajectory.duration > 0:
                self._segments.append((self._t, ruckig_to_trajectory(self._out.trajectory)))
            self._out.pass_to_input(self._inp)
            self._finished = result == ruckig.Result.Finished
        self._t += 1.0 / self.rate_hz
        state = (
            self._t,
            np.array(self._inp.current_position),
            np.array(self._inp.current_velocity),
            np.array(self._inp.current_acceleration),
        )
        self._history.append(state)
        return FollowerState(*state, self._finished)

    def run_until_finished(self, max_time: float = 60.0) -> FollowerState:
        """Step until the target is reached or ``max_time`` [s] has passed."""
        state = self.state
        steps = int(np.ceil(max_time * self.rate_hz))
        for _ in range(steps):
            if self._finished:
                break
            state = self.step()
        return state

    def history(self) -> Trajectory:
        """The commanded motion so far as a trajectory (exact: ruckig's own pieces)."""
        q0 = self._history[0][1]
        if not self._segments:
            return Trajectory.hold(q0, max(self._t, 1.0 / self.rate_hz))
        parts = []
        if self._segments[0][0] > 0:
            parts.append(Trajectory.hold(q0, self._segments[0][0]))
        ends = [start for start, _ in self._segments[1:]] + [self._t]
        for (start, segment), end in zip(self._segments, ends, strict=True):
            span = end - start
            if span <= 0:
                continue
            parts.append(segment.window(0.0, min(span, segment.duration)))
            if span > segment.duration + 1e-9:
                parts.append(Trajectory.hold(segment.q_end, span - segment.duration))
        return concatenate(parts, tolerance=1e-6)

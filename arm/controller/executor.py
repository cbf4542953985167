"""The executor: streams a verified trajectory to a backend, one target per control cycle.

Every cycle it reads the arm's state, checks it (arm-reported faults, a late cycle, a stale
state, tracking error), checks the next target (:class:`arm.controller.safety.CommandGuard`)
and sends it. Any failed check ends the stream with a controlled stop in the same cycle:
``backend.stop(deceleration)``; the executor then follows the arm until it is at rest and
returns the result. A fault latches: the executor refuses to move until :meth:`resume`.

Targets are sent ``lead`` ahead of the reference (default the backend's command latency), so
that the arm is on the reference when the target acts.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from arm.controller import faults as fk
from arm.controller.backend import (
    FAULT_EMERGENCY_STOP,
    FAULT_PROTECTIVE_STOP,
    MODE_STOPPING,
    ArmBackend,
)
from arm.controller.errors import ControllerError
from arm.controller.faults import Fault
from arm.controller.result import (
    PHASE_STOP,
    PHASE_TRACK,
    CycleStats,
    ExecutionLog,
    ExecutionResult,
    StopInfo,
    TrackingStats,
)
from arm.controller.safety import CollisionCheck, CommandGuard, Workspace, preflight
from arm.errors import InvalidInput
from arm.model import ArmModel
from arm.trajectory import Trajectory

log = logging.getLogger(__name__)

#: ``source(t) -> (q, qd, qdd)`` at time t [s] since the start.
TargetSource = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class ExecutorOptions:
    """Options of the executor (safety thresholds and the stop).

    Attributes:
        tracking_limit_joint: largest |q_ref - q| on any joint before a stop [rad].
        tracking_limit_tcp: largest TCP position error before a stop [m].
        deceleration: deceleration of controlled stops, leading joint [rad/s^2].
        late_factor: a cycle longer than late_factor x period is late.
        max_late_cycles: late cycles tolerated; one more stops the arm (watchdog).
        watchdog_grace: cycles at the start whose length is not judged (entering servo mode
            takes a client round trip on ur_rtde; the arm is at rest on its start target then).
        stale_cycles: this many cycles in a row without a fresh state sample stop the arm.
        start_tolerance: largest |q - q_start| to start a trajectory [rad].
        workspace: TCP box, or None (the CLI passes one around the arm).
        max_joint_step: collision-check resolution [rad] (see :mod:`arm.controller.safety`).
        lead: targets are sent this far ahead of the reference [s]; None is the backend's
            command latency.
        hold: time the final target is held after the trajectory's end [s], at least.
        settle_tolerance: after ``hold``, the final target is held until every joint is this
            close to it [rad] and slower than 10 x ``rest_speed`` for ``settle_cycles``
            fresh samples in a row ...
        settle_timeout: ... or this long after the end [s] (the result's reason says so).
        rest_speed: joint speed below which the arm counts as at rest [rad/s].
        stop_timeout: longest wait for rest after a stop beyond the deceleration time [s].
        check_jerk: fail the preflight on jerk above the limits.
    """

    tracking_limit_joint: float = 0.05
    tracking_limit_tcp: float = 0.01
    deceleration: float = 4.0
    late_factor: float = 1.5
    max_late_cycles: int = 0
    watchdog_grace: int = 2
    stale_cycles: int = 3
    start_tolerance: float = 0.01
    workspace: Workspace | None = None
    max_joint_step: float = 0.01
    lead: float | None = None
    hold: float = 0.02
    settle_tolerance: float = 5e-3
    settle_cycles: int = 5
    settle_timeout: float = 1.0
    rest_speed: float = 1e-3
    stop_timeout: float = 0.5
    check_jerk: bool = False

    def __post_init__(self) -> None:
        for name in ("tracking_limit_joint", "tracking_limit_tcp", "deceleration", "late_factor"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInput(f"executor.{name}", value, "a positive number")
        for name, least in (("max_late_cycles", 0), ("stale_cycles", 1), ("settle_cycles", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidInput(f"executor.{name}", value, f"an integer >= {least}")
        if self.workspace is not None and not isinstance(self.workspace, Workspace):
            raise InvalidInput(
                "executor.workspace", self.workspace, "a Workspace(lower, upper) box [m] or None"
            )


class Executor:
    """Streams trajectories to one backend (see the module docstring).

    Args:
        backend: a connected (or connectable) backend.
        arm: the arm model (limits, FK).
        options: :class:`ExecutorOptions`.
    """

    def __init__(
        self, backend: ArmBackend, arm: ArmModel, *, options: ExecutorOptions | None = None
    ):
        self.backend = backend
        self.arm = arm
        self.options = options or ExecutorOptions()
        self.guard = CommandGuard(arm, workspace=self.options.workspace)
        self._latched: Fault | None = None

    @property
    def latched_fault(self) -> Fault | None:
        """The fault that stopped the last execution, until :meth:`resume`."""
        return self._latched

    def resume(self) -> bool:
        """Acknowledge the latched fault (and the arm's); True when the arm reports none."""
        self.backend.connect()
        self.backend.clear_faults()
        state = self.backend.read_state()
        if state.faults:
            log.warning("arm still reports %s", ", ".join(state.faults))
            return False
        self._latched = None
        return True

    # ---- entry points -------------------------------------------------------------------

    def execute(
        self, traj: Trajectory, *, collision_check: CollisionCheck | None = None
    ) -> ExecutionResult:
        """Verify ``traj`` again, then stream it.

        Args:
            traj: the trajectory; it must start where the arm is.
            collision_check: ``f(Q (N, dof)) -> bool (N,)``, True where in collision.
        """
        o = self.options
        report = preflight(
            traj,
            self.arm,
            rate_hz=self.backend.rate_hz,
            collision_check=collision_check,
            workspace=o.workspace,
            max_joint_step=o.max_joint_step,
            check_jerk=o.check_jerk,
        )
        if not report.ok:
            return self._refused("preflight failed: " + "; ".join(report.reasons), report)
        return self._stream(traj.sample, traj.duration, report)

    def follow(self, source: TargetSource, duration: float) -> ExecutionResult:
        """Stream targets from an online ``source`` for ``duration`` [s], unverified.

        Only the per-command guard protects the arm here (for online targets such as
        re-targeting or teleoperation).
        """
        if not (math.isfinite(duration) and duration >= 0):
            raise InvalidInput("duration", duration, "a duration >= 0 [s]")

        def sample(t: float):
            q, qd, qdd = source(t)
            return _Sample(np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float))

        return self._stream(sample, duration, None)

    # ---- the loop -----------------------------------------------------------------------

    def _refused(self, reason: str, report=None) -> ExecutionResult:
        log.warning("refused: %s", reason)
        empty = _Recorder(self.arm.dof)
        return ExecutionResult(
            status="refused",
            reason=reason,
            backend=self.backend.info().name,
            duration=0.0,
            tracking=TrackingStats.from_log(empty.log()),
            faults=(self._latched,) if self._latched else (),
            cycles=CycleStats(self.backend.period, 0.0, 0.0, 0.0, 0, 0),
            preflight=report,
            log=empty.log(),
        )

    def _stream(self, sample, duration: float, report) -> ExecutionResult:
        o, backend, arm = self.options, self.backend, self.arm
        if self._latched is not None:
            return self._refused(
                f"fault latched ({self._latched.kind}): call resume() first", report
            )
        try:
            backend.connect()
        except ControllerError as error:
            return self._refused(str(error), report)
        state = backend.read_state()
        if state.faults:
            return self._refused(f"arm reports {', '.join(state.faults)}: resume first", report)
        start = sample(0.0)
        offset = float(np.max(np.abs(state.q - start.q)))
        if offset > o.start_tolerance:
            return self._refused(
                f"arm is {offset:.4f} rad from the trajectory start "
                f"(> {o.start_tolerance} rad): move there first",
                report,
            )
        period = backend.period
        lead = backend.command_latency if o.lead is None else o.lead
        q_end = sample(duration).q
        rec = _Recorder(arm.dof)
        fault: Fault | None = None
        t0 = prev_start = None
        last_state_time, stale, late, k, calm = None, 0, 0, -1, 0
        q_prev, t_prev_cmd = state.q.copy(), None
        while True:
            t_start = backend.init_period()
            k += 1
            t0 = t_start if t0 is None else t0
            t = t_start - t0
            state = backend.read_state()
            cycle_dt = math.nan if prev_start is None else t_start - prev_start
            prev_start = t_start
            if k >= o.watchdog_grace and cycle_dt > o.late_factor * period:
                late += 1
                if late > o.max_late_cycles and fault is None:
                    fault = Fault(
                        fk.LATE_CYCLE,
                        f"control cycle took {cycle_dt * 1e3:.2f} ms (period "
                        f"{period * 1e3:.2f} ms): watchdog stop",
                        t,
                    )
            fresh = state.connected and state.time != last_state_time
            last_state_time = state.time
            stale = 0 if fresh else stale + 1
            if fault is None and stale >= o.stale_cycles:
                fault = Fault(
                    fk.COMMUNICATION_LOST,
                    f"no fresh arm state for {stale} cycles: communication lost",
                    t,
                )
            if fault is None and state.faults:
                fault = _arm_fault(state, t)
            ref = _at(sample, t, duration)
            p_ref = arm.fk(ref.q)[:3, 3]
            p_act = arm.fk(state.q)[:3, 3]
            if fault is None and fresh:
                e_q = float(np.max(np.abs(ref.q - state.q)))
                e_p = float(np.linalg.norm(p_ref - p_act))
                if e_q > o.tracking_limit_joint or e_p > o.tracking_limit_tcp:
                    fault = Fault(
                        fk.TRACKING_ERROR,
                        f"tracking error {e_q:.4f} rad / {e_p * 1e3:.2f} mm above the limits "
                        f"{o.tracking_limit_joint} rad / {o.tracking_limit_tcp * 1e3:.1f} mm",
                        t,
                    )
            q_cmd = None
            near = (
                float(np.max(np.abs(state.q - q_end))) <= o.settle_tolerance
                and float(np.max(np.abs(state.qd))) < 10 * o.rest_speed
            )
            calm = calm + 1 if near and fresh else 0
            settled = t > duration + o.hold and (
                t > duration + o.settle_timeout or calm >= o.settle_cycles
            )
            if fault is None and not settled:
                cmd = _at(sample, t + lead, duration)
                dt = period if t_prev_cmd is None else max(period, t - t_prev_cmd)
                bad = self.guard.check(cmd.q, cmd.qd, q_prev, dt)
                if bad is not None:
                    fault = Fault(bad[0], bad[1] + ": target not sent", t)
                else:
                    q_cmd = cmd.q
            rec.add(t, PHASE_TRACK, ref, q_cmd, state, p_ref, p_act, cycle_dt)
            if fault is not None:
                return self._stop(fault, rec, t0, t, state, late, report)
            if q_cmd is None:
                break
            try:
                backend.servo(cmd.q, cmd.qd, cmd.qdd)
            except ControllerError as error:
                again = backend.read_state()  # a refused target: did the arm stop itself?
                fault = _arm_fault(again, t) if again.faults else None
                fault = fault or Fault(fk.BACKEND_ERROR, str(error), t)
                return self._stop(fault, rec, t0, t, state, late, report)
            q_prev, t_prev_cmd = cmd.q, t
            backend.wait_period(t_start)
        try:
            backend.finish()
        except ControllerError as error:
            log.warning("ending the stream: %s", error)
        error = float(np.max(np.abs(state.q - q_end)))
        reason = (
            "ran to the end"
            if error <= o.settle_tolerance
            else f"ran to the end; {error:.4f} rad from the end point after {o.settle_timeout} s"
        )
        return self._result("completed", reason, rec, (), None, late, report)

    def _stop(self, fault, rec, t0, t_detect, state, late, report) -> ExecutionResult:
        """Stop in the detecting cycle, then follow the arm until it is at rest."""
        o, backend = self.options, self.backend
        log.warning("stopping: %s: %s", fault.kind, fault.message)
        self._latched = fault
        speed = float(np.max(np.abs(state.qd)))
        try:
            backend.stop(o.deceleration)
        except Exception as error:  # noqa: BLE001 - a failed stop is reported, not raised
            log.error("stop failed: %s", error)
        bound = t_detect + backend.period + speed / o.deceleration
        deadline = bound + o.stop_timeout
        stopped_at = None
        last_time = state.time
        t_start = backend.init_period()
        while True:
            backend.wait_period(t_start)
            t_start = backend.init_period()
            t = t_start - t0
            state = backend.read_state()
            fresh = state.connected and state.time != last_time
            last_time = state.time
            p_act = self.arm.fk(state.q)[:3, 3]
            rec.add(t, PHASE_STOP, rec.last_ref, None, state, rec.last_p_ref, p_act, math.nan)
            if fault.kind == fk.BACKEND_ERROR and state.faults:
                fault = _arm_fault(state, fault.time)  # the arm's own stop explains it
            at_rest = backend.is_stopped(state, o.rest_speed) and state.mode != MODE_STOPPING
            if fresh and at_rest:
                stopped_at = t
                break
            if t > deadline:
                break
        self._latched = fault
        stop = StopInfo(t_detect, speed, o.deceleration, stopped_at, bound)
        return self._result("stopped", fault.message, rec, (fault,), stop, late, report)

    def _result(self, status, reason, rec, faults, stop, late, report) -> ExecutionResult:
        log_ = rec.log()
        dt = log_.cycle_dt[np.isfinite(log_.cycle_dt)]
        period = self.backend.period
        cycles = CycleStats(
            period=period,
            p50=float(np.percentile(dt, 50)) if dt.size else 0.0,
            p99=float(np.percentile(dt, 99)) if dt.size else 0.0,
            max=float(dt.max()) if dt.size else 0.0,
            late=late,
            count=len(log_),
        )
        return ExecutionResult(
            status=status,
            reason=reason,
            backend=self.backend.info().name,
            duration=float(log_.t[-1] - log_.t[0]) if len(log_) else 0.0,
            tracking=TrackingStats.from_log(log_),
            faults=tuple(faults),
            cycles=cycles,
            stop=stop,
            preflight=report,
            log=log_,
        )


def _arm_fault(state, t: float) -> Fault:
    """The fault for the stops an arm reports by itself."""
    if FAULT_EMERGENCY_STOP in state.faults:
        kind = fk.EMERGENCY_STOP
    elif FAULT_PROTECTIVE_STOP in state.faults:
        kind = fk.PROTECTIVE_STOP
    else:
        kind = fk.BACKEND_ERROR
    return Fault(
        kind, f"arm reported {', '.join(state.faults)}: clear it on the arm, then resume", t
    )


def _at(sample, t: float, duration: float):
    """The sample at ``t`` [s]; from the end on, the end point held (acceleration zero: a
    trajectory's last piece may end with a nonzero one-sided acceleration)."""
    if t < duration:
        return sample(t)
    end = sample(duration)
    return _Sample(end.q, end.qd, np.zeros_like(end.q))


@dataclass(frozen=True)
class _Sample:
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class _Recorder:
    """Collects log rows in lists; :meth:`log` turns them into arrays."""

    def __init__(self, dof: int):
        self.dof = dof
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "t", "phase", "q_ref", "qd_ref", "qdd_ref", "q_cmd", "q", "qd", "p_ref", "p",
                "cycle_dt",
            )
        }  # fmt: skip
        self.last_ref = None
        self.last_p_ref = np.zeros(3)

    def add(self, t, phase, ref, q_cmd, state, p_ref, p, cycle_dt) -> None:
        r = self.rows
        r["t"].append(t)
        r["phase"].append(phase)
        r["q_ref"].append(ref.q)
        r["qd_ref"].append(ref.qd)
        r["qdd_ref"].append(ref.qdd)
        r["q_cmd"].append(np.full(self.dof, np.nan) if q_cmd is None else q_cmd)
        r["q"].append(state.q)
        r["qd"].append(state.qd)
        r["p_ref"].append(p_ref)
        r["p"].append(p)
        r["cycle_dt"].append(cycle_dt)
        self.last_ref, self.last_p_ref = ref, p_ref

    def log(self) -> ExecutionLog:
        r = self.rows
        n = len(r["t"])

        def arr(key: str, width: int) -> np.ndarray:
            return np.array(r[key], dtype=float).reshape(n, width)

        return ExecutionLog(
            t=np.array(r["t"], dtype=float),
            phase=np.array(r["phase"], dtype=int),
            q_ref=arr("q_ref", self.dof),
            qd_ref=arr("qd_ref", self.dof),
            qdd_ref=arr("qdd_ref", self.dof),
            q_cmd=arr("q_cmd", self.dof),
            q=arr("q", self.dof),
            qd=arr("qd", self.dof),
            p_ref=arr("p_ref", 3),
            p=arr("p", 3),
            cycle_dt=np.array(r["cycle_dt"], dtype=float),
        )

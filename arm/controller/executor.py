"""The executor: streams a verified trajectory to a backend, one target per control cycle.

Every cycle it reads the arm's state, checks it (arm-reported faults, a late cycle, a stale
state, tracking error), checks the next target (:class:`arm.controller.safety.CommandGuard`)
and sends it. Any failed check ends the stream with a controlled stop in the same cycle:
``backend.stop(deceleration)``; the executor then follows the arm until it is at rest and
returns the result. A fault latches: the executor refuses to move until :meth:`resume`. A
run completes only with the arm at the trajectory's end point (position and speed within the
settle tolerances, within the settle time), else a ``not_settled`` fault stops it. Late
cycles are judged by a budget (:mod:`arm.controller.late_budget`).

Targets are sent ``lead`` ahead of the reference (default the backend's command latency), so
that the arm is on the reference when the target acts.

Per cycle the work is small: a verified trajectory is sampled and guarded once, before motion,
at the control period (:mod:`arm.controller.targets`); the loop looks rows up, computes the
measured TCP with a compiled kernel on reused buffers and writes the log into preallocated
arrays; the tracking checks run in one compiled call (:mod:`arm.controller.cycle_kernel`) and
the cyclic garbage collector is paused for the run (:func:`collector_paused`). The CPU time of
each cycle is logged (``ExecutionLog.cpu``).

Any exception from the backend during the stream (a lost or frozen controller, a refused
command) becomes a ``backend_error`` fault: the executor commands a stop (or records that it
could not), returns the log so far and latches the fault.
"""

from __future__ import annotations

import gc
import logging
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from arm.controller import faults as fk
from arm.controller.backend import (
    FAULT_EMERGENCY_STOP,
    FAULT_PROTECTIVE_STOP,
    MODE_STOPPING,
    ArmBackend,
)
from arm.controller.cycle_kernel import CycleChecks
from arm.controller.errors import ControllerError
from arm.controller.faults import Fault
from arm.controller.late_budget import LateBudget
from arm.controller.realtime import realtime_scheduling
from arm.controller.result import (
    PHASE_STOP,
    PHASE_TRACK,
    CycleStats,
    ExecutionLog,
    ExecutionResult,
    ExecutionStatus,
    StopInfo,
    TrackingStats,
)
from arm.controller.safety import CollisionCheck, CommandGuard, Workspace, preflight
from arm.controller.targets import (
    LiveTargets,
    TableCommands,
    TargetSource,
    TargetTable,
    TcpPoint,
)
from arm.controller.time_slice import DEFAULT_SLICE, custom_slice
from arm.errors import InvalidInput
from arm.model import ArmModel
from arm.trajectory import Trajectory

log = logging.getLogger(__name__)

__all__ = ["Executor", "ExecutorOptions", "TargetSource"]


@dataclass(frozen=True)
class ExecutorOptions:
    """Options of the executor (safety thresholds and the stop).

    Attributes:
        tracking_limit_joint: largest |q_ref - q| on any joint before a stop [rad].
        tracking_limit_tcp: largest TCP position error before a stop [m].
        deceleration: deceleration of controlled stops, leading joint [rad/s^2].
        late_factor: a cycle longer than late_factor x period is late.
        max_late_cycles: streamed: late cycles tolerated within any ``late_window``, each at
            most ``late_limit`` long; one more, or a longer one, stops the arm (watchdog; the
            budget's reasons: :mod:`arm.controller.late_budget`). 0: the first late cycle
            stops. Script mode: any late monitoring cycle stops.
        late_limit: the longest late cycle the budget tolerates [s].
        late_window: the budget's sliding window [s].
        watchdog_grace: cycles at the start whose length is not judged (entering servo mode
            takes a client round trip on ur_rtde; the arm is at rest on its start target then).
        stale_cycles: this many cycles in a row without a fresh state sample stop the arm.
        start_tolerance: largest |q - q_start| to start a trajectory [rad].
        workspace: TCP box, or None (the CLI passes one around the arm).
        max_joint_step: collision-check resolution [rad] (see :mod:`arm.controller.safety`).
        lead: targets are sent this far ahead of the reference [s]; None is the backend's
            command latency.
        hold: time the final target is held after the trajectory's end [s], at least.
        settle_tolerance: completion needs every joint this close to the trajectory's end
            point [rad] ...
        settle_speed: ... and slower than this [rad/s], for ``settle_cycles`` fresh samples
            in a row, after ``hold`` ...
        settle_timeout: ... within this long after the trajectory's end [s]; otherwise a
            ``not_settled`` fault stops the arm (a segment cut short never completes).
        rest_speed: joint speed below which the arm counts as at rest [rad/s].
        stop_timeout: longest wait for rest after a stop beyond the deceleration time [s].
        rt_priority: the control (or monitoring) loop runs under SCHED_FIFO at this priority
            where permitted (:mod:`arm.controller.realtime`), normal scheduling before and
            after it; 0: normal throughout.
        slice: at normal priority the loop's thread asks the kernel for this EEVDF time
            slice [s] (:mod:`arm.controller.time_slice`: it then preempts a busy process on
            waking), its previous slice after; 0, or a kernel that refuses: the default.
        check_jerk: fail the preflight on jerk above the spec's ``max_jerk`` and guard every
            command's jerk; refused for a spec without ``max_jerk`` (see
            :mod:`arm.controller.safety` for why it is off by default).
    """

    tracking_limit_joint: float = 0.05
    tracking_limit_tcp: float = 0.01
    deceleration: float = 4.0
    late_factor: float = 1.5
    max_late_cycles: int = 5
    late_limit: float = 0.010
    late_window: float = 1.0
    watchdog_grace: int = 2
    stale_cycles: int = 3
    start_tolerance: float = 0.01
    workspace: Workspace | None = None
    max_joint_step: float = 0.01
    lead: float | None = None
    hold: float = 0.02
    settle_tolerance: float = 5e-3
    settle_speed: float = 0.01
    settle_cycles: int = 5
    settle_timeout: float = 1.0
    rest_speed: float = 1e-3
    stop_timeout: float = 0.5
    rt_priority: int = 0
    slice: float = DEFAULT_SLICE
    check_jerk: bool = False

    def __post_init__(self) -> None:
        for name in (
            "tracking_limit_joint", "tracking_limit_tcp", "deceleration", "late_factor",
            "late_limit", "late_window", "settle_tolerance", "settle_speed", "settle_timeout",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInput(f"executor.{name}", value, "a positive number")
        for name, least in (("max_late_cycles", 0), ("stale_cycles", 1), ("settle_cycles", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidInput(f"executor.{name}", value, f"an integer >= {least}")
        value = self.rt_priority
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 99:
            raise InvalidInput("executor.rt_priority", value, "1..99, or 0 for normal scheduling")
        if not (isinstance(self.slice, int | float) and (
            self.slice == 0 or 0.0001 <= self.slice <= 0.1
        )):
            raise InvalidInput("executor.slice", self.slice, "0 or 0.0001..0.1 [s]")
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
        if self.options.check_jerk and arm.limits.jerk is None:
            raise InvalidInput(
                "executor.check_jerk", True, f"an arm spec with max_jerk ({arm.name} states none)"
            )
        self.guard = CommandGuard(
            arm, workspace=self.options.workspace, check_jerk=self.options.check_jerk
        )
        self._latched: Fault | None = None
        self._live: tuple | None = None  # (recorder, preflight) of the execution under way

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

        The trajectory is sampled once at the control period (:class:`TargetTable`) and every
        sample is guarded before motion; the loop then only looks rows up.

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
        table = TargetTable(traj, self.arm, self.guard, self.backend.period)
        if getattr(self.backend, "runs_programs", False):
            if table.first_bad < table.n:
                kind, message = table.bad
                return self._refused(f"{kind}: {message}", report)
            with self._loop_scheduling():
                return self._run_program(table, report)
        with self._loop_scheduling():
            return self._stream(
                lambda q0: (table, TableCommands(table, self.guard, q0), table.q[-1]),
                table.duration,
                report,
            )

    def follow(
        self,
        source: TargetSource,
        duration: float,
        *,
        collision_check: CollisionCheck | None = None,
    ) -> ExecutionResult:
        """Stream targets from an online ``source`` for ``duration`` [s], unverified.

        Only the per-command guard protects the arm here (for online targets such as
        re-targeting or teleoperation): limits, speed, acceleration (and jerk with
        ``check_jerk``), the TCP box and, when ``collision_check`` is given, a collision
        check of every target before it is sent.
        """
        if not (math.isfinite(duration) and duration >= 0):
            raise InvalidInput("duration", duration, "a duration >= 0 [s]")

        def make(q0):
            live = LiveTargets(source, self.arm, self.guard, duration, q0, collision_check)
            return live, live, live.q_end

        with self._loop_scheduling():
            return self._stream(make, duration, None)

    def fail(self, message: str) -> ExecutionResult:
        """A backend failure between streams (a gripper action, ...): latched as a
        ``backend_error`` fault, the arm commanded to stop (the result says if it could not)."""
        fault = Fault(fk.BACKEND_ERROR, message, 0.0)
        log.info("stopping: %s: %s", fault.kind, message)
        self._latched = fault
        reason = message
        try:
            self.backend.stop(self.options.deceleration)
        except Exception as error:  # noqa: BLE001 - reported in the result
            reason = f"{message}; the stop could not be commanded ({_one_line(error)})"
        empty = _Recorder(self.arm.dof, 0).log()
        return ExecutionResult(
            status=ExecutionStatus.STOPPED,
            reason=reason,
            backend=self.backend.info().name,
            duration=0.0,
            tracking=TrackingStats.from_log(empty),
            faults=(fault,),
            cycles=CycleStats(self.backend.period, 0.0, 0.0, 0.0, 0, 0),
            log=empty,
        )

    def snapshot(self, kind: str, message: str) -> ExecutionResult:
        """The execution under way, ended by a fault ``kind`` / ``message`` now: its log so
        far, the fault latched (an empty log between executions).

        For a handler that must report while the loop is stuck inside a backend call that
        will not return (:mod:`arm.controller.call_watchdog`): it reads the loop's state from
        another thread, so the loop must not be running.
        """
        live = self._live
        rec, report = live or (_Recorder(self.arm.dof, 0), None)
        t = float(rec.a["t"][rec.n - 1]) if rec.n else 0.0
        fault = Fault(kind, message, t)
        # a fault found in the loop comes first (the stuck call was its stop)
        found = (self._latched, fault) if live and self._latched else (fault,)
        self._latched = found[0]
        dt = rec.a["cycle_dt"][: rec.n]
        late = int(np.sum(dt > self.options.late_factor * self.backend.period))
        return self._result(
            ExecutionStatus.STOPPED, found[0].message, rec, found, None, late, report
        )

    # ---- the loop -----------------------------------------------------------------------

    @contextmanager
    def _loop_scheduling(self):
        """The loop's conditions: the collector paused, the slice, then SCHED_FIFO if asked
        (undone in reverse order)."""
        with collector_paused(), custom_slice(self.options.slice):
            with realtime_scheduling(self.options.rt_priority):
                yield

    def _refused(self, reason: str, report=None) -> ExecutionResult:
        log.warning("refused: %s", reason)
        self._live = None
        empty = _Recorder(self.arm.dof, 0).log()
        return ExecutionResult(
            status=ExecutionStatus.REFUSED,
            reason=reason,
            backend=self.backend.info().name,
            duration=0.0,
            tracking=TrackingStats.from_log(empty),
            faults=(self._latched,) if self._latched else (),
            cycles=CycleStats(self.backend.period, 0.0, 0.0, 0.0, 0, 0),
            preflight=report,
            log=empty,
        )

    def _stream(self, make_targets, duration: float, report) -> ExecutionResult:
        o, backend = self.options, self.backend
        if self._latched is not None:
            return self._refused(
                f"fault latched ({self._latched.kind}): call resume() first", report
            )
        try:
            backend.connect()
            state = backend.read_state()
        except Exception as error:  # noqa: BLE001 - any backend failure refuses, never raises
            return self._refused(f"backend: {_one_line(error)}", report)
        if state.faults:
            return self._refused(f"arm reports {', '.join(state.faults)}: resume first", report)
        refs, commands, q_end = make_targets(state.q)
        q0 = refs.ref(0.0)[0]
        offset = float(np.max(np.abs(state.q - q0)))
        if offset > o.start_tolerance:
            return self._refused(
                f"arm is {offset:.4f} rad from the trajectory start "
                f"(> {o.start_tolerance} rad): move there first",
                report,
            )
        period = backend.period
        lead = backend.command_latency if o.lead is None else o.lead
        budget = LateBudget(period, o.late_factor, o.late_limit, o.max_late_cycles, o.late_window)
        rec = _Recorder(self.arm.dof, int((duration + o.settle_timeout) / period) + 64)
        self._live = (rec, report)
        checks = CycleChecks(self.arm, q_end)
        clock = time.thread_time
        fault: Fault | None = None
        t0 = prev_start = None
        t = 0.0
        last_state_time, stale, k, calm = None, 0, -1, 0
        stale_dt = 0.0  # the longest cycle since the last fresh state [s]
        t_prev_cmd = None
        settle_end, timeout_end = duration + o.hold, duration + o.settle_timeout
        prepare = getattr(backend, "prepare_stream", None)
        if prepare is not None:  # last before the loop: the arm's watchdog runs from here
            try:
                prepare(state.q)  # a slow first command would put the reference ahead
            except Exception as error:  # noqa: BLE001 - nothing moved: a refusal
                return self._refused(f"backend: {_one_line(error)}", report)
        while True:
            try:
                t_start = backend.init_period()
                c0 = clock()
                state = backend.read_state()
            except Exception as error:  # noqa: BLE001 - a backend failure is a fault
                fault = Fault(fk.BACKEND_ERROR, f"backend failed: {_one_line(error)}", t)
                return self._stop(fault, rec, t0 or 0.0, t, state, budget.late, report)
            k += 1
            t0 = t_start if t0 is None else t0
            t = t_start - t0
            cycle_dt = math.nan if prev_start is None else t_start - prev_start
            prev_start = t_start
            if k >= o.watchdog_grace:
                why = budget.judge(t, cycle_dt, rec.a["cpu"][rec.n - 1] if rec.n else math.nan)
                if why is not None and fault is None:
                    fault = Fault(fk.LATE_CYCLE, why, t)
            fresh = state.connected and state.time != last_state_time
            last_state_time = state.time
            stale = 0 if fresh else stale + 1
            stale_dt = 0.0 if fresh or math.isnan(cycle_dt) else max(stale_dt, cycle_dt)
            if fault is None and stale >= o.stale_cycles:
                # the loop's own timing says whether it read late or the state did not come
                fault = Fault(
                    fk.COMMUNICATION_LOST,
                    f"no fresh arm state for {stale} cycles (the longest {stale_dt * 1e3:.2f} "
                    f"ms, period {period * 1e3:.2f} ms): communication lost",
                    t,
                )
            if fault is None and state.faults:
                fault = _arm_fault(state, t)
            q_ref, qd_ref, qdd_ref, p_ref = refs.ref(t)
            e_q, e_p, d_end, v_top = checks(state.q, state.qd, q_ref, p_ref)
            p_act = checks.p
            if fault is None and fresh:
                if e_q > o.tracking_limit_joint or e_p > o.tracking_limit_tcp:
                    fault = Fault(
                        fk.TRACKING_ERROR,
                        f"tracking error {e_q:.4f} rad / {e_p * 1e3:.2f} mm above the limits "
                        f"{o.tracking_limit_joint} rad / {o.tracking_limit_tcp * 1e3:.1f} mm",
                        t,
                    )
            cmd = None
            if fresh:  # a repeated sample neither counts nor breaks the run of calm ones
                calm = calm + 1 if d_end <= o.settle_tolerance and v_top <= o.settle_speed else 0
            settled = t > settle_end and calm >= o.settle_cycles
            if fault is None and not settled and t > timeout_end:
                fault = _not_settled(o, d_end, v_top, t)
            if fault is None and not settled:
                dt = period if t_prev_cmd is None else max(period, t - t_prev_cmd)
                cmd = commands.command(t + lead, dt)
                if isinstance(cmd[0], str):
                    fault = Fault(cmd[0], cmd[1] + ": target not sent", t)
                    cmd = None
            if fault is None and cmd is not None:
                try:
                    backend.servo(*cmd)
                except Exception as error:  # noqa: BLE001 - any backend failure is a fault
                    try:
                        again = backend.read_state()  # a refused target: did the arm stop?
                    except Exception:  # noqa: BLE001
                        again = state
                    fault = _arm_fault(again, t) if again.faults else None
                    fault = fault or Fault(fk.BACKEND_ERROR, _one_line(error), t)
            rec.add(
                t, PHASE_TRACK, q_ref, qd_ref, qdd_ref, None if cmd is None else cmd[0],
                state, p_ref, p_act, cycle_dt, clock() - c0,
            )  # fmt: skip
            if fault is not None:
                return self._stop(fault, rec, t0, t, state, budget.late, report)
            if cmd is None:
                break
            t_prev_cmd = t
            try:
                backend.wait_period(t_start)
            except Exception as error:  # noqa: BLE001 - a backend failure is a fault
                fault = Fault(fk.BACKEND_ERROR, f"backend failed: {_one_line(error)}", t)
                return self._stop(fault, rec, t0, t, state, budget.late, report)
        try:
            backend.finish()
        except Exception as error:  # noqa: BLE001 - the stream is over; report, do not raise
            log.info("ending the stream: %s", error)
        return self._completed(rec, state, q_end, budget.late, report)

    def _run_program(self, table: TargetTable, report) -> ExecutionResult:
        """Script mode: the whole table runs on the controller; this loop only monitors.

        Every monitoring cycle (``backend.monitor_period``) it reads the state and the row the
        program executes, and stops the arm (``backend.stop``) on the same faults as the
        stream: an arm-reported stop, stale state, a tracking error against the row the arm
        should be on (``lead`` behind the executing row), a late monitoring cycle (longer than
        ``late_factor`` monitoring periods and the backend's ``monitor_late_after``: a late
        monitor delays detection, never the motion), a state older than ``stale_cycles``
        monitoring cycles and the backend's ``monitor_stale_after`` or a program that ended
        early. After the last row (the program holds the end point meanwhile) it completes
        once the arm is at the end point, as the stream does, or stops on ``not_settled``.
        """
        o, backend = self.options, self.backend
        if self._latched is not None:
            return self._refused(
                f"fault latched ({self._latched.kind}): call resume() first", report
            )
        try:
            backend.connect()
            state = backend.read_state()
        except Exception as error:  # noqa: BLE001 - any backend failure refuses, never raises
            return self._refused(f"backend: {_one_line(error)}", report)
        if state.faults:
            return self._refused(f"arm reports {', '.join(state.faults)}: resume first", report)
        offset = float(np.max(np.abs(state.q - table.q[0])))
        if offset > o.start_tolerance:
            return self._refused(
                f"arm is {offset:.4f} rad from the trajectory start "
                f"(> {o.start_tolerance} rad): move there first",
                report,
            )
        period, monitor = backend.period, backend.monitor_period
        # rows the arm's state trails the executing row (0: both sampled in the same cycle)
        lag = getattr(backend, "row_lag", None)
        if lag is None:
            lag = int(round((backend.command_latency if o.lead is None else o.lead) / period))
        rec = _Recorder(self.arm.dof, int((table.duration + o.settle_timeout) / monitor) + 64)
        self._live = (rec, report)
        tcp = TcpPoint(self.arm)
        clock = time.thread_time
        q_end = table.q[-1]
        late_after = max(o.late_factor * monitor, getattr(backend, "monitor_late_after", 0.0))
        try:
            backend.start_table(table.q, hold=o.settle_timeout)
        except Exception as error:  # noqa: BLE001 - nothing moved: a refusal
            return self._refused(f"backend: {_one_line(error)}", report)
        stale_after = getattr(backend, "monitor_stale_after", 0.0)
        t0 = prev_start = last_state_time = ended_at = fault = fresh_at = None
        t, stale, late, k, calm = 0.0, 0, 0, -1, 0
        while True:
            try:
                t_start = backend.init_period()
                c0 = clock()
                state, row_before, row, playing = backend.sample()
            except Exception as error:  # noqa: BLE001 - a backend failure is a fault
                fault = Fault(fk.BACKEND_ERROR, f"backend failed: {_one_line(error)}", t)
                return self._stop(fault, rec, t0 or 0.0, t, state, late, report)
            k += 1
            t0 = t_start if t0 is None else t0
            t = t_start - t0
            cycle_dt = math.nan if prev_start is None else t_start - prev_start
            prev_start = t_start
            if k >= o.watchdog_grace and cycle_dt > late_after:
                late += 1
                if fault is None:  # the program's watchdog allows as long, no more
                    fault = Fault(
                        fk.LATE_CYCLE,
                        f"monitoring cycle took {cycle_dt * 1e3:.2f} ms (period "
                        f"{monitor * 1e3:.2f} ms): stop",
                        t,
                    )
            fresh = state.connected and state.time != last_state_time
            last_state_time = state.time
            stale = 0 if fresh else stale + 1
            fresh_at = t if fresh or fresh_at is None else fresh_at
            if fault is None and stale >= o.stale_cycles and t - fresh_at > stale_after:
                fault = Fault(
                    fk.COMMUNICATION_LOST,
                    f"no fresh arm state for {stale} monitoring cycles "
                    f"({(t - fresh_at) * 1e3:.0f} ms): communication lost",
                    t,
                )
            if fault is None and state.faults:
                fault = _arm_fault(state, t)
            done = row >= table.n
            if fault is None and not playing and not done:
                fault = Fault(
                    fk.BACKEND_ERROR,
                    f"the trajectory program ended at row {row} of {table.n}",
                    t,
                )
            p_act = tcp(state.q)
            e_q = e_p = math.inf
            # the client's getters are not read from one package: the state belongs to one of
            # the rows executed from before to after it was read, give or take a cycle
            for r in range(min(row_before, row) - 1, max(row_before, row) + 2):
                r = table.n - 1 if r >= table.n else min(max(r - lag, 0), table.n - 1)
                dx, dy, dz = table.p[r] - p_act
                e = math.sqrt(dx * dx + dy * dy + dz * dz)
                if e < e_p:
                    i, e_p = r, e
                    e_q = float(np.max(np.abs(table.q[r] - state.q)))
            if fault is None and fresh:
                if e_q > o.tracking_limit_joint or e_p > o.tracking_limit_tcp:
                    fault = Fault(
                        fk.TRACKING_ERROR,
                        f"tracking error {e_q:.4f} rad / {e_p * 1e3:.2f} mm above the limits "
                        f"{o.tracking_limit_joint} rad / {o.tracking_limit_tcp * 1e3:.1f} mm",
                        t,
                    )
            j = min(max(row, 0), table.n - 1)
            rec.add(
                t, PHASE_TRACK, table.q[i], table.qd[i], table.qdd[i], table.q[j], state,
                table.p[i], p_act, cycle_dt, clock() - c0,
            )  # fmt: skip
            if fault is not None:
                # the program runs on while the state is stale or late: the arm may be
                # faster by the stop than its last state says; the table says how fast
                acts = backend.command_latency if o.lead is None else o.lead
                ahead = (t - fresh_at + acts + 2 * monitor) / period
                lo = min(max(row, 0), table.n - 1)
                top = float(np.max(np.abs(table.qd[lo : lo + int(math.ceil(ahead)) + 1])))
                return self._stop(fault, rec, t0, t, state, late, report, top)
            if done:
                ended_at = t if ended_at is None else ended_at
                d_end = float(np.max(np.abs(state.q - q_end)))
                v_top = float(np.max(np.abs(state.qd)))
                if fresh:
                    near = d_end <= o.settle_tolerance and v_top <= o.settle_speed
                    calm = calm + 1 if near else 0
                if t > ended_at + o.hold and calm >= o.settle_cycles:
                    break
                if t > ended_at + o.settle_timeout:
                    fault = _not_settled(o, d_end, v_top, t)
                    return self._stop(fault, rec, t0, t, state, late, report)
            try:
                backend.wait_period(t_start)
            except Exception as error:  # noqa: BLE001 - a backend failure is a fault
                fault = Fault(fk.BACKEND_ERROR, f"backend failed: {_one_line(error)}", t)
                return self._stop(fault, rec, t0, t, state, late, report)
        try:
            backend.finish()
        except Exception as error:  # noqa: BLE001 - the program is over; report, do not raise
            log.info("ending the program: %s", error)
        return self._completed(rec, state, q_end, late, report)

    def _completed(self, rec, state, q_end, late, report) -> ExecutionResult:
        """The result of a run whose arm settled at ``q_end`` (the loops' only way here)."""
        error = float(np.max(np.abs(state.q - q_end)))
        speed = float(np.max(np.abs(state.qd)))
        reason = f"ran to the end ({error:.4f} rad from the end point, {speed:.4f} rad/s)"
        return self._result(ExecutionStatus.COMPLETED, reason, rec, (), None, late, report)

    def _stop(
        self, fault, rec, t0, t_detect, state, late, report, speed_hint: float = 0.0
    ) -> ExecutionResult:
        """Stop in the detecting cycle, then follow the arm until it is at rest.

        A backend that fails while stopping or being watched ends the watch at once: the
        result then says the stop could not be confirmed. A stop that ends after its bound
        (or is never confirmed) adds a ``stop_overrun`` fault. The bound's speed is the
        state's, or ``speed_hint`` [rad/s] when higher (script mode: the program's top
        speed over the rows it may have run since the last fresh state).
        """
        o, backend = self.options, self.backend
        log.info("stopping: %s: %s", fault.kind, fault.message)
        self._latched = fault
        speed = max(float(np.max(np.abs(state.qd))), speed_hint)
        stop_error = None
        try:
            backend.stop(o.deceleration)
        except Exception as error:  # noqa: BLE001 - a failed stop is reported, not raised
            stop_error = _one_line(error)
            log.info("stop failed: %s", stop_error)  # the result's stop_overrun fault says so
        latency = backend.command_latency if o.lead is None else o.lead
        cycle = getattr(backend, "monitor_period", backend.period)
        # the stop acts after the command latency; rest is seen within two cycles after it
        bound = t_detect + latency + 2 * cycle + speed / o.deceleration
        deadline = bound + o.stop_timeout
        stopped_at = None
        last_time = state.time
        tcp = TcpPoint(self.arm)
        q_ref, qd_ref, qdd_ref, p_ref = rec.last_ref()
        try:
            t_start = backend.init_period()
            while stop_error is None:
                backend.wait_period(t_start)
                t_start = backend.init_period()
                t = t_start - t0
                state = backend.read_state()
                fresh = state.connected and state.time != last_time
                last_time = state.time
                p_act = tcp(state.q)
                rec.add(
                    t, PHASE_STOP, q_ref, qd_ref, qdd_ref, None, state, p_ref, p_act,
                    math.nan, math.nan,
                )  # fmt: skip
                if fault.kind == fk.BACKEND_ERROR and state.faults:
                    fault = _arm_fault(state, fault.time)  # the arm's own stop explains it
                at_rest = backend.is_stopped(state, o.rest_speed) and state.mode != MODE_STOPPING
                if fresh and at_rest:
                    stopped_at = t
                    break
                if t > deadline:
                    break
        except Exception as error:  # noqa: BLE001 - watching the stop failed: say so
            stop_error = stop_error or _one_line(error)
            log.info("watching the stop failed: %s", stop_error)
        self._latched = fault
        found = [fault]
        if stopped_at is None or stopped_at > bound:
            if stop_error is not None:
                what = f"the stop could not be commanded or confirmed ({stop_error})"
            elif stopped_at is None:
                what = f"the arm was not seen at rest by {deadline:.4f} s"
            else:
                what = f"at rest at {stopped_at:.4f} s"
            found.append(
                Fault(fk.STOP_OVERRUN, f"stop overran its bound {bound:.4f} s: {what}", t_detect)
            )
        stop = StopInfo(t_detect, speed, o.deceleration, stopped_at, bound)
        return self._result(
            ExecutionStatus.STOPPED, fault.message, rec, tuple(found), stop, late, report
        )

    def _result(self, status, reason, rec, faults, stop, late, report) -> ExecutionResult:
        self._live = None
        log_ = rec.log()
        return ExecutionResult(
            status=status,
            reason=reason,
            backend=self.backend.info().name,
            duration=float(log_.t[-1] - log_.t[0]) if len(log_) else 0.0,
            tracking=TrackingStats.from_log(log_),
            faults=tuple(faults),
            cycles=CycleStats.from_log(log_, self.backend.period, late),
            stop=stop,
            preflight=report,
            log=log_,
        )


@contextmanager
def collector_paused():
    """Python's cyclic garbage collector off for the duration of a run, as it was after.

    A collection of the oldest generation walks every object of the process (numba, Pinocchio
    and ur_rtde bring tens of thousands): measured 175-205 ms on the shared 2-core machine, a
    hundred control cycles at 500 Hz, at a moment the loop does not choose. The loop makes no
    reference cycles, so reference counting frees everything it allocates meanwhile.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return text if isinstance(error, ControllerError) else f"{type(error).__name__}: {text}"


def _not_settled(o: ExecutorOptions, d_end: float, v_top: float, t: float) -> Fault:
    """The fault of an arm not at the end point (``d_end`` [rad] from it, its fastest joint at
    ``v_top`` [rad/s]) ``o.settle_timeout`` after the trajectory's end."""
    return Fault(
        fk.NOT_SETTLED,
        f"not at the end point {o.settle_timeout:g} s after the trajectory's end: "
        f"{d_end:.4f} rad from it at {v_top:.4f} rad/s (tolerance {o.settle_tolerance:g} rad, "
        f"{o.settle_speed:g} rad/s): not completed",
        t,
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


_VECTORS = ("q_ref", "qd_ref", "qdd_ref", "q_cmd", "q", "qd")


class _Recorder:
    """Log rows written into preallocated arrays (doubled when full); :meth:`log` trims."""

    def __init__(self, dof: int, capacity: int):
        self.dof = dof
        self.n = 0
        self._alloc(max(capacity, 1))

    def _alloc(self, capacity: int) -> None:
        old = getattr(self, "a", None)
        a = {name: np.full((capacity, self.dof), np.nan) for name in _VECTORS}
        a.update(p_ref=np.zeros((capacity, 3)), p=np.zeros((capacity, 3)))
        a.update({name: np.full(capacity, np.nan) for name in ("t", "cycle_dt", "cpu")})
        a["phase"] = np.zeros(capacity, dtype=int)
        if old is not None:
            for name, values in old.items():
                a[name][: self.n] = values[: self.n]
        self.a, self.capacity = a, capacity

    def add(self, t, phase, q_ref, qd_ref, qdd_ref, q_cmd, state, p_ref, p, cycle_dt, cpu):
        if self.n == self.capacity:
            self._alloc(2 * self.capacity)
        a, i = self.a, self.n
        a["t"][i] = t
        a["phase"][i] = phase
        a["q_ref"][i] = q_ref
        a["qd_ref"][i] = qd_ref
        a["qdd_ref"][i] = qdd_ref
        if q_cmd is not None:
            a["q_cmd"][i] = q_cmd
        a["q"][i] = state.q
        a["qd"][i] = state.qd
        a["p_ref"][i] = p_ref
        a["p"][i] = p
        a["cycle_dt"][i] = cycle_dt
        a["cpu"][i] = cpu
        self.n = i + 1

    def last_ref(self):
        """(q_ref, qd_ref, qdd_ref, p_ref) of the last row (copies)."""
        a, i = self.a, self.n - 1
        if i < 0:
            z = np.zeros(self.dof)
            return z, z, z, np.zeros(3)
        return tuple(a[name][i].copy() for name in ("q_ref", "qd_ref", "qdd_ref", "p_ref"))

    def log(self) -> ExecutionLog:
        n = self.n
        return ExecutionLog(**{name: values[:n].copy() for name, values in self.a.items()})

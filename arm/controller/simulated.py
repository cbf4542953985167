"""A simulated arm: rigid-body dynamics of the Pinocchio model, or pure kinematics.

Dynamic mode integrates ``qdd = aba(q, qd, tau)`` (semi-implicit Euler, ``substeps`` per control
period) under the joint controller

    tau = rnea(q, qd, qdd_ref + kp (q_ref - q) + kd (qd_ref - qd))

that is joint PD (shaped by the mass matrix), gravity and Coriolis compensation and the
trajectory's acceleration as feed-forward, all through the controller's (nominal) model. The
plant may differ from it (``mass_error``). Torques are clipped to ``torque_limits`` and joint
speeds to the arm's velocity limits. A servo target acts ``servo_delay`` after it was sent.
Kinematic mode puts the arm on the (delayed) reference exactly, speed-limited.

The arm runs in simulated time, deterministically and faster than real time, unless
``realtime`` is set (then one control period takes one period of wall time).

Stops: :meth:`SimulatedArm.stop` decelerates all joints together (they reach rest at the same
moment, the leading joint at the given deceleration), starting at once from the measured
velocity; an injected protective or emergency stop does the same at
``protective_deceleration``, then refuses servo targets until :meth:`clear_faults`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from arm._fk_kernel import fk_poses
from arm.controller.backend import (
    FAULT_EMERGENCY_STOP,
    FAULT_PROTECTIVE_STOP,
    MODE_EMERGENCY_STOP,
    MODE_IDLE,
    MODE_MOVING,
    MODE_PROTECTIVE_STOP,
    MODE_SERVO,
    MODE_STOPPING,
    ArmBackend,
    ArmState,
    BackendInfo,
)
from arm.controller.faults import FaultInjection
from arm.controller.motion import joint_path_profile
from arm.controller.pacing import sleep_until
from arm.errors import InvalidInput, UnknownName
from arm.kinematics import chain_for
from arm.model import ArmModel, load_arm

log = logging.getLogger(__name__)

#: UR5e joint torque limits [N m] (size-3 joints 150, size-1 wrist joints 28).
UR5E_TORQUE_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)


@dataclass(frozen=True)
class SimOptions:
    """Options of the simulated arm.

    Attributes:
        mode: ``dynamic`` (Pinocchio forward dynamics) or ``kinematic``.
        period: control period [s] (0.002 for UR e-Series, 0.008 for CB3).
        substeps: integration steps per period (dynamic mode).
        servo_delay: time from ``servo`` to the target acting [s]; None is one period.
        natural_frequency: joint controller bandwidth [rad/s] (kp = w^2, kd = 2 zeta w).
        damping_ratio: joint controller damping ratio zeta.
        feed_forward: use the target's acceleration as feed-forward.
        torque_limits: per-joint |tau| limits [N m], or None for none.
        mass_error: plant link masses and inertias are (1 + mass_error) x the model's.
        protective_deceleration: deceleration of the arm's own stops [rad/s^2]; None is the
            largest joint acceleration limit.
        arm_watchdog: while servoing, no target for this long [s] makes the arm stop itself;
            None is three periods, at least 12 ms (longer than the late cycles the executor
            tolerates, 10 ms: :mod:`arm.controller.late_budget`).
        realtime: pace the simulation to wall time.
    """

    mode: str = "dynamic"
    period: float = 0.002
    substeps: int = 4
    servo_delay: float | None = None
    natural_frequency: float = 60.0
    damping_ratio: float = 1.0
    feed_forward: bool = True
    torque_limits: tuple[float, ...] | None = UR5E_TORQUE_LIMITS
    mass_error: float = 0.0
    protective_deceleration: float | None = None
    arm_watchdog: float | None = None
    realtime: bool = False

    def __post_init__(self) -> None:
        if self.mode not in ("dynamic", "kinematic"):
            raise UnknownName("sim.mode", self.mode, ["dynamic", "kinematic"])
        if not (math.isfinite(self.period) and self.period > 0):
            raise InvalidInput("sim.period", self.period, "a positive period [s]")
        if self.substeps < 1:
            raise InvalidInput("sim.substeps", self.substeps, "an integer >= 1")
        if self.servo_delay is not None and not self.servo_delay >= 0:
            raise InvalidInput("sim.servo_delay", self.servo_delay, "a delay >= 0 [s]")


@dataclass
class _Stop:
    """A synchronized deceleration: qd(s) = qd0 (1 - s / T) for s in [0, T]."""

    t0: float
    q0: np.ndarray
    qd0: np.ndarray
    T: float

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = min(max(t - self.t0, 0.0), self.T)
        if self.T <= 0:
            return self.q0.copy(), np.zeros_like(self.q0), np.zeros_like(self.q0)
        q = self.q0 + self.qd0 * (s - s * s / (2 * self.T))
        qd = self.qd0 * (1 - s / self.T)
        qdd = -self.qd0 / self.T if t - self.t0 < self.T else np.zeros_like(self.q0)
        return q, qd, qdd

    def done(self, t: float) -> bool:
        return t - self.t0 >= self.T


@dataclass
class _Command:
    t: float  # when it acts [s]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass
class _Events:
    """What happened, for tests and reports."""

    stop_requests: list[tuple[float, float]] = field(default_factory=list)  # (t, decel)
    arm_stops: list[tuple[float, str]] = field(default_factory=list)  # (t, cause)
    gripper: list[tuple[float, bool]] = field(default_factory=list)
    dropped_commands: int = 0


class SimulatedArm(ArmBackend):
    """A simulated arm backend (see the module docstring).

    Args:
        arm: the arm (name, spec path, URDF path or model).
        q0: initial joint positions [rad], shape (dof,); default all zeros.
        options: :class:`SimOptions`.
    """

    def __init__(
        self,
        arm: ArmModel | str,
        *,
        q0: np.ndarray | None = None,
        options: SimOptions | None = None,
    ):
        self.arm = load_arm(arm)
        self.options = options or SimOptions()
        o = self.options
        dof = self.arm.dof
        self.period = o.period
        self._h = o.period / o.substeps
        delay = o.period if o.servo_delay is None else o.servo_delay
        self._delay = round(delay / self._h) * self._h
        self.command_latency = self._delay
        self._watchdog = max(3 * o.period, 0.012) if o.arm_watchdog is None else o.arm_watchdog
        self._decel_arm = (
            float(np.max(self.arm.limits.acceleration))
            if o.protective_deceleration is None
            else float(o.protective_deceleration)
        )
        self._tau_max = None if o.torque_limits is None else np.asarray(o.torque_limits, float)
        if self._tau_max is not None and self._tau_max.shape != (dof,):
            raise InvalidInput("sim.torque_limits", o.torque_limits, f"{dof} limits [N m]")
        for name in ("natural_frequency", "damping_ratio"):
            value = getattr(o, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"sim.{name}", value, "a positive number")
        self._kp = o.natural_frequency**2
        self._kd = 2 * o.damping_ratio * o.natural_frequency
        self._model = self.arm.model
        self._data = self._model.createData()
        self._fk_chain = chain_for(self.arm, "tcp")
        self._fk_q = np.zeros((1, dof))
        self._fk_out = np.zeros((1, 4, 4))
        if not (np.isfinite(o.mass_error) and o.mass_error > -1.0):
            raise InvalidInput(
                "sim.mass_error", o.mass_error, "a finite fraction > -1 (0.1: 10% heavier)"
            )
        self._plant = self._scaled_model(o.mass_error)
        self._plant_data = self._plant.createData()
        self._q0 = np.zeros(dof) if q0 is None else self.arm.check_q(q0, "q0")
        lo, hi = self.arm.limits.lower - 1e-9, self.arm.limits.upper + 1e-9
        outside = np.flatnonzero((self._q0 < lo) | (self._q0 > hi))
        if outside.size:  # degrees given as radians, usually
            j = int(outside[0])
            raise InvalidInput(
                f"q0[{j}]", float(self._q0[j]), "a start within the joint limits [rad]"
            )
        self.injections: list[FaultInjection] = []
        self.events = _Events()
        self._connected = False
        #: when True, every integration step appends (t [s], q, qd) to :attr:`trace`
        self.record = False
        self.trace: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.reset()

    # ---- set-up -------------------------------------------------------------------------

    def _scaled_model(self, mass_error: float) -> pin.Model:
        if mass_error == 0:
            return self._model
        plant = pin.Model(self._model)
        for i in range(1, plant.njoints):
            inertia = plant.inertias[i]
            plant.inertias[i] = pin.Inertia(
                inertia.mass * (1 + mass_error),
                inertia.lever,
                inertia.inertia * (1 + mass_error),
            )
        return plant

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Put the arm at rest at ``q0`` (default: the initial pose), time 0, no faults."""
        if q0 is not None:
            self._q0 = self.arm.check_q(q0, "q0")
        self._t = 0.0
        self._q = self._q0.copy()
        self._qd = np.zeros_like(self._q)
        self._commands: list[_Command] = []
        self._hold = (self._q.copy(), np.zeros_like(self._q), np.zeros_like(self._q))
        self._mode = MODE_IDLE
        self._faults: tuple[str, ...] = ()
        self._stop: _Stop | None = None
        self._path = None
        self._last_command_sent = -math.inf
        self._gripper = False
        self._stuck_q: dict[int, float] = {}
        self._frozen: ArmState | None = None
        self._late_done: set[int] = set()
        self._fired: set[int] = set()
        self._wall0 = time.perf_counter()

    def inject(self, fault: FaultInjection) -> None:
        """Schedule a fault (see :class:`FaultInjection`)."""
        if not 0 <= fault.joint < self.arm.dof:
            raise InvalidInput("fault.joint", fault.joint, f"0..{self.arm.dof - 1}")
        self.injections.append(fault)

    def info(self) -> BackendInfo:
        o = self.options
        return BackendInfo(
            name=f"sim ({o.mode}{', real time' if o.realtime else ''})",
            period=self.period,
            details={
                "arm": self.arm.name,
                "mode": o.mode,
                "servo_delay_s": self._delay,
                "substeps": o.substeps,
                "natural_frequency_rad_s": o.natural_frequency,
                "mass_error": o.mass_error,
                "torque_limits_Nm": None if self._tau_max is None else self._tau_max.tolist(),
            },
        )

    def connect(self) -> None:
        if not self._connected:
            self._connected = True
            self._wall0 = time.perf_counter() - self._t

    def close(self) -> None:
        self._connected = False

    # ---- state --------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._t

    @property
    def q(self) -> np.ndarray:
        """True joint positions [rad] (not affected by a communication loss)."""
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """True joint velocities [rad/s]."""
        return self._qd.copy()

    def _comm_lost(self, t: float) -> bool:
        return any(f.kind == "communication_loss" and f.active(t) for f in self.injections)

    def read_state(self) -> ArmState:
        self._fk_q[0] = self._q
        fk_poses(self._fk_chain, self._fk_q, self._fk_out)  # compiled: a cycle's budget is small
        state = ArmState(
            time=self._t,
            q=self._q.copy(),
            qd=self._qd.copy(),
            X_BT=self._fk_out[0].copy(),
            mode=self._mode,
            faults=self._faults,
            gripper_closed=self._gripper,
        )
        if self._comm_lost(self._t):
            if self._frozen is None:
                self._frozen = state
            return self._frozen
        self._frozen = None
        return state

    # ---- cycle --------------------------------------------------------------------------

    def init_period(self) -> float:
        if self.options.realtime:
            elapsed = time.perf_counter() - self._wall0
            self._advance_to(math.floor(elapsed / self._h) * self._h)
            return elapsed
        return self._t

    def wait_period(self, t_start: float) -> None:
        extra = self._late_delay(t_start)
        if self.options.realtime:
            sleep_until(self._wall0 + t_start + self.period + extra)
            return
        self._advance_to(t_start + self.period + extra)

    def _late_delay(self, t: float) -> float:
        extra = 0.0
        for i, f in enumerate(self.injections):
            if f.kind == "late_cycle" and i not in self._late_done and t >= f.at:
                self._late_done.add(i)
                extra += f.magnitude
        return extra

    # ---- commands -----------------------------------------------------------------------

    def servo(
        self, q: np.ndarray, qd: np.ndarray | None = None, qdd: np.ndarray | None = None
    ) -> None:
        q = self.arm.check_q(q, "servo.q")
        if self._comm_lost(self._t):
            self.events.dropped_commands += 1
            return
        if self._mode in (MODE_PROTECTIVE_STOP, MODE_EMERGENCY_STOP, MODE_STOPPING):
            return
        if qd is None:
            previous = self._commands[-1].q if self._commands else self._hold[0]
            qd = (q - previous) / self.period
        qdd = np.zeros_like(q) if qdd is None or not self.options.feed_forward else qdd
        self._commands.append(_Command(self._t + self._delay, q, np.asarray(qd, float), qdd))
        self._last_command_sent = self._t
        self._mode = MODE_SERVO

    def stop(self, deceleration: float) -> None:
        if not (math.isfinite(deceleration) and deceleration > 0):
            raise InvalidInput("deceleration", deceleration, "a positive deceleration [rad/s^2]")
        self.events.stop_requests.append((self._t, float(deceleration)))
        if self._comm_lost(self._t):
            return
        if self._mode in (MODE_PROTECTIVE_STOP, MODE_EMERGENCY_STOP):
            return
        self._begin_stop(deceleration)
        self._mode = MODE_STOPPING

    def _begin_stop(self, deceleration: float) -> None:
        qd0 = self._qd.copy()
        T = float(np.max(np.abs(qd0))) / deceleration
        self._stop = _Stop(self._t, self._q.copy(), qd0, T)
        self._commands.clear()
        self._path = None

    def move_path(self, path: np.ndarray, *, speed: float, acceleration: float) -> None:
        if self._mode in (MODE_PROTECTIVE_STOP, MODE_EMERGENCY_STOP):
            return
        path = np.asarray(path, dtype=float)
        start = self._q.copy()
        profile = joint_path_profile(
            np.vstack([start, path]), speed=speed, acceleration=acceleration
        )
        t0 = self._t
        self._path = (t0, profile)
        self._commands.clear()
        self._mode = MODE_MOVING
        end = t0 + profile.duration
        while self._t < end - 1e-12 and self._mode == MODE_MOVING:
            t_start = self.init_period()
            self.wait_period(t_start)
        if self._mode == MODE_MOVING:
            self._path = None
            zero = np.zeros_like(start)
            self._hold = (profile.sample(profile.t_end).q, zero, zero)
            self._mode = MODE_IDLE

    def set_gripper(self, closed: bool, *, duration: float) -> None:
        self._gripper = bool(closed)
        self.events.gripper.append((self._t, self._gripper))
        end = self._t + max(0.0, duration)
        while self._t < end - 1e-12:
            self.wait_period(self.init_period())

    def clear_faults(self) -> None:
        if self._faults and self.is_stopped(ArmState(self._t, self._q, self._qd, np.eye(4), "")):
            self._faults = ()
            self._mode = MODE_IDLE
            self._stop = None
            self._hold = (self._q.copy(), np.zeros_like(self._q), np.zeros_like(self._q))

    # ---- physics ------------------------------------------------------------------------

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._stop is not None:
            return self._stop.reference(t)
        if self._path is not None:
            t0, profile = self._path
            s = profile.sample(min(t - t0, profile.t_end))
            return s.q, s.qd, s.qdd
        while len(self._commands) > 1 and self._commands[1].t <= t + 1e-12:
            self._commands.pop(0)
        if self._commands and self._commands[0].t <= t + 1e-12:
            c = self._commands[0]
            # extrapolate within one period of the target, then hold it
            s = min(t - c.t, self.period)
            q = c.q + c.qd * s + 0.5 * c.qdd * s * s
            qd = c.qd + c.qdd * s if t - c.t <= self.period else np.zeros_like(c.q)
            qdd = c.qdd if t - c.t <= self.period else np.zeros_like(c.q)
            self._hold = (q, np.zeros_like(q), np.zeros_like(q))
            return q, qd, qdd
        return self._hold

    def _fire_injections(self, t: float) -> None:
        for i, f in enumerate(self.injections):
            if i in self._fired or t < f.at:
                continue
            if f.kind in ("protective_stop", "emergency_stop"):
                self._fired.add(i)
                self._faults = (
                    FAULT_PROTECTIVE_STOP if f.kind == "protective_stop" else FAULT_EMERGENCY_STOP,
                )
                self._begin_stop(self._decel_arm)
                self._mode = (
                    MODE_PROTECTIVE_STOP if f.kind == "protective_stop" else MODE_EMERGENCY_STOP
                )
                self.events.arm_stops.append((t, f.kind))
            elif f.kind == "stuck_joint":
                self._fired.add(i)
                self._stuck_q[i] = float(self._q[f.joint])
        for i in list(self._stuck_q):
            f = self.injections[i]
            if not f.active(t):
                del self._stuck_q[i]

    def _arm_watchdog(self, t: float) -> None:
        if self._mode == MODE_SERVO and t - self._last_command_sent > self._watchdog + 1e-12:
            self.events.arm_stops.append((t, "watchdog"))
            self._begin_stop(self._decel_arm)
            self._mode = MODE_STOPPING

    def _external_torque(self, t: float) -> np.ndarray:
        tau = np.zeros(self.arm.dof)
        for f in self.injections:
            if f.kind == "disturbance" and f.active(t):
                tau[f.joint] += f.magnitude
        return tau

    def _advance_to(self, t_end: float) -> None:
        while self._t < t_end - 1e-12:
            self._step()

    def _step(self) -> None:
        t, h = self._t, self._h
        self._fire_injections(t)
        self._arm_watchdog(t)
        v_max = self.arm.limits.velocity
        if self.options.mode == "kinematic":
            q_ref, _, _ = self._reference(t + h)
            step = np.clip(q_ref + self._kinematic_offset(t + h) - self._q, -v_max * h, v_max * h)
            q = self._q + step
            qd = step / h
        else:
            # computed-torque joint controller on the reference at the start of the step
            q_now, qd_now = self._q, self._qd
            q_r, qd_r, qdd_r = self._reference(t)
            a_cmd = qdd_r + self._kp * (q_r - q_now) + self._kd * (qd_r - qd_now)
            tau = pin.rnea(self._model, self._data, q_now, qd_now, a_cmd)
            if self._tau_max is not None:
                tau = np.clip(tau, -self._tau_max, self._tau_max)
            tau = tau + self._external_torque(t)
            qdd = pin.aba(self._plant, self._plant_data, q_now, qd_now, tau)
            qd = np.clip(qd_now + h * qdd, -v_max, v_max)
            q = q_now + h * qd
        for i, q_stuck in self._stuck_q.items():
            j = self.injections[i].joint
            q[j] = q_stuck
            qd[j] = 0.0
        self._q, self._qd = q, qd
        self._t = t + h
        if self.record:
            self.trace.append((self._t, q.copy(), qd.copy()))
        self._finish_stop()

    def _finish_stop(self) -> None:
        if self._stop is not None and self._stop.done(self._t):
            q_end, _, _ = self._stop.reference(self._t)
            self._hold = (q_end, np.zeros_like(q_end), np.zeros_like(q_end))
            self._stop = None
            if self._mode == MODE_STOPPING:
                self._mode = MODE_IDLE

    def _kinematic_offset(self, t: float) -> np.ndarray:
        """Position offset of kinematic-mode disturbances acting at ``t`` [rad], shape (dof,)."""
        offset = np.zeros(self.arm.dof)
        for f in self.injections:
            if f.kind == "disturbance" and f.active(t):
                offset[f.joint] += f.magnitude
        return offset

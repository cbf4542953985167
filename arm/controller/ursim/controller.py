"""The simulated UR controller: registers, program runtime, safety state and the arm.

One :class:`SimController` is shared by every connection of a simulator. Network threads write
input registers and upload programs; the control thread calls :meth:`SimController.tick` once
per controller cycle (2 ms on e-Series, 8 ms on CB3); streaming threads read output variables
through :meth:`SimController.output_getter`. All of it under one lock (``ctrl.lock``).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
from collections import deque
from collections.abc import Callable

import numpy as np

from arm.controller.ursim.control_script import ControlScript
from arm.controller.ursim.motion import IDLE, KinematicArm
from arm.controller.ursim.program_runner import ProgramRunner
from arm.controller.ursim.script_text import Program
from arm.controller.ursim.variables import N_REGISTERS, OUTPUT_TYPES
from arm.limits import JointLimits

log = logging.getLogger(__name__)

# runtime_state values
STOPPING, STOPPED, PLAYING, PAUSING, PAUSED, RESUMING = 0, 1, 2, 3, 4, 5
# robot_mode values
ROBOT_MODE_POWER_OFF, ROBOT_MODE_RUNNING = 3, 7
# safety_mode values
SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP, SAFETY_ROBOT_EMERGENCY_STOP = 1, 3, 7
# safety_status_bits
BIT_NORMAL, BIT_PROTECTIVE_STOPPED = 1 << 0, 1 << 2
BIT_ROBOT_EMERGENCY_STOPPED, BIT_EMERGENCY_STOPPED = 1 << 6, 1 << 7
JOINT_MODE_RUNNING = 253

UR5E_HOME = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])


def _transform_from_pose(pose: np.ndarray) -> np.ndarray:
    """4x4 of a UR pose [x, y, z, rx, ry, rz] (position [m], rotation vector [rad])."""
    from scipy.spatial.transform import Rotation

    X = np.eye(4)
    X[:3, :3] = Rotation.from_rotvec(np.asarray(pose[3:6], dtype=float)).as_matrix()
    X[:3, 3] = pose[:3]
    return X


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of a rotation matrix (3, 3): closed form, SciPy near pi."""
    c = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5, -1.0), 1.0)
    angle = math.acos(c)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return 0.5 * axis  # sin(angle) ~ angle
    if angle > math.pi - 1e-3:  # the skew part vanishes: not from it
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(R).as_rotvec()
    return axis * (angle / (2.0 * math.sin(angle)))


def _pose_from_transform(X: np.ndarray) -> np.ndarray:
    """UR pose [x, y, z, rx, ry, rz]: position [m] and rotation vector [rad] of a 4x4."""
    from scipy.spatial.transform import Rotation

    return np.concatenate([X[:3, 3], Rotation.from_matrix(X[:3, :3]).as_rotvec()])


class SimController:
    """State of the simulated controller.

    Args:
        arm_name: arm model for limits and TCP poses (``load_arm`` name or path).
        frequency: controller cycle rate [Hz] (500 e-Series, 125 CB3).
        q0: initial joint positions [rad], shape (6,); the UR5e home pose when None.
        protective_deceleration: joint deceleration after a protective stop [rad/s^2].
        program_stop_deceleration: joint deceleration when the program stops [rad/s^2].
    """

    def __init__(
        self,
        *,
        arm_name: str = "ur5e",
        frequency: float = 500.0,
        q0: np.ndarray | None = None,
        protective_deceleration: float = 10.0,
        program_stop_deceleration: float = 10.0,
    ):
        self.lock = threading.RLock()
        self.period = 1.0 / frequency
        self._model = None
        limits = None
        try:
            from arm.model import load_arm

            self._model = load_arm(arm_name)
            limits = self._model.limits
        except ImportError:  # pragma: no cover - the arm model is part of the package
            log.warning("ursim: arm.model unavailable; TCP poses are zeros")
        if limits is None:  # pragma: no cover
            lim = np.full(6, 2 * np.pi)
            limits = JointLimits(-lim, lim, np.full(6, np.pi), np.full(6, 2 * np.pi))
        q0 = UR5E_HOME if q0 is None else np.asarray(q0, dtype=float)
        self.arm = KinematicArm(q0, limits)
        self._last_good_q = self.arm.q.copy()
        self.protective_deceleration = protective_deceleration
        self.program_stop_deceleration = program_stop_deceleration
        self.timestamp = 0.0
        self.in_int = np.zeros(N_REGISTERS, dtype=np.int64)
        self.in_double = np.zeros(N_REGISTERS)
        self.out_int = np.zeros(N_REGISTERS, dtype=np.int64)
        self.out_double = np.zeros(N_REGISTERS)
        self.in_bits = np.zeros(128, dtype=bool)
        self.out_bits = np.zeros(128, dtype=bool)
        self.digital_out = 0  # standard 0-7, configurable 8-15, tool 16-17
        self.freeze_on_output = False  # a test's fault injection (SimOptions.freeze_on_output)
        self.analog_out = [0.0, 0.0]
        self.speed_slider = 1.0
        self.payload = 0.0
        self.payload_cog = [0.0, 0.0, 0.0]
        self.external_wrench = np.zeros(6)
        self.runtime_state = STOPPED
        self.robot_mode = ROBOT_MODE_RUNNING
        self.safety_mode = SAFETY_NORMAL
        self.safety_status_bits = BIT_NORMAL
        self.script: ControlScript | ProgramRunner | None = None
        self.program_error = ""
        self.program_name = ""
        self.programs_received: deque[Program] = deque(maxlen=32)  # the latest
        self._watchdog_period: float | None = None
        self._watchdog_register = 0
        self._register_written_at: dict[int, float] = {}
        self.watchdog_fired = 0
        self.stream_held_until = 0.0  # time.monotonic() before which no RTDE data is sent
        self._scheduled: list[tuple[float, str]] = []
        self._tcp_cache: tuple[bytes, np.ndarray, np.ndarray] | None = None
        self._fk = None
        self._tcp_p, self._tcp_R = None, None
        self._refresh_tcp()

    # -- kinematics ----------------------------------------------------------------------
    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """UR TCP pose of joint vector q: position [m] + rotation vector [rad], shape (6,)."""
        if self._model is None:
            return np.zeros(6)
        return _pose_from_transform(self._model.fk(np.asarray(q, dtype=float)))

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        """UR pose of the tool flange, shape (6,)."""
        if self._model is None:
            return np.zeros(6)
        return _pose_from_transform(self._model.fk(np.asarray(q, dtype=float), frame="flange"))

    def tcp_offset(self) -> np.ndarray:
        """Flange -> TCP offset as a UR pose, shape (6,)."""
        if self._model is None:
            return np.zeros(6)
        return _pose_from_transform(self._model.X_FT)

    def _refresh_tcp(self) -> None:
        """TCP pose and speed of the arm now, every controller cycle: compiled FK on reused
        buffers and a closed-form rotation vector (the pose through Pinocchio and SciPy took
        0.37 ms of the 2 ms cycle); the speed is the pose's change over the last cycle."""
        arm = self.arm
        if self._model is None:
            self._tcp_pose, self._tcp_speed = np.zeros(6), np.zeros(6)
            return
        if self._fk is None:
            from arm._fk_kernel import fk_poses
            from arm.kinematics import chain_for

            self._fk = (fk_poses, chain_for(self._model, "tcp"), np.zeros((1, 6)),
                        np.zeros((1, 4, 4)))  # fmt: skip
        fk_poses, C, Q, out = self._fk
        Q[0] = arm.q
        fk_poses(C, Q, out)
        X = out[0]
        R_prev = self._tcp_R
        self._tcp_pose = np.concatenate([X[:3, 3], _rotation_vector(X[:3, :3])])
        if np.any(arm.qd) and R_prev is not None:
            v = (X[:3, 3] - self._tcp_p) / self.period
            w = R_prev @ _rotation_vector(R_prev.T @ X[:3, :3]) / self.period
            self._tcp_speed = np.concatenate([v, w])
        else:
            self._tcp_speed = np.zeros(6)
        self._tcp_p, self._tcp_R = X[:3, 3].copy(), X[:3, :3].copy()

    # -- programs ------------------------------------------------------------------------
    def start_program(self, program: Program) -> None:
        """A program arrived on the script port: it replaces any running one."""
        self.programs_received.append(program)
        if self.script is not None:
            self._end_program("replaced by a new program")
        self.program_name = program.name
        self.program_error = ""
        runner = None
        if not program.is_control_script:
            if program.ops is None:
                self.program_error = program.error or "not parsed"
                log.warning("ursim: program %r not run: %s", program.name, self.program_error)
                return
            runner = ProgramRunner(self, program.ops)
        if self.safety_mode != SAFETY_NORMAL:
            log.warning(
                "ursim: program %r refused: robot is not in normal safety mode", program.name
            )
            return
        self.script = runner or ControlScript(self, program)
        self.runtime_state = PLAYING

    def line_to(self, target: np.ndarray, is_pose: bool, v: float, a: float) -> bool:
        """Start a movel to a UR pose (or to FK of joints) [m, rad]; False after a
        protective stop (no joint path along the line, or one outside the limits)."""
        from arm.controller.ursim.linear import LineUnreachable, line_joint_path

        if self._model is None:
            return False
        X = _transform_from_pose(target) if is_pose else self._model.fk(target)
        try:
            Q, s = line_joint_path(self._model, self.arm.q.copy(), X)
        except LineUnreachable as error:
            log.warning("ursim: protective stop: movel: %s", error)
            self.trigger_protective_stop()
            return False
        lim = self.arm.limits
        if np.any(Q < lim.lower) or np.any(Q > lim.upper):
            log.warning("ursim: protective stop: movel leaves the joint limits")
            self.trigger_protective_stop()
            return False
        self.arm.move_l(Q, s, v, a)
        return True

    def fail_safe(self) -> None:
        """After an internal error: the arm held where it last was valid, protective stop."""
        if not np.all(np.isfinite(self.arm.q)):
            self.arm.q = self._last_good_q.copy()
        self.arm.qd[:] = 0.0
        self.arm.qdd[:] = 0.0
        self.arm.mode = IDLE
        self.trigger_protective_stop()

    def _end_program(self, reason: str, state: int = STOPPED) -> None:
        log.info("ursim: program %r stops: %s", self.program_name, reason)
        if self.script is not None:
            self.script.halt()
        self.script = None
        self.runtime_state = state
        self._watchdog_period = None
        if self.arm.mode != IDLE:
            self.arm.stop(self.program_stop_deceleration)

    def stop_program(self) -> None:
        """Dashboard ``stop``."""
        if self.script is not None or self.runtime_state == PAUSED:
            self._end_program("stopped from the dashboard")
        self.runtime_state = STOPPED

    def resume_program(self) -> bool:
        """Dashboard ``play``: resume a paused control script."""
        if self.runtime_state == PAUSED and self.script is not None:
            if self.safety_mode == SAFETY_NORMAL:
                self.runtime_state = PLAYING
                return True
        return self.runtime_state == PLAYING

    # -- safety --------------------------------------------------------------------------
    def trigger_protective_stop(self) -> None:
        """Protective stop: the arm decelerates, the program pauses, bit 2 is set."""
        self.safety_mode = SAFETY_PROTECTIVE_STOP
        self.safety_status_bits = BIT_PROTECTIVE_STOPPED
        if self.script is not None:
            self.script.halt()
            self.runtime_state = PAUSED
        self.arm.stop(self.protective_deceleration)

    def trigger_emergency_stop(self) -> None:
        """Robot emergency stop: the arm halts, the program stops, bits 6 and 7 are set."""
        self.safety_mode = SAFETY_ROBOT_EMERGENCY_STOP
        self.safety_status_bits = BIT_ROBOT_EMERGENCY_STOPPED | BIT_EMERGENCY_STOPPED
        self._end_program("emergency stop")
        self.arm.qd[:] = 0.0
        self.arm.mode = IDLE

    def schedule_fault(self, kind: str, delay: float) -> None:
        """Raise ``kind`` ("protective_stop" | "emergency_stop") ``delay`` [s] from now.

        For tests whose own thread is blocked in a synchronous client call meanwhile.
        """
        self._scheduled.append((self.timestamp + max(delay, 0.0), kind))

    def clear_faults(self) -> None:
        """Back to normal safety mode (unlock protective stop / release emergency stop)."""
        self.safety_mode = SAFETY_NORMAL
        self.safety_status_bits = BIT_NORMAL

    def set_watchdog(self, min_frequency: float, register_offset: int) -> None:
        """rtde_set_watchdog on input_int_register_<offset>, action stop."""
        self._watchdog_register = register_offset
        self._watchdog_period = 1.0 / min_frequency if min_frequency > 0 else None
        self._register_written_at[register_offset] = self.timestamp

    # -- inputs --------------------------------------------------------------------------
    def apply_inputs(self, names: list[str], values: list) -> None:
        """Write the fields of one input data package."""
        for name, value in zip(names, values, strict=False):
            if name.startswith("input_int_register_"):
                i = int(name.rsplit("_", 1)[1])
                self.in_int[i] = value
                self._register_written_at[i] = self.timestamp
            elif name.startswith("input_double_register_"):
                self.in_double[int(name.rsplit("_", 1)[1])] = value
            elif name.startswith("input_bit_register_"):
                self.in_bits[int(name.rsplit("_", 1)[1])] = bool(value)
            elif name == "external_force_torque":
                self.external_wrench = np.asarray(value, dtype=float)
            elif name == "speed_slider_fraction":
                self.speed_slider = float(value)
        fields = dict(zip(names, values, strict=False))
        for prefix, shift, width in (("standard", 0, 8), ("configurable", 8, 8), ("tool", 16, 2)):
            mask = fields.get(f"{prefix}_digital_output_mask")
            if mask:
                value = fields.get(f"{prefix}_digital_output", 0)
                bits = (mask & ((1 << width) - 1)) << shift
                self.digital_out = (self.digital_out & ~bits) | ((value << shift) & bits)
                if self.freeze_on_output and prefix == "standard":
                    os.kill(os.getpid(), signal.SIGSTOP)  # frozen before it answers
        mask = fields.get("standard_analog_output_mask")
        if mask:
            for k in (0, 1):
                if mask & (1 << k):
                    self.analog_out[k] = float(fields.get(f"standard_analog_output_{k}", 0.0))

    # -- the control cycle ---------------------------------------------------------------
    def tick(self) -> None:
        """One controller cycle: watchdog, script, arm, derived outputs."""
        dt = self.period
        self.timestamp += dt
        if self._scheduled:
            due = [k for t, k in self._scheduled if t <= self.timestamp]
            self._scheduled = [(t, k) for t, k in self._scheduled if t > self.timestamp]
            for kind in due:
                if kind == "emergency_stop":
                    self.trigger_emergency_stop()
                else:
                    self.trigger_protective_stop()
        if self.script is not None and self.runtime_state == PLAYING:
            if self._watchdog_period is not None:
                last = self._register_written_at.get(self._watchdog_register, self.timestamp)
                if self.timestamp - last > self._watchdog_period:
                    self.watchdog_fired += 1
                    log.warning("ursim: RTDE watchdog expired; the program stops")
                    self._end_program("watchdog")
            if self.script is not None:
                self.script.step()
                if not self.script.keep_running:
                    self._end_program("the script ended")
        self.arm.step(dt)
        if not (np.all(np.isfinite(self.arm.q)) and np.all(np.isfinite(self.arm.qd))):
            log.warning("ursim: protective stop: the arm state is not finite")
            self.fail_safe()
        self._last_good_q = self.arm.q.copy()
        self._refresh_tcp()
        if log.isEnabledFor(logging.DEBUG):
            key = (int(self.in_int[0]), int(self.out_int[0]), self.runtime_state, self.arm.mode)
            if key != getattr(self, "_last_key", None):
                log.debug("ursim: t=%.3f cmd=%d out0=%d runtime=%d arm=%s", self.timestamp, *key)
                self._last_key = key

    # -- outputs -------------------------------------------------------------------------
    @property
    def robot_status_bits(self) -> int:
        """Bit 0 power on, bit 1 program running."""
        return 1 | (2 if self.runtime_state == PLAYING else 0)

    def output_getter(self, name: str) -> Callable[[], tuple]:
        """A function returning the current value(s) of output variable ``name`` as a tuple."""
        if name not in OUTPUT_TYPES:
            raise KeyError(name)
        arm = self.arm
        six_zeros = (0.0,) * 6
        simple: dict[str, Callable[[], tuple]] = {
            "timestamp": lambda: (self.timestamp,),
            "target_q": lambda: tuple(arm.q),
            "actual_q": lambda: tuple(arm.q),
            "target_qd": lambda: tuple(arm.qd),
            "actual_qd": lambda: tuple(arm.qd),
            "target_qdd": lambda: tuple(arm.qdd),
            "actual_qdd": lambda: tuple(arm.qdd),
            "actual_TCP_pose": lambda: tuple(self._tcp_pose),
            "target_TCP_pose": lambda: tuple(self._tcp_pose),
            "actual_TCP_speed": lambda: tuple(self._tcp_speed),
            "target_TCP_speed": lambda: tuple(self._tcp_speed),
            "actual_TCP_force": lambda: tuple(self.external_wrench),
            "ft_raw_wrench": lambda: tuple(self.external_wrench),
            "joint_temperatures": lambda: (35.0,) * 6,
            "robot_mode": lambda: (self.robot_mode,),
            "joint_mode": lambda: (JOINT_MODE_RUNNING,) * 6,
            "safety_mode": lambda: (self.safety_mode,),
            "safety_status": lambda: (self.safety_mode,),
            "runtime_state": lambda: (self.runtime_state,),
            "robot_status_bits": lambda: (self.robot_status_bits,),
            "safety_status_bits": lambda: (self.safety_status_bits,),
            "speed_scaling": lambda: (1.0,),
            "target_speed_fraction": lambda: (self.speed_slider,),
            "actual_main_voltage": lambda: (48.0,),
            "actual_robot_voltage": lambda: (48.0,),
            "actual_joint_voltage": lambda: (48.0,) * 6,
            "actual_execution_time": lambda: (0.3,),
            "actual_digital_output_bits": lambda: (self.digital_out,),
            "standard_analog_output0": lambda: (self.analog_out[0],),
            "standard_analog_output1": lambda: (self.analog_out[1],),
            "payload": lambda: (self.payload,),
            "payload_cog": lambda: tuple(self.payload_cog),
            "actual_tool_accelerometer": lambda: (0.0, 0.0, -9.81),
        }
        if name in simple:
            return simple[name]
        kind, _, index = name.rpartition("_")
        if kind in ("output_int_register", "input_int_register"):
            regs, i = (self.out_int if kind.startswith("output") else self.in_int), int(index)
            return lambda: (int(regs[i]),)
        if kind in ("output_double_register", "input_double_register"):
            regs, i = (self.out_double if kind.startswith("output") else self.in_double), int(index)
            return lambda: (float(regs[i]),)
        if kind in ("output_bit_register", "input_bit_register"):
            bits, i = (self.out_bits if kind.startswith("output") else self.in_bits), int(index)
            return lambda: (bool(bits[i]),)
        kind_type = OUTPUT_TYPES[name]
        zero = {
            "VECTOR6D": six_zeros,
            "VECTOR3D": (0.0,) * 3,
            "VECTOR6INT32": (0,) * 6,
            "VECTOR6UINT32": (0,) * 6,
            "DOUBLE": (0.0,),
            "BOOL": (False,),
        }.get(kind_type, (0,))
        return lambda: zero

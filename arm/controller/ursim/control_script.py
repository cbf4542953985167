"""What the ur_rtde control script (``def rtde_control():``) does, one controller cycle at a time.

The real script runs on the UR controller; the simulator runs this emulation of its main loop
instead, against the simulated registers and arm:

- it writes ``output_int_register_0`` = 1 (ready) and reads the command id from
  ``input_int_register_0`` every cycle; real-time commands (servoJ, speedJ, getters) are
  processed and answered with ready again, others once per command and answered with 2 (done),
  after the motion ends for synchronous moves; command 0 brings it back to ready;
- async moves and paths report progress in ``output_int_register_2`` (bit 15 running, bits
  16-23 a change counter, bits 24-30 an operation id, low 15 bits the progress value);
- command 255 ends the script; unsupported commands end it too, like a URScript error would;
- a target that is not finite or outside the joint limits (or a line the arm cannot follow)
  raises a protective stop, as a real controller does.
Register numbers are shifted by the script's register offset (0 or 24).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from arm.controller.ursim.motion import IDLE, SERVO, SPEED
from arm.controller.ursim.script_text import PathWaypoint, Program

if TYPE_CHECKING:  # pragma: no cover
    from arm.controller.ursim.controller import SimController

log = logging.getLogger(__name__)

NO_CMD = 0
MOVEJ = 1
MOVEL = 3
MOVEL_FK = 4
ZERO_FT_SENSOR = 8
SPEEDJ = 9
SERVOJ = 11
SPEED_STOP = 15
SERVO_STOP = 16
SET_PAYLOAD = 17
TEACH_MODE = 18
END_TEACH_MODE = 19
FORCE_MODE_SET_DAMPING = 20
FORCE_MODE_SET_GAIN_SCALING = 21
GET_STEPTIME = 26
SET_TCP = 29
PROTECTIVE_STOP = 31
STOPL = 33
STOPJ = 34
SET_WATCHDOG = 35
IS_JOINTS_WITHIN_SAFETY_LIMITS = 37
GET_JOINT_TORQUES = 38
GET_TCP_OFFSET = 40
GET_FORWARD_KINEMATICS_DEFAULT = 43
GET_FORWARD_KINEMATICS_ARGS = 44
MOVE_PATH = 45
IS_STEADY = 47
GET_ACTUAL_TOOL_FLANGE_POSE = 58
STOP_SCRIPT = 255

REALTIME = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
"""Commands the script processes every cycle and answers with ready (no done handshake)."""

READY = 1
DONE = 2


class ControlScript:
    """The emulated control script of one uploaded program.

    Args:
        ctrl: the simulated controller (registers, arm, safety).
        program: the uploaded program text, parsed.
    """

    def __init__(self, ctrl: SimController, program: Program):
        self.ctrl = ctrl
        self.program = program
        self.offset = program.register_offset
        self.keep_running = True
        self.executing_cmd = False
        self._blocking: str | None = None  # "move", "path", "stop" while the main thread waits
        self._path_queue: list[PathWaypoint] = []
        self._async_move = False  # a move thread (async movej / path) is running
        self._async_stop = False
        self._servo_or_speed = False
        self._wr_count = 0
        self._op_id = 0
        self._write_async(-1)  # reset_async_progress()
        self._write_out_int(0, READY)

    # -- registers -------------------------------------------------------------------------
    def _in_int(self, i: int) -> int:
        return int(self.ctrl.in_int[i + self.offset])

    def _in_double(self, i: int) -> float:
        return float(self.ctrl.in_double[i + self.offset])

    def _in_q(self, i: int) -> np.ndarray:
        j = i + self.offset
        return np.array(self.ctrl.in_double[j : j + 6], dtype=float)

    def _write_out_int(self, i: int, value: int) -> None:
        self.ctrl.out_int[i + self.offset] = int(value)

    def _write_out_doubles(self, i: int, values) -> None:
        j = i + self.offset
        self.ctrl.out_double[j : j + len(values)] = np.asarray(values, dtype=float)

    def _write_async(self, value: int) -> None:
        """write_async_progress_register(value): value < 0 finished, 0 started, > 0 progress."""
        self._wr_count = 0 if self._wr_count >= 127 else self._wr_count + 1
        if value == 0:
            self._op_id = 0 if self._op_id >= 127 else self._op_id + 1
        reg = self._wr_count * 65536 + self._op_id * 16777216
        if value >= 0:
            reg += min(value, 32767) + 32768
        self._write_out_int(2, reg)

    # -- one controller cycle ----------------------------------------------------------------
    def step(self) -> None:
        """One cycle of the script: background 'threads' first, then the main loop."""
        arm = self.ctrl.arm
        if self._path_queue or self._async_move:
            self._advance_path(arm)
        if self._async_stop and not arm.busy:
            self._async_stop = False
            self._write_async(-1)
        if self._blocking is not None:
            if self._blocking == "path":
                done = not self._path_queue and not arm.busy
            else:
                done = not arm.busy
            if not done:
                return
            self._blocking = None
            self._write_out_int(0, DONE)
            return
        cmd = self._in_int(0)
        if cmd in REALTIME:
            self.keep_running = self._process(cmd)
            self._write_out_int(0, READY)
        elif cmd == NO_CMD:
            self.executing_cmd = False
            self._write_out_int(0, READY)
        else:
            if not self.executing_cmd:
                self.keep_running = self._process(cmd)
            self.executing_cmd = True

    def _advance_path(self, arm) -> None:
        """The move thread of a path: start the next waypoint when the previous one ended."""
        if arm.busy:
            return
        if self._path_queue:
            wp = self._path_queue.pop(0)
            if wp.progress >= 0:
                self._write_async(wp.progress)
            lim = arm.limits
            finite = np.all(np.isfinite(wp.q)) and np.isfinite(wp.speed + wp.acceleration)
            inside = wp.kind == "movel_pose" or (
                np.all(wp.q >= lim.lower) and np.all(wp.q <= lim.upper)
            )
            if not (finite and inside):
                log.warning("ursim: protective stop: a path waypoint is not finite or outside")
                self._path_queue = []
                self.ctrl.trigger_protective_stop()
            elif wp.kind == "movej":
                arm.move_j(wp.q, wp.speed, wp.acceleration)
            elif not self._line_to(wp.q, wp.kind == "movel_pose", wp.speed, wp.acceleration):
                self._path_queue = []
            return
        if self._async_move:
            self._async_move = False
            self._write_async(-1)

    def _invalid(self, cmd: int) -> str | None:
        """Why the command's target is refused (not finite, outside the limits), or None."""
        values = np.asarray(self.ctrl.in_double[self.offset : self.offset + 11], dtype=float)
        used = {SERVOJ: 11, SPEEDJ: 7}.get(cmd, 8)
        if not np.all(np.isfinite(values[:used])):
            return f"command {cmd}: a target or parameter is not finite"
        if cmd in (MOVEJ, SERVOJ, MOVEL_FK):
            lim = self.ctrl.arm.limits
            q = values[:6]
            if np.any(q < lim.lower) or np.any(q > lim.upper):
                return f"command {cmd}: joint target {np.round(q, 4).tolist()} outside the limits"
        return None

    def _line_to(self, target: np.ndarray, is_pose: bool, v: float, a: float) -> bool:
        return self.ctrl.line_to(target, is_pose, v, a)

    def _stop_async_move(self) -> None:
        if self._async_move or self._path_queue:
            self._async_move = False
            self._path_queue = []
            self._write_async(-1)

    def halt(self) -> None:
        """The program stops: background motions end, nothing more is signalled."""
        self._path_queue = []
        self._async_move = False
        self._blocking = None
        self._servo_or_speed = False

    # -- process_cmd -------------------------------------------------------------------------
    def _done_later(self, what: str) -> bool:
        self._blocking = what
        return True

    def _process(self, cmd: int) -> bool:
        """process_cmd(cmd): returns False when the script ends."""
        ctrl, arm = self.ctrl, self.ctrl.arm
        if cmd == STOP_SCRIPT:
            return False
        if cmd in (MOVEJ, MOVEL, MOVEL_FK, SERVOJ, SPEEDJ):
            reason = self._invalid(cmd)
            if reason is not None:
                log.warning("ursim: protective stop: %s", reason)
                ctrl.trigger_protective_stop()
                return True
        if cmd in (MOVEL, MOVEL_FK):
            v, a, is_async = self._in_double(6), self._in_double(7), self._in_int(1)
            self._stop_async_move()
            if not self._line_to(self._in_q(0), cmd == MOVEL, v, a):
                return True
            if is_async == 1:
                self._async_move = True
                self._write_async(0)
            else:
                return self._done_later("move")
        elif cmd == MOVEJ:
            q, v, a = self._in_q(0), self._in_double(6), self._in_double(7)
            is_async = self._in_int(1)
            self._stop_async_move()
            arm.move_j(q, v, a)
            if is_async == 1:
                self._async_move = True
                self._write_async(0)
            else:
                return self._done_later("move")
        elif cmd == MOVE_PATH:
            is_async = self._in_int(1)
            self._stop_async_move()
            if self.program.unsupported:
                log.warning("ursim: path moves not simulated: %s", self.program.unsupported)
                return False
            self._path_queue = list(self.program.path)
            if is_async == 1:
                self._async_move = True
                self._write_async(0)
            else:
                self._advance_path(arm)
                return self._done_later("path")
        elif cmd == SERVOJ:
            arm.servo_j(self._in_q(0), self._in_double(8), self._in_double(9), self._in_double(10))
        elif cmd == SPEEDJ:
            arm.speed_j(self._in_q(0), self._in_double(6))
        elif cmd in (SERVO_STOP, SPEED_STOP):
            if arm.mode in (SERVO, SPEED):
                arm.stop(self._in_double(0))
                return self._done_later("stop")
        elif cmd in (STOPJ, STOPL):
            decel, is_async = self._in_double(0), self._in_int(1)
            self._stop_async_move()
            arm.stop(decel)
            if is_async == 1:
                self._async_stop = True
                self._write_async(0)
            elif arm.mode != IDLE:
                return self._done_later("stop")
        elif cmd == SET_WATCHDOG:
            ctrl.set_watchdog(self._in_double(0), self.offset)
        elif cmd == PROTECTIVE_STOP:
            ctrl.trigger_protective_stop()
            return True
        elif cmd == SET_PAYLOAD:
            ctrl.payload = self._in_double(0)
            ctrl.payload_cog = [self._in_double(i) for i in (1, 2, 3)]
        elif cmd == GET_STEPTIME:
            self._write_out_doubles(0, [ctrl.period])
        elif cmd == IS_JOINTS_WITHIN_SAFETY_LIMITS:
            inside = bool(np.all(arm.limits.within(self._in_q(0))))
            self._write_out_int(1, 1 if inside else 0)
        elif cmd == IS_STEADY:
            self._write_out_int(1, 1 if arm.mode == IDLE and not np.any(arm.qd) else 0)
        elif cmd == GET_JOINT_TORQUES:
            self._write_out_doubles(0, np.zeros(6))
        elif cmd == GET_FORWARD_KINEMATICS_DEFAULT:
            self._write_out_doubles(0, ctrl.tcp_pose(arm.q))
        elif cmd == GET_FORWARD_KINEMATICS_ARGS:
            self._write_out_doubles(0, ctrl.tcp_pose(self._in_q(0)))
        elif cmd == GET_ACTUAL_TOOL_FLANGE_POSE:
            self._write_out_doubles(0, ctrl.flange_pose(arm.q))
        elif cmd == GET_TCP_OFFSET:
            self._write_out_doubles(0, ctrl.tcp_offset())
        elif cmd in (
            ZERO_FT_SENSOR,
            TEACH_MODE,
            END_TEACH_MODE,
            FORCE_MODE_SET_DAMPING,
            FORCE_MODE_SET_GAIN_SCALING,
            SET_TCP,
        ):
            log.info("ursim: command %d accepted without effect", cmd)
        else:
            log.warning("ursim: command %d is not simulated; the control script stops", cmd)
            return False
        if cmd not in REALTIME:
            self._write_out_int(0, DONE)
        return True

"""A UR arm in script mode: the controller runs the loop, the PC uploads and monitors.

Each checked trajectory is sent to the script port (30003) as one URScript program
(:func:`arm.controller.urscript.servoj_program`: a servoj row per controller cycle, each row's
number in ``output_int_register_12``). The PC only reads the state (``RTDEReceiveInterface``:
joints, safety bits, runtime state, the row register), keeps the program's watchdog alive
(``RTDEIOInterface.setInputIntRegister(18, ...)``) and can stop the arm at any time by sending
a program that replaces the running one with ``stopj`` (the dashboard ``stop`` if that socket
fails). No ``RTDEControlInterface`` is used (its own control script would be replaced).

Use it where the PC cannot promise a command every 2 ms (a loaded onboard computer running
the vision stack): a late PC cycle delays the monitoring, never the motion. Streamed mode
(:class:`arm.controller.ur.URBackend`) is for online targets (``follow()``) and for plans that
change while moving.
"""

from __future__ import annotations

import logging
import math
import random
import re
import socket
import time

import numpy as np

from arm.controller.backend import (
    CB3_PERIOD,
    E_SERIES_PERIOD,
    MODE_IDLE,
    MODE_MOVING,
    ArmBackend,
    ArmState,
    BackendInfo,
)
from arm.controller.call_watchdog import CallWatchdog
from arm.controller.errors import BackendUnavailable, ControllerError, NotConnected
from arm.controller.realtime import thread_ids, threads_realtime
from arm.controller.time_slice import threads_slice
from arm.controller.ur import (
    _ABANDONED,
    SAFETY_BIT_EMERGENCY_STOP,
    SAFETY_BIT_PROTECTIVE_STOP,
    UROptions,
    _client_call,
    bounded_client,
    disconnected_state,
    state_from_receive,
)
from arm.controller.ur_probe import DASHBOARD_PORT, dashboard_stop, probe
from arm.controller.urscript import (
    PROGRESS_REGISTER,
    SERIAL_REGISTER,
    WATCHDOG_REGISTER,
    movej_program,
    servoj_program,
    stop_program,
)
from arm.errors import InvalidInput

log = logging.getLogger(__name__)

SCRIPT_PORT = 30003
PLAYING = 2
MONITOR_PERIOD = 0.008  # [s] the PC's monitoring cycle (the arm's own loop runs at 2 ms)
# The program gives the PC one watchdog period (0.1 s at 10 Hz) before it stops the arm; the
# monitor gives the controller as long: a longer monitoring cycle is late, a state older than
# that is communication lost (a shared or loaded PC stalls for tens of ms; the arm runs on).
MONITOR_LATE_AFTER = 0.1  # [s]
MONITOR_STALE_AFTER = 0.1  # [s]


class URScriptBackend(ArmBackend):
    """A UR arm (or the loopback simulator) at ``host`` in script mode.

    Args:
        host: address of the arm's controller.
        options: :class:`arm.controller.ur.UROptions` (lookahead, gain, watchdog, timeouts).
        monitor_period: the PC's monitoring cycle [s].
    """

    runs_programs = True

    def __init__(
        self,
        host: str,
        *,
        options: UROptions | None = None,
        monitor_period: float = MONITOR_PERIOD,
    ):
        if not (math.isfinite(monitor_period) and 0.001 <= monitor_period <= 0.1):
            raise InvalidInput("monitor_period", monitor_period, "0.001..0.1 s")
        self.host = host
        self.options = options or UROptions()
        self.period = (
            E_SERIES_PERIOD if self.options.frequency is None else 1.0 / self.options.frequency
        )
        self.monitor_period = monitor_period
        self.monitor_late_after = MONITOR_LATE_AFTER
        self.monitor_stale_after = MONITOR_STALE_AFTER
        #: the row register and the joints come in the same RTDE package, written in the
        #: same controller cycle: the state trails the executing row by none
        self.row_lag = 0
        self.command_latency = 2 * self.period
        self._receive = None
        self._io = None
        self._last: ArmState | None = None
        self._stopping = False
        self._kick = 0
        self._moving = False
        # serial numbers of this backend's programs: random, so that another process's
        # program (a previous run on the same arm) never carries the same one
        self._serial = random.randrange(1, 2**30)
        #: watches every client call (:mod:`arm.controller.call_watchdog`); set its handler
        self.watchdog = CallWatchdog()

    def info(self) -> BackendInfo:
        return BackendInfo(
            name=f"ur script ({self.host})",
            period=self.period,
            details={
                "host": self.host,
                "mode": "script",
                "monitor_period_s": self.monitor_period,
                "watchdog_hz": self.options.watchdog_hz,
            },
        )

    # ---- connection ---------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        try:
            return bool(self._receive is not None and self._receive.isConnected())
        except RuntimeError:
            return False

    def connect(self) -> None:
        if self.connected and self._io is not None:
            return
        import rtde_io
        import rtde_receive

        o = self.options
        probe(self.host, o.connect_timeout)
        if o.frequency is None:
            self.period = self._detect_period()
            self.command_latency = 2 * self.period
        threads = thread_ids()
        try:
            if self._receive is None:
                # the state at the monitoring rate: a loaded PC has less to read
                rate = min(1.0 / self.period, 1.0 / self.monitor_period)
                self._receive = bounded_client(
                    self.watchdog, o, f"RTDEReceiveInterface on {self.host}",
                    rtde_receive.RTDEReceiveInterface, self.host, rate,
                )  # fmt: skip
            if self._io is None:
                self._io = bounded_client(
                    self.watchdog, o, f"RTDEIOInterface on {self.host}",
                    rtde_io.RTDEIOInterface, self.host,
                )  # fmt: skip
        except RuntimeError as error:
            detail = " ".join(str(error).split())
            raise BackendUnavailable(f"cannot connect to {self.host}: {detail}") from None
        # the clients' receive threads: SCHED_FIFO, else a short slice
        threads_realtime(threads, o.rt_priority) or threads_slice(thread_ids() - threads, o.slice)

    def _detect_period(self) -> float:
        """e-Series (PolyScope 5 and later) 0.002 s, CB3 0.008 s, from the dashboard."""
        try:
            with socket.create_connection((self.host, DASHBOARD_PORT), timeout=2.0) as sock:
                sock.settimeout(2.0)
                sock.recv(4096)
                sock.sendall(b"PolyscopeVersion\n")
                reply = sock.recv(4096).decode("utf-8", errors="replace")
        except OSError as error:
            log.warning("no PolyScope version from %s (%s): assuming e-Series", self.host, error)
            return E_SERIES_PERIOD
        match = re.search(r"(\d+)\.\d+\.\d+", reply)
        return CB3_PERIOD if match and int(match.group(1)) < 5 else E_SERIES_PERIOD

    def close(self) -> None:
        clients = [c for c in (self._io, self._receive) if c is not None]
        if clients and not _answers(self.host):
            log.info("%s does not answer: leaving the client without a disconnect", self.host)
            _ABANDONED.extend(clients)
        else:
            for client in clients:
                try:
                    client.disconnect()
                except RuntimeError as error:
                    log.info("closing: %s", error)
        self._io = self._receive = None

    def _need(self):
        if self._receive is None or self._io is None:
            raise NotConnected("URScriptBackend: call connect() first")
        return self._receive, self._io

    # ---- state and the monitoring cycle -------------------------------------------------

    @_client_call("reading the arm state")
    def read_state(self) -> ArmState:
        receive, _ = self._need()
        if not self.connected:
            return disconnected_state(self._last)
        idle = MODE_MOVING if self._moving else MODE_IDLE
        self._last = state_from_receive(receive, self._stopping, idle, self.options.gripper_output)
        return self._last

    @_client_call("reading the program state")
    def program_state(self) -> tuple[int, bool]:
        """(row the program executes (-1 before the first, N after the last, and -1 while the
        row register is not yet this program's), playing)."""
        receive, _ = self._need()
        # the serial first: the row is read from the same package or a later one
        mine = int(receive.getOutputIntRegister(SERIAL_REGISTER)) == self._serial
        row = int(receive.getOutputIntRegister(PROGRESS_REGISTER)) if mine else -1
        return row, mine and int(receive.getRuntimeState()) == PLAYING

    def sample(self) -> tuple[ArmState, int, int, bool]:
        """(state, row before, row after, playing): the row register is read before and
        after the state, since the client's getters may straddle a new package; the state
        belongs to one of the two rows."""
        before, _ = self.program_state()
        state = self.read_state()
        after, playing = self.program_state()
        return state, before, after, playing

    def init_period(self) -> float:
        return time.monotonic()

    @_client_call("kicking the watchdog")
    def wait_period(self, t_start: float) -> None:
        if self.options.watchdog_hz is not None and self._io is not None:
            self._kick = (self._kick + 1) % 1000
            self._io.setInputIntRegister(WATCHDOG_REGISTER, self._kick)
        delay = t_start + self.monitor_period - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    # ---- programs -----------------------------------------------------------------------

    def _send(self, text: str, timeout: float = 2.0) -> None:
        try:
            with socket.create_connection((self.host, SCRIPT_PORT), timeout=timeout) as sock:
                sock.settimeout(timeout)
                sock.sendall(text.encode())
        except OSError as error:
            reason = error.strerror or str(error) or type(error).__name__
            raise BackendUnavailable(f"script port of {self.host}: {reason}") from None

    @_client_call("starting the program")
    def start_table(self, Q: np.ndarray, timeout: float = 3.0, *, hold: float = 0.0) -> None:
        """Upload the servoj table ``Q`` (N, 6) [rad], its end held ``hold`` [s], and wait
        until it plays (its own serial in the register)."""
        receive, io = self._need()
        o = self.options
        if o.watchdog_hz is not None:
            io.setInputIntRegister(WATCHDOG_REGISTER, self._kick)
        self._serial = self._serial % (2**30) + 1
        program = servoj_program(
            Q, self.period, lookahead=o.lookahead, gain=o.gain, watchdog_hz=o.watchdog_hz,
            hold=hold, serial=self._serial,
        )  # fmt: skip
        self._send(program)
        self._stopping = False
        self._moving = True
        deadline = time.monotonic() + timeout
        while True:
            row, playing = self.program_state()
            if playing and row < len(Q):
                return
            if time.monotonic() > deadline:
                raise BackendUnavailable(
                    f"the trajectory program does not start on {self.host} within {timeout:g} s"
                )
            if o.watchdog_hz is not None:
                io.setInputIntRegister(WATCHDOG_REGISTER, self._kick)
            time.sleep(0.005)

    def servo(self, q, qd=None, qdd=None) -> None:
        raise ControllerError("script mode: the controller runs the loop; nothing is streamed")

    def finish(self) -> None:
        """End the program's hold of the end point (the arm is there, at rest): a replacing
        program that stops at once."""
        self._moving = False
        self._send(stop_program(10.0), timeout=0.5)

    def stop(self, deceleration: float) -> None:
        if not (math.isfinite(deceleration) and deceleration > 0):
            raise InvalidInput("deceleration", deceleration, "a positive deceleration [rad/s^2]")
        self._moving = False
        self._stopping = True
        try:
            self._send(stop_program(deceleration), timeout=0.5)
        except BackendUnavailable as error:
            sent = dashboard_stop(self.host, timeout=0.5)
            raise BackendUnavailable(
                f"{error}; " + ("dashboard stop sent" if sent else "the dashboard does not answer")
            ) from None

    @_client_call("moveJ")
    def move_path(self, path: np.ndarray, *, speed: float, acceleration: float) -> None:
        receive, _ = self._need()
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 6:
            raise InvalidInput("path", f"shape {path.shape}", "shape (K, 6)")
        self._send(movej_program(path, speed, acceleration))
        deadline = time.monotonic() + 1.0
        while int(receive.getRuntimeState()) != PLAYING and time.monotonic() < deadline:
            time.sleep(0.005)
        last, seen = None, time.monotonic()
        fault_bits = SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        while int(receive.getRuntimeState()) == PLAYING:
            stamp = float(receive.getTimestamp())
            if stamp != last:
                last, seen = stamp, time.monotonic()
            elif time.monotonic() - seen > 0.5:
                raise BackendUnavailable(f"moveJ on {self.host}: no arm state for 0.5 s")
            if int(receive.getSafetyStatusBits()) & fault_bits:
                raise BackendUnavailable(f"moveJ on {self.host}: the arm reports a stop")
            time.sleep(0.01)

    @_client_call("the gripper output")
    def set_gripper(self, closed: bool, *, duration: float) -> None:
        _, io = self._need()
        if not io.setStandardDigitalOut(self.options.gripper_output, bool(closed)):
            raise BackendUnavailable(f"digital output refused by {self.host}")
        time.sleep(max(0.0, duration))

    def clear_faults(self) -> None:
        """Unlock a protective stop on the dashboard."""
        try:
            with socket.create_connection((self.host, DASHBOARD_PORT), timeout=2.0) as sock:
                sock.settimeout(2.0)
                sock.recv(4096)
                for request in (b"close safety popup\n", b"unlock protective stop\n"):
                    sock.sendall(request)
                    sock.recv(4096)
        except OSError as error:
            log.warning("dashboard at %s: %s", self.host, error)
        self._stopping = self._moving = False


def _answers(host: str) -> bool:
    try:
        probe(host, 1.0)
    except BackendUnavailable:
        return False
    return True

"""A UR arm through ur_rtde: servoJ streaming, moveJ paths, stops, state from RTDE.

``RTDEControlInterface`` sends commands (its control script runs on the arm),
``RTDEReceiveInterface`` streams the state. The control cycle sleeps to each period's end
(:mod:`arm.controller.pacing`, not the client's busy-waiting ``waitPeriod``) so that one
``servoJ`` goes out per controller period
(0.002 s e-Series, 0.008 s CB3); each servoJ carries ``time = period``, ``lookahead_time`` and
``gain``. Arm faults come from ``safety_status_bits`` (bit 2 protective stop, bit 7 emergency
stop). A lost connection shows as a state with ``connected=False``; :meth:`URBackend.connect`
reconnects (``reconnect_attempts`` tries), which :meth:`Executor.resume` calls.

Every failure of the client (its ``RuntimeError``) is raised as :class:`BackendUnavailable`, so
the executor turns it into a fault. ``connect`` first probes the controller on plain sockets with
a timeout (:mod:`arm.controller.ur_probe`): the client has no connect timeout and would hang on a
frozen controller. ``close`` abandons the client (no disconnect handshake) when the controller
no longer answers, for the same reason.

With ``watchdog_hz`` set (10 Hz by default), the arm's RTDE watchdog (``setWatchdog``) stops
the control script when no command arrives at that rate: servoJ targets keep it alive while
streaming, ``kickWatchdog`` in cycles without a target and while the gripper acts. Between
executions nothing kicks it, so the script ends; the next servo or path move re-uploads it. A
servoJ refused mid-stream (the script ended: our loop hung past the watchdog) raises
:class:`BackendUnavailable`, which the executor turns into a fault and a stop.

The ur_rtde modules are imported when a backend connects, so importing this module is cheap.
"""

from __future__ import annotations

import functools
import logging
import math
import re
import time
from dataclasses import dataclass

import numpy as np

from arm.controller.backend import (
    CB3_PERIOD,
    E_SERIES_PERIOD,
    FAULT_EMERGENCY_STOP,
    FAULT_PROTECTIVE_STOP,
    MODE_DISCONNECTED,
    MODE_EMERGENCY_STOP,
    MODE_IDLE,
    MODE_PROTECTIVE_STOP,
    MODE_SERVO,
    MODE_STOPPING,
    ArmBackend,
    ArmState,
    BackendInfo,
)
from arm.controller.call_watchdog import BoundedClient, CallWatchdog
from arm.controller.errors import BackendUnavailable, NotConnected
from arm.controller.pacing import sleep_until
from arm.controller.realtime import thread_ids, threads_realtime
from arm.controller.time_slice import DEFAULT_SLICE, threads_slice
from arm.controller.ur_probe import dashboard_stop, probe
from arm.errors import InvalidInput

log = logging.getLogger(__name__)

#: clients of controllers that stopped answering: never disconnected (the handshake would
#: block), kept so that their destructors do not run before the process ends
_ABANDONED: list = []

#: [s] the client's own waits during a connection, beyond ``connect_timeout``: the dashboard's
#: welcome line (2.5 s) and the control script reaching PLAYING (5 s), with slack
HANDSHAKE_S = 12.0
#: client calls that wait for the control script's (or the RTDE server's) answer: bounded by
#: SYNC_S [s], since a loaded controller (or simulator) may take longer than a cycle call's
#: bound to answer them. ur_rtde 1.6's sendCommand waits for the script to be ready for a
#: command (every command; servoJ, speedJ and kickWatchdog then return) and then for it to be
#: done (the others): getStepTime is such a command, kickWatchdog waits for ready (it follows
#: moveJ and the gripper's output); servoJ does too, so the first servoJ after any other
#: command gets this bound (``URBackend.servo``), the stream's later ones the cycle bound.
SYNC_CALLS = ("disconnect", "stopScript", "servoStop", "speedStop", "stopJ", "setWatchdog",
              "setStandardDigitalOut", "closeSafetyPopup", "unlockProtectiveStop",
              "polyscopeVersion", "getStepTime", "kickWatchdog")  # fmt: skip
SYNC_S = 5.0

SAFETY_BIT_PROTECTIVE_STOP = 1 << 2
SAFETY_BIT_EMERGENCY_STOP = 1 << 7


@dataclass(frozen=True)
class UROptions:
    """Options of the UR backend.

    Attributes:
        frequency: control rate [Hz]; None asks the arm (``getStepTime``), falling back to 500.
        lookahead: servoJ lookahead time [s], in [0.03, 0.2].
        gain: servoJ proportional gain, in [100, 2000].
        servo_stop_deceleration: ``servoStop`` deceleration of the tool [m/s^2].
        watchdog_hz: minimum command rate [Hz] for the arm's RTDE watchdog, or None (off):
            when the PC stops commanding for longer than 1 / watchdog_hz, the arm's control
            script ends and the arm stops.
        connect_timeout: longest wait for the controller to answer a connection [s].
        call_timeout: longest a call into the client may take before the controller counts
            as lost and the watchdog's handler runs [s] (connections: ``connect_timeout`` +
            ``HANDSHAKE_S``).
        latency: time from servoJ to the arm following it [s]; None is two periods (the
            target is reached one period after it is sent, the state arrives a period later).
        reconnect_attempts: connection tries in :meth:`URBackend.connect`.
        reconnect_wait: pause between tries [s].
        gripper_output: standard digital output that closes the gripper.
        rt_priority: SCHED_FIFO priority of the threads the clients start when they connect
            (0: the connecting thread's policy); above the loop's
            (``ExecutorOptions.rt_priority``): ur_rtde's calls wait for those threads by
            spinning, which a loop at their priority or above starves on its core.
        slice: where they are not under SCHED_FIFO, the EEVDF time slice those threads ask
            for [s] (:mod:`arm.controller.time_slice`: a state package wakes them at once
            beside a busy process, so the loop's state is fresh); 0: the kernel's default.
    """

    frequency: float | None = None
    lookahead: float = 0.1
    gain: float = 300.0
    servo_stop_deceleration: float = 10.0
    watchdog_hz: float | None = 10.0
    connect_timeout: float = 2.0
    call_timeout: float = 1.0
    latency: float | None = None
    reconnect_attempts: int = 3
    reconnect_wait: float = 0.5
    gripper_output: int = 0
    rt_priority: int = 0
    slice: float = DEFAULT_SLICE

    def __post_init__(self) -> None:
        if isinstance(self.rt_priority, bool) or self.rt_priority not in range(100):
            raise InvalidInput("ur.rt_priority", self.rt_priority, "0..99 (0: not set)")
        if not (isinstance(self.slice, int | float) and (
            self.slice == 0 or 0.0001 <= self.slice <= 0.1
        )):
            raise InvalidInput("ur.slice", self.slice, "0 or 0.0001..0.1 [s]")
        if not 0.03 <= self.lookahead <= 0.2:
            raise InvalidInput("ur.lookahead", self.lookahead, "a lookahead in [0.03, 0.2] s")
        if not 100 <= self.gain <= 2000:
            raise InvalidInput("ur.gain", self.gain, "a gain in [100, 2000]")
        if self.watchdog_hz is not None and not (
            math.isfinite(self.watchdog_hz) and 0 < self.watchdog_hz <= 1000
        ):
            raise InvalidInput("ur.watchdog_hz", self.watchdog_hz, "a rate in (0, 1000] Hz or off")
        if not (math.isfinite(self.connect_timeout) and 0 < self.connect_timeout <= 60):
            raise InvalidInput("ur.connect_timeout", self.connect_timeout, "0 < timeout <= 60 s")
        if not (math.isfinite(self.call_timeout) and 0 < self.call_timeout <= 60):
            raise InvalidInput("ur.call_timeout", self.call_timeout, "0 < timeout <= 60 s")
        if self.frequency is not None and not (
            math.isfinite(self.frequency) and self.frequency > 0
        ):
            raise InvalidInput("ur.frequency", self.frequency, "a positive rate [Hz]")


def _client_call(what: str):
    """Decorator: the client's RuntimeError leaves the method as BackendUnavailable."""

    def decorate(method):
        @functools.wraps(method)
        def call(self, *args, **kwargs):
            try:
                return method(self, *args, **kwargs)
            except RuntimeError as error:
                detail = " ".join(str(error).split()) or "RuntimeError"
                raise BackendUnavailable(f"{what} on {self.host} failed: {detail}") from None

        return call

    return decorate


def bounded_call(watchdog: CallWatchdog, what: str, seconds: float, fn, *args):
    """``fn(*args)`` watched by ``watchdog`` with the bound ``seconds`` [s] (a constructor)."""
    token = watchdog.enter(what, seconds)
    try:
        return fn(*args)
    finally:
        watchdog.leave(token)


def bounded_client(watchdog: CallWatchdog, options: UROptions, what: str, make, *args):
    """Construct a client with ``make(*args)`` under the connection bound, wrapped so that its
    calls are bounded too (``reconnect``, ``reuploadScript``: the connection bound; receive
    getters unwatched)."""
    long = options.connect_timeout + HANDSHAKE_S
    client = bounded_call(watchdog, f"connecting {what}", long, make, *args)
    bounds = dict.fromkeys(SYNC_CALLS, max(SYNC_S, options.call_timeout))
    # moveJ with a path sends the path as a new control script (uploaded, then waited for
    # until it plays, as reuploadScript), not a register write: the connection bound
    bounds.update(reconnect=long, reuploadScript=long, connect=long, moveJ=long)
    return BoundedClient(
        client, watchdog, what, options.call_timeout, bounds=bounds,
        raw_prefixes=("getActual", "getTimestamp", "getSafety", "getOutput", "getRuntime"),
    )  # fmt: skip


def _pose_to_matrix(pose) -> np.ndarray:
    """UR pose [x, y, z, rx, ry, rz] (m, rotation vector rad) -> 4x4 (Rodrigues' formula)."""
    X = np.eye(4)
    if len(pose) != 6:
        return X
    x, y, z, rx, ry, rz = (float(v) for v in pose)
    X[0, 3], X[1, 3], X[2, 3] = x, y, z
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        return X
    kx, ky, kz = rx / angle, ry / angle, rz / angle
    c, s = math.cos(angle), math.sin(angle)
    v = 1.0 - c
    X[:3, :3] = (
        (c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s),
        (ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s),
        (kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v),
    )
    return X


def disconnected_state(last: ArmState | None) -> ArmState:
    """The state reported while the link is down: the last sample, marked disconnected."""
    return ArmState(
        time=math.nan if last is None else last.time,
        q=np.zeros(6) if last is None else last.q,
        qd=np.zeros(6) if last is None else last.qd,
        X_BT=np.eye(4) if last is None else last.X_BT,
        mode=MODE_DISCONNECTED,
        connected=False,
    )


def state_from_receive(receive, stopping: bool, idle_mode: str, gripper_output: int) -> ArmState:
    """One :class:`ArmState` from an ``RTDEReceiveInterface`` (faults from the safety bits)."""
    bits = int(receive.getSafetyStatusBits())
    faults = []
    if bits & SAFETY_BIT_EMERGENCY_STOP:
        faults.append(FAULT_EMERGENCY_STOP)
    if bits & SAFETY_BIT_PROTECTIVE_STOP:
        faults.append(FAULT_PROTECTIVE_STOP)
    qd = np.asarray(receive.getActualQd(), dtype=float)
    if FAULT_EMERGENCY_STOP in faults:
        mode = MODE_EMERGENCY_STOP
    elif FAULT_PROTECTIVE_STOP in faults:
        mode = MODE_PROTECTIVE_STOP
    elif stopping and np.max(np.abs(qd)) > 1e-3:
        mode = MODE_STOPPING
    else:
        mode = idle_mode
    digital = int(receive.getActualDigitalOutputBits())
    return ArmState(
        time=float(receive.getTimestamp()),
        q=np.asarray(receive.getActualQ(), dtype=float),
        qd=qd,
        X_BT=_pose_to_matrix(receive.getActualTCPPose()),
        mode=mode,
        faults=tuple(faults),
        gripper_closed=bool(digital >> gripper_output & 1),
    )


class URBackend(ArmBackend):
    """A UR arm (or the loopback UR simulator) at ``host`` through ur_rtde.

    Args:
        host: address of the arm's controller.
        options: :class:`UROptions`.
    """

    def __init__(self, host: str, *, options: UROptions | None = None):
        self.host = host
        self.options = options or UROptions()
        self.period = (
            E_SERIES_PERIOD if self.options.frequency is None else 1.0 / self.options.frequency
        )
        self.command_latency = 0.0
        self._set_latency()
        self._control = None
        self._receive = None
        self._servoing = False
        self._stopping = False
        self._sent = False
        self._last = None
        self._fresh_at = time.monotonic()
        #: watches every client call (see the module docstring); set its ``handler``
        self.watchdog = CallWatchdog()

    def _set_latency(self) -> None:
        latency = self.options.latency
        self.command_latency = 2 * self.period if latency is None else float(latency)

    # ---- connection ---------------------------------------------------------------------

    def info(self) -> BackendInfo:
        return BackendInfo(
            name=f"ur ({self.host})",
            period=self.period,
            details={
                "host": self.host,
                "lookahead_s": self.options.lookahead,
                "gain": self.options.gain,
                "watchdog_hz": self.options.watchdog_hz,
            },
        )

    @property
    def connected(self) -> bool:
        """True when both RTDE interfaces report a connection."""
        try:
            return bool(
                self._control is not None
                and self._receive is not None
                and self._control.isConnected()
                and self._receive.isConnected()
            )
        except RuntimeError:
            return False

    def connect(self) -> None:
        if self.connected:
            return
        import rtde_control
        import rtde_receive

        o = self.options
        frequency = -1.0 if o.frequency is None else float(o.frequency)
        threads = thread_ids()
        last_error: Exception | None = None
        for attempt in range(max(1, o.reconnect_attempts)):
            try:
                probe(self.host, o.connect_timeout)
                if self._receive is None:
                    self._receive = bounded_client(
                        self.watchdog, o, f"RTDEReceiveInterface on {self.host}",
                        rtde_receive.RTDEReceiveInterface, self.host, frequency,
                    )  # fmt: skip
                elif not self._receive.isConnected():
                    self._receive.reconnect()
                if self._control is None:
                    self._control = bounded_client(
                        self.watchdog, o, f"RTDEControlInterface on {self.host}",
                        rtde_control.RTDEControlInterface, self.host, frequency,
                    )  # fmt: skip
                elif not self._control.isConnected():
                    self._control.reconnect()
                if self.connected:
                    break
            except (RuntimeError, BackendUnavailable) as error:
                last_error = error
                log.info("connect to %s failed (try %d): %s", self.host, attempt + 1, error)
            time.sleep(o.reconnect_wait)
        if not self.connected:
            reason = " ".join(str(last_error or "no reply").split())
            raise BackendUnavailable(f"cannot connect to a UR controller at {self.host}: {reason}")
        # the clients' receive threads: SCHED_FIFO, else a short slice
        threads_realtime(threads, o.rt_priority) or threads_slice(thread_ids() - threads, o.slice)
        self._configure()
        self._servoing = self._stopping = False

    @_client_call("connect")
    def _configure(self) -> None:
        if self.options.frequency is None:
            self.period = self._detect_period()
            self._set_latency()
        if self.options.watchdog_hz is not None:
            self._control.setWatchdog(float(self.options.watchdog_hz))

    def _detect_period(self) -> float:
        """The controller period [s]: ``getStepTime``, else from the PolyScope major version
        (5 and later e-Series 0.002 s, earlier CB3 0.008 s)."""
        try:
            step = float(self._control.getStepTime())
            if step > 0:
                return step
        except RuntimeError as error:
            log.info("getStepTime failed: %s", error)
        import dashboard_client

        dash = bounded_client(
            self.watchdog, self.options, f"DashboardClient on {self.host}",
            dashboard_client.DashboardClient, self.host,
        )  # fmt: skip
        try:
            dash.connect()
            version = str(dash.polyscopeVersion())
            dash.disconnect()
        except RuntimeError as error:
            log.warning("no PolyScope version from %s (%s): assuming e-Series", self.host, error)
            return E_SERIES_PERIOD
        match = re.search(r"(\d+)\.\d+\.\d+", version)
        if match is None:
            return E_SERIES_PERIOD
        return E_SERIES_PERIOD if int(match.group(1)) >= 5 else CB3_PERIOD

    def close(self) -> None:
        if (self._control is not None or self._receive is not None) and not self._answers():
            log.info("%s does not answer: leaving the client without a disconnect", self.host)
            _ABANDONED.extend(c for c in (self._receive, self._control) if c is not None)
            self._receive = self._control = None
            self._servoing = False
            return
        for name in ("_receive", "_control"):
            client = getattr(self, name)
            if client is None:
                continue
            try:
                if name == "_control" and self._servoing and client.isConnected():
                    client.servoStop(self.options.servo_stop_deceleration)
                if name == "_control" and client.isConnected():
                    client.stopScript()
                client.disconnect()
            except RuntimeError as error:
                log.warning("closing %s: %s", name, error)
            setattr(self, name, None)
        self._servoing = False

    def _answers(self, timeout: float = 1.0) -> bool:
        try:
            probe(self.host, min(timeout, self.options.connect_timeout))
        except BackendUnavailable:
            return False
        return True

    def _need(self):
        if self._control is None or self._receive is None:
            raise NotConnected("URBackend: call connect() first")
        return self._control, self._receive

    # ---- state --------------------------------------------------------------------------

    @_client_call("reading the arm state")
    def read_state(self) -> ArmState:
        _, receive = self._need()
        if not self.connected:
            return disconnected_state(self._last)
        stopping = self._stopping
        idle = MODE_SERVO if self._servoing else MODE_IDLE
        state = state_from_receive(receive, stopping, idle, self.options.gripper_output)
        if self._last is None or state.time != self._last.time:
            self._fresh_at = time.monotonic()
        self._last = state
        return state

    # ---- cycle --------------------------------------------------------------------------

    def init_period(self) -> float:
        self._need()
        self._sent = False
        return time.perf_counter()

    @_client_call("kickWatchdog")
    def wait_period(self, t_start: float) -> None:
        """Kick the arm's watchdog when no target went out this cycle, then sleep to the
        next cycle (:func:`arm.controller.pacing.sleep_until`; not the client's
        ``waitPeriod``, which busy-waits most of the period)."""
        control, _ = self._need()
        if self.options.watchdog_hz is not None and not self._sent and self.connected:
            control.kickWatchdog()
        sleep_until(t_start + self.period)

    # ---- commands -----------------------------------------------------------------------

    @_client_call("servoJ")
    def servo(
        self, q: np.ndarray, qd: np.ndarray | None = None, qdd: np.ndarray | None = None
    ) -> None:
        control, _ = self._need()
        o = self.options
        servo_j = control.servoJ
        if not self._servoing:
            self._ensure_running()
            raw = getattr(control, "wrapped", None)
            if raw is not None:  # the first target waits for the script to be ready for it
                servo_j = functools.partial(
                    bounded_call, self.watchdog,
                    f"RTDEControlInterface on {self.host}: servoJ (entering servo mode)",
                    max(SYNC_S, o.call_timeout), raw.servoJ,
                )  # fmt: skip
        ok = servo_j([float(v) for v in q], 0.0, 0.0, self.period, o.lookahead, o.gain)
        self._sent = True
        if not ok:
            raise BackendUnavailable(
                f"servoJ refused by {self.host}: the control script is not running "
                "(the arm's watchdog or a stop ended it)"
            )
        self._servoing = True
        self._stopping = False

    @_client_call("entering servo mode")
    def prepare_stream(self, q: np.ndarray) -> None:
        """Before a stream: the control script running (re-uploaded when the arm's watchdog
        ended it between executions) and servo mode entered at ``q`` [rad] (the measured
        position), so that the stream's first cycle does not pay for either (263-336 ms on the
        loopback simulator under load, a tracking error at once)."""
        self.servo(np.asarray(q, dtype=float))

    @_client_call("servoStop")
    def finish(self) -> None:
        """Leave servo mode (``servoStop``) after a completed stream."""
        control, receive = self._need()
        fault_bits = SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        if (
            self._servoing
            and self.connected
            and control.isProgramRunning()
            and not int(receive.getSafetyStatusBits()) & fault_bits
        ):
            if not self._streaming_now(receive):
                self._servoing = False
                raise BackendUnavailable(f"no state from {self.host}: servoStop not sent")
            control.servoStop(self.options.servo_stop_deceleration)
        self._servoing = False

    def _streaming_now(self, receive, wait: float = 0.02) -> bool:
        """True when a new state sample arrives within ``wait`` [s] (the controller answers
        now): the client's synchronous commands have no timeout, so they are only sent then."""
        stamp = float(receive.getTimestamp())
        deadline = time.monotonic() + wait
        while True:
            now = float(receive.getTimestamp())
            if now != stamp:
                self._fresh_at = time.monotonic()
                return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.0005)

    @_client_call("stopJ")
    def stop(self, deceleration: float) -> None:
        if not (math.isfinite(deceleration) and deceleration > 0):
            raise InvalidInput("deceleration", deceleration, "a positive deceleration [rad/s^2]")
        control, receive = self._need()
        if not self.connected:
            raise BackendUnavailable(f"stop not sent: the connection to {self.host} is lost")
        if not self._streaming_now(receive):
            # stopJ waits for the control script's answer without a timeout: on a controller
            # that went silent, ask the dashboard (our own socket, with a timeout) instead
            silent = time.monotonic() - self._fresh_at
            sent = dashboard_stop(self.host, timeout=0.5)
            self._servoing = False
            raise BackendUnavailable(
                f"no state from {self.host} for {silent * 1e3:.0f} ms: stopJ not sent; "
                + ("dashboard stop sent" if sent else "the dashboard does not answer either")
            )
        fault_bits = SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        if int(receive.getSafetyStatusBits()) & fault_bits or not control.isProgramRunning():
            # the arm stopped itself (its script is paused or ended): a synchronous command
            # would wait for an answer that never comes
            self._servoing = False
            return
        self._stopping = True
        self._servoing = False
        # asynchronous: returns at once, the arm decelerates; the executor watches it stop
        control.stopJ(float(deceleration), True)

    @_client_call("moveJ")
    def move_path(self, path: np.ndarray, *, speed: float, acceleration: float) -> None:
        control, receive = self._need()
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 6:
            raise InvalidInput("path", f"shape {path.shape}", "shape (K, 6)")
        if not self._streaming_now(receive):
            raise BackendUnavailable(f"no state from {self.host}: moveJ not sent")
        if self._servoing:
            control.servoStop(self.options.servo_stop_deceleration)
            self._servoing = False
        self._ensure_running()
        rows = [[*map(float, q), float(speed), float(acceleration), 0.0] for q in path]
        # asynchronous, then watched here: a blocking moveJ would wait up to 300 s for a
        # controller that froze
        if not control.moveJ(rows, True):
            raise BackendUnavailable(f"moveJ path refused by {self.host}")
        self._watch_async("moveJ path")

    def _watch_async(self, what: str, stale_timeout: float = 0.5) -> None:
        """Wait for the running asynchronous operation to end; raise BackendUnavailable when
        the state stream stops for ``stale_timeout`` [s] or the arm reports a stop."""
        control, receive = self._need()
        fault_bits = SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        last, seen = None, time.monotonic()
        time.sleep(2 * self.period)  # the first progress report
        while True:
            stamp = float(receive.getTimestamp()) if self.connected else None
            now = time.monotonic()
            if stamp is not None and stamp != last:
                last, seen = stamp, now
            elif now - seen > stale_timeout:
                raise BackendUnavailable(
                    f"{what} on {self.host}: no arm state for {stale_timeout:g} s"
                )
            if int(receive.getSafetyStatusBits()) & fault_bits:
                raise BackendUnavailable(f"{what} on {self.host}: the arm reports a stop")
            if control.getAsyncOperationProgress() < 0:
                return
            if self.options.watchdog_hz is not None:
                control.kickWatchdog()
            time.sleep(0.01)

    @_client_call("the gripper output")
    def set_gripper(self, closed: bool, *, duration: float) -> None:
        """Set the gripper output through a short-lived ``RTDEIOInterface``, then wait.

        A fresh I/O client per action: a long-lived one would outlive a reconnect on a dead
        socket (and the client aborts the process when such a one is closed).
        """
        self._need()
        import rtde_io

        start = time.monotonic()
        probe(self.host, self.options.connect_timeout)  # the client would hang on a frozen one
        io = bounded_client(
            self.watchdog, self.options, f"RTDEIOInterface on {self.host}",
            rtde_io.RTDEIOInterface, self.host,
        )  # fmt: skip
        try:
            if not io.setStandardDigitalOut(self.options.gripper_output, bool(closed)):
                raise BackendUnavailable(f"digital output refused by {self.host}")
        finally:
            io.disconnect()
        kick = self.options.watchdog_hz is not None and self._control.isProgramRunning()
        while (left := duration - (time.monotonic() - start)) > 0:
            if kick:
                self._control.kickWatchdog()
            time.sleep(min(left, 0.02))

    def _ensure_running(self) -> None:
        """Re-upload the control script when it stopped (the watchdog ends it when idle)."""
        control, receive = self._need()
        if control.isProgramRunning():
            return
        if int(receive.getSafetyStatusBits()) & (
            SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        ):
            return  # the arm reports a stop: resume() first
        log.info("control script not running on %s: re-uploading it", self.host)
        self._reupload()

    def _reupload(self, timeout: float = 5.0) -> None:
        """Upload the control script again and wait until it plays (then the watchdog)."""
        control, _ = self._need()
        probe(self.host, self.options.connect_timeout)  # the client would hang on a frozen one
        control.reuploadScript()
        deadline = time.monotonic() + timeout
        while not control.isProgramRunning():
            if time.monotonic() > deadline:
                raise BackendUnavailable(f"control script does not start on {self.host}")
            time.sleep(0.01)
        if self.options.watchdog_hz is not None:
            control.setWatchdog(float(self.options.watchdog_hz))

    @_client_call("clearing faults")
    def clear_faults(self) -> None:
        """Unlock a protective stop on the dashboard and restart the control script."""
        import dashboard_client

        dash = bounded_client(
            self.watchdog, self.options, f"DashboardClient on {self.host}",
            dashboard_client.DashboardClient, self.host,
        )  # fmt: skip
        try:
            dash.connect()
            dash.closeSafetyPopup()
            dash.unlockProtectiveStop()
        except RuntimeError as error:
            log.warning("dashboard at %s: %s", self.host, error)
        finally:
            try:
                dash.disconnect()
            except RuntimeError:
                pass
        control, receive = self._need()
        fault_bits = SAFETY_BIT_PROTECTIVE_STOP | SAFETY_BIT_EMERGENCY_STOP
        deadline = time.monotonic() + 1.0  # the state stream shows the unlock a cycle later
        while int(receive.getSafetyStatusBits()) & fault_bits and time.monotonic() < deadline:
            time.sleep(self.period)
        if not int(receive.getSafetyStatusBits()) & fault_bits:
            self._reupload()
        self._servoing = self._stopping = False

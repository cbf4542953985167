"""The simulator's servers in this process: dashboard, RTDE and script ports around one
simulated controller, each on threads of their own, started and stopped as a unit.

The ur_rtde Python bindings hold the GIL while they block (construction, moveJ, ...), so a
client in the same Python process would starve these threads: tests use
:class:`arm.controller.ursim.URSimulator`, which runs a :class:`SimServer` in a child process.
``harvest-arm sim-ur`` runs one directly. The ports are the ones the ur_rtde client has fixed
(29999, 30004, 30003), so parallel simulators need distinct loopback addresses; any host
outside 127.0.0.0/8 is refused.
"""

from __future__ import annotations

import logging
import os
import selectors
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from arm.controller.time_slice import DEFAULT_SLICE, set_slice
from arm.controller.ursim import dashboard
from arm.controller.ursim.controller import SimController
from arm.controller.ursim.rtde_session import RtdeSession
from arm.controller.ursim.script_text import Program, ProgramSplitter
from arm.errors import HarvestArmError, InvalidInput
from arm.loopback import check_loopback

log = logging.getLogger(__name__)

DASHBOARD_PORT = 29999
RTDE_PORT = 30004
SCRIPT_PORT = 30003


class SimulatorError(HarvestArmError):
    """The simulator could not start (a port in use on that address, ...)."""


#: SCHED_FIFO priority of the simulator's threads by default (see SimOptions)
SIM_RT_PRIORITY_DEFAULT = 20


@dataclass(frozen=True)
class SimOptions:
    """Options of :class:`URSimulator`.

    Attributes:
        version: PolyScope / controller version "major.minor.bugfix.build"; major 5 is an
            e-Series (500 Hz), major 3 a CB3 (125 Hz).
        arm: arm model name or path for joint limits and TCP poses.
        q0: initial joint positions [rad], shape (6,), or None for the UR5e home pose.
        robot_model: what the dashboard answers to ``get robot model``.
        protective_deceleration: joint deceleration after a protective stop [rad/s^2].
        realtime_priority: when > 0, every thread of the simulator (control cycle, RTDE
            streams and readers, script and dashboard ports) asks for SCHED_FIFO at this
            priority; where that needs a privilege this process lacks, one warning and normal
            scheduling. On by default (:data:`SIM_RT_PRIORITY_DEFAULT`): the simulator plays
            the arm's controller, a real-time computer of its own, so its cycle must not wait
            for the PC's load; then a late or stale cycle the executor sees is the PC's own. 0 turns
            it off. The threads sleep most of each 2 ms cycle, so they take little from
            others.
        freeze_on_output: a fault injection for tests: the simulator's process stops itself
            (SIGSTOP) the moment an RTDE client sets a standard digital output, before it
            answers: a controller that freezes while a client waits for its reply.
    """

    version: str = "5.11.0.0"
    arm: str = "ur5e"
    q0: tuple[float, ...] | None = None
    robot_model: str = "UR5"
    protective_deceleration: float = 10.0
    realtime_priority: int = SIM_RT_PRIORITY_DEFAULT
    freeze_on_output: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.realtime_priority, bool) or self.realtime_priority not in range(100):
            raise InvalidInput(
                "realtime_priority", self.realtime_priority, "1..99, or 0 for normal scheduling"
            )


_refusal_told = threading.Event()


def use_realtime_priority(priority: int) -> bool:
    """Ask SCHED_FIFO at ``priority`` for the calling thread; False if refused (the first
    refusal in the process is logged as a warning, later ones at debug) or ``priority`` is 0.
    Where the thread stays at normal priority it asks for a short EEVDF slice instead
    (:mod:`arm.controller.time_slice`; silently kept at the default where the kernel
    refuses): a thread that sleeps most of its cycle then runs on waking beside a busy
    process."""
    if priority <= 0:
        set_slice(DEFAULT_SLICE)
        return False
    try:
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError) as error:
        level = logging.DEBUG if _refusal_told.is_set() else logging.WARNING
        _refusal_told.set()
        log.log(level, "ursim: SCHED_FIFO %d refused (%s): normal scheduling", priority, error)
        set_slice(DEFAULT_SLICE)
        return False
    return True


MAX_CONNECTIONS = 32  # open connections over the three ports; more are closed at once
MAX_DASHBOARD_LINE = 4096  # [bytes] a longer dashboard request is answered as not understood


def parse_version(text: str) -> tuple[int, int, int, int]:
    """``"5.11.0.0"`` -> (5, 11, 0, 0); raises InvalidInput otherwise."""
    parts = text.split(".")
    try:
        numbers = tuple(int(p) for p in parts)
    except ValueError:
        numbers = ()
    if len(numbers) != 4 or min(numbers) < 0 or numbers[0] not in (3, 5):
        raise InvalidInput("version", text, "major.minor.bugfix.build with major 3 (CB3) or 5")
    return numbers  # type: ignore[return-value]


class SimServer:
    """A simulated UR controller on one loopback address, served by threads of this process.

    Args:
        host: loopback address to serve on (127.x.y.z).
        options: :class:`SimOptions`.
    """

    def __init__(self, host: str = "127.0.0.1", options: SimOptions | None = None):
        self.host = check_loopback(host)
        self.options = options or SimOptions()
        self.version = parse_version(self.options.version)
        self.frequency = 500.0 if self.version[0] >= 5 else 125.0
        self.ctrl = SimController(
            arm_name=self.options.arm,
            frequency=self.frequency,
            q0=None if self.options.q0 is None else np.asarray(self.options.q0, dtype=float),
            protective_deceleration=self.options.protective_deceleration,
        )
        self.ctrl.freeze_on_output = bool(self.options.freeze_on_output)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listeners: list[socket.socket] = []
        self._connections: set[socket.socket] = set()
        self._sessions: list[RtdeSession] = []
        self._lock = threading.Lock()
        self._stats = {"malformed": 0}  # malformed RTDE messages over all connections
        self._input_owners: dict[str, RtdeSession] = {}  # input field -> the session writing it
        self._selector: selectors.BaseSelector | None = None
        self.late_ticks = 0
        self.refused_connections = 0
        self.started = False

    # -- public API ----------------------------------------------------------------------
    def start(self) -> SimServer:
        """Bind the three ports and start the control and network threads."""
        if self.started:
            return self
        self._stop.clear()
        self._selector = selectors.DefaultSelector()
        try:
            for port, handler in (
                (DASHBOARD_PORT, self._serve_dashboard),
                (RTDE_PORT, self._serve_rtde),
                (SCRIPT_PORT, self._serve_script),
            ):
                listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                listener.bind((self.host, port))
                listener.listen(8)
                listener.setblocking(False)
                self._listeners.append(listener)
                self._selector.register(listener, selectors.EVENT_READ, handler)
        except OSError as error:
            self._close_listeners()
            raise SimulatorError(f"cannot serve on {self.host}: {error}") from None
        # the controller's cycle first, then the RTDE streams and readers, then the rest
        # (parsing a 5 s trajectory program takes ~60 ms of Python: it must not hold them up)
        self._spawn(self._control_loop, "ursim-control", above=2)
        self._spawn(self._accept_loop, "ursim-accept")
        self.started = True
        log.info("ursim: serving on %s (version %s)", self.host, self.options.version)
        return self

    def stop(self) -> None:
        """Close every socket and join every thread the simulator started."""
        if not self.started:
            return
        self._stop.set()
        with self._lock:
            sessions = list(self._sessions)
            connections = list(self._connections)
        for session in sessions:
            session.close()
        for conn in connections:
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            conn.close()
        for thread in list(self._threads):
            thread.join(timeout=3.0)
        self._close_listeners()
        self._threads = []
        self._sessions = []
        self._connections = set()
        self.started = False

    def __enter__(self) -> SimServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def actual_q(self) -> np.ndarray:
        """Current joint positions [rad], shape (6,)."""
        with self.ctrl.lock:
            return self.ctrl.arm.q.copy()

    @property
    def actual_qd(self) -> np.ndarray:
        """Current joint velocities [rad/s], shape (6,)."""
        with self.ctrl.lock:
            return self.ctrl.arm.qd.copy()

    @property
    def runtime_state(self) -> int:
        """RTDE runtime_state (1 stopped, 2 playing, 4 paused)."""
        with self.ctrl.lock:
            return self.ctrl.runtime_state

    @property
    def programs(self) -> list[Program]:
        """Every program received on the script port, in order."""
        with self.ctrl.lock:
            return list(self.ctrl.programs_received)

    @property
    def status(self) -> dict:
        """Safety mode and bits, robot mode, registers 0-2, digital outputs, watchdog count."""
        c = self.ctrl
        with c.lock:
            return {
                "safety_mode": c.safety_mode,
                "safety_status_bits": c.safety_status_bits,
                "robot_mode": c.robot_mode,
                "runtime_state": c.runtime_state,
                "output_int_register_0": int(c.out_int[0]),
                "output_int_register_2": int(c.out_int[2]),
                "input_int_register_0": int(c.in_int[0]),
                "digital_out": c.digital_out,
                "watchdog_fired": c.watchdog_fired,
                "arm_mode": c.arm.mode,
            }

    def set_q(self, q: np.ndarray) -> None:
        """Place the arm at q [rad] at rest (test set-up)."""
        with self.ctrl.lock:
            self.ctrl.arm.q = np.asarray(q, dtype=float).copy()
            self.ctrl.arm.qd[:] = 0.0
            self.ctrl.arm.mode = "idle"
            self.ctrl._refresh_tcp()

    def trigger_protective_stop(self, delay: float = 0.0) -> None:
        """Raise a protective stop (safety_status_bits bit 2, safety_mode 3), now or after
        ``delay`` [s] of controller time."""
        with self.ctrl.lock:
            if delay > 0:
                self.ctrl.schedule_fault("protective_stop", delay)
            else:
                self.ctrl.trigger_protective_stop()

    def trigger_emergency_stop(self, delay: float = 0.0) -> None:
        """Raise a robot emergency stop (safety_status_bits bits 6 and 7, safety_mode 7), now
        or after ``delay`` [s] of controller time."""
        with self.ctrl.lock:
            if delay > 0:
                self.ctrl.schedule_fault("emergency_stop", delay)
            else:
                self.ctrl.trigger_emergency_stop()

    def clear_faults(self) -> None:
        """Back to normal safety mode; a paused program stays paused until ``play``."""
        with self.ctrl.lock:
            self.ctrl.clear_faults()

    def stream_intervals(self) -> np.ndarray:
        """Intervals [s] between consecutive RTDE data packages sent, over all connections."""
        with self._lock:
            sessions = list(self._sessions)
        gaps = [np.diff(np.array(s.send_times)) for s in sessions if len(s.send_times) > 1]
        return np.concatenate(gaps) if gaps else np.zeros(0)

    def stream_lateness(self) -> list[tuple[float, int, float]]:
        """Per RTDE connection that streamed: (frequency [Hz], packages sent more than 1.5
        periods after the one before, longest gap [s])."""
        with self._lock:
            sessions = list(self._sessions)
        out = []
        for s in sessions:
            if len(s.send_times) > 1 and s.frequency > 0:
                gaps = np.diff(np.array(s.send_times))
                out.append((s.frequency, int(np.sum(gaps > 1.5 / s.frequency)), float(gaps.max())))
        return out

    def stream_frequencies(self) -> list[float]:
        """Output frequency [Hz] each open RTDE connection asked for (0 before its setup)."""
        with self._lock:
            return [s.frequency for s in self._sessions if not s._closed.is_set()]

    def thread_count(self) -> int:
        """Threads the simulator currently runs (0 after :meth:`stop`)."""
        return sum(t.is_alive() for t in self._threads)

    def nudge(self, joint: int, offset: float) -> None:
        """Shift joint ``joint`` by ``offset`` [rad] at once (test: a tracking fault)."""
        with self.ctrl.lock:
            self.ctrl.arm.q[joint] += offset
            self.ctrl.arm._servo_ref[joint] += offset

    def hold_stream(self, seconds: float) -> None:
        """No RTDE data package is sent for ``seconds`` [s] (test: a lost link)."""
        with self.ctrl.lock:
            self.ctrl.stream_held_until = time.monotonic() + seconds

    def health(self) -> dict:
        """Threads, open connections, refused connections, malformed RTDE messages and the
        resident memory of this process [bytes]."""
        rss = 0
        try:
            with open("/proc/self/statm") as handle:
                rss = int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            pass
        with self._lock:
            open_connections = len(self._connections)
        return {
            "threads": threading.active_count(),
            "connections": open_connections,
            "refused_connections": self.refused_connections,
            "malformed": self._stats["malformed"],
            "rss_bytes": rss,
        }

    # -- threads -------------------------------------------------------------------------
    def _spawn(self, target, name: str, *args, above: int = 0) -> threading.Thread:
        """Start ``target(*args)`` on a thread of its own, under SCHED_FIFO at the options'
        priority + ``above`` (when that is on)."""
        base = self.options.realtime_priority
        priority = min(base + above, 99) if base else 0

        def run() -> None:
            use_realtime_priority(priority)
            target(*args)

        thread = threading.Thread(target=run, name=name, daemon=True)
        with self._lock:
            self._threads = [t for t in self._threads if t.is_alive()]
            self._threads.append(thread)
        thread.start()
        return thread

    def _close_listeners(self) -> None:
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        for listener in self._listeners:
            listener.close()
        self._listeners = []

    def _control_loop(self) -> None:
        period = self.ctrl.period
        next_time = time.perf_counter()
        while not self._stop.is_set():
            with self.ctrl.lock:
                try:
                    self.ctrl.tick()
                except Exception as error:  # noqa: BLE001 - the control thread must live on
                    log.error("ursim: control cycle failed (%s): protective stop", error)
                    self.ctrl.fail_safe()
            next_time += period
            delay = next_time - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period:
                self.late_ticks += 1
                if delay < -20 * period:  # stalled: do not try to catch up all at once
                    next_time = time.perf_counter()

    def _accept_loop(self) -> None:
        selector = self._selector
        while not self._stop.is_set():
            try:
                events = selector.select(timeout=0.1)
            except (OSError, ValueError):
                break
            for key, _ in events:
                try:
                    conn, _ = key.fileobj.accept()
                except OSError:
                    continue
                conn.setblocking(True)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                with self._lock:
                    if self._stop.is_set() or len(self._connections) >= MAX_CONNECTIONS:
                        if not self._stop.is_set():
                            self.refused_connections += 1
                            log.warning(
                                "ursim: %d connections open: one more refused", MAX_CONNECTIONS
                            )
                        conn.close()
                        continue
                    self._connections.add(conn)
                rtde = key.data == self._serve_rtde
                self._spawn(self._run_connection, "ursim-conn", key.data, conn, above=int(rtde))

    def _run_connection(self, handler, conn: socket.socket) -> None:
        try:
            conn.settimeout(None)
            handler(conn)
        except OSError:
            pass
        except Exception as error:  # noqa: BLE001 - a bad client must not take the simulator down
            log.warning("ursim: connection closed after an error: %s", error)
        finally:
            with self._lock:
                self._connections.discard(conn)
            try:
                conn.close()
            except OSError:
                pass

    def _serve_dashboard(self, conn: socket.socket) -> None:
        conn.sendall((dashboard.WELCOME + "\n").encode())
        pending = bytearray()
        scanned, skipping = 0, False
        while not self._stop.is_set():
            data = conn.recv(4096)
            if not data:
                return
            pending += data
            while True:
                end = pending.find(b"\n", scanned)
                if end < 0:
                    scanned = len(pending)
                    if scanned > MAX_DASHBOARD_LINE:  # answer once, drop up to the newline
                        if not skipping:
                            conn.sendall(b"could not understand: request too long\n")
                        pending.clear()
                        scanned, skipping = 0, True
                    break
                raw = bytes(pending[:end])
                del pending[: end + 1]
                scanned = 0
                if skipping or len(raw) > MAX_DASHBOARD_LINE:
                    if not skipping:
                        conn.sendall(b"could not understand: request too long\n")
                    skipping = False
                    continue
                line = raw.decode("utf-8", errors="replace").rstrip("\r")
                with self.ctrl.lock:
                    reply, close = dashboard.answer(
                        self.ctrl, line, self.options.version, self.options.robot_model
                    )
                conn.sendall((reply + "\n").encode())
                if close:
                    return

    def _serve_script(self, conn: socket.socket) -> None:
        splitter = ProgramSplitter()
        while not self._stop.is_set():
            data = conn.recv(65536)
            if not data:
                return
            for item in splitter.feed(data):
                if isinstance(item, Program):
                    log.info(
                        "ursim: program %r received (%d chars, %d path waypoints)",
                        item.name,
                        len(item.text),
                        len(item.path),
                    )
                    with self.ctrl.lock:
                        self.ctrl.start_program(item)
                else:
                    log.info("ursim: script line ignored: %s", item)

    def _serve_rtde(self, conn: socket.socket) -> None:
        session = RtdeSession(
            conn,
            self.ctrl,
            self.version,
            self.frequency,
            realtime_priority=min(self.options.realtime_priority + 1, 99)
            if self.options.realtime_priority
            else 0,
            owners=self._input_owners,
            owners_lock=self._lock,
            stats=self._stats,
        )
        with self._lock:
            self._sessions = [s for s in self._sessions if not s._closed.is_set()]
            self._sessions.append(session)
        session.serve()

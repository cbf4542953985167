"""The loopback UR controller simulator as tests and tools use it: a :class:`SimServer` in a
child process, driven from here.

    with URSimulator(host="127.0.0.5") as sim:
        rtde_r = rtde_receive.RTDEReceiveInterface("127.0.0.5")
        ...
        sim.trigger_protective_stop()
        print(sim.actual_q)

A child process is needed because the ur_rtde Python bindings keep the GIL while they block
(connecting, moveJ, ...): server threads in the client's own process would stall. Children come
from a ``forkserver`` that has the simulator preloaded, so each start costs little after the
first. Every call below is a round trip to the child over a pipe.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import sys
import threading
from multiprocessing.connection import Connection

import numpy as np

from arm.controller.ursim.script_text import Program
from arm.controller.ursim.server import (
    SimOptions,
    SimServer,
    SimulatorError,
    check_loopback,
    parse_version,
)

_GETTABLE = frozenset(
    {"actual_q", "actual_qd", "runtime_state", "programs", "late_ticks", "frequency", "status"}
)
_CALLABLE = frozenset(
    {
        "set_q",
        "stream_frequencies",
        "trigger_protective_stop",
        "trigger_emergency_stop",
        "clear_faults",
        "stream_intervals",
        "stream_lateness",
        "thread_count",
        "nudge",
        "hold_stream",
        "health",
    }
)
_context_lock = threading.Lock()
_context: mp.context.BaseContext | None = None


def _mp_context() -> mp.context.BaseContext:
    global _context
    with _context_lock:
        if _context is None:
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["arm.controller.ursim.server"])
            _context = ctx
        return _context


def _child_main(host: str, options: SimOptions, conn: Connection) -> None:
    """Child process: run a SimServer and answer requests until told to stop."""
    level = os.environ.get("URSIM_LOG")  # e.g. URSIM_LOG=INFO: the child logs to stderr
    if level:
        logging.basicConfig(
            level=getattr(logging, level.upper(), logging.INFO),
            format="%(relativeCreated)d ursim-child %(message)s",
        )
    sys.setswitchinterval(2e-4)  # hand the GIL over fast: streaming threads wake every 2 ms
    if hasattr(os, "sched_setscheduler"):  # not the policy of whoever started the forkserver:
        try:  # the server's threads take their own (SimOptions.realtime_priority)
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    server = SimServer(host, options)
    try:
        server.start()
    except Exception as error:  # noqa: BLE001 - reported to the parent
        conn.send(("error", str(error)))
        return
    conn.send(("ready", None))
    try:
        while True:
            try:
                kind, name, args = conn.recv()
            except (EOFError, OSError):
                break
            if kind == "stop":
                break
            try:
                if kind == "get" and name in _GETTABLE:
                    value = getattr(server, name)
                elif kind == "call" and name in _CALLABLE:
                    value = getattr(server, name)(*args)
                else:
                    raise AttributeError(name)
                conn.send(("ok", value))
            except Exception as error:  # noqa: BLE001 - reported to the parent
                conn.send(("error", f"{type(error).__name__}: {error}"))
    finally:
        server.stop()
        try:
            conn.send(("stopped", None))
        except OSError:
            pass


class URSimulator:
    """A simulated UR controller on one loopback address, in a child process.

    Args:
        host: loopback address (127.x.y.z); anything else raises InvalidInput.
        options: :class:`SimOptions` (version, arm, initial q).
        start_timeout: seconds to wait for the child to serve.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        options: SimOptions | None = None,
        start_timeout: float = 30.0,
    ):
        self.host = check_loopback(host)
        self.options = options or SimOptions()
        parse_version(self.options.version)
        self.start_timeout = start_timeout
        self._process = None
        self._conn: Connection | None = None
        self._lock = threading.Lock()

    def start(self) -> URSimulator:
        """Start the child and wait until its ports accept connections."""
        if self._process is not None:
            return self
        ctx = _mp_context()
        parent, child = ctx.Pipe()
        process = ctx.Process(
            target=_child_main,
            args=(self.host, self.options, child),
            name=f"ursim-{self.host}",
            daemon=True,
        )
        process.start()
        child.close()
        if not parent.poll(self.start_timeout):
            process.kill()
            process.join(5)
            raise SimulatorError(
                f"simulator on {self.host} did not start in {self.start_timeout:.0f} s"
            )
        try:
            status, message = parent.recv()
        except (EOFError, OSError):
            status, message = "error", f"simulator on {self.host} exited while starting"
        if status != "ready":
            process.join(5)
            raise SimulatorError(message)
        self._process, self._conn = process, parent
        return self

    def stop(self) -> None:
        """Stop the child: every socket closed, every thread joined, the process ended."""
        if self._process is None:
            return
        with self._lock:
            try:
                self._conn.send(("stop", None, ()))
                if self._conn.poll(10):
                    self._conn.recv()
            except (OSError, EOFError):
                pass
            self._conn.close()
        self._process.join(10)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(5)
        self._process, self._conn = None, None

    def __enter__(self) -> URSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def pid(self) -> int | None:
        """Process id of the child (None when not started): for kill and freeze tests."""
        return None if self._process is None else self._process.pid

    @property
    def running(self) -> bool:
        """True while the child process serves."""
        return self._process is not None and self._process.is_alive()

    def _request(self, kind: str, name: str, *args):
        if self._conn is None:
            raise SimulatorError("simulator is not running")
        with self._lock:
            self._conn.send((kind, name, args))
            if not self._conn.poll(10):
                raise SimulatorError(f"simulator on {self.host} did not answer {name}")
            status, value = self._conn.recv()
        if status != "ok":
            raise SimulatorError(value)
        return value

    # -- state -----------------------------------------------------------------------------
    @property
    def actual_q(self) -> np.ndarray:
        """Joint positions of the simulated arm [rad], shape (6,)."""
        return self._request("get", "actual_q")

    @property
    def actual_qd(self) -> np.ndarray:
        """Joint velocities of the simulated arm [rad/s], shape (6,)."""
        return self._request("get", "actual_qd")

    @property
    def runtime_state(self) -> int:
        """RTDE runtime_state: 1 stopped, 2 playing, 4 paused."""
        return self._request("get", "runtime_state")

    @property
    def status(self) -> dict:
        """Safety mode and bits, robot mode, registers 0-2, digital outputs, watchdog count."""
        return self._request("get", "status")

    @property
    def programs(self) -> list[Program]:
        """Every program received on the script port, in order."""
        return self._request("get", "programs")

    @property
    def late_ticks(self) -> int:
        """Controller cycles that started more than one period late."""
        return self._request("get", "late_ticks")

    # -- actions ---------------------------------------------------------------------------
    def set_q(self, q) -> None:
        """Place the arm at rest at q [rad], shape (6,)."""
        self._request("call", "set_q", np.asarray(q, dtype=float))

    def trigger_protective_stop(self, delay: float = 0.0) -> None:
        """Raise a protective stop: safety_status_bits bit 2, safety_mode 3, program paused.

        Args:
            delay: raise it this long [s] from now (for a test blocked in a client call).
        """
        self._request("call", "trigger_protective_stop", delay)

    def trigger_emergency_stop(self, delay: float = 0.0) -> None:
        """Raise a robot emergency stop: bits 6 and 7, safety_mode 7, program stopped.

        Args:
            delay: raise it this long [s] from now.
        """
        self._request("call", "trigger_emergency_stop", delay)

    def clear_faults(self) -> None:
        """Back to normal safety mode (the program stays paused/stopped)."""
        self._request("call", "clear_faults")

    def stream_intervals(self) -> np.ndarray:
        """Intervals [s] between consecutive RTDE data packages sent (all connections)."""
        return self._request("call", "stream_intervals")

    def stream_lateness(self) -> list[tuple[float, int, float]]:
        """Per RTDE connection that streamed: (frequency [Hz], packages sent more than 1.5
        periods after the one before, longest gap [s])."""
        return self._request("call", "stream_lateness")

    def stream_frequencies(self) -> list[float]:
        """Output frequency [Hz] each open RTDE connection asked for."""
        return self._request("call", "stream_frequencies")

    def thread_count(self) -> int:
        """Threads the simulator runs inside its process."""
        return self._request("call", "thread_count")

    def nudge(self, joint: int, offset: float) -> None:
        """Shift joint ``joint`` (0-based) by ``offset`` [rad] at once (a tracking fault)."""
        self._request("call", "nudge", int(joint), float(offset))

    def hold_stream(self, seconds: float) -> None:
        """Send no RTDE data for ``seconds`` [s] while the arm runs on (a lost link)."""
        self._request("call", "hold_stream", float(seconds))

    def health(self) -> dict:
        """Threads, open connections, refused connections, malformed messages, RSS [bytes]."""
        return self._request("call", "health")

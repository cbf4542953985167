"""One RTDE client connection (port 30004): setup replies, input packages, the output stream.

Input recipes are numbered 1, 2, 3, ... in the order the client sets them up on this
connection and decoded by the fields it announced. An input field belongs to the first
connection that sets it up until that connection closes: another connection asking for it is
answered ``IN_USE`` (recipe id 0), as a UR controller does, so a second control client is
refused. A malformed message is answered with a failure or dropped; it never ends the
connection's thread. The output recipe (the last one set up) is
streamed at its requested frequency by a thread of its own, on an absolute schedule so the
rate does not drift; send times are recorded for jitter statistics.
"""

from __future__ import annotations

import itertools
import logging
import math
import socket
import struct
import threading
import time
from collections import deque

from arm.controller.ursim import wire
from arm.controller.ursim.controller import SimController
from arm.controller.ursim.variables import (
    INPUT_TYPES,
    OUTPUT_TYPES,
    group_values,
    recipe_struct,
)

log = logging.getLogger(__name__)


class RtdeSession:
    """Serves one accepted RTDE connection until it closes or :meth:`close` is called.

    Args:
        sock: the accepted socket.
        ctrl: the shared simulated controller.
        version: controller version (major, minor, bugfix, build).
        max_frequency: highest output frequency [Hz] (the controller rate).
        record: how many recent send times to keep for jitter statistics.
        realtime_priority: SCHED_FIFO priority of the streaming thread (0: normal).
    """

    def __init__(
        self,
        sock: socket.socket,
        ctrl: SimController,
        version: tuple[int, int, int, int],
        max_frequency: float,
        record: int = 20000,
        realtime_priority: int = 0,
        owners: dict | None = None,
        owners_lock: threading.Lock | None = None,
        stats: dict | None = None,
    ):
        self._owners = {} if owners is None else owners
        self.stats = stats if stats is not None else {"malformed": 0}
        self._owners_lock = owners_lock or threading.Lock()

        self.realtime_priority = realtime_priority
        self.sock = sock
        self.ctrl = ctrl
        self.version = version
        self.max_frequency = max_frequency
        self.send_times: deque[float] = deque(maxlen=record)
        self.frequency = 0.0
        self._send_lock = threading.Lock()
        self._inputs: dict[int, tuple[list[str], list[str], struct.Struct]] = {}
        self._output: tuple[list[str], struct.Struct, list] | None = None
        self._streaming = threading.Event()
        self._closed = threading.Event()
        self._streamer: threading.Thread | None = None
        self.paused_cleanly = False

    # -- life cycle ------------------------------------------------------------------------
    def serve(self) -> None:
        """The reader loop (run in the connection's thread)."""
        try:
            while not self._closed.is_set():
                kind, payload = wire.read_message(self.sock)
                self._handle(kind, payload)
        except (wire.ConnectionClosed, OSError):
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Stop streaming and close the socket (idempotent)."""
        self._closed.set()
        self._stop_stream()
        with self._owners_lock:
            for name in [n for n, owner in self._owners.items() if owner is self]:
                del self._owners[name]
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()

    def _send(self, kind: int, payload: bytes = b"") -> None:
        with self._send_lock:
            self.sock.sendall(wire.frame(kind, payload))

    # -- messages --------------------------------------------------------------------------
    def _handle(self, kind: int, payload: bytes) -> None:
        try:
            self._dispatch(kind, payload)
        except (struct.error, ValueError, IndexError, KeyError, TypeError, OverflowError) as e:
            self.stats["malformed"] += 1
            log.debug("ursim: malformed RTDE message %r dropped: %s", kind, e)

    def _dispatch(self, kind: int, payload: bytes) -> None:
        if kind == wire.REQUEST_PROTOCOL_VERSION:
            (requested,) = struct.unpack(">H", payload[:2]) if len(payload) >= 2 else (0,)
            self._send(kind, struct.pack(">B", 1 if requested in (1, 2) else 0))
        elif kind == wire.GET_URCONTROL_VERSION:
            self._send(kind, struct.pack(">IIII", *self.version))
        elif kind == wire.SETUP_OUTPUTS:
            self._setup_outputs(payload)
        elif kind == wire.SETUP_INPUTS:
            self._setup_inputs(payload)
        elif kind == wire.START:
            with self._send_lock:
                self.sock.sendall(wire.frame(kind, b"\x01"))
                self._start_stream()
        elif kind == wire.PAUSE:
            self._stop_stream()
            self._send(kind, b"\x01")
            self.paused_cleanly = True
        elif kind == wire.DATA_PACKAGE:
            self._data(payload)
        elif kind == wire.TEXT_MESSAGE:
            log.info("ursim: client message %r", payload)
        else:
            log.warning("ursim: unknown RTDE message type %r", kind)

    @staticmethod
    def _names(text: bytes) -> list[str]:
        return [n.strip() for n in text.decode("ascii", errors="replace").split(",") if n.strip()]

    def _setup_outputs(self, payload: bytes) -> None:
        if len(payload) < 8:
            self.stats["malformed"] += 1
            self._send(wire.SETUP_OUTPUTS, b"\x00")
            return
        (frequency,) = struct.unpack(">d", payload[:8])
        names = self._names(payload[8:])
        if not math.isfinite(frequency):
            self.stats["malformed"] += 1
            log.warning("ursim: output recipe refused: frequency %r", frequency)
            self._send(wire.SETUP_OUTPUTS, b"\x00" + b",".join(b"NOT_FOUND" for _ in names))
            return
        types = [OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names]
        if "NOT_FOUND" in types or not names:
            log.warning(
                "ursim: output recipe with unknown variables: %s",
                [n for n, t in zip(names, types, strict=True) if t == "NOT_FOUND"],
            )
            self._send(wire.SETUP_OUTPUTS, b"\x00" + ",".join(types).encode())
            return
        if not 0.0 < frequency <= self.max_frequency:
            log.warning(
                "ursim: output frequency %.1f Hz clamped to %.1f Hz", frequency, self.max_frequency
            )
            frequency = min(max(frequency, 1.0), self.max_frequency)
        self.frequency = frequency
        with self.ctrl.lock:
            getters = [self.ctrl.output_getter(n) for n in names]
        self._output = (names, recipe_struct(["UINT8", *types]), getters)
        log.info("ursim: output recipe at %.0f Hz: %s", frequency, ",".join(names))
        self._send(wire.SETUP_OUTPUTS, b"\x01" + ",".join(types).encode())

    def _setup_inputs(self, payload: bytes) -> None:
        names = self._names(payload)
        types = [INPUT_TYPES.get(n, "NOT_FOUND") for n in names]
        if "NOT_FOUND" in types or not names:
            self._send(wire.SETUP_INPUTS, b"\x00" + ",".join(types).encode())
            return
        with self._owners_lock:
            taken = [n for n in names if self._owners.get(n, self) is not self]
            if not taken:
                for n in names:
                    self._owners[n] = self
        if taken:
            log.warning("ursim: input recipe refused, fields in use by another client: %s", taken)
            types = ["IN_USE" if n in taken else t for n, t in zip(names, types, strict=True)]
            self._send(wire.SETUP_INPUTS, b"\x00" + ",".join(types).encode())
            return
        recipe_id = len(self._inputs) + 1
        self._inputs[recipe_id] = (names, types, recipe_struct(types))
        log.debug("ursim: input recipe %d: %s", recipe_id, ",".join(names))
        self._send(wire.SETUP_INPUTS, struct.pack(">B", recipe_id) + ",".join(types).encode())

    def _data(self, payload: bytes) -> None:
        if not payload:
            return
        recipe = self._inputs.get(payload[0])
        if recipe is None:
            log.warning("ursim: data package for unknown input recipe %d", payload[0])
            return
        names, types, fmt = recipe
        body = payload[1:]
        if len(body) != fmt.size:
            log.warning(
                "ursim: input recipe %d: got %d bytes, expected %d", payload[0], len(body), fmt.size
            )
            if len(body) < fmt.size:
                body = body + bytes(fmt.size - len(body))
            body = body[: fmt.size]
        values = group_values(types, fmt.unpack(body))
        with self.ctrl.lock:
            self.ctrl.apply_inputs(names, values)

    # -- streaming -------------------------------------------------------------------------
    def _start_stream(self) -> None:
        if self._output is None or self._streaming.is_set():
            return
        self._streaming.set()
        self._streamer = threading.Thread(
            target=self._stream, name="ursim-rtde-stream", daemon=True
        )
        self._streamer.start()

    def _stop_stream(self) -> None:
        self._streaming.clear()
        streamer = self._streamer
        if streamer is not None and streamer is not threading.current_thread():
            streamer.join(timeout=2.0)
        self._streamer = None

    def _stream(self) -> None:
        from arm.controller.ursim.server import use_realtime_priority

        use_realtime_priority(self.realtime_priority)  # or a short slice
        _, fmt, getters = self._output
        period = 1.0 / self.frequency
        chain = itertools.chain.from_iterable
        lock, ctrl = self._send_lock, self.ctrl
        next_time = time.perf_counter()
        try:
            while self._streaming.is_set():
                with ctrl.lock:
                    values = list(chain(g() for g in getters))
                    held = time.monotonic() < ctrl.stream_held_until
                message = wire.frame(wire.DATA_PACKAGE, fmt.pack(1, *values))
                with lock:
                    if not self._streaming.is_set():
                        break
                    if not held:
                        self.sock.sendall(message)
                now = time.perf_counter()
                self.send_times.append(now)
                next_time += period
                if next_time < now - 5 * period:  # far behind (machine stalled): resync
                    next_time = now + period
                delay = next_time - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
        except OSError:
            self._closed.set()

"""Does a UR controller answer? A check on plain sockets with timeouts, before ur_rtde is used.

The ur_rtde client has no connect timeout of its own, and its bindings hold the GIL while they
block, so a frozen controller (a stopped process, a hung network) would hang the caller. This
probe connects to the dashboard (29999: a welcome line is sent at once) and to RTDE (30004: a
protocol-version request is answered at once), each within ``timeout``, and raises
:class:`BackendUnavailable` naming what did not answer.
"""

from __future__ import annotations

import socket
import struct
import time

from arm.controller.errors import BackendUnavailable

DASHBOARD_PORT = 29999
RTDE_PORT = 30004


def _connect(host: str, port: int, deadline: float) -> socket.socket:
    remaining = max(deadline - time.monotonic(), 1e-3)
    return socket.create_connection((host, port), timeout=remaining)


def _recv_some(sock: socket.socket, deadline: float, want: int) -> bytes:
    data = b""
    while len(data) < want:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        sock.settimeout(remaining)
        chunk = sock.recv(want - len(data))
        if not chunk:
            raise ConnectionError("closed by the controller")
        data += chunk
    return data


def probe(host: str, timeout: float = 2.0) -> None:
    """Raise :class:`BackendUnavailable` unless the dashboard and RTDE ports at ``host``
    answer within ``timeout`` [s] each."""
    what = "dashboard (port 29999)"
    try:
        deadline = time.monotonic() + timeout
        with _connect(host, DASHBOARD_PORT, deadline) as sock:
            _recv_some(sock, deadline, 1)  # the welcome line
        what = "RTDE (port 30004)"
        deadline = time.monotonic() + timeout
        with _connect(host, RTDE_PORT, deadline) as sock:
            sock.sendall(struct.pack(">HBH", 5, ord("V"), 2))
            header = _recv_some(sock, deadline, 3)
            size = struct.unpack(">H", header[:2])[0]
            if size > 3:
                _recv_some(sock, deadline, size - 3)
    except TimeoutError:
        raise BackendUnavailable(
            f"UR controller at {host}: {what} did not answer within {timeout:g} s "
            "(frozen, overloaded or not a UR controller)"
        ) from None
    except OSError as error:
        reason = error.strerror or str(error) or type(error).__name__
        raise BackendUnavailable(f"UR controller at {host}: {what}: {reason}") from None


def dashboard_stop(host: str, timeout: float = 0.5) -> bool:
    """Send ``stop`` to the dashboard (the program stops, the arm brakes); True when the
    controller answered within ``timeout`` [s]. Never blocks longer than that."""
    try:
        deadline = time.monotonic() + timeout
        with _connect(host, DASHBOARD_PORT, deadline) as sock:
            _recv_some(sock, deadline, 1)
            sock.sendall(b"stop\n")
            _recv_some(sock, deadline, 1)
        return True
    except OSError:
        return False

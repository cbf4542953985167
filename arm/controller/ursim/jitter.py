"""Measure the simulator's RTDE output stream: intervals between data packages as a client
receives them (a plain-socket RTDE client in this process) and as the simulator sends them.

    python -m arm.controller.ursim.jitter --host 127.0.0.38 --seconds 10 --out ursim_jitter.json

starts a simulator on that address, subscribes to the variables RTDEReceiveInterface asks for by
default, and prints p50 / p99 / max interval and the number of late packages (interval > 1.5
periods) and of stalls (> 10 periods). No assertion: a measurement to quote.
"""

from __future__ import annotations

import argparse
import socket
import struct
import time

import numpy as np

from arm.benchmark import format_table, write_json
from arm.controller.ursim.server import SimOptions
from arm.controller.ursim.simulator import URSimulator

RECEIVE_DEFAULT = (
    "timestamp,target_q,target_qd,target_qdd,target_current,target_moment,actual_q,actual_qd,"
    "actual_current,joint_control_output,actual_TCP_pose,actual_TCP_speed,actual_TCP_force,"
    "target_TCP_pose,target_TCP_speed,actual_digital_input_bits,joint_temperatures,"
    "actual_execution_time,robot_mode,joint_mode,safety_mode,actual_tool_accelerometer,"
    "speed_scaling,target_speed_fraction,actual_momentum,actual_main_voltage,"
    "actual_robot_voltage,actual_robot_current,actual_joint_voltage,actual_digital_output_bits,"
    "runtime_state,standard_analog_input0,standard_analog_input1,standard_analog_output0,"
    "standard_analog_output1,robot_status_bits,safety_status_bits"
)


def _send(sock: socket.socket, kind: str, payload: bytes = b"") -> None:
    sock.sendall(struct.pack(">HB", 3 + len(payload), ord(kind)) + payload)


def _recv(sock: socket.socket) -> tuple[str, bytes]:
    def exactly(n: int) -> bytes:
        data = b""
        while len(data) < n:
            chunk = sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("simulator closed the connection")
            data += chunk
        return data

    size, kind = struct.unpack(">HB", exactly(3))
    return chr(kind), exactly(size - 3)


def receive_intervals(host: str, seconds: float, frequency: float) -> np.ndarray:
    """Arrival intervals [s] of RTDE data packages over ``seconds`` at ``frequency`` [Hz]."""
    arrivals = []
    with socket.create_connection((host, 30004), timeout=5) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        _send(sock, "V", struct.pack(">H", 2))
        _recv(sock)
        _send(sock, "O", struct.pack(">d", frequency) + RECEIVE_DEFAULT.encode())
        _recv(sock)
        _send(sock, "S")
        _recv(sock)
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            kind, _ = _recv(sock)
            if kind == "U":
                arrivals.append(time.perf_counter())
        _send(sock, "P")
        while _recv(sock)[0] != "P":
            pass
    return np.diff(np.array(arrivals))


def summarize(intervals: np.ndarray, frequency: float) -> dict:
    """p50 / p99 / max interval [ms], late (> 1.5 periods) and stalled (> 10 periods) counts."""
    period = 1.0 / frequency
    ms = intervals * 1e3
    return {
        "packages": int(intervals.size + 1),
        "period_ms": period * 1e3,
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
        "late": int(np.sum(intervals > 1.5 * period)),
        "stalls": int(np.sum(intervals > 10 * period)),
        "rate_hz": float(intervals.size / intervals.sum()),
    }


def main(argv: list[str] | None = None) -> int:
    """Run one measurement and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.38")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--frequency", type=float, default=500.0)
    parser.add_argument("--out", default="ursim_jitter.json")
    parser.add_argument("--rt", type=int, default=0, help="SCHED_FIFO priority (0: off)")
    args = parser.parse_args(argv)
    options = SimOptions(realtime_priority=args.rt)
    with URSimulator(host=args.host, options=options) as sim:
        received = receive_intervals(args.host, args.seconds, args.frequency)
        sent = sim.stream_intervals()
        late_ticks = sim.late_ticks
    rows = []
    payload = {
        "host": args.host,
        "seconds": args.seconds,
        "realtime_priority": args.rt,
        "late_ticks": late_ticks,
    }
    for name, intervals in (("client receive", received), ("simulator send", sent)):
        stats = summarize(intervals, args.frequency)
        payload[name.replace(" ", "_")] = stats
        rows.append(
            [
                name,
                stats["packages"],
                stats["rate_hz"],
                stats["p50_ms"],
                stats["p99_ms"],
                stats["max_ms"],
                stats["late"],
                stats["stalls"],
            ]
        )
    print(
        format_table(
            [
                "side",
                "packages",
                "rate Hz",
                "p50 ms",
                "p99 ms",
                "max ms",
                "late >1.5T",
                "stalls >10T",
            ],
            rows,
        )
    )
    print(f"controller cycles more than one period late: {late_ticks}")
    write_json(args.out, payload)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

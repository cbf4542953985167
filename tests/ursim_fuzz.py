"""Fuzzing the loopback UR simulator: random frames on every port for a while, then a normal
client must still drive the arm, with bounded threads and memory.

Used by tests/test_ursim_fuzz.py (a few seconds) and run by hand for the issue's 60 s::

    python tests/ursim_fuzz.py --seconds 60 --seed 0 --host 127.0.0.75
"""

from __future__ import annotations

import argparse
import socket
import struct
import sys
import time

import numpy as np

DASHBOARD, RTDE, SCRIPT = 29999, 30004, 30003
TYPES = b"VvMUOISP"
NAN = struct.pack(">d", float("nan"))


def _send(host: str, port: int, data: bytes, wait: float = 0.0) -> None:
    try:
        with socket.create_connection((host, port), timeout=1.0) as sock:
            sock.sendall(data)
            if wait:
                sock.settimeout(wait)
                try:
                    sock.recv(65536)
                except OSError:
                    pass
    except OSError:
        pass


def _rtde_frame(kind: int, payload: bytes) -> bytes:
    return struct.pack(">HB", min(len(payload) + 3, 65535), kind) + payload[:65532]


def random_attack(rng: np.random.Generator, host: str) -> str:
    """One random attack; returns its name."""
    choice = int(rng.integers(0, 10))
    if choice == 0:  # random bytes on a random port
        port = (DASHBOARD, RTDE, SCRIPT)[int(rng.integers(0, 3))]
        _send(host, port, rng.bytes(int(rng.integers(1, 4096))))
        return "random bytes"
    if choice == 1:  # well-framed RTDE messages with random payloads
        frames = b"".join(
            _rtde_frame(int(rng.choice(list(TYPES))), rng.bytes(int(rng.integers(0, 64))))
            for _ in range(20)
        )
        _send(host, RTDE, frames, wait=0.05)
        return "random RTDE frames"
    if choice == 2:  # a short SETUP_OUTPUTS, a NaN frequency, then start
        frames = _rtde_frame(ord("O"), b"\x01\x02")
        frames += _rtde_frame(ord("O"), NAN + b"timestamp,actual_q")
        frames += _rtde_frame(ord("S"), b"")
        _send(host, RTDE, frames, wait=0.1)
        return "bad output setup"
    if choice == 3:  # a long dashboard line without a newline, then a normal request
        _send(host, DASHBOARD, b"x" * int(rng.integers(10_000, 2_000_000)) + b"\nrobotmode\n", 0.1)
        return "long dashboard line"
    if choice == 4:  # a program with NaN and out-of-limit targets
        q = rng.normal(size=6) * 10
        q[int(rng.integers(0, 6))] = float("nan")
        text = (
            "def fuzz():\n  servoj([" + ", ".join(map(str, q)) + "], 0, 0, 0.002, 0.1, 300)\nend\n"
        )
        _send(host, SCRIPT, text.encode())
        return "NaN program"
    if choice == 5:  # a flood of connections
        socks = []
        for _ in range(int(rng.integers(20, 60))):
            try:
                socks.append(socket.create_connection((host, DASHBOARD), timeout=0.5))
            except OSError:
                break
        for s in socks:
            s.close()
        return "connection flood"
    if choice == 6:  # an input recipe and a data package full of NaN (servoJ command 11)
        names = b"input_int_register_0," + b",".join(
            b"input_double_register_%d" % i for i in range(11)
        )
        frames = _rtde_frame(ord("I"), names)
        frames += _rtde_frame(ord("U"), b"\x01" + struct.pack(">i", 11) + NAN * 11)
        _send(host, RTDE, frames, wait=0.05)
        return "NaN servoJ"
    if choice == 7:  # a garbage program
        _send(host, SCRIPT, b"def g():\n" + rng.bytes(2000) + b"\nend\n")
        return "garbage program"
    if choice == 8:  # a data package for an unknown recipe, an oversized header
        _send(host, RTDE, _rtde_frame(ord("U"), b"\x09" + rng.bytes(30)) + b"\xff\xff\x55")
        return "unknown recipe"
    _send(host, DASHBOARD, b"\r\n".join(rng.bytes(8) for _ in range(50)), wait=0.05)
    return "binary dashboard lines"


def fuzz(host: str, seconds: float, seed: int) -> dict:
    """Attack the simulator at ``host`` for ``seconds`` [s]; returns counts per attack."""
    rng = np.random.default_rng(seed)
    counts: dict[str, int] = {}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        name = random_attack(rng, host)
        counts[name] = counts.get(name, 0) + 1
    return counts


def drive(host: str, target: np.ndarray) -> np.ndarray:
    """A normal ur_rtde client: clear faults, moveJ to ``target``; returns actual q."""
    import dashboard_client
    import rtde_control
    import rtde_receive

    dash = dashboard_client.DashboardClient(host)
    dash.connect()
    dash.unlockProtectiveStop()
    dash.disconnect()
    control = rtde_control.RTDEControlInterface(host)
    receive = rtde_receive.RTDEReceiveInterface(host)
    try:
        control.moveJ([float(v) for v in target], 1.0, 2.0)
        return np.array(receive.getActualQ())
    finally:
        control.stopScript()
        control.disconnect()
        receive.disconnect()


def main() -> int:
    from arm.controller.ursim import URSimulator

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--host", default="127.0.0.75")
    args = parser.parse_args()
    target = np.array([0.3, -1.4, 1.5, -1.6, -1.571, 0.3])
    with URSimulator(host=args.host) as sim:
        before = sim.health()
        counts = fuzz(args.host, args.seconds, args.seed)
        time.sleep(0.5)
        after = sim.health()
        q = drive(args.host, target)
        print(f"attacks in {args.seconds:g} s: {sum(counts.values())} {counts}")
        print(f"simulator before: {before}")
        print(f"simulator after:  {after}")
        error = float(np.max(np.abs(q - target)))
        print(f"then a normal client moveJ: joint error {error:.2e} rad")
    return 0 if error < 1e-4 else 1


if __name__ == "__main__":
    sys.exit(main())

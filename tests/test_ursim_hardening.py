"""The loopback UR simulator against bad clients: NaN and out-of-limit targets, malformed
packets, floods, a second control client, movel; and a short fuzz run after which a normal
ur_rtde client still drives the arm. Simulators on 127.0.0.65-69."""

from __future__ import annotations

import socket
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arm.controller.ursim import URSimulator
from arm.controller.ursim.controller import SAFETY_PROTECTIVE_STOP, SimController
from arm.controller.ursim.script_text import MAX_LINE_BYTES, ProgramSplitter, parse_program
from arm.kinematics import fk_batch
from arm.model import load_arm

sys.path.insert(0, str(Path(__file__).parent))
from ursim_fuzz import drive, fuzz  # noqa: E402

HOME = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
CONTROL = "def rtde_control():\n    global reg_offset_int = # int register offset\n0\nend\n"


def _servoj(ctrl: SimController, q) -> None:
    names = ["input_int_register_0"] + [f"input_double_register_{i}" for i in range(11)]
    ctrl.apply_inputs(names, [11, *q, 0.0, 0.0, 0.002, 0.1, 300.0])


@pytest.mark.parametrize(
    "bad", [float("nan"), float("inf"), 7.0], ids=["nan", "inf", "beyond the limit"]
)
def test_a_bad_servoj_target_is_a_protective_stop_not_a_nan_arm(bad):
    ctrl = SimController(arm_name="ur5e", q0=HOME)
    ctrl.start_program(parse_program(CONTROL))
    q = HOME.copy()
    q[2] = bad  # the elbow's limit is pi
    _servoj(ctrl, q)
    for _ in range(5):
        ctrl.tick()
    assert ctrl.safety_mode == SAFETY_PROTECTIVE_STOP and ctrl.safety_status_bits & 4
    assert np.all(np.isfinite(ctrl.arm.q)) and np.allclose(ctrl.arm.q, HOME)


def test_a_program_with_a_nan_target_is_a_protective_stop():
    ctrl = SimController(arm_name="ur5e", q0=HOME)
    row = ", ".join(map(str, [0.0, -1.5708, float("nan"), -1.5708, -1.5708, 0.0]))
    ctrl.start_program(parse_program(f"def p():\n  servoj([{row}], 0, 0, 0.002, 0.1, 300)\nend\n"))
    ctrl.tick()
    assert ctrl.safety_mode == SAFETY_PROTECTIVE_STOP
    assert np.all(np.isfinite(ctrl.arm.q))


def test_an_unknown_statement_refuses_the_program_as_a_syntax_error_would():
    ctrl = SimController(arm_name="ur5e", q0=HOME)
    ctrl.start_program(
        parse_program("def p():\n  popup(1)\n  movej([0,0,0,0,0,0], a=1, v=1)\nend\n")
    )
    assert ctrl.script is None and ctrl.runtime_state == 1 and "line 2" in ctrl.program_error


def test_movel_keeps_the_tcp_on_the_straight_line():
    arm = load_arm("ur5e")
    ctrl = SimController(arm_name="ur5e", q0=HOME)
    p0 = fk_batch(arm, HOME)[0, :3, 3]
    X_goal = fk_batch(arm, HOME)[0].copy()
    X_goal[:3, 3] += [0.1, -0.15, 0.08]
    from scipy.spatial.transform import Rotation

    pose = [*X_goal[:3, 3], *Rotation.from_matrix(X_goal[:3, :3]).as_rotvec()]
    row = ", ".join(f"{v:.12g}" for v in pose)
    ctrl.start_program(parse_program(f"def p():\n  movel(p[{row}], a=1.2, v=0.25)\nend\n"))
    points = []
    for _ in range(3000):
        ctrl.tick()
        points.append(fk_batch(arm, ctrl.arm.q)[0, :3, 3])
        if ctrl.script is None:
            break
    points = np.array(points)
    u = (X_goal[:3, 3] - p0) / np.linalg.norm(X_goal[:3, 3] - p0)
    off_line = np.linalg.norm((points - p0) - np.outer((points - p0) @ u, u), axis=1)
    assert off_line.max() < 1e-4  # within 0.1 mm of the line
    assert np.linalg.norm(points[-1] - X_goal[:3, 3]) < 1e-5
    speed = np.linalg.norm(np.diff(points, axis=0), axis=1) / ctrl.period
    assert speed.max() <= 0.25 * 1.01


def test_script_lines_are_bounded_and_scanned_once():
    splitter = ProgramSplitter()
    out = []
    for _ in range(200):  # 200 x 64 kB without a newline: dropped, not buffered
        out += splitter.feed(b"y" * 65536)
    assert len(splitter._buf) <= MAX_LINE_BYTES + 65536
    out += splitter.feed(b"\ndef p():\n  sync()\nend\n")
    assert out[0].startswith("<line longer") and out[-1].name == "p"


def _frame(kind: str, payload: bytes) -> bytes:
    return struct.pack(">HB", len(payload) + 3, ord(kind)) + payload


def _ask(sock: socket.socket, data: bytes) -> bytes:
    sock.sendall(data)
    header = sock.recv(3)
    size = struct.unpack(">H", header[:2])[0]
    body = b""
    while len(body) < size - 3:
        body += sock.recv(size - 3 - len(body))
    return header[2:] + body


@pytest.fixture(scope="module")
def sim():
    with URSimulator(host="127.0.0.65") as s:
        yield s


def test_malformed_rtde_setups_are_answered_and_the_connection_lives_on(sim):
    with socket.create_connection(("127.0.0.65", 30004), timeout=5) as sock:
        assert _ask(sock, _frame("O", b"\x01\x02")) == b"O\x00"  # short SETUP_OUTPUTS
        nan = struct.pack(">d", float("nan"))
        reply = _ask(sock, _frame("O", nan + b"timestamp"))  # NaN frequency: refused
        assert reply[:2] == b"O\x00"
        assert _ask(sock, _frame("V", struct.pack(">H", 2))) == b"V\x01"  # still served
    assert sim.stream_frequencies() == [] or all(np.isfinite(sim.stream_frequencies()))


def test_a_second_control_client_is_refused_in_use(sim):
    import rtde_control

    first = rtde_control.RTDEControlInterface("127.0.0.65")
    try:
        with pytest.raises(RuntimeError):
            rtde_control.RTDEControlInterface("127.0.0.65")
        assert first.isConnected()
    finally:
        first.stopScript()
        first.disconnect()


def test_a_20_mb_dashboard_line_is_answered_at_once(sim):
    with socket.create_connection(("127.0.0.65", 29999), timeout=10) as sock:
        sock.recv(4096)  # welcome
        sock.sendall(b"x" * 20_000_000 + b"\nrobotmode\n")
        reply = b""
        while b"Robotmode" not in reply:
            reply += sock.recv(4096)
        assert b"request too long" in reply


def test_connections_are_capped(sim):
    socks = []
    try:
        for _ in range(60):
            socks.append(socket.create_connection(("127.0.0.65", 29999), timeout=2))
        time.sleep(0.3)
        health = sim.health()
        assert health["connections"] <= 32 and health["refused_connections"] > 0
        assert health["threads"] <= 3 + 32 + 4
    finally:
        for s in socks:
            s.close()


def test_after_a_fuzz_run_a_normal_client_drives_the_arm():
    target = np.array([0.3, -1.4, 1.5, -1.6, -1.571, 0.3])
    with URSimulator(host="127.0.0.66") as s:
        before = s.health()
        counts = fuzz("127.0.0.66", 3.0, seed=1)
        time.sleep(0.5)
        after = s.health()
        assert sum(counts.values()) > 10
        assert after["threads"] <= before["threads"] + 2
        assert after["rss_bytes"] < before["rss_bytes"] + 100 * 2**20
        q = drive("127.0.0.66", target)
        assert np.max(np.abs(q - target)) < 1e-4

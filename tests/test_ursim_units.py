"""Parts of the loopback UR simulator on their own: profiles, script parsing, the register
protocol and the RTDE wire format (spoken here by a hand-written client, byte by byte)."""

from __future__ import annotations

import math
import socket
import struct

import numpy as np
import pytest

from arm.controller.ursim import SimOptions, URSimulator, check_loopback, parse_version
from arm.controller.ursim.control_script import ControlScript
from arm.controller.ursim.controller import SimController
from arm.controller.ursim.motion import KinematicArm, trapezoid
from arm.controller.ursim.script_text import ProgramSplitter, parse_program
from arm.controller.ursim.variables import OUTPUT_TYPES
from arm.errors import InvalidInput
from arm.limits import JointLimits

LIMITS = JointLimits(
    lower=np.full(6, -2 * np.pi),
    upper=np.full(6, 2 * np.pi),
    velocity=np.full(6, np.pi),
    acceleration=np.full(6, 10.0),
)


# -- loopback only ------------------------------------------------------------------------


@pytest.mark.parametrize("host", ["192.168.56.101", "10.0.0.2", "0.0.0.0", "::1"])
def test_hosts_outside_127_are_refused(host):
    with pytest.raises(InvalidInput, match=r"^host: got .* expected localhost or an IPv4 loopback"):
        check_loopback(host)
    with pytest.raises(InvalidInput, match="host"):
        URSimulator(host=host)


def test_loopback_hosts_and_versions_are_accepted():
    assert check_loopback("127.0.0.1") == "127.0.0.1"
    assert check_loopback("localhost") == "127.0.0.1"
    assert check_loopback("127.3.2.1") == "127.3.2.1"
    assert parse_version("5.11.0.0") == (5, 11, 0, 0)
    assert parse_version("3.15.7.106331") == (3, 15, 7, 106331)
    with pytest.raises(InvalidInput, match="version"):
        parse_version("5.11")


# -- movej profile (closed forms) ---------------------------------------------------------


def test_movej_long_move_is_a_trapezoid_with_the_closed_form_duration():
    q0, q1 = np.zeros(6), np.array([2.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    v, a = 1.0, 2.0
    profile = trapezoid(q0, q1, v, a, LIMITS)
    assert profile.duration == pytest.approx(2.0 / v + v / a)  # D/v + v/a
    arm = KinematicArm(q0, LIMITS)
    arm.move_j(q1, v, a)
    dt, peak, trace = 0.002, 0.0, []
    while arm.busy:
        arm.step(dt)
        peak = max(peak, abs(arm.qd[0]))
        trace.append(arm.q.copy())
    assert np.allclose(arm.q, q1, atol=1e-12)
    assert peak == pytest.approx(v, rel=1e-9)
    assert len(trace) * dt == pytest.approx(profile.duration, abs=dt)
    # joints move in step: every sample lies on the straight line q0 -> q1
    trace = np.array(trace)
    fraction = trace[:, 0] / 2.0
    assert np.allclose(trace, fraction[:, None] * q1, atol=1e-12)


def test_movej_short_move_is_a_triangle_and_respects_joint_limits():
    profile = trapezoid(np.zeros(6), np.full(6, 0.1), 3.0, 100.0, LIMITS)
    # the acceleration is cut to the joint limit (10 rad/s^2): triangle of 2 sqrt(D/a)
    assert profile.a == pytest.approx(10.0)
    assert profile.duration == pytest.approx(2 * math.sqrt(0.1 / 10.0))
    assert trapezoid(np.zeros(6), np.zeros(6), 1.0, 1.0, LIMITS) is None


def test_stop_decelerates_at_the_given_rate():
    arm = KinematicArm(np.zeros(6), LIMITS)
    arm.speed_j(np.array([1.0, 0.5, 0, 0, 0, 0]), 100.0)
    for _ in range(20):
        arm.step(0.002)
    assert np.allclose(arm.qd, [1.0, 0.5, 0, 0, 0, 0])
    q_start = arm.q.copy()
    arm.stop(4.0)
    steps = 0
    while arm.busy:
        arm.step(0.002)
        steps += 1
    assert steps * 0.002 == pytest.approx(1.0 / 4.0, abs=0.003)  # t = v / a
    # braking distance v^2 / (2 a) on the leading joint, the other in proportion
    assert arm.q[0] - q_start[0] == pytest.approx(1.0 / 8.0, abs=3e-3)
    assert arm.q[1] - q_start[1] == pytest.approx(0.5 / 8.0, abs=2e-3)


def test_servo_closes_a_large_step_without_oscillating():
    # a stalled client: the next target arrives 0.5 rad away; the servo must settle on it
    arm = KinematicArm(np.zeros(6), LIMITS)
    target = np.array([0.5, -0.3, 0, 0, 0, 0])
    errors = []
    for _ in range(1000):  # 2 s at 500 Hz, gain 300, lookahead 0.1 (UR defaults)
        arm.servo_j(target, 0.002, 0.1, 300.0)
        arm.step(0.002)
        errors.append(target[0] - arm.q[0])
        assert np.all(np.abs(arm.qdd) <= 2 * LIMITS.acceleration + 1e-9)
    errors = np.array(errors)
    first_crossing = int(np.flatnonzero(np.diff(np.sign(errors)))[0])
    assert np.abs(errors[first_crossing + 1 :]).max() < 1e-3  # overshoot under a milliradian
    assert np.abs(errors[-200:]).max() < 1e-9  # settled: no limit cycle


# -- uploaded scripts ---------------------------------------------------------------------

SCRIPT = (
    "def rtde_control():\n"
    "    global reg_offset_float = # float register offset\n24\n"
    "    global reg_offset_int = # int register offset\n24\n"
    "    def exec_move_path():\n"
    '        textmsg("exec_move_path")\n'
    "        # inject move path\n"
    "\tsignal_async_progress(0)\n"
    "\tmovej([0.1,-1.5,1.2,0,0,0],a=1.4,v=1.05,r=0)\n"
    "\tsignal_async_progress(1)\n"
    "\tmovej([0.2,-1.4,1.1,0,0,0.5],a=2,v=0.5,r=0.01)\n"
    "    end\n"
    "    while True:\n"
    "        sync()\n"
    "    end\n"
    "end\n"
)


def test_program_is_recognised_across_chunks_with_offset_and_path():
    splitter = ProgramSplitter()
    data = ("stopj(2)\n" + SCRIPT).encode()
    items = []
    for i in range(0, len(data), 37):  # TCP may cut anywhere
        items += splitter.feed(data[i : i + 37])
    assert items[0] == "stopj(2)"
    (program,) = items[1:]
    assert program.is_control_script and program.register_offset == 24
    assert [w.progress for w in program.path] == [0, 1]
    assert np.allclose(program.path[1].q, [0.2, -1.4, 1.1, 0, 0, 0.5])
    assert (program.path[1].speed, program.path[1].acceleration) == (0.5, 2.0)
    assert program.path[1].blend == 0.01


def test_path_with_movel_is_read_and_movep_is_flagged_unsupported():
    program = parse_program(SCRIPT.replace("\tmovej([0.2", "\tmovel(p[0.2"))
    assert [w.kind for w in program.path] == ["movej", "movel_pose"] and not program.unsupported
    assert np.allclose(program.path[1].q, [0.2, -1.4, 1.1, 0, 0, 0.5])
    program = parse_program(SCRIPT.replace("\tmovej([0.2", "\tmovep(p[0.2"))
    assert len(program.path) == 1 and program.unsupported


# -- the command handshake on the registers -------------------------------------------------


def _controller_with_script():
    ctrl = SimController(arm_name="ur5e")
    ctrl.start_program(parse_program(SCRIPT.replace("\n24\n", "\n0\n")))
    return ctrl


def test_handshake_ready_done_and_back_to_ready():
    ctrl = _controller_with_script()
    ctrl.tick()
    assert ctrl.out_int[0] == 1 and ctrl.runtime_state == 2  # ready, playing
    target = ctrl.arm.q + 0.05
    names = ["input_int_register_0"] + [f"input_double_register_{i}" for i in range(8)]
    names.append("input_int_register_1")
    ctrl.apply_inputs(names, [1, *target, 1.0, 2.0, 0])  # MOVEJ, synchronous
    ticks = 0
    while ctrl.out_int[0] != 2:  # done only once the motion ended
        ctrl.tick()
        ticks += 1
        assert ticks < 1000
    assert np.allclose(ctrl.arm.q, target)
    profile = trapezoid(target - 0.05, target, 1.0, 2.0, ctrl.arm.limits)
    assert ticks * ctrl.period >= profile.duration
    ctrl.apply_inputs(["input_int_register_0"], [0])  # NO_CMD -> ready again
    ctrl.tick()
    assert ctrl.out_int[0] == 1
    ctrl.apply_inputs(["input_int_register_0"], [255])  # STOP_SCRIPT
    ctrl.tick()
    assert ctrl.runtime_state == 1


def test_async_progress_register_layout():
    ctrl = _controller_with_script()
    script: ControlScript = ctrl.script
    # reset_async_progress() at start: change counter 1, operation 0, not running
    assert ctrl.out_int[2] == 1 * 65536
    script._write_async(0)  # an operation starts: counter 2, operation 1, running, progress 0
    assert ctrl.out_int[2] == 2 * 65536 + 1 * 16777216 + 32768
    script._write_async(5)
    assert ctrl.out_int[2] & 0x7FFF == 5 and ctrl.out_int[2] & 0x8000
    script._write_async(-1)
    assert not ctrl.out_int[2] & 0x8000 and (ctrl.out_int[2] >> 24) == 1


# -- the RTDE wire format, spoken by hand --------------------------------------------------


def _send(sock, kind, payload=b""):
    sock.sendall(struct.pack(">HB", 3 + len(payload), ord(kind)) + payload)


def _recv(sock):
    header = b""
    while len(header) < 3:
        header += sock.recv(3 - len(header))
    size, kind = struct.unpack(">HB", header)
    body = b""
    while len(body) < size - 3:
        body += sock.recv(size - 3 - len(body))
    return chr(kind), body


def test_raw_rtde_session_setup_numbering_and_data():
    host = "127.0.0.32"
    with URSimulator(host=host, options=SimOptions(q0=(0.1, -1.0, 1.0, -1.5, -1.5, 0.2))) as sim:
        with socket.create_connection((host, 30004), timeout=5) as sock:
            _send(sock, "V", struct.pack(">H", 2))
            assert _recv(sock) == ("V", b"\x01")
            _send(sock, "v")
            kind, body = _recv(sock)
            assert struct.unpack(">IIII", body) == (5, 11, 0, 0)
            _send(sock, "O", struct.pack(">d", 125.0) + b"timestamp,actual_q,no_such_thing,")
            kind, body = _recv(sock)
            assert body[1:].decode().split(",") == ["DOUBLE", "VECTOR6D", "NOT_FOUND"]
            _send(sock, "O", struct.pack(">d", 125.0) + b"actual_q,runtime_state,payload_cog")
            kind, body = _recv(sock)
            assert body[1:] == b"VECTOR6D,UINT32,VECTOR3D"
            for names, expected_id in (
                (b"input_int_register_0", 1),
                (b"input_int_register_0,input_double_register_3", 2),
            ):
                _send(sock, "I", names)
                kind, body = _recv(sock)
                assert body[0] == expected_id and b"IN_USE" not in body
            _send(sock, "U", bytes([2]) + struct.pack(">id", 7, 2.5))
            _send(sock, "S")
            assert _recv(sock) == ("S", b"\x01")
            kind, body = _recv(sock)
            assert kind == "U"
            values = struct.unpack(">B6dI3d", body)
            assert np.allclose(values[1:7], [0.1, -1.0, 1.0, -1.5, -1.5, 0.2])
            assert values[7] == 1  # no program: STOPPED
            _send(sock, "P")
            while True:  # data packages sent before the pause may still be in flight
                kind, body = _recv(sock)
                if kind == "P":
                    assert body == b"\x01"
                    break
        assert sim.status["input_int_register_0"] == 7


def test_output_table_has_the_vector_sizes_the_client_decodes():
    # ur_rtde decodes these names as three doubles and joint_mode as six int32
    for name in ("actual_tool_accelerometer", "payload_cog", "elbow_position", "elbow_velocity"):
        assert OUTPUT_TYPES[name] == "VECTOR3D"
    assert OUTPUT_TYPES["joint_mode"] == "VECTOR6INT32"
    for name in ("robot_status_bits", "safety_status_bits", "runtime_state"):
        assert OUTPUT_TYPES[name] == "UINT32"
    assert OUTPUT_TYPES["actual_digital_output_bits"] == "UINT64"


# -- the TCP the controller reports -----------------------------------------------------


def test_the_closed_form_rotation_vector_is_scipys():
    from scipy.spatial.transform import Rotation

    from arm.controller.ursim.controller import _rotation_vector

    rng = np.random.default_rng(7)
    vectors = list(Rotation.random(200, random_state=rng).as_rotvec())
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    vectors += [axis * a for a in (0.0, 1e-8, 1e-5, math.pi - 1e-2, math.pi - 1e-4, math.pi)]
    for v in vectors:
        R = Rotation.from_rotvec(v).as_matrix()
        got = _rotation_vector(R)
        # the same rotation (a vector of length pi and its negative are one rotation)
        assert np.allclose(Rotation.from_rotvec(got).as_matrix(), R, atol=1e-9)
        assert np.linalg.norm(got) <= math.pi + 1e-12


def test_tcp_pose_and_speed_follow_the_arm_model():
    from scipy.spatial.transform import Rotation

    ctrl = SimController()
    model = ctrl._model
    ctrl.arm.servo_j(ctrl.arm.q + np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.4]), 1.0, 0.03, 1000)
    for _ in range(200):  # mid-motion
        ctrl.tick()
    X = model.fk(ctrl.arm.q)
    pose = ctrl._tcp_pose
    assert np.allclose(pose[:3], X[:3, 3], atol=1e-12)
    assert np.allclose(Rotation.from_rotvec(pose[3:]).as_matrix(), X[:3, :3], atol=1e-12)
    twist = model.jacobian(ctrl.arm.q) @ ctrl.arm.qd  # [v; w] in the base frame
    # the change over the last 2 ms cycle: within what the speed changes in one cycle
    assert np.linalg.norm(ctrl._tcp_speed - twist) <= 0.02 * np.linalg.norm(twist) + 1e-3

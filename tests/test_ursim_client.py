"""The loopback UR simulator against the real ur_rtde client from the pinned wheel.

Every test drives ``rtde_control`` / ``rtde_receive`` (ur-rtde 1.6.5) unchanged against a
simulator on a loopback address of its own (127.0.0.20-39; the ports are fixed by the client).
References are independent of the simulator: UR's published UR5e DH table for TCP poses, the
targets the test itself commands, and the client's own fault reports. Each test is bounded by
a watchdog that aborts the run with a traceback if a client call hangs.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import socket
import subprocess
import threading
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")

from arm.controller.ursim import SimOptions, URSimulator  # noqa: E402

HOST = "127.0.0.20"
HOME = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
PROTECTIVE_STOP_BIT = 1 << 2
EMERGENCY_STOP_BIT = 1 << 7


@pytest.fixture(autouse=True)
def _bounded():
    """Abort (with tracebacks) if a single test runs longer than 40 s."""
    faulthandler.dump_traceback_later(40, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="module")
def sim():
    with URSimulator(host=HOST) as simulator:
        yield simulator


@pytest.fixture(scope="module")
def clients(sim):
    receive = rtde_receive.RTDEReceiveInterface(HOST)
    control = rtde_control.RTDEControlInterface(HOST)
    yield control, receive
    control.stopScript()
    control.disconnect()
    receive.disconnect()


@pytest.fixture
def arm(sim, clients):
    """Control and receive interfaces with the arm at rest at HOME and the script playing."""
    control, receive = clients
    sim.clear_faults()
    if not control.isProgramRunning():
        assert control.reuploadScript()
        assert _wait(control.isProgramRunning, 5.0)
    control.servoStop(10.0)  # end a servo or speed stream a failed test may have left
    control.speedStop(10.0)
    sim.set_q(HOME)
    assert _wait(lambda: _close(receive.getActualQ(), HOME, 1e-9), 2.0)
    return control, receive


def _close(a, b, atol: float) -> bool:
    """|a - b| <= atol element-wise (absolute only: np.allclose also adds a relative term)."""
    return bool(np.all(np.abs(np.asarray(a) - np.asarray(b)) <= atol))


def _wait(predicate, timeout: float, period: float = 0.005) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())


def _ur5e_tcp_pose(q: np.ndarray) -> np.ndarray:
    """UR pose of the UR5e flange from UR's published standard DH table (independent FK)."""
    d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    alpha = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
    X = np.eye(4)
    for i in range(6):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        X = X @ np.array(
            [
                [ct, -st * ca, st * sa, a[i] * ct],
                [st, ct * ca, -ct * sa, a[i] * st],
                [0.0, sa, ca, d[i]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return np.concatenate([X[:3, 3], Rotation.from_matrix(X[:3, :3]).as_rotvec()])


def _same_rotation(rv1, rv2) -> float:
    """Angle [rad] between two rotation vectors' rotations."""
    R = Rotation.from_rotvec(rv1).inv() * Rotation.from_rotvec(rv2)
    return float(np.linalg.norm(R.as_rotvec()))


# -- connection ---------------------------------------------------------------------------


def test_receive_interface_reads_the_simulated_q_and_tcp_pose(sim, arm):
    _, receive = arm
    q = np.array([0.3, -1.2, 1.1, -1.4, -1.6, 0.2])
    sim.set_q(q)
    assert _wait(lambda: _close(receive.getActualQ(), q, 1e-12), 2.0)
    assert _close(receive.getTargetQ(), q, 1e-12)
    pose = np.array(receive.getActualTCPPose())
    expected = _ur5e_tcp_pose(q)
    assert _close(pose[:3], expected[:3], 1e-6)
    assert _same_rotation(pose[3:], expected[3:]) < 1e-6
    assert receive.getRobotMode() == 7  # RUNNING
    assert receive.getSafetyMode() == 1  # NORMAL
    assert receive.getRuntimeState() == 2  # PLAYING (the control script)


def test_control_interface_connects_and_uploads_its_script(sim, arm):
    control, _ = arm
    assert control.isConnected()
    assert control.isProgramRunning()
    programs = sim.programs
    assert programs and programs[-1].name == "rtde_control"
    assert "# inject move path" in programs[-1].text


# -- motions ------------------------------------------------------------------------------


def test_movej_ends_at_the_target(arm):
    control, receive = arm
    target = HOME + np.array([0.4, -0.2, 0.3, 0.1, -0.1, 0.5])
    assert control.moveJ(list(target), 1.05, 1.4) is True
    # the receive interface has a stream of its own: allow it a few cycles to catch up
    assert _wait(lambda: _close(receive.getActualQ(), target, 1e-9), 1.0)
    assert _close(receive.getActualQd(), 0.0, 1e-12)


def test_movej_path_visits_every_waypoint_in_order(sim, arm):
    control, receive = arm
    waypoints = [HOME + np.array([0.15 * k, -0.1 * k, 0.05 * k, 0, 0, 0.1 * k]) for k in (1, 2, 3)]
    path = [list(q) + [1.0, 2.0, 0.0] for q in waypoints]
    assert control.moveJ(path, True) is True
    samples = []
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        samples.append(receive.getActualQ())
        if control.getAsyncOperationProgress() < 0 and len(samples) > 20:
            break
        time.sleep(0.002)
    samples = np.array(samples)
    visit_index = []
    for q in waypoints:
        distance = np.max(np.abs(samples - q), axis=1)
        assert distance.min() < 2e-3, "a waypoint was never reached"
        visit_index.append(int(np.argmin(distance)))
    assert visit_index == sorted(visit_index)
    assert _wait(lambda: _close(receive.getActualQ(), waypoints[-1], 1e-5), 1.0)
    parsed = sim.programs[-1].path
    assert len(parsed) == 3
    assert _close([w.q for w in parsed], waypoints, 1e-5)


def test_servoj_stream_moves_the_arm_along_the_targets(arm):
    control, receive = arm
    dt, n = 0.002, 400
    seen = []
    for i in range(n + 50):  # a smooth 0 -> 0.5 rad ramp in 0.8 s, then hold the end
        start = control.initPeriod()
        target = HOME.copy()
        target[0] += 0.5 * (1 - np.cos(np.pi * min(i, n) / n)) / 2
        control.servoJ(list(target), 0.5, 0.5, dt, 0.1, 300)
        if i % 25 == 0:
            seen.append(receive.getActualQ()[0])
        control.waitPeriod(start)
    # it was on its way half-way through the stream (no sample-by-sample check: when this
    # process stalls under load the targets arrive in bursts and the servo overshoots a little)
    assert 0.05 < seen[len(seen) // 2] < 0.45
    assert _wait(lambda: abs(receive.getActualQ()[0] - target[0]) < 1e-4, 1.0)
    assert control.servoStop(10.0) is True
    assert _wait(lambda: np.allclose(receive.getActualQd(), 0.0), 1.0)
    assert abs(receive.getActualQ()[0] - target[0]) < 1e-3


def test_speedj_moves_and_stopj_stops(arm):
    control, receive = arm
    assert control.speedJ([0.3, 0, 0, 0, 0, -0.2], 2.0, 0.002) is True
    assert _wait(lambda: np.allclose(receive.getActualQd(), [0.3, 0, 0, 0, 0, -0.2]), 2.0)
    q_moving = receive.getActualQ()[0]
    assert q_moving > HOME[0]
    control.stopJ(3.0)  # returns None in the binding; synchronous: returns once stopped
    assert _wait(lambda: np.allclose(receive.getActualQd(), 0.0), 1.0)
    q_stopped = receive.getActualQ()[0]
    time.sleep(0.1)
    assert receive.getActualQ()[0] == pytest.approx(q_stopped, abs=1e-12)
    # speedStop ends a speedJ as well
    control.speedJ([0.0, 0.25, 0, 0, 0, 0], 2.0, 0.002)
    assert _wait(lambda: receive.getActualQd()[1] > 0.2, 2.0)
    assert control.speedStop(5.0) is True
    assert _wait(lambda: np.allclose(receive.getActualQd(), 0.0), 1.0)


def test_stop_script_ends_the_program(arm):
    control, receive = arm
    control.stopScript()
    assert _wait(lambda: receive.getRuntimeState() == 1, 1.0)  # STOPPED
    assert not control.isProgramRunning()
    assert control.moveJ(list(HOME + 0.1), 1.0, 1.0) is False  # the client refuses


def test_watchdog_stops_the_program_when_not_kicked(sim, arm):
    control, receive = arm
    assert control.setWatchdog(4.0) is True  # expects a kick at least every 250 ms
    for _ in range(10):
        control.kickWatchdog()
        time.sleep(0.01)
    assert control.isProgramRunning()
    assert _wait(lambda: not control.isProgramRunning(), 2.0)  # no more kicks: it stops
    assert sim.status["watchdog_fired"] >= 1


# -- faults -------------------------------------------------------------------------------


def test_protective_stop_is_reported_and_the_move_fails(sim, arm):
    control, receive = arm
    target = HOME + np.array([1.5, 0, 0, 0, 0, 0])
    sim.trigger_protective_stop(delay=0.4)  # raised while moveJ blocks this thread
    assert control.moveJ(list(target), 0.5, 1.0) is False
    assert _wait(receive.isProtectiveStopped, 1.0)
    assert receive.getSafetyStatusBits() & PROTECTIVE_STOP_BIT
    assert receive.getSafetyMode() == 3  # PROTECTIVE_STOP
    assert _wait(lambda: np.allclose(receive.getActualQd(), 0.0), 1.0)
    assert receive.getActualQ()[0] < target[0] - 0.5  # it stopped well short
    assert control.moveJ(list(HOME), 0.5, 1.0) is False  # still stopped: refused
    # recovery: clear the stop, upload the script again, move again
    sim.clear_faults()
    assert _wait(lambda: not receive.isProtectiveStopped(), 1.0)
    assert control.reuploadScript()
    assert _wait(control.isProgramRunning, 5.0)
    assert control.moveJ(list(HOME), 1.0, 2.0) is True
    assert _wait(lambda: _close(receive.getActualQ(), HOME, 1e-9), 1.0)


def test_emergency_stop_is_reported(sim, arm):
    control, receive = arm
    control.speedJ([0.2, 0, 0, 0, 0, 0], 2.0, 0.002)
    sim.trigger_emergency_stop()
    assert _wait(receive.isEmergencyStopped, 1.0)
    assert receive.getSafetyStatusBits() & EMERGENCY_STOP_BIT
    assert _wait(lambda: np.allclose(receive.getActualQd(), 0.0), 1.0)
    assert control.moveJ(list(HOME), 1.0, 1.0) is False


def test_io_interface_sets_digital_outputs(arm):
    _, receive = arm
    io = rtde_io.RTDEIOInterface(HOST)
    try:
        assert io.setStandardDigitalOut(3, True)
        assert _wait(lambda: receive.getActualDigitalOutputBits() & (1 << 3), 1.0)
        assert io.setStandardDigitalOut(3, False)
        assert _wait(lambda: not receive.getActualDigitalOutputBits() & (1 << 3), 1.0)
    finally:
        io.disconnect()


# -- life cycle ---------------------------------------------------------------------------


def test_disconnect_and_reconnect(sim, arm):
    control, receive = arm
    control.disconnect()
    receive.disconnect()
    assert not receive.isConnected()
    assert receive.reconnect()
    assert control.reconnect()
    assert control.isConnected() and receive.isConnected()
    target = HOME + np.array([0.0, 0.2, -0.2, 0.0, 0.0, 0.0])
    assert control.moveJ(list(target), 1.0, 2.0) is True
    assert _wait(lambda: _close(receive.getActualQ(), target, 1e-9), 1.0)


def test_stop_leaves_no_threads_sockets_or_process():
    host = "127.0.0.30"
    threads_before = threading.active_count()
    sim = URSimulator(host=host).start()
    receive = rtde_receive.RTDEReceiveInterface(host)
    assert len(receive.getActualQ()) == 6
    receive.disconnect()
    # the connection's threads end with it: only the control and accept threads remain
    assert _wait(lambda: sim.thread_count() == 2, 3.0, period=0.05)
    process = sim._process
    sim.stop()
    assert not process.is_alive()
    assert not sim.running
    for port in (29999, 30004, 30003):  # every port is free again on that address
        probe = socket.socket()
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        probe.bind((host, port))
        probe.close()
    assert threading.active_count() <= threads_before + 1  # the client's threads ended too
    # and a new simulator serves on the same address
    with URSimulator(host=host) as again:
        receive = rtde_receive.RTDEReceiveInterface(host)
        assert np.allclose(receive.getActualQ(), again.actual_q)
        receive.disconnect()


def test_cb3_version_streams_at_125_hz_and_moves():
    host = "127.0.0.33"
    with URSimulator(host=host, options=SimOptions(version="3.15.7.0")) as sim:
        receive = rtde_receive.RTDEReceiveInterface(host)
        control = rtde_control.RTDEControlInterface(host)
        target = HOME + np.array([0.2, 0.0, 0.0, 0.0, 0.0, -0.2])
        assert control.moveJ(list(target), 1.0, 2.0) is True
        assert _wait(lambda: _close(receive.getActualQ(), target, 1e-9), 1.0)
        frequencies = sim.stream_frequencies()
        control.stopScript()
        control.disconnect()
        receive.disconnect()
    assert frequencies == [125.0, 125.0]  # both clients chose the CB3 rate


def test_sim_ur_command_serves_until_sigterm():
    host = "127.0.0.31"
    process = subprocess.Popen(
        ["harvest-arm", "sim-ur", "--host", host, "--q0", "10,-80,70,-90,-90,0", "--deg"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = process.stdout.readline()
        assert "sim-ur" in line and host in line
        receive = rtde_receive.RTDEReceiveInterface(host)
        assert np.allclose(receive.getActualQ(), np.radians([10, -80, 70, -90, -90, 0]))
        receive.disconnect()
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGKILL)
            process.wait()


def test_sim_ur_refuses_other_hosts():
    result = subprocess.run(
        ["harvest-arm", "sim-ur", "--host", "192.168.1.10"],
        capture_output=True,
        text=True,
        timeout=120,  # a bound for a hang only: the refusal comes before the heavy imports
    )
    assert result.returncode == 2
    assert "host: got '192.168.1.10', expected localhost or an IPv4 loopback" in result.stderr

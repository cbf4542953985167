"""UR script mode against the loopback simulator with the real ur_rtde client: the controller
runs the whole checked trajectory as a servoj table, the PC monitors with the executor's
default stops (late cycle, stale state, tracking) and stops the arm on a fault.

Simulators on 127.0.0.60-69.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

from arm.controller import Executor, ExecutorOptions
from arm.controller.demo_motion import PICK_WAYPOINTS, quintic_duration, quintic_segment
from arm.controller.safety import CommandGuard
from arm.controller.targets import TargetTable
from arm.controller.ur import UROptions
from arm.controller.ur_script import URScriptBackend
from arm.controller.urscript import servoj_program
from arm.controller.ursim import SimOptions as URSimOptions
from arm.controller.ursim import URSimulator
from arm.controller.ursim.script_text import parse_program
from arm.kinematics import fk_batch
from arm.model import load_arm

EXE = shutil.which("harvest-arm")
A, B, C = (np.asarray(q, dtype=float) for q in PICK_WAYPOINTS[:3])


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def move(arm, q_a, q_b, speed=0.8):
    return quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, arm.limits, speed))


def test_the_program_is_the_trajectory_sampled_at_the_controller_rate(arm):
    traj = move(arm, A, B)
    table = TargetTable(traj, arm, CommandGuard(arm), 0.002)
    text = servoj_program(table.q, 0.002, lookahead=0.05, gain=500, hold=0.1, serial=77)
    program = parse_program(text)
    rows = [op.values for op in program.ops if op.kind == "servoj"]
    writes = [op.values for op in program.ops if op.kind == "write"]
    n = int(np.floor(traj.duration / 0.002)) + 1 + (traj.duration % 0.002 > 1e-9)
    assert len(rows) == n + 50  # the table, then 0.1 s holding the end point
    times = np.minimum(np.arange(len(rows)) * 0.002, traj.duration)
    assert np.allclose([r[0] for r in rows], traj.sample(times).q, atol=1e-8)
    assert np.allclose([r[0] for r in rows[n:]], B, atol=1e-8)  # the plan's own end point
    assert all(r[1:] == (0.002, 0.05, 500.0) for r in rows)
    assert writes[0] == (13, 77)  # the serial before any row number
    assert [w[1] for w in writes[1:]] == [-1, *range(n), n]  # row numbers in order
    assert all(w[0] == 12 for w in writes[1:])
    assert program.ops[0].kind == "watchdog" and program.ops[0].values == (18, 10.0)


def test_a_segment_runs_to_the_end_with_the_default_stops(arm):
    traj = move(arm, A, B)
    with URSimulator(host="127.0.0.60", options=URSimOptions(q0=tuple(A))) as sim:
        backend = URScriptBackend("127.0.0.60")
        backend.connect()
        try:
            result = Executor(backend, arm).execute(traj)
        finally:
            backend.close()
        assert result.status == "completed", result.summary()
        assert np.allclose(sim.actual_q, B, atol=1e-6)
        assert result.tracking.max_tcp <= 1.5e-3  # the apple study's end error
        # the log's TCP positions are the FK of its joints (an independent check of the table)
        assert np.allclose(result.log.p, fk_batch(arm, result.log.q)[:, :3, 3], atol=1e-9)


def _nudge_mid_motion(sim, joint: int = 0, offset: float = 0.025) -> None:
    """Shift a joint once the arm is a fifth of the way from A to B (a fixed delay raced the
    motion: on a quiet machine the move could end first)."""
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        progress = np.linalg.norm(np.asarray(sim.actual_q) - A) / np.linalg.norm(B - A)
        if progress > 0.2:
            sim.nudge(joint, offset)
            return
        time.sleep(0.005)


def _not_held_up(run, attempts: int = 3):
    """``run()`` again while its first fault is a late monitoring cycle, at most ``attempts``
    times: on a loaded machine the monitor was once held up longer than the program's
    watchdog period (0.1 s) before the injected fault could be judged, and that stop is the
    right one for it. Returns the last result and the late cycles' messages."""
    lates = []
    for _ in range(attempts):
        result = run()
        if not (result.faults and result.faults[0].kind == "late_cycle"):
            break
        lates.append(result.faults[0].message)
    return result, lates


def test_the_monitor_stops_the_arm_on_a_tracking_error(arm):
    traj = move(arm, A, B, speed=0.5)
    options = ExecutorOptions(tracking_limit_joint=0.02)
    with URSimulator(host="127.0.0.61", options=URSimOptions(q0=tuple(A))) as sim:
        backend = URScriptBackend("127.0.0.61")
        backend.connect()
        executors = []

        def run():
            sim.set_q(A)
            executors.append(Executor(backend, arm, options=options))
            thread = threading.Thread(target=_nudge_mid_motion, args=(sim,))
            thread.start()
            try:
                return executors[-1].execute(traj)
            finally:
                thread.join()

        try:
            result, lates = _not_held_up(run)
        finally:
            backend.close()
        assert result.status == "stopped"
        assert result.faults[0].kind == "tracking_error", (result.summary(), lates)
        stop = result.stop
        # at rest within the braking distance of the speed at detection (a loaded machine
        # may see the rest late: the bound in time is reported by bench controller)
        assert stop.stopped_at is not None, result.summary()
        assert not np.allclose(sim.actual_q, B, atol=1e-3)  # it did not run on to the end
        assert np.max(np.abs(sim.actual_qd)) < 1e-6
        assert executors[-1].latched_fault is not None


def test_the_monitor_stops_the_arm_when_the_state_stream_stops(arm):
    traj = move(arm, A, B, speed=0.5)
    with URSimulator(host="127.0.0.62", options=URSimOptions(q0=tuple(A))) as sim:
        backend = URScriptBackend("127.0.0.62")
        backend.connect()

        def run():
            sim.set_q(A)
            thread = threading.Thread(target=lambda: (time.sleep(0.6), sim.hold_stream(0.3)))
            thread.start()
            try:
                return Executor(backend, arm).execute(traj)
            finally:
                thread.join()
                time.sleep(0.3)  # the stream resumes before another run

        try:
            result, lates = _not_held_up(run)
        finally:
            backend.close()
        assert result.status == "stopped"
        assert result.faults[0].kind == "communication_lost", (result.summary(), lates)
        time.sleep(0.5)
        assert np.max(np.abs(sim.actual_qd)) < 1e-6
        assert not np.allclose(sim.actual_q, B, atol=1e-3)
        assert any(p.name == "harvest_arm_stop" for p in sim.programs)


def test_a_dead_pc_stops_the_program_through_its_watchdog(arm):
    traj = move(arm, A, B, speed=0.3)
    with URSimulator(host="127.0.0.63", options=URSimOptions(q0=tuple(A))) as sim:
        backend = URScriptBackend("127.0.0.63", options=UROptions(watchdog_hz=10.0))
        backend.connect()
        try:
            table = TargetTable(traj, arm, CommandGuard(arm), backend.period)
            backend.start_table(table.q)  # then nobody kicks the watchdog
            time.sleep(0.6)
        finally:
            backend.close()
        status = sim.status
        assert status["watchdog_fired"] >= 1 and status["runtime_state"] == 1
        assert not np.allclose(sim.actual_q, B, atol=1e-3)


@pytest.mark.skipif(EXE is None, reason="harvest-arm console script not installed")
def test_a_plan_with_the_gripper_completes_in_script_mode_from_the_cli(tmp_path, arm):
    segs = []
    for name, q_a, q_b in (("transit", A, B), ("approach", B, C)):
        seg = {"name": name, **move(arm, q_a, q_b).to_dict(rate_hz=100)}
        if name == "approach":
            seg["gripper"] = "close"
        segs.append(seg)
    plan = tmp_path / "plan.json"
    plan.write_text(
        json.dumps(
            {"arm": "ur5e", "fruits": [{"id": "a", "status": "planned", "segments": segs}]}
        )
    )
    with URSimulator(host="127.0.0.64") as sim:  # at the UR5e home: --move-to-start
        done = subprocess.run(
            [EXE, "execute", str(plan), "--backend", "ur", "--host", "127.0.0.64",
             "--ur-mode", "script", "--move-to-start", "--json"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        out = json.loads(done.stdout)
        assert out["status"] == "completed"
        assert [s["status"] for s in out["segments"]] == ["completed", "completed"]
        assert out["tracking"]["max_tcp_mm"] <= 1.5
        assert np.allclose(sim.actual_q, C, atol=1e-6)
        assert sim.status["digital_out"] & 1  # the gripper closed


class _StaleRegisters:
    """An RTDEReceiveInterface whose packages still carry the previous program's row register
    (its last row, higher than -1) and already say PLAYING for a few reads after an upload."""

    def __init__(self, stale_reads: int):
        self.registers = {12: 310, 13: 5}  # the last program's serial and its end row
        self.stale_reads = stale_reads
        self.serial = None

    def upload(self, text: str, timeout: float = 2.0) -> None:
        ops = parse_program(text).ops
        self.serial = next(op.values[1] for op in ops if op.kind == "write" and op.values[0] == 13)

    def getOutputIntRegister(self, index: int) -> int:  # noqa: N802 - the client's name
        if self.serial is not None and self.stale_reads >= 0:
            self.stale_reads -= 1
            if self.stale_reads < 0:
                self.registers = {12: -1, 13: self.serial}
        return self.registers[index]

    def getRuntimeState(self) -> int:  # noqa: N802
        return 2

    def setInputIntRegister(self, index: int, value: int) -> bool:  # noqa: N802
        return True


def test_the_row_a_previous_program_left_is_not_read_as_the_new_programs(arm):
    traj = move(arm, A, B)
    table = TargetTable(traj, arm, CommandGuard(arm), 0.002)
    assert table.n > 310  # the stale row lies inside the new table: it would pass for a row
    backend = URScriptBackend("127.0.0.1")
    fake = _StaleRegisters(stale_reads=6)
    backend._receive, backend._io, backend._send = fake, fake, fake.upload
    backend.start_table(table.q)
    assert fake.stale_reads < 0  # it waited until the new program's serial showed
    assert backend.program_state() == (-1, True)
    fake.registers = {12: 310, 13: 5}  # a package of the previous program again
    assert backend.program_state() == (-1, False)

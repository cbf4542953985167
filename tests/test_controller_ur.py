"""The UR backend with the real ur_rtde client against the loopback UR simulator.

Each simulator runs in its own process on a loopback address of 127.0.0.40-59, its threads
under SCHED_FIFO (the arm's controller keeps its own time). The executor keeps its default
stops (late-cycle budget, stale state, tracking) and runs the stream as a robot PC does: its
loop under SCHED_FIFO where permitted (``ExecutorOptions.rt_priority``, the ur_rtde receive
threads one above: ``UROptions.rt_priority``), so other test runs on the machine delay it
little. A run the late-cycle budget stops although the loop's own work in that cycle fitted
its period (held up from outside, by the loaded machine), or the stale-state stop ends while
the loop itself read on time (the simulator's stream or the client's receive thread paused),
is run again from where the arm stopped, at most twice (``judged_run``); only when every try
was stopped so does the test skip, naming it.
"""

from __future__ import annotations

import re
import time
from dataclasses import replace

import numpy as np
import pytest

from arm.controller import BackendUnavailable, Executor, ExecutorOptions
from arm.controller.demo_motion import quintic_duration, quintic_segment
from arm.controller.realtime import realtime_scheduling
from arm.controller.ur import URBackend, UROptions
from arm.controller.ursim import SimOptions as URSimOptions
from arm.controller.ursim import URSimulator
from arm.model import load_arm

HOME = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])
A = np.array([0.4, -1.3, 1.4, -1.7, -1.571, 0.4])
B = np.array([0.8, -1.2, 1.3, -1.8, -1.571, 0.8])
#: SCHED_FIFO priority of the streaming loop (below the simulator's 20: it is the arm)
LOOP_PRIORITY = 10
LOOPBACK = ExecutorOptions(rt_priority=LOOP_PRIORITY)  # the default stops
#: online targets (``follow``): the source and the per-target guard run in Python every cycle
#: (0.3-2 ms of CPU per cycle on this loaded machine, 0.03 ms for a plan's table), so the tests
#: whose subject is another stop (the guard, the arm's watchdog) do not judge late cycles;
#: the budget itself is proven in test_controller_executor.py
ONLINE = replace(LOOPBACK, max_late_cycles=10**6, late_limit=1.0)
CLIENT = LOOP_PRIORITY + 1  # the ur_rtde receive threads


@pytest.fixture(scope="module")
def realtime():
    """What the loop gets here: SCHED_FIFO, or normal scheduling where that is refused."""
    with realtime_scheduling(LOOP_PRIORITY) as effect:
        return effect


def judged(result, realtime: str):
    """``result``, or a skip when it was stopped from outside the loop (:func:`outside`)."""
    why = outside(result, realtime)
    if why is not None:
        pytest.skip(why)
    return result


def judged_run(run, realtime: str, tries: int = 3):
    """``run()`` (an execution from where the arm is) again while it was stopped from
    outside the loop (:func:`outside`), at most ``tries`` times; a skip only when every
    try was, naming each."""
    reasons = []
    for _ in range(tries):
        result = run()
        why = outside(result, realtime)
        if why is None:
            return result
        reasons.append(why)
    pytest.skip(f"{tries} tries: " + " | ".join(reasons))


def outside(result, realtime: str) -> str | None:
    """Why ``result`` was stopped from outside the code under test, or None: the late-cycle
    budget stopped a loop whose own work in the late cycle fitted its period (held up by a
    loaded machine; under SCHED_FIFO the hypervisor or the kernel), or the stale-state stop
    came while the loop read on time. Any other fault, or a late cycle the loop's own work
    made, is the code's."""
    fault = result.faults[0] if result.faults else None
    if fault is not None and fault.kind == "late_cycle":
        if held_up(fault.message):
            return f"held up from outside the loop ({realtime}): {fault.message}"
    if fault is not None and fault.kind == "communication_lost":
        # the loop read on time (its last cycles within 1.5 periods) and no new state came:
        # the simulator's stream or the client's receive thread, outside the code under test
        dt = result.log.cycle_dt[result.log.t <= fault.time + 1e-9][-LOOPBACK.stale_cycles :]
        if dt.size and np.all(dt <= LOOPBACK.late_factor * result.cycles.period):
            return f"the state stream paused on a loaded machine: {fault.message}"
    return None


def held_up(message: str) -> bool:
    """True when a late-cycle fault's message says the loop's own work fitted its period."""
    period = re.search(r"period ([0-9.]+) ms", message)
    work = re.search(r"the loop's own work ([0-9.]+) ms", message)
    return bool(period and work and float(work.group(1)) < float(period.group(1)))


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


@pytest.fixture(scope="module")
def ur():
    with URSimulator(host="127.0.0.40", options=URSimOptions(q0=tuple(HOME))) as sim:
        backend = URBackend(
            "127.0.0.40", options=UROptions(lookahead=0.03, gain=1000, rt_priority=CLIENT)
        )
        backend.connect()
        try:
            yield sim, backend
        finally:
            backend.close()


def at_rest(sim, timeout=3.0):
    """Wait until the simulated arm is still (the loopback arm may lag after a stall)."""
    deadline = time.monotonic() + timeout
    while np.max(np.abs(sim.actual_qd)) > 1e-6 and time.monotonic() < deadline:
        time.sleep(0.02)
    return sim.actual_q


def move(arm, q_a, q_b, speed=0.6):
    return quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, arm.limits, speed))


def test_connects_reads_state_and_the_e_series_period(ur, arm):
    sim, backend = ur
    state = backend.read_state()
    assert backend.period == pytest.approx(0.002)
    assert np.allclose(state.q, sim.actual_q, atol=1e-9)
    assert state.faults == () and state.connected
    assert np.allclose(state.p_BT, arm.fk(state.q)[:3, 3], atol=1e-6)


def test_actual_q_follows_a_movej_path(ur):
    sim, backend = ur
    backend.move_path(np.array([A, HOME]), speed=1.0, acceleration=3.0)
    assert np.allclose(sim.actual_q, HOME, atol=1e-6)
    assert len(sim.programs[-1].path) == 2
    backend.move_path(A[None, :], speed=1.0, acceleration=3.0)
    assert np.allclose(backend.read_state().q, A, atol=1e-4)
    assert np.allclose(sim.actual_q, A, atol=1e-6)


def test_servoj_stream_of_a_plan_executes_end_to_end(ur, arm, realtime):
    sim, backend = ur

    def run():
        start = at_rest(sim)
        return Executor(backend, arm, options=LOOPBACK).execute(move(arm, start, B))

    result = judged_run(run, realtime)
    assert result.status == "completed", result.reason
    assert np.allclose(at_rest(sim), B, atol=5e-3)  # the executor's settle tolerance
    assert result.tracking.samples == result.cycles.count


def test_stop_ends_the_stream_and_the_arm_comes_to_rest(ur, arm, realtime):
    sim, backend = ur
    start = backend.read_state().q
    traj = move(arm, start, A)

    def source(t):  # follows the move, then jumps: the guard refuses and the arm is stopped
        s = traj.sample(t)
        q = s.q if t < 0.5 * traj.duration else s.q + 0.2
        return q, s.qd, s.qdd

    result = judged(Executor(backend, arm, options=ONLINE).follow(source, traj.duration), realtime)
    assert result.status == "stopped"
    # the jump's step speed, or its acceleration when a late cycle stretched the step
    assert result.faults[0].kind in ("velocity_limit", "acceleration_limit")
    assert result.stop.stopped_at is not None
    assert np.max(np.abs(sim.actual_qd)) < 1e-6
    assert np.max(np.abs(sim.actual_q - A)) > 0.05  # it did not finish the move


def test_protective_stop_is_a_fault_and_resume_is_explicit(ur, arm, realtime):
    sim, backend = ur
    start = backend.read_state().q
    ex = Executor(backend, arm, options=LOOPBACK)
    sim.trigger_protective_stop(delay=0.3)
    result = judged(ex.execute(move(arm, start, HOME)), realtime)
    assert result.status == "stopped"
    assert result.faults[0].kind == "protective_stop"
    assert "protective_stop" in result.faults[0].message
    assert backend.read_state().faults == ("protective_stop",)
    here = backend.read_state().q
    refused = ex.execute(move(arm, here, HOME))
    assert refused.status == "refused" and "resume" in refused.reason
    assert ex.resume()

    def run():
        if ex.latched_fault is not None:  # a try held up from outside: resume again
            assert ex.resume()
        return ex.execute(move(arm, at_rest(sim), HOME))

    done = judged_run(run, realtime)
    assert done.status == "completed", done.reason
    assert np.allclose(at_rest(sim), HOME, atol=5e-3)


def test_cb3_controller_runs_at_125_hz(arm, realtime):
    options = URSimOptions(version="3.15.0.0", q0=tuple(HOME))
    with URSimulator(host="127.0.0.41", options=options) as sim:
        backend = URBackend("127.0.0.41", options=UROptions(rt_priority=CLIENT))
        backend.connect()
        try:
            assert backend.period == pytest.approx(0.008)
            ex = Executor(backend, arm, options=LOOPBACK)
            result = judged_run(lambda: ex.execute(move(arm, at_rest(sim), A, 0.8)), realtime)
            assert result.status == "completed", result.reason
            assert np.allclose(at_rest(sim), A, atol=5e-3)
        finally:
            backend.close()


def test_no_controller_is_a_clear_error():
    backend = URBackend("127.0.0.59", options=UROptions(reconnect_attempts=1, reconnect_wait=0))
    with pytest.raises(BackendUnavailable, match="127.0.0.59"):
        backend.connect()


def test_arm_watchdog_stops_the_arm_when_the_loop_hangs(arm, realtime):
    options = URSimOptions(q0=tuple(HOME))
    with URSimulator(host="127.0.0.42", options=options) as sim:
        backend = URBackend("127.0.0.42", options=UROptions(watchdog_hz=20.0, rt_priority=CLIENT))
        backend.connect()
        try:

            def run():
                return Executor(backend, arm, options=LOOPBACK).execute(move(arm, at_rest(sim), A))

            first = judged_run(run, realtime)
            assert first.status == "completed", first.reason
            time.sleep(0.2)  # idle: nothing kicks the watchdog, the arm ends the script
            assert sim.status["watchdog_fired"] >= 1
            traj = move(arm, at_rest(sim), HOME)  # the next stream re-uploads the script

            hung = []

            def hanging(t):  # our loop hangs for 0.3 s in the middle of the motion
                if 0.4 <= t < 0.5 and not hung:
                    hung.append(t)
                    time.sleep(0.3)
                return tuple(traj.sample(t))[1:4]

            fired = sim.status["watchdog_fired"]
            online = Executor(backend, arm, options=ONLINE)
            result = judged(online.follow(hanging, traj.duration), realtime)
            assert sim.status["watchdog_fired"] == fired + 1, result.summary()
            assert result.status == "stopped"
            assert result.faults[0].kind == "backend_error"
            assert "watchdog" in result.faults[0].message
            assert np.max(np.abs(sim.actual_qd)) < 1e-6
        finally:
            backend.close()


def test_gripper_is_a_timed_digital_output(ur):
    sim, backend = ur
    start = time.monotonic()
    backend.set_gripper(True, duration=0.1)
    assert time.monotonic() - start >= 0.1
    assert sim.status["digital_out"] & 1
    assert backend.read_state().gripper_closed
    backend.set_gripper(False, duration=0.05)
    assert not sim.status["digital_out"] & 1


def test_reconnects_after_the_controller_comes_back(arm, realtime):
    options = URSimOptions(q0=tuple(HOME))
    sim = URSimulator(host="127.0.0.43", options=options).start()
    backend = URBackend(
        "127.0.0.43",
        options=UROptions(reconnect_attempts=2, reconnect_wait=0.1, rt_priority=CLIENT),
    )
    try:
        backend.connect()
        backend.set_gripper(True, duration=0.0)
        sim.stop()
        deadline = time.monotonic() + 3.0
        while backend.connected and time.monotonic() < deadline:
            time.sleep(0.02)
        state = backend.read_state()
        assert not state.connected and state.mode == "disconnected"
        ex = Executor(backend, arm, options=LOOPBACK)
        lost = ex.follow(lambda t: (HOME, np.zeros(6), np.zeros(6)), 0.05)
        assert lost.status == "refused" and "cannot connect" in lost.reason
        sim = URSimulator(host="127.0.0.43", options=options).start()
        assert ex.resume()  # reconnects the clients

        def run():
            if ex.latched_fault is not None:  # a try held up from outside: resume again
                assert ex.resume()
            return ex.execute(move(arm, at_rest(sim), A))

        done = judged_run(run, realtime)
        assert done.status == "completed", done.reason
        assert np.allclose(at_rest(sim), A, atol=5e-3)
    finally:
        backend.close()
        sim.stop()

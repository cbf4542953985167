"""Executor against the simulated arm: the tracking goal and each safety rule with a fault."""

from __future__ import annotations

import numpy as np
import pytest

from arm.controller import (
    Executor,
    ExecutorOptions,
    FaultInjection,
    SimOptions,
    SimulatedArm,
    Workspace,
)
from arm.controller.demo_motion import picking_motion, quintic_duration, quintic_segment
from arm.kinematics import fk_batch
from arm.model import load_arm

HOME = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])
REACH = np.array([0.9, -1.1, 1.3, -1.8, -1.571, 0.9])


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def one_move(arm, speed=0.9, q_a=HOME, q_b=REACH):
    return quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, arm.limits, speed))


def rest_time(trace, after, speed=1e-3):
    """First trace time >= after from which every joint speed stays below ``speed``."""
    t = np.array([row[0] for row in trace])
    moving = np.array([np.max(np.abs(row[2])) >= speed for row in trace])
    moving[t < after] = True
    last = np.flatnonzero(moving)
    return float(t[last[-1] + 1]) if last.size and last[-1] + 1 < len(t) else float(t[0])


def assert_stopped_in_time(sim, result):
    """The arm is at rest by detection + one period + speed / deceleration (sim's own trace)."""
    stop = result.stop
    assert stop is not None
    t_rest = rest_time(sim.trace, stop.detected_at)
    bound = stop.detected_at + sim.period + stop.speed_at_detection / stop.deceleration
    assert t_rest <= bound + 1e-9, (t_rest, bound)
    assert np.max(np.abs(sim.qd)) < 1e-3


def test_picking_motion_tracks_within_1_5_mm_on_dynamic_ur5e(arm):
    traj = picking_motion(arm.limits, speed=1.0)
    s = traj.sample(traj.sample_times(500))
    p = fk_batch(arm, s.q)[:, :3, 3]
    tcp_speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * 500
    assert np.max(np.abs(s.qd)) > 0.8 * np.pi  # > 144 deg/s of the UR5e 180 deg/s
    assert tcp_speed.max() > 1.0  # [m/s]
    # the plant is 10% heavier than the controller's model
    sim = SimulatedArm(arm, q0=traj.q_start, options=SimOptions(mode="dynamic", mass_error=0.1))
    result = Executor(sim, arm).execute(traj)
    assert result.status == "completed", result.reason
    assert result.tracking.max_tcp < 1.5e-3
    assert result.tracking.rms_tcp < result.tracking.max_tcp
    # independent recomputation of the TCP error from the log's joint values
    log = result.log
    err = np.linalg.norm(
        fk_batch(arm, log.q_ref)[:, :3, 3] - fk_batch(arm, log.q)[:, :3, 3], axis=1
    )
    assert np.isclose(err.max(), result.tracking.max_tcp, rtol=1e-9, atol=1e-12)
    assert result.duration == pytest.approx(traj.duration + 0.02, abs=0.005)
    assert len(log) == pytest.approx((traj.duration + 0.02) * 500, abs=3)


def test_cb3_rate_streams_at_125_hz(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic", period=0.008))
    result = Executor(sim, arm).execute(traj)
    assert result.ok
    assert np.allclose(np.diff(result.log.t), 0.008)
    assert result.tracking.max_joint < 1e-9  # kinematic arm, delay compensated


def test_preflight_refuses_a_too_fast_trajectory_without_moving(arm):
    fast = quintic_segment(HOME, REACH, 0.2)  # far above 180 deg/s
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm).execute(fast)
    assert result.status == "refused"
    assert "velocity" in result.reason
    assert sim.time == 0.0 and np.array_equal(sim.q, HOME)


def test_preflight_collision_check_resolution_catches_a_thin_obstacle(arm):
    traj = one_move(arm)
    seen = []

    def thin_wall(Q):  # a wall 0.011 rad wide across joint 1's path
        seen.append(Q)
        return (Q[:, 0] > 0.400) & (Q[:, 0] < 0.411)

    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm).execute(traj, collision_check=thin_wall)
    assert result.status == "refused" and "collision" in result.reason
    Q = seen[0]
    assert np.max(np.abs(np.diff(Q, axis=0))) <= 0.01
    assert len(Q) >= traj.duration * 500  # at least every control cycle
    assert sim.time == 0.0


def test_preflight_passes_collision_free_and_states_resolution(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm).execute(traj, collision_check=lambda Q: np.zeros(len(Q), bool))
    assert result.ok
    assert "every control cycle" in result.preflight.collision
    assert result.preflight.collision_step <= 0.01


def test_preflight_refuses_leaving_the_workspace_box(arm):
    traj = one_move(arm)
    p = fk_batch(arm, traj.sample(traj.sample_times(100)).q)[:, :3, 3]
    box = Workspace(p.min(axis=0) - 0.01, p.max(axis=0) - [0.0, 0.0, 0.05])
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    ex = Executor(sim, arm, options=ExecutorOptions(workspace=box))
    result = ex.execute(traj)
    assert result.status == "refused" and "workspace" in result.reason


def test_guard_stops_an_online_target_that_leaves_the_workspace(arm):
    traj = one_move(arm)
    p = fk_batch(arm, traj.sample(traj.sample_times(100)).q)[:, :3, 3]
    top = p[:, 2].min() + 0.5 * (p[:, 2].max() - p[:, 2].min())
    box = Workspace(p.min(axis=0) - 0.01, [*(p.max(axis=0)[:2] + 0.01), top])
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    sim.record = True
    ex = Executor(sim, arm, options=ExecutorOptions(workspace=box))
    result = ex.follow(lambda t: tuple(traj.sample(t)[1:4]), traj.duration)
    assert result.status == "stopped"
    assert result.faults[0].kind == "workspace_limit"
    sent = result.log.q_cmd[np.all(np.isfinite(result.log.q_cmd), axis=1)]
    assert np.all(box.contains(fk_batch(arm, sent)[:, :3, 3]))  # no bad target was sent
    assert_stopped_in_time(sim, result)


def test_guard_refuses_position_and_velocity_violations_of_online_targets(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    jump = HOME + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.05])  # 0.05 rad in 2 ms = 25 rad/s

    def step(t):
        return (HOME if t < 0.05 else jump), np.zeros(6), np.zeros(6)

    result = Executor(sim, arm).follow(step, 0.1)
    assert result.faults[0].kind == "velocity_limit"
    assert result.faults[0].time == pytest.approx(0.05 - sim.command_latency, abs=1e-9)
    assert np.allclose(sim.q, HOME)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    out = HOME.copy()
    out[2] = 3.2  # elbow limit is pi

    def ramp(t):  # 1 rad/s^2 to 1 rad/s (at 0.5 rad), then the elbow limit after 2.07 s
        q, qd = HOME.copy(), np.zeros(6)
        q[2] = min(HOME[2] + (0.5 * t * t if t < 1.0 else t - 0.5), 3.2)
        qd[2] = min(t, 1.0)
        return q, qd, np.zeros(6)

    result = Executor(sim, arm, options=ExecutorOptions(deceleration=20.0)).follow(ramp, 3.0)
    assert result.faults[0].kind == "joint_limit"
    sent = result.log.q_cmd[np.all(np.isfinite(result.log.q_cmd), axis=1)]
    assert sent[:, 2].max() <= np.pi  # the target beyond the limit was not sent
    # the stop runs on by at most one cycle at 1 rad/s plus the braking distance v^2 / 2a
    assert sim.q[2] <= np.pi + 1.0 * sim.period + 1.0**2 / (2 * 20.0) + 1e-9


@pytest.mark.parametrize("mode", ["dynamic", "kinematic"])
def test_stuck_joint_gives_tracking_error_stop_in_time(arm, mode):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode=mode))
    sim.record = True
    sim.inject(FaultInjection("stuck_joint", at=0.3, joint=1))
    ex = Executor(sim, arm)
    result = ex.execute(traj)
    assert result.status == "stopped"
    assert result.faults[0].kind == "tracking_error"
    assert 0.3 < result.faults[0].time < 0.6
    assert_stopped_in_time(sim, result)


def test_disturbance_torque_gives_tracking_error_stop(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    sim.inject(FaultInjection("disturbance", at=0.4, joint=2, magnitude=120.0, duration=0.2))
    result = Executor(sim, arm).execute(traj)
    assert result.faults[0].kind == "tracking_error"
    assert result.faults[0].time >= 0.4
    assert_stopped_in_time(sim, result)


def test_small_disturbance_is_tolerated(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    sim.inject(FaultInjection("disturbance", at=0.4, joint=2, magnitude=0.002, duration=0.1))
    result = Executor(sim, arm).execute(traj)
    assert result.ok
    assert result.tracking.max_joint == pytest.approx(0.002, rel=1e-6)


def test_a_late_cycle_longer_than_the_budget_limit_stops_at_once(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    sim.inject(FaultInjection("late_cycle", at=0.5, magnitude=0.0085))  # a 10.5 ms cycle
    result = Executor(sim, arm).execute(traj)
    assert result.faults[0].kind == "late_cycle"
    assert "10.50 ms" in result.faults[0].message and "longest tolerated 10.0 ms" in result.reason
    assert result.cycles.late == 1
    assert_stopped_in_time(sim, result)


def test_single_late_cycles_within_the_budget_run_to_the_end(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    for at in (0.1, 0.3, 0.5, 0.7, 0.9):  # five 6 ms cycles in 1 s: the budget's five
        sim.inject(FaultInjection("late_cycle", at=at, magnitude=0.004))
    result = Executor(sim, arm).execute(traj)
    assert result.status == "completed", result.reason
    assert result.cycles.late == 5
    assert np.max(np.abs(sim.q - traj.sample(traj.duration).q)) <= 5e-3


def test_one_late_cycle_more_than_the_budget_within_its_window_stops(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    for at in (0.1, 0.25, 0.4, 0.55, 0.7, 0.85):  # six within 0.75 s
        sim.inject(FaultInjection("late_cycle", at=at, magnitude=0.004))
    result = Executor(sim, arm).execute(traj)
    assert result.faults[0].kind == "late_cycle"
    assert "6 late cycles within 1 s" in result.faults[0].message
    assert result.faults[0].time == pytest.approx(0.85, abs=0.01)
    assert_stopped_in_time(sim, result)


def test_the_strict_watchdog_stops_on_the_first_late_cycle(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.inject(FaultInjection("late_cycle", at=0.5, magnitude=0.004))
    result = Executor(sim, arm, options=ExecutorOptions(max_late_cycles=0)).execute(traj)
    assert result.faults[0].kind == "late_cycle" and result.cycles.late == 1
    assert result.faults[0].time == pytest.approx(0.506, abs=1e-6)


def test_communication_loss_stops_executor_and_arm_watchdog_stops_arm(arm):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    sim.inject(FaultInjection("communication_loss", at=0.5, duration=0.3))
    result = Executor(sim, arm).execute(traj)
    assert result.faults[0].kind == "communication_lost"
    # three cycles in a row without a fresh sample (the one at 0.5 s is the last fresh one)
    assert result.faults[0].time == pytest.approx(0.5 + 3 * sim.period, abs=1e-9)
    # the loop read on time (simulated time: every cycle one period): the message says so
    assert "(the longest 2.00 ms, period 2.00 ms)" in result.faults[0].message
    # the arm, receiving nothing, stops on its own watchdog (12 ms) at its own deceleration
    t_arm, cause = sim.events.arm_stops[0]
    assert cause == "watchdog" and t_arm <= 0.5 + 0.012 + sim.period
    assert np.max(np.abs(sim.qd)) < 1e-3


@pytest.mark.parametrize("kind", ["protective_stop", "emergency_stop"])
def test_arm_stop_is_reported_latched_and_resumed_only_explicitly(arm, kind):
    traj = one_move(arm)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    sim.inject(FaultInjection(kind, at=0.4))
    ex = Executor(sim, arm)
    result = ex.execute(traj)
    assert result.status == "stopped"
    assert result.faults[0].kind == kind
    assert kind.replace("_", " ") in result.faults[0].message.replace("_", " ")
    assert "resume" in result.faults[0].message
    assert result.stop.stopped_at is not None
    assert np.max(np.abs(sim.qd)) < 1e-3
    # latched: nothing moves until resume()
    back = one_move(arm, q_a=sim.q, q_b=HOME)
    again = ex.execute(back)
    assert again.status == "refused" and "resume" in again.reason
    assert ex.resume()
    done = ex.execute(back)
    assert done.ok, done.reason
    assert np.allclose(sim.q, HOME, atol=1e-3)


def test_refuses_a_trajectory_that_starts_elsewhere(arm):
    sim = SimulatedArm(arm, q0=HOME + 0.05, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm).execute(one_move(arm))
    assert result.status == "refused" and "trajectory start" in result.reason


def test_runs_are_deterministic(arm):
    traj = one_move(arm)
    logs = []
    for _ in range(2):
        sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic", mass_error=0.1))
        logs.append(Executor(sim, arm).execute(traj).log)
    assert np.array_equal(logs[0].q, logs[1].q)


def test_a_collision_proof_decides_and_states_its_method(arm):
    from arm.controller.safety import ProofResult

    traj = one_move(arm)
    seen = []

    class Proof:
        def __init__(self, ok):
            self.ok = ok

        def prove(self, t):
            seen.append(t)
            reason = "" if self.ok else "transit [0.000, 1.000] s not proven collision-free"
            return ProofResult(self.ok, reason, "certified by the test", 7, 0.05)

    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    refused = Executor(sim, arm).execute(traj, collision_check=Proof(False))
    assert refused.status == "refused" and "not proven collision-free" in refused.reason
    assert sim.time == 0.0 and seen[0] is traj  # the whole trajectory, not samples
    passed = Executor(sim, arm).execute(traj, collision_check=Proof(True))
    assert passed.ok
    assert passed.preflight.collision == "certified by the test"
    assert passed.preflight.collision_samples == 7


def test_only_the_loop_runs_under_sched_fifo(arm):
    import os

    class Watched(SimulatedArm):
        policies: set = set()

        def init_period(self):
            self.policies.add(os.sched_getscheduler(0))
            return super().init_period()

    before = os.sched_getscheduler(0)
    sim = Watched(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm, options=ExecutorOptions(rt_priority=5)).execute(one_move(arm))
    assert result.status == "completed", result.reason
    assert os.sched_getscheduler(0) == before  # back to the thread's own policy
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(5))
    except PermissionError:
        pytest.skip("SCHED_FIFO needs a privilege this process lacks")
    os.sched_setscheduler(0, before, os.sched_param(0))
    assert Watched.policies == {os.SCHED_FIFO}  # every cycle of the loop

"""The stricter safety monitors: acceleration and jerk of commanded targets, collision checks of
online targets, the workspace cut at the scene's ground, a stop that overruns its bound, the
precomputed target table, and backend failures that become latched faults."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from arm.controller import (
    Executor,
    ExecutorOptions,
    SimOptions,
    SimulatedArm,
    Workspace,
)
from arm.controller.demo_motion import PICK_WAYPOINTS, quintic_duration, quintic_segment
from arm.controller.errors import BackendUnavailable
from arm.controller.safety import CommandGuard
from arm.controller.targets import TargetTable
from arm.kinematics import fk_batch
from arm.model import load_arm
from arm.trajectory import Trajectory

HOME = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def kinematic(arm, q0=HOME, **kw):
    return SimulatedArm(arm, q0=q0, options=SimOptions(mode="kinematic", **kw))


def test_the_table_is_the_trajectory_at_the_period_and_its_tcp(arm):
    a, b = np.asarray(PICK_WAYPOINTS[0]), np.asarray(PICK_WAYPOINTS[1])
    traj = quintic_segment(a, b, quintic_duration(b - a, arm.limits, 0.8))
    table = TargetTable(traj, arm, CommandGuard(arm), 0.002)
    k = np.arange(table.n - 1)
    assert np.allclose(table.q[:-1], traj.sample(k * 0.002).q)
    assert np.allclose(table.q[-1], b) and not table.qdd[-1].any()  # the end, held
    assert np.allclose(table.p, [arm.fk(q)[:3, 3] for q in table.q])  # Pinocchio's FK
    assert table.first_bad == table.n and table.bad is None
    assert table.index(0.0031) == 2 and table.index(1e6) == table.n - 1


def test_the_guard_refuses_a_table_row_that_accelerates_too_hard(arm):
    a_max = arm.limits.acceleration[0]
    period = 0.002
    Q = np.tile(HOME, (20, 1))
    Q[10:, 0] += np.arange(10) * 1.5 * a_max * period**2  # a velocity step at row 11
    first, bad = CommandGuard(arm).check_table(Q, np.zeros_like(Q), period)
    assert first == 11 and bad[0] == "acceleration_limit"
    assert f"{1.5 * a_max:.3f} rad/s^2" in bad[1]
    Q = np.tile(HOME, (20, 1))
    Q[10:, 0] += np.arange(10) * 0.9 * a_max * period**2  # within the limit
    assert CommandGuard(arm).check_table(Q, np.zeros_like(Q), period) == (20, None)


def test_jerk_is_checked_against_the_arm_limit_with_check_jerk(arm):
    j_max = arm.limits.jerk[1]
    period = 0.002
    t = np.arange(30) * period
    Q = np.tile(HOME, (30, 1))
    Q[:, 1] += 1.2 * j_max * t**3 / 6  # constant jerk 1.2 x the limit, acceleration small
    assert CommandGuard(arm).check_table(Q, np.zeros_like(Q), period)[1] is None
    first, bad = CommandGuard(arm, check_jerk=True).check_table(Q, np.zeros_like(Q), period)
    assert bad[0] == "jerk_limit" and first == 3
    Q[:, 1] = HOME[1] + 0.8 * j_max * t**3 / 6
    assert CommandGuard(arm, check_jerk=True).check_table(Q, np.zeros_like(Q), period)[1] is None


def test_an_online_target_that_accelerates_too_hard_is_not_sent(arm):
    sim = kinematic(arm)

    def step_in_speed(t):  # from rest to 0.5 rad/s at once: 250 rad/s^2 in one cycle
        q = HOME.copy()
        q[0] += 0.5 * max(0.0, t - 0.1)
        return q, np.zeros(6), np.zeros(6)

    result = Executor(sim, arm).follow(step_in_speed, 0.3)
    assert result.status == "stopped" and result.faults[0].kind == "acceleration_limit"
    sent = result.log.q_cmd[np.all(np.isfinite(result.log.q_cmd), axis=1)]
    assert np.allclose(sent[:, 0], HOME[0])  # nothing moved the arm


def test_online_targets_are_collision_checked(arm):
    sim = kinematic(arm)
    a, b = HOME, HOME + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = quintic_segment(a, b, quintic_duration(b - a, arm.limits, 0.5))
    wall = 0.3  # [rad]: "in collision" once joint 1 passes it
    checked = []

    def collision(Q):
        checked.append(len(Q))
        return Q[:, 0] > wall

    result = Executor(sim, arm).follow(
        lambda t: tuple(traj.sample(t)[1:4]), traj.duration, collision_check=collision
    )
    assert result.faults[0].kind == "collision"
    sent = result.log.q_cmd[np.all(np.isfinite(result.log.q_cmd), axis=1)]
    assert sent[:, 0].max() <= wall and len(checked) >= len(sent)


def test_the_default_workspace_is_cut_at_the_scene_ground(arm, tmp_path):
    from planning.commands.execute import scene_floor

    scene = tmp_path / "s.yaml"
    tilt = math.radians(10)
    scene.write_text(
        "obstacles:\n"
        "  - {type: plane, normal: [0, 0, 1], offset: -0.2}\n"
        f"  - {{type: plane, normal: [{math.sin(tilt)}, 0, {math.cos(tilt)}], offset: -0.1}}\n"
        "  - {type: plane, normal: [1, 0, 0], offset: 0.9}\n"  # a wall: not the ground
    )
    plan = tmp_path / "p.json"
    plan.write_text(
        json.dumps(
            {
                "arm": "ur5e",
                "scene": "s.yaml",
                "fruits": [
                    {
                        "id": "a",
                        "status": "planned",
                        "segments": [{"name": "hold", **Trajectory.hold(HOME, 1.0).to_dict()}],
                    }
                ],
            }
        )
    )
    from arm.controller.plan import load_plan

    floor = scene_floor(load_plan(plan))
    assert floor == pytest.approx(-0.1 / math.cos(tilt))  # the higher ground, on the z axis
    box = Workspace.around_arm(arm, floor=floor)
    assert (
        box.lower[2] == pytest.approx(floor) and box.upper[2] == -Workspace.around_arm(arm).lower[2]
    )
    # a motion whose TCP dips below that ground is refused before it moves
    low = HOME + np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0])
    assert fk_batch(arm, low)[0, 2, 3] < floor
    traj = quintic_segment(HOME, low, quintic_duration(low - HOME, arm.limits, 0.5))
    result = Executor(kinematic(arm), arm, options=ExecutorOptions(workspace=box)).execute(traj)
    assert result.status == "refused" and "workspace" in result.reason


class _SlowStop(SimulatedArm):
    """Brakes at a quarter of the deceleration it is asked for."""

    def stop(self, deceleration: float) -> None:
        super().stop(deceleration / 4)


def test_a_stop_that_overruns_its_bound_is_a_fault(arm):
    a, b = HOME, HOME + np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = quintic_segment(a, b, quintic_duration(b - a, arm.limits, 0.8))
    guard_box = Workspace.around_arm(arm)
    for kind, expect_overrun in ((SimulatedArm, False), (_SlowStop, True)):
        sim = kind(arm, q0=a, options=SimOptions(mode="kinematic"))
        stop_at = traj.duration / 2
        result = Executor(
            sim, arm, options=ExecutorOptions(workspace=guard_box, stop_timeout=5.0)
        ).follow(
            lambda t, s=stop_at: tuple(traj.sample(t)[1:4]) if t < s else (np.full(6, np.nan),) * 3,
            traj.duration,
        )
        kinds = [f.kind for f in result.faults]
        assert kinds[0] == "joint_limit"  # the NaN target
        assert ("stop_overrun" in kinds) == expect_overrun, result.summary()
        s = result.stop
        assert (s.stopped_at > s.bound) == expect_overrun


class _Unplugged(SimulatedArm):
    """Its link fails (raises) from ``fail_at`` [s] on."""

    fail_at = 0.2

    def read_state(self):
        if self.time >= self.fail_at:
            raise BackendUnavailable("link to the arm lost")
        return super().read_state()


def test_a_backend_failure_mid_stream_is_a_latched_fault_with_the_log_so_far(arm):
    a, b = HOME, HOME + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = quintic_segment(a, b, quintic_duration(b - a, arm.limits, 0.5))
    sim = _Unplugged(arm, q0=a, options=SimOptions(mode="kinematic"))
    ex = Executor(sim, arm)
    result = ex.execute(traj)
    assert result.status == "stopped"
    assert result.faults[0].kind == "backend_error" and "link to the arm lost" in result.reason
    assert result.faults[1].kind == "stop_overrun"  # the stop could not be confirmed
    assert len(result.log) == pytest.approx(0.2 / sim.period, abs=2)  # the log so far
    assert ex.latched_fault is result.faults[0]
    assert ex.execute(Trajectory.hold(sim.q, 0.1)).status == "refused"  # latched

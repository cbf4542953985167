"""A segment completes only with the arm at its end point: position and speed within the
settle tolerance within the settle time, else a ``not_settled`` fault (issue 21's defect: a
segment cut short was reported completed). Each test checks the arm's own final state (the
simulated arm's true joints, not the executor's log) against the trajectory's last sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm.controller import Executor, ExecutorOptions, FaultInjection, SimOptions, SimulatedArm
from arm.controller.backend import MODE_MOVING, ArmBackend, ArmState, BackendInfo
from arm.controller.demo_motion import quintic_duration, quintic_segment
from arm.model import load_arm

HOME = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])
REACH = np.array([0.9, -1.1, 1.3, -1.8, -1.571, 0.9])
#: the bench's timing-only options: no stop for late cycles or tracking
RELAXED = ExecutorOptions(
    max_late_cycles=10**9, late_limit=100.0, tracking_limit_joint=1e9, tracking_limit_tcp=1e9
)


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


@pytest.fixture(scope="module")
def traj(arm):
    return quintic_segment(HOME, REACH, quintic_duration(REACH - HOME, arm.limits, 0.9))


def plan_end(traj) -> np.ndarray:
    return traj.sample(traj.duration).q


def test_a_completed_segment_ends_at_the_plans_last_sample_and_at_rest(arm, traj):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    o = ExecutorOptions()
    result = Executor(sim, arm, options=o).execute(traj)
    assert result.status == "completed", result.reason
    assert np.max(np.abs(sim.q - plan_end(traj))) <= o.settle_tolerance
    assert np.max(np.abs(sim.qd)) <= o.settle_speed


def test_a_joint_stuck_short_of_the_end_is_not_completed(arm, traj):
    # joint 0 brakes 0.1 s before the end: ~9 mrad short, under the tracking limits
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.inject(FaultInjection("stuck_joint", at=traj.duration - 0.1, joint=0))
    o = ExecutorOptions()
    result = Executor(sim, arm, options=o).execute(traj)
    short = float(np.max(np.abs(sim.q - plan_end(traj))))
    assert o.settle_tolerance < short < o.tracking_limit_joint
    assert result.status == "stopped"
    assert result.faults[0].kind == "not_settled"
    assert result.faults[0].time == pytest.approx(traj.duration + o.settle_timeout, abs=0.01)
    assert f"{short:.4f} rad from it" in result.faults[0].message


def test_a_stall_past_the_settle_time_is_not_completed_even_with_relaxed_stops(arm, traj):
    # a 2 s stall mid-motion with late cycles and tracking not judged (the bench's options):
    # the next cycle is past the settle time with the arm far from the end
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.inject(FaultInjection("late_cycle", at=0.4, magnitude=2.0))
    result = Executor(sim, arm, options=RELAXED).execute(traj)
    assert np.max(np.abs(sim.q - plan_end(traj))) > 0.5  # it was cut short by far
    assert result.status == "stopped"
    assert result.faults[0].kind == "not_settled"


class CutShortProgram(ArmBackend):
    """A script-mode backend whose program reports its last row while the arm stopped at row
    ``stuck_row`` (what a monitor that trusts the row register alone would call completed)."""

    runs_programs = True
    period = 0.002
    monitor_period = 0.008
    row_lag = 0
    command_latency = 0.004

    def __init__(self, q0: np.ndarray, stuck_fraction: float):
        self.q = np.array(q0, dtype=float)
        self.stuck_fraction = stuck_fraction
        self.clock = 0.0
        self.row = -1
        self.Q = None
        self.stops = 0

    def info(self) -> BackendInfo:
        return BackendInfo("cut-short program", self.period)

    def connect(self) -> None:
        pass

    def close(self) -> None:
        pass

    def read_state(self) -> ArmState:
        return ArmState(self.clock, self.q.copy(), np.zeros(6), np.eye(4), MODE_MOVING)

    def start_table(self, Q: np.ndarray, hold: float = 0.0) -> None:
        self.Q, self.row = np.asarray(Q), -1

    def sample(self):
        n = len(self.Q)
        self.row = min(self.row + round(self.monitor_period / self.period), n)
        stuck = int(self.stuck_fraction * (n - 1))
        self.q = self.Q[min(self.row, stuck)].copy()
        # the row register runs on as if the arm followed
        return self.read_state(), self.row, self.row, True

    def init_period(self) -> float:
        return self.clock

    def wait_period(self, t_start: float) -> None:
        self.clock = t_start + self.monitor_period

    def servo(self, q, qd=None, qdd=None) -> None:
        raise AssertionError("script mode streams nothing")

    def stop(self, deceleration: float) -> None:
        self.stops += 1

    def move_path(self, path, *, speed, acceleration) -> None:
        raise AssertionError("not used")

    def set_gripper(self, closed: bool, *, duration: float) -> None:
        raise AssertionError("not used")

    def clear_faults(self) -> None:
        pass


@pytest.mark.parametrize(
    ("fraction", "kind"),
    [(0.9, "not_settled"), (0.3, "tracking_error")],  # near the end; far (a tracking error)
)
def test_script_mode_does_not_complete_a_program_that_left_the_arm_short(arm, traj, fraction, kind):
    backend = CutShortProgram(HOME, fraction)
    result = Executor(backend, arm).execute(traj)
    short = float(np.max(np.abs(backend.q - plan_end(traj))))
    assert short > ExecutorOptions().settle_tolerance
    assert result.status == "stopped", result.reason
    assert result.faults[0].kind == kind
    assert backend.stops == 1


def test_script_mode_completes_when_the_program_ends_at_the_plans_end(arm, traj):
    backend = CutShortProgram(HOME, 1.0)
    o = ExecutorOptions()
    result = Executor(backend, arm, options=o).execute(traj)
    assert result.status == "completed", result.reason
    assert np.max(np.abs(backend.q - plan_end(traj))) <= o.settle_tolerance
    assert backend.stops == 0
    assert math.isclose(result.log.q[-1][0], plan_end(traj)[0], abs_tol=o.settle_tolerance)

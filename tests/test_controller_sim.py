"""The simulated arm on its own: delay, stops, path moves, gravity, limits, gripper."""

from __future__ import annotations

import numpy as np
import pytest

from arm.controller import SimOptions, SimulatedArm
from arm.controller.motion import joint_path_profile
from arm.model import load_arm

HOME = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def run_cycles(sim, n, target=None, qd=None):
    for _ in range(n):
        t = sim.init_period()
        if target is not None:
            sim.servo(target(sim.time) if callable(target) else target, qd)
        sim.wait_period(t)


def test_kinematic_target_acts_after_the_servo_delay(arm):
    sim = SimulatedArm(
        arm, q0=HOME, options=SimOptions(mode="kinematic", servo_delay=0.004, substeps=4)
    )
    target = HOME + np.array([0.001, 0, 0, 0, 0, 0])
    sim.record = True
    run_cycles(sim, 5, target, np.zeros(6))
    times = np.array([t for t, _, _ in sim.trace])
    q1 = np.array([q[0] for _, q, _ in sim.trace])
    assert np.all(q1[times < 0.004 - 1e-9] == 0.0)
    assert np.all(q1[times >= 0.004 - 1e-9] == pytest.approx(0.001))


def test_kinematic_stop_reaches_rest_after_v_over_a_and_travels_v2_over_2a(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic", servo_delay=0.0))
    v = 1.0  # [rad/s] on joint 1
    run_cycles(sim, 100, lambda t: HOME + np.array([v * (t + 0.002), 0, 0, 0, 0, 0]))
    assert sim.qd[0] == pytest.approx(v)
    q_start, t_start = sim.q[0], sim.time
    sim.stop(5.0)
    sim.record = True
    run_cycles(sim, 200)
    rest = next(t for t, _, qd in sim.trace if np.max(np.abs(qd)) < 1e-9)
    # the kinematic arm reports the mean speed of each step: zero from the step after v / a
    h = sim.period / sim.options.substeps
    assert v / 5.0 <= rest - t_start <= v / 5.0 + h + 1e-9
    assert sim.q[0] - q_start == pytest.approx(v**2 / (2 * 5.0), rel=1e-2)
    assert sim.read_state().mode == "idle"


def test_dynamic_stop_reaches_rest_within_deceleration_time(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    w = np.array([0.8, -0.5, 0.6, 0.4, 0.3, -0.7])
    run_cycles(sim, 300, lambda t: HOME + w * (t + 0.002), w)
    speed = float(np.max(np.abs(sim.qd)))
    assert speed == pytest.approx(0.8, rel=1e-2)
    t0 = sim.time
    sim.stop(4.0)
    sim.record = True
    run_cycles(sim, 200)
    moving = [t for t, _, qd in sim.trace if np.max(np.abs(qd)) >= 1e-3]
    assert max(moving) <= t0 + speed / 4.0 + sim.period
    assert np.max(np.abs(sim.qd)) < 1e-3


def test_gravity_compensation_holds_and_weak_motors_let_the_arm_sag(arm):
    hold = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    run_cycles(hold, 250)  # 0.5 s without targets
    assert np.max(np.abs(hold.q - HOME)) < 1e-6
    weak = SimulatedArm(arm, q0=HOME, options=SimOptions(torque_limits=(1.0,) * 6))
    run_cycles(weak, 250)
    # the shoulder needs ~18 N m against gravity at this pose (m g r of the links)
    assert abs(weak.q[1] - HOME[1]) > 0.1


def test_dynamic_plant_respects_velocity_limits(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="dynamic"))
    sim.record = True
    far = HOME + np.array([2.0, 0, 0, 0, 0, 0])
    run_cycles(sim, 200, far, np.zeros(6))
    peak = max(abs(qd[0]) for _, _, qd in sim.trace)
    assert peak <= arm.limits.velocity[0] + 1e-12


def test_move_path_timing_matches_the_trapezoid_closed_form(arm):
    v, a = 1.0, 2.0
    path = np.array([HOME + [1.5, 0, 0, 0, 0, 0], HOME + [1.5, 0.1, 0, 0, 0, 0]])
    profile = joint_path_profile(np.vstack([HOME, path]), speed=v, acceleration=a)
    trapezoid = 1.5 / v + v / a  # 1.5 rad > v^2/a: cruises
    triangle = 2 * np.sqrt(0.1 / a)  # 0.1 rad < v^2/a: never reaches v
    assert profile.duration == pytest.approx(trapezoid + triangle)
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    sim.move_path(path, speed=v, acceleration=a)
    assert np.allclose(sim.q, path[-1], atol=1e-9)
    assert sim.time == pytest.approx(profile.duration, abs=sim.period)
    assert sim.read_state().mode == "idle"


def test_gripper_is_a_timed_output(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    sim.set_gripper(True, duration=0.25)
    assert sim.read_state().gripper_closed
    assert sim.time == pytest.approx(0.25)
    sim.set_gripper(False, duration=0.1)
    assert not sim.read_state().gripper_closed
    assert [closed for _, closed in sim.events.gripper] == [True, False]


def test_mass_error_changes_the_plant_not_the_model(arm):
    sim = SimulatedArm(arm, q0=HOME, options=SimOptions(mass_error=0.5))
    run_cycles(sim, 50)
    # gravity is compensated with the nominal model: the 50% heavier arm sags a little
    assert 1e-4 < np.max(np.abs(sim.q - HOME)) < 0.05


def test_sim_arm_refuses_a_start_outside_the_limits():
    from arm.errors import InvalidInput

    # before: a start in degrees (-89.95 "rad" at joint 1) was accepted
    with pytest.raises(InvalidInput) as caught:
        SimulatedArm("ur5e", q0=np.degrees([0.0, -1.57, 1.57, 0.0, 0.0, 0.0]))
    assert str(caught.value) == (
        f"q0[1]: got {float(np.degrees(-1.57))!r}, expected a start within the joint limits [rad]"
    )


@pytest.mark.parametrize(
    ("name", "value"), [("natural_frequency", -1.0), ("damping_ratio", float("nan"))]
)
def test_sim_arm_refuses_a_controller_that_cannot_track(name, value):
    from arm.errors import InvalidInput

    # before: accepted (a negative bandwidth gives an unstable plant, NaN gains NaN torques)
    with pytest.raises(InvalidInput) as caught:
        SimulatedArm("ur5e", options=SimOptions(**{name: value}))
    assert str(caught.value) == f"sim.{name}: got {value!r}, expected a positive number"


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"max_late_cycles": -1}, "executor.max_late_cycles: got -1, expected an integer >= 0"),
        ({"stale_cycles": 0}, "executor.stale_cycles: got 0, expected an integer >= 1"),
        ({"workspace": [[-1, -1, -1], [1, 1, 1]]}, "executor.workspace: got [[-1, -1, -1], [1, 1,"),
    ],
)
def test_executor_options_name_the_bad_field(options, message):
    from arm.controller import ExecutorOptions
    from arm.errors import InvalidInput

    # before: all three were accepted (the CLI checked its flags, the library did not)
    with pytest.raises(InvalidInput) as caught:
        ExecutorOptions(**options)
    assert str(caught.value).startswith(message)

"""toppra retiming and ruckig jerk-limited motion: verified, exact at the ends, near optimal."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import (
    JerkLimitedFollower,
    ToppraOptions,
    Trajectory,
    quintic_point_to_point,
    ruckig_point_to_point,
    ruckig_through,
    toppra_retime,
    verify_trajectory,
)

DEG = np.pi / 180


def ur5e_limits(jerk: bool = False) -> JointLimits:
    lower = -2 * np.pi * np.ones(6)
    upper = 2 * np.pi * np.ones(6)
    lower[2], upper[2] = -np.pi, np.pi
    return JointLimits(
        lower,
        upper,
        np.pi * np.ones(6),
        400 * DEG * np.ones(6),
        4000 * DEG * np.ones(6) if jerk else None,
    )


def straight_line_bound(q0, q1, limits) -> float:
    """Time-optimal rest-to-rest duration along the straight line q0 -> q1 (closed form).

    On q = q0 + s (q1 - q0), s in [0, 1], the path speed is bounded by V = min v_j / |D_j| and
    the path acceleration by A = min a_j / |D_j|: bang-coast-bang in s.
    """
    d = np.abs(q1 - q0)
    moving = d > 0
    v = np.min(limits.velocity[moving] / d[moving])
    a = np.min(limits.acceleration[moving] / d[moving])
    return 1 / v + v / a if v * v / a <= 1 else 2 * np.sqrt(1 / a)


waypoint_paths = st.integers(min_value=0, max_value=2**32 - 1).flatmap(
    lambda seed: st.integers(min_value=2, max_value=8).map(
        lambda m: np.random.default_rng(seed).uniform(-2.5, 2.5, (m, 6))
    )
)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(waypoint_paths)
def test_toppra_passes_the_verifier_on_random_paths(waypoints):
    limits = ur5e_limits()
    result = toppra_retime(waypoints, limits)
    assert result.ok, result.reason
    report = verify_trajectory(result.trajectory, limits, rate_hz=2000.0)
    assert report.max_velocity_ratio <= 1 + 1e-6
    assert report.max_acceleration_ratio <= 1 + 1e-6
    traj = result.trajectory
    np.testing.assert_allclose(traj.sample(0.0).q, waypoints[0], atol=1e-9)
    np.testing.assert_allclose(traj.sample(traj.duration).q, waypoints[-1], atol=1e-9)
    np.testing.assert_allclose(traj.sample([0.0, traj.duration]).qd, 0.0, atol=1e-9)
    # The path goes through every waypoint.
    samples = traj.sample(traj.sample_times(2000.0)).q
    for q in waypoints:
        assert np.min(np.max(np.abs(samples - q), axis=1)) < 0.01


@settings(max_examples=15, deadline=None)
@given(waypoint_paths)
def test_time_optimal_never_slower_than_synchronised_quintic(waypoints):
    limits = ur5e_limits()
    q0, q1 = waypoints[0], waypoints[-1]
    toppra = toppra_retime(np.array([q0, q1]), limits).trajectory
    quintic = quintic_point_to_point(q0, q1, limits=limits)
    bound = straight_line_bound(q0, q1, limits)
    assert toppra.duration <= quintic.duration
    assert bound * (1 - 1e-9) <= toppra.duration <= bound * 1.02


def test_collinear_and_repeated_waypoints_stay_on_the_line():
    limits = ur5e_limits()
    a, b = np.array([0.0, -1.0, 0.5, 0.0, 1.0, 0.0]), np.array([1.0, 0.0, -0.5, 0.5, 1.0, -1.0])
    fractions = [0.0, 0.0, 0.2, 0.2 + 1e-12, 0.5, 0.5, 0.9, 1.0, 1.0]
    waypoints = np.array([a + f * (b - a) for f in fractions])
    result = toppra_retime(waypoints, limits)
    assert result.ok, result.reason
    assert result.info["waypoints"] == 5  # 0, 0.2, 0.5, 0.9, 1 (1e-12 apart is a repeat)
    q = result.trajectory.sample(result.trajectory.sample_times(500.0)).q
    s = (q - a) @ (b - a) / np.dot(b - a, b - a)
    off_line = q - (a + s[:, None] * (b - a))
    assert np.abs(off_line).max() < 1e-9
    assert result.trajectory.duration <= straight_line_bound(a, b, limits) * 1.02


def test_nonzero_boundary_velocity_is_kept():
    limits = ur5e_limits()
    waypoints = np.array(
        [[0.0] * 6, [0.5, 0.3, -0.2, 0.1, 0.0, 0.4], [1.0, 0.2, -0.6, 0.4, 0.2, 0.5]]
    )
    v0 = 0.3 * (waypoints[1] - waypoints[0])
    v1 = 0.2 * (waypoints[2] - waypoints[1])
    result = toppra_retime(waypoints, limits, qd_start=v0, qd_goal=v1)
    assert result.ok, result.reason
    traj = result.trajectory
    np.testing.assert_allclose(traj.sample(0.0).qd, v0, atol=1e-6)
    np.testing.assert_allclose(traj.sample(traj.duration).qd, v1, atol=1e-6)
    assert max(result.report.max_velocity_ratio, result.report.max_acceleration_ratio) <= 1 + 1e-6


def test_toppra_overshoot_without_fix_is_measured_and_removed():
    """toppra alone (its own constraints, coarse grid) overshoots; the result never does."""
    limits = ur5e_limits()
    waypoints = np.random.default_rng(7).uniform(-1, 1, (8, 6))
    plain = ToppraOptions(grid_points=40, interval_checks=0)
    result = toppra_retime(waypoints, limits, options=plain)
    assert result.info["acceleration_ratio_before"] > 1.001
    assert result.ok and result.report.max_acceleration_ratio <= 1 + 1e-6


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_toppra_round_trip_through_files_keeps_acceleration_steps(tmp_path, suffix):
    limits = ur5e_limits()
    traj = toppra_retime(np.random.default_rng(3).uniform(-1, 1, (5, 6)), limits).trajectory
    data = traj.to_dict()
    assert "qdd_before" in data
    back = Trajectory.load(traj.save(tmp_path / f"t{suffix}"))
    t = traj.sample_times(997.0)
    np.testing.assert_allclose(back.sample(t).qdd, traj.sample(t).qdd, atol=1e-9)
    assert verify_trajectory(back, limits).ok


def test_toppra_bad_input():
    limits = ur5e_limits()
    with pytest.raises(InvalidInput, match=r"^waypoints: got 'shape \(1, 6\)'"):
        toppra_retime(np.zeros((1, 6)), limits)
    with pytest.raises(InvalidInput, match=r"^waypoints\[1\]\[2\]: got 4.0, expected a joint"):
        toppra_retime([[0.0] * 6, [0, 0, 4.0, 0, 0, 0]], limits)
    with pytest.raises(InvalidInput, match=r"^grid_points: got 2"):
        ToppraOptions(grid_points=2)


jerk_cases = st.integers(min_value=0, max_value=2**32 - 1).map(np.random.default_rng)


@settings(max_examples=25, deadline=None)
@given(jerk_cases)
def test_ruckig_passes_the_verifier_with_jerk(rng):
    limits = ur5e_limits(jerk=True)
    # Ends at least 0.64 rad inside the +-pi limits: moving at half speed toward a limit needs
    # up to v^2 / 2a = 0.18 rad (plus the jerk ramp) to stop, so every case drawn is feasible
    # (at +-3 rad a start 0.14 rad from the limit cannot stop in time; the verifier rightly
    # refuses it, hypothesis found rng 215).
    q0, q1 = rng.uniform(-2.5, 2.5, (2, 6))
    v0 = rng.uniform(-0.5, 0.5, 6) * limits.velocity
    a0 = rng.uniform(-0.3, 0.3, 6) * limits.acceleration
    v1 = rng.uniform(-0.3, 0.3, 6) * limits.velocity
    result = ruckig_point_to_point(q0, q1, limits, qd_start=v0, qdd_start=a0, qd_goal=v1)
    assert result.ok, result.reason
    report = result.report
    assert max(report.max_velocity_ratio, report.max_acceleration_ratio) <= 1 + 1e-6
    assert report.max_jerk_ratio <= 1 + 1e-6
    traj = result.trajectory
    start, end = traj.sample(0.0), traj.sample(traj.duration)
    np.testing.assert_allclose(start.q, q0, atol=1e-9)
    np.testing.assert_allclose(start.qd, v0, atol=1e-9)
    np.testing.assert_allclose(start.qdd, a0, atol=1e-9)
    np.testing.assert_allclose(end.q, q1, atol=1e-8)
    np.testing.assert_allclose(end.qd, v1, atol=1e-8)


def test_ruckig_is_never_faster_than_the_acceleration_limited_bound():
    """Jerk limits cost time: ruckig's rest-to-rest motion is at least the toppra bound."""
    limits = ur5e_limits(jerk=True)
    q0, q1 = np.zeros(6), np.array([1.0, -0.5, 0.8, 0.2, -1.2, 2.0])
    result = ruckig_point_to_point(q0, q1, limits)
    assert result.ok
    assert result.trajectory.duration >= straight_line_bound(q0, q1, limits) * (1 - 1e-9)


def test_ruckig_through_stops_at_each_waypoint():
    limits = ur5e_limits(jerk=True)
    waypoints = np.array([[0.0] * 6, [0.5] * 6, [0.5] * 6, [-0.2] * 6])
    result = ruckig_through(waypoints, limits)
    assert result.ok and result.info["segments"] == 2


def test_follower_retargets_while_moving_within_limits():
    limits = ur5e_limits(jerk=True)
    follower = JerkLimitedFollower(limits, np.zeros(6), rate_hz=500.0)
    follower.set_target(np.full(6, 1.0))
    for _ in range(250):
        moving = follower.step()
    assert not moving.finished and np.abs(moving.qd).max() > 0.1
    new_goal = np.array([-0.5, 0.2, 0.3, -0.1, 0.0, 0.6])
    follower.set_target(new_goal)
    final = follower.run_until_finished(max_time=10.0)
    assert final.finished
    np.testing.assert_allclose(final.q, new_goal, atol=1e-9)
    np.testing.assert_allclose(final.qd, 0.0, atol=1e-9)
    history = follower.history()
    report = verify_trajectory(history, limits)
    assert report.ok, report.reasons
    assert report.max_jerk_ratio <= 1 + 1e-6
    assert history.duration == pytest.approx(final.t)


def test_ruckig_needs_jerk_limits():
    with pytest.raises(InvalidInput, match=r"^limits.jerk: got None, expected jerk limits"):
        ruckig_point_to_point(np.zeros(6), np.ones(6), ur5e_limits(jerk=False))


@settings(max_examples=8, deadline=None)
@given(waypoint_paths)
def test_ruckig_through_random_paths_passes_the_verifier(waypoints):
    limits = ur5e_limits(jerk=True)
    result = ruckig_through(waypoints, limits)
    assert result.ok, result.reason
    report = result.report
    worst = max(report.max_velocity_ratio, report.max_acceleration_ratio, report.max_jerk_ratio)
    assert worst <= 1 + 1e-6
    traj = result.trajectory
    np.testing.assert_allclose(traj.q_start, waypoints[0], atol=1e-9)
    np.testing.assert_allclose(traj.q_end, waypoints[-1], atol=1e-8)


def test_ruckig_refuses_a_start_that_cannot_stop_before_the_limit():
    # joint 3 at 3.0 rad moving at 1.57 rad/s toward its pi limit needs >= v^2 / 2a = 0.18 rad
    # to stop (a = 6.98 rad/s^2) but has 0.14 rad: no trajectory can stay inside
    limits = ur5e_limits(jerk=True)
    q0 = np.array([0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    v0 = np.array([0.0, 0.0, 0.5 * limits.velocity[2], 0.0, 0.0, 0.0])
    assert v0[2] ** 2 / (2 * limits.acceleration[2]) > limits.upper[2] - q0[2]
    result = ruckig_point_to_point(q0, np.zeros(6), limits, qd_start=v0)
    assert not result.ok
    assert "joint 3 position" in result.reason and "above upper limit" in result.reason

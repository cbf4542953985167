"""Cubic and quintic point-to-point profiles against their closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import (
    Trajectory,
    concatenate,
    cubic_point_to_point,
    peak_abs,
    quintic_point_to_point,
    verify_trajectory,
)


def ur5e_limits(jerk=None) -> JointLimits:
    lower = -2 * np.pi * np.ones(6)
    upper = 2 * np.pi * np.ones(6)
    lower[2], upper[2] = -np.pi, np.pi
    return JointLimits(lower, upper, 3.14159 * np.ones(6), 8.0 * np.ones(6), jerk)


Q0 = np.array([0.0, -1.2, 1.0, -0.5, 1.5, 0.0])
Q1 = np.array([1.5, -0.4, -0.8, 0.3, 1.5, -2.0])


def test_cubic_boundary_conditions_exact():
    v0 = np.array([0.1, -0.2, 0.0, 0.3, 0.0, -0.1])
    v1 = np.array([0.0, 0.2, -0.1, 0.0, 0.05, 0.0])
    traj = cubic_point_to_point(Q0, Q1, duration=2.0, qd_start=v0, qd_goal=v1)
    start, end = traj.sample(0.0), traj.sample(2.0)
    np.testing.assert_allclose(start.q, Q0, atol=1e-14)
    np.testing.assert_allclose(end.q, Q1, atol=1e-14)
    np.testing.assert_allclose(start.qd, v0, atol=1e-14)
    np.testing.assert_allclose(end.qd, v1, atol=1e-14)
    assert traj.duration == 2.0 and traj.degree == 3


def test_quintic_boundary_conditions_exact():
    v0, v1 = 0.1 * np.ones(6), -0.2 * np.ones(6)
    a0, a1 = np.linspace(-1, 1, 6), 0.5 * np.ones(6)
    traj = quintic_point_to_point(
        Q0, Q1, duration=1.7, qd_start=v0, qd_goal=v1, qdd_start=a0, qdd_goal=a1
    )
    start, end = traj.sample(0.0), traj.sample(1.7)
    for got, want in ((start.q, Q0), (end.q, Q1), (start.qd, v0), (end.qd, v1)):
        np.testing.assert_allclose(got, want, atol=1e-13)
    np.testing.assert_allclose(start.qdd, a0, atol=1e-12)
    np.testing.assert_allclose(end.qdd, a1, atol=1e-12)


def test_rest_profiles_match_textbook_peaks():
    distance, duration = Q1 - Q0, 2.0
    cubic = cubic_point_to_point(Q0, Q1, duration=duration)
    quintic = quintic_point_to_point(Q0, Q1, duration=duration)
    np.testing.assert_allclose(cubic.sample(1.0).qd, 1.5 * distance / duration, rtol=1e-12)
    np.testing.assert_allclose(quintic.sample(1.0).qd, 1.875 * distance / duration, rtol=1e-12)
    np.testing.assert_allclose(cubic.sample(0.0).qdd, 6 * distance / duration**2, rtol=1e-12)
    np.testing.assert_allclose(
        peak_abs(quintic, 2)[0], 10 / np.sqrt(3) * np.abs(distance) / duration**2, rtol=1e-9
    )


def test_cubic_acceleration_steps_at_the_ends_quintic_does_not():
    """The paper's observation (Fig. 9 vs 12), measured: the arm rests before and after."""
    duration = 2.0
    limits = ur5e_limits()
    jumps = {}
    for name, make in (("cubic", cubic_point_to_point), ("quintic", quintic_point_to_point)):
        move = make(Q0, Q1, duration=duration)
        whole = concatenate([Trajectory.hold(Q0, 0.5), move, Trajectory.hold(Q1, 0.5)])
        jumps[name] = verify_trajectory(whole, limits, rate_hz=1000.0).max_jump_qdd
    cubic_step = 6 * np.max(np.abs(Q1 - Q0)) / duration**2  # 0 -> 6 D / T^2 at the start
    assert jumps["cubic"] == pytest.approx(cubic_step, rel=1e-6)
    # A quintic's acceleration changes by at most jerk x dt between samples: 60 D / T^3 x 1 ms.
    assert jumps["quintic"] <= 60 * np.max(np.abs(Q1 - Q0)) / duration**3 * 1e-3 * 1.01
    assert jumps["quintic"] < 0.01 * jumps["cubic"]


@pytest.mark.parametrize(
    ("make", "kv", "ka"),
    [(cubic_point_to_point, 1.5, 6.0), (quintic_point_to_point, 1.875, 10 / np.sqrt(3))],
)
def test_shortest_rest_duration_touches_a_limit_never_exceeds(make, kv, ka):
    limits = ur5e_limits()
    traj = make(Q0, Q1, limits=limits)
    d = np.abs(Q1 - Q0)
    expected = np.max(np.maximum(kv * d / limits.velocity, np.sqrt(ka * d / limits.acceleration)))
    assert traj.duration == pytest.approx(expected, rel=1e-12)
    report = verify_trajectory(traj, limits)
    assert report.ok
    worst = max(report.max_velocity_ratio, report.max_acceleration_ratio)
    assert worst == pytest.approx(1.0, abs=1e-9)
    assert worst <= 1.0 + 1e-12
    assert not verify_trajectory(make(Q0, Q1, duration=0.999 * expected), limits).ok


@pytest.mark.parametrize("make", [cubic_point_to_point, quintic_point_to_point])
def test_shortest_duration_with_boundary_velocity_is_minimal(make):
    limits = ur5e_limits()
    v0 = np.array([0.5, 0.0, -0.3, 0.2, 0.0, 0.1])
    traj = make(Q0, Q1, limits=limits, qd_start=v0)
    np.testing.assert_allclose(traj.sample(0.0).qd, v0, atol=1e-12)
    report = verify_trajectory(traj, limits)
    assert report.ok
    assert max(report.max_velocity_ratio, report.max_acceleration_ratio) == pytest.approx(
        1, abs=1e-6
    )
    faster = make(Q0, Q1, duration=traj.duration * 0.999, qd_start=v0)
    assert not verify_trajectory(faster, limits).ok


def test_zero_motion_is_a_short_hold():
    traj = quintic_point_to_point(Q0, Q0, limits=ur5e_limits())
    np.testing.assert_allclose(traj.sample([0.0, traj.duration]).q, [Q0, Q0])


def test_bad_input_one_line_errors():
    limits = ur5e_limits()
    bad = Q1.copy()
    bad[1] = np.nan
    with pytest.raises(InvalidInput, match=r"^q_goal: got .*expected finite numbers"):
        quintic_point_to_point(Q0, bad, duration=1.0)
    with pytest.raises(InvalidInput, match=r"^q_goal: got .*expected a vector of 6 numbers"):
        cubic_point_to_point(Q0, Q1[:5], duration=1.0)
    outside = Q1.copy()
    outside[2] = 3.5
    with pytest.raises(
        InvalidInput, match=r"^q_goal\[2\]: got 3.5, expected a joint value within \[-3.14159"
    ):
        quintic_point_to_point(Q0, outside, limits=limits)
    for duration in (0.0, -1.0, np.nan):
        with pytest.raises(InvalidInput, match=r"^duration: got .*expected a positive duration"):
            cubic_point_to_point(Q0, Q1, duration=duration)
    with pytest.raises(InvalidInput, match=r"^duration: got None"):
        quintic_point_to_point(Q0, Q1)
    with pytest.raises(InvalidInput, match=r"^qd_start\[0\]: got 4.0, expected \|value\| <="):
        quintic_point_to_point(Q0, Q1, limits=limits, qd_start=[4.0, 0, 0, 0, 0, 0])
    with pytest.raises(
        InvalidInput, match=r"^limits.velocity\[1\]: got .*0.0.*, expected a positive"
    ):
        JointLimits(-np.ones(6), np.ones(6), [1, 0, 1, 1, 1, 1], np.ones(6))


def test_motion_shorter_than_a_sample_period_verifies():
    """A 1 urad move lasts < 1 ms: fewer samples than pieces must not look like a jump."""
    limits = ur5e_limits()
    tiny = quintic_point_to_point(Q0, Q0 + 1e-6, limits=limits)
    assert tiny.duration < 1e-3
    report = verify_trajectory(tiny, limits)
    assert report.ok, report.reasons
    assert max(report.max_velocity_ratio, report.max_acceleration_ratio) == pytest.approx(1.0)

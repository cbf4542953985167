"""Via-point paths (C2 spline, quintic segments) and LSPB, against their defining properties."""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import (
    cubic_spline,
    lspb_point_to_point,
    lspb_via,
    quintic_via,
    verify_trajectory,
)

LIMITS = JointLimits(
    -2 * np.pi * np.ones(6), 2 * np.pi * np.ones(6), np.pi * np.ones(6), 6.98 * np.ones(6)
)
WAYPOINTS = np.random.default_rng(11).uniform(-2, 2, (6, 6))


def jumps_at_knots(traj, order):
    """Largest difference of the order-th derivative across interior knots: the end of each
    piece's polynomial (evaluated from its coefficients) against the start of the next."""
    h = np.diff(traj.breaks)
    worst = 0.0
    for k in range(traj.coeffs.shape[0] - 1):
        for j in range(traj.dof):
            left = np.polynomial.Polynomial(traj.coeffs[k, :, j]).deriv(order)(h[k])
            right = np.polynomial.Polynomial(traj.coeffs[k + 1, :, j]).deriv(order)(0.0)
            worst = max(worst, abs(left - right))
    return worst


@pytest.mark.parametrize("make", [cubic_spline, quintic_via])
def test_passes_every_waypoint_with_continuous_acceleration(make):
    times = np.array([0.0, 1.0, 2.5, 3.0, 4.2, 5.0])
    traj = make(WAYPOINTS, times=times)
    np.testing.assert_allclose(traj.sample(times).q, WAYPOINTS, atol=1e-12)
    np.testing.assert_allclose(traj.sample([0.0, 5.0]).qd, 0.0, atol=1e-12)
    assert jumps_at_knots(traj, 1) < 1e-9
    assert jumps_at_knots(traj, 2) < 1e-9


def test_quintic_via_velocity_is_zero_where_a_joint_reverses():
    waypoints = np.array([[0.0], [1.0], [0.5], [0.8]])
    traj = quintic_via(waypoints, times=[0.0, 1.0, 2.0, 3.0])
    assert traj.sample(1.0).qd[0] == 0.0  # up then down
    assert traj.sample(2.0).qd[0] == 0.0  # down then up


@pytest.mark.parametrize("make", [cubic_spline, quintic_via])
def test_chosen_timing_touches_a_limit(make):
    traj = make(WAYPOINTS, limits=LIMITS)
    report = verify_trajectory(traj, LIMITS)
    assert report.ok
    worst = max(report.max_velocity_ratio, report.max_acceleration_ratio)
    assert worst == pytest.approx(1.0, abs=1e-9)


def test_lspb_point_to_point_is_a_synchronised_trapezoid():
    q0 = np.zeros(6)
    q1 = np.array([3.0, 1.0, -0.5, 0.0, 0.2, -2.0])
    traj = lspb_point_to_point(q0, q1, LIMITS)
    # Joint 1 is the slowest: cruise at pi rad/s after accelerating at 6.98 rad/s^2.
    v, a = np.pi, 6.98
    assert traj.duration == pytest.approx(3.0 / v + v / a, rel=1e-12)
    np.testing.assert_allclose(traj.q_end, q1, atol=1e-12)
    assert traj.sample(traj.duration / 2).qd[0] == pytest.approx(v, rel=1e-12)
    report = verify_trajectory(traj, LIMITS)
    assert report.ok
    # Every moving joint accelerates at its limit, and all finish together.
    accel = np.abs(traj.sample(1e-6).qdd)
    np.testing.assert_allclose(accel[q1 != 0], a, rtol=1e-12)
    with pytest.raises(InvalidInput, match=r"^duration: got 0.5, expected >= "):
        lspb_point_to_point(q0, q1, LIMITS, duration=0.5)


def test_lspb_via_within_limits_ends_exact_near_vias():
    traj = lspb_via(WAYPOINTS, LIMITS)
    report = verify_trajectory(traj, LIMITS)
    assert report.ok, report.reasons
    np.testing.assert_allclose(traj.q_end, WAYPOINTS[-1], atol=1e-9)
    np.testing.assert_allclose(traj.sample([0.0, traj.duration]).qd, 0.0, atol=1e-9)
    assert max(report.max_velocity_ratio, report.max_acceleration_ratio) == pytest.approx(1.0)


def test_via_bad_input():
    with pytest.raises(InvalidInput, match=r"^times: got .*strictly increasing"):
        cubic_spline(WAYPOINTS, times=[0, 1, 1, 2, 3, 4])
    with pytest.raises(InvalidInput, match=r"^times: got None, expected knot times"):
        quintic_via(WAYPOINTS)

"""Plots and the profile-by-name entry point."""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput, UnknownName
from arm.limits import JointLimits
from arm.trajectory import PROFILES, plan_profile, plot_trajectory, quintic_point_to_point

LIMITS = JointLimits(
    -2 * np.pi * np.ones(6),
    2 * np.pi * np.ones(6),
    np.pi * np.ones(6),
    6.98 * np.ones(6),
    69.8 * np.ones(6),
)


def test_plot_writes_a_png_and_refuses_other_names(tmp_path):
    traj = quintic_point_to_point(np.zeros(6), np.linspace(0.1, 0.6, 6), limits=LIMITS)
    path = plot_trajectory(traj, tmp_path / "q.png", limits=LIMITS)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InvalidInput, match=r"^plot: got '.*q.jpg', expected a .png file name"):
        plot_trajectory(traj, tmp_path / "q.jpg")


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_by_name_is_verified_and_rests_at_both_ends(profile):
    waypoints = np.array(
        [[0.0] * 6, [0.4, -0.2, 0.3, 0.0, 0.1, 0.2], [0.8, 0.1, -0.2, 0.3, 0.0, 0.5]]
    )
    result = plan_profile(profile, waypoints, LIMITS)
    assert result.ok, result.reason
    traj = result.trajectory
    np.testing.assert_allclose(traj.q_start, waypoints[0], atol=1e-9)
    np.testing.assert_allclose(traj.q_end, waypoints[-1], atol=1e-9)
    np.testing.assert_allclose(traj.sample([0.0, traj.duration]).qd, 0.0, atol=1e-9)
    slower = plan_profile(profile, waypoints, LIMITS, duration=traj.duration * 1.5)
    assert slower.ok and slower.trajectory.duration == pytest.approx(traj.duration * 1.5)


def test_unknown_profile_lists_the_known_ones():
    with pytest.raises(UnknownName, match=r"^profile: got 'bangbang', expected one of cubic"):
        plan_profile("bangbang", np.zeros((2, 6)), LIMITS)

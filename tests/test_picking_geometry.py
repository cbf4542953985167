"""Grasp geometry, sequencing and timing of the picking pipeline against closed forms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.limits import JointLimits
from arm.trajectory import verify_trajectory
from planning.picking import timing
from planning.picking.grasps import cone_directions, round_fruit_grasps, stem_cut_grasps
from planning.picking.gripper import GRAPE_CUTTER, Gripper
from planning.picking.sequence import move_time, order_picks, tour_cost


def _distance_point_to_line(p, origin, direction):
    v = p - origin
    return float(np.linalg.norm(v - (v @ direction) * direction))


@settings(max_examples=30, deadline=None)
@given(
    center=st.tuples(*[st.floats(-1, 1)] * 3),
    radius=st.floats(0.02, 0.06),
    nominal=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
)
def test_round_grasp_tool_z_through_fruit_centre(center, radius, nominal):
    center, nominal = np.array(center), np.array(nominal) / np.linalg.norm(nominal)
    gripper = Gripper()
    grasps = round_fruit_grasps(
        center,
        radius,
        gripper,
        nominal=nominal,
        half_angle=0.8,
        n_directions=9,
        n_rolls=3,
        standoff=0.12,
    )
    assert len(grasps) == 27
    for g in grasps:
        R = g.X_BT[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
        z, p = R[:, 2], g.X_BT[:3, 3]
        # tool z axis passes through the centre, pointing at it
        assert _distance_point_to_line(center, p, z) < 1e-9
        assert (center - p) @ z > 0
        # TCP stops gripper length + radius + surface offset before the centre
        expected = gripper.length + radius + gripper.surface_offset
        assert np.linalg.norm(center - p) == pytest.approx(expected, abs=1e-12)
        # pre-grasp: same orientation, stand-off back along the axis
        assert np.allclose(g.X_BT_pre[:3, :3], R)
        assert np.allclose(g.X_BT_pre[:3, 3], p - 0.12 * z)
        assert np.arccos(np.clip(z @ nominal, -1, 1)) <= 0.8 + 1e-9


def test_cone_directions_fill_the_cone_nominal_first():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    D = cone_directions(axis, np.radians(40), 50)
    assert np.allclose(D[0], axis)
    assert np.allclose(np.linalg.norm(D, axis=1), 1.0)
    angles = np.arccos(np.clip(D @ axis, -1, 1))
    assert angles.max() <= np.radians(40) + 1e-9
    assert np.all(np.diff(angles[1:]) >= -1e-12)  # ordered by angle from the axis
    assert angles.max() > np.radians(35)  # reaches the rim


def test_stem_cut_blade_across_stem():
    point, axis = np.array([0.6, 0.1, 0.9]), np.array([0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0, 1])
    grasps = stem_cut_grasps(
        point,
        axis,
        GRAPE_CUTTER,
        nominal=np.array([1.0, 0, 0]),
        half_angle=0.6,
        n_directions=5,
        standoff=0.1,
    )
    assert len(grasps) == 10
    for g in grasps:
        R = g.X_BT[:3, :3]
        assert abs(R[:, 2] @ axis) < 1e-12  # approach perpendicular to the stem
        assert abs(abs(R[:, 1] @ axis) - 1.0) < 1e-12  # blade plane (x, z) across the stem
        p_G = g.X_BT @ GRAPE_CUTTER.X_TG
        assert np.allclose(p_G[:3, 3], point, atol=1e-12)  # the blade at the cut point


def test_move_time_closed_form():
    limits = JointLimits(
        lower=-np.full(2, 10.0),
        upper=np.full(2, 10.0),
        velocity=np.array([2.0, 1.0]),
        acceleration=np.array([4.0, 4.0]),
    )
    # joint 1: 3 rad at v=2, a=4 -> trapezoid 3/2 + 2/4 = 2.0 s; joint 2: 0.1 rad triangle
    assert move_time(np.zeros(2), np.array([3.0, 0.1]), limits) == pytest.approx(2.0)
    # joint 2 alone: 0.16 rad < v^2/a = 0.25 -> triangle 2 sqrt(0.16 / 4) = 0.4 s
    assert move_time(np.zeros(2), np.array([0.0, 0.16]), limits) == pytest.approx(0.4)


def test_two_opt_finds_the_optimal_open_tour_on_small_instances():
    rng = np.random.default_rng(3)
    limits = JointLimits(
        lower=-np.full(6, 10.0),
        upper=np.full(6, 10.0),
        velocity=np.full(6, 3.0),
        acceleration=np.full(6, 8.0),
    )
    worse = 0
    for _ in range(15):
        Q = rng.uniform(-2, 2, size=(6, 6))
        q0 = np.zeros(6)
        start = move_time(q0[None], Q, limits)
        D = move_time(Q[:, None], Q[None], limits)
        order = order_picks(q0, Q, limits)
        assert sorted(order) == list(range(6))
        best = min(tour_cost(list(p), start, D) for p in itertools.permutations(range(6)))
        cost = tour_cost(order, start, D)
        assert cost >= best - 1e-12
        worse += cost > best * 1.10
    assert worse <= 2  # 2-opt is a heuristic: within 10 % of optimal on nearly all


UR_LIKE = JointLimits(
    lower=-np.full(6, 2 * np.pi),
    upper=np.full(6, 2 * np.pi),
    velocity=np.full(6, np.pi),
    acceleration=np.full(6, 7.0),
    jerk=np.full(6, 70.0),
)


def test_straight_quintic_closed_form_duration_and_limits():
    q0, q1 = np.zeros(6), np.array([2.0, 0, 0, 0, 0, 0])
    traj = timing.straight_quintic(q0, q1, UR_LIKE)
    # minimum-jerk peaks: 1.875 d / T, 5.7735 d / T^2, 60 d / T^3
    expected = max(1.875 * 2 / np.pi, np.sqrt(10 / np.sqrt(3) * 2 / 7.0), np.cbrt(60 * 2 / 70.0))
    assert traj.duration == pytest.approx(expected, rel=1e-12)
    report = verify_trajectory(traj, UR_LIKE)
    assert report.ok, report.reasons
    assert np.allclose(traj.q_start, q0) and np.allclose(traj.q_end, q1)
    s = traj.sample(np.array([0.0, traj.duration]))
    assert np.allclose(s.qd, 0) and np.allclose(s.qdd, 0)


def test_toppra_straight_is_the_time_optimal_trapezoid_on_the_segment():
    q0, q1 = np.zeros(6), np.array([3.0, 1.5, 0, 0, 0, 0])
    traj = timing.transit_trajectory(np.vstack([q0, q1]), UR_LIKE)
    # joint 1 limits: 3 rad at pi rad/s, 7 rad/s^2 -> 3/pi + pi/7
    assert traj.duration == pytest.approx(3 / np.pi + np.pi / 7, rel=1e-9)
    s = traj.sample(np.linspace(0, traj.duration, 101))
    direction = (q1 - q0) / np.linalg.norm(q1 - q0)
    off_line = s.q - np.outer(s.q @ direction, direction)
    assert np.abs(off_line).max() < 1e-12  # exactly on the straight segment
    assert verify_trajectory(traj, UR_LIKE, check_jerk=False).ok


def test_cartesian_trajectory_respects_speed_and_limits():
    path = np.linspace(np.zeros(6), np.array([0.1, -0.2, 0.15, 0.05, 0.0, 0.02]), 13)
    path[:, 3] += 0.01 * np.sin(np.linspace(0, np.pi, 13))
    traj = timing.cartesian_trajectory(path, 0.12, 0.3, UR_LIKE)
    assert traj.duration >= 1.875 * 0.12 / 0.3  # the TCP speed cap
    assert verify_trajectory(traj, UR_LIKE).ok
    assert np.allclose(traj.q_start, path[0]) and np.allclose(traj.q_end, path[-1])

"""Time floors of picking motions (planning.picking.floor) and the way-out term of the ranking."""

from types import SimpleNamespace

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.limits import JointLimits
from planning.picking import timing
from planning.picking.floor import motion_floor, rest_to_rest_time
from planning.picking.session import return_time


def _ruckig_time(d, v, a, j):
    """Time-optimal rest-to-rest duration from ruckig (the independent reference)."""
    otg, inp, traj = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [d]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    otg.calculate(inp, traj)
    return traj.duration


def test_hand_worked_cases():
    # trapezoid: 1 rad at 1 rad/s, 1 rad/s^2: 1 s of ramps + 1 s at speed
    assert rest_to_rest_time(1.0, 1.0, 1.0) == pytest.approx(2.0)
    # triangle: 0.25 rad: 2 sqrt(d / a)
    assert rest_to_rest_time(-0.25, 1.0, 1.0) == pytest.approx(1.0)
    # jerk-limited, neither v nor a reached: (32 d / j)^(1/3)
    assert rest_to_rest_time(0.01, 10.0, 10.0, 1.0) == pytest.approx((32 * 0.01) ** (1 / 3))
    # a reached, v not: peak p with p (p / a + a / j) = d, T = 2 (p / a + a / j)
    p = 0.5 * (np.sqrt(0.01 + 4.0) - 0.1)
    assert rest_to_rest_time(1.0, 1.0, 1.0, 10.0) == pytest.approx(2 * (p + 0.1))


@settings(max_examples=60, deadline=None)
@given(
    d=st.floats(1e-3, 6.0),
    v=st.floats(0.2, 4.0),
    a=st.floats(0.5, 15.0),
    j=st.floats(2.0, 200.0),
)
def test_jerk_floor_matches_ruckig(d, v, a, j):
    assert rest_to_rest_time(d, v, a, j) == pytest.approx(_ruckig_time(d, v, a, j), rel=1e-6)


def test_large_jerk_tends_to_the_trapezoid():
    for d in (0.05, 0.4, 2.0):
        assert rest_to_rest_time(d, 1.5, 5.0, 1e7) == pytest.approx(
            rest_to_rest_time(d, 1.5, 5.0), rel=1e-4
        )


def _limits(v=3.0, a=7.0, j=70.0, dof=3):
    return JointLimits(
        lower=[-6.0] * dof,
        upper=[6.0] * dof,
        velocity=[v] * dof,
        acceleration=[a] * dof,
        jerk=[j] * dof,
    )


def test_straight_transit_timing_is_at_its_floor():
    """Equal limits on every joint: the straight transit's synchronised trapezoid is as fast
    as the slowest joint alone, i.e. the floor (the bench's straight transits had no slack)."""
    limits = _limits()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q0, q1 = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        traj = timing.transit_trajectory(np.vstack([q0, q1]), limits)
        assert traj.duration == pytest.approx(motion_floor(q0, q1, limits, jerk=False), rel=1e-9)
        assert motion_floor(q0, q1, limits, jerk=True) >= traj.duration


def test_return_time_is_the_fastest_way_out():
    limits = _limits(v=1.0, a=1.0)
    context = SimpleNamespace(arm=SimpleNamespace(limits=limits), next_q=None)
    q_pre = np.zeros(3)
    bins = np.array([[3.0, 0.0, 0.0], [0.0, -2.0, 0.5]])
    # trapezoids: 3 rad -> 3 + 1 = 4 s; 2 rad -> 2 + 1 = 3 s
    assert return_time(context, q_pre, bins) == pytest.approx(3.0)
    assert return_time(context, q_pre, None) == 0.0
    # with the next fruit's pre-grasp at the first bin configuration, that one wins: 4 + 0 s
    # vs 3 s + (3 rad on joint 0: 4 s)
    context.next_q = bins[0]
    assert return_time(context, q_pre, bins) == pytest.approx(4.0)


def test_chain_of_trapezoids_runs_on_the_segments_at_their_floors():
    """Stopping at each waypoint: the duration is the sum of each segment's floor (closed
    form), every sample lies on the polyline, and it beats the quintic chain (jerk-bound)."""
    from arm.trajectory import verify_trajectory

    limits = _limits()
    path = np.array([[0.0, 0.0, 0.0], [0.6, -0.2, 0.1], [0.6, 0.5, 0.3], [-0.4, 0.5, 0.0]])
    traj = timing.chain_of_trapezoids(path, limits)
    floors = [
        motion_floor(a, b, limits, jerk=False) for a, b in zip(path[:-1], path[1:], strict=True)
    ]
    assert traj.duration == pytest.approx(sum(floors), rel=1e-9)
    assert traj.duration < timing.chain_of_quintics(path, limits).duration
    assert verify_trajectory(traj, limits, check_jerk=False).ok
    q = traj.sample(np.linspace(0.0, traj.duration, 400)).q
    # distance of each sample to the nearest segment of the polyline
    a, b = path[:-1], path[1:]
    ab = b - a
    s = np.clip(np.einsum("nkd,kd->nk", q[:, None] - a, ab) / np.sum(ab * ab, axis=1), 0, 1)
    gap = np.linalg.norm(q[:, None] - (a + s[..., None] * ab), axis=2).min(axis=1)
    assert gap.max() < 1e-9
    np.testing.assert_allclose(traj.sample(traj.duration).q, path[-1], atol=1e-12)


def test_direct_profile_of_a_joined_transit():
    """One joint moving, ending at speed: near the closed-form acceleration-limited time
    (accelerate to v, cruise, slow to the end velocity; the finite jerk bound adds ~1/JERK_RATE
    per corner), at the asked end velocity, and faster than toppra on the same ends."""
    from arm.trajectory import toppra_retime, verify_trajectory
    from planning.picking.join import JERK_RATE, direct_profile

    v, a, d, v_end = 3.0, 7.0, 2.5, 1.2
    limits = _limits(v=v, a=a)
    path = np.array([[0.0, 0.3, -0.2], [d, 0.3, -0.2]])
    qd = np.array([v_end, 0.0, 0.0])
    traj = direct_profile(path, limits, qd_goal=qd)
    closed = v / (2 * a) + (v - v_end) ** 2 / (2 * a * v) + d / v
    assert closed <= traj.duration <= closed + 4.0 / JERK_RATE
    end = traj.sample(traj.duration)
    np.testing.assert_allclose(end.q, path[1], atol=1e-9)
    np.testing.assert_allclose(end.qd, qd, atol=1e-6)
    assert verify_trajectory(traj, limits, check_jerk=False).ok
    # a diagonal move ending along another direction: no slower than toppra's spline
    path = np.array([[0.0, 0.0, 0.0], [1.2, -0.8, 0.4]])
    qd = np.array([0.5, 0.6, 0.0])
    old = toppra_retime(path, limits, qd_goal=qd).trajectory
    new = direct_profile(path, limits, qd_goal=qd)
    assert new.duration <= old.duration
    np.testing.assert_allclose(new.sample(new.duration).qd, qd, atol=1e-6)
    start = direct_profile(path, limits, qd_start=qd)
    np.testing.assert_allclose(start.sample(0.0).qd, qd, atol=1e-6)
    np.testing.assert_allclose(start.sample(start.duration).qd, 0.0, atol=1e-6)

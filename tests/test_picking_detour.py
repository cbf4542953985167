"""One-waypoint detours around a blocked straight transit: via points free, cheapest first,
and on the real arm a certified detour that is faster than the corner path found without it."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import segment_meets_box

from arm.model import load_arm
from arm.trajectory import verify_trajectory
from planning.picking import stages
from planning.picking.checking import certify_trajectory, make_checker
from planning.picking.context import PickContext
from planning.picking.detour import detour_candidates
from planning.picking.gripper import Gripper
from planning.picking.shorten import path_cost
from planning.scene import Scene, cylinder, plane


class Box:
    """Joint-space stand-in: an axis-aligned box of forbidden configurations (closed form)."""

    def __init__(self, lo, hi):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)

    def in_collision_batch(self, Q):
        Q = np.atleast_2d(Q)
        return np.all((Q >= self.lo) & (Q <= self.hi), axis=1)

    def segment_hits(self, a, b) -> bool:
        """Slab test: does the segment a -> b meet the box."""
        return segment_meets_box(a, b, self.lo, self.hi)


VMAX = np.array([1.0, 2.0])


def test_detours_around_a_box_have_free_vias_cheapest_first_and_one_is_free():
    box = Box([0.8, -0.3], [1.2, 0.3])
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    assert box.segment_hits(a, b)
    paths = detour_candidates(box, a, b, 0.4, VMAX, seed=1)
    assert 0 < len(paths) <= 6
    costs = [path_cost(p, VMAX) for p in paths]
    assert costs == sorted(costs)
    for p in paths:
        assert p.shape == (3, 2)
        assert np.array_equal(p[0], a) and np.array_equal(p[-1], b)
        assert not box.in_collision_batch(p[1][None])[0]
    segments = [list(zip(p[:-1], p[1:], strict=True)) for p in paths]
    free = [
        p
        for p, seg in zip(paths, segments, strict=True)
        if not any(box.segment_hits(u, v) for u, v in seg)
    ]
    assert free  # one at least clears the box (slab test, independent of the probes)
    # closed-form lower bound: any path from a to b moves joint 0 by 2 rad at 1 rad/s
    assert path_cost(free[0], VMAX) >= 2.0 - 1e-9
    assert path_cost(free[0], VMAX) < 3.0  # a detour near the box, not a wide wander
    # same seed, same detours
    again = detour_candidates(box, a, b, 0.4, VMAX, seed=1)
    assert all(np.array_equal(p, q) for p, q in zip(paths, again, strict=True))


def test_vias_outside_the_joint_limits_are_dropped():
    box = Box([0.8, -0.3], [1.2, 0.3])
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    lo, hi = np.array([-5.0, -0.2]), np.array([5.0, 0.2])  # no room around the box in q1
    assert detour_candidates(box, a, b, 0.5, VMAX, lower=lo, upper=hi) == []


Q_A = np.array([-0.9, -1.6, 1.4, -1.4, -1.57, 0.0])
Q_B = np.array([0.9, -1.6, 1.4, -1.4, -1.57, 0.0])


def _pole_scene(arm) -> Scene:
    """A pole where the TCP passes halfway along the straight base swing Q_A -> Q_B."""
    X = np.eye(4)
    X[:3, 3] = arm.fk((Q_A + Q_B) / 2)[:3, 3]
    return Scene([plane("ground", [0, 0, 1], -0.3), cylinder("pole", 0.05, 0.3, X)], [])


@pytest.fixture(scope="module")
def pole():
    arm = load_arm("ur5e")
    return PickContext(arm, _pole_scene(arm), Gripper())


def test_blocked_swing_takes_a_certified_detour_faster_than_the_old_corner_path(pole, monkeypatch):
    checker = pole.free_checker()
    assert not checker.certify_edge(Q_A, Q_B).ok  # the straight swing hits the pole
    fast = stages.plan_transit(pole, checker, Q_A, Q_B)
    monkeypatch.setattr(stages, "DETOURS", False)
    old = stages.plan_transit(pole, checker, Q_A, Q_B)
    monkeypatch.undo()
    assert fast.ok and old.ok
    assert fast.path.shape[0] == 3  # one via point
    assert fast.trajectory.duration < old.trajectory.duration - 0.1
    # floor: the base joint's time-optimal rest-to-rest move over 1.8 rad (closed form)
    v, a = pole.limits.velocity[0], pole.limits.acceleration[0]
    floor = 1.8 / v + v / a if 1.8 > v * v / a else 2 * np.sqrt(1.8 / a)
    assert fast.trajectory.duration >= floor - 1e-6
    traj = fast.trajectory
    assert np.allclose(traj.q_start, Q_A) and np.allclose(traj.q_end, Q_B)
    # independent checks: an independently built checker of the same scene proves the path and
    # the timed curve free, and the verifier passes it at 1 kHz against the arm's own limits
    fresh = make_checker(
        pole.arm, _pole_scene(pole.arm), attached=pole.attached_geometry(), allowed=()
    )
    assert fresh is not checker
    assert fresh.certify_path(fast.path).ok
    assert certify_trajectory(fresh, traj, 0.005).ok
    assert verify_trajectory(traj, pole.arm.limits, rate_hz=1000.0, check_jerk=False).ok


@pytest.mark.parametrize("seed", range(4))
def test_probing_in_rounds_matches_probing_every_point_at_once(seed):
    from planning.picking.detour import PROBES, _coarse_to_fine, _samples_free

    assert sorted(_coarse_to_fine(PROBES)) == list(range(PROBES))
    rng = np.random.default_rng(seed)
    box = Box([0.8, -0.3], [1.2, 0.3])
    paths = [
        np.array([[0.0, 0.0], rng.uniform([0.0, -1.0], [2.0, 1.0]), [2.0, 0.0]]) for _ in range(40)
    ]
    u = np.linspace(0.0, 1.0, PROBES + 2)[1:-1, None]
    every = [
        not any(
            box.in_collision_batch(a + u * (b - a)).any()
            for a, b in zip(p[:-1], p[1:], strict=True)
        )
        for p in paths
    ]
    assert list(_samples_free(box, paths)) == every
    assert 0 < sum(every) < len(paths)  # both outcomes occur

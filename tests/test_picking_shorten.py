"""Time-metric shortening of transit paths: ends kept, every edge free, never costlier, and on
the real arm never slower than the original path under the same timing and checks."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import segment_meets_box

from arm.model import load_arm
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.shorten import ShortenOptions, path_cost, shorten_path
from planning.picking.stages import time_path, time_shortened
from planning.scene import Scene, cylinder, plane


class BoxChecker:
    """Joint-space stand-in: an axis-aligned box of forbidden configurations.

    An edge is free when the segment misses the box (slab test, closed form); every
    certify_edge call is counted.
    """

    def __init__(self, lo, hi):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.calls = 0

    def hits(self, a, b) -> bool:
        return segment_meets_box(a, b, self.lo, self.hi)

    def certify_edge(self, a, b, **_):
        self.calls += 1

        class R:
            ok = not self.hits(np.asarray(a), np.asarray(b))

        return R()


VMAX = np.array([1.0, 2.0])


def test_free_space_zigzag_becomes_the_straight_segment():
    path = np.array([[0.0, 0.0], [0.5, 1.0], [1.0, -1.0], [1.5, 1.0], [2.0, 0.4]])
    out = shorten_path(BoxChecker([10, 10], [11, 11]), path, VMAX)
    assert np.array_equal(out, path[[0, -1]])
    # closed form: the slowest joint decides, 2.0 rad at 1 rad/s
    assert path_cost(out, VMAX) == pytest.approx(max(2.0 / 1.0, 0.4 / 2.0))


def test_detour_around_a_box_keeps_ends_frees_every_edge_and_costs_less():
    box = BoxChecker([0.8, -0.5], [1.2, 0.5])
    # a wide, wandering detour around the box (every edge free)
    path = np.array(
        [[0.0, 0.0], [0.2, 1.5], [0.6, 2.0], [1.0, 2.2], [1.4, 2.0], [1.8, 1.5], [2.0, 0.0]]
    )
    assert not any(box.hits(a, b) for a, b in zip(path[:-1], path[1:], strict=True))
    assert box.hits(path[0], path[-1])  # the straight segment is blocked
    out = shorten_path(box, path, VMAX, ShortenOptions(tries=40))
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    assert not any(box.hits(a, b) for a, b in zip(out[:-1], out[1:], strict=True))
    assert path_cost(out, VMAX) < path_cost(path, VMAX) - 0.1
    # lower bound: any free path must pass a point with q0 = 0.8 or 1.2 and |q1| >= 0.5 ...
    # at least the straight cost of 2 rad on joint 0
    assert path_cost(out, VMAX) >= 2.0 - 1e-9


def test_same_seed_same_path_and_two_point_paths_untouched():
    box = BoxChecker([0.8, -0.5], [1.2, 0.5])
    path = np.array([[0.0, 0.0], [0.3, 1.2], [1.0, 1.6], [1.7, 1.2], [2.0, 0.0]])
    a = shorten_path(box, path, VMAX, ShortenOptions(seed=3))
    b = shorten_path(box, path, VMAX, ShortenOptions(seed=3))
    assert np.array_equal(a, b)
    straight = path[[0, -1]]
    calls = box.calls
    assert np.array_equal(shorten_path(box, straight, VMAX), straight)
    assert box.calls == calls  # nothing to certify


@pytest.fixture(scope="module")
def context():
    arm = load_arm("ur5e")
    X = np.eye(4)
    X[:3, 3] = [0.95, -0.35, 0.5]
    scene = Scene([plane("ground", [0, 0, 1], -0.3), cylinder("trunk", 0.08, 1.6, X)], [])
    return PickContext(arm, scene, Gripper())


def test_shortened_transit_is_certified_and_never_slower(context):
    checker = context.free_checker()
    q_a = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])
    q_b = np.array([0.8, -1.3, 1.2, -1.5, -1.57, 0.3])
    # a detour through two needless waypoints (e.g. a planner path before shortcutting)
    path = np.array(
        [q_a, q_a + [0.4, -0.3, 0.2, 0.3, 0.2, -0.3], q_b + [0.3, 0.2, -0.3, 0, 0.1, 0], q_b]
    )
    assert checker.certify_path(path).ok
    original = time_path(context, checker, path)
    short = time_shortened(context, checker, path)
    assert original.ok and short.ok
    assert short.trajectory.duration <= original.trajectory.duration + 1e-12
    assert short.trajectory.duration < 0.9 * original.trajectory.duration  # detour dropped
    assert checker.certify_path(short.path).ok
    assert np.allclose(short.trajectory.q_start, q_a) and np.allclose(short.trajectory.q_end, q_b)
    # the trajectory itself is certified densely (independently of the timing's own check)
    t = np.linspace(0.0, short.trajectory.duration, 400)
    assert checker.certify_path(short.trajectory.sample(t).q).ok


def _ranked_state(context, fruit):
    from planning.picking.stage import PickState
    from planning.picking.stages import GraspCandidates, PreGraspIK

    q0 = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])
    state = PickState(q_start=q0, fruit_id=fruit.id)
    assert GraspCandidates(fruit).run(context, state).ok
    assert PreGraspIK(fruit).run(context, state).ok
    assert len(state.options) >= 2
    return state


def test_approach_prefers_an_option_with_a_straight_transit(monkeypatch):
    import planning.picking.stages as stages
    from planning.scene import Fruit

    arm = load_arm("ur5e")
    fruit = Fruit("a", "apple", np.array([0.55, 0.35, 0.55]), 0.04)
    X = np.eye(4)
    X[:3, 3] = [0.95, -0.35, 0.5]
    scene = Scene([plane("ground", [0, 0, 1], -0.3), cylinder("trunk", 0.08, 1.6, X)], [fruit])
    ctx = PickContext(arm, scene, Gripper())
    # every straight transit blocked: the first option with a free approach, as before
    monkeypatch.setattr(stages, "_straight_free", lambda c, a, b: False)
    state = _ranked_state(ctx, fruit)
    assert stages.Approach(fruit).run(ctx, state).ok
    first = state.chosen
    assert first is state.options[0]
    # the first option's straight transit blocked, the others free: the next option is used
    blocked = first.q_pre.copy()
    monkeypatch.setattr(stages, "_straight_free", lambda c, a, b: not np.allclose(b, blocked))
    state = _ranked_state(ctx, fruit)
    assert stages.Approach(fruit).run(ctx, state).ok
    assert not np.allclose(state.chosen.q_pre, blocked)
    assert state.chosen.cost - state.options[0].cost <= stages.DIRECT_MARGIN


def test_grazing_sampled_transit_falls_back_to_the_straight_segments(context):
    """A transit certified only through its samples must keep SAMPLED_CLEARANCE; when every
    sampled profile grazes, the motion runs exactly along the certified straight segments
    (stopping at each waypoint)."""
    from planning.picking.stages import SAMPLED_CLEARANCE

    real = context.free_checker()

    class Grazing:
        """The real certificate, with every clearance reported just under the floor."""

        def __init__(self, checker):
            self.checker = checker
            self.rates = checker.rates

        def certify_path(self, Q, **kw):
            import dataclasses

            cert = self.checker.certify_path(Q, **kw)
            low = min(cert.min_clearance, 0.5 * SAMPLED_CLEARANCE)
            return dataclasses.replace(cert, min_clearance=low)

    q_a = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])
    q_m = np.array([0.4, -1.4, 1.3, -1.5, -1.4, 0.2])
    q_b = np.array([0.8, -1.3, 1.2, -1.5, -1.57, 0.3])
    path = np.array([q_a, q_m, q_b])
    smooth = time_path(context, real, path)
    grazing = time_path(context, Grazing(real), path)
    assert smooth.ok and grazing.ok
    assert grazing.trajectory.duration > smooth.trajectory.duration
    # at rest exactly at the middle waypoint: the rest-to-rest chain along the segments
    t = np.linspace(0.0, grazing.trajectory.duration, 2001)
    s = grazing.trajectory.sample(t)
    k = int(np.argmin(np.linalg.norm(s.q - q_m, axis=1)))
    assert np.linalg.norm(s.q[k] - q_m) < 1e-3
    assert np.max(np.abs(s.qd[k])) < 0.05

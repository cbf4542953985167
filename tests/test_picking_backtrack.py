"""A pick whose motion after the grasp fails backtracks to its next grasp option."""

from __future__ import annotations

import numpy as np
import pytest

from arm.model import load_arm
from planning.picking import stages
from planning.picking.orchard import orchard_scene
from planning.picking.planner import plan_fruits
from planning.picking.stage import StageResult
from planning.picking.status import FAILED


def test_failed_place_retries_the_next_option_and_keeps_no_stale_motion(monkeypatch):
    arm = load_arm("ur5e")
    scene = orchard_scene(0, trees=1, fruits=4)
    original = stages.Transit.run
    failed: list[np.ndarray] = []

    def run(self, context, state):
        if self.name == "place" and not failed:
            failed.append(state.chosen.q_pre)  # the first place of the run fails once
            return StageResult("place", FAILED, "made to fail")
        return original(self, context, state)

    monkeypatch.setattr(stages.Transit, "run", run)
    plan, _ = plan_fruits(arm, scene, strict=False)
    assert failed, "no place was planned"
    picked = [f for f in plan.fruits if f.pick is not None and f.pick.stage("place") is not None]
    fruit = next(f for f in picked if any(s.reason == "made to fail" for s in f.pick.stages))
    assert fruit.status == "planned", fruit.reason
    chosen = fruit.pick.stage("approach").info["option"]
    assert np.max(np.abs(chosen.q_pre - failed[0])) > 1e-6  # another option
    # the segments are one continuous motion of the last attempt
    segs = fruit.segments
    for a, b in zip(segs[:-1], segs[1:], strict=True):
        assert np.allclose(a.trajectory.q_end, b.trajectory.q_start, atol=1e-9), (a.name, b.name)
    assert [s.name for s in segs][0] == "transit"
    assert np.allclose(segs[1].trajectory.q_start, chosen.q_pre, atol=1e-6)


def test_a_retreat_failing_on_three_options_is_planned_on_the_fourth(monkeypatch):
    """Motions after the grasp fail fast, so a pick tries up to MAX_MOTION_RETRIES (4) other
    options for them (bench orchard seeds 1 and 15 lost a fruit to a retreat that left the
    reach or jumped near a singularity on the 3 options tried; the 4th was free); a failing
    transit keeps MAX_TRANSIT_RETRIES (2)."""
    from planning.picking import session

    assert session.MAX_TRANSIT_RETRIES == 2 and session.MAX_MOTION_RETRIES == 4
    arm = load_arm("ur5e")
    scene = orchard_scene(0, trees=1, fruits=4)
    original = stages.PullBack.run
    failed: dict[str, list[np.ndarray]] = {}

    def run(self, context, state):
        tried = failed.setdefault(state.fruit_id, [])
        if self.name == "retreat" and len(tried) < 3:
            tried.append(state.chosen.q_pre)  # each fruit's first three retreats fail
            return StageResult("retreat", FAILED, "made to fail")
        return original(self, context, state)

    monkeypatch.setattr(stages.PullBack, "run", run)
    plan, _ = plan_fruits(arm, scene, strict=False)
    planned = [f for f in plan.fruits if f.status == "planned"]
    assert planned, [f.reason for f in plan.fruits]
    for fruit in planned:
        assert len(failed[fruit.fruit.id]) == 3
        chosen = fruit.pick.stage("approach").info["option"]
        assert all(np.max(np.abs(chosen.q_pre - q)) > 1e-6 for q in failed[fruit.fruit.id])


class _Counting:
    """A stand-in checker that counts edge certifications; configurations whose joint 1 is
    above ``wall`` collide."""

    def __init__(self, wall: float = np.inf):
        self.calls = 0
        self.wall = wall

    def in_collision_batch(self, Q):
        return np.asarray(Q)[:, 1] > self.wall

    def certify_edge(self, a, b, *, max_steps):
        from planning.collision.checker import EdgeResult

        self.calls += 1
        return EdgeResult(bool(a[0] < b[0]), 0.01)


def test_straight_segments_are_certified_once_per_checker():
    from planning.picking.context import PickContext
    from planning.picking.gripper import Gripper

    context = PickContext(load_arm("ur5e"), orchard_scene(0, trees=1, fruits=2), Gripper())
    one, other = _Counting(), _Counting()
    a, b = np.zeros(6), np.full(6, 0.5)
    assert context.certify_straight(one, a, b, 150).ok
    assert context.certify_straight(one, a, b, 150).ok
    assert not context.certify_straight(one, b, a, 150).ok  # a different segment
    assert one.calls == 2
    assert context.certify_straight(other, a, b, 150).ok and other.calls == 1
    assert context.certify_polyline(one, np.array([a, b, a]), 150) is False
    assert one.calls == 2


def test_a_segment_with_a_colliding_point_is_blocked_there_without_a_certificate():
    from planning.picking.context import PickContext
    from planning.picking.gripper import Gripper

    context = PickContext(load_arm("ur5e"), orchard_scene(0, trees=1, fruits=2), Gripper())
    checker = _Counting(wall=0.3)
    a, b = np.zeros(6), np.full(6, 0.5)
    edge = context.certify_straight(checker, a, b, 150)
    assert not edge.ok and checker.calls == 0
    # the first probe point past the wall: u > 0.6 on a 16-point grid inside (0, 1)
    u = np.linspace(0.0, 1.0, 18)[1:-1]
    assert edge.t == pytest.approx(u[u * 0.5 > 0.3][0])

"""Picking motions that do not stop where nothing requires a stop (join.py, line_timing.py)."""

from __future__ import annotations

import numpy as np
import pytest

from arm.limits import JointLimits
from arm.model import load_arm
from arm.trajectory import verify_trajectory
from planning.picking.line_timing import FIRST_MARGIN, LinePath, line_trajectory
from planning.picking.orchard import orchard_scene
from planning.picking.plan_io import plan_document
from planning.picking.planner import plan_fruits
from planning.picking.recheck import stage_spans, verify_segment


def _limits(jerk: float) -> JointLimits:
    n = 6
    return JointLimits(
        np.full(n, -6.0), np.full(n, 6.0), np.full(n, 50.0), np.full(n, 500.0), np.full(n, jerk)
    )


def test_jerk_bound_line_matches_the_closed_form():
    # a straight joint path of d rad on joint 0; only the jerk limit J binds: the time-optimal
    # rest-to-rest profile is +j, -j, -j, +j for T/4 each with T = 4 (D / (2 j))^(1/3)
    d, J = 0.4, 70.0
    path = np.zeros((11, 6))
    path[:, 0] = np.linspace(0.0, d, 11)
    limits = _limits(J)
    traj = line_trajectory(LinePath.through(path, 0.1), 100.0, limits, limits)
    j_u = FIRST_MARGIN * J / d  # the profile is planned with this share of the bound
    assert traj.duration == pytest.approx(4.0 * (1.0 / (2.0 * j_u)) ** (1 / 3), rel=1e-3)
    assert verify_trajectory(traj, limits, rate_hz=2000).ok
    ends = traj.sample([0.0, traj.duration])
    assert np.allclose(ends.q, path[[0, -1]], atol=1e-12) and np.allclose(ends.qd, 0, atol=1e-9)


def test_line_entered_at_speed_starts_with_that_velocity_and_stops():
    d, J = 0.4, 70.0
    path = np.zeros((11, 6))
    path[:, 0] = np.linspace(0.0, d, 11)
    path[:, 1] = 0.1 * np.linspace(0.0, 1.0, 11) ** 2  # a curved joint path
    limits = _limits(J)
    line = LinePath.through(path, 0.1)
    rate = 0.5 * line.max_rate(0.35, limits)  # TCP speed 0.175 m/s at the start
    moving = line_trajectory(line, 0.35, limits, limits, u_rate_start=rate)
    rest = line_trajectory(line, 0.35, limits, limits)
    start, end = moving.sample([0.0]), moving.sample([moving.duration])
    assert np.allclose(start.qd[0], rate * line.tangent(0.0), atol=1e-6)
    assert np.allclose(end.qd, 0.0, atol=1e-9)
    assert moving.duration < rest.duration  # no acceleration phase
    assert verify_trajectory(moving, limits, rate_hz=2000).ok
    # the TCP speed cap in u: rate never above speed / length
    t = np.linspace(0.0, moving.duration, 400)
    qd = moving.sample(t).qd[:, 0]
    assert np.all(qd <= 0.35 / 0.1 * line.slope[0] + 1e-9)


@pytest.fixture(scope="module")
def orchard_plan():
    arm = load_arm("ur5e")
    plan, context = plan_fruits(arm, orchard_scene(0, fruits=8), strict=False)
    doc = plan_document(
        plan, arm="ur5e", scene=None, gripper=context.gripper, held_radius=context.held_radius
    )
    return arm, plan, context, doc


def test_joined_stages_meet_at_speed_and_the_arm_rests_for_the_gripper(orchard_plan):
    arm, plan, _, doc = orchard_plan
    joined = 0
    for fruit in (f for f in doc["fruits"] if f["status"] == "planned"):
        for seg in fruit["segments"]:
            assert not verify_segment(seg, arm.limits), seg["name"]
            spans = stage_spans(seg)
            q_ends = [spans[0][1].sample([0.0]), spans[-1][1].sample([1e9])]
            for s in q_ends:  # every segment starts and ends at rest (grasp, release included)
                assert np.abs(s.qd).max() < 1e-9
            for (_, a), (_, b) in zip(spans[:-1], spans[1:], strict=True):
                joined += 1
                end, start = a.sample([a.duration]), b.sample([0])
                assert np.allclose(end.q, start.q, atol=1e-9)
                assert np.allclose(end.qd, start.qd, atol=1e-6)
                assert np.abs(end.qd).max() > 0.05  # really moving at the junction
            if seg.get("gripper"):
                assert spans[-1][0].name in ("approach", "place")
    assert joined >= 2


def test_joined_motions_are_certified_by_a_dense_exact_recheck(orchard_plan):
    arm, plan, context, _ = orchard_plan
    n = 0
    for f in plan.planned:
        for s in f.segments:
            if not s.joined:
                continue
            following = f.segments[f.segments.index(s) + 1]
            for stage in (s, following):
                checker = stage.info["checker"]
                traj = stage.trajectory
                Q = traj.sample(traj.sample_times(400.0)).q  # 2.5 ms: 4x the planner's samples
                assert checker.certify_path(Q).ok, (f.fruit.id, stage.name)
                n += 1
    assert n >= 4

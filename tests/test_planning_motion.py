"""plan_motion and cartesian_path: certified paths, dense re-checks, seeds, failures as values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, dense_hits, wall_checker

from arm.errors import InvalidInput, UnknownName
from planning.cartesian import cartesian_path
from planning.collision import CollisionChecker
from planning.mbm import DEFAULT_DIR, MeshJudge, list_problems, problems_root
from planning.motion import PlannerOptions, plan_motion


@pytest.fixture(scope="module")
def wall():
    return wall_checker()


def test_direct_edge_through_the_wall_is_refused(wall):
    cert = wall.certify_path(np.array([Q_START, Q_GOAL]))
    assert not cert.ok and "wall" in cert.reason and cert.bad_segment == 0
    assert not wall.in_collision(Q_START) and not wall.in_collision(Q_GOAL)


@pytest.mark.parametrize(
    "planner, lazy", [("rrtconnect", True), ("rrtconnect", False), ("prm", True), ("kpiece", True)]
)
def test_planned_paths_pass_the_dense_recheck(wall, planner, lazy):
    opt = PlannerOptions(planner=planner, timeout=3.0, seed=1, lazy=lazy)
    plan = plan_motion(wall, Q_START, Q_GOAL, opt)
    assert plan.status == "ok", plan.reason
    assert np.allclose(plan.path[0], Q_START) and np.allclose(plan.path[-1], Q_GOAL)
    assert wall.arm.limits.within(plan.path).all()
    assert dense_hits(wall, plan.path) == 0
    assert wall.certify_path(plan.path).ok


def test_same_seed_same_path(wall):
    opt = PlannerOptions(timeout=3.0, seed=5)
    a = plan_motion(wall, Q_START, Q_GOAL, opt)
    b = plan_motion(wall, Q_START, Q_GOAL, opt)
    assert a.ok and b.ok
    assert np.array_equal(a.path, b.path)


def test_failures_are_values_naming_the_pair(wall):
    q_low = Q_START.copy()
    q_low[1] = 0.0
    q_low[2] = 2.0  # forearm folded down through the ground
    assert wall.in_collision(q_low)
    plan = plan_motion(wall, q_low, Q_GOAL)
    assert plan.status == "start_in_collision" and "ground" in plan.reason and plan.path is None
    plan = plan_motion(wall, Q_START, np.array([q_low, q_low]))
    assert plan.status == "goal_in_collision" and "ground" in plan.reason
    plan = plan_motion(wall, Q_START, np.array([q_low, Q_GOAL]))  # a goal set: one is free
    assert plan.ok and plan.goal_index == 1
    with pytest.raises(UnknownName, match="planner"):
        plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(planner="astar"))


def test_goals_in_degrees_are_refused_naming_the_slip(wall):
    lo, hi = wall.arm.limits.lower, wall.arm.limits.upper
    in_degrees = np.degrees(Q_GOAL)  # joint 2 at -68.8 "rad", far outside its limits
    assert not wall.arm.limits.within(in_degrees) and wall.arm.limits.within(Q_GOAL)
    with pytest.raises(InvalidInput, match=r"goal\[1\].*look like degrees"):
        plan_motion(wall, Q_START, in_degrees)
    with pytest.raises(InvalidInput, match=r"q_start\[1\].*look like degrees"):
        plan_motion(wall, np.degrees(Q_START), Q_GOAL)
    # a goal merely past a limit stays a returned failure, though it would fit read as degrees
    beyond = Q_GOAL.copy()
    beyond[2] = hi[2] + 0.2
    assert np.all((np.radians(beyond) >= lo) & (np.radians(beyond) <= hi))
    plan = plan_motion(wall, Q_START, beyond)
    assert plan.status == "goal_in_collision" and "outside the joint limits" in plan.reason


def test_cartesian_line_stays_on_the_line(wall):
    arm = wall.arm
    q0 = np.array([0.4, -1.4, 1.6, -1.8, -1.57, 0.3])
    X0 = arm.fk(q0)
    X1 = X0.copy()
    X1[:3, 3] += (0.0, 0.0, 0.12)
    plan = cartesian_path(wall, q0, X1, step=0.01)
    assert plan.status == "ok", plan.reason
    p = np.array([arm.fk(q)[:3, 3] for q in plan.path])
    assert np.abs(p[:, :2] - X0[:2, 3]).max() < 1e-4  # x, y fixed: a vertical line
    assert np.all(np.diff(p[:, 2]) > 0)
    assert np.allclose(arm.fk(plan.path[-1]), X1, atol=1e-4)
    assert np.abs(np.diff(plan.path, axis=0)).max() < 0.2  # continuous joints


def test_cartesian_line_into_the_ground_is_blocked(wall):
    arm = wall.arm
    q0 = np.array([0.4, -1.4, 1.6, -1.8, -1.57, 0.3])
    X1 = arm.fk(q0)
    X1[2, 3] = -0.3
    plan = cartesian_path(wall, q0, X1, step=0.01)
    assert plan.status in ("no_solution", "goal_in_collision") and "ground" in plan.reason


@pytest.mark.skipif(not (DEFAULT_DIR / "problems.tar.bz2").exists(), reason="MBM data absent")
def test_mbm_problem_path_passes_the_coal_mesh_recheck():
    from arm.model import load_arm
    from planning.moveit_import import load_moveit_request, load_moveit_scene

    urdf = DEFAULT_DIR / "ur5.urdf"
    arm = load_arm(urdf)
    problem = list_problems(problems_root(), ["table_pick"], 1)[0]
    scene = load_moveit_scene(problem.scene)
    q0, q1 = load_moveit_request(problem.request, arm.joint_names)
    judge = MeshJudge(Path(urdf), urdf.with_suffix(".srdf"), arm, scene)
    assert not judge.in_collision(q0) and not judge.in_collision(q1)
    checker = CollisionChecker(arm, scene)
    rng = np.random.default_rng(2)
    Q = q0 + rng.normal(0, 0.4, (60, 6))
    assert [checker.in_collision(q) for q in Q] == [judge.in_collision(q) for q in Q]
    plan = plan_motion(checker, q0, q1, PlannerOptions(timeout=10.0))
    assert plan.status == "ok", plan.reason
    assert judge.first_hit(plan.path, 0.002) == -1

"""Balanced turns of the spheres search (a tree much larger than the other gives it its
turns): paths stay sound under independent re-checks, and the same seed gives the same path."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, dense_hits, wall_checker

from planning.collision import CollisionChecker
from planning.collision.sphere_rrt import NSTAT, sphere_rrtc_solve, warm_up
from planning.mbm import DEFAULT_DIR, MeshJudge, list_problems, problems_root
from planning.motion import PlannerOptions, plan_motion


@pytest.fixture(scope="module")
def wall():
    checker = wall_checker()
    warm_up(checker)
    return checker


def _solve(checker, balance: float, seed: int):
    stats = np.zeros(NSTAT, np.int64)
    path, k, status = sphere_rrtc_solve(
        checker,
        Q_START,
        Q_GOAL[None],
        seed=seed,
        step=1.0,
        deadline=time.perf_counter() + 20.0,
        stats=stats,
        balance=balance,
    )
    return path, status, stats


@pytest.mark.parametrize("balance", [0.0, 2.0])
def test_search_paths_pass_the_dense_exact_recheck_with_and_without_balance(wall, balance):
    path, status, _ = _solve(wall, balance, seed=5)
    assert status == "ok"
    assert np.allclose(path[0], Q_START) and np.allclose(path[-1], Q_GOAL)
    assert dense_hits(wall, path) == 0  # FCL states every 2 mrad, independent of the covers


def test_balanced_search_same_seed_same_path(wall):
    a, _, sa = _solve(wall, 2.0, seed=9)
    b, _, sb = _solve(wall, 2.0, seed=9)
    assert np.array_equal(a, b) and np.array_equal(sa, sb)


@pytest.mark.skipif(not (DEFAULT_DIR / "problems.tar.bz2").exists(), reason="MBM data absent")
def test_cage_goal_is_reached_and_the_path_passes_the_coal_mesh_recheck():
    """MBM cage problem 3: the goal grasps a cube inside a cage (strict turns left the goal
    tree at ~15 nodes in 1 s there); the path is re-checked by coal on the URDF meshes."""
    from arm.model import load_arm
    from planning.moveit_import import load_moveit_request, load_moveit_scene

    urdf = DEFAULT_DIR / "ur5.urdf"
    arm = load_arm(urdf)
    problem = next(p for p in list_problems(problems_root(), ["cage"], 5) if p.index == 3)
    scene = load_moveit_scene(problem.scene)
    q0, q1 = load_moveit_request(problem.request, arm.joint_names)
    judge = MeshJudge(Path(urdf), urdf.with_suffix(".srdf"), arm, scene)
    assert not judge.in_collision(q0) and not judge.in_collision(q1)
    plan = plan_motion(CollisionChecker(arm, scene), q0, q1, PlannerOptions(timeout=5.0))
    assert plan.status == "ok", plan.reason
    assert plan.stats.get("search") == "spheres"
    assert np.allclose(plan.path[0], q0) and np.allclose(plan.path[-1], q1)
    assert judge.first_hit(plan.path, 0.002) == -1

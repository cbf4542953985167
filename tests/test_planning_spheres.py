"""The ``spheres`` planner: cover-certified numba RRT-Connect, checked by exact re-checks."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, dense_hits, wall_checker

from planning.collision.sphere_rrt import sphere_edge
from planning.motion import PlannerOptions, plan_motion


@pytest.fixture(scope="module")
def wall():
    return wall_checker()


def test_spheres_path_passes_the_dense_exact_recheck(wall):
    plan = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(planner="spheres", seed=3))
    assert plan.status == "ok", plan.reason
    assert plan.stats.get("search") == "spheres"  # the covers did it, no OMPL fallback
    assert len(plan.path) > 2  # the wall forbids the direct edge
    assert np.allclose(plan.path[0], Q_START) and np.allclose(plan.path[-1], Q_GOAL)
    assert wall.arm.limits.within(plan.path).all()
    assert dense_hits(wall, plan.path) == 0
    assert wall.certify_path(plan.path).ok


def test_spheres_same_seed_same_path(wall):
    opt = PlannerOptions(planner="spheres", seed=11)
    a = plan_motion(wall, Q_START, Q_GOAL, opt)
    b = plan_motion(wall, Q_START, Q_GOAL, opt)
    assert a.ok and b.ok
    assert np.array_equal(a.path, b.path)


def test_sphere_edge_never_passes_an_edge_with_an_exact_collision(wall):
    """Random short edges: every edge the covers accept is free at 0.005 rad exact samples."""
    edge = sphere_edge(wall)
    rng = np.random.default_rng(4)
    lo, hi = wall.arm.limits.lower, wall.arm.limits.upper
    accepted = rejected = 0
    for _ in range(60):
        a = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3))
        b = np.clip(a + rng.normal(0, 0.5, 6), lo, hi)
        if edge(a, b):
            accepted += 1
            assert dense_hits(wall, np.array([a, b]), 0.005) == 0
        else:
            rejected += 1
    assert accepted > 5 and rejected > 5  # both outcomes exercised


def test_spheres_failure_is_a_value(wall):
    q_low = Q_START.copy()
    q_low[1] = 0.0
    q_low[2] = 2.0  # forearm folded down through the ground
    plan = plan_motion(wall, q_low, Q_GOAL, PlannerOptions(planner="spheres"))
    assert plan.status == "start_in_collision" and "ground" in plan.reason

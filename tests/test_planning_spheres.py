"""The ``spheres`` planner: cover-certified numba RRT-Connect, escape moves and shortcuts,
checked by dense exact re-checks (independent of the covers)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, dense_hits, near_contact, wall_checker

from planning.collision.cover_edges import bisection_order
from planning.collision.escape import EscapeOptions, escape
from planning.collision.sphere_rrt import sphere_edge, sphere_shortcut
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


def test_sphere_edge_rejects_the_edge_through_the_wall(wall):
    assert dense_hits(wall, np.array([Q_START, Q_GOAL])) > 0  # the exact reference
    assert not sphere_edge(wall)(Q_START, Q_GOAL)


def test_bisection_order_visits_every_sample_once_ends_first():
    for n in (1, 2, 3, 7, 8, 33):
        order = np.empty(n + 1, np.int64)
        bisection_order(n, order)
        assert sorted(order.tolist()) == list(range(n + 1))
        assert order[0] == 0 and order[1] == n
        if n >= 2:
            assert order[2] == n // 2


def test_escape_from_a_near_contact_configuration_is_exactly_free(wall):
    q = near_contact(wall)
    assert wall.cover_bounds(q[None], 0.01)[0] <= 0.0  # the covers cannot clear it
    assert not wall.in_collision(q)  # the exact geometry is free
    e = escape(wall, q, seed=1)
    assert e is not None and e.moved
    assert wall.cover_bounds(e.q[None], 0.01)[0] >= EscapeOptions().clearance
    assert wall.arm.limits.within(e.q)
    assert dense_hits(wall, np.array([q, e.q]), 0.0005) == 0  # the escape edge, densely


def test_exact_certification_stops_at_its_deadline(wall):
    q = near_contact(wall)  # the covers touch here: only the exact walk can certify
    e = escape(wall, q, seed=1)
    assert e is not None and wall.certify_edge(q, e.q, exact=True).ok  # without a limit
    late = wall.certify_edge(q, e.q, exact=True, deadline=time.perf_counter() - 1.0)
    assert not late.ok and "time limit" in late.reason


def test_escape_failure_is_a_value(wall):
    q_low = Q_START.copy()
    q_low[1] = 0.0
    q_low[2] = 2.0  # forearm folded down through the ground: no certified way out
    assert wall.in_collision(q_low)
    assert escape(wall, q_low, EscapeOptions(tries=3)) is None


def test_spheres_plan_from_a_near_contact_start_escapes(wall):
    q = near_contact(wall)
    plan = plan_motion(wall, q, Q_GOAL, PlannerOptions(planner="spheres", seed=2))
    assert plan.status == "ok", plan.reason
    assert plan.stats.get("search") == "spheres" and plan.stats.get("escapes", 0) >= 1
    assert np.array_equal(plan.path[0], q) and np.allclose(plan.path[-1], Q_GOAL)
    assert dense_hits(wall, plan.path) == 0


def test_sphere_shortcut_keeps_ends_shortens_and_stays_free(wall):
    plan = plan_motion(
        wall, Q_START, Q_GOAL, PlannerOptions(planner="spheres", seed=3, shortcut_rounds=0)
    )
    assert plan.ok
    path = plan.path
    short = sphere_shortcut(wall, path, seed=0, rounds=30, deadline=np.inf)
    assert np.array_equal(short[0], path[0]) and np.array_equal(short[-1], path[-1])

    def length(p):
        return np.linalg.norm(np.diff(p, axis=0), axis=1).sum()

    assert length(short) <= length(path) + 1e-9
    assert dense_hits(wall, short) == 0

"""Random shortcuts of the spheres planner skip candidates whose length gain is below
``min_gain`` without checking their edge: on a straight path (where every chord equals its
arc, so the gain is 0 in closed form) no edge is checked; paths stay sound under the dense
exact re-check and the same seed gives the same path."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, dense_hits, wall_checker

from planning.collision.sphere_rrt import (
    NSTAT,
    greedy_shortcut,
    random_shortcut,
    sphere_shortcut,
    warm_up,
)
from planning.motion import PlannerOptions, plan_motion


@pytest.fixture(scope="module")
def wall():
    checker = wall_checker()
    warm_up(checker)
    return checker


def _straight(n: int) -> np.ndarray:
    """n points on the straight segment Q_START -> Q_START + 0.2 (free of the wall)."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return Q_START + t * np.full(6, 0.2)


@pytest.mark.parametrize("min_gain", [0.0, 1e-6])
def test_straight_path_checks_edges_only_without_a_gain_threshold(wall, min_gain):
    rounds = 20
    path = np.zeros((8 + 2 * rounds, 6))
    path[:8] = _straight(8)
    stats = np.zeros(NSTAT, np.int64)
    n = random_shortcut(path, 8, rounds, 4, 400, wall.cover_model, stats, min_gain)
    if min_gain > 0.0:
        assert stats[1] == 0  # every candidate gains 0 < min_gain: no edge checked
        assert n == 8 and np.array_equal(path[:8], _straight(8))
    else:
        assert stats[1] > 0  # the same draws do check edges without the threshold
    assert np.allclose(path[0], Q_START) and np.allclose(path[n - 1], Q_START + 0.2)


def test_gain_threshold_shortcut_stays_free_and_is_reproducible(wall):
    plan = plan_motion(
        wall, Q_START, Q_GOAL, PlannerOptions(planner="spheres", seed=3, shortcut_rounds=0)
    )
    assert plan.ok
    a = sphere_shortcut(wall, plan.path, seed=1, rounds=30, deadline=np.inf, min_gain=0.1)
    b = sphere_shortcut(wall, plan.path, seed=1, rounds=30, deadline=np.inf, min_gain=0.1)
    assert np.array_equal(a, b)
    assert np.array_equal(a[0], plan.path[0]) and np.array_equal(a[-1], plan.path[-1])
    length = np.linalg.norm(np.diff(a, axis=0), axis=1).sum()
    assert length <= plan.length + 1e-9
    assert dense_hits(wall, a) == 0  # FCL states every 2 mrad, independent of the covers


def test_default_plan_with_the_threshold_passes_the_dense_recheck(wall):
    plan = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(planner="spheres", seed=7))
    again = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(planner="spheres", seed=7))
    assert plan.status == "ok", plan.reason
    assert np.array_equal(plan.path, again.path)
    assert dense_hits(wall, plan.path) == 0


def test_greedy_pass_skips_jumps_without_gain_on_a_straight_path(wall):
    path = _straight(9)
    stats = np.zeros(NSTAT, np.int64)
    n = greedy_shortcut(path, 9, 400, wall.cover_model, stats, 1e-6)
    assert stats[1] == 0  # every jump along a straight line gains 0: none checked
    assert n == 9 and np.array_equal(path, _straight(9))
    stats[:] = 0
    n = greedy_shortcut(path, 9, 400, wall.cover_model, stats, 0.0)
    assert stats[1] > 0  # without the threshold the same jumps are checked

"""Batched cover checks (the kernels behind bench mbm's rate line) agree with the single checks,
and a state or edge they accept is free under the exact geometry (python-fcl)."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import dense_hits, wall_checker

from planning.collision import kernels as K
from planning.collision.cover_edges import edges_free
from planning.collision.sphere_rrt import sphere_edge
from planning.mbm_rates import check_rates


@pytest.fixture(scope="module")
def wall():
    return wall_checker()


def _random_states(checker, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    return np.ascontiguousarray(lo + rng.random((n, checker.arm.dof)) * (hi - lo))


def test_batched_states_match_the_bounds_and_the_exact_check(wall):
    Q = _random_states(wall, 300, 0)
    free = np.empty(len(Q), np.bool_)
    K.states_free(Q, wall.cover_model, free)
    # the verdict is "every cover bound positive": the capped bounds say the same
    assert np.array_equal(free, wall.cover_bounds(Q, 1e-9) > 0.0)
    assert 0 < free.sum() < len(Q)  # both verdicts occur
    exact = wall.in_collision_batch(Q)
    assert not exact[free].any()  # the covers contain the bodies: accepted states are free


def test_batched_edges_match_single_edges_and_the_dense_recheck(wall):
    Q = _random_states(wall, 400, 1)
    free = np.empty(len(Q), np.bool_)
    K.states_free(Q, wall.cover_model, free)
    QA = np.ascontiguousarray(Q[free][:40])
    rng = np.random.default_rng(2)
    QB = np.ascontiguousarray(QA + 0.3 * rng.normal(size=QA.shape))
    ok = np.empty(len(QA), np.bool_)
    edges_free(QA, QB, wall.cover_model, 400, ok, np.zeros(4, np.int64))
    edge = sphere_edge(wall, 400)
    assert [edge(a, b) for a, b in zip(QA, QB, strict=True)] == ok.tolist()
    assert 0 < ok.sum() < len(ok)
    for a, b in zip(QA[ok][:10], QB[ok][:10], strict=True):
        assert dense_hits(wall, np.array([a, b]), 0.005) == 0


def test_check_rates_count_the_free_share(wall):
    rates = check_rates([wall])
    assert rates["state_checks_per_s"] > 0 and rates["edge_checks_per_s"] > 0
    Q = _random_states(wall, 4000, 0)  # the rates' own workload (seed 0, first scene)
    free_pct = 100.0 * np.mean(wall.cover_bounds(Q, 1e-9) > 0)
    assert rates["free_states_pct"] == pytest.approx(free_pct)

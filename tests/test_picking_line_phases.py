"""Phase-local bounds of the Cartesian stages' timing, and the best-first grasp ranking."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from arm.limits import JointLimits
from arm.trajectory import verify_trajectory
from planning.picking.checking import MIN_CLEARANCE
from planning.picking.line_timing import LinePath, line_trajectory
from planning.picking.stages import CLEARANCE_CAP, PreGraspIK


def _limits() -> JointLimits:
    n = 6
    return JointLimits(
        np.full(n, -6.0), np.full(n, 6.0), np.full(n, 3.0), np.full(n, 7.0), np.full(n, 70.0)
    )


def _steepening_line() -> LinePath:
    # joint 0 moves slowly per unit u at the start and fast at the end (|dP/du| = 0.1 + 0.5 u)
    u = np.linspace(0.0, 1.0, 11)
    path = np.zeros((11, 6))
    path[:, 0] = 0.1 * u + 0.25 * u**2
    path[:, 1] = 0.05 * u
    return LinePath.through(path, 0.1)


@pytest.mark.parametrize("rate_fraction", [0.0, 0.5])
def test_phase_local_bounds_are_faster_and_keep_every_limit(rate_fraction):
    line, limits = _steepening_line(), _limits()
    rate = rate_fraction * line.max_rate(0.35, limits)
    whole = line_trajectory(line, 0.35, limits, limits, u_rate_start=rate, phase_local=False)
    local = line_trajectory(line, 0.35, limits, limits, u_rate_start=rate)
    assert local.duration < whole.duration
    report = verify_trajectory(local, limits, rate_hz=4000, check_jerk=True)
    assert report.ok, report.reasons
    ends = local.sample([0.0, local.duration])
    assert np.allclose(ends.q, line.spline([0.0, 1.0]), atol=1e-12)
    assert np.allclose(ends.qd[0], rate * line.tangent(0.0), atol=1e-6)
    assert np.allclose(ends.qd[1], 0.0, atol=1e-9)
    # it stays on the path: every sample is P(u) for the u whose joint 1 matches
    s = local.sample(np.linspace(0.0, local.duration, 200))
    u = s.q[:, 1] / 0.05
    assert np.allclose(s.q, line.spline(u), atol=1e-6)


def test_uniform_slope_gains_nothing():
    path = np.zeros((11, 6))
    path[:, 0] = np.linspace(0.0, 0.3, 11)
    line, limits = LinePath.through(path, 0.1), _limits()
    whole = line_trajectory(line, 0.35, limits, limits, phase_local=False)
    local = line_trajectory(line, 0.35, limits, limits)
    assert local.duration == pytest.approx(whole.duration, rel=1e-9)


class _Free:
    """A stand-in pick context whose checkers' clearance is a lookup (the shared checker's
    calls counted; the two rules a tight pre-grasp is measured again with are not)."""

    def __init__(self, table, counted=True):
        self.table = table
        self.counted = counted
        self.calls = 0

    def free_checker(self, **rules):
        return self if not rules else _Free(self.table, counted=False)

    def clearance(self, q):
        self.calls += self.counted
        return self.table[float(q[0])]


@pytest.mark.parametrize("seed", range(5))
def test_best_first_ranking_matches_measuring_every_clearance(seed):
    rng = np.random.default_rng(seed)
    n, keep = 30, 6
    base = rng.uniform(0.5, 2.0, n)
    clear = rng.choice([0.0005, 0.01, 0.05, 0.2], n)  # some under MIN_CLEARANCE
    feasible = [(base[k], f"cand{k}", np.full(6, float(k)), np.zeros(6)) for k in range(n)]
    free = _Free({float(k): clear[k] for k in range(n)})
    ik = PreGraspIK(None, keep=keep, clearance_weight=2.0)
    got = ik._ranked(feasible, free, None, blockers=Counter())
    # reference: every clearance measured, the tight ones dropped, sorted by the full cost
    full = [
        (base[k] - 2.0 * min(clear[k], CLEARANCE_CAP), k)
        for k in range(n)
        if clear[k] >= MIN_CLEARANCE
    ]
    want = [k for _, k in sorted(full)[:keep]]
    assert [int(o.q_pre[0]) for o in got] == want
    assert np.allclose([o.cost for o in got], [c for c, _ in sorted(full)[:keep]])
    assert free.calls <= n

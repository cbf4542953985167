"""Platform stops: every fruit a stop claims is in the reach shell from its shoulder, the base
column is clear of the tree, and far-apart fruit clusters need (and get) separate stops."""

from __future__ import annotations

import numpy as np

from planning.picking.stops import StopOptions, platform_stops
from planning.scene import capsule


def _shoulder(stop, o):
    return stop.p_WB + np.array([0.0, 0.0, o.shoulder_height])


def test_two_far_clusters_need_two_stops():
    rng = np.random.default_rng(0)
    left = np.array([0.5, -1.2, 0.4]) + rng.uniform(-0.1, 0.1, (5, 3))
    right = np.array([0.5, 1.2, 0.4]) + rng.uniform(-0.1, 0.1, (4, 3))
    centres = np.vstack([left, right])
    o = StopOptions()
    stops = platform_stops(centres, [], o)
    assert len(stops) == 2
    assert sorted(i for s in stops for i in s.covers) == list(range(9))
    # sorted along y (driving order): the first stop takes the left cluster
    assert stops[0].covers == [0, 1, 2, 3, 4] and stops[0].p_WB[1] < 0 < stops[1].p_WB[1]
    for s in stops:
        d = np.linalg.norm(centres[s.covers] - _shoulder(s, o), axis=1)
        assert np.all((d >= o.reach[0]) & (d <= o.reach[1]))


def test_base_keeps_clear_of_a_branch():
    # a horizontal branch at deck height across the best spot for these fruits
    centres = np.array([[0.5, 0.0, 0.5], [0.55, 0.1, 0.45], [0.45, -0.1, 0.55]])
    branch = capsule("branch", [-1.0, 0.0, 0.0], [0.3, 0.0, 0.0], 0.03)
    o = StopOptions(min_new=1)
    stops = platform_stops(centres, [branch], o)
    assert stops
    for s in stops:
        # distance from the base column to the branch segment (both along lines; closed form
        # for a vertical column x = p, y = p and a segment on the x axis at z = 0)
        p = s.p_WB
        x = np.clip(p[0], -1.0, 0.3)
        assert np.hypot(p[0] - x, p[1]) >= o.base_clearance + 0.03 - 1e-9


def test_no_stop_when_every_fruit_is_out_of_reach():
    centres = np.array([[5.0, 0.0, 0.3], [5.0, 0.2, 0.3]])
    assert platform_stops(centres, [], StopOptions()) == []

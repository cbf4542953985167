"""Corner blends: geometry against closed forms, and a blended transit proven free, within
limits and faster than the unblended timings where the spline through the waypoints strays
too far from the certified segments."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arm.model import load_arm
from arm.trajectory import verify_trajectory
from planning.picking import checking, timing
from planning.picking.blend import blended_path, corner_deviation
from planning.picking.checking import certify_trajectory, check_motion
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.scene import Scene, plane

CORNER_PATH = np.array(
    [
        [0.0, -1.5, 1.5, -1.5, -1.5, 0.0],
        [1.2, -1.5, 1.5, -1.5, -1.5, 0.0],
        [1.2, -0.7, 0.7, -1.5, -1.5, 0.0],
        [0.2, -0.7, 0.7, -1.0, -1.5, 0.5],
    ]
)


def _distance_to_polyline(q: np.ndarray, path: np.ndarray) -> float:
    best = np.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = b - a
        s = np.clip((q - a) @ d / (d @ d), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(q - (a + s * d))))
    return best


@pytest.mark.parametrize("fraction", [0.4, 0.15])
def test_blend_keeps_the_ends_and_cuts_each_corner_by_the_closed_form(fraction):
    B = blended_path(CORNER_PATH, fraction)
    assert np.array_equal(B[0], CORNER_PATH[0]) and np.array_equal(B[-1], CORNER_PATH[-1])
    dev = corner_deviation(CORNER_PATH, fraction)
    for k, p in enumerate(CORNER_PATH[1:-1]):
        # the nearest point of the curve to the corner is the Bezier midpoint (A + 2P + B) / 4
        prev, nxt = CORNER_PATH[k], CORNER_PATH[k + 2]
        d = fraction * min(np.linalg.norm(p - prev), np.linalg.norm(nxt - p))
        a = p - d * (p - prev) / np.linalg.norm(p - prev)
        b = p + d * (nxt - p) / np.linalg.norm(nxt - p)
        assert dev[k] == pytest.approx(np.linalg.norm(a + b - 2 * p) / 4, rel=1e-12)
        assert np.min(np.linalg.norm(B - p, axis=1)) == pytest.approx(dev[k], rel=1e-9)
    # nothing farther from the polyline than the largest corner cut, and only near corners
    far = np.array([_distance_to_polyline(q, CORNER_PATH) for q in B])
    assert far.max() <= dev.max() + 1e-12
    assert far.max() > 0.25 * dev.max()  # the corners really are cut
    assert np.array_equal(blended_path(CORNER_PATH[[0, -1]], fraction), CORNER_PATH[[0, -1]])
    with pytest.raises(ValueError):
        blended_path(CORNER_PATH, 0.6)


@pytest.fixture(scope="module")
def context():
    arm = load_arm("ur5e")
    scene = Scene([plane("ground", [0, 0, 1], -0.3)], [], None, None, "blend")
    return PickContext(arm, scene, Gripper())


class Corridor:
    """The real checker, plus a joint-space corridor: a chord fails when a sample of it is
    farther than ``width`` [rad] from the planned polyline (a stand-in for obstacles that
    crowd the certified segments), the margin counted against the width."""

    def __init__(self, checker, path: np.ndarray, width: float):
        self.checker, self.path, self.width = checker, path, width
        self.rates = checker.rates

    def certify_path(self, Q, **kw):
        cert = self.checker.certify_path(Q, **kw)
        worst = max(_distance_to_polyline(q, self.path) for q in np.atleast_2d(Q))
        if worst > self.width:
            return dataclasses.replace(cert, ok=False, reason=f"{worst:.3f} rad off the path")
        return cert


def test_blended_transit_is_proven_within_limits_and_faster(context, monkeypatch):
    path = CORNER_PATH
    real = context.free_checker()
    assert real.certify_path(path).ok
    lim = context.limits
    spline = timing.transit_trajectory(path, lim)
    chain = timing.chain_of_quintics(path, lim)
    # the constructed case: the corridor admits the small blends but not the spline
    width = 1.5 * corner_deviation(path, 0.15).max()
    crowded = Corridor(real, path, width)
    samples = spline.sample(spline.sample_times(50.0)).q
    assert max(_distance_to_polyline(q, path) for q in samples) > width
    check = check_motion(context, spline, crowded, path, check_jerk=False)
    assert check.ok
    traj = check.trajectory
    # the same check without blends: the densified splines or the rest-to-rest chain
    monkeypatch.setattr(checking, "BLEND_FRACTIONS", ())
    unblended = check_motion(context, spline, crowded, path, check_jerk=False)
    monkeypatch.undo()
    assert unblended.ok
    assert traj.duration < unblended.trajectory.duration - 0.05
    assert traj.duration < 0.9 * chain.duration
    # independent checks: the verifier at 1 kHz (no jerk limit for toppra transits) and the
    # timed curve proven free by the real checker at a finer interval than the planner's
    assert verify_trajectory(traj, context.arm.limits, rate_hz=1000.0, check_jerk=False).ok
    assert certify_trajectory(real, traj, 0.01).ok
    t = np.linspace(0.0, traj.duration, 500)
    assert max(_distance_to_polyline(q, path) for q in traj.sample(t).q) <= width
    assert np.allclose(traj.q_start, path[0]) and np.allclose(traj.q_end, path[-1])

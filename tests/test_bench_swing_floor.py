"""The floor ``bench orchard`` prints for the swing to the bin and back, by hand.

Each of a fruit's transit and place costs at least its slowest joint's time-optimal
rest-to-rest move at the arm's full limits: the UR5e's 180 deg/s and 400 deg/s^2 give, for a
base swing of pi rad (it cruises), pi / v + v / a; for 0.5 rad (it never reaches v), the
triangle 2 sqrt(d / a). The Cartesian and gripper stages are not part of it.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from arm.model import load_arm
from arm.trajectory import Trajectory
from planning.picking.bench import swing_floor
from planning.picking.timing import straight_quintic

ARM = load_arm("ur5e")


def _segment(name: str, q0, q1):
    return SimpleNamespace(name=name, trajectory=straight_quintic(q0, q1, ARM.limits))


def test_swing_floor_is_the_trapezoid_and_triangle_of_the_base_joint():
    v, a = np.radians(180.0), np.radians(400.0)
    q_bin = np.array([np.pi, -1.5, 1.2, -1.3, -1.57, 0.0])
    q_pre = np.array([0.0, -1.4, 1.1, -1.2, -1.57, 0.3])  # the base swings pi rad
    q_out = np.array([np.pi - 0.5, -1.5, 1.2, -1.3, -1.57, 0.0])  # where the place starts
    plan = SimpleNamespace(
        segments=[
            _segment("transit", q_bin, q_pre),
            _segment("approach", q_pre, q_pre + 0.05),
            SimpleNamespace(name="grasp", trajectory=Trajectory.hold(q_pre + 0.05, 0.25)),
            _segment("place", q_out, q_bin),
        ]
    )
    expected = (np.pi / v + v / a) + 2.0 * np.sqrt(0.5 / a)
    assert abs(swing_floor(plan, ARM.limits) - expected) < 1e-9
    # and no timing of those motions beats it
    swing = sum(s.trajectory.duration for s in plan.segments if s.name in ("transit", "place"))
    assert swing >= expected

"""A transit with corners is timed along a natural spline too, when that is the fastest.

Reference: toppra run here on a natural cubic spline (scipy's ``bc_type='natural'``) through
the same waypoints, chord-length parameterised, at the planner's joint limits; in free
space the transit the planner keeps must be no slower than it (less 1%, the grid's
resolution), pass the verifier at the arm's full limits, and start and end at the
waypoints at rest.
"""

from __future__ import annotations

import numpy as np

from arm.model import load_arm
from arm.trajectory import verify_trajectory
from planning.picking.checking import make_checker
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.stages import time_path
from planning.scene import scene_from_dict

ARM = load_arm("ur5e")
#: A place from bench orchard seed 2 (apple18), its planned waypoints [rad].
PATH = np.array(
    [
        [3.4423, -3.8894, 1.7295, 0.589, -1.5708, -1.2701],
        [2.2812, -2.648, 1.1846, 1.9265, -1.3811, -0.0439],
        [2.2238, -2.52, 1.1876, 2.0691, -1.3152, 0.0403],
        [2.0166, -1.7573, 1.3337, 2.9295, -0.8224, 0.4504],
        [2.024, -1.7499, 1.344, 2.9385, -0.8107, 0.448],
    ]
)


def _toppra_duration(bc_type: str, limits) -> float:
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(PATH, axis=0), axis=1))])
    spline = ta.SplineInterpolator(ss / ss[-1], PATH, bc_type=bc_type)
    v = np.vstack([-limits.velocity, limits.velocity]).T
    a = np.vstack([-limits.acceleration, limits.acceleration]).T
    inst = algo.TOPPRA(
        [
            constraint.JointVelocityConstraint(v),
            constraint.JointAccelerationConstraint(
                a, discretization_scheme=constraint.DiscretizationType.Interpolation
            ),
        ],
        spline,
        parametrizer="ParametrizeConstAccel",
        gridpoints=np.linspace(0.0, 1.0, 400),
    )
    return float(inst.compute_trajectory(0.0, 0.0).duration)


def test_corner_transit_is_as_fast_as_the_natural_spline():
    context = PickContext(ARM, scene_from_dict({"obstacles": [], "fruits": []}), Gripper())
    checker = make_checker(ARM, context.scene, attached=[Gripper().body()], allowed=())
    natural = _toppra_duration("natural", context.limits)
    clamped = _toppra_duration("clamped", context.limits)
    assert natural < 0.95 * clamped  # the path is one where the end condition matters
    result = time_path(context, checker, PATH)
    assert result.ok, result.reason
    traj = result.trajectory
    assert traj.duration <= 1.01 * natural
    assert verify_trajectory(traj, ARM.limits, check_jerk=False).ok
    ends = traj.sample(np.array([0.0, traj.duration]))
    assert np.allclose(ends.q, PATH[[0, -1]], atol=1e-9)
    assert np.allclose(ends.qd, 0.0, atol=1e-9)

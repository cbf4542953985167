"""A boundary velocity at its limit to within rounding is timed, not refused by ruckig.

The picking join meets a Cartesian line at its top rate, so a joint's junction velocity can
equal its limit up to the last bit (bench orchard seed 1 apple9: ruckig raised "target
velocity -2.984513 of DoF 0 undercuts its minimum velocity limit -2.984513", a RuckigError,
which is no RuntimeError, and the fruit failed). References: the inputs (end positions and
velocities) and the limits.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from arm.model import load_arm
from arm.trajectory.ruckig_motion import ruckig_point_to_point

ARM = load_arm("ur5e")


def test_goal_velocity_a_rounding_beyond_its_limit_is_met_at_the_limit():
    limits = replace(ARM.limits, jerk=100.0 * np.asarray(ARM.limits.acceleration))
    v = np.asarray(limits.velocity, dtype=float)
    q0 = np.array([1.0, -1.5, 1.5, -1.5, -1.5, 0.0])
    q1 = q0 + np.array([-2.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    qd1 = np.zeros(6)
    qd1[0] = -v[0] * (1.0 + 1e-13)  # within the input check's 1e-12, beyond ruckig's
    result = ruckig_point_to_point(q0, q1, limits, qd_goal=qd1)
    assert result.ok, result.reason
    traj = result.trajectory
    end = traj.sample([traj.duration])
    assert np.allclose(end.q[0], q1, atol=1e-9)
    assert abs(end.qd[0][0] + v[0]) < 1e-9 and np.allclose(end.qd[0][1:], 0.0, atol=1e-9)
    samples = traj.sample(traj.sample_times(1000.0))
    assert np.all(np.abs(samples.qd) <= v * (1 + 1e-9))

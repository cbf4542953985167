"""A picking-like joint motion for tests and benchmarks when no plan file is at hand.

home -> above the fruit -> at the fruit (pause for the grasp) -> retreat -> over the bin -> home,
each segment a rest-to-rest quintic timed so that the busiest joint reaches ``speed`` x its
velocity limit or ``speed``^2 x its acceleration limit, whichever binds first.
"""

from __future__ import annotations

import math

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory import Trajectory, concatenate

# UR5e-style joint waypoints [rad] of one pick (base, shoulder, elbow, wrist 1-3).
PICK_WAYPOINTS = np.array(
    [
        [0.0, -1.571, 1.571, -1.571, -1.571, 0.0],  # home
        [0.6, -1.2, 1.35, -1.75, -1.571, 0.6],  # above the fruit
        [0.6, -1.05, 1.45, -1.95, -1.571, 0.6],  # at the fruit
        [0.6, -1.05, 1.45, -1.95, -1.571, 0.6],  # grasp (pause)
        [0.6, -1.3, 1.3, -1.6, -1.571, 0.6],  # retreat
        [-1.2, -1.4, 1.2, -1.4, -1.571, -1.2],  # over the bin
        [0.0, -1.571, 1.571, -1.571, -1.571, 0.0],  # home
    ]
)


def quintic_segment(q_a: np.ndarray, q_b: np.ndarray, duration: float) -> Trajectory:
    """Rest-to-rest minimum-jerk quintic from q_a to q_b [rad] in ``duration`` [s]."""
    T = float(duration)
    d = np.asarray(q_b, float) - np.asarray(q_a, float)
    coeffs = np.zeros((1, 6, d.shape[0]))
    coeffs[0, 0] = q_a
    coeffs[0, 3] = 10 * d / T**3
    coeffs[0, 4] = -15 * d / T**4
    coeffs[0, 5] = 6 * d / T**5
    return Trajectory([0.0, T], coeffs)


def quintic_duration(delta: np.ndarray, limits: JointLimits, speed: float) -> float:
    """Shortest quintic duration [s] keeping |qd| <= speed x v_max, |qdd| <= speed^2 x a_max.

    Peak speed of a quintic is 15 D / (8 T), peak acceleration 10 D / (sqrt(3) T^2).
    """
    D = np.abs(delta)
    t_v = 15 * D / (8 * speed * limits.velocity)
    t_a = np.sqrt(10 * D / (math.sqrt(3) * speed**2 * limits.acceleration))
    return float(max(np.max(t_v), np.max(t_a), 1e-3))


def picking_motion(
    limits: JointLimits,
    *,
    speed: float = 0.8,
    waypoints: np.ndarray = PICK_WAYPOINTS,
    pause: float = 0.3,
) -> Trajectory:
    """One pick as a trajectory (see the module docstring).

    Args:
        limits: joint limits of the arm.
        speed: fraction of the limits used, in (0, 1].
        waypoints: joint waypoints [rad], shape (K, dof); a repeated waypoint is a pause.
        pause: length of a pause [s].
    """
    if not 0 < speed <= 1:
        raise InvalidInput("speed", speed, "a fraction in (0, 1]")
    segments = []
    for q_a, q_b in zip(waypoints[:-1], waypoints[1:], strict=True):
        delta = q_b - q_a
        if np.max(np.abs(delta)) < 1e-12:
            segments.append(Trajectory.hold(q_a, pause))
        else:
            segments.append(quintic_segment(q_a, q_b, quintic_duration(delta, limits, speed)))
    return concatenate(segments)

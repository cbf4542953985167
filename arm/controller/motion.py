"""Point-to-point joint motions through waypoints, as a UR ``movej`` path does them.

Each segment is a synchronized trapezoidal (or triangular) velocity profile: the joint with
the longest move runs at ``speed`` and ``acceleration``, the others are scaled to arrive at the
same moment; the arm comes to rest at every waypoint (no blending).
"""

from __future__ import annotations

import math

import numpy as np

from arm.errors import InvalidInput, check_joint_batch
from arm.trajectory import Trajectory, concatenate


def _segment(q_a: np.ndarray, q_b: np.ndarray, v: float, a: float) -> Trajectory | None:
    delta = q_b - q_a
    distance = float(np.max(np.abs(delta)))
    if distance < 1e-12:
        return None
    u = delta / distance
    if distance >= v * v / a:  # trapezoid
        t_a = v / a
        t_c = (distance - v * t_a) / v
        v_peak = v
    else:  # triangle
        t_a = math.sqrt(distance / a)
        t_c = 0.0
        v_peak = a * t_a
    s_a = 0.5 * a * t_a * t_a
    pieces = [  # (duration, s0, v0, acceleration) along the path parameter s [rad]
        (t_a, 0.0, 0.0, a),
        (t_c, s_a, v_peak, 0.0),
        (t_a, s_a + v_peak * t_c, v_peak, -a),
    ]
    pieces = [p for p in pieces if p[0] > 1e-12]
    breaks = np.concatenate([[0.0], np.cumsum([p[0] for p in pieces])])
    coeffs = np.zeros((len(pieces), 3, q_a.shape[0]))
    for k, (_, s0, v0, acc) in enumerate(pieces):
        coeffs[k, 0] = q_a + u * s0
        coeffs[k, 1] = u * v0
        coeffs[k, 2] = u * acc / 2
    return Trajectory(breaks, coeffs)


def joint_path_profile(path: np.ndarray, *, speed: float, acceleration: float) -> Trajectory:
    """The timed motion through joint waypoints, stopping at each.

    Args:
        path: waypoints [rad], shape (K, dof), K >= 1; the first is the start.
        speed: leading-joint speed [rad/s] > 0.
        acceleration: leading-joint acceleration [rad/s^2] > 0.

    Returns:
        a :class:`Trajectory` (a hold of 1 ms when no waypoint differs from the start).
    """
    path = check_joint_batch("path", path, np.asarray(path).shape[-1])
    for name, value in (("speed", speed), ("acceleration", acceleration)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidInput(name, value, "a positive number")
    segments = [
        seg
        for seg in (
            _segment(path[i], path[i + 1], speed, acceleration) for i in range(len(path) - 1)
        )
        if seg is not None
    ]
    if not segments:
        return Trajectory.hold(path[-1], 1e-3)
    return concatenate(segments)

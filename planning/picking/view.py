"""View planning for an eye-in-hand camera: where to put the arm to look at a target.

A view is a camera pose C looking at a target point from ``distance`` (inside the camera's
depth range), the camera z axis through the target and its y axis pointing down as far as
possible (an upright image). Camera positions are sampled in a cone around the direction
from the target toward the arm; ``X_BT = X_BC X_TC^-1`` is solved by IK, and the first
reachable, collision-free configuration (nearest the reference posture) is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput
from hand_eye.frames import invert
from planning.picking.context import PickContext
from planning.picking.grasps import cone_directions, cross, unit


@dataclass(frozen=True)
class View:
    """A planned view: joint configuration [rad] (6,), camera pose X_BC (4, 4), distance [m]."""

    q: np.ndarray
    X_BC: np.ndarray
    distance: float


def look_at(p_camera: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera pose X_BC at ``p_camera`` with z through ``target``, y down, x right."""
    z = unit(np.asarray(target, dtype=float) - np.asarray(p_camera, dtype=float))
    down = np.array([0.0, 0.0, -1.0])
    y = down - (down @ z) * z
    y = unit(y) if np.linalg.norm(y) > 1e-6 else unit(cross(z, [1.0, 0.0, 0.0]))
    X = np.eye(4)
    X[:3, 0] = cross(y, z)
    X[:3, 1] = y
    X[:3, 2] = z
    X[:3, 3] = p_camera
    return X


def plan_view(
    context: PickContext,
    target: np.ndarray,
    *,
    X_TC: np.ndarray,
    distance: float,
    depth_range: tuple[float, float],
    half_angle: float = np.radians(45.0),
    n_directions: int = 40,
    q_ref: np.ndarray | None = None,
) -> View | None:
    """A reachable, collision-free view of ``target`` (3,) [m] from ``distance`` [m].

    Args:
        context: the planning context (arm, scene, checkers).
        target: point to look at, in B [m].
        X_TC: camera pose in the tool frame, 4x4.
        distance: camera-to-target distance [m]; must lie inside ``depth_range``.
        depth_range: (near, far) working range of the depth camera [m].
        half_angle: cone of viewing directions around target -> arm [rad].
        n_directions: directions sampled.
        q_ref: reference configuration for IK branches (default: the context's).

    Returns:
        the view, or None when no sampled view is reachable and collision-free.

    Raises:
        InvalidInput: ``distance`` outside the depth range.
    """
    near, far = depth_range
    if not near <= distance <= far:
        raise InvalidInput(
            "distance", distance, f"a distance inside the depth range [{near}, {far}] m"
        )
    target = np.asarray(target, dtype=float)
    q_ref = context.q_ref if q_ref is None else q_ref
    toward_arm = unit(context.approach_from - target)
    X_CT = invert(X_TC)
    checker = context.free_checker()
    for u in cone_directions(toward_arm, half_angle, n_directions):
        X_BC = look_at(target + distance * u, target)
        Q, _ = context.ik(X_BC @ X_CT, q_ref)
        if Q.shape[0] == 0:
            continue
        free = Q[~checker.in_collision_batch(Q)]
        if free.shape[0]:
            return View(free[0], X_BC, float(distance))
    return None

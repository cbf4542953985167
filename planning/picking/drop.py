"""Where picked fruit goes, and where the arm starts.

The scene's ``bin`` gives the drop pose (a joint vector, or a TCP pose solved by IK). Without
one, a default drop pose is used: the TCP pointing down over a bin beside the arm, 0.4 m
from the base axis, turned 55 deg from the mean direction of the fruits, at shoulder height
(a short swing from the canopy keeps the arm time per fruit low). The start configuration is
the scene's ``home``, else the first drop configuration.
"""

from __future__ import annotations

import numpy as np

from arm.errors import NoSolution
from planning.picking.context import PickContext


def default_drop_pose(context: PickContext, fruits: list) -> np.ndarray:
    """The default drop TCP pose X_BD (4, 4), away from the fruits (see the module docstring)."""
    if fruits:
        mean = np.mean([np.asarray(f.center) for f in fruits], axis=0)
        d = mean[:2] - context.shoulder[:2]
    else:
        d = np.array([1.0, 0.0])
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    angle = np.radians(55.0)
    c, s = np.cos(angle), np.sin(angle)
    side = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool z down
    X[:2, 3] = context.shoulder[:2] + 0.4 * side
    X[2, 3] = context.shoulder[2]
    return X


def drop_configurations(context: PickContext, fruits: list, *, keep: int = 4) -> np.ndarray:
    """Collision-free bin configurations (M, 6) [rad] with a fruit held, best first.

    Raises:
        NoSolution: the bin pose has no collision-free IK solution.
    """
    scene_bin = getattr(context.scene, "bin", None)
    checker = context.free_checker()
    if scene_bin is not None and scene_bin.q is not None:
        q = np.asarray(scene_bin.q, dtype=float)
        if checker.in_collision(q):
            pairs = checker.colliding_pairs(q)
            raise NoSolution(f"bin.q is in collision ({pairs[:1]})")
        return q[None, :]
    if scene_bin is not None and scene_bin.X_BD is not None:
        X_BD, source = scene_bin.X_BD, "bin pose"
    else:
        X_BD, source = default_drop_pose(context, fruits), "default drop pose"
    Q, why = context.ik(X_BD, np.zeros(context.arm.dof))
    if Q.shape[0] == 0:
        raise NoSolution(f"{source}: no IK ({why})")
    free = Q[~checker.in_collision_batch(Q)]
    if free.shape[0] == 0:
        raise NoSolution(f"{source}: every IK solution is in collision")
    clearance = np.array([checker.clearance(q) for q in free])
    order = np.argsort(-np.minimum(clearance, 0.1) + 0.01 * np.linalg.norm(free, axis=1))
    return free[order[:keep]]


def start_configuration(context: PickContext, drop: np.ndarray | None) -> np.ndarray:
    """The scene's home, else the first drop configuration, else zeros."""
    home = getattr(context.scene, "home", None)
    if home is not None:
        return np.asarray(home, dtype=float)
    if drop is not None and len(drop):
        return np.asarray(drop[0], dtype=float)
    return np.zeros(context.arm.dof)

"""Input checks on fruit targets before planning: where a fruit cannot be.

A fruit whose centre lies inside a solid obstacle (the trunk, a post, below the ground) is a
localisation error, not a fruit to pick; :func:`fruit_problems` names each such fruit. A scene
is read without knowing the arm, so its joint vectors (``home``, ``bin.q``) are checked
against the arm by :func:`check_scene_joints` once the arm is known.
"""

from __future__ import annotations

import numpy as np

from arm.errors import InvalidInput
from arm.limits import check_joint_limits


def inside(primitive, p_B: np.ndarray) -> bool:
    """True when point ``p_B`` (3,) [m] lies strictly inside the solid ``primitive``."""
    X = primitive.X_BO
    p = X[:3, :3].T @ (np.asarray(p_B, dtype=float) - X[:3, 3])  # in the primitive's frame
    kind = primitive.type
    if kind == "box":
        return bool(np.all(np.abs(p) < primitive.size / 2))
    if kind == "sphere":
        return bool(np.linalg.norm(p) < primitive.radius)
    if kind == "cylinder":
        return bool(np.hypot(p[0], p[1]) < primitive.radius and abs(p[2]) < primitive.length / 2)
    if kind == "capsule":
        z = float(np.clip(p[2], -primitive.length / 2, primitive.length / 2))
        return bool(np.linalg.norm(p - np.array([0.0, 0.0, z])) < primitive.radius)
    if kind == "plane":
        return bool(p[2] < 0.0)
    return False


def fruit_problems(
    fruits: list, obstacles: list, field: str = "fruits"
) -> list[tuple[int, str, str]]:
    """(index, field, expected) for every fruit whose centre is inside an obstacle."""
    problems = []
    for k, fruit in enumerate(fruits):
        for o in obstacles:
            if inside(o, fruit.center):
                problems.append(
                    (k, f"{field}[{k}].center", f"a point outside every obstacle (inside {o.name})")
                )
                break
    return problems


def check_scene_joints(scene, arm) -> None:
    """InvalidInput when the scene's ``home`` or ``bin.q`` does not fit ``arm``.

    Each must have one value per joint (``arm.dof``) within the joint position limits [rad].
    """
    joints = [("home", scene.home)]
    if scene.bin is not None:
        joints.append(("bin.q", scene.bin.q))
    lower, upper = arm.limits.lower, arm.limits.upper
    for field, q in joints:
        if q is None:
            continue
        q = np.asarray(q, dtype=float)
        if q.shape != (arm.dof,):
            raise InvalidInput(
                field, q.tolist(), f"{arm.dof} joint values (one per joint of {arm.name})"
            )
        check_joint_limits(field, q, lower, upper, degrees=False, fix="convert to rad")

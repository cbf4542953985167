"""Import of MoveIt planning scenes and motion-plan requests (YAML, as MotionBenchMaker writes).

A collision object's world pose is ``X_WO = pose * primitive_pose`` (MoveIt's convention since
Noetic: primitive poses are relative to the object pose; the object pose defaults to identity).
Primitive dimensions follow shape_msgs/SolidPrimitive: box ``[x, y, z]``, sphere ``[radius]``,
cylinder ``[height, radius]`` (axis along local z). Quaternions are ``[x, y, z, w]``.
The scene's frame is the robot model's root link (the planning frame), which is the arm base B
of an arm loaded from the same URDF.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from arm.errors import FileFormatError, InvalidInput, UnknownName
from planning.scene import Primitive, Scene, box, cylinder, sphere

MOVEIT_TYPES = ("box", "sphere", "cylinder")


def rotation_from_quaternion(xyzw: Any) -> np.ndarray:
    """3x3 rotation of a quaternion given as ``[x, y, z, w]`` (normalised here)."""
    x, y, z, w = np.asarray(xyzw, dtype=float) / np.linalg.norm(xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(field: str, p: Any) -> np.ndarray:
    if p is None:
        return np.eye(4)
    if not isinstance(p, dict):
        raise InvalidInput(field, p, "a pose with position and orientation")
    X = np.eye(4)
    try:
        X[:3, 3] = np.asarray(p.get("position", [0, 0, 0]), dtype=float)
        q = np.asarray(p.get("orientation", [0, 0, 0, 1]), dtype=float)
        if q.shape != (4,) or np.linalg.norm(q) < 1e-9:
            raise ValueError
        X[:3, :3] = rotation_from_quaternion(q)
    except (TypeError, ValueError):
        raise InvalidInput(field, p, "position [x, y, z] and orientation [x, y, z, w]") from None
    return X


def scene_from_moveit(d: dict, *, name: str = "moveit") -> Scene:
    """A :class:`Scene` from a parsed MoveIt planning-scene mapping (``world.collision_objects``).

    Objects with one primitive keep the object id as name; with several, ``id/k``.
    """
    world = d.get("world") or {}
    objects = world.get("collision_objects") or []
    if not isinstance(objects, list):
        raise InvalidInput("world.collision_objects", objects, "a list of collision objects")
    out: list[Primitive] = []
    for i, obj in enumerate(objects):
        f = f"world.collision_objects[{i}]"
        if not isinstance(obj, dict):
            raise InvalidInput(f, obj, "a collision object mapping")
        oid = str(obj.get("id", f"object{i}"))
        X_WO = _pose(f"{f}.pose", obj.get("pose"))
        prims = obj.get("primitives") or []
        poses = obj.get("primitive_poses") or []
        if len(prims) != len(poses):
            raise InvalidInput(
                f"{f}.primitive_poses", len(poses), f"{len(prims)} poses (one per primitive)"
            )
        for k, (prim, pose) in enumerate(zip(prims, poses, strict=True)):
            pf = f"{f}.primitives[{k}]"
            kind = prim.get("type") if isinstance(prim, dict) else None
            if kind not in MOVEIT_TYPES:
                raise UnknownName(f"{pf}.type", kind, MOVEIT_TYPES)
            dims = np.asarray(prim.get("dimensions", []), dtype=float)
            X = X_WO @ _pose(f"{f}.primitive_poses[{k}]", pose)
            label = oid if len(prims) == 1 else f"{oid}/{k}"
            need = {"box": 3, "sphere": 1, "cylinder": 2}[kind]
            if dims.shape != (need,) or np.any(dims <= 0):
                raise InvalidInput(
                    f"{pf}.dimensions", prim.get("dimensions"), f"{need} positive numbers [m]"
                )
            if kind == "box":
                out.append(box(label, dims, X, group=oid))
            elif kind == "sphere":
                out.append(sphere(label, X[:3, 3], dims[0]))
            else:
                out.append(cylinder(label, dims[1], dims[0], X))
    return Scene(obstacles=out, name=name)


def load_moveit_scene(path: str | Path) -> Scene:
    """Read a MoveIt planning-scene YAML file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise FileFormatError(str(path), type(error).__name__, "a MoveIt scene YAML") from None
    if not isinstance(data, dict):
        raise FileFormatError(str(path), type(data).__name__, "a mapping")
    return scene_from_moveit(data, name=path.stem)


def request_from_moveit(d: dict, joint_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal joint vectors [rad] of a MoveIt motion-plan request, in ``joint_names`` order.

    Joints absent from the start state are 0; every planned joint needs a goal constraint.
    """
    js = (d.get("start_state") or {}).get("joint_state") or {}
    start = dict(zip(js.get("name", []), js.get("position", []), strict=False))
    q_start = np.array([float(start.get(n, 0.0)) for n in joint_names])
    goals = d.get("goal_constraints") or []
    if not goals:
        raise InvalidInput("goal_constraints", goals, "at least one goal constraint")
    goal = {c["joint_name"]: float(c["position"]) for c in goals[0].get("joint_constraints", [])}
    missing = [n for n in joint_names if n not in goal]
    if missing:
        raise InvalidInput(
            "goal_constraints[0].joint_constraints", missing[0], "a goal for every arm joint"
        )
    return q_start, np.array([goal[n] for n in joint_names])


def load_moveit_request(path: str | Path, joint_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a MoveIt request YAML file; see :func:`request_from_moveit`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise FileFormatError(str(path), type(error).__name__, "a MoveIt request YAML") from None
    return request_from_moveit(data, joint_names)

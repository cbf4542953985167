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

from arm.errors import FileFormatError, InvalidInput, UnknownName
from arm.io.read import load_yaml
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


def _numbers(field: str, value: Any, size: int | None = None) -> np.ndarray:
    """``value`` as finite floats (``size`` of them when given), else InvalidInput."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = np.full(1, np.nan)
    if array.ndim != 1 or (size is not None and array.shape != (size,)):
        raise InvalidInput(field, value, f"{size} numbers" if size else "a list of numbers")
    if not np.all(np.isfinite(array)):
        raise InvalidInput(field, value, "finite numbers")
    return array


def _pose(field: str, p: Any) -> np.ndarray:
    if p is None:
        return np.eye(4)
    if not isinstance(p, dict):
        raise InvalidInput(field, p, "a pose with position and orientation")
    X = np.eye(4)
    X[:3, 3] = _numbers(f"{field}.position", p.get("position", [0, 0, 0]), 3)
    q = _numbers(f"{field}.orientation", p.get("orientation", [0, 0, 0, 1]), 4)
    if np.linalg.norm(q) < 1e-9:
        raise InvalidInput(f"{field}.orientation", p.get("orientation"), "a non-zero quaternion")
    X[:3, :3] = rotation_from_quaternion(q)
    return X


def _mapping(field: str, value: Any) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InvalidInput(field, value, "a mapping")
    return value


def _list(field: str, value: Any) -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise InvalidInput(field, value, "a list")
    return value


def scene_from_moveit(d: dict, *, name: str = "moveit") -> Scene:
    """A :class:`Scene` from a parsed MoveIt planning-scene mapping (``world.collision_objects``).

    Objects with one primitive keep the object id as name; with several, ``id/k``.
    """
    world = _mapping("world", d.get("world"))
    objects = _list("world.collision_objects", world.get("collision_objects"))
    out: list[Primitive] = []
    for i, obj in enumerate(objects):
        f = f"world.collision_objects[{i}]"
        if not isinstance(obj, dict):
            raise InvalidInput(f, obj, "a collision object mapping")
        oid = str(obj.get("id", f"object{i}"))
        X_WO = _pose(f"{f}.pose", obj.get("pose"))
        prims = _list(f"{f}.primitives", obj.get("primitives"))
        poses = _list(f"{f}.primitive_poses", obj.get("primitive_poses"))
        if len(prims) != len(poses):
            raise InvalidInput(
                f"{f}.primitive_poses", len(poses), f"{len(prims)} poses (one per primitive)"
            )
        for k, (prim, pose) in enumerate(zip(prims, poses, strict=True)):
            pf = f"{f}.primitives[{k}]"
            kind = prim.get("type") if isinstance(prim, dict) else None
            if kind not in MOVEIT_TYPES:
                raise UnknownName(f"{pf}.type", kind, MOVEIT_TYPES)
            need = {"box": 3, "sphere": 1, "cylinder": 2}[kind]
            dims = _numbers(f"{pf}.dimensions", prim.get("dimensions", []), need)
            X = X_WO @ _pose(f"{f}.primitive_poses[{k}]", pose)
            label = oid if len(prims) == 1 else f"{oid}/{k}"
            if np.any(dims <= 0):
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
    data = load_yaml(path, "MoveIt scene", expected="a MoveIt scene YAML")
    if not isinstance(data, dict):
        raise FileFormatError(str(path), type(data).__name__, "a mapping")
    return scene_from_moveit(data, name=path.stem)


def request_from_moveit(d: dict, joint_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal joint vectors [rad] of a MoveIt motion-plan request, in ``joint_names`` order.

    Joints absent from the start state are 0; every planned joint needs a goal constraint.
    """
    if not isinstance(d, dict):
        raise InvalidInput("request", type(d).__name__, "a mapping (a MoveIt motion-plan request)")
    js = _mapping(
        "start_state.joint_state", _mapping("start_state", d.get("start_state")).get("joint_state")
    )
    names = _list("start_state.joint_state.name", js.get("name"))
    positions = _numbers("start_state.joint_state.position", js.get("position", []))
    if len(positions) < len(names):
        raise InvalidInput(
            "start_state.joint_state.position",
            len(positions),
            f"{len(names)} positions (one per name)",
        )
    start = dict(zip(names, positions, strict=False))
    q_start = np.array([float(start.get(n, 0.0)) for n in joint_names])
    goals = _list("goal_constraints", d.get("goal_constraints"))
    if not goals:
        raise InvalidInput("goal_constraints", goals, "at least one goal constraint")
    goal = {}
    first = _mapping("goal_constraints[0]", goals[0])
    for k, c in enumerate(
        _list("goal_constraints[0].joint_constraints", first.get("joint_constraints"))
    ):
        f = f"goal_constraints[0].joint_constraints[{k}]"
        if not isinstance(c, dict) or "joint_name" not in c:
            raise InvalidInput(f, c, "a mapping with joint_name and position")
        position = c.get("position")
        if isinstance(position, bool) or not isinstance(position, (int, float)):
            raise InvalidInput(f"{f}.position", position, "a finite joint position [rad]")
        if not np.isfinite(position):
            raise InvalidInput(f"{f}.position", position, "a finite joint position [rad]")
        goal[c["joint_name"]] = float(position)
    missing = [n for n in joint_names if n not in goal]
    if missing:
        raise InvalidInput(
            "goal_constraints[0].joint_constraints", missing[0], "a goal for every arm joint"
        )
    return q_start, np.array([goal[n] for n in joint_names])


def load_moveit_request(path: str | Path, joint_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a MoveIt request YAML file; see :func:`request_from_moveit`."""
    path = Path(path)
    data = load_yaml(path, "MoveIt request", expected="a MoveIt request YAML")
    return request_from_moveit(data, joint_names)

"""Build the kernels' records (:mod:`planning.collision.records`) from bodies and primitives."""

from __future__ import annotations

import numpy as np

from planning.collision.records import Bodies, Covers, Obstacles, ObstacleType
from planning.collision.robot import RobotBody
from planning.scene import Primitive

COARSE_CELL = 0.05  # [m] grid cell grouping a body's fine spheres under one coarse sphere
TYPE_CODES = {
    "box": ObstacleType.BOX,
    "sphere": ObstacleType.SPHERE,
    "cylinder": ObstacleType.CYLINDER,
    "capsule": ObstacleType.CAPSULE,
    "plane": ObstacleType.HALFSPACE,
}


def enclosing(spheres: np.ndarray) -> list[float]:
    """A sphere containing every sphere of ``spheres`` (S, 4): AABB centre, farthest extent."""
    lo = (spheres[:, :3] - spheres[:, 3:]).min(0)
    hi = (spheres[:, :3] + spheres[:, 3:]).max(0)
    centre = (lo + hi) / 2
    r = float(np.max(np.linalg.norm(spheres[:, :3] - centre, axis=1) + spheres[:, 3]))
    return [*centre, r * (1 + 1e-12) + 1e-12]


def bounding_capsule(spheres: np.ndarray) -> list[list[float]]:
    """A capsule containing every sphere of ``spheres`` (S, 4), as two rows (end point, radius)
    [m]: its axis the principal axis of the centres between their extreme projections, its
    radius the largest distance of a sphere's far side from that segment. A long link's
    capsule is far tighter than its bounding sphere (the UR5 upper arm: ~7 cm against ~30 cm)."""
    c = spheres[:, :3]
    mean = c.mean(0)
    u = np.array([1.0, 0.0, 0.0])
    if len(c) > 1 and np.ptp(c, axis=0).max() > 0.0:
        u = np.linalg.svd(c - mean, full_matrices=False)[2][0]
    t = (c - mean) @ u
    p0, p1 = mean + t.min() * u, mean + t.max() * u
    seg = p1 - p0
    ss = float(seg @ seg)
    s = np.clip((c - p0) @ seg / ss, 0.0, 1.0) if ss > 0.0 else np.zeros(len(c))
    r = float(np.max(np.linalg.norm(c - (p0 + s[:, None] * seg), axis=1) + spheres[:, 3]))
    r = r * (1 + 1e-12) + 1e-12
    return [[*p0, r], [*p1, r]]


def pack_covers(bodies: list[RobotBody], coarse_cell: float = COARSE_CELL) -> Covers:
    """The :class:`Covers` of ``bodies`` (arm and attached, spheres in their prefix frames):
    each body's fine spheres grouped by a grid of ``coarse_cell`` [m] under coarse spheres,
    plus one bounding sphere and one bounding capsule (two end rows) per body."""
    fine, coarse, bound, caps, f_joint, c_joint = [], [], [], [], [], []
    c_first, b_first = [0], [0]
    for body in bodies:
        sp = body.spheres
        keys = np.floor(sp[:, :3] / coarse_cell).astype(np.int64)
        _, group = np.unique(keys, axis=0, return_inverse=True)
        group = group.ravel()
        for g in range(int(group.max()) + 1):
            members = sp[group == g]
            coarse.append(enclosing(members))
            fine.append(members)
            c_first.append(c_first[-1] + len(members))
        b_first.append(len(coarse))
        bound.append(enclosing(sp))
        caps += bounding_capsule(sp)
        f_joint += [body.joint] * len(sp)
        c_joint += [body.joint] * (b_first[-1] - b_first[-2])
    fine_arr = np.concatenate(fine) if fine else np.zeros((0, 4))
    coarse_arr = np.array(coarse).reshape(-1, 4)
    bound_arr = np.array(bound).reshape(-1, 4)
    caps_arr = np.array(caps).reshape(-1, 4)
    joints = [b.joint for b in bodies]
    return Covers(
        joint=np.array(f_joint + c_joint + joints + [j for j in joints for _ in (0, 1)], np.int64),
        local=np.ascontiguousarray(np.concatenate([fine_arr, coarse_arr, bound_arr, caps_arr])),
        c_first=np.array(c_first, dtype=np.int64),
        b_first=np.array(b_first, dtype=np.int64),
        coarse0=len(fine_arr),
        bound0=len(fine_arr) + len(coarse_arr),
        cap0=len(fine_arr) + len(coarse_arr) + len(bound_arr),
    )


def pack_bodies(
    bodies: list[RobotBody], C: np.ndarray, rates: np.ndarray, pair_rates: np.ndarray
) -> Bodies:
    """The :class:`Bodies` record: chain constants C (dof+1, 4, 4), each body's joint (bodies
    on the fixed base are not checked against obstacles), rates (B, dof) and pair_rates
    (P, dof) [m/rad]."""
    joints = [b.joint for b in bodies]
    return Bodies(
        C=np.ascontiguousarray(C, dtype=float),
        body_joint=np.array(joints, dtype=np.int64),
        obs_mask=np.array([j > 0 for j in joints], dtype=np.bool_),
        rates=np.ascontiguousarray(rates, dtype=float),
        pair_rates=np.ascontiguousarray(pair_rates, dtype=float).reshape(-1, rates.shape[1]),
    )


def pack_obstacles(obstacles: list[Primitive]) -> Obstacles:
    """The :class:`Obstacles` of scene primitives (poses X_BO inverted to X_OB)."""
    no = len(obstacles)
    kind = np.array([TYPE_CODES[p.type] for p in obstacles], dtype=np.int64)
    X_OB = np.zeros((no, 4, 4))
    param = np.zeros((no, 3))
    centre = np.zeros((no, 3))
    radius = np.zeros(no)
    for i, p in enumerate(obstacles):
        X = p.X_BO
        X_OB[i] = np.eye(4)
        X_OB[i, :3, :3] = X[:3, :3].T
        X_OB[i, :3, 3] = -X[:3, :3].T @ X[:3, 3]
        if p.type == "box":
            param[i] = p.size / 2
        elif p.type == "sphere":
            param[i, 0] = p.radius
        elif p.type in ("cylinder", "capsule"):
            param[i, :2] = (p.radius, p.length / 2)
        centre[i] = X[:3, 3]
        radius[i] = p.bounding_radius() if p.type != "plane" else 0.0
    return Obstacles(kind=kind, X_OB=X_OB, param=param, centre=centre, radius=radius)

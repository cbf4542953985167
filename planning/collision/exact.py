"""Exact geometry with python-fcl: the judge of every state and edge the screen cannot clear.

Robot bodies keep their true geometry (URDF meshes as BVH models, or primitives); obstacles are
FCL boxes, spheres, cylinders, capsules and half-spaces. Queries are per (body, obstacle) or per
(body, body) pair, with poses set from the chain prefix frames.
"""

from __future__ import annotations

import fcl
import numpy as np

from planning.collision.robot import RobotBody
from planning.scene import Primitive


def _transform(X: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(X[:3, :3]), np.ascontiguousarray(X[:3, 3]))


def body_geometry(body: RobotBody) -> fcl.CollisionGeometry:
    """The FCL geometry of a robot body, in its G frame."""
    if body.kind == "mesh":
        m = fcl.BVHModel()
        m.beginModel(len(body.vertices), len(body.triangles))
        m.addSubModel(body.vertices, body.triangles)
        m.endModel()
        return m
    if body.kind == "box":
        return fcl.Box(*map(float, body.size))
    if body.kind == "sphere":
        return fcl.Sphere(body.radius)
    if body.kind == "cylinder":
        return fcl.Cylinder(body.radius, body.length)
    return fcl.Capsule(body.radius, body.length)


def obstacle_object(p: Primitive) -> fcl.CollisionObject:
    """An FCL collision object for a scene primitive, placed at its pose."""
    if p.type == "plane":
        n = p.X_BO[:3, 2]
        return fcl.CollisionObject(fcl.Halfspace(n, float(n @ p.X_BO[:3, 3])), fcl.Transform())
    if p.type == "box":
        g = fcl.Box(*map(float, p.size))
    elif p.type == "sphere":
        g = fcl.Sphere(p.radius)
    elif p.type == "cylinder":
        g = fcl.Cylinder(p.radius, p.length)
    else:
        g = fcl.Capsule(p.radius, p.length)
    return fcl.CollisionObject(g, _transform(p.X_BO))


class ExactModel:
    """FCL objects of the robot bodies and the obstacles, with pair queries."""

    def __init__(self, bodies: list[RobotBody], obstacles: list[Primitive]):
        self.bodies = bodies
        self.robot = [fcl.CollisionObject(body_geometry(b), fcl.Transform()) for b in bodies]
        self.obstacles = [obstacle_object(p) for p in obstacles]

    def set_pose(self, P: np.ndarray, which=None) -> None:
        """Place the robot bodies (all, or indices ``which``) from prefix frames P (dof+1, 4, 4)."""
        for i in range(len(self.bodies)) if which is None else which:
            b = self.bodies[i]
            self.robot[i].setTransform(_transform(P[b.joint] @ b.X_PG))

    def collide_obstacle(self, body: int, obstacle: int) -> bool:
        """True if body and obstacle overlap (touching counts)."""
        return (
            fcl.collide(
                self.robot[body],
                self.obstacles[obstacle],
                fcl.CollisionRequest(),
                fcl.CollisionResult(),
            )
            > 0
        )

    def collide_pair(self, a: int, b: int) -> bool:
        """True if robot bodies a and b overlap."""
        return (
            fcl.collide(self.robot[a], self.robot[b], fcl.CollisionRequest(), fcl.CollisionResult())
            > 0
        )

    def distance_obstacle(self, body: int, obstacle: int) -> float:
        """Distance [m] between body and obstacle; <= 0 when they overlap."""
        if self.collide_obstacle(body, obstacle):
            return 0.0
        return max(
            0.0,
            float(
                fcl.distance(
                    self.robot[body],
                    self.obstacles[obstacle],
                    fcl.DistanceRequest(),
                    fcl.DistanceResult(),
                )
            ),
        )

    def distance_pair(self, a: int, b: int) -> float:
        """Distance [m] between robot bodies a and b; 0 when they overlap."""
        if self.collide_pair(a, b):
            return 0.0
        return max(
            0.0,
            float(
                fcl.distance(
                    self.robot[a], self.robot[b], fcl.DistanceRequest(), fcl.DistanceResult()
                )
            ),
        )

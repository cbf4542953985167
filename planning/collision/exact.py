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


def hull_geometry(body: RobotBody) -> fcl.CollisionGeometry | None:
    """The convex hull of a mesh body (None for primitives): it contains the mesh, so its
    distance to anything is a lower bound of the mesh's, and GJK on it is fast."""
    if body.kind != "mesh":
        return None
    from scipy.spatial import ConvexHull

    hull = ConvexHull(body.vertices)
    keep = hull.vertices
    remap = np.full(len(body.vertices), -1)
    remap[keep] = np.arange(len(keep))
    tris = remap[hull.simplices]
    faces = np.hstack([np.full((len(tris), 1), 3), tris]).ravel()
    return fcl.Convex(np.ascontiguousarray(body.vertices[keep]), len(tris), faces)


def _support_points(body: RobotBody) -> tuple[np.ndarray, float]:
    """Points and radius whose swept spheres give the body's extreme points along any
    direction: mesh vertices (radius 0), sphere centre or capsule ends (radius r)."""
    if body.kind == "mesh":
        return np.asarray(body.vertices, float), 0.0
    if body.kind == "sphere":
        return np.zeros((1, 3)), body.radius
    if body.kind == "capsule":
        return np.array([[0, 0, -body.length / 2], [0, 0, body.length / 2]]), body.radius
    return np.zeros((1, 3)), 0.0  # box and cylinder have their own closed forms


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


HULL_TRUST = 1e-3  # [m] hull distances above this are used as (lower-bound) distances
_GEOMETRY: dict[int, tuple[tuple, list]] = {}


def _shared_geometry(bodies: tuple[RobotBody, ...]) -> list:
    hit = _GEOMETRY.get(id(bodies))
    if hit is None or hit[0] is not bodies:
        hit = (bodies, [(body_geometry(b), hull_geometry(b)) for b in bodies])
        _GEOMETRY[id(bodies)] = hit
    return hit[1]


class ExactModel:
    """FCL objects of the robot bodies and the obstacles, with pair queries."""

    def __init__(
        self,
        bodies: list[RobotBody],
        obstacles: list[Primitive],
        *,
        shared: tuple[RobotBody, ...] = (),
        n_shared: int = 0,
    ):
        """``bodies[:n_shared]`` are the cached arm bodies ``shared``: their FCL geometry
        (BVH models take a while to build) is built once per cached tuple and reused."""
        self.bodies = bodies
        geoms = _shared_geometry(shared)[:n_shared] if n_shared else []
        geoms = list(geoms) + [(body_geometry(b), hull_geometry(b)) for b in bodies[n_shared:]]
        self.robot = [fcl.CollisionObject(g, fcl.Transform()) for g, _ in geoms]
        self.hulls = [
            None if h is None else fcl.CollisionObject(h, fcl.Transform()) for _, h in geoms
        ]
        self.obstacles = [obstacle_object(p) for p in obstacles]
        # half-spaces are handled in closed form: python-fcl 0.7.0.11's distance to a
        # Halfspace (or Plane) segfaults for every shape (tests/test_collision_fcl_plane.py)
        self.planes = [
            (p.X_BO[:3, 2].copy(), float(p.X_BO[:3, 2] @ p.X_BO[:3, 3]))
            if p.type == "plane"
            else None
            for p in obstacles
        ]
        self.poses = [np.eye(4) for _ in bodies]
        self.support_points = [_support_points(b) for b in bodies]

    def set_pose(self, P: np.ndarray, which=None) -> None:
        """Place the robot bodies (all, or indices ``which``) from prefix frames P (dof+1, 4, 4)."""
        for i in range(len(self.bodies)) if which is None else which:
            b = self.bodies[i]
            X_BG = P[b.joint] @ b.X_PG
            self.poses[i] = X_BG
            X = _transform(X_BG)
            self.robot[i].setTransform(X)
            if self.hulls[i] is not None:
                self.hulls[i].setTransform(X)

    def plane_distance(self, body: int, obstacle: int) -> float:
        """Signed distance [m] of a body above a half-space obstacle (closed form)."""
        n, offset = self.planes[obstacle]
        b = self.bodies[body]
        X = self.poses[body]
        pts, radius = self.support_points[body]
        if b.kind == "box":
            h = b.size / 2
            return float(n @ X[:3, 3] - offset - np.abs(X[:3, :3].T @ n) @ h)
        if b.kind == "cylinder":
            c = abs(float(n @ X[:3, 2]))
            return float(
                n @ X[:3, 3] - offset - b.length / 2 * c - b.radius * np.sqrt(max(0.0, 1 - c * c))
            )
        world = pts @ X[:3, :3].T + X[:3, 3]
        return float((world @ n).min() - offset - radius)

    def collide_obstacle(self, body: int, obstacle: int) -> bool:
        """True if body and obstacle overlap (touching counts)."""
        if self.planes[obstacle] is not None:
            return self.plane_distance(body, obstacle) <= 0.0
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
        """Distance [m] between body and obstacle (0 when they overlap), or a lower bound of
        it: for meshes the distance of the convex hull when that is clearly positive."""
        if self.planes[obstacle] is not None:
            return max(0.0, self.plane_distance(body, obstacle))
        hull = self.hulls[body]
        if hull is not None:
            d = fcl.distance(
                hull, self.obstacles[obstacle], fcl.DistanceRequest(), fcl.DistanceResult()
            )
            if d > HULL_TRUST:
                return float(d)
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
        """Distance [m] between robot bodies a and b (0 when they overlap), or a lower bound
        of it from their convex hulls when that is clearly positive."""
        ha = self.hulls[a] or self.robot[a]
        hb = self.hulls[b] or self.robot[b]
        if ha is not self.robot[a] or hb is not self.robot[b]:
            d = fcl.distance(ha, hb, fcl.DistanceRequest(), fcl.DistanceResult())
            if d > HULL_TRUST:
                return float(d)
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

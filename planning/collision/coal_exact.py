"""Exact state checks with Pinocchio's coal (C++ ``computeCollisions`` over every pair in one
call), used for the states the sphere screen cannot clear on URDF arms. python-fcl stays the
judge of certification (distances); coal only answers "is this state in collision".
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)


def _shape(kind: str, size, radius: float, length: float):
    import coal

    if kind == "box":
        return coal.Box(*map(float, size))
    if kind == "sphere":
        return coal.Sphere(float(radius))
    if kind == "cylinder":
        return coal.Cylinder(float(radius), float(length))
    if kind == "capsule":
        return coal.Capsule(float(radius), float(length))
    return None


_GEOMETRY: dict[int, tuple] = {}


def urdf_geometry(arm):
    """The arm's URDF collision GeometryModel, loaded once per arm object (copy before use)."""
    import pinocchio as pin

    hit = _GEOMETRY.get(id(arm))
    if hit is None or hit[0] is not arm:
        geom = pin.buildGeomFromUrdf(
            arm.model,
            str(arm.urdf_path),
            pin.GeometryType.COLLISION,
            package_dirs=[str(arm.urdf_path.parent)],
        )
        hit = (arm, geom)
        _GEOMETRY[id(arm)] = hit
    return hit[1]


class CoalStates:
    """Robot bodies (URDF collision geometry, attached primitives), obstacles and the same
    pairs as the CollisionChecker, in one pinocchio GeometryModel."""

    def __init__(self, arm, bodies, n_urdf: int, obstacles, pairs: np.ndarray, obs_mask):
        import pinocchio as pin

        self.pin = pin
        self.model = arm.model
        self.data = self.model.createData()
        geom = urdf_geometry(arm).copy()
        if len(geom.geometryObjects) != n_urdf:
            raise ValueError("URDF geometry does not match the checker's bodies")
        for b in bodies[n_urdf:]:  # attached primitives, placed in their joint frame
            frame = next(f for f in self.model.frames if f.parentJoint == b.joint)
            shape = _shape(b.kind, b.size, b.radius, b.length)
            X_JP = self._joint_from_prefix(arm, b.joint)
            geom.addGeometryObject(
                pin.GeometryObject(b.name, b.joint, 0, pin.SE3(X_JP @ b.X_PG), shape)
            )
            del frame
        ids = []
        for k, p in enumerate(obstacles):
            shape = _shape(p.type, p.size, p.radius, p.length)
            if shape is None:  # half-space: a huge box below the plane
                import coal

                X = p.X_BO.copy()
                X[:3, 3] = X[:3, 3] - X[:3, 2] * 50.0
                shape = coal.Box(200.0, 200.0, 100.0)
                ids.append(
                    geom.addGeometryObject(pin.GeometryObject(f"obs{k}", 0, 0, pin.SE3(X), shape))
                )
                continue
            ids.append(
                geom.addGeometryObject(pin.GeometryObject(f"obs{k}", 0, 0, pin.SE3(p.X_BO), shape))
            )
        for b in range(len(bodies)):
            if obs_mask[b]:
                for g in ids:
                    geom.addCollisionPair(pin.CollisionPair(b, g))
        for a, b in pairs:
            geom.addCollisionPair(pin.CollisionPair(int(a), int(b)))
        self.geom = geom
        self.gdata = geom.createData()

    @staticmethod
    def _joint_from_prefix(arm, joint: int) -> np.ndarray:
        """X_{J P}: the prefix frame P_j in pinocchio's joint frame j (inverse of A_j^T)."""
        from planning.collision.robot import _prefix_frames

        return np.linalg.inv(_prefix_frames(arm)[joint])

    def in_collision(self, q: np.ndarray) -> bool:
        """True if any pair touches at ``q``."""
        return bool(
            self.pin.computeCollisions(self.model, self.data, self.geom, self.gdata, q, True)
        )

"""Collision checking: robot bodies, sphere screen, exact FCL checks and certified motions."""

from planning.collision.checker import CollisionChecker, EdgeResult, PathCertificate
from planning.collision.robot import Attached, RobotBody

__all__ = ["Attached", "CollisionChecker", "EdgeResult", "PathCertificate", "RobotBody"]

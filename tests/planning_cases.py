"""Shared planning test cases: a wall across a UR5e joint motion, a dense exact re-check, and a
closed-form segment-box test for joint-space stand-ins."""

from __future__ import annotations

import numpy as np

from planning.collision import CollisionChecker
from planning.scene import Scene, box, plane

Q_START = np.array([1.2, -1.2, 1.5, -1.9, -1.57, 0.0])
Q_GOAL = np.array([-1.2, -1.2, 1.5, -1.9, -1.57, 0.0])


def wall_checker() -> CollisionChecker:
    """A wall in the way of the straight joint motion from Q_START to Q_GOAL (ur5e)."""
    X = np.eye(4)
    X[:3, 3] = (-0.6, -0.1, 0.2)
    scene = Scene([box("wall", [0.1, 0.6, 0.6], X), plane("ground", [0, 0, 1], -0.1)])
    return CollisionChecker("ur5e", scene)


def dense_hits(checker: CollisionChecker, path: np.ndarray, step: float = 0.002) -> int:
    """Exact state checks every ``step`` rad (largest joint) along the path; returns the hits."""
    hits = 0
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        hits += sum(checker.in_collision(a + t * (b - a)) for t in np.linspace(0, 1, n + 1))
    return hits


def near_contact(checker: CollisionChecker, qa=Q_START, qb=Q_GOAL, n: int = 400) -> np.ndarray:
    """The first configuration along qa -> qb (n steps) that the cover spheres cannot clear
    while the exact geometry keeps at least 1 mm of clearance (a near-contact grasp)."""
    Q = qa + np.linspace(0.0, 1.0, n + 1)[:, None] * (qb - qa)
    for q, b in zip(Q, checker.cover_bounds(Q, 0.01), strict=True):
        if b <= 0.0 and checker.clearance(q) >= 1e-3:
            return q
    raise AssertionError("no near-contact configuration on the segment")


def segment_meets_box(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Slab test (closed form): does the segment a -> b meet the axis-aligned box [lo, hi]."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for j in range(a.shape[0]):
        if abs(d[j]) < 1e-15:
            if not lo[j] <= a[j] <= hi[j]:
                return False
            continue
        u, v = (lo[j] - a[j]) / d[j], (hi[j] - a[j]) / d[j]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 > t1:
            return False
    return True


def box_shell(prefix: str, center, inner: float, wall: float, open_side: str | None = None):
    """Six (or five) thin boxes around ``center``: a cage of inner half-size ``inner``."""
    boxes = []
    c = np.asarray(center, dtype=float)
    for axis, name in enumerate("xyz"):
        for sign, side in ((1, "+"), (-1, "-")):
            if open_side == f"{side}{name}":
                continue
            size = [2 * inner + 2 * wall] * 3
            size[axis] = wall
            xyz = c.copy()
            xyz[axis] += sign * (inner + wall / 2)
            boxes.append(
                {"name": f"{prefix}{side}{name}", "type": "box", "size": size, "xyz": xyz.tolist()}
            )
    return boxes

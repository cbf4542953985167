"""The corridor of an approach line: a cheap test, before any IK, of what the gripper sweeps.

The approach is a straight translation of the TCP along its own z axis (the approach axis),
and both bodies attached to the TCP lie on that axis: the gripper (a capsule from ``from`` to
``to`` on T's z) and, in front of it, the held-fruit sphere (centre on T's z). So the volume
they sweep from the pre-grasp to the grasp is exactly two capsules: the gripper's from its
``from`` point at the pre-grasp to its ``to`` point at the grasp, and the sphere's from its
centre at the pre-grasp to its centre at the grasp. :class:`Corridors` tests them against
the bodies the approach checker holds them to (:class:`planning.collision.soft.
SoftContactChecker`'s ``tool`` part: hard bodies as they are, soft ones eroded by their
budgets; the target and the picked fruits ignored, planes left to the checker).

A corridor that meets something is a line that the approach's certified check would refuse
as well; a free corridor says nothing of the arm's links, which the approach stage checks.
The dense approach search (:class:`planning.picking.stages.Approach`) screens its hundreds of
candidates with it, so the costly IK and collision checks run on lines that can be free.
"""

from __future__ import annotations

import fcl
import numpy as np

from planning.collision.exact import obstacle_object
from planning.collision.soft import eroded
from planning.picking.checking import MIN_CLEARANCE

#: Clearance [m] a free corridor keeps from every body: the least clearance of a grasp. Not
#: more: a fruit resting on a branch is held as a sphere that keeps MIN_CLEARANCE plus
#: :data:`planning.picking.resting.DEFICIT_MARGIN` from it on the far side, so a 2 mm margin
#: refused every line to such fruit (bench orchard seed 1 apple10 and seed 8 apple11 lost).
CORRIDOR_MARGIN = MIN_CLEARANCE


def _capsule(a: np.ndarray, b: np.ndarray, radius: float) -> tuple:
    """(fcl object, centre (3,), bounding radius [m]) of the capsule ``a -> b`` [m] (3,)."""
    from arm.transforms import frame_along

    length = float(np.linalg.norm(b - a))
    X = np.eye(4) if length < 1e-12 else frame_along(a, b)
    X[:3, 3] = (a + b) / 2
    obj = fcl.CollisionObject(
        fcl.Capsule(float(radius), max(length, 1e-9)),
        fcl.Transform(np.ascontiguousarray(X[:3, :3]), np.ascontiguousarray(X[:3, 3])),
    )
    return obj, X[:3, 3].copy(), length / 2 + float(radius)


class Corridors:
    """Swept-volume tests of the approach lines of one fruit.

    Args:
        context: the pick context (scene, gripper, picked fruits).
        fruit_id: the target fruit (ignored, with the fruits already picked).
        margin: clearance [m] the swept volume must keep from every body (its capsules are
            inflated by it): the grasp must keep
            :data:`planning.picking.checking.MIN_CLEARANCE` from everything but the target, so
            a line that passes a branch closer than that is refused here, before it takes
            one of the dense search's few IK slots.
    """

    def __init__(self, context, fruit_id: str, *, margin: float = CORRIDOR_MARGIN):
        from planning.collision.soft import _allowed

        self.margin = float(margin)
        skip = set(context.target_ignores(fruit_id))
        prims = [
            eroded(p) if p.soft else p
            for p in context.scene.primitives()
            if p.type != "plane" and not _allowed(p, skip)
        ]
        self._objects = [obstacle_object(p) for p in prims]
        self._centres = np.array([p.center for p in prims]).reshape(-1, 3)
        self._radii = np.array([p.bounding_radius() for p in prims])
        body = context.gripper.body()
        self._body = (float(body["from"][2]), float(body["to"][2]), float(body["radius"]))
        radius = context.radius_of(fruit_id)
        self._held = None
        if context.gripper.holds_sphere and radius > 0:
            self._held = (float(context.gripper.held_fruit(radius)["center"][2]), radius)

    def free(self, candidate) -> bool:
        """The volume the gripper and held-fruit sphere sweep along ``candidate``'s approach
        line (pre-grasp to grasp) meets none of the bodies."""
        p0, p1 = candidate.X_BT_pre[:3, 3], candidate.X_BT[:3, 3]
        z = candidate.X_BT[:3, 2]
        z_from, z_to, r_body = self._body
        sweeps = [(p0 + z_from * z, p1 + z_to * z, r_body)]
        if self._held is not None:
            z_held, r_held = self._held
            sweeps.append((p0 + z_held * z, p1 + z_held * z, r_held))
        request = fcl.CollisionRequest()
        for a, b, r in sweeps:
            obj, centre, reach = _capsule(a, b, r + self.margin)
            near = np.flatnonzero(
                np.linalg.norm(self._centres - centre, axis=1) < self._radii + reach
            )
            for k in near:
                if fcl.collide(obj, self._objects[k], request, fcl.CollisionResult()):
                    return False
        return True

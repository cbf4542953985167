"""The gripper on the arm's TCP: where it grasps and the collision geometry it adds.

Frames: T is the arm's TCP (``arm.fk(q)``), G the gripper's grasp point. ``X_TG`` is a pure
offset along T's z axis, so the tool z axis of T and G is the same line: the approach axis.
The attached collision geometry is given in T and is passed to the collision checker as
primitives fixed to the arm's ``tcp`` frame.

A gripper is mounted at T (``in_tool=False``: the arm spec's ``tool:`` ends where the gripper
starts, the flange on the shipped arms; G is ``length`` beyond T) or is the arm spec's tool
itself (``in_tool=True``: the spec's ``tool:`` already ends at G, so ``X_TG`` is the identity
and the body reaches ``length`` back from T toward the flange). A gripper file says which
(``in_tool: true | false | auto``, :mod:`planning.picking.gripper_file`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arm.errors import InvalidInput, UnknownName

#: Gripper kinds: closing fingers, a vacuum tube (the fruit is sucked onto its mouth) and a
#: stem cutter (nothing held as geometry).
KINDS = ("fingers", "vacuum_tube", "cutter")


@dataclass(frozen=True)
class Gripper:
    """A fruit gripper (or grape cutter) on the arm's TCP.

    Attributes:
        name: label used in reasons and plan files.
        length: distance from the arm's TCP T to the grasp point G along T's z axis [m].
        radius: radius of the gripper body, a capsule from T to just short of G [m].
        finger_clearance: the body capsule ends this far before G [m], so that at the grasp
            the body stays out of the fruit while G sits on the fruit surface.
        surface_offset: where G stops relative to the fruit surface along the approach axis
            [m]; negative values go into the fruit (fingers closing around it).
        close_time: time to close the gripper [s].
        open_time: time to open it (release) [s].
        holds_sphere: the held fruit sits in front of G, centred on the tool z axis, and is
            attached as a sphere there (False for a cutter: a grape bunch hangs below the cut
            and is not modelled as attached geometry).
        kind: one of :data:`KINDS`.
        in_tool: the arm's TCP T already is the grasp point G (see the module docstring).
    """

    name: str = "soft-finger gripper"
    length: float = 0.16
    radius: float = 0.035
    finger_clearance: float = 0.045
    surface_offset: float = -0.01
    close_time: float = 0.25
    open_time: float = 0.2
    holds_sphere: bool = True
    extra: dict[str, Any] = field(default_factory=dict)
    kind: str = "fingers"
    in_tool: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UnknownName("gripper.kind", self.kind, KINDS)
        for name in ("length", "radius", "close_time", "open_time"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"gripper.{name}", value, "a positive number")
        if not (np.isfinite(self.finger_clearance) and 0 <= self.finger_clearance < self.length):
            raise InvalidInput(
                "gripper.finger_clearance", self.finger_clearance, f"in [0, {self.length}) m"
            )
        if not np.isfinite(self.surface_offset):
            raise InvalidInput("gripper.surface_offset", self.surface_offset, "a finite offset")

    @property
    def reach(self) -> float:
        """Distance from the arm's TCP T to the grasp point G along T's z axis [m]: ``length``,
        or 0 when the arm's tool already is the gripper (``in_tool``)."""
        return 0.0 if self.in_tool else self.length

    @property
    def X_TG(self) -> np.ndarray:
        """Pose of the grasp point G in the arm's TCP frame T, 4x4."""
        X = np.eye(4)
        X[2, 3] = self.reach
        return X

    def body(self) -> dict[str, Any]:
        """The gripper body as a capsule primitive in T (``{type, from, to, radius}``)."""
        back = self.reach - self.length  # where the body starts on T's z axis [m]
        return {
            "name": "gripper",
            "type": "capsule",
            "frame": "tcp",
            "from": [0.0, 0.0, back + self.radius],
            "to": [0.0, 0.0, back + self.length - self.finger_clearance],
            "radius": self.radius,
        }

    def held_fruit(self, radius: float, name: str = "held_fruit") -> dict[str, Any]:
        """A held fruit of ``radius`` [m] as a sphere primitive in T, centred beyond G."""
        centre = self.reach + self.surface_offset + radius
        return {
            "name": name,
            "type": "sphere",
            "frame": "tcp",
            "center": [0.0, 0.0, centre],
            "radius": radius,
        }


#: A grape cutter: a slim body, the blade at G, no close-around offset.
GRAPE_CUTTER = Gripper(
    name="grape cutter",
    length=0.14,
    radius=0.025,
    finger_clearance=0.03,
    surface_offset=0.0,
    close_time=0.2,
    open_time=0.2,
    holds_sphere=False,
    kind="cutter",
)

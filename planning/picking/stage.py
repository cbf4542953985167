"""The stage framework: a pick is a sequence of named stages, each with its own result.

Like MoveIt Task Constructor: every stage is a small object with a ``name`` and a
``run(context, state) -> StageResult``. A stage reads what earlier stages left in the
:class:`PickState` and adds its own; it never raises for a planning failure, it returns a
result whose status is one of DESIGN.md's (``planned``, ``unreachable``, ``in_collision``,
``rejected``, ``failed``) with a reason a person understands.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from arm.trajectory import Trajectory
from planning.picking.status import PLANNED


@dataclass
class StageResult:
    """What one stage did.

    Attributes:
        name: the stage name (``transit``, ``approach``, ...).
        status: a DESIGN.md status; ``planned`` when the stage succeeded.
        reason: one human-readable line.
        trajectory: the timed motion this stage adds to the plan, or None (pure computation).
        planning_time_s: wall time the stage took [s].
        info: inspectable details (candidate counts, clearances, chosen solution, ...).
        gripper: ``close`` / ``open`` for gripper stages, else None.
        allowed: scene names the motion may touch (the fruit being grasped).
        attached: id of the fruit held during the motion, or None.
        held_radius: radius [m] of the held-fruit sphere the motion was checked with (None:
            the plan's default, ``gripper.held``).
        joined: the motion ends moving and the next stage's motion starts with the same joint
            velocity (:class:`planning.picking.join.JoinAtSpeed`): the plan runs them as one.
        soft: the motion was checked with soft contact allowed (the gripper and held fruit
            may push into soft bodies by their budgets; :mod:`planning.contact`).
    """

    name: str
    status: str = PLANNED
    reason: str = ""
    trajectory: Trajectory | None = None
    planning_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    gripper: str | None = None
    allowed: tuple[str, ...] = ()
    attached: tuple[str, ...] = ()
    held_radius: float | None = None
    joined: bool = False
    soft: bool = False

    @property
    def ok(self) -> bool:
        """The stage succeeded."""
        return self.status == PLANNED


@dataclass
class PickState:
    """What the stages of one pick share (filled in as they run).

    Attributes:
        q_start: configuration the pick starts from [rad], shape (6,).
        candidates: grasp candidates (from the grasp stage).
        options: ranked feasible (candidate, q_pre, q_grasp, clearance) tuples from the IK stage.
        chosen: the option the motions use.
        q: the configuration at the end of the last motion stage [rad], shape (6,).
        fruit_id: the fruit being picked.
        paths: certified paths a stage hands to a later one (by stage name).
        done: the latest result of each stage that ran (by stage name).
        long_retry: a transit from the start whose planner query times out is repeated with
            a longer budget (False while other grasp options remain to be tried first).
    """

    q_start: np.ndarray
    fruit_id: str = ""
    candidates: list = field(default_factory=list)
    options: list = field(default_factory=list)
    chosen: Any = None
    q: np.ndarray | None = None
    paths: dict[str, Any] = field(default_factory=dict)
    done: dict[str, Any] = field(default_factory=dict)
    long_retry: bool = True


class Stage(Protocol):
    """A named step of a pick."""

    name: str

    def run(self, context: Any, state: PickState) -> StageResult:
        """Do the stage's work; failures are returned, never raised."""
        ...

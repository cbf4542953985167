"""Typed records of the sphere screen: what the numba kernels take and what they return.

A :class:`CoverModel` is owned by :class:`planning.collision.checker.CollisionChecker` and passed
whole to every kernel (numba compiles NamedTuples of arrays as structs: one argument, fields
read by name). Its parts:

- :class:`Covers`: the arm's (and attached bodies') cover spheres in their prefix frames.
  Spheres are stored fine, then coarse, then one bounding sphere per body; a coarse sphere
  contains its fine spheres and a bounding sphere its body's coarse spheres, so pruning by an
  outer sphere never misses a closer inner pair. Last come two rows per body, the end points
  of a capsule containing the body's spheres (both rows carry its radius).
- :class:`Bodies`: the chain constants and, per body, its joint, whether it is checked against
  obstacles, and its motion-bound rates.
- :class:`Obstacles`: the scene's primitives, by :class:`ObstacleType`.
- ``pairs``: the self pairs' packed rows (:mod:`planning.collision.pair_tables`: bodies a, b and
  optionally a clearance table).

Results: :class:`StepBound` (one certified step of an edge walk), :class:`WalkResult` (a walk
of an edge, :class:`WalkStatus`); :class:`ItemKind` names what limits a step.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np


class ObstacleType(IntEnum):
    """Primitive codes of :attr:`Obstacles.kind` (parameters in :attr:`Obstacles.param`)."""

    BOX = 0  # half extents p0, p1, p2 [m]
    SPHERE = 1  # radius p0 [m]
    CYLINDER = 2  # radius p0, half length p1 [m], axis z
    CAPSULE = 3  # radius p0, half length p1 [m], axis z
    HALFSPACE = 4  # local z <= 0 (a plane; no bounding sphere)


class ItemKind(IntEnum):
    """What limits a walk step: a body against the obstacles, a self pair, or nothing."""

    NONE = -1
    BODY = 0
    PAIR = 1


class WalkStatus(IntEnum):
    """How an edge walk (:func:`planning.collision.kernels.walk_edge`) ended."""

    CERTIFIED = 0  # the certified intervals from both ends met
    STUCK = 1  # the limiting bound is below the walk's threshold and has no override
    STEPS = 2  # the step budget ran out
    CONTACT = 3  # an overridden (exact) bound is <= 0: contact or margin violated


class Covers(NamedTuple):
    """The packed cover spheres of every robot body (S spheres, B bodies, NC coarse spheres).

    Attributes:
        joint: prefix-frame index of each sphere, shape (S,).
        local: sphere centres [m] in their prefix frames and radii [m], shape (S, 4).
        c_first: fine index range of each coarse sphere, shape (NC+1,).
        b_first: coarse index range of each body, shape (B+1,).
        coarse0: index in ``local`` of the first coarse sphere (coarse k is ``coarse0 + k``).
        bound0: index of the first bounding sphere (body b's is ``bound0 + b``).
        cap0: index of the first capsule row (body b's capsule runs from row ``cap0 + 2 b``
            to row ``cap0 + 2 b + 1``, radius in column 3 of both).
    """

    joint: np.ndarray
    local: np.ndarray
    c_first: np.ndarray
    b_first: np.ndarray
    coarse0: int
    bound0: int
    cap0: int


class Bodies(NamedTuple):
    """The chain and the robot bodies' motion data (B bodies, P self pairs).

    Attributes:
        C: chain constants, shape (dof+1, 4, 4) (:class:`arm.model.ChainConstants`).
        body_joint: joint each body moves with (0: the fixed base), shape (B,).
        obs_mask: False for a body never checked against obstacles, shape (B,).
        rates: body motion rates [m/rad], shape (B, dof)
            (:func:`planning.collision.robot.motion_rates`).
        pair_rates: relative motion rates of the self pairs [m/rad], shape (P, dof).
    """

    C: np.ndarray
    body_joint: np.ndarray
    obs_mask: np.ndarray
    rates: np.ndarray
    pair_rates: np.ndarray


class Obstacles(NamedTuple):
    """The scene's primitives (O of them).

    Attributes:
        kind: :class:`ObstacleType` code of each, shape (O,) int64.
        X_OB: pose of the base B in each obstacle's frame, shape (O, 4, 4).
        param: shape parameters [m], shape (O, 3) (see :class:`ObstacleType`).
        centre: bounding sphere centres p_BO [m], shape (O, 3).
        radius: bounding sphere radii [m], shape (O,) (0 for half-spaces, never used).
    """

    kind: np.ndarray
    X_OB: np.ndarray
    param: np.ndarray
    centre: np.ndarray
    radius: np.ndarray


class CoverModel(NamedTuple):
    """Everything a screen kernel needs: covers, bodies, obstacles and the self pairs' rows
    (P, >= 2)."""

    covers: Covers
    bodies: Bodies
    obstacles: Obstacles
    pairs: np.ndarray


class StepBound(NamedTuple):
    """One step of an edge walk: the certified parameter ``step``, what limits it (``kind``
    :class:`ItemKind`, ``index`` of the body or pair, -1 none) and its clearance ``bound`` [m]
    (1e9 when nothing limits)."""

    step: float
    kind: int
    index: int
    bound: float


class WalkResult(NamedTuple):
    """Where an edge walk ended (:func:`planning.collision.kernels.walk_edge`).

    Attributes:
        status: :class:`WalkStatus` code.
        ta, tb: the certified intervals are [0, ta] and [tb, 1] (of the walk's start interval).
        side: the end the walk steps from next (0: ta, 1: tb).
        steps: configurations advanced from.
        kind, index, bound: the last :class:`StepBound`'s limiting item and bound [m].
        clearance: smallest limiting bound [m] met at the configurations advanced from (the
            walk's ``clear0`` when none limited).
    """

    status: int
    ta: float
    tb: float
    side: int
    steps: int
    kind: int
    index: int
    bound: float
    clearance: float

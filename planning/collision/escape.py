"""Escape moves: from a configuration the cover spheres cannot clear to a nearby one they can.

MotionBenchMaker grasp goals (and many real grasps) keep only a few mm of exact clearance,
less than the covers' outward excess: the covers call them "in contact" although the exact
check says free, so a search certified by the covers alone cannot start or end there. An
escape move joins such an end q to a nearby configuration q' whose cover bound is at least
``clearance``; the short edge q -> q' is certified by the exact pipeline
(:meth:`CollisionChecker.certify_edge` with ``exact=True``: cover walk, then FCL distances
where the covers are too coarse). Guarantee: an escape returned here is collision-free
against the exact geometry along its whole straight segment, and q' lies within the joint
limits; the search then plans between escaped ends with the covers alone.

Candidates, tried nearest first: small tool translations along the tool and base axes
(through the Jacobian pseudo-inverse, orientation held), single-joint moves (raw, and with the
tool position held), and random joint perturbations.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EscapeOptions:
    """Options of :func:`escape`.

    Attributes:
        clearance: cover bound an escaped configuration must reach [m].
        moves: tool translations tried along each axis [m].
        joint_moves: single-joint moves tried [rad], raw and with the tool position held.
        radii: random joint perturbation sizes [rad] (Euclidean norm), ``per_radius`` each.
        tries: exact certifications attempted at most.
        max_exact_steps: FCL-backed walk steps per certification.
        force: look for a move even when the input already reaches ``clearance`` (a pocket
            the covers close around an end that they clear).
    """

    clearance: float = 0.001
    moves: tuple[float, ...] = (0.01, 0.02, 0.04, 0.08)
    joint_moves: tuple[float, ...] = (0.03, 0.1, 0.25, 0.5, 0.8)
    radii: tuple[float, ...] = (0.03, 0.06, 0.12, 0.25)
    per_radius: int = 16
    tries: int = 6
    max_exact_steps: int = 200
    force: bool = False


@dataclass(frozen=True)
class Escape:
    """An escape move: ``q`` (6,) [rad] the escaped configuration (the input itself when no
    move was needed), ``moved`` whether an exactly certified edge input -> q is needed,
    ``clearance`` the edge's certified clearance bound [m] (nan when not moved)."""

    q: np.ndarray
    moved: bool
    clearance: float = float("nan")


def _candidates(checker, q: np.ndarray, opt: EscapeOptions, rng) -> np.ndarray:
    arm = checker.arm
    dof = arm.dof
    out = []
    eye = np.eye(dof)
    try:
        J = arm.jacobian(q)
        R = arm.fk(q)[:3, :3]
        Jp = np.linalg.pinv(J)
        axes = [R[:, 2] * -1, R[:, 2], R[:, 0], -R[:, 0], R[:, 1], -R[:, 1]]
        axes += [np.array(a, float) for a in ((0, 0, 1), (0, 0, -1))]
        for d in opt.moves:
            for u in axes:
                dq = Jp @ np.concatenate([d * u, np.zeros(3)])
                if np.isfinite(dq).all() and np.abs(dq).max() < 0.6:
                    out.append(q + dq)
        # single-joint moves with the tool position held (orientation free): they open
        # self pairs (a wrist folded onto the forearm) without moving the tool into things
        Jv = J[:3]
        N = eye - np.linalg.pinv(Jv) @ Jv
        for j in range(dof):
            u = N[:, j]
            if np.linalg.norm(u) > 1e-6:
                u = u / np.linalg.norm(u)
                for r in opt.joint_moves:
                    out.extend([q + r * u, q - r * u])
    except Exception as error:  # noqa: BLE001 - a singular or odd frame: other moves only
        log.debug("no Jacobian escape candidates: %s", error)
    for r in opt.joint_moves:
        for j in range(dof):
            out.extend([q + r * eye[j], q - r * eye[j]])
    for r in opt.radii:
        u = rng.normal(size=(opt.per_radius, dof))
        u *= r / np.linalg.norm(u, axis=1, keepdims=True)
        out.extend(q + u)
    Q = np.clip(np.array(out).reshape(-1, dof), arm.limits.lower, arm.limits.upper)
    return Q[np.linalg.norm(Q - q, axis=1) > 1e-9]


def escape(
    checker,
    q: np.ndarray,
    options: EscapeOptions | None = None,
    *,
    seed: int = 0,
    deadline: float = math.inf,
) -> Escape | None:
    """An :class:`Escape` from ``q`` [rad] (6,), or None when no certified one was found.

    ``q`` itself is returned (``moved`` False) when its cover bound already reaches
    ``options.clearance`` (unless ``options.force``). Otherwise candidates whose cover bound
    reaches it are tried nearest first, and the first whose edge from ``q`` the exact
    pipeline certifies is returned; no certification goes on after ``deadline``
    (a ``time.perf_counter()`` value).
    """
    opt = options or EscapeOptions()
    q = np.asarray(q, dtype=float)
    if not opt.force and checker.cover_bounds(q[None], opt.clearance)[0] >= opt.clearance:
        return Escape(q, False)
    rng = np.random.default_rng(seed)
    Q = _candidates(checker, q, opt, rng)
    if len(Q) == 0:
        return None
    ok = checker.cover_bounds(Q, opt.clearance) >= opt.clearance
    Q = Q[ok]
    order = np.argsort(np.linalg.norm(Q - q, axis=1), kind="stable")
    for c in Q[order[: opt.tries]]:
        if time.perf_counter() > deadline:
            break
        r = checker.certify_edge(
            q, c, exact=True, max_exact_steps=opt.max_exact_steps, deadline=deadline
        )
        if r.ok:
            return Escape(np.ascontiguousarray(c), True, float(r.clearance))
    return None

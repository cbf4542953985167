"""Soft contact: the gripper and the held fruit may push into soft bodies by a bounded depth.

A soft scene body O (:mod:`planning.contact`) with depth budget d [m] may be pushed into by
the bodies attached to the TCP (gripper, held fruit) so long as their signed distance to it
stays >= -d; the arm's own links must stay clear of it, and of every hard body, as always.

:func:`eroded` replaces O by a smaller primitive O' with O contained in O' dilated by d
(``O <= O' + B_d``: a sphere or capsule of radius r - d, a box with half extents reduced by
s_i with ``sum s_i^2 <= d^2`` (:func:`shrinks`: a thin leaf's thickness first), a cylinder with
radius and half length reduced the same way, a half-space moved in by d). For every convex
body A, ``sd(A, O) >= sd(A, O') - d``: with support functions, ``h_O(n) <= h_O'(n) + d`` for
every unit n, and ``sd(A, O) = max_n (min_{a in A} n.a -
h_O(n))`` for convex sets (the gap, or minus the overlap, along the best axis). So a proof
that A keeps clear of O' (by a margin m) proves ``sd(A, O) >= m - d``. For spheres and
capsules it is exact (O = O' + B_d); for boxes and cylinders it is conservative near edges.

:class:`SoftContactChecker` is the conjunction of

- ``tool``: every body (arm links, gripper, held fruit) against the hard bodies and the
  eroded soft ones, self pairs included;
- ``links``: the arm's links alone (nothing attached) against the original soft bodies;

with the plain checker ``hard`` (everything against the original bodies) tried first: hard
clearance implies both (O' lies inside O), so motions that touch nothing soft cost what they
did. Every query and certificate (``certify_path(Q, margin=m)``, hence the chord-margin proof
of timed curves, :func:`planning.picking.checking.certify_trajectory`) holds for both parts.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from planning.collision.checker import CollisionChecker, EdgeResult, PathCertificate
from planning.scene import Primitive, Scene

#: Smallest size [m] an eroded primitive keeps (a larger O' is only more conservative).
MIN_SIZE = 1e-6


def eroded(p: Primitive) -> Primitive:
    """The primitive O' of the module docstring for soft primitive ``p`` (``p`` itself when it
    has no depth budget); same name and group, contact ``hard``."""
    d = float(p.max_depth) if p.soft else 0.0
    if d <= 0.0:
        return p
    fields = {**p.__dict__, "contact": "hard", "max_depth": 0.0}
    if p.type in ("sphere", "capsule"):
        fields["radius"] = max(p.radius - d, MIN_SIZE)
    elif p.type == "box":
        fields["size"] = 2.0 * np.maximum(p.size / 2.0 - shrinks(p.size / 2.0, d), MIN_SIZE)
    elif p.type == "cylinder":
        cut = shrinks(np.array([p.radius, p.length / 2.0]), d)
        fields["radius"] = max(p.radius - cut[0], MIN_SIZE)
        fields["length"] = 2.0 * max(p.length / 2.0 - cut[1], MIN_SIZE)
    else:  # a half-space: its face moved in by d along the normal
        X = p.X_BO.copy()
        X[:3, 3] -= d * X[:3, 2]
        fields["X_BO"] = X
    return Primitive(**fields)


#: Scenes whose eroded primitives are kept (:func:`eroded_primitives`), most recent last.
_ERODED: dict[int, tuple[Scene, tuple, list[Primitive]]] = {}
_ERODED_SCENES = 4


def eroded_primitives(scene: Scene) -> list[Primitive]:
    """:func:`eroded` of every primitive of ``scene``, computed once per scene object (every
    pick builds soft checkers of its own over the same scene; eroding a canopy's hundreds
    of leaves took about as long as building the checker). The planner leaves a picked
    fruit out through ``allowed``; a scene whose lists were replaced or resized since is
    eroded again."""
    mark = tuple((id(x), len(x)) for x in (scene.obstacles, scene.fruits))
    hit = _ERODED.get(id(scene))
    if hit is not None and hit[0] is scene and hit[1] == mark:
        return hit[2]
    prims = [eroded(p) for p in scene.primitives()]
    if len(_ERODED) >= _ERODED_SCENES:
        _ERODED.pop(next(iter(_ERODED)))
    _ERODED[id(scene)] = (scene, mark, prims)  # the scene is kept alive: its id stays its own
    return prims


def shrinks(half: np.ndarray, d: float) -> np.ndarray:
    """How much [m] each of a box's half extents ``half`` (k,) (or a cylinder's radius and
    half length) may shrink so that the body stays inside the shrunk one dilated by ``d``
    [m]: the far corner (or rim) is within ``d`` of the shrunk body when the shrinks s_i
    (0 <= s_i <= half_i) have ``sum s_i^2 <= d^2``. The budget is shared out smallest extent
    first: an extent under its equal share shrinks to nothing (a leaf's 2 mm half thickness
    takes 2 mm, not d / sqrt(3)), the rest split evenly (all extents over d / sqrt(k): d /
    sqrt(k) each, the bound used before)."""
    half = np.asarray(half, dtype=float)
    out = np.zeros_like(half)
    left = float(d) ** 2
    order = np.argsort(half, kind="stable")
    for n, i in enumerate(order):
        share = math.sqrt(max(left, 0.0) / (len(order) - n))
        out[i] = min(half[i], share)
        left -= out[i] ** 2
    return out


def _allowed(p: Primitive, allowed: set[str]) -> bool:
    return (
        p.name in allowed
        or p.group in allowed
        or (p.name.startswith("fruit:") and p.name[6:] in allowed)
    )


def soft_primitives(scene: Scene, allowed: tuple[str, ...] = ()) -> list[Primitive]:
    """The soft bodies of ``scene`` (fruits included) that ``allowed`` does not remove."""
    skip = set(allowed)
    return [p for p in scene.primitives() if p.soft and not _allowed(p, skip)]


class SoftContactChecker:
    """Collision queries where the attached bodies may push into soft bodies (see the module
    docstring); the same interface as :class:`CollisionChecker` for the queries the picking
    stages and the executor make.

    Args:
        hard: the plain checker (all bodies, original obstacles, same ``allowed``).
        scene: the scene ``hard`` was built from.
        attached: the attached bodies of ``hard`` (gripper, held fruit).
        allowed: the names ``hard`` ignores.
    """

    def __init__(self, hard: CollisionChecker, scene: Scene, attached, allowed=()):
        self.hard = hard
        self.arm = hard.arm
        self.scene = scene
        self._attached = tuple(attached)
        self._allowed = tuple(allowed)

    @cached_property
    def soft(self) -> list[Primitive]:
        """The soft bodies this checker gives a budget (those ``allowed`` does not remove)."""
        return soft_primitives(self.scene, self._allowed)

    # the parts are built on first need: motions the plain check clears never need them
    @cached_property
    def tool(self) -> CollisionChecker:
        """Every body against the hard and the eroded soft bodies."""
        s = self.scene
        tool_scene = Scene(list(eroded_primitives(s)), [], s.home, None, s.name)
        known = set(tool_scene.names())
        return CollisionChecker(
            self.arm,
            tool_scene,
            attached=self._attached,
            allowed=tuple(n for n in self._allowed if n in known or f"fruit:{n}" in known),
        )

    @cached_property
    def links(self) -> CollisionChecker | None:
        """The arm's links against the original soft bodies (None: there are none)."""
        if not self.soft:
            return None
        s = self.scene
        return CollisionChecker(
            self.arm, Scene(list(self.soft), [], s.home, None, s.name), self_collision=False
        )

    # the data attributes stage code reads
    @property
    def rates(self) -> np.ndarray:
        """Motion rates of every body (``hard``'s; the parts' bodies are among them)."""
        return self.hard.rates

    @property
    def bodies(self):
        """The robot bodies (``hard``'s)."""
        return self.hard.bodies

    @property
    def mount_contacts(self) -> list[tuple[str, str]]:
        """Mount contacts of the parts (not checked)."""
        links = self.links.mount_contacts if self.links is not None else []
        return list(self.tool.mount_contacts) + list(links)

    @property
    def static_hits(self) -> list[tuple[str, str]]:
        """Always empty (as :attr:`CollisionChecker.static_hits`)."""
        return []

    def _parts(self) -> list[CollisionChecker]:
        return [self.tool] if self.links is None else [self.tool, self.links]

    # ---- states
    def in_collision(self, q: np.ndarray) -> bool:
        """True when a link touches anything or an attached body is deeper than a soft
        body's budget (or touches a hard one) at ``q`` [rad] (6,) (exact)."""
        if not self.hard.in_collision(q):
            return False
        return any(c.in_collision(q) for c in self._parts())

    def beyond_rules(self, q: np.ndarray) -> bool:
        """:meth:`in_collision` for a state ``q`` [rad] (6,) the plain checker ``hard``
        already found touching something (its check is not repeated)."""
        return any(c.in_collision(q) for c in self._parts())

    def beyond_rules_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N,) :meth:`beyond_rules` of states ``Q`` [rad] (N, 6) the plain checker already
        found touching something (exact per state, the parts' batch queries)."""
        Q = np.asarray(Q, dtype=float)
        hit = np.zeros(Q.shape[0], dtype=bool)
        for c in self._parts():
            rest = np.flatnonzero(~hit)
            if not rest.size:
                break
            hit[rest] = np.asarray(c.in_collision_batch(Q[rest]), dtype=bool)
        return hit

    def is_free(self, q: np.ndarray) -> bool:
        """Not :meth:`in_collision`."""
        return not self.in_collision(q)

    def in_collision_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N,) bool, exact per state."""
        Q = np.asarray(Q, dtype=float)
        out = np.asarray(self.hard.in_collision_batch(Q), dtype=bool).copy()
        idx = np.flatnonzero(out)
        if idx.size:
            hit = np.zeros(idx.size, dtype=bool)
            for c in self._parts():
                hit |= np.asarray(c.in_collision_batch(Q[idx]), dtype=bool)
            out[idx] = hit
        return out

    def screen_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N,) True where the screens cannot clear the state."""
        out = np.asarray(self.hard.screen_batch(Q), dtype=bool).copy()
        idx = np.flatnonzero(out)
        if idx.size:
            hit = np.zeros(idx.size, dtype=bool)
            for c in self._parts():
                hit |= np.asarray(c.screen_batch(np.asarray(Q)[idx]), dtype=bool)
            out[idx] = hit
        return out

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Pairs in contact beyond the rules (a soft body named when an attached body is
        deeper than its budget, or a link touches it)."""
        return [pair for c in self._parts() for pair in c.colliding_pairs(q)]

    def clearance(self, q: np.ndarray) -> float:
        """Smallest distance [m] of the parts' (links to soft bodies; everything to the hard
        and eroded soft bodies): for an attached body near a soft one, the depth left in its
        budget, as measured against the eroded body."""
        return float(min(c.clearance(q) for c in self._parts()))

    # ---- motions
    def certify_edge(self, qa: np.ndarray, qb: np.ndarray, **kwargs) -> EdgeResult:
        """Prove the straight segment ``qa -> qb`` [rad] within the rules (keywords as
        :meth:`CollisionChecker.certify_edge`, ``margin`` for both parts)."""
        first = self.hard.certify_edge(qa, qb, **kwargs)
        if first.ok:
            return first
        clear = math.inf
        for c in self._parts():
            r = c.certify_edge(qa, qb, **kwargs)
            if not r.ok:
                return r
            clear = min(clear, r.clearance)
        return EdgeResult(True, float(clear))

    def certify_path(
        self, Q: np.ndarray, *, max_steps: int = 2000, margin: float = 0.0
    ) -> PathCertificate:
        """:meth:`CollisionChecker.certify_path` for both parts (the plain check first)."""
        first = self.hard.certify_path(Q, max_steps=max_steps, margin=margin)
        if first.ok:
            return first
        clear = math.inf
        for c in self._parts():
            cert = c.certify_path(Q, max_steps=max_steps, margin=margin)
            if not cert.ok:
                return cert
            clear = min(clear, cert.min_clearance)
        return PathCertificate(True, float(clear))

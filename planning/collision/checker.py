"""CollisionChecker: a conservative sphere screen, exact FCL checks, and certified motions.

Guarantees (for the geometry given: the URDF's collision meshes or the spec's primitives, the
scene's primitives, and attached bodies):

- ``in_collision(q)`` is exact: the screen's covers contain the bodies, so a state the screen
  clears is free; every state it cannot clear is decided by FCL on the flagged pairs.
- ``certify_path(Q)`` proves every straight joint-space segment between consecutive waypoints
  collision-free, not only the waypoints: at a checked configuration with a clearance bound d_b
  per body (cover distance, or exact FCL distance where the cover is too coarse), no point of
  body b can move farther than ``sum_j R[b, j] |dq_j|`` (see :func:`motion_rates`), so the part
  of the segment over which that stays below d_b is free. The walk covers the whole segment
  or reports the first configuration it could not clear.
- ``certify_path(Q, margin=m)`` proves more: every point of every body stays at distance >= m
  from every checked obstacle, and the two bodies of every checked self pair stay >= 2 m
  apart, at every configuration of every segment. The bodies are inflated by m (each cover
  sphere's radius grows by m, which contains the body dilated by m) and every exact FCL
  distance used by the walk is reduced by m (obstacles) or 2 m (self pairs); a reduced bound
  <= 0 rejects. So any motion whose every body point stays within m [m] of where it is on the
  certified segments is collision-free.
- Self pairs of URDF mesh bodies whose relative pose depends on one or two joints also have
  clearance tables (:mod:`planning.collision.pair_tables`): lower bounds of the exact mesh
  distance per cell of one joint, which the screen, the walks and the spheres planner use
  wherever they are positive (the cover spheres decide elsewhere); a padded copy lowers them
  by twice its margin.
- Mount contacts (:attr:`CollisionChecker.mount_contacts`): a body on the fixed base, or a
  body on joint 1 whose contact with an obstacle provably cannot change with q1 (a ground
  plane normal to joint 1's axis, for one), touches it at every configuration; such pairs are
  not checked (logged once as a warning). Every other pair is checked.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm.errors import InvalidInput, check_joint_batch
from arm.model import ArmModel, load_arm
from planning.collision import kernels as K
from planning.collision import pair_tables
from planning.collision import walk as WK
from planning.collision.chain_capsules import is_chain_capsules, skipped_self_pairs
from planning.collision.exact import ExactModel, obstacle_object
from planning.collision.packing import pack_bodies, pack_covers, pack_obstacles
from planning.collision.records import CoverModel, ItemKind, WalkStatus
from planning.collision.robot import (
    Attached,
    RobotBody,
    arm_bodies,
    body_from_attached,
    motion_rates,
    pair_motion_rates,
    read_srdf_disabled,
    self_pairs,
)
from planning.scene import Primitive, Scene

log = logging.getLogger(__name__)

PADDED_CACHE = 2  # padded copies kept per checker (one per margin; ~1 MB each for mesh arms)
EXACT_TOLERANCE = 1e-4  # [m] subtracted from FCL distances before they certify anything
SCREEN_STUCK = 2e-3  # [m] below this cover bound the walk hands over to exact distances
EXACT_BELOW = 2e-3  # [m] in the exact walk, cover bounds below this are replaced by FCL's
STUCK_SAMPLES = 256  # seeded configurations tried before a contact is called permanent
AXIS_TOL = 1e-9  # [m] and [rad]: on-axis and parallel tests of the mount-contact proofs
_WARNED: set[tuple] = set()  # mount contacts already logged (once per arm and contact list)


@dataclass(frozen=True)
class PathCertificate:
    """Result of :meth:`CollisionChecker.certify_path`.

    Attributes:
        ok: True when every segment is proven collision-free (with the margin asked for).
        min_clearance: smallest clearance bound met at the checked configurations [m] (a lower
            bound of the exact clearance there; with a margin m, of the clearance beyond m for
            obstacles and beyond 2 m for self pairs); 0 when a collision was found.
        reason: empty when ok, else what failed and where (colliding pair named).
        bad_segment: index k of the first failing segment Q[k] -> Q[k+1], or -1.
    """

    ok: bool
    min_clearance: float
    reason: str = ""
    bad_segment: int = -1


@dataclass(frozen=True)
class EdgeResult:
    """Result of certifying one segment: ok, clearance bound [m] (beyond the margin, as in
    :class:`PathCertificate`), reason, failing t in [0, 1]."""

    ok: bool
    clearance: float
    reason: str = ""
    t: float = -1.0


def _allowed(p: Primitive, allowed: set[str]) -> bool:
    return (
        p.name in allowed
        or p.group in allowed
        or (p.name.startswith("fruit:") and p.name[6:] in allowed)
    )


def _radial_reach(body: RobotBody) -> tuple[float, float, float]:
    """(largest distance from joint J's axis, lowest and highest axial coordinate) [m] of the
    body's cover in its prefix frame P_J (z = joint J's axis); the cover contains the body."""
    sp = body.spheres
    reach = float(np.max(np.hypot(sp[:, 0], sp[:, 1]) + sp[:, 3]))
    return reach, float(np.min(sp[:, 2] - sp[:, 3])), float(np.max(sp[:, 2] + sp[:, 3]))


def _q1_invariant(body: RobotBody, p: Primitive, X_B1: np.ndarray) -> bool:
    """True when the contact (and distance) between a joint-1 body and obstacle ``p`` cannot
    change with q1, by one of these proofs (joint 1 turns the body about the z axis of
    ``X_B1`` = C0 through its origin):

    - the body is a solid of revolution about that axis (a sphere centred on it, a capsule
      or cylinder along it): turning it changes no point set;
    - the obstacle is: a plane whose normal is parallel to the axis (a point's height along
      the axis, hence its distance to the plane, is kept), a sphere centred on the axis, a
      capsule or cylinder along it;
    - the obstacle is a box with an edge parallel to the axis whose cross-section holds the
      disc the body sweeps about the axis: membership then depends on the height alone.
    """
    X = body.X_PG
    on_axis = math.hypot(X[0, 3], X[1, 3]) <= AXIS_TOL
    if body.kind == "sphere" and on_axis:
        return True
    if (
        body.kind in ("capsule", "cylinder")
        and on_axis
        and math.hypot(X[0, 2], X[1, 2]) <= AXIS_TOL
    ):
        return True
    a, c = X_B1[:3, 2], X_B1[:3, 3]
    R, t = p.X_BO[:3, :3], p.X_BO[:3, 3]

    def parallel(u: np.ndarray) -> bool:
        return float(np.linalg.norm(np.cross(u, a))) <= AXIS_TOL

    def centred(x: np.ndarray) -> bool:
        d = x - c
        return float(np.linalg.norm(d - (d @ a) * a)) <= AXIS_TOL

    if p.type == "plane":
        return parallel(R[:, 2])
    if p.type == "sphere":
        return centred(t)
    if p.type in ("capsule", "cylinder"):
        return parallel(R[:, 2]) and centred(t)
    if p.type == "box":
        reach = _radial_reach(body)[0]
        d = R.T @ (c - t)  # the axis' point c in the box frame
        for k in range(3):
            if parallel(R[:, k]):
                return all(abs(d[j]) + reach <= p.size[j] / 2 for j in range(3) if j != k)
    return False


def _sweep_touches(body: RobotBody, p: Primitive, X_B1: np.ndarray) -> bool:
    """Whether obstacle ``p`` touches the cylinder about joint 1's axis that contains every
    pose of the joint-1 body (False proves the body never touches ``p``)."""
    import fcl

    reach, z_lo, z_hi = _radial_reach(body)
    X = X_B1 @ np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, (z_lo + z_hi) / 2], [0, 0, 0, 1]])
    length = z_hi - z_lo
    if p.type == "plane":
        n = p.X_BO[:3, 2]
        cos = abs(float(n @ X[:3, 2]))
        sin = math.sqrt(max(0.0, 1 - cos * cos))
        gap = n @ (X[:3, 3] - p.X_BO[:3, 3]) - length / 2 * cos - reach * sin
        return bool(gap <= 0)
    sweep = fcl.CollisionObject(
        fcl.Cylinder(reach, length),
        fcl.Transform(np.ascontiguousarray(X[:3, :3]), np.ascontiguousarray(X[:3, 3])),
    )
    request, result = fcl.CollisionRequest(), fcl.CollisionResult()
    return fcl.collide(sweep, obstacle_object(p), request, result) > 0


class CollisionChecker:
    """Collision queries of an arm in a scene.

    Args:
        arm: the arm (or anything :func:`arm.model.load_arm` accepts).
        scene: obstacles and fruits (fruits are sphere obstacles named ``fruit:<id>``).
        attached: primitives fixed to arm frames (gripper, held fruit).
        allowed: obstacle names, groups or fruit ids to ignore (the fruit being grasped).
        srdf: SRDF whose ``disable_collisions`` pairs are skipped; default: ``<urdf stem>.srdf``
            or ``ur5.srdf``-style file next to a URDF arm when present.
        sphere_size: grid size of the mesh covers [m] (smaller: tighter screen, more spheres).
        self_collision: check pairs of arm bodies.
        use_coal: decide the states the screen cannot clear with coal's ``computeCollisions``
            (URDF arms; one C++ call for all pairs); python-fcl otherwise and for naming
            pairs, distances and certification.
    """

    def __init__(
        self,
        arm: ArmModel | str | Path,
        scene: Scene | None = None,
        *,
        attached: tuple[Attached, ...] | list[Attached] = (),
        allowed: tuple[str, ...] | list[str] = (),
        srdf: str | Path | None = None,
        sphere_size: float = 0.015,
        self_collision: bool = True,
        use_coal: bool = True,
    ):
        self.arm = load_arm(arm)
        self.scene = scene if scene is not None else Scene()
        allowed_set = set(allowed)
        self.obstacles = [p for p in self.scene.primitives() if not _allowed(p, allowed_set)]
        bodies = list(arm_bodies(self.arm, sphere_size))
        n_arm = len(bodies)
        touches = {}
        for att in attached:
            bodies.append(body_from_attached(self.arm, att, sphere_size))
            touches[att.name] = tuple(att.touches)
        self.bodies: list[RobotBody] = bodies
        disabled = None
        if srdf is None and self.arm.urdf_path is not None:
            cand = Path(self.arm.urdf_path).with_suffix(".srdf")
            srdf = cand if cand.exists() else None
        if srdf is not None:
            disabled = read_srdf_disabled(srdf)
        elif is_chain_capsules(bodies[:n_arm]):  # capsules standing in for missing meshes
            disabled = skipped_self_pairs(self.arm)
        self.pairs = (
            self_pairs(bodies, disabled, touches) if self_collision else np.zeros((0, 2), np.int64)
        )
        self.rates = motion_rates(self.arm, bodies)
        self.pair_rates = pair_motion_rates(bodies, self.pairs, self.rates)
        # the kernels' pair rows: the pairs plus their clearance tables (arm meshes only)
        self._pair_rows = np.ascontiguousarray(
            pair_tables.pair_rows(bodies, n_arm, self.pairs, self.pair_rates, self.arm.chain.C)
            if self.arm.spec is None and self.arm.urdf_path is not None and len(self.pairs)
            else self.pairs,
            dtype=np.int64,
        )
        self.exact = ExactModel(
            bodies, self.obstacles, shared=arm_bodies(self.arm, sphere_size), n_shared=n_arm
        )
        self._margin = 0.0  # [m] the inflation of a padded copy (see :meth:`_padded`)
        self._padded_cache: dict[float, CollisionChecker] = {}
        self._pack()
        self.mount_contacts: list[tuple[str, str]] = self._mount_contacts()
        # Kept for callers: contacts that make every state collide. Mount contacts are not
        # checked and any other permanent contact raises, so it stays empty.
        self.static_hits: list[tuple[str, str]] = []
        self._coal = None
        if self.arm.spec is None and self.arm.urdf_path is not None and use_coal:
            try:
                from planning.collision.coal_exact import CoalStates

                self._coal = CoalStates(
                    self.arm,
                    bodies,
                    n_arm,
                    self.obstacles,
                    self.pairs,
                    self._model.bodies.obs_mask,
                )
            except Exception as error:  # noqa: BLE001 - python-fcl decides then
                log.info("coal state checks unavailable (%s); using python-fcl", error)

    # ------------------------------------------------------------------ set-up
    def _pack(self) -> None:
        """The kernels' :class:`CoverModel` and this checker's scratch arrays."""
        covers = pack_covers(self.bodies)
        bodies = pack_bodies(self.bodies, self.arm.chain.C, self.rates, self.pair_rates)
        obstacles = pack_obstacles(self.obstacles)
        self._model = CoverModel(covers, bodies, obstacles, self._pair_rows)
        self._nfine = covers.coarse0
        self._scratch()

    def _scratch(self) -> None:
        nbody, npair = len(self.bodies), len(self.pairs)
        self._d_body = np.empty(nbody)
        self._o_body = np.empty(nbody, np.int64)
        self._d_pair = np.empty(npair)
        self._W = np.empty((len(self._model.covers.local), 5))
        self._P = np.empty((self._model.bodies.C.shape[0], 4, 4))

    @property
    def cover_model(self) -> CoverModel:
        """The packed covers, obstacles and pair rows every screen kernel takes (read-only by
        contract: a padded copy has its own)."""
        return self._model

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the screen and walk kernels, so that no query
        compiles inside its time limit (the planners call this before their clock starts)."""
        q = np.zeros(self.arm.dof)
        self.cover_bounds(q[None], 0.01)
        self._screen(q)
        K.body_row(q, self._model, 0, 1e-9, np.empty(len(self.obstacles)))
        over_b, over_p = self._no_overrides()
        W, P = np.empty_like(self._W), np.empty_like(self._P)
        WK.walk_edge(q, q + 1e-3, self._model, 0.0, 1.0, 0, over_b, over_p, True, SCREEN_STUCK,
                     1, 1e9, W, P)  # fmt: skip

    def cover_bounds(self, Q: np.ndarray, cap: float) -> np.ndarray:
        """(N,) smallest cover bound [m] of each state of Q [rad] (N, dof), capped at ``cap``
        [m] (a lower bound of the exact clearance; <= 0: the covers touch)."""
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        out = np.empty(len(Q))
        K.state_bounds(Q, float(cap), self._model, out)
        return out

    def _mount_contacts(self) -> list[tuple[str, str]]:
        """Find the mount contacts, stop checking them, and refuse permanent other contacts.

        At q = 0 every (body, obstacle) pair in contact is classified:

        - a body on the fixed base (joint 0): the contact is the same at every q;
        - a body on joint 1 whose contact with the obstacle cannot change with q1
          (:func:`_q1_invariant`): the same at every q.

        Those are mount contacts: logged once, listed in :attr:`mount_contacts`, not checked.
        Joint-0 bodies are never checked against obstacles. A joint-1 body with a mount
        contact stops being checked against obstacles altogether, which is exact when every
        other obstacle is q1-invariant for it (then it never touches them) or clear of its
        sweep about joint 1; otherwise the contact cannot be set aside and InvalidInput is
        raised. Any other contact found at q = 0 and at every one of ``STUCK_SAMPLES`` seeded
        configurations within the joint limits raises InvalidInput naming the body and
        obstacle: the arm could never move.
        """
        nb, no = len(self.bodies), len(self.obstacles)
        if not no:
            return []
        q0 = np.zeros(self.arm.dof)
        M = np.empty((nb, no))
        D = np.empty(len(self.pairs))
        K.bound_matrix(q0, self._model, M, D, 1e-9)
        P = self._frames(q0)
        candidates = sorted(set(np.flatnonzero((M <= 0).any(axis=1)).tolist()))
        self.exact.set_pose(P, candidates)
        # P_1 = C0 Rz(q1): joint 1's axis is C0's z axis through its origin
        X_B1 = self._model.bodies.C[0]
        mount, stuck = [], []
        for b, o in zip(*np.nonzero(M <= 0), strict=True):
            b, o = int(b), int(o)
            if not self.exact.collide_obstacle(b, o):
                continue
            body, obstacle = self.bodies[b], self.obstacles[o]
            if body.joint == 0 or (body.joint == 1 and _q1_invariant(body, obstacle, X_B1)):
                mount.append((b, o))
            else:
                stuck.append((b, o))
        for b, o in stuck:
            n = self._touches_everywhere(b, o)
            if n:
                body, obstacle = self.bodies[b].name, self.obstacles[o].name
                raise InvalidInput(
                    f"scene obstacle {obstacle}",
                    f"touches {body} at every one of {n} sampled configurations",
                    f"an obstacle {body} can move clear of (else the arm can never move)",
                )
        for b in sorted({b for b, _ in mount if self.bodies[b].joint == 1}):
            touched = [self.obstacles[o].name for k, o in mount if k == b]
            self._set_aside(b, touched, X_B1)
        names = [(self.bodies[b].name, self.obstacles[o].name) for b, o in mount]
        key = (id(self.arm), tuple(names))
        if names and key not in _WARNED:
            _WARNED.add(key)
            log.warning(
                "mount contacts (the same at every configuration; not checked): %s",
                ", ".join(f"{a} touches {b}" for a, b in names),
            )
        return names

    def _touches_everywhere(self, b: int, o: int) -> int:
        """The number of configurations tried (q = 0, the scene's home, ``STUCK_SAMPLES``
        seeded ones within the joint limits) when body b touches obstacle o at all of them,
        else 0."""
        lo, hi = self.arm.limits.lower, self.arm.limits.upper
        rng = np.random.default_rng(0)
        samples = lo + rng.random((STUCK_SAMPLES, self.arm.dof)) * (hi - lo)
        if self.scene.home is not None:
            samples = np.vstack([np.asarray(self.scene.home, float), samples])
        for q in samples:
            self.exact.set_pose(self._frames(q), [b])
            if not self.exact.collide_obstacle(b, o):
                return 0
        return len(samples) + 1

    def _set_aside(self, b: int, touched: list[str], X_B1: np.ndarray) -> None:
        """Stop checking joint-1 body b (in mount contact with ``touched``) against obstacles,
        or raise when that would miss a contact another obstacle could make."""
        body = self.bodies[b]
        for obstacle in self.obstacles:
            if _q1_invariant(body, obstacle, X_B1) or not _sweep_touches(body, obstacle, X_B1):
                continue
            raise InvalidInput(
                f"scene obstacle {obstacle.name}",
                f"within {body.name}'s turn about joint 1",
                f"clear of it: {body.name} touches {', '.join(touched)} at every q (a mount "
                "contact, not checked), so no other obstacle may come near it",
            )
        self._model.bodies.obs_mask[b] = False

    @property
    def sphere_count(self) -> int:
        """Number of cover spheres of the arm (without bounding spheres)."""
        return int(self._nfine)

    # ------------------------------------------------------------------ screen
    def _frames(self, q: np.ndarray) -> np.ndarray:
        """The prefix frames P_j(q), shape (dof+1, 4, 4), in a new array."""
        P = np.empty_like(self._P)
        K.prefix_frames(np.ascontiguousarray(q, dtype=float), self._model.bodies.C, P)
        return P

    def _screen(self, q: np.ndarray, cap: float = 1e-9) -> bool:
        """Cover bounds at q capped at ``cap`` [m] into the checker's d_body, o_body and d_pair
        arrays; True when every bound is positive (q is certainly free)."""
        return K.body_distances(
            q, self._model, cap, self._d_body, self._o_body, self._d_pair, self._W, self._P
        )

    def _matrix(self, q: np.ndarray, cap: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        M = np.empty((len(self.bodies), len(self.obstacles)))
        D = np.empty(len(self.pairs))
        K.bound_matrix(q, self._model, M, D, cap)
        M[~self._model.bodies.obs_mask] = np.inf
        return M, D

    def screen_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N,) True where the sphere screen cannot clear the state (it MAY collide)."""
        Q = np.ascontiguousarray(check_joint_batch("Q", Q, self.arm.dof))
        return self.cover_bounds(Q, 1e-9) <= 0.0

    # ------------------------------------------------------------------ exact
    def _exact_hits(self, q: np.ndarray, first: bool) -> list[tuple[str, str]]:
        # The screen's per-body bounds say which bodies can touch an obstacle and which self
        # pairs can touch; only those bodies' rows of bounds are computed (the whole body x
        # obstacle table, as before, cost 0.7 ms a state in a 300-body canopy, the most of
        # bench orchard's planning). The pairs tested exactly are the same: a body's row
        # entry <= 0 exactly where the table's is, and a self pair the screen clears has a
        # positive lower bound.
        hits: list[tuple[str, str]] = []
        if self._screen(q):
            return hits
        rows = np.flatnonzero(self._d_body <= 0)
        pairs = np.flatnonzero(self._d_pair <= 0)
        bodies = sorted(set(rows.tolist()) | set(self.pairs[pairs].ravel().tolist()))
        if not bodies:
            return hits
        self.exact.set_pose(self._frames(q), bodies)
        row = np.empty(len(self.obstacles))
        for b in rows:
            self._body_bounds(q, int(b), 1e-9, row)
            for o in np.flatnonzero(row <= 0):
                if self.exact.collide_obstacle(int(b), int(o)):
                    hits.append((self.bodies[b].name, self.obstacles[o].name))
                    if first:
                        return hits
        for p in pairs:
            a, b = self.pairs[p]
            if self.exact.collide_pair(int(a), int(b)):
                hits.append((self.bodies[a].name, self.bodies[b].name))
                if first:
                    return hits
        return hits

    def in_collision(self, q: np.ndarray) -> bool:
        """True if the arm at ``q`` [rad] (6,) touches an obstacle or itself (exact)."""
        q = np.ascontiguousarray(self.arm.check_q(q))
        if self._screen(q):  # every cover bound positive: free
            return False
        if self._coal is not None:
            return self._coal.in_collision(q)
        return bool(self._exact_hits(q, first=True))

    def is_free(self, q: np.ndarray) -> bool:
        """Not :meth:`in_collision`; joint limits are not checked here."""
        return not self.in_collision(q)

    def in_collision_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N,) bool, exact per state; the screen clears most states in one numba pass."""
        Q = np.ascontiguousarray(check_joint_batch("Q", Q, self.arm.dof))
        maybe = self.screen_batch(Q)
        out = np.zeros(len(Q), dtype=bool)
        for i in np.flatnonzero(maybe):
            if self._coal is not None:
                out[i] = self._coal.in_collision(Q[i])
            else:
                out[i] = bool(self._exact_hits(Q[i], first=True))
        return out

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Every (robot body, obstacle or robot body) pair in contact at ``q`` (exact)."""
        q = np.ascontiguousarray(self.arm.check_q(q))
        return self._exact_hits(q, first=False)

    def _exact_body_bounds(self, q: np.ndarray, M: np.ndarray, D: np.ndarray, need_body, need_pair):
        """Exact distances for the requested bodies (to their nearest obstacles) and pairs."""
        bodies = sorted(set(need_body) | set(self.pairs[list(need_pair)].ravel().tolist()))
        self.exact.set_pose(self._frames(q), bodies)
        out_b, out_p = {}, {}
        for b in need_body:
            best, arg = math.inf, -1
            for o in np.argsort(M[b]):
                if M[b, o] >= best:
                    break
                d = self.exact.distance_obstacle(int(b), int(o))
                if d < best:
                    best, arg = d, int(o)
            out_b[b] = (best, arg)
        for p in need_pair:
            a, b = self.pairs[p]
            out_p[p] = self.exact.distance_pair(int(a), int(b))
        return out_b, out_p

    def clearance(self, q: np.ndarray) -> float:
        """Exact minimum distance [m] from the arm at ``q`` to the scene and between checked arm
        pairs (0 in contact; inf when there is nothing to hit)."""
        q = np.ascontiguousarray(self.arm.check_q(q))
        M, D = self._matrix(q)
        lb = np.concatenate([M.min(axis=1) if M.size else np.full(len(self.bodies), np.inf), D])
        best = math.inf
        for k in np.argsort(lb):
            if lb[k] >= best:
                break
            if k < len(self.bodies):
                d = self._exact_body_bounds(q, M, D, [int(k)], [])[0][int(k)][0]
            else:
                d = self._exact_body_bounds(q, M, D, [], [int(k - len(self.bodies))])[1][
                    int(k - len(self.bodies))
                ]
            best = min(best, d)
        return float(best)

    # ------------------------------------------------------------------ certification
    def _padded(self, margin: float) -> CollisionChecker:
        """A copy whose bodies are inflated by ``margin`` [m], for certification only.

        Every packed cover sphere (fine, coarse and bounding) grows by ``margin``: a sphere
        containing a part of the body then contains that part dilated by ``margin``, and a
        coarse or bounding sphere still contains its inflated members. Cover bounds thus fall
        by ``margin`` to obstacles and by ``2 margin`` between self pairs; :meth:`_walk_exact`
        reduces the exact FCL distances the same way. The copy shares the exact models and the
        mount-contact decisions of this checker; its other queries are not meant to be used.
        """
        hit = self._padded_cache.get(margin)
        if hit is not None:
            return hit
        padded = copy.copy(self)
        padded._padded_cache = {}
        padded._margin = margin
        local = self._model.covers.local.copy()
        local[:, 3] += margin
        rows = self._model.pairs
        if rows.shape[1] > 2:  # tables keep the pairs 2 margin apart
            rows = np.ascontiguousarray(pair_tables.padded_rows(rows, 2.0 * margin))
        padded._pair_rows = rows
        covers = self._model.covers._replace(local=np.ascontiguousarray(local))
        padded._model = self._model._replace(covers=covers, pairs=rows)
        padded._scratch()
        if len(self._padded_cache) >= PADDED_CACHE:
            self._padded_cache.pop(next(iter(self._padded_cache)))
        self._padded_cache[margin] = padded
        return padded

    def certify_edge(
        self,
        qa: np.ndarray,
        qb: np.ndarray,
        *,
        exact: bool = True,
        max_steps: int = 2000,
        max_exact_steps: int = 400,
        margin: float = 0.0,
        deadline: float = math.inf,
    ) -> EdgeResult:
        """Prove the straight segment qa -> qb [rad] collision-free (see the module docstring).

        The numba walk uses cover bounds; where they fall below a few mm it continues with
        exact FCL distances (``exact=True``), or gives up (``exact=False``, a fast rejection
        used inside planners). Fails on contact, on a clearance below 0.1 mm, or when the walk
        needs more than ``max_steps`` checks.

        With ``margin`` m > 0 [m] it proves every body point at distance >= m from every checked
        obstacle and >= 2 m from the other body of every checked self pair, all along the
        segment (bodies inflated by m; see the module docstring).

        ``deadline`` (a ``time.perf_counter()`` value): the exact walk gives up (not
        certified) once it has passed, so a call overruns it by one exact check at most.
        """
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInput("margin", margin, "a finite clearance margin >= 0 [m]")
        if margin > 0.0 and self._margin == 0.0:
            return self._padded(float(margin)).certify_edge(
                qa,
                qb,
                exact=exact,
                max_steps=max_steps,
                max_exact_steps=max_exact_steps,
                deadline=deadline,
            )
        if margin > 0.0:
            raise InvalidInput("margin", margin, "0 on a padded copy (it is padded already)")
        qa = np.ascontiguousarray(qa, dtype=float)
        qb = np.ascontiguousarray(qb, dtype=float)
        over_b, over_p = self._no_overrides()
        W, P = np.empty_like(self._W), np.empty_like(self._P)
        r = WK.walk_edge(qa, qb, self._model, 0.0, 1.0, 0, over_b, over_p, True, SCREEN_STUCK,
                         max_steps, 1e9, W, P)  # fmt: skip
        if r.status == WalkStatus.CERTIFIED:
            return EdgeResult(True, float(r.clearance))
        clear = min(r.clearance, r.bound) if r.status == WalkStatus.STUCK else r.clearance
        if not exact:
            return EdgeResult(False, float(clear), "cover bound too small", float(r.ta))
        clear = float(clear) if clear >= SCREEN_STUCK else math.inf  # stuck bounds are not kept
        return self._walk_exact(qa, qb, float(r.ta), float(r.tb), clear, max_exact_steps, deadline)

    def _no_overrides(self) -> tuple[np.ndarray, np.ndarray]:
        """Override arrays of a walk (NaN: the cover bounds), bodies (B,) and pairs (P,)."""
        return np.full(len(self.bodies), np.nan), np.full(len(self.pairs), np.nan)

    def _body_bounds(self, q: np.ndarray, b: int, cap: float, row: np.ndarray) -> np.ndarray:
        """Cover lower bounds [m] of body b to every obstacle at q, searched only up to ``cap``
        [m], written into ``row`` (len(obstacles),) and returned."""
        K.body_row(q, self._model, b, cap, row)
        return row

    def _exact_body(self, q: np.ndarray, P: np.ndarray, b: int) -> tuple[float, int]:
        """Exact distance of body b to its nearest obstacle (pruned by cover bounds)."""
        row = self._body_bounds(q, b, 10.0, np.empty(len(self.obstacles)))
        self.exact.set_pose(P, [b])
        best, arg = math.inf, -1
        for o in np.argsort(row):
            if row[o] >= best:
                break
            d = self.exact.distance_obstacle(b, int(o))
            if d < best:
                best, arg = d, int(o)
        return best, arg

    def _walk_exact(self, qa, qb, ta, tb, clear, max_steps, deadline=math.inf) -> EdgeResult:
        """Continue a walk over [ta, tb] with exact FCL distances where covers are too coarse.

        The walk (:func:`planning.collision.walk.walk_edge`) stops at each configuration whose
        limiting cover bound is below ``EXACT_BELOW``; that bound is replaced by its exact
        distance (less ``EXACT_TOLERANCE``, and less the margin of a padded copy: once for
        obstacles, twice for self pairs, as its inflated covers) and the walk goes on, the
        step following from the resulting bounds exactly as in the cover walk.
        """
        m = self._margin
        over_b, over_p = self._no_overrides()
        W, P = np.empty_like(self._W), np.empty_like(self._P)
        nearest: dict[int, int] = {}
        side, used = 0, 0
        while True:
            r = WK.walk_edge(qa, qb, self._model, ta, tb, side, over_b, over_p, False,
                             EXACT_BELOW, max_steps - used, clear, W, P)  # fmt: skip
            ta, tb, side, used, clear = r.ta, r.tb, r.side, used + r.steps, r.clearance
            if r.status == WalkStatus.CERTIFIED:
                return EdgeResult(True, clear)
            if r.status == WalkStatus.STEPS:
                return EdgeResult(False, clear, f"could not certify within {max_steps} checks", ta)
            t = ta if side == 0 else tb
            k = int(r.index)
            if r.status == WalkStatus.CONTACT:
                return EdgeResult(False, 0.0, self._contact_reason(r, nearest.get(k, -1), t), t)
            if deadline < math.inf and time.perf_counter() > deadline:
                return EdgeResult(False, clear, "time limit reached", ta)
            q = np.ascontiguousarray(qa + t * (qb - qa))  # P holds its frames (walk_edge)
            if r.kind == ItemKind.BODY:
                d, nearest[k] = self._exact_body(q, P, k)
                over_b[k] = d - EXACT_TOLERANCE - m
            else:
                a, b = self.pairs[k]
                self.exact.set_pose(P, [int(a), int(b)])
                d = self.exact.distance_pair(int(a), int(b))
                over_p[k] = d - EXACT_TOLERANCE - 2.0 * m

    def _contact_reason(self, r, o: int, t: float) -> str:
        """What an exact walk met at t: collision, contact or a margin violated, and by whom
        (``o``: the nearest obstacle of a limiting body, -1 unknown)."""
        m = self._margin
        if r.kind == ItemKind.BODY:
            other = self.obstacles[o].name if o >= 0 else "an obstacle"
            pair = f"{self.bodies[r.index].name} and {other}"
        else:
            a, b = self.pairs[r.index]
            pair = f"{self.bodies[a].name} and {self.bodies[b].name}"
        gap = r.bound + (m if r.kind == ItemKind.BODY else 2.0 * m)  # the bound before the margin
        if gap <= -EXACT_TOLERANCE + 1e-12:
            what = "collision"
        elif gap <= 0.0 or m == 0.0:
            what = "contact"
        else:
            times = "the" if r.kind == ItemKind.BODY else "twice the"  # pairs keep 2 m apart
            what = f"clearance below {times} {m * 1e3:.2f} mm margin"
        return f"{what} between {pair} at t={t:.4f}"

    def certify_path(
        self, Q: np.ndarray, *, max_steps: int = 2000, margin: float = 0.0
    ) -> PathCertificate:
        """Prove the straight joint-space segments Q[k] -> Q[k+1] collision-free.

        Args:
            Q: waypoints [rad], shape (K, 6); one waypoint is checked as a state.
            max_steps: checks allowed per segment.
            margin: clearance margin m [m]: every point of every segment is proven at least m
                from every checked obstacle and 2 m between the bodies of every checked self
                pair (the bodies inflated by m; see the module docstring).
        """
        Q = check_joint_batch("Q", Q, self.arm.dof)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInput("margin", margin, "a finite clearance margin >= 0 [m]")
        if len(Q) == 1 and margin > 0.0:
            Q = np.vstack([Q, Q])  # a zero-length segment: the state, padded
        if len(Q) == 1:
            pairs = self.colliding_pairs(Q[0])
            if pairs:
                return PathCertificate(False, 0.0, f"{pairs[0][0]} touches {pairs[0][1]}", 0)
            return PathCertificate(True, self.clearance(Q[0]))
        clear = math.inf
        for k in range(len(Q) - 1):
            r = self.certify_edge(Q[k], Q[k + 1], max_steps=max_steps, margin=margin)
            if not r.ok:
                return PathCertificate(False, 0.0, f"segment {k}: {r.reason}", k)
            clear = min(clear, r.clearance)
        return PathCertificate(True, float(clear))

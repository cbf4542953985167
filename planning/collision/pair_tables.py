"""Self-pair clearance tables: a sound lower bound of a self pair's mesh distance per joint cell.

The relative pose of two arm bodies a (on joint ja) and b (on joint jb > ja) depends on the
joints ja+1..jb only. Pairs that depend on one joint get a table over that joint; pairs that
depend on two get one after replacing one body by its solid of revolution about the joint
next to it (a about joint ja+1, whose axis is fixed in a's prefix frame, or b about its own
joint jb): the solid contains the body at every angle of that joint, so its distance to the
other body is a lower bound that no longer depends on that joint. The better of the two
choices (larger bounds at a few probe cells) is kept. Pairs over more joints get no table.

Table bound (cells of width w = 2 pi / n [rad] over the table joint, angles taken modulo 2 pi;
revolute joints are 2 pi periodic): at the cell centre c the exact FCL distance d(c) between
the two meshes (one of them revolved) is computed, and for every q in the cell

    d(q) >= d(c) - RP[p, j] w / 2 - EXACT_TOLERANCE - 1e-7,

since the points of the pair move relative to each other by at most RP[p, j] [m/rad] per
radian of joint j (:func:`planning.collision.robot.pair_motion_rates`) and the distance
between two point sets is 1-Lipschitz in their relative displacement. Colliding centres give
d(c) = 0 (the bound is then negative and the kernels fall back to the cover spheres).

Revolved solids are conservative stacks of prisms: the body's mesh, in the axis frame, is
cut into slabs of height ``SLAB`` along the axis; a slab's radius is the largest vertex
distance from the axis over the triangles that reach into the slab (a solid's cross-section
at height z lies within the largest radius of its boundary at z), and its regular polygon
(``SIDES`` sides) circumscribes that circle.

A revolved body with a few outlying triangles (a connector on a round housing, whose
revolution would block many cells) may instead be revolved without them when that clears more
cells; the outlying triangles are then held by a residual sphere fixed to that body, and the
pair's bound at q is the smaller of the table's and the residual sphere's cover distance to
the other body (computed by the kernels at q).

Packed form (the ``pairs`` argument of the kernels): int64 rows (P, HEAD + N): a, b, the table
joint's index in q (-1: no table), the cell count n, the residual sphere's holder body, centre
in its prefix frame and radius [nm] (radius -1: none), then n bounds in nanometres (floored).
Tables are cached on disk next to the mesh covers, keyed by the meshes, frames, rates and this
module's source.
"""

from __future__ import annotations

import hashlib
import logging
import math
from pathlib import Path

import fcl
import numpy as np

from planning.collision.disk_cache import SUFFIX, load_cached, save_cached
from planning.collision.mesh_cover import disk_cache_dir
from planning.collision.robot import RobotBody

log = logging.getLogger(__name__)

VERSION = 1
CELLS = 512  # cells per table over 2 pi (w / 2 = 6.1 mrad)
PROBES = 16  # probe cells that choose which body of a two-joint pair is revolved
SLAB = 0.002  # [m] slab height of the revolved solids
SIDES = 48  # polygon sides of the revolved solids
EXACT_TOLERANCE = 1e-4  # [m] subtracted from FCL distances (as in the checker)
NM = 1e9  # table units per metre
HEAD = 9  # row columns before the bounds (see the module docstring)
SPLIT_WHEN = 0.1  # a revolved body is split when more than this share of cells is blocked
SPLIT_BEYOND = 0.005  # [m] smallest radial gap that sets outlying triangles apart
SPLIT_RADIUS = 0.03  # [m] largest residual sphere
_MEMO: dict[str, np.ndarray] = {}


def _bvh(vertices: np.ndarray, triangles: np.ndarray) -> fcl.CollisionObject:
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(triangles))
    m.addSubModel(np.ascontiguousarray(vertices, float), np.ascontiguousarray(triangles, np.int64))
    m.endModel()
    return fcl.CollisionObject(m, fcl.Transform())


def _place(obj: fcl.CollisionObject, X: np.ndarray) -> None:
    obj.setTransform(fcl.Transform(np.ascontiguousarray(X[:3, :3]), np.ascontiguousarray(X[:3, 3])))


def revolved_mesh(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh of a stack of prisms that contains the solid swept by the mesh
    (vertices (V, 3) [m] in the axis frame, triangles (T, 3)) turning about the z axis."""
    V = np.asarray(vertices, float)
    T = np.asarray(triangles, np.int64)
    r = np.hypot(V[:, 0], V[:, 1])
    z0, z1 = float(V[:, 2].min()), float(V[:, 2].max())
    nslab = max(1, math.ceil((z1 - z0) / SLAB))
    edges = z0 + (z1 - z0) * np.arange(nslab + 1) / nslab
    edges[-1] = z1
    tz = V[T, 2]
    scale = nslab / (z1 - z0) if z1 > z0 else 0.0
    # slabs a triangle reaches into, widened by 1e-9 of a slab at the ends (rounding)
    lo = np.clip(np.floor((tz.min(1) - z0) * scale - 1e-9).astype(int), 0, nslab - 1)
    hi = np.clip(np.floor((tz.max(1) - z0) * scale + 1e-9).astype(int), 0, nslab - 1)
    tr = r[T].max(1)  # |xy| is convex: its largest value on a triangle is at a vertex
    R = np.zeros(nslab)
    for k in range(nslab):
        hit = (lo <= k) & (hi >= k)
        if hit.any():
            R[k] = tr[hit].max()
    R = R / math.cos(math.pi / SIDES) * (1 + 1e-9) + 1e-9  # polygon circumscribes the circle
    ang = 2 * math.pi * np.arange(SIDES) / SIDES
    cs, sn = np.cos(ang), np.sin(ang)
    verts: list[np.ndarray] = []
    tris: list[tuple[int, int, int]] = []

    def ring(radius: float, z: float) -> int:
        base = sum(len(v) for v in verts)
        verts.append(np.column_stack([radius * cs, radius * sn, np.full(SIDES, z)]))
        return base

    def centre(z: float) -> int:
        base = sum(len(v) for v in verts)
        verts.append(np.array([[0.0, 0.0, z]]))
        return base

    def band(i0: int, i1: int) -> None:  # quads between two rings
        for s in range(SIDES):
            t = (s + 1) % SIDES
            tris.append((i0 + s, i0 + t, i1 + t))
            tris.append((i0 + s, i1 + t, i1 + s))

    def disc(i0: int, c: int) -> None:
        for s in range(SIDES):
            tris.append((c, i0 + s, i0 + (s + 1) % SIDES))

    prev_top = None
    for k in range(nslab):
        bottom = ring(R[k], edges[k])
        top = ring(R[k], edges[k + 1])
        band(bottom, top)
        if prev_top is None:
            disc(bottom, centre(edges[k]))
        else:
            band(prev_top, bottom)  # the annulus between the slabs' radii at edges[k]
        prev_top = top
    disc(prev_top, centre(edges[-1]))
    return np.concatenate(verts), np.array(tris, np.int64)


def _mesh_in(body: RobotBody, X: np.ndarray) -> np.ndarray:
    """Body vertices in the frame F with X = X_PF (P the body's prefix frame)."""
    X_FG = np.linalg.inv(X) @ body.X_PG
    return body.vertices @ X_FG[:3, :3].T + X_FG[:3, 3]


def _split(V: np.ndarray, T: np.ndarray):
    """(core triangles, residual sphere (centre (3,), radius) or None) of a mesh with vertices
    V in the axis frame: where the largest gap between the outer tenth of the vertices' axis
    distances exceeds ``SPLIT_BEYOND``, the triangles reaching past it (a connector on a
    round housing) are set apart when they are few and fit in a sphere of radius <=
    ``SPLIT_RADIUS``; the sphere holds their vertices,
    hence (by convexity) the triangles."""
    r = np.hypot(V[:, 0], V[:, 1])
    rs = np.sort(r)
    top = int(0.9 * len(rs))
    gaps = np.diff(rs[top:])
    if not len(gaps) or gaps.max() <= SPLIT_BEYOND:
        return T, None
    k = top + int(np.argmax(gaps))
    far = (r[T] > rs[k] + gaps.max() / 2).any(axis=1)
    if not far.any() or far.mean() > 0.05:
        return T, None
    pts = V[np.unique(T[far])]
    centre = (pts.min(0) + pts.max(0)) / 2
    radius = float(np.linalg.norm(pts - centre, axis=1).max())
    if radius > SPLIT_RADIUS:
        return T, None
    return T[~far], (centre, radius)


class _Table:
    """The FCL objects of one candidate table (pair a, b; one of them possibly revolved,
    with ``split`` its outlying triangles set apart as a residual sphere)."""

    def __init__(self, bodies, C, a: int, b: int, revolve: str, dof: int, split: bool = False):
        A, B = bodies[a], bodies[b]
        self.a, self.b, self.dof = a, b, dof
        ja, jb = A.joint, B.joint
        self._joints = (ja, jb)
        self.revolve = revolve
        self.residual = None  # (holder body index, centre in its prefix frame, radius)
        eye = np.eye(4)

        def revolved(body: RobotBody, X_PF: np.ndarray, index: int) -> fcl.CollisionObject:
            V = _mesh_in(body, X_PF)
            T = body.triangles
            if split:
                T, res = _split(V, T)
                if res is not None:
                    c = X_PF[:3, :3] @ res[0] + X_PF[:3, 3]
                    self.residual = (index, c, res[1])
            return _bvh(*revolved_mesh(V, T))

        if revolve == "a":  # about joint ja+1: z of C[ja] in a's prefix frame
            self.oa = revolved(A, C[ja], a)
            self.Xa = C[ja]
            self.joint = jb - 1
        else:
            self.oa = _bvh(A.vertices, A.triangles)
            self.Xa = A.X_PG
        if revolve == "b":  # about its own joint: z of its prefix frame
            self.ob = revolved(B, eye, b)
            self.Xb = eye
            self.joint = ja  # q index of joint ja+1
        else:
            self.ob = _bvh(B.vertices, B.triangles)
            self.Xb = B.X_PG
        if revolve == "":
            self.joint = jb - 1
        self.C = C

    def distance(self, angle: float) -> float:
        """Exact FCL distance [m] at the table joint's angle (other joints 0; 0 on contact)."""
        from planning.collision import kernels as K

        q = np.zeros(self.dof)
        q[self.joint] = angle
        P = np.empty((self.C.shape[0], 4, 4))
        K.prefix_frames(q, np.ascontiguousarray(self.C), P)
        ja, jb = self._joints
        _place(self.oa, P[ja] @ self.Xa)
        _place(self.ob, P[jb] @ self.Xb)
        if fcl.collide(self.oa, self.ob, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
            return 0.0
        d = fcl.distance(self.oa, self.ob, fcl.DistanceRequest(), fcl.DistanceResult())
        return max(0.0, float(d))

    def bounds(self, cells: np.ndarray, n: int, rate: float) -> np.ndarray:
        """Lower bounds [m] over the given cells of n (see the module docstring)."""
        w = 2 * math.pi / n
        loss = rate * w / 2 + EXACT_TOLERANCE + 1e-7
        return np.array([self.distance(-math.pi + (k + 0.5) * w) - loss for k in cells])


def _candidates(bodies, a: int, b: int) -> list[str]:
    A, B = bodies[a], bodies[b]
    if A.kind != "mesh" or B.kind != "mesh" or B.joint <= A.joint:
        return []
    span = B.joint - A.joint
    if span == 1:
        return [""]
    if span == 2:
        return ["a", "b"]
    return []


def build_rows(
    bodies: list[RobotBody],
    n_arm: int,
    pairs: np.ndarray,
    pair_rates: np.ndarray,
    C: np.ndarray,
    n: int = CELLS,
) -> np.ndarray:
    """Packed rows (P, HEAD + n) of the pairs' tables (see the module docstring); pairs with a
    body beyond ``n_arm`` (attached geometry) or over more than two joints get none."""
    dof = pair_rates.shape[1]
    rows = np.zeros((len(pairs), HEAD + n), np.int64)
    rows[:, :2] = pairs
    rows[:, 2] = -1
    rows[:, 8] = -1
    probes = np.linspace(0, n - 1, PROBES).round().astype(int)
    for p, (a, b) in enumerate(pairs.tolist()):
        if a >= n_arm or b >= n_arm:
            continue
        if bodies[a].joint > bodies[b].joint:
            a, b = b, a
        best = None
        for revolve in _candidates(bodies, a, b):
            tab = _Table(bodies, C, a, b, revolve, dof)
            rate = float(pair_rates[p, tab.joint])
            score = float(np.clip(tab.bounds(probes, n, rate), -0.05, 0.05).mean())
            if best is None or score > best[0]:
                best = (score, tab, rate)
        if best is None:
            continue
        _, tab, rate = best
        lb = tab.bounds(np.arange(n), n, rate)
        if tab.revolve and (lb <= 0).mean() > SPLIT_WHEN:
            # many blocked cells: try the revolved body without its outlying triangles
            alt = _Table(bodies, C, a, b, tab.revolve, dof, split=True)
            if alt.residual is not None:
                lb_alt = alt.bounds(np.arange(n), n, rate)
                if (lb_alt > 0).mean() > (lb > 0).mean() + SPLIT_WHEN:
                    tab, lb = alt, lb_alt
        if not (lb > 0).any():
            continue
        rows[p, 2] = tab.joint
        rows[p, 3] = n
        if tab.residual is not None:
            holder, c, radius = tab.residual
            rows[p, 4] = holder
            rows[p, 5:8] = np.round(c * NM).astype(np.int64)
            rows[p, 8] = math.ceil(radius * NM) + 2  # + rounding of the centre
        rows[p, HEAD:] = np.floor(lb * NM).astype(np.int64)
    return rows


def padded_rows(rows: np.ndarray, gap: float) -> np.ndarray:
    """Rows for bodies inflated by gap / 2 [m] (a padded copy's margin m, gap = 2 m): the
    bounds fall by ``gap`` and residual spheres grow by gap / 2."""
    out = rows.copy()
    out[:, HEAD:] -= math.ceil(gap * NM)
    has = out[:, 8] >= 0
    out[has, 8] += math.ceil(gap / 2 * NM)
    return out


def _key(bodies, n_arm, pairs, pair_rates, C, n) -> str:
    h = hashlib.sha256()
    h.update(Path(__file__).read_bytes())
    h.update(f"v{VERSION} n={n} arm={n_arm} {pairs.tobytes().hex()}".encode())
    h.update(np.ascontiguousarray(pair_rates, float).tobytes())
    h.update(np.ascontiguousarray(C, float).tobytes())
    used = sorted({int(x) for x in pairs.ravel() if x < n_arm})
    for i in used:
        body = bodies[i]
        h.update(f"{i} {body.joint} {body.kind}".encode())
        h.update(np.ascontiguousarray(body.X_PG, float).tobytes())
        if body.kind == "mesh":
            h.update(np.ascontiguousarray(body.vertices, float).tobytes())
            h.update(np.ascontiguousarray(body.triangles, np.int64).tobytes())
    return h.hexdigest()[:32]


def pair_rows(
    bodies: list[RobotBody],
    n_arm: int,
    pairs: np.ndarray,
    pair_rates: np.ndarray,
    C: np.ndarray,
    n: int = CELLS,
) -> np.ndarray:
    """:func:`build_rows`, memoised in the process and cached on disk (``pair-tables`` in
    :func:`planning.collision.mesh_cover.disk_cache_dir`)."""
    pairs = np.ascontiguousarray(pairs, np.int64).reshape(-1, 2)
    key = _key(bodies, n_arm, pairs, pair_rates, C, n)
    hit = _MEMO.get(key)
    if hit is not None:
        return hit
    folder = disk_cache_dir("pair-tables")
    path = folder / f"{key}{SUFFIX}" if folder is not None else None
    rows = None if path is None else load_cached(path, "pair table", key)
    if rows is not None and (rows.shape != (len(pairs), HEAD + n) or rows.dtype != np.int64):
        rows = None
    if rows is None:
        rows = build_rows(bodies, n_arm, pairs, pair_rates, C, n)
        if path is not None:
            save_cached(path, rows, "pair table", key)
    _MEMO[key] = rows
    return rows

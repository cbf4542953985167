"""Numba kernels of the sphere screen: chain FK, sphere-to-primitive distances, state bounds.

All distances are signed lower bounds on the exact distances (the covers contain the bodies).
Every kernel takes the checker's :class:`planning.collision.records.CoverModel` ``m`` whole
(covers, obstacles, pair rows; see that module) and scratch arrays ``W`` (S, 5): sphere
centres in B and radii, column 4 flags a coarse sphere whose fine spheres are placed (and a
bounding sphere whose body's coarse spheres are), and ``P`` (dof+1, 4, 4): the prefix frames at
the current configuration.
Pair rows (P, >= 2): bodies a, b, and optionally the pair's clearance table (column 2 its
joint's index in q, -1 none; column 3 its cell count n; columns 4-8 a residual sphere's holder
body, centre and radius [nm], radius -1 none; then n lower bounds [nm], see
:mod:`planning.collision.pair_tables`); a positive :func:`pair_bound` replaces or raises
the cover bound of the pair. The edge walks are in :mod:`planning.collision.walk`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from arm.numba_cache import refresh
from planning.collision import records as R

refresh(__file__, [R.__file__])  # the kernels compile the record types in (see arm.numba_cache)

HALFSPACE = int(R.ObstacleType.HALFSPACE)
# Kernels that allocate nothing are compiled without numba's reference counting (``_nrt=False``,
# numba's own switch for that): reading a record's arrays or a row view would otherwise cost
# an atomic count per access, which measured 2x on the obstacle bounds of a state check.
TABLE0 = 9  # first bound column of a pair row (planning.collision.pair_tables.HEAD)
DEEP = 0.02  # [m] coarse sphere pairs overlapping by more than this are searched first


@nb.njit(cache=True, _nrt=False)
def table_bound(q, row):
    """The clearance table's lower bound [m] of a pair at q (-1 without a table)."""
    if row.shape[0] < 4 or row[2] < 0:
        return -1.0
    n = row[3]
    x = (q[row[2]] + math.pi) / (2.0 * math.pi)
    x -= math.floor(x)
    k = min(int(x * n), n - 1)
    return row[TABLE0 + k] * 1e-9


@nb.njit(cache=True, _nrt=False)
def table_interval(qa, qb, row):
    """The table's smallest bound [m] over the cells its joint sweeps along qa -> qb (-1
    without a table): a positive value proves the pair that far apart along the whole edge."""
    if row.shape[0] < 4 or row[2] < 0 or row[8] >= 0:
        return -1.0  # no table, or one with a residual sphere (it moves along the edge)
    return table_min(qa, qb, row)


@nb.njit(cache=True, _nrt=False)
def table_min(qa, qb, row):
    """The table's smallest bound [m] over the cells its joint sweeps along qa -> qb (-1
    without a table), ignoring a residual sphere (for a row with one: the pair less its
    residual sphere is that far apart along the whole edge)."""
    if row.shape[0] < 4 or row[2] < 0:
        return -1.0
    j = row[2]
    n = row[3]
    lo = min(qa[j], qb[j])
    hi = max(qa[j], qb[j])
    if hi - lo >= 2.0 * math.pi:
        cells = n
    else:
        w = 2.0 * math.pi / n
        cells = min(n, int((hi - lo) / w) + 2)  # cells met, plus one for rounding
    x = (lo + math.pi) / (2.0 * math.pi)
    x -= math.floor(x)
    k0 = min(int(x * n), n - 1)
    best = row[TABLE0 + k0]
    for i in range(1, cells):
        v = row[TABLE0 + (k0 + i) % n]
        if v < best:
            best = v
    return best * 1e-9


@nb.njit(cache=True, _nrt=False)
def residual_bound(row, W, P, cov, best):
    """min(best, cover bound of the distance between a pair row's residual sphere and the
    other body of the pair); needs that body's coarse and bounding spheres placed in W."""
    h = row[4]
    other = row[1] if h == row[0] else row[0]
    M = P[cov.joint[cov.bound0 + h]]
    x, y, z = row[5] * 1e-9, row[6] * 1e-9, row[7] * 1e-9
    cx = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
    cy = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
    cz = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
    r = row[8] * 1e-9
    if _to_point(W, cov.bound0 + other, cx, cy, cz, r) >= best:
        return best
    joint, local, c_first, coarse0 = cov.joint, cov.local, cov.c_first, cov.coarse0
    _coarse(W, P, joint, local, cov.b_first, coarse0, cov.bound0, other)
    for c in range(cov.b_first[other], cov.b_first[other + 1]):
        if _to_point(W, coarse0 + c, cx, cy, cz, r) >= best:
            continue
        _fine(W, P, joint, local, c_first, coarse0, c)
        for f in range(c_first[c], c_first[c + 1]):
            d = _to_point(W, f, cx, cy, cz, r)
            if d < best:
                best = d
                if best <= 0.0:
                    return best
    return best


@nb.njit(cache=True, inline="always")
def _to_point(W, s, x, y, z, r):
    """Distance [m] between sphere s and the sphere of radius r at (x, y, z) (negative when
    they overlap)."""
    return math.sqrt((W[s, 0] - x) ** 2 + (W[s, 1] - y) ** 2 + (W[s, 2] - z) ** 2) - r - W[s, 3]


@nb.njit(cache=True, inline="always")
def has_table(pairs, p):
    """Pair row p has a clearance table (checked before calling :func:`pair_bound`, whose
    call costs more than the look-up: most pairs have none)."""
    return pairs.shape[1] > 3 and pairs[p, 2] >= 0


@nb.njit(cache=True, _nrt=False)
def pair_bound(q, row, W, P, cov):
    """A lower bound [m] of a pair's distance at q from its table (and residual sphere);
    -1 without a table. Needs the pair's coarse and bounding spheres placed in W."""
    lb = table_bound(q, row)
    if lb > 0.0 and row.shape[0] > 8 and row[8] >= 0:
        lb = residual_bound(row, W, P, cov, lb)
    return lb


@nb.njit(cache=True, _nrt=False)
def pair_clearance(q, m, p, W, P, skip, cap, tight, core):
    """Lower bound [m] of self pair p's distance at q from its table and covers, searched up
    to ``cap``: ``skip`` when the table or the bounding spheres already prove it >= ``skip``.
    ``tight`` as in :func:`body_pair`; ``core``: the table proves the pair less its residual
    sphere apart along a whole edge, so only the residual sphere's bound (capped at ``cap``)
    counts from the table."""
    cov = m.covers
    pairs = m.pairs
    lb = -1.0
    if has_table(pairs, p):
        if core:
            lb = residual_bound(pairs[p], W, P, cov, cap)
        else:
            lb = pair_bound(q, pairs[p], W, P, cov)
    a, b = pairs[p, 0], pairs[p, 1]
    if lb >= skip or _far_pair(W, cov.bound0 + a, cov.bound0 + b, skip):
        return skip
    d = body_pair(W, P, cov, a, b, cap, tight)
    return max(d, lb)


@nb.njit(cache=True, _nrt=False)
def prefix_frames(q, C, out):
    """out[j] = P_j(q) (joint j's prefix frame in B), out[0] = identity. C: (dof+1, 4, 4).

    P_{j+1} = P_j C_j Rz(q_{j+1}) (P_0 C_0 = C_0), products hand-written in place: no BLAS
    call per 4x4 product and no allocation."""
    dof = q.shape[0]
    for r in range(4):
        for k in range(4):
            out[0, r, k] = 1.0 if r == k else 0.0
            out[1, r, k] = C[0, r, k]
    for j in range(dof):
        if j > 0:  # out[j+1] <- out[j] C[j]
            for r in range(4):
                for k in range(4):
                    out[j + 1, r, k] = (
                        out[j, r, 0] * C[j, 0, k]
                        + out[j, r, 1] * C[j, 1, k]
                        + out[j, r, 2] * C[j, 2, k]
                        + out[j, r, 3] * C[j, 3, k]
                    )
        c = math.cos(q[j])
        s = math.sin(q[j])
        for r in range(4):
            x0 = out[j + 1, r, 0]
            x1 = out[j + 1, r, 1]
            out[j + 1, r, 0] = x0 * c + x1 * s
            out[j + 1, r, 1] = -x0 * s + x1 * c


@nb.njit(cache=True, _nrt=False)
def point_distance(px, py, pz, t, X_OB, prm):
    """Signed distance [m] from a point p_B (in B) to an obstacle of type t
    (:class:`planning.collision.records.ObstacleType`) with pose ``X_OB`` and parameters."""
    x = X_OB[0, 0] * px + X_OB[0, 1] * py + X_OB[0, 2] * pz + X_OB[0, 3]
    y = X_OB[1, 0] * px + X_OB[1, 1] * py + X_OB[1, 2] * pz + X_OB[1, 3]
    z = X_OB[2, 0] * px + X_OB[2, 1] * py + X_OB[2, 2] * pz + X_OB[2, 3]
    if t == 0:
        dx = abs(x) - prm[0]
        dy = abs(y) - prm[1]
        dz = abs(z) - prm[2]
        ox = max(dx, 0.0)
        oy = max(dy, 0.0)
        oz = max(dz, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(dx, max(dy, dz)), 0.0)
    if t == 1:
        return math.sqrt(x * x + y * y + z * z) - prm[0]
    if t == 2:
        dr = math.sqrt(x * x + y * y) - prm[0]
        dz = abs(z) - prm[1]
        o1 = max(dr, 0.0)
        o2 = max(dz, 0.0)
        return math.sqrt(o1 * o1 + o2 * o2) + min(max(dr, dz), 0.0)
    if t == 3:
        zc = min(max(z, -prm[1]), prm[1])
        dz = z - zc
        return math.sqrt(x * x + y * y + dz * dz) - prm[0]
    return z


@nb.njit(cache=True, _nrt=False)
def _place(W, P, joint, local, s):
    # the inner helpers take arrays, not records: a record argument of a call that is not
    # inlined is passed field by field, which costs more than the work here
    M = P[joint[s]]
    x, y, z = local[s, 0], local[s, 1], local[s, 2]
    W[s, 0] = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
    W[s, 1] = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
    W[s, 2] = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
    W[s, 3] = local[s, 3]


@nb.njit(cache=True, _nrt=False)
def world_spheres(q, C, cov, W, P):
    """Bounding sphere centres and capsule ends in B (W rows >= bound0) at q (chain
    constants C); a body's coarse spheres are placed on demand by :func:`_coarse` (most
    bodies are pruned by their bounding sphere or capsule: the UR5's 299 coarse spheres cost
    more to place than the tests), fine spheres by :func:`_fine`."""
    prefix_frames(q, C, P)
    joint, local = cov.joint, cov.local
    for s in range(cov.bound0, local.shape[0]):
        _place(W, P, joint, local, s)
        W[s, 4] = 0.0


@nb.njit(cache=True, _nrt=False)
def _coarse(W, P, joint, local, b_first, coarse0, bound0, b):
    """Place body b's coarse spheres (once per configuration: column 4 of its bounding row
    flags them placed; each coarse row's flags its fine spheres not yet placed)."""
    if W[bound0 + b, 4] == 0.0:
        for c in range(b_first[b], b_first[b + 1]):
            _place(W, P, joint, local, coarse0 + c)
            W[coarse0 + c, 4] = 0.0
        W[bound0 + b, 4] = 1.0


@nb.njit(cache=True, _nrt=False)
def place_body(W, P, cov, b):
    """Place body b's bounding sphere, capsule and coarse spheres at the frames P (fine ones
    on demand)."""
    joint, local, coarse0 = cov.joint, cov.local, cov.coarse0
    _place(W, P, joint, local, cov.bound0 + b)
    _place(W, P, joint, local, cov.cap0 + 2 * b)
    _place(W, P, joint, local, cov.cap0 + 2 * b + 1)
    for c in range(cov.b_first[b], cov.b_first[b + 1]):
        _place(W, P, joint, local, coarse0 + c)
        W[coarse0 + c, 4] = 0.0
    W[cov.bound0 + b, 4] = 1.0


@nb.njit(cache=True, _nrt=False)
def _fine(W, P, joint, local, c_first, coarse0, c):
    """Place the fine spheres of coarse sphere c (once per configuration)."""
    if W[coarse0 + c, 4] == 0.0:
        for f in range(c_first[c], c_first[c + 1]):
            _place(W, P, joint, local, f)
        W[coarse0 + c, 4] = 1.0


@nb.njit(cache=True, _nrt=False)
def place_all(q, C, cov, W, P):
    """Every sphere placed (for callers that read W directly)."""
    world_spheres(q, C, cov, W, P)
    for b in range(cov.b_first.shape[0] - 1):
        _coarse(W, P, cov.joint, cov.local, cov.b_first, cov.coarse0, cov.bound0, b)
    for c in range(cov.c_first.shape[0] - 1):
        _fine(W, P, cov.joint, cov.local, cov.c_first, cov.coarse0, c)


@nb.njit(cache=True, _nrt=False)
def _ss(W, i, j):
    dx = W[i, 0] - W[j, 0]
    dy = W[i, 1] - W[j, 1]
    dz = W[i, 2] - W[j, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - W[i, 3] - W[j, 3]


@nb.njit(cache=True, inline="always")
def _apart(W, i, j, best):
    """True when spheres i and j are certainly at least ``best`` > 0 apart, decided on
    squared distances (no square root) with a relative margin far above rounding, so it
    is True only where ``_ss(W, i, j) >= best`` holds too (callers test that next)."""
    dx = W[i, 0] - W[j, 0]
    dy = W[i, 1] - W[j, 1]
    dz = W[i, 2] - W[j, 2]
    r = W[i, 3] + W[j, 3] + best
    return dx * dx + dy * dy + dz * dz > r * r * (1.0 + 1e-9) + 1e-18


@nb.njit(cache=True, inline="always")
def _cap_point(W, s, x, y, z):
    """Distance [m] from the point (x, y, z) to the segment from row s to row s + 1 of W
    (a body's capsule axis; at the clamped foot of the perpendicular, so exact up to
    rounding)."""
    ux = W[s + 1, 0] - W[s, 0]
    uy = W[s + 1, 1] - W[s, 1]
    uz = W[s + 1, 2] - W[s, 2]
    px = x - W[s, 0]
    py = y - W[s, 1]
    pz = z - W[s, 2]
    uu = ux * ux + uy * uy + uz * uz
    t = 0.0
    if uu > 0.0:
        t = min(max((px * ux + py * uy + pz * uz) / uu, 0.0), 1.0)
    dx = px - t * ux
    dy = py - t * uy
    dz = pz - t * uz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@nb.njit(cache=True, inline="always")
def _cap_far(W, cap0, b, k, best):
    """True when body b's capsule is certainly at least ``best`` from sphere row k of W
    (1e-12 m below the computed distance: rounding cannot make the test pass wrongly)."""
    s = cap0 + 2 * b
    return _cap_point(W, s, W[k, 0], W[k, 1], W[k, 2]) - W[s, 3] - W[k, 3] - 1e-12 >= best


@nb.njit(cache=True, inline="always")
def _far(W, k, o, kind, centre, radius, best):
    """True when bounding sphere k is certainly at least ``best`` from obstacle o (centre test)."""
    if kind[o] == HALFSPACE:
        return False
    dx = W[k, 0] - centre[o, 0]
    dy = W[k, 1] - centre[o, 1]
    dz = W[k, 2] - centre[o, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - W[k, 3] - radius[o] >= best


@nb.njit(cache=True, inline="always")
def _far_pair(W, ka, kb, best):
    """True when spheres ka and kb are certainly at least ``best`` apart."""
    dx = W[ka, 0] - W[kb, 0]
    dy = W[ka, 1] - W[kb, 1]
    dz = W[ka, 2] - W[kb, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - W[ka, 3] - W[kb, 3] >= best


@nb.njit(cache=True, inline="always")
def pair_far(W, cov, pairs, p, best):
    """True when self pair p has no clearance table and its bounding spheres are certainly
    at least ``best`` > 0 apart: :func:`pair_clearance` with that skip would return it. The
    callers test this inline before the call, whose fixed cost (the records passed field by
    field) was most of a state check: ~100 ns for each of the ~50 pairs a free state prunes."""
    return not has_table(pairs, p) and _apart(
        W, cov.bound0 + pairs[p, 0], cov.bound0 + pairs[p, 1], best
    )


@nb.njit(cache=True, inline="always")
def body_far(W, m, b, best):
    """True when body b's bounding sphere is certainly at least ``best`` from every obstacle:
    :func:`body_obstacles` capped at ``best`` would return ``best`` (tested inline, as
    :func:`pair_far`)."""
    obs = m.obstacles
    k = m.covers.bound0 + b
    for o in range(obs.kind.shape[0]):
        if not _far(W, k, o, obs.kind, obs.centre, obs.radius, best):
            return False
    return True


@nb.njit(cache=True, inline="always")
def _sphere_obstacle(W, s, t, X_OB, prm):
    return point_distance(W[s, 0], W[s, 1], W[s, 2], t, X_OB, prm) - W[s, 3]


@nb.njit(cache=True, _nrt=False)
def body_obstacle(W, P, cov, obs, b, o, best, thr, tight):
    """(min(best, lower bound of the distance between body b and obstacle o), threshold).

    Spheres at least ``thr`` from o are pruned (``thr`` = ``best`` for the plain bound).
    With ``tight`` > 0 [m], once a sphere within ``tight`` is found (the caller only needs
    contact from no contact there) the search prunes at contact (the threshold returned is
    then 1e-9), and the value returned is then some value <= ``tight``: > 0 when free, <= 0
    at contact. Needs b's coarse and bounding spheres placed in W."""
    joint, local, c_first, coarse0 = cov.joint, cov.local, cov.c_first, cov.coarse0
    k = cov.bound0 + b
    t, X_OB, prm = obs.kind[o], obs.X_OB[o], obs.param[o]
    if _far(W, k, o, obs.kind, obs.centre, obs.radius, thr):
        return best, thr
    if _sphere_obstacle(W, k, t, X_OB, prm) >= thr:
        return best, thr
    _coarse(W, P, joint, local, cov.b_first, coarse0, cov.bound0, b)
    for c in range(cov.b_first[b], cov.b_first[b + 1]):
        if _sphere_obstacle(W, coarse0 + c, t, X_OB, prm) >= thr:
            continue
        _fine(W, P, joint, local, c_first, coarse0, c)
        for f in range(c_first[c], c_first[c + 1]):
            d = _sphere_obstacle(W, f, t, X_OB, prm)
            if d < best:
                best = d
                if best <= 0.0:
                    return best, thr
                thr = 1e-9 if best <= tight else best
    return best, thr


@nb.njit(cache=True, _nrt=False)
def body_obstacles(W, P, m, b, cap, tight):
    """(lower bound of body b's distance to every obstacle, capped at ``cap`` [m], nearest
    obstacle or -1); stops at contact; ``tight`` as in :func:`body_obstacle`."""
    best = cap
    thr = cap
    arg = -1
    obs = m.obstacles
    k = m.covers.bound0 + b
    for o in range(obs.kind.shape[0]):
        if _far(W, k, o, obs.kind, obs.centre, obs.radius, thr):
            continue  # (body_obstacle tests it too: this saves the call)
        d, thr = body_obstacle(W, P, m.covers, obs, b, o, best, thr, tight)
        if d < best:
            best = d
            arg = o
            if best <= 0.0:
                break
    return best, arg


@nb.njit(cache=True, _nrt=False)
def body_pair(W, P, cov, a, b, best, tight):
    """min(best, lower bound of the distance between bodies a and b); stops at contact.

    With ``tight`` > 0 [m], once a sphere pair within ``tight`` is found (the caller only
    needs to know contact from no contact there) the search prunes at contact, and the value
    returned is then some value <= ``tight``: > 0 when free, <= 0 at contact. ``tight`` = 0:
    the plain bound."""
    joint, local, c_first, b_first, coarse0 = (
        cov.joint,
        cov.local,
        cov.c_first,
        cov.b_first,
        cov.coarse0,
    )
    thr = best
    ka = cov.bound0 + a
    kb = cov.bound0 + b
    if _ss(W, ka, kb) >= thr:
        return best
    if _cap_far(W, cov.cap0, a, kb, thr) or _cap_far(W, cov.cap0, b, ka, thr):
        return best  # a long link's capsule prunes where its bounding sphere cannot
    _coarse(W, P, joint, local, b_first, coarse0, cov.bound0, a)
    _coarse(W, P, joint, local, b_first, coarse0, cov.bound0, b)
    # two passes: coarse pairs overlapping by more than DEEP first (where contact usually
    # is: a colliding state stops there), then the others; each pair is searched once, so
    # the bound (and, above ``tight``, its value) does not depend on the order
    for deep in (True, False):
        for ca in range(b_first[a], b_first[a + 1]):
            sa = coarse0 + ca
            if _apart(W, sa, kb, thr) or _ss(W, sa, kb) >= thr:
                continue
            for cb in range(b_first[b], b_first[b + 1]):
                sb = coarse0 + cb
                if _apart(W, sa, sb, thr):
                    continue
                dc = _ss(W, sa, sb)
                if dc >= thr or (dc <= -DEEP) != deep:
                    continue
                _fine(W, P, joint, local, c_first, coarse0, ca)
                _fine(W, P, joint, local, c_first, coarse0, cb)
                for fa in range(c_first[ca], c_first[ca + 1]):
                    if _apart(W, fa, sb, thr) or _ss(W, fa, sb) >= thr:
                        continue
                    for fb in range(c_first[cb], c_first[cb + 1]):
                        if _apart(W, fa, fb, thr):
                            continue
                        d = _ss(W, fa, fb)
                        if d < best:
                            best = d
                            if best <= 0.0:
                                return best
                            thr = 1e-9 if best <= tight else best
    return best


@nb.njit(cache=True, _nrt=False)
def body_distances(q, m, cap, d_body, o_body, d_pair, W, P):
    """Lower bounds of each body's distance to the obstacles and of each self pair's distance.

    Distances are capped at ``cap`` [m] and a bound stops improving once it reaches contact
    (<= 0). Bodies with ``obs_mask`` False are not checked against obstacles (the fixed base,
    decided once, exactly): their bound is ``cap``. Writes d_body (B,), o_body (B,) nearest
    obstacle (-1 none), d_pair (P,). Returns True when every bound is positive (the state is
    certainly free).
    """
    cov = m.covers
    world_spheres(q, m.bodies.C, cov, W, P)
    free = True
    for b in range(cov.b_first.shape[0] - 1):
        best, arg = cap, -1
        if m.bodies.obs_mask[b]:
            best, arg = body_obstacles(W, P, m, b, cap, 0.0)
        d_body[b] = best
        o_body[b] = arg
        if best <= 0.0:
            free = False
    for p in range(m.pairs.shape[0]):
        d_pair[p] = pair_clearance(q, m, p, W, P, cap, cap, 0.0, False)
        if d_pair[p] <= 0.0:
            free = False
    return free


@nb.njit(cache=True, _nrt=False)
def state_free(q, m, W, P):
    """True when the covers (and the pairs' clearance tables) prove q collision-free: the
    verdict of :func:`body_distances` with a zero cap, returned at the first contact (the
    planners' state check; most sampled states collide)."""
    cov = m.covers
    world_spheres(q, m.bodies.C, cov, W, P)
    for b in range(cov.b_first.shape[0] - 2, -1, -1):  # distal bodies first: they meet most
        if not m.bodies.obs_mask[b] or body_far(W, m, b, 1e-9):
            continue
        if body_obstacles(W, P, m, b, 1e-9, 0.0)[0] <= 0.0:
            return False
    pairs = m.pairs
    for p in range(pairs.shape[0]):
        if pair_far(W, cov, pairs, p, 1e-9):
            continue
        if pair_clearance(q, m, p, W, P, 1e-9, 1e-9, 0.0, False) <= 0.0:
            return False
    return True


@nb.njit(cache=True)
def states_free(Q, m, out):
    """out[i] = :func:`state_free` of Q[i] (N, dof), a batch in one call."""
    W = np.empty((m.covers.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    for i in range(Q.shape[0]):
        out[i] = state_free(Q[i], m, W, P)


@nb.njit(cache=True)
def state_bounds(Q, cap, m, out):
    """out[i]: smallest cover bound of state Q[i] over bodies and self pairs, capped at
    ``cap`` [m] (a lower bound of the exact clearance; <= 0: the covers touch)."""
    cov = m.covers
    nbody = cov.b_first.shape[0] - 1
    d_body = np.empty(nbody)
    o_body = np.empty(nbody, np.int64)
    d_pair = np.empty(m.pairs.shape[0])
    W = np.empty((cov.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    for i in range(Q.shape[0]):
        body_distances(Q[i], m, cap, d_body, o_body, d_pair, W, P)
        out[i] = min(cap, d_body.min() if nbody else cap, d_pair.min() if d_pair.size else cap)


@nb.njit(cache=True)
def bound_matrix(q, m, M, D, cap):
    """Lower-bound tables capped at ``cap`` [m]: M (B, O) body-obstacle, D (P,) self pairs
    (with a tiny cap, the entries <= 0 are exactly the pairs the screen cannot clear)."""
    cov = m.covers
    W = np.empty((cov.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    world_spheres(q, m.bodies.C, cov, W, P)
    for b in range(cov.b_first.shape[0] - 1):
        _body_row(W, P, m, b, cap, M[b])
    for p in range(m.pairs.shape[0]):
        D[p] = body_pair(W, P, cov, m.pairs[p, 0], m.pairs[p, 1], cap, 0.0)


@nb.njit(cache=True)
def _body_row(W, P, m, b, cap, out):
    for o in range(m.obstacles.kind.shape[0]):
        out[o] = body_obstacle(W, P, m.covers, m.obstacles, b, o, cap, cap, 0.0)[0]


@nb.njit(cache=True)
def body_row(q, m, b, cap, out):
    """out (O,): lower bounds of body b's distance to every obstacle (capped at ``cap``)."""
    cov = m.covers
    W = np.empty((cov.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    world_spheres(q, m.bodies.C, cov, W, P)
    _body_row(W, P, m, b, cap, out)

"""Numba kernels of the sphere screen: chain FK, sphere-to-primitive distances, edge walking.

All distances are signed lower bounds on the exact distances (the covers contain the bodies).
Each body has a bounding sphere, coarse spheres, and fine spheres; a coarse sphere contains its
fine spheres, so pruning by coarse distance never misses a closer fine pair.

Packed model (``geo`` tuple): ``C`` (dof+1, 4, 4) chain constants; ``local`` (S, 4) every
sphere (fine, then coarse, then bounding) in its prefix frame; ``joint`` (S,) prefix index;
``c_first`` (NC+1,) fine index range of each coarse sphere (coarse index k is sphere
``coarse0 + k``); ``b_first`` (B+1,) coarse index range of each body; ``bound0``: index of the
first bounding sphere; ``coarse0``.
Obstacle types: 0 box (half extents p0..p2), 1 sphere (radius p0), 2 cylinder (radius p0,
half length p1), 3 capsule (radius p0, half length p1), 4 half-space (local z <= 0).
``oinv`` holds X_OB (base -> obstacle frame) per obstacle.
``pairs`` rows (P, >= 2): bodies a, b, and optionally the pair's clearance table (column 2 its
joint's index in q, -1 none; column 3 its cell count n; columns 4-8 a residual sphere's holder
body, centre and radius [nm], radius -1 none; then n lower bounds [nm], see
:mod:`planning.collision.pair_tables`); a positive :func:`pair_bound` replaces or raises
the cover bound of the pair.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

BOX, SPHERE, CYLINDER, CAPSULE, HALFSPACE = 0, 1, 2, 3, 4
TABLE0 = 9  # first bound column of a pair row (planning.collision.pair_tables.HEAD)
PAIR_CAP = 0.04  # [m] self-pair searches stop here (the bound then is PAIR_CAP)


@nb.njit(cache=True)
def table_bound(q, row):
    """The clearance table's lower bound [m] of a pair at q (-1 without a table)."""
    if row.shape[0] < 4 or row[2] < 0:
        return -1.0
    n = row[3]
    x = (q[row[2]] + math.pi) / (2.0 * math.pi)
    x -= math.floor(x)
    k = min(int(x * n), n - 1)
    return row[TABLE0 + k] * 1e-9


@nb.njit(cache=True)
def table_interval(qa, qb, row):
    """The table's smallest bound [m] over the cells its joint sweeps along qa -> qb (-1
    without a table): a positive value proves the pair that far apart along the whole edge."""
    if row.shape[0] < 4 or row[2] < 0 or row[8] >= 0:
        return -1.0  # no table, or one with a residual sphere (it moves along the edge)
    return table_min(qa, qb, row)


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def residual_bound(row, W, P, joint, local, c_first, b_first, coarse0, bound0, best):
    """min(best, cover bound of the distance between a pair row's residual sphere and the
    other body of the pair); needs that body's coarse and bounding spheres placed in W."""
    h = row[4]
    other = row[1] if h == row[0] else row[0]
    M = P[joint[bound0 + h]]
    x, y, z = row[5] * 1e-9, row[6] * 1e-9, row[7] * 1e-9
    cx = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
    cy = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
    cz = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
    r = row[8] * 1e-9
    k = bound0 + other
    if (
        math.sqrt((W[k, 0] - cx) ** 2 + (W[k, 1] - cy) ** 2 + (W[k, 2] - cz) ** 2) - r - W[k, 3]
        >= best
    ):
        return best
    for c in range(b_first[other], b_first[other + 1]):
        s = coarse0 + c
        if (
            math.sqrt((W[s, 0] - cx) ** 2 + (W[s, 1] - cy) ** 2 + (W[s, 2] - cz) ** 2) - r - W[s, 3]
            >= best
        ):
            continue
        _fine(W, P, joint, local, c_first, coarse0, c)
        for f in range(c_first[c], c_first[c + 1]):
            d = math.sqrt((W[f, 0] - cx) ** 2 + (W[f, 1] - cy) ** 2 + (W[f, 2] - cz) ** 2)
            d = d - r - W[f, 3]
            if d < best:
                best = d
                if best <= 0.0:
                    return best
    return best


@nb.njit(cache=True, inline="always")
def has_table(pairs, p):
    """Pair row p has a clearance table (checked before calling :func:`pair_bound`, whose
    call costs more than the look-up: most pairs have none)."""
    return pairs.shape[1] > 3 and pairs[p, 2] >= 0


@nb.njit(cache=True)
def pair_bound(q, row, W, P, joint, local, c_first, b_first, coarse0, bound0):
    """A lower bound [m] of a pair's distance at q from its table (and residual sphere);
    -1 without a table. Needs the pair's coarse and bounding spheres placed in W."""
    lb = table_bound(q, row)
    if lb > 0.0 and row.shape[0] > 8 and row[8] >= 0:
        lb = residual_bound(row, W, P, joint, local, c_first, b_first, coarse0, bound0, lb)
    return lb


@nb.njit(cache=True)
def prefix_frames(q, C, out):
    """out[j] = P_j(q) (joint j's prefix frame in B), out[0] = identity. C: (dof+1, 4, 4)."""
    dof = q.shape[0]
    for r in range(4):
        for k in range(4):
            out[0, r, k] = 1.0 if r == k else 0.0
    M = C[0].copy()
    N = np.empty((4, 4))
    for j in range(dof):
        c = math.cos(q[j])
        s = math.sin(q[j])
        for r in range(4):
            x0 = M[r, 0]
            x1 = M[r, 1]
            M[r, 0] = x0 * c + x1 * s
            M[r, 1] = -x0 * s + x1 * c
        out[j + 1] = M
        if j + 1 < dof:  # M <- M C[j+1] (hand-written: no BLAS call per 4x4 product)
            for r in range(4):
                for k in range(4):
                    N[r, k] = (
                        M[r, 0] * C[j + 1, 0, k]
                        + M[r, 1] * C[j + 1, 1, k]
                        + M[r, 2] * C[j + 1, 2, k]
                        + M[r, 3] * C[j + 1, 3, k]
                    )
            M[:, :] = N


@nb.njit(cache=True)
def point_distance(px, py, pz, t, oinv, prm):
    """Signed distance from a point (in B) to obstacle with type t, X_OB ``oinv``, params."""
    x = oinv[0, 0] * px + oinv[0, 1] * py + oinv[0, 2] * pz + oinv[0, 3]
    y = oinv[1, 0] * px + oinv[1, 1] * py + oinv[1, 2] * pz + oinv[1, 3]
    z = oinv[2, 0] * px + oinv[2, 1] * py + oinv[2, 2] * pz + oinv[2, 3]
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


@nb.njit(cache=True)
def _place(W, P, joint, local, s):
    M = P[joint[s]]
    x, y, z = local[s, 0], local[s, 1], local[s, 2]
    W[s, 0] = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
    W[s, 1] = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
    W[s, 2] = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
    W[s, 3] = local[s, 3]


@nb.njit(cache=True)
def world_spheres(q, C, joint, local, W, P, coarse0):
    """Coarse and bounding sphere centres in B (W rows >= coarse0, from local (S, 4) in their
    prefix frames); fine spheres are placed on demand by :func:`_fine` (W[:, 4] flags a
    coarse sphere whose fine spheres are placed)."""
    prefix_frames(q, C, P)
    for s in range(coarse0, local.shape[0]):
        _place(W, P, joint, local, s)
        W[s, 4] = 0.0


@nb.njit(cache=True)
def _fine(W, P, joint, local, c_first, coarse0, c):
    """Place the fine spheres of coarse sphere c (once per configuration)."""
    if W[coarse0 + c, 4] == 0.0:
        for f in range(c_first[c], c_first[c + 1]):
            _place(W, P, joint, local, f)
        W[coarse0 + c, 4] = 1.0


@nb.njit(cache=True)
def place_all(q, C, joint, local, W, P, coarse0, c_first):
    """Every sphere placed (for callers that read W directly)."""
    world_spheres(q, C, joint, local, W, P, coarse0)
    for c in range(c_first.shape[0] - 1):
        _fine(W, P, joint, local, c_first, coarse0, c)


@nb.njit(cache=True)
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
def _far(W, k, o, ocenter, orad, otype, best):
    """True when bounding sphere k is certainly at least ``best`` from obstacle o (centre test)."""
    if otype[o] == 4:
        return False
    dx = W[k, 0] - ocenter[o, 0]
    dy = W[k, 1] - ocenter[o, 1]
    dz = W[k, 2] - ocenter[o, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - W[k, 3] - orad[o] >= best


@nb.njit(cache=True, inline="always")
def _far_pair(W, ka, kb, best):
    """True when spheres ka and kb are certainly at least ``best`` apart."""
    dx = W[ka, 0] - W[kb, 0]
    dy = W[ka, 1] - W[kb, 1]
    dz = W[ka, 2] - W[kb, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - W[ka, 3] - W[kb, 3] >= best


@nb.njit(cache=True)
def body_obstacle(
    W,
    P,
    joint,
    local,
    b,
    o,
    c_first,
    b_first,
    coarse0,
    bound0,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    best,
):
    """min(best, lower bound of the distance between body b and obstacle o)."""
    k = bound0 + b
    if otype[o] != 4:
        dx = W[k, 0] - ocenter[o, 0]
        dy = W[k, 1] - ocenter[o, 1]
        dz = W[k, 2] - ocenter[o, 2]
        if math.sqrt(dx * dx + dy * dy + dz * dz) - W[k, 3] - orad[o] >= best:
            return best
    if point_distance(W[k, 0], W[k, 1], W[k, 2], otype[o], oinv[o], oparam[o]) - W[k, 3] >= best:
        return best
    for c in range(b_first[b], b_first[b + 1]):
        s = coarse0 + c
        if (
            point_distance(W[s, 0], W[s, 1], W[s, 2], otype[o], oinv[o], oparam[o]) - W[s, 3]
            >= best
        ):
            continue
        _fine(W, P, joint, local, c_first, coarse0, c)
        for f in range(c_first[c], c_first[c + 1]):
            d = point_distance(W[f, 0], W[f, 1], W[f, 2], otype[o], oinv[o], oparam[o]) - W[f, 3]
            if d < best:
                best = d
                if best <= 0.0:
                    return best
    return best


@nb.njit(cache=True)
def body_pair(W, P, joint, local, a, b, c_first, b_first, coarse0, bound0, best, tight):
    """min(best, lower bound of the distance between bodies a and b); stops at contact.

    With ``tight`` > 0 [m], once a sphere pair within ``tight`` is found (the caller only
    needs to know contact from no contact there) the search prunes at contact, and the value
    returned is then some value <= ``tight``: > 0 when free, <= 0 at contact. ``tight`` = 0:
    the plain bound."""
    thr = best
    ka = bound0 + a
    kb = bound0 + b
    if _ss(W, ka, kb) >= thr:
        return best
    for ca in range(b_first[a], b_first[a + 1]):
        sa = coarse0 + ca
        if _apart(W, sa, kb, thr) or _ss(W, sa, kb) >= thr:
            continue
        for cb in range(b_first[b], b_first[b + 1]):
            sb = coarse0 + cb
            if _apart(W, sa, sb, thr) or _ss(W, sa, sb) >= thr:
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


@nb.njit(cache=True)
def body_distances(
    q,
    C,
    joint,
    local,
    c_first,
    b_first,
    coarse0,
    bound0,
    obs_mask,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    pairs,
    cap,
    d_body,
    o_body,
    d_pair,
    W,
    P,
):
    """Lower bounds of each body's distance to the obstacles and of each self pair's distance.

    Distances are capped at ``cap`` [m] and a bound stops improving once it reaches contact
    (<= 0). ``obs_mask`` (B,) False skips a body against obstacles (the fixed base, decided
    once, exactly). Writes d_body (B,), o_body (B,) nearest obstacle (-1 none), d_pair (P,).
    Returns True when every bound is positive (the state is certainly free).
    """
    world_spheres(q, C, joint, local, W, P, coarse0)
    nbody = b_first.shape[0] - 1
    free = True
    for b in range(nbody):
        best = cap
        arg = -1
        if obs_mask[b]:
            for o in range(otype.shape[0]):
                if _far(W, bound0 + b, o, ocenter, orad, otype, best):
                    continue
                d = body_obstacle(
                    W,
                    P,
                    joint,
                    local,
                    b,
                    o,
                    c_first,
                    b_first,
                    coarse0,
                    bound0,
                    otype,
                    oinv,
                    oparam,
                    ocenter,
                    orad,
                    best,
                )
                if d < best:
                    best = d
                    arg = o
                    if best <= 0.0:
                        break
        d_body[b] = best
        o_body[b] = arg
        if best <= 0.0:
            free = False
    for p in range(pairs.shape[0]):
        lb = -1.0
        if has_table(pairs, p):
            lb = pair_bound(q, pairs[p], W, P, joint, local, c_first, b_first, coarse0, bound0)
        if lb >= cap or _far_pair(W, bound0 + pairs[p, 0], bound0 + pairs[p, 1], cap):
            d_pair[p] = cap
            continue
        d = body_pair(W, P, joint, local, pairs[p, 0], pairs[p, 1], c_first, b_first, coarse0,
                      bound0, cap, 0.0)  # fmt: skip
        d = max(d, lb)
        d_pair[p] = d
        if d <= 0.0:
            free = False
    return free


@nb.njit(cache=True)
def state_free(q, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask, otype, oinv,
               oparam, ocenter, orad, pairs, W, P):  # fmt: skip
    """True when the covers (and the pairs' clearance tables) prove q collision-free: the
    verdict of :func:`body_distances` with a zero cap, returned at the first contact (the
    planners' state check; most sampled states collide)."""
    world_spheres(q, C, joint, local, W, P, coarse0)
    nbody = b_first.shape[0] - 1
    for b in range(nbody - 1, -1, -1):  # distal bodies first: they meet obstacles most
        if not obs_mask[b]:
            continue
        for o in range(otype.shape[0]):
            if _far(W, bound0 + b, o, ocenter, orad, otype, 1e-9):
                continue
            d = body_obstacle(W, P, joint, local, b, o, c_first, b_first, coarse0, bound0,
                              otype, oinv, oparam, ocenter, orad, 1e-9)  # fmt: skip
            if d <= 0.0:
                return False
    for p in range(pairs.shape[0]):
        if (
            has_table(pairs, p)
            and pair_bound(q, pairs[p], W, P, joint, local, c_first, b_first, coarse0, bound0) > 0.0
        ):
            continue
        if _far_pair(W, bound0 + pairs[p, 0], bound0 + pairs[p, 1], 1e-9):
            continue
        d = body_pair(W, P, joint, local, pairs[p, 0], pairs[p, 1], c_first, b_first, coarse0,
                      bound0, 1e-9, 0.0)  # fmt: skip
        if d <= 0.0:
            return False
    return True


@nb.njit(cache=True)
def state_bounds(Q, cap, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
                 otype, oinv, oparam, ocenter, orad, pairs, out):  # fmt: skip
    """out[i]: smallest cover bound of state Q[i] over bodies and self pairs, capped at
    ``cap`` [m] (a lower bound of the exact clearance; <= 0: the covers touch)."""
    nbody = b_first.shape[0] - 1
    d_body = np.empty(nbody)
    o_body = np.empty(nbody, np.int64)
    d_pair = np.empty(pairs.shape[0])
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    for i in range(Q.shape[0]):
        body_distances(Q[i], C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
                         otype, oinv, oparam, ocenter, orad, pairs, cap, d_body, o_body,
                         d_pair, W, P)  # fmt: skip
        m = cap
        for b in range(nbody):
            if obs_mask[b] and d_body[b] < m:
                m = d_body[b]
        for p in range(pairs.shape[0]):
            if d_pair[p] < m:
                m = d_pair[p]
        out[i] = m


@nb.njit(cache=True)
def _step_of(d, v, A, S):
    """Largest certified parameter step for bound d [m]: the better of the static bound
    (displacement <= v s) and the local one (displacement <= A (exp(S s) - 1) / S)."""
    if d <= 0.0:
        return d / max(v, 1e-12)
    s1 = d / max(v, 1e-12)
    if A > 1e-12 and S > 1e-12:
        s2 = math.log1p(d * S / A) / S
        if s2 > s1:
            return s2
    elif A <= 1e-12:
        return 1e9
    return s1


@nb.njit(cache=True)
def _cap_of(step, v, A, S):
    """The bound d at which :func:`_step_of` equals ``step`` (larger d cannot limit)."""
    c1 = step * max(v, 1e-12)
    if A > 1e-12 and S > 1e-12:
        c2 = A * math.expm1(step * S) / S
        return min(c1, c2)
    return c1


@nb.njit(cache=True)
def local_rates(W, P, bound0, body_joint, dq, lo, A, S, b):
    """Local motion constants of body b for joints lo+1..J_b (lo = 0: all joints).

    A = sum_i (dist(c_b, axis_i) + R_b) |dq_i| with the bounding sphere (c_b, R_b) and the
    axes at the current configuration, S = sum_i |dq_i|. The distance of any point of b to
    axis i grows by at most the displacement h itself, so h' <= A + S h and, by Gronwall,
    h(s) <= A (exp(S s) - 1) / S over a parameter step s.
    """
    k = bound0 + b
    a = 0.0
    ss = 0.0
    for i in range(lo + 1, body_joint[b] + 1):
        ox = W[k, 0] - P[i, 0, 3]
        oy = W[k, 1] - P[i, 1, 3]
        oz = W[k, 2] - P[i, 2, 3]
        zx = P[i, 0, 2]
        zy = P[i, 1, 2]
        zz = P[i, 2, 2]
        t = ox * zx + oy * zy + oz * zz
        rx = ox - t * zx
        ry = oy - t * zy
        rz = oz - t * zz
        r = math.sqrt(rx * rx + ry * ry + rz * rz) + W[k, 3]
        a += r * dq[i - 1]
        ss += dq[i - 1]
    A[0] = a
    S[0] = ss


@nb.njit(cache=True)
def walk_point(
    q,
    dq,
    v,
    vp,
    max_step,
    C,
    joint,
    local,
    c_first,
    b_first,
    coarse0,
    bound0,
    body_joint,
    obs_mask,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    pairs,
    over_b,
    over_p,
    W,
    P,
    out,
):
    """The certified step from configuration q along an edge qa -> qb (dq = |qb - qa|).

    Every body b (pair p) is free over a parameter step that keeps its displacement (relative
    displacement) below its clearance bound d; two displacement bounds are used, the static
    one ``v s`` (v from :func:`motion_rates`) and the local one of :func:`local_rates`,
    whichever allows more. The step is the minimum over bodies and pairs, at most
    ``max_step``. Bounds are only computed as far as needed (a body whose bound exceeds what
    the current step needs cannot limit). ``over_b`` / ``over_p`` hold exact distances that
    replace the cover bounds (NaN: none).

    out (4,): [step, kind (0 body, 1 pair, -1 none), index, limiting bound [m]].
    """
    world_spheres(q, C, joint, local, W, P, coarse0)
    nbody = b_first.shape[0] - 1
    step = max_step
    kind = -1
    index = -1
    lim = 1e9
    A = np.empty(1)
    S = np.empty(1)
    for b in range(nbody):
        if not obs_mask[b]:
            continue
        local_rates(W, P, bound0, body_joint, dq, 0, A, S, b)
        if not math.isnan(over_b[b]):
            d = over_b[b]
        else:
            cap = _cap_of(step, v[b], A[0], S[0])
            d = cap
            for o in range(otype.shape[0]):
                if _far(W, bound0 + b, o, ocenter, orad, otype, d):
                    continue
                d = body_obstacle(
                    W,
                    P,
                    joint,
                    local,
                    b,
                    o,
                    c_first,
                    b_first,
                    coarse0,
                    bound0,
                    otype,
                    oinv,
                    oparam,
                    ocenter,
                    orad,
                    d,
                )
                if d <= 0.0:
                    break
            if d >= cap:
                continue
        sb = _step_of(d, v[b], A[0], S[0])
        if sb < step:
            step = sb
            kind = 0
            index = b
            lim = d
    for p in range(pairs.shape[0]):
        a_ = pairs[p, 0]
        b_ = pairs[p, 1]
        if body_joint[a_] > body_joint[b_]:
            a_, b_ = b_, a_
        local_rates(W, P, bound0, body_joint, dq, body_joint[a_], A, S, b_)
        if not math.isnan(over_p[p]):
            d = over_p[p]
        else:
            need = _cap_of(step, vp[p], A[0], S[0])
            cap = min(need, PAIR_CAP)
            lb = -1.0
            if has_table(pairs, p):
                lb = pair_bound(q, pairs[p], W, P, joint, local, c_first, b_first, coarse0, bound0)
            if lb >= need or _far_pair(W, bound0 + pairs[p, 0], bound0 + pairs[p, 1], need):
                continue
            d = body_pair(W, P, joint, local, pairs[p, 0], pairs[p, 1], c_first, b_first, coarse0,
                          bound0, cap, 0.0)  # fmt: skip
            if d >= need:
                continue
            d = max(min(d, cap), lb)  # a search limited to PAIR_CAP still gives a lower bound
        sp = _step_of(d, vp[p], A[0], S[0])
        if sp < step:
            step = sp
            kind = 1
            index = p
            lim = d
    out[0] = step
    out[1] = kind
    out[2] = index
    out[3] = lim


@nb.njit(cache=True)
def walk_edge(
    qa,
    qb,
    rates,
    pair_rates,
    C,
    joint,
    local,
    c_first,
    b_first,
    coarse0,
    bound0,
    body_joint,
    obs_mask,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    pairs,
    min_step_clearance,
    max_steps,
    result,
):
    """Certify the straight segment qa -> qb with the covers, walking from both ends.

    At a checked configuration q(t), every q(t') with |t' - t| <= step is collision-free,
    where step = min(d_b / v_b, d_ab / v_ab) (see :func:`walk_point`);
    v_b = sum_j rates[b, j] |qb_j - qa_j| bounds how far any point of body b moves per unit t
    and v_ab = sum_j pair_rates[p, j] |dq_j| how far a pair's points move relative to each
    other. The walk advances by that step from each end until the certified intervals meet.

    result (4,): [status, t_a, t_b, smallest limiting bound]; status 0 certified, 1 stuck (the
    limiting bound is below ``min_step_clearance`` [m]: the exact check must decide), 2 too
    many steps.
    """
    nbody = b_first.shape[0] - 1
    npair = pairs.shape[0]
    dq = np.abs(qb - qa)
    v = rates @ dq
    vp = pair_rates @ dq
    over_b = np.full(nbody, np.nan)
    over_p = np.full(npair, np.nan)
    for p in range(npair):  # pairs their tables keep apart along the whole edge
        if table_interval(qa, qb, pairs[p]) > 0.0:
            over_p[p] = 1e9
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    out = np.empty(4)
    q = np.empty(qa.shape[0])
    ta = 0.0
    tb = 1.0
    clear = 1e9
    side = 0
    for _ in range(max_steps):
        t = ta if side == 0 else tb
        for j in range(qa.shape[0]):
            q[j] = qa[j] + t * (qb[j] - qa[j])
        walk_point(
            q,
            dq,
            v,
            vp,
            tb - ta + 1e-9,
            C,
            joint,
            local,
            c_first,
            b_first,
            coarse0,
            bound0,
            body_joint,
            obs_mask,
            otype,
            oinv,
            oparam,
            ocenter,
            orad,
            pairs,
            over_b,
            over_p,
            W,
            P,
            out,
        )
        if out[1] >= 0:
            clear = min(clear, out[3])
            if out[3] < min_step_clearance:
                result[0] = 1.0
                result[1] = ta
                result[2] = tb
                result[3] = clear
                return
        if side == 0:
            ta = ta + out[0]
        else:
            tb = tb - out[0]
        if ta >= tb:
            result[0] = 0.0
            result[1] = ta
            result[2] = tb
            result[3] = clear
            return
        side = 1 - side
    result[0] = 2.0
    result[1] = ta
    result[2] = tb
    result[3] = clear


@nb.njit(cache=True)
def bound_matrix(
    q,
    C,
    joint,
    local,
    c_first,
    b_first,
    coarse0,
    bound0,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    pairs,
    M,
    D,
    cap,
):
    """Lower-bound tables capped at ``cap`` [m]: M (B, O) body-obstacle, D (P,) self pairs
    (with a tiny cap, the entries <= 0 are exactly the pairs the screen cannot clear)."""
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    world_spheres(q, C, joint, local, W, P, coarse0)
    nbody = b_first.shape[0] - 1
    for b in range(nbody):
        for o in range(otype.shape[0]):
            M[b, o] = body_obstacle(
                W,
                P,
                joint,
                local,
                b,
                o,
                c_first,
                b_first,
                coarse0,
                bound0,
                otype,
                oinv,
                oparam,
                ocenter,
                orad,
                cap,
            )
    for p in range(pairs.shape[0]):
        D[p] = body_pair(W, P, joint, local, pairs[p, 0], pairs[p, 1], c_first, b_first, coarse0,
                         bound0, cap, 0.0)  # fmt: skip


@nb.njit(cache=True)
def body_row(
    q,
    C,
    joint,
    local,
    c_first,
    b_first,
    coarse0,
    bound0,
    otype,
    oinv,
    oparam,
    ocenter,
    orad,
    b,
    cap,
    out,
):
    """out (O,): lower bounds of body b's distance to every obstacle (capped at ``cap``)."""
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    world_spheres(q, C, joint, local, W, P, coarse0)
    for o in range(otype.shape[0]):
        out[o] = body_obstacle(
            W,
            P,
            joint,
            local,
            b,
            o,
            c_first,
            b_first,
            coarse0,
            bound0,
            otype,
            oinv,
            oparam,
            ocenter,
            orad,
            cap,
        )

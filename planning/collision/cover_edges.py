"""Edges certified by the cover spheres alone, in numba (the edge check of the spheres planner).

An edge qa -> qb is split into items, each body against the obstacles and each self pair, that
are certified separately: item x moves by at most v_x [m] per unit of the edge parameter (the
motion rates of :func:`planning.collision.robot.motion_rates`), so a configuration where its
cover bound is d > 0 clears x over a parameter interval of half-width d / v_x. Since the
covers contain the exact geometry, an edge every item of which is cleared over [0, 1] is
collision-free against the exact geometry, without any exact (FCL) call.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from arm.numba_cache import refresh
from planning.collision import kernels as K
from planning.collision import walk as WK

refresh(__file__, [K.__file__, WK.__file__])  # recompile when the kernels change (see _numba_cache)

MARGIN = 0.08  # [m] largest displacement of an item within half its sample spacing
# [m] the searches of a walk stop at this bound: a walk then takes more steps (each clears at
# most WALK_CAP / v) but each costs far less than one searching to the whole remaining
# interval's need (up to 2 MARGIN); 600 random 1 rad edges of a bookshelf scene, same
# verdicts: 515 us per edge uncapped, 492 at 0.02, 344-380 at 0.01, 327-339 at 0.005-0.0035
WALK_CAP = 0.01


@nb.njit(cache=True)
def bisection_order(n, order):
    """order[0..n]: 0, n, then the midpoints of ever finer halves (every index once)."""
    order[0] = 0
    if n == 0:
        return
    order[1] = n
    m = 2
    lo = np.empty(2 * n + 2, np.int64)  # interval queue: at most 2 n - 1 intervals
    hi = np.empty(2 * n + 2, np.int64)
    lo[0] = 0
    hi[0] = n
    head = 0
    tail = 1
    while head < tail:
        a = lo[head]
        b = hi[head]
        head += 1
        if b - a < 2:
            continue
        c = (a + b) // 2
        order[m] = c
        m += 1
        lo[tail] = a
        hi[tail] = c
        tail += 1
        lo[tail] = c
        hi[tail] = b
        tail += 1


@nb.njit(cache=True, _nrt=False)
def item_bound(q, x, cap, m, core, W, P):
    """Cover bound [m] of one item at q, capped at ``cap``: item x < B is body x against every
    obstacle, item B + p is self pair p. Only that item's spheres are placed."""
    cov = m.covers
    K.prefix_frames(q, m.bodies.C, P)
    nbody = cov.b_first.shape[0] - 1
    if x < nbody:
        K.place_body(W, P, cov, x)
        return K.body_obstacles(W, P, m, x, cap, 0.0)[0]
    p = x - nbody
    K.place_body(W, P, cov, m.pairs[p, 0])
    K.place_body(W, P, cov, m.pairs[p, 1])
    return K.pair_clearance(q, m, p, W, P, cap, cap, 0.0, core[p])


@nb.njit(cache=True)
def item_walk(qa, qb, t0, t1, x, v, max_steps, m, core, W, P, q):
    """Certify item x over the parameter interval [t0, t1] of qa -> qb, walking from both
    ends: at t with cover bound d > 0 (searched up to ``WALK_CAP``) the item is free over
    the step of :func:`planning.collision.walk.step_of`, the better of d / v (v [m] bounding
    its (relative) displacement per unit t) and the local bound of
    :func:`planning.collision.walk.local_rates` at t. Returns the number of checks (> 0)
    when certified, or -1 (contact, or more than ``max_steps`` checks)."""
    cov = m.covers
    nbody = cov.b_first.shape[0] - 1
    if x < nbody:
        body, lo = x, 0
    else:
        lo, body = WK.pair_outer(m.bodies.body_joint, m.pairs[x - nbody, 0], m.pairs[x - nbody, 1])
    dq = np.abs(qb - qa)
    ta = t0
    tb = t1
    side = 0
    vv = max(v, 1e-12)
    for k in range(max_steps):
        WK.lerp(qa, qb, ta if side == 0 else tb, q)
        # a bound this large certifies the rest; searches stop at WALK_CAP (smaller steps,
        # far cheaper checks)
        need = min((tb - ta) * vv * 1.001 + 1e-12, WALK_CAP)
        d = item_bound(q, x, need, m, core, W, P)
        if d <= 0.0:
            return -1
        A, S = WK.local_rates(
            W, P, cov.bound0, m.bodies.body_joint, dq, lo, body
        )  # item_bound placed it
        step = WK.step_of(d, vv, A, S)
        if side == 0:
            ta += step
        else:
            tb -= step
        if ta >= tb:
            return k + 1
        side = 1 - side
    return -1


@nb.njit(cache=True, _nrt=False)
def item_distances(q, m, mask, idx, cnt, core, cap_b, cap_p, tight_b, tight_p, d_body, d_pair,
                   W, P):  # fmt: skip
    """Cover bounds of the bodies in ``mask`` (against every obstacle) and of the pairs
    ``pairs[idx[:cnt]]``, each capped at its own cap (cap_b (B,), cap_p (cnt,) [m]; d_pair
    (cnt,) in the order of idx; ``core`` see :func:`planning.collision.kernels.
    pair_clearance`): a search stops at its cap, so items far from everything cost little.
    An item found within its ``tight_b`` / ``tight_p`` [m] (half its sample spacing times its
    rate: it will be walked) is only searched for contact further, and its value is then not
    a bound but some value in (0, tight] (see :func:`planning.collision.kernels.
    body_obstacle`). Returns False at the first item whose covers touch (the rest is then
    left unset)."""
    cov = m.covers
    K.world_spheres(q, m.bodies.C, cov, W, P)
    for b in range(cov.b_first.shape[0] - 1):
        if not mask[b]:
            continue
        if K.body_far(W, m, b, cap_b[b]):
            d_body[b] = cap_b[b]
            continue
        best = K.body_obstacles(W, P, m, b, cap_b[b], tight_b[b])[0]
        if best <= 0.0:
            return False
        d_body[b] = best
    for k in range(cnt):
        p = idx[k]
        if not core[p] and K.pair_far(W, cov, m.pairs, p, cap_p[k]):
            d_pair[k] = cap_p[k]
            continue
        d = K.pair_clearance(q, m, p, W, P, cap_p[k], cap_p[k], tight_p[k], core[p])
        if d <= 0.0:
            return False
        d_pair[k] = d
    return True


@nb.njit(cache=True, _nrt=False)
def _level(v):
    """Smallest L with 2**L >= v / (2 MARGIN): item grid 2**-L keeps v h / 2 <= MARGIN."""
    L = 0
    while L < 30 and 2.0**L * 2.0 * MARGIN < v:
        L += 1
    return L


@nb.njit(cache=True)
def edge_free(qa, qb, m, max_steps, stats):
    """True when the covers certify the segment qa -> qb.

    Each item (a body against the obstacles, or a self pair) x moves by at most v_x [m] per
    unit parameter (v from the motion rates) and is sampled on its own dyadic grid
    t = k / 2**L_x, fine enough that v_x h_x / 2 <= ``MARGIN`` (h_x = 2**-L_x): a sample
    whose cover bound of x exceeds v_x h_x / 2 clears x for every t within h_x / 2 of it,
    so all samples passing certify x over [0, 1]. Slow items (a pair moved only by the
    wrist, the upper arm) need few samples. The grids are nested, so the samples are visited
    level by level (bisection order: ends, midpoint, quarters, ...) and each is checked for
    the items whose grid holds it; the edge is rejected at the first sample whose covers
    touch (most failing edges stop after a few samples). A sample that clears item x by
    less than its half spacing is kept, and afterwards x alone is certified over
    [t - h_x/2, t + h_x/2] by :func:`item_walk` (at most ``max_steps`` checks; 0 rejects such
    edges). Bodies and pairs are independent, so the edge is free when every item is free
    over [0, 1]. A pair whose clearance table (:mod:`planning.collision.pair_tables`) is
    positive over every cell its joint sweeps is free along the whole edge and is not
    sampled; elsewhere a positive table bound raises the pair's cover bound.
    stats[0..3] count sample checks, edges, edges walked and walk checks.
    """
    cov = m.covers
    pairs = m.pairs
    dof = qa.shape[0]
    nbody = cov.b_first.shape[0] - 1
    dq = np.abs(qb - qa)
    v = m.bodies.rates @ dq
    vp = m.bodies.pair_rates @ dq
    Lb = np.zeros(nbody, np.int64)
    Lmax = 0
    for b in range(nbody):
        if m.bodies.obs_mask[b]:
            Lb[b] = _level(v[b])
            Lmax = max(Lmax, Lb[b])
    Lp = np.empty(pairs.shape[0], np.int64)
    keep = np.empty(pairs.shape[0], np.int64)  # pairs their tables do not clear edge-wide
    core = np.zeros(pairs.shape[0], np.bool_)  # ... of which only the residual sphere can meet
    npair = 0
    for p in range(pairs.shape[0]):
        Lp[p] = _level(vp[p])
        if K.table_min(qa, qb, pairs[p]) > 0.0:
            if pairs.shape[1] <= 8 or pairs[p, 8] < 0:
                continue
            core[p] = True
        keep[npair] = p
        npair += 1
        Lmax = max(Lmax, Lp[p])
    perm = keep[:npair][np.argsort(-Lp[keep[:npair]], kind="mergesort")]  # finest first
    cap_ps = np.empty(npair)  # a bound above half the item's spacing times v clears it
    for k in range(npair):
        cap_ps[k] = 0.5 * 2.0 ** -Lp[perm[k]] * vp[perm[k]] * 1.001 + 1e-12
    cap_b = np.empty(nbody)
    for b in range(nbody):
        cap_b[b] = 0.5 * 2.0 ** -Lb[b] * v[b] * 1.001 + 1e-12
    # an item within half its spacing times its rate is walked (the tests below, same
    # expressions): its samples need only look for contact beyond that
    tight_p = np.empty(npair)
    for k in range(npair):
        tight_p[k] = 0.5 * 2.0 ** -Lp[perm[k]] * vp[perm[k]]
    tight_b = np.empty(nbody)
    for b in range(nbody):
        tight_b[b] = 0.5 * 2.0 ** -Lb[b] * v[b]
    stats[1] += 1
    d_body = np.empty(nbody)
    d_pair = np.empty(npair)
    W = np.empty((cov.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    q = np.empty(dof)
    mask = np.empty(nbody, np.bool_)
    N = 2**Lmax
    room = 256
    tight_x = np.empty(room, np.int64)
    tight_t = np.empty(room)
    nt = 0
    walked = False
    for level in range(Lmax + 1):
        for b in range(nbody):
            mask[b] = m.bodies.obs_mask[b] and Lb[b] >= level
        cnt = 0
        while cnt < npair and Lp[perm[cnt]] >= level:
            cnt += 1
        if level == 0:
            first, stride = 0, N
        else:
            first, stride = N >> level, N >> (level - 1)
        for i in range(first, N + 1, stride):
            t = i / N
            WK.lerp(qa, qb, t, q)
            stats[0] += 1
            if not item_distances(q, m, mask, perm, cnt, core, cap_b, cap_ps, tight_b, tight_p,
                                  d_body, d_pair, W, P):  # fmt: skip
                return False
            for x in range(nbody + cnt):
                if x < nbody:
                    if not mask[x]:
                        continue
                    d = d_body[x]
                    vx = v[x]
                    hx = 2.0 ** -Lb[x]
                    item = x
                    tight = tight_b[x]
                else:
                    d = d_pair[x - nbody]
                    item = nbody + perm[x - nbody]
                    vx = vp[perm[x - nbody]]
                    hx = 2.0 ** -Lp[perm[x - nbody]]
                    tight = tight_p[x - nbody]
                if d <= 0.0:
                    return False
                if d > tight:  # clear over its half spacing; else walked below
                    continue
                if max_steps <= 0:
                    return False
                if nt < room:
                    tight_x[nt] = item
                    tight_t[nt] = t
                    nt += 1
                    continue
                walked = True  # no room left: walk it now
                k = item_walk(qa, qb, max(0.0, t - 0.5 * hx), min(1.0, t + 0.5 * hx), item,
                              vx, max_steps, m, core, W, P, q)  # fmt: skip
                if k < 0:
                    return False
                stats[3] += k
                WK.lerp(qa, qb, t, q)  # item_walk used q: restore this sample
    if nt == 0 and not walked:
        return True
    stats[2] += 1
    for k in range(nt):
        x = tight_x[k]
        t = tight_t[k]
        if x < nbody:
            vx = v[x]
            hx = 2.0 ** -Lb[x]
        else:
            vx = vp[x - nbody]
            hx = 2.0 ** -Lp[x - nbody]
        c = item_walk(qa, qb, max(0.0, t - 0.5 * hx), min(1.0, t + 0.5 * hx), x, vx,
                      max_steps, m, core, W, P, q)  # fmt: skip
        if c < 0:
            return False
        stats[3] += c
    return True


@nb.njit(cache=True)
def edges_free(QA, QB, m, max_steps, out, stats):
    """out[i] = :func:`edge_free` of the segment QA[i] -> QB[i] (N, dof), a batch in one call."""
    for i in range(QA.shape[0]):
        out[i] = edge_free(QA[i], QB[i], m, max_steps, stats)

"""Sphere-certified RRT-Connect and shortcutting in numba (the ``spheres`` planner).

Every state and every edge is decided inside compiled loops by the cover spheres of
:mod:`planning.collision.kernels` (which contain the exact geometry): a state is accepted when
every cover bound is positive, an edge when :func:`edge_free` certifies it (each checked
configuration clears a parameter interval whose motion bound stays below its cover clearance,
and the intervals cover the edge). An accepted edge is therefore collision-free against the
exact geometry without any FCL call; where the covers are too coarse (a bound of 0) the edge
is rejected. Ends that the covers cannot clear are first moved out by
:mod:`planning.collision.escape` (exactly certified short edges).

Search and shortcutting run as a few compiled calls (chunks of iterations between deadline
checks); numba's generator is seeded once per call sequence, so the same seed gives the same
path.
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

from planning.collision import kernels as K

MARGIN = 0.02  # [m] inflation of the fixed-resolution edge samples
NSTAT = 4  # stats slots: states checked, edges checked, edges walked, item checks in walks


@nb.njit(cache=True)
def state_free(q, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask, otype,
               oinv, oparam, ocenter, orad, pairs, d_body, o_body, d_pair, W, P):  # fmt: skip
    return K.body_distances(q, C, joint, local, c_first, b_first, coarse0, bound0,
                            obs_mask, otype, oinv, oparam, ocenter, orad, pairs, 1e-9,
                            d_body, o_body, d_pair, W, P)  # fmt: skip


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
        K.body_distances(Q[i], C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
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


@nb.njit(cache=True)
def place_body(W, P, joint, local, b_first, coarse0, bound0, b):
    """Place body b's bounding and coarse spheres at the frames P (fine ones on demand)."""
    K._place(W, P, joint, local, bound0 + b)
    for c in range(b_first[b], b_first[b + 1]):
        K._place(W, P, joint, local, coarse0 + c)
        W[coarse0 + c, 4] = 0.0


@nb.njit(cache=True)
def item_bound(q, x, cap, C, joint, local, c_first, b_first, coarse0, bound0, otype, oinv,
               oparam, ocenter, orad, pairs, W, P):  # fmt: skip
    """Cover bound [m] of one item at q, capped at ``cap``: item x < B is body x against every
    obstacle, item B + p is self pair p. Only that item's spheres are placed."""
    K.prefix_frames(q, C, P)
    nbody = b_first.shape[0] - 1
    if x < nbody:
        place_body(W, P, joint, local, b_first, coarse0, bound0, x)
        best = cap
        for o in range(otype.shape[0]):
            if K._far(W, bound0 + x, o, ocenter, orad, otype, best):
                continue
            best = K.body_obstacle(W, P, joint, local, x, o, c_first, b_first, coarse0,
                                   bound0, otype, oinv, oparam, ocenter, orad,
                                   best)  # fmt: skip
            if best <= 0.0:
                break
        return best
    p = x - nbody
    a = pairs[p, 0]
    b = pairs[p, 1]
    place_body(W, P, joint, local, b_first, coarse0, bound0, a)
    place_body(W, P, joint, local, b_first, coarse0, bound0, b)
    return K.body_pair(W, P, joint, local, a, b, c_first, b_first, coarse0, bound0, cap)


@nb.njit(cache=True)
def item_walk(qa, qb, t0, t1, x, v, max_steps, C, joint, local, c_first, b_first, coarse0,
              bound0, otype, oinv, oparam, ocenter, orad, pairs, W, P, q):  # fmt: skip
    """Certify item x over the parameter interval [t0, t1] of qa -> qb, walking from both
    ends: at t with cover bound d > 0 the item is free for |t' - t| <= d / v, v [m] bounding
    its (relative) displacement per unit t. Returns the number of checks (> 0) when
    certified, or -1 (contact, or more than ``max_steps`` checks)."""
    ta = t0
    tb = t1
    side = 0
    vv = max(v, 1e-12)
    for k in range(max_steps):
        t = ta if side == 0 else tb
        for j in range(qa.shape[0]):
            q[j] = qa[j] + t * (qb[j] - qa[j])
        need = (tb - ta) * vv * 1.001 + 1e-12  # a bound this large certifies the rest
        d = item_bound(q, x, need, C, joint, local, c_first, b_first, coarse0, bound0,
                       otype, oinv, oparam, ocenter, orad, pairs, W, P)  # fmt: skip
        if d <= 0.0:
            return -1
        if side == 0:
            ta += d / vv
        else:
            tb -= d / vv
        if ta >= tb:
            return k + 1
        side = 1 - side
    return -1


@nb.njit(cache=True)
def item_distances(q, C, joint, local, c_first, b_first, coarse0, bound0, mask, otype, oinv,
                   oparam, ocenter, orad, pairs, cap_b, cap_p, d_body, d_pair, W, P):  # fmt: skip
    """Cover bounds of the bodies in ``mask`` (against every obstacle) and of ``pairs``, each
    capped at its own cap (cap_b (B,), cap_p (len(pairs),) [m]): a search stops at its cap,
    so items far from everything cost little. Returns False at the first item whose covers
    touch (the rest is then left unset)."""
    K.world_spheres(q, C, joint, local, W, P, coarse0)
    nbody = b_first.shape[0] - 1
    for b in range(nbody):
        if not mask[b]:
            continue
        best = cap_b[b]
        for o in range(otype.shape[0]):
            if K._far(W, bound0 + b, o, ocenter, orad, otype, best):
                continue
            best = K.body_obstacle(W, P, joint, local, b, o, c_first, b_first, coarse0,
                                   bound0, otype, oinv, oparam, ocenter, orad,
                                   best)  # fmt: skip
            if best <= 0.0:
                return False
        d_body[b] = best
    for p in range(pairs.shape[0]):
        cap = cap_p[p]
        if K._far_pair(W, bound0 + pairs[p, 0], bound0 + pairs[p, 1], cap):
            d_pair[p] = cap
            continue
        d = K.body_pair(W, P, joint, local, pairs[p, 0], pairs[p, 1], c_first, b_first,
                        coarse0, bound0, cap)  # fmt: skip
        if d <= 0.0:
            return False
        d_pair[p] = d
    return True


@nb.njit(cache=True)
def _level(v):
    """Smallest L with 2**L >= v / (2 MARGIN): item grid 2**-L keeps v h / 2 <= MARGIN."""
    L = 0
    while L < 30 and 2.0**L * 2.0 * MARGIN < v:
        L += 1
    return L


@nb.njit(cache=True)
def edge_free(qa, qb, rates, pair_rates, C, joint, local, c_first, b_first, coarse0,
              bound0, body_joint, obs_mask, otype, oinv, oparam, ocenter, orad, pairs,
              max_steps, res, stats):  # fmt: skip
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
    over [0, 1]. stats[0..3] count sample checks, edges, edges walked and walk checks.
    """
    dof = qa.shape[0]
    nbody = b_first.shape[0] - 1
    npair = pairs.shape[0]
    dq = np.abs(qb - qa)
    v = rates @ dq
    vp = pair_rates @ dq
    Lb = np.zeros(nbody, np.int64)
    Lmax = 0
    for b in range(nbody):
        if obs_mask[b]:
            Lb[b] = _level(v[b])
            Lmax = max(Lmax, Lb[b])
    Lp = np.empty(npair, np.int64)
    for p in range(npair):
        Lp[p] = _level(vp[p])
        Lmax = max(Lmax, Lp[p])
    perm = np.argsort(-Lp, kind="mergesort")  # pairs by level, finest first
    ps = np.empty((npair, 2), np.int64)
    cap_ps = np.empty(npair)  # a bound above half the item's spacing times v clears it
    for k in range(npair):
        ps[k] = pairs[perm[k]]
        cap_ps[k] = 0.5 * 2.0 ** -Lp[perm[k]] * vp[perm[k]] * 1.001 + 1e-12
    cap_b = np.empty(nbody)
    for b in range(nbody):
        cap_b[b] = 0.5 * 2.0 ** -Lb[b] * v[b] * 1.001 + 1e-12
    stats[1] += 1
    d_body = np.empty(nbody)
    d_pair = np.empty(npair)
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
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
            mask[b] = obs_mask[b] and Lb[b] >= level
        cnt = 0
        while cnt < npair and Lp[perm[cnt]] >= level:
            cnt += 1
        if level == 0:
            first, stride = 0, N
        else:
            first, stride = N >> level, N >> (level - 1)
        for i in range(first, N + 1, stride):
            t = i / N
            for j in range(dof):
                q[j] = qa[j] + t * (qb[j] - qa[j])
            stats[0] += 1
            if not item_distances(q, C, joint, local, c_first, b_first, coarse0, bound0,
                                  mask, otype, oinv, oparam, ocenter, orad, ps[:cnt], cap_b,
                                  cap_ps[:cnt], d_body, d_pair, W, P):  # fmt: skip
                return False
            for x in range(nbody + cnt):
                if x < nbody:
                    if not mask[x]:
                        continue
                    d = d_body[x]
                    vx = v[x]
                    hx = 2.0 ** -Lb[x]
                    item = x
                else:
                    d = d_pair[x - nbody]
                    item = nbody + perm[x - nbody]
                    vx = vp[perm[x - nbody]]
                    hx = 2.0 ** -Lp[perm[x - nbody]]
                if d <= 0.0:
                    return False
                if d > 0.5 * hx * vx:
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
                              vx, max_steps, C, joint, local, c_first, b_first, coarse0,
                              bound0, otype, oinv, oparam, ocenter, orad, pairs, W, P,
                              q)  # fmt: skip
                if k < 0:
                    return False
                stats[3] += k
                for j in range(dof):  # item_walk used q: restore this sample
                    q[j] = qa[j] + t * (qb[j] - qa[j])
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
                      max_steps, C, joint, local, c_first, b_first, coarse0, bound0, otype,
                      oinv, oparam, ocenter, orad, pairs, W, P, q)  # fmt: skip
        if c < 0:
            return False
        stats[3] += c
    return True


@nb.njit(cache=True)
def nearest(T, n, q):
    best = 1e300
    arg = 0
    for i in range(n):
        d = 0.0
        for j in range(q.shape[0]):
            e = T[i, j] - q[j]
            d += e * e
        if d < best:
            best = d
            arg = i
    return arg


@nb.njit(cache=True)
def rrtc_run(T, par, counts, lo, hi, step, iters, seed, max_steps, rates, pair_rates, C,
             joint, local, c_first, b_first, coarse0, bound0, body_joint, obs_mask, otype,
             oinv, oparam, ocenter, orad, pairs, stats):  # fmt: skip
    """Run up to ``iters`` RRT-Connect iterations on trees T[0] (start) and T[1] (goals).

    T (2, N, dof) nodes, par (2, N) parent index (-1 roots), counts (4,): node counts of
    both trees, the side to extend next, and the solved flag; on success counts[3] = 1 and
    the meeting nodes are returned as (a, b) (node of T[0], node of T[1]). ``seed`` >= 0
    reseeds numba's generator and first tries the direct edge from the start root to each
    goal root (first call only, so chunked runs stay reproducible). stats (NSTAT,) counts.
    """
    dof = lo.shape[0]
    res = np.empty(4)
    if seed >= 0:
        np.random.seed(seed)
        for g in range(counts[1]):
            if par[1, g] == -1 and edge_free(T[0, 0], T[1, g], rates, pair_rates, C, joint,
                                             local, c_first, b_first, coarse0, bound0,
                                             body_joint, obs_mask, otype, oinv, oparam,
                                             ocenter, orad, pairs, max_steps, res,
                                             stats):  # fmt: skip
                counts[3] = 1
                return 0, g
    nbody = b_first.shape[0] - 1
    d_body = np.empty(nbody)
    o_body = np.empty(nbody, np.int64)
    d_pair = np.empty(pairs.shape[0])
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    qr = np.empty(dof)
    qn = np.empty(dof)
    cap = T.shape[1]
    for _ in range(iters):
        a = counts[2]
        b = 1 - a
        if counts[0] >= cap - 1 or counts[1] >= cap - 1:
            return -2, -2
        for j in range(dof):
            qr[j] = lo[j] + np.random.random() * (hi[j] - lo[j])
        # extend tree a one step toward qr
        i = nearest(T[a], counts[a], qr)
        d = 0.0
        for j in range(dof):
            d += (qr[j] - T[a, i, j]) ** 2
        d = math.sqrt(d)
        s = 1.0 if d <= step else step / d
        for j in range(dof):
            qn[j] = T[a, i, j] + s * (qr[j] - T[a, i, j])
        counts[2] = b
        stats[0] += 1
        if not state_free(qn, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
                          otype, oinv, oparam, ocenter, orad, pairs, d_body, o_body, d_pair,
                          W, P):  # fmt: skip
            continue
        if not edge_free(T[a, i], qn, rates, pair_rates, C, joint, local, c_first, b_first,
                         coarse0, bound0, body_joint, obs_mask, otype, oinv, oparam,
                         ocenter, orad, pairs, max_steps, res, stats):  # fmt: skip
            continue
        na = counts[a]
        T[a, na] = qn
        par[a, na] = i
        counts[a] = na + 1
        # connect tree b toward qn
        k = nearest(T[b], counts[b], qn)
        while True:
            d = 0.0
            for j in range(dof):
                d += (qn[j] - T[b, k, j]) ** 2
            d = math.sqrt(d)
            reach = d <= step
            s = 1.0 if reach else step / d
            for j in range(dof):
                qr[j] = T[b, k, j] + s * (qn[j] - T[b, k, j])
            if not reach:
                stats[0] += 1
                if not state_free(qr, C, joint, local, c_first, b_first, coarse0, bound0,
                                  obs_mask, otype, oinv, oparam, ocenter, orad, pairs,
                                  d_body, o_body, d_pair, W, P):  # fmt: skip
                    break
            if not edge_free(T[b, k], qr, rates, pair_rates, C, joint, local, c_first,
                             b_first, coarse0, bound0, body_joint, obs_mask, otype, oinv,
                             oparam, ocenter, orad, pairs, max_steps, res,
                             stats):  # fmt: skip
                break
            if reach:
                counts[3] = 1
                return (na, k) if a == 0 else (k, na)
            nb_ = counts[b]
            if nb_ >= cap - 1:
                return -2, -2
            T[b, nb_] = qr
            par[b, nb_] = k
            counts[b] = nb_ + 1
            k = nb_
    return -1, -1


@nb.njit(cache=True)
def greedy_shortcut(path, n, max_steps, rates, pair_rates, C, joint, local, c_first, b_first,
                    coarse0, bound0, body_joint, obs_mask, otype, oinv, oparam, ocenter,
                    orad, pairs, stats):  # fmt: skip
    """Skip ahead to far visible waypoints: from each kept waypoint i, jump to the farthest of
    i + 1, i + 2, i + 4, ... whose straight edge the covers certify (and to the last
    waypoint when every doubling passed), so mostly short edges are checked (O(K log K)
    instead of O(K^2) long ones). Rewrites path[:m] in place and returns m; consecutive
    waypoints keep their already certified edge."""
    res = np.empty(4)
    m = 1
    i = 0
    while i < n - 1:
        nxt = i + 1
        gap = 2
        while i + gap < n:
            if not edge_free(path[i], path[i + gap], rates, pair_rates, C, joint, local,
                             c_first, b_first, coarse0, bound0, body_joint, obs_mask, otype,
                             oinv, oparam, ocenter, orad, pairs, max_steps, res,
                             stats):  # fmt: skip
                break
            nxt = i + gap
            gap *= 2
        if i + gap >= n and nxt < n - 1 and nxt > i + 1:
            if edge_free(path[i], path[n - 1], rates, pair_rates, C, joint, local, c_first,
                         b_first, coarse0, bound0, body_joint, obs_mask, otype, oinv, oparam,
                         ocenter, orad, pairs, max_steps, res, stats):  # fmt: skip
                nxt = n - 1
        path[m] = path[nxt]
        m += 1
        i = nxt
    return m


@nb.njit(cache=True)
def random_shortcut(path, n, rounds, seed, max_steps, rates, pair_rates, C, joint, local,
                    c_first, b_first, coarse0, bound0, body_joint, obs_mask, otype, oinv,
                    oparam, ocenter, orad, pairs, stats):  # fmt: skip
    """``rounds`` random shortcuts between two points on the path (by arc length); the
    stretch between them is replaced by the straight edge when the covers certify it. Points
    on certified edges split them into certified pieces, so the path stays certified.
    ``seed`` >= 0 reseeds numba's generator. path has room for n + 2 * rounds rows; returns
    the new count."""
    if seed >= 0:
        np.random.seed(seed)
    dof = path.shape[1]
    res = np.empty(4)
    s = np.empty(path.shape[0])
    pa = np.empty(dof)
    pb = np.empty(dof)
    tmp = np.empty_like(path)
    for _ in range(rounds):
        if n < 3:
            break
        s[0] = 0.0
        for k in range(n - 1):
            d = 0.0
            for j in range(dof):
                d += (path[k + 1, j] - path[k, j]) ** 2
            s[k + 1] = s[k] + math.sqrt(d)
        if s[n - 1] <= 0.0:
            break
        x = np.random.random() * s[n - 1]
        y = np.random.random() * s[n - 1]
        if x > y:
            x, y = y, x
        ia = 0
        while ia < n - 2 and s[ia + 1] <= x:
            ia += 1
        ib = ia
        while ib < n - 2 and s[ib + 1] <= y:
            ib += 1
        if ia == ib:
            continue
        la = s[ia + 1] - s[ia]
        lb = s[ib + 1] - s[ib]
        fa = (x - s[ia]) / la if la > 0 else 0.0
        fb = (y - s[ib]) / lb if lb > 0 else 0.0
        for j in range(dof):
            pa[j] = path[ia, j] + fa * (path[ia + 1, j] - path[ia, j])
            pb[j] = path[ib, j] + fb * (path[ib + 1, j] - path[ib, j])
        if not edge_free(pa, pb, rates, pair_rates, C, joint, local, c_first, b_first,
                         coarse0, bound0, body_joint, obs_mask, otype, oinv, oparam,
                         ocenter, orad, pairs, max_steps, res, stats):  # fmt: skip
            continue
        m = 0
        for k in range(ia + 1):
            tmp[m] = path[k]
            m += 1
        if fa > 1e-9:
            tmp[m] = pa
            m += 1
        if fb < 1.0 - 1e-9:
            tmp[m] = pb
            m += 1
        for k in range(ib + 1, n):
            tmp[m] = path[k]
            m += 1
        # drop repeated points
        n = 1
        path[0] = tmp[0]
        for k in range(1, m):
            d = 0.0
            for j in range(dof):
                d += abs(tmp[k, j] - path[n - 1, j])
            if d > 1e-12:
                path[n] = tmp[k]
                n += 1
    return n


def _kernel_args(ch) -> tuple:
    """The packed cover model in the argument order of the edge kernels."""
    return (ch.rates, ch.pair_rates, *ch._geo, ch._body_joint, ch._obs_mask, ch._otype,
            ch._oinv, ch._oparam, ch._ocenter, ch._orad, ch.pairs)  # fmt: skip


def cover_bounds(checker, Q: np.ndarray, cap: float) -> np.ndarray:
    """(N,) smallest cover bound [m] of each state of Q (N, 6), capped at ``cap``."""
    ch = checker
    Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
    out = np.empty(len(Q))
    state_bounds(Q, float(cap), *ch._geo, ch._obs_mask, ch._otype, ch._oinv, ch._oparam,
                 ch._ocenter, ch._orad, ch.pairs, out)  # fmt: skip
    return out


def sphere_rrtc_solve(checker, q_start, goals, *, seed: int, step: float, deadline: float,
                      max_nodes: int = 20000, max_walk: int = 400, chunk: int = 16,
                      stats: np.ndarray | None = None, unstick=None,
                      stuck_after: int = 64):  # fmt: skip
    """RRT-Connect whose states and edges are certified by the cover spheres alone.

    Args:
        checker: CollisionChecker (its packed sphere model is used).
        q_start: (6,) [rad]; goals: (M, 6) [rad], roots of the second tree (the direct edge
            to each is tried first).
        seed: random seed (same seed, same path); step: extension range [rad].
        deadline: ``time.perf_counter()`` value to stop at; checked every ``chunk`` iterations.
        stats: optional (NSTAT,) int64 counters (states, edges, walked edges, sub-intervals).
        unstick: optional ``unstick(q) -> list of q'``: called once, after
            ``stuck_after`` iterations, for each root whose tree has not grown (a pocket the
            covers close); each returned q' must be joined to q by an edge certified
            otherwise (the caller's guarantee) and is added as a child of that root.

    Returns:
        (path (K, 6) or None, goal index or -1, status ``ok`` | ``timeout`` | ``full``). Every
        edge of a returned path passed :func:`edge_free` (certified against the covers, hence
        the exact geometry).
    """
    ch = checker
    dof = ch.arm.dof
    T = np.zeros((2, max_nodes, dof))
    par = np.full((2, max_nodes), -1, np.int64)
    T[0, 0] = q_start
    T[1, : len(goals)] = goals
    counts = np.array([1, len(goals), 0, 0], np.int64)
    lo = np.ascontiguousarray(ch.arm.limits.lower, dtype=float)
    hi = np.ascontiguousarray(ch.arm.limits.upper, dtype=float)
    st = stats if stats is not None else np.zeros(NSTAT, np.int64)
    s = int(seed) & 0x7FFFFFFF
    args = _kernel_args(ch)
    done = 0
    n_goals = len(goals)
    while True:
        a, b = rrtc_run(T, par, counts, lo, hi, float(step), int(chunk), s, int(max_walk),
                        *args, st)  # fmt: skip
        s = -1
        done += chunk
        if unstick is not None and a < 0 and done >= stuck_after:
            _unstick(T, par, counts, n_goals, unstick)
            unstick = None
        if a >= 0:
            break
        if a == -2:
            return None, -1, "full"
        if time.perf_counter() > deadline:
            return None, -1, "timeout"
    left, right = [], []
    i = int(a)
    while i >= 0:
        left.append(T[0, i].copy())
        i = int(par[0, i])
    i = int(b)
    while i >= 0:
        right.append(T[1, i].copy())
        root = i
        i = int(par[1, i])
    path = np.array(left[::-1] + right)
    return path, int(root), "ok"


def _unstick(T, par, counts, n_goals, unstick) -> None:
    """Give each root without children the escapes ``unstick`` finds as children."""
    for tree, roots in ((0, [0]), (1, range(n_goals))):
        for r in roots:
            if (par[tree, : counts[tree]] == r).any():
                continue
            for q in unstick(T[tree, r].copy()):
                n = counts[tree]
                if n >= T.shape[1] - 1:
                    return
                T[tree, n] = q
                par[tree, n] = r
                counts[tree] = n + 1


def sphere_shortcut(checker, path: np.ndarray, *, seed: int, rounds: int, deadline: float,
                    max_walk: int = 400, chunk: int = 8,
                    stats: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Shorten a cover-certified path: the greedy skip-ahead pass, then up to
    ``rounds`` random shortcuts (in chunks between deadline checks), every new edge certified
    by :func:`edge_free`. Same seed, same result (given the same rounds completed)."""
    args = _kernel_args(checker)
    st = stats if stats is not None else np.zeros(NSTAT, np.int64)
    buf = np.zeros((len(path) + 2 * max(rounds, 0) + 2, path.shape[1]))
    buf[: len(path)] = path
    n = greedy_shortcut(buf, len(path), int(max_walk), *args, st)
    s = int(seed) & 0x7FFFFFFF
    done = 0
    while done < rounds and n >= 3 and time.perf_counter() < deadline:
        k = min(chunk, rounds - done)
        n = random_shortcut(buf, n, k, s, int(max_walk), *args, st)
        s = -1
        done += k
    return buf[:n].copy()


def sphere_edge(checker, max_walk: int = 400):
    """``edge(qa, qb) -> bool``: the covers certify the straight segment (no exact call);
    ``max_walk`` adaptive walk steps per tight sub-interval (0: reject such edges)."""
    args = _kernel_args(checker)
    res = np.empty(4)
    st = np.zeros(NSTAT, np.int64)

    def edge(qa: np.ndarray, qb: np.ndarray) -> bool:
        qa = np.ascontiguousarray(qa, dtype=float)
        qb = np.ascontiguousarray(qb, dtype=float)
        return bool(edge_free(qa, qb, *args, int(max_walk), res, st))

    return edge


def warm_up(checker) -> None:
    """Compile (or load from numba's cache) the search kernels outside any timed call."""
    q = np.zeros(checker.arm.dof)
    sphere_edge(checker, 0)(q, q + 1e-3)
    cover_bounds(checker, q[None], 0.01)
    sphere_rrtc_solve(checker, q, q[None] + 1e-3, seed=0, step=0.5, deadline=0.0, chunk=1)
    path = np.array([q, q + 1e-3, q + 2e-3, q + 3e-3])
    sphere_shortcut(checker, path, seed=0, rounds=1, deadline=time.perf_counter() + 1.0)

"""Sphere-certified RRT-Connect in numba (the ``spheres`` planner).

Every state and every edge is decided inside one compiled loop by the cover spheres of
:mod:`planning.collision.kernels` (which contain the exact geometry): a state is accepted when
every cover bound is positive, an edge when :func:`~planning.collision.kernels.walk_edge`
certifies it (each checked configuration clears a parameter interval whose motion bound stays
below its cover clearance). An accepted edge is therefore collision-free against the exact
geometry without any FCL call; where the covers are too coarse (a bound of 0) the edge is
rejected and the caller falls back to the exact pipeline.
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

from planning.collision import kernels as K


@nb.njit(cache=True)
def state_free(q, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask, otype,
               oinv, oparam, ocenter, orad, pairs, d_body, o_body, d_pair, W, P):  # fmt: skip
    return K.body_distances(q, C, joint, local, c_first, b_first, coarse0, bound0,
                            obs_mask, otype, oinv, oparam, ocenter, orad, pairs, 1e-9,
                            d_body, o_body, d_pair, W, P)  # fmt: skip


MARGIN = 0.02  # [m] inflation of the fixed-resolution edge check


@nb.njit(cache=True)
def edge_free(qa, qb, rates, pair_rates, C, joint, local, c_first, b_first, coarse0,
              bound0, body_joint, obs_mask, otype, oinv, oparam, ocenter, orad, pairs,
              max_steps, res):  # fmt: skip
    """True when the covers certify the segment qa -> qb.

    Fast path: n + 1 evenly spaced samples t_i = i / n with n chosen so that no point of any
    body moves more than ``MARGIN`` within half a spacing (v_b h / 2 <= MARGIN, v_b from the
    motion rates, likewise for self pairs); a sample whose cover bound of body b exceeds
    v_b h / 2 (pair p: vp_p h / 2) clears every t within h / 2 of it, so all samples passing
    certify the whole segment. Samples are visited in bisection order (early exit). A sample
    that fails only because of the inflation hands the edge to the adaptive walk of
    :func:`planning.collision.kernels.walk_edge`; a sample whose covers touch rejects it.
    """
    dof = qa.shape[0]
    nbody = b_first.shape[0] - 1
    dq = np.abs(qb - qa)
    v = rates @ dq
    vp = pair_rates @ dq
    vmax = 1e-12
    for b in range(nbody):
        if obs_mask[b] and v[b] > vmax:
            vmax = v[b]
    for p in range(vp.shape[0]):
        if vp[p] > vmax:
            vmax = vp[p]
    n = max(1, int(math.ceil(vmax / (2.0 * MARGIN))))
    h = 1.0 / n
    d_body = np.empty(nbody)
    o_body = np.empty(nbody, np.int64)
    d_pair = np.empty(pairs.shape[0])
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    q = np.empty(dof)
    # bisection order over 0..n: ends first, then midpoints of ever finer halves
    order = np.empty(n + 1, np.int64)
    order[0] = 0
    order[1] = n
    m = 2
    level = 1
    while m <= n and level < 64:
        step = n / (2**level)
        for k in range(1, 2**level, 2):
            i = int(k * step + 0.5)
            if 0 < i < n:
                order[m] = i
                m += 1
                if m > n:
                    break
        level += 1
        if step < 0.5:
            break
    seen = np.zeros(n + 1, np.bool_)
    cap = MARGIN * 1.01
    walk = False
    for r in range(m + n + 1):
        if r < m:
            i = order[r]
        else:
            i = r - m
            if i > n:
                break
        if seen[i]:
            continue
        seen[i] = True
        t = i * h
        for j in range(dof):
            q[j] = qa[j] + t * (qb[j] - qa[j])
        K.body_distances(q, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
                         otype, oinv, oparam, ocenter, orad, pairs, cap, d_body, o_body,
                         d_pair, W, P)  # fmt: skip
        for b in range(nbody):
            if obs_mask[b]:
                if d_body[b] <= 0.0:
                    return False
                if d_body[b] <= 0.5 * h * v[b]:
                    walk = True
        for p in range(pairs.shape[0]):
            if d_pair[p] <= 0.0:
                return False
            if d_pair[p] <= 0.5 * h * vp[p]:
                walk = True
        if walk:
            break
    if not walk:
        return True
    if max_steps <= 0:  # no adaptive walk: edges closer than the inflation are rejected
        return False
    K.walk_edge(qa, qb, rates, pair_rates, C, joint, local, c_first, b_first, coarse0,
                bound0, body_joint, obs_mask, otype, oinv, oparam, ocenter, orad, pairs,
                0.0, max_steps, res)  # fmt: skip
    return res[0] == 0.0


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
             oinv, oparam, ocenter, orad, pairs):  # fmt: skip
    """Run up to ``iters`` RRT-Connect iterations on trees T[0] (start) and T[1] (goals).

    T (2, N, dof) nodes, par (2, N) parent index (-1 roots), counts (4,): node counts of
    both trees, the side to extend next, and the solved flag; on success counts[3] = 1 and
    the meeting nodes are returned as (a, b) (node of T[0], node of T[1]). ``seed`` >= 0
    reseeds numba's generator (first call only, so chunked runs stay reproducible).
    """
    if seed >= 0:
        np.random.seed(seed)
    dof = lo.shape[0]
    nbody = b_first.shape[0] - 1
    d_body = np.empty(nbody)
    o_body = np.empty(nbody, np.int64)
    d_pair = np.empty(pairs.shape[0])
    W = np.empty((local.shape[0], 5))
    P = np.empty((C.shape[0], 4, 4))
    res = np.empty(4)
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
        if not state_free(qn, C, joint, local, c_first, b_first, coarse0, bound0, obs_mask,
                          otype, oinv, oparam, ocenter, orad, pairs, d_body, o_body, d_pair,
                          W, P):  # fmt: skip
            continue
        if not edge_free(T[a, i], qn, rates, pair_rates, C, joint, local, c_first, b_first,
                         coarse0, bound0, body_joint, obs_mask, otype, oinv, oparam,
                         ocenter, orad, pairs, max_steps, res):  # fmt: skip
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
            if not reach and not state_free(qr, C, joint, local, c_first, b_first, coarse0,
                                            bound0, obs_mask, otype, oinv, oparam, ocenter,
                                            orad, pairs, d_body, o_body, d_pair, W,
                                            P):  # fmt: skip
                break
            if not edge_free(T[b, k], qr, rates, pair_rates, C, joint, local, c_first,
                             b_first, coarse0, bound0, body_joint, obs_mask, otype, oinv,
                             oparam, ocenter, orad, pairs, max_steps, res):  # fmt: skip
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


def sphere_rrtc_solve(checker, q_start, goals, *, seed: int, step: float, deadline: float,
                      max_nodes: int = 20000, max_walk: int = 400, chunk: int = 4):  # fmt: skip
    """RRT-Connect whose states and edges are certified by the cover spheres alone.

    Args:
        checker: CollisionChecker (its packed sphere model is used).
        q_start: (6,) [rad]; goals: (M, 6) [rad], roots of the second tree.
        seed: random seed (same seed, same path); step: extension range [rad].
        deadline: ``time.perf_counter()`` value to stop at; checked every ``chunk`` iterations.

    Returns:
        (path (K, 6) or None, goal index or -1, status ``ok`` | ``timeout`` | ``full``). Every
        edge of a returned path passed :func:`planning.collision.kernels.walk_edge` (certified
        against the covers, hence the exact geometry).
    """
    run = rrtc_run
    ch = checker
    dof = ch.arm.dof
    T = np.zeros((2, max_nodes, dof))
    par = np.full((2, max_nodes), -1, np.int64)
    T[0, 0] = q_start
    T[1, : len(goals)] = goals
    counts = np.array([1, len(goals), 0, 0], np.int64)
    lo = np.ascontiguousarray(ch.arm.limits.lower, dtype=float)
    hi = np.ascontiguousarray(ch.arm.limits.upper, dtype=float)
    s = int(seed) & 0x7FFFFFFF
    while True:
        a, b = run(
            T, par, counts, lo, hi, float(step), int(chunk), s, int(max_walk), ch.rates,
            ch.pair_rates, *ch._geo, ch._body_joint, ch._obs_mask, ch._otype, ch._oinv,
            ch._oparam, ch._ocenter, ch._orad, ch.pairs,
        )  # fmt: skip
        s = -1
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


def sphere_edge(checker, max_walk: int = 400):
    """``edge(qa, qb) -> bool``: the covers certify the straight segment (no exact call);
    ``max_walk`` adaptive walk steps where the inflated samples are not enough (0: reject)."""
    ch = checker
    res = np.empty(4)

    def edge(qa: np.ndarray, qb: np.ndarray) -> bool:
        return bool(
            edge_free(
                np.ascontiguousarray(qa, dtype=float), np.ascontiguousarray(qb, dtype=float),
                ch.rates, ch.pair_rates, *ch._geo, ch._body_joint, ch._obs_mask, ch._otype,
                ch._oinv, ch._oparam, ch._ocenter, ch._orad, ch.pairs, int(max_walk), res,
            )
        )  # fmt: skip

    return edge


def warm_up(checker) -> None:
    """Compile (or load from numba's cache) the search kernels outside any timed call."""
    q = np.zeros(checker.arm.dof)
    sphere_edge(checker, 0)(q, q + 1e-3)
    sphere_rrtc_solve(checker, q, q[None] + 1e-3, seed=0, step=0.5, deadline=0.0, chunk=1)

"""The certified edge walk: numba kernels that prove a straight joint segment free step by step.

At a configuration q(t) of the segment qa -> qb, every body b with clearance bound d_b (pair p
with d_p) is free over a parameter step that keeps its displacement (relative displacement)
below the bound. Two displacement bounds are used, whichever allows more: the static one
``v s`` (v = sum_j rates[b, j] |qb_j - qa_j|, :func:`planning.collision.robot.motion_rates`)
and the local one of :func:`local_rates`. The walk advances by the smallest step from each end
in turn until the certified intervals meet. Bounds come from the covers, or from overrides
(exact distances a caller supplies where the covers are too coarse), so the same walk serves
the cover-only check and the exact pipeline of
:meth:`planning.collision.checker.CollisionChecker.certify_edge`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from arm.numba_cache import refresh
from planning.collision import kernels as K
from planning.collision import records as R

refresh(__file__, [K.__file__, R.__file__])  # see arm.numba_cache

PAIR_CAP = 0.04  # [m] self-pair searches stop here (the bound then is PAIR_CAP)
BODY = int(R.ItemKind.BODY)
PAIR = int(R.ItemKind.PAIR)


@nb.njit(cache=True, _nrt=False)
def step_of(d, v, A, S):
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


@nb.njit(cache=True, _nrt=False)
def cap_of(step, v, A, S):
    """The bound d at which :func:`step_of` equals ``step`` (larger d cannot limit)."""
    c1 = step * max(v, 1e-12)
    if A > 1e-12 and S > 1e-12:
        c2 = A * math.expm1(step * S) / S
        return min(c1, c2)
    return c1


@nb.njit(cache=True, _nrt=False)
def local_rates(W, P, bound0, body_joint, dq, lo, b):
    """(A, S): local motion constants of body b for joints lo+1..J_b (lo = 0: all joints).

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
    return a, ss


@nb.njit(cache=True, _nrt=False)
def pair_outer(body_joint, a, b):
    """(lo, body): the joint of the pair's inner body and its outer body (the one whose
    motion relative to the other the pair's rates bound)."""
    if body_joint[a] > body_joint[b]:
        a, b = b, a
    return body_joint[a], b


@nb.njit(cache=True, inline="always")
def lerp(qa, qb, t, q):
    """q <- qa + t (qb - qa)."""
    for j in range(qa.shape[0]):
        q[j] = qa[j] + t * (qb[j] - qa[j])


@nb.njit(cache=True, _nrt=False)
def walk_point(q, dq, v, vp, max_step, m, over_b, over_p, W, P):
    """The certified :class:`planning.collision.records.StepBound` from configuration q
    along an edge (dq = |qb - qa|, v (B,) and vp (P,) the static rates along it).

    The step is the minimum over bodies and pairs, at most ``max_step``. Bounds are only
    computed as far as needed (a body whose bound exceeds what the current step needs cannot
    limit). ``over_b`` (B,) / ``over_p`` (P,) hold bounds that replace the cover bounds
    (NaN: none).
    """
    cov, bod = m.covers, m.bodies
    K.world_spheres(q, bod.C, cov, W, P)
    step = max_step
    kind = -1
    index = -1
    lim = 1e9
    for b in range(cov.b_first.shape[0] - 1):
        if not bod.obs_mask[b]:
            continue
        A, S = local_rates(W, P, cov.bound0, bod.body_joint, dq, 0, b)
        if not math.isnan(over_b[b]):
            d = over_b[b]
        else:
            cap = cap_of(step, v[b], A, S)
            if K.body_far(W, m, b, cap):
                continue
            d = K.body_obstacles(W, P, m, b, cap, 0.0)[0]
            if d >= cap:
                continue
        sb = step_of(d, v[b], A, S)
        if sb < step:
            step, kind, index, lim = sb, BODY, b, d
    for p in range(m.pairs.shape[0]):
        lo, outer = pair_outer(bod.body_joint, m.pairs[p, 0], m.pairs[p, 1])
        A, S = local_rates(W, P, cov.bound0, bod.body_joint, dq, lo, outer)
        if not math.isnan(over_p[p]):
            d = over_p[p]
        else:
            need = cap_of(step, vp[p], A, S)
            if K.pair_far(W, cov, m.pairs, p, need):
                continue
            d = K.pair_clearance(q, m, p, W, P, need, min(need, PAIR_CAP), 0.0, False)
            if d >= need:
                continue
        sp = step_of(d, vp[p], A, S)
        if sp < step:
            step, kind, index, lim = sp, PAIR, p, d
    return R.StepBound(step, kind, index, lim)


@nb.njit(cache=True)
def walk_edge(qa, qb, m, ta, tb, side, over_b, over_p, edge_tables, stop_below, max_steps,
              clear0, W, P):  # fmt: skip
    """Walk the segment qa -> qb over [ta, tb] from both ends (``side`` first), at most
    ``max_steps`` configurations; returns a :class:`planning.collision.records.WalkResult`.

    ``over_b`` / ``over_p``: overrides of the current configuration's bounds (NaN: the
    covers'); they are cleared once the walk advances. With ``edge_tables`` the pairs whose
    clearance tables keep them apart along the whole edge are never searched. The walk stops
    ``STUCK`` at a configuration whose limiting bound is below ``stop_below`` [m] and not
    overridden (the caller may supply an exact distance and walk on from there: W and P then
    hold that configuration's spheres and frames), and with ``CONTACT`` where an overridden
    limiting bound is <= 0.
    """
    npair = m.pairs.shape[0]
    dq = np.abs(qb - qa)
    v = m.bodies.rates @ dq
    vp = m.bodies.pair_rates @ dq
    base_p = np.full(npair, np.nan)
    if edge_tables:
        for p in range(npair):  # pairs their tables keep apart along the whole edge
            if K.table_interval(qa, qb, m.pairs[p]) > 0.0:
                base_p[p] = 1e9
                over_p[p] = 1e9
    q = np.empty(qa.shape[0])
    clear = clear0
    for n in range(max_steps):
        t = ta if side == 0 else tb
        lerp(qa, qb, t, q)
        r = walk_point(q, dq, v, vp, tb - ta + 1e-9, m, over_b, over_p, W, P)
        if r.kind >= 0 and r.bound < stop_below:
            over = over_b[r.index] if r.kind == BODY else over_p[r.index]
            if math.isnan(over):
                return R.WalkResult(R.WalkStatus.STUCK, ta, tb, side, n, r.kind, r.index,
                                    r.bound, clear)  # fmt: skip
            if r.bound <= 0.0:
                return R.WalkResult(R.WalkStatus.CONTACT, ta, tb, side, n, r.kind, r.index,
                                    r.bound, clear)  # fmt: skip
        if r.kind >= 0:
            clear = min(clear, r.bound)
        if side == 0:
            ta = ta + r.step
        else:
            tb = tb - r.step
        over_b[:] = np.nan
        over_p[:] = base_p
        if ta >= tb:
            return R.WalkResult(R.WalkStatus.CERTIFIED, ta, tb, side, n + 1, r.kind, r.index,
                                r.bound, clear)  # fmt: skip
        side = 1 - side
    return R.WalkResult(R.WalkStatus.STEPS, ta, tb, side, max_steps, -1, -1, 1e9, clear)

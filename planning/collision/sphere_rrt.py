"""Sphere-certified RRT-Connect and shortcutting in numba (the ``spheres`` planner).

Every state and every edge is decided inside compiled loops by the cover spheres of
:mod:`planning.collision.kernels` (which contain the exact geometry): a state is accepted when
every cover bound is positive, an edge when
:func:`planning.collision.cover_edges.edge_free` certifies it (each checked configuration
clears a parameter interval whose motion bound stays below its cover clearance, and the
intervals cover the edge). An accepted edge is therefore collision-free against the
exact geometry without any FCL call; where the covers are too coarse (a bound of 0) the edge
is rejected. Ends that the covers cannot clear are first moved out by
:mod:`planning.collision.escape` (exactly certified short edges).

Search and shortcutting run as a few compiled calls (chunks of iterations between deadline
checks); numba's generator is seeded once per call sequence, so the same seed gives the same
path. Their budgets are counts of work (``max_iterations`` search iterations, ``rounds``
shortcuts), so the result does not depend on the machine's load; the deadline is a wall-clock
safety cap (a result it cut short depends on the load: callers mark it so).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numba as nb
import numpy as np

from arm.numba_cache import refresh
from planning.collision import cover_edges as _cover_edges
from planning.collision import kernels as K
from planning.collision.cover_edges import edge_free

refresh(__file__, [K.__file__, _cover_edges.__file__])  # see _numba_cache

# a tree this many times larger than the other gives it its turns (0: strict turns). A goal
# deep in a cage grows a tree of ~20 nodes against the start's ~800 in 1 s with strict turns;
# MBM cage problems 0-14 / 15-29, 1 s: 11/15, 7/15 at 0; 15/15, 15/15 at 2 (30-49: 20/20)
# (medians 116-129 ms); bookshelf_thin 0-14 median 65 -> 40 ms, table_under_pick 21 -> 20 ms
BALANCE = 2.0
NSTAT = 4  # stats slots: states checked, edges checked, edges walked, item checks in walks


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
def rrtc_run(T, par, counts, lo, hi, step, iters, seed, balance, max_steps, m, stats):
    """Run up to ``iters`` RRT-Connect iterations on trees T[0] (start) and T[1] (goals).

    T (2, N, dof) nodes, par (2, N) parent index (-1 roots), counts (4,): node counts of
    both trees, the side to extend next, and the solved flag; on success counts[3] = 1 and
    the meeting nodes are returned as (a, b) (node of T[0], node of T[1]). ``seed`` >= 0
    reseeds numba's generator and first tries the direct edge from the start root to each
    goal root (first call only, so chunked runs stay reproducible). The trees take turns,
    except that a tree with more than ``balance`` times the other's nodes gives its turn to
    the other (0: strict turns). stats (NSTAT,) counts.
    """
    dof = lo.shape[0]
    if seed >= 0:
        np.random.seed(seed)
        for g in range(counts[1]):
            if par[1, g] == -1 and edge_free(T[0, 0], T[1, g], m, max_steps, stats):
                counts[3] = 1
                return 0, g
    W = np.empty((m.covers.local.shape[0], 5))
    P = np.empty((m.bodies.C.shape[0], 4, 4))
    qr = np.empty(dof)
    qn = np.empty(dof)
    cap = T.shape[1]
    for _ in range(iters):
        a = counts[2]
        if balance > 0.0 and counts[a] > balance * counts[1 - a]:
            a = 1 - a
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
        if not K.state_free(qn, m, W, P):
            continue
        if not edge_free(T[a, i], qn, m, max_steps, stats):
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
                if not K.state_free(qr, m, W, P):
                    break
            if not edge_free(T[b, k], qr, m, max_steps, stats):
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
def _gain(path, i, k):
    """Length [rad] saved by the straight edge path[i] -> path[k] over the waypoints between."""
    arc = 0.0
    for m in range(i, k):
        d = 0.0
        for j in range(path.shape[1]):
            d += (path[m + 1, j] - path[m, j]) ** 2
        arc += math.sqrt(d)
    d = 0.0
    for j in range(path.shape[1]):
        d += (path[k, j] - path[i, j]) ** 2
    return arc - math.sqrt(d)


@nb.njit(cache=True)
def greedy_shortcut(path, n, max_steps, m, stats, min_gain=0.0):
    """Skip ahead to far visible waypoints: from each kept waypoint i, jump to the farthest of
    i + 1, i + 2, i + 4, ... whose straight edge the covers certify (and to the last
    waypoint when every doubling passed), so mostly short edges are checked (O(K log K)
    instead of O(K^2) long ones). A jump gaining less than ``min_gain`` [rad] of length is
    not checked (not taken; the doubling goes on). Rewrites path[:kept] in place and returns kept;
    consecutive waypoints keep their already certified edge."""
    kept = 1
    i = 0
    while i < n - 1:
        nxt = i + 1
        gap = 2
        while i + gap < n:
            if min_gain > 0.0 and _gain(path, i, i + gap) < min_gain:
                gap *= 2
                continue
            if not edge_free(path[i], path[i + gap], m, max_steps, stats):
                break
            nxt = i + gap
            gap *= 2
        if (
            i + gap >= n
            and nxt < n - 1
            and nxt > i + 1
            and not (min_gain > 0.0 and _gain(path, i, n - 1) < min_gain)
        ):
            if edge_free(path[i], path[n - 1], m, max_steps, stats):
                nxt = n - 1
        path[kept] = path[nxt]
        kept += 1
        i = nxt
    return kept


@nb.njit(cache=True)
def random_shortcut(path, n, rounds, seed, max_steps, m, stats, min_gain=0.0):
    """``rounds`` random shortcuts between two points on the path (by arc length); the
    stretch between them is replaced by the straight edge when the covers certify it. Points
    on certified edges split them into certified pieces, so the path stays certified.
    A candidate whose length gain (stretch minus chord) [rad] is below ``min_gain`` is
    skipped without checking its edge (the check is the cost; its draws still happen).
    ``seed`` >= 0 reseeds numba's generator. path has room for n + 2 * rounds rows; returns
    the new count."""
    if seed >= 0:
        np.random.seed(seed)
    dof = path.shape[1]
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
        if min_gain > 0.0:
            chord = 0.0
            for j in range(dof):
                chord += (pb[j] - pa[j]) ** 2
            if (y - x) - math.sqrt(chord) < min_gain:
                continue
        if not edge_free(pa, pb, m, max_steps, stats):
            continue
        size = 0
        for k in range(ia + 1):
            tmp[size] = path[k]
            size += 1
        if fa > 1e-9:
            tmp[size] = pa
            size += 1
        if fb < 1.0 - 1e-9:
            tmp[size] = pb
            size += 1
        for k in range(ib + 1, n):
            tmp[size] = path[k]
            size += 1
        # drop repeated points
        n = 1
        path[0] = tmp[0]
        for k in range(1, size):
            d = 0.0
            for j in range(dof):
                d += abs(tmp[k, j] - path[n - 1, j])
            if d > 1e-12:
                path[n] = tmp[k]
                n += 1
    return n


def sphere_rrtc_solve(checker, q_start, goals, *, seed: int, step: float, deadline: float,
                      max_nodes: int = 20000, max_walk: int = 400, chunk: int = 16,
                      stats: np.ndarray | None = None, unstick=None,
                      stuck_after: int = 64, balance: float | None = None,
                      max_iterations: int | None = None,
                      work: dict | None = None) -> tuple[np.ndarray | None, int, str]:  # fmt: skip
    """RRT-Connect whose states and edges are certified by the cover spheres alone.

    Args:
        checker: CollisionChecker (its packed sphere model is used).
        q_start: (6,) [rad]; goals: (M, 6) [rad], roots of the second tree (the direct edge
            to each is tried first).
        seed: random seed (same seed, same path); step: extension range [rad].
        deadline: ``time.perf_counter()`` value to stop at; checked every ``chunk`` iterations.
        max_iterations: iterations at most (the work budget; None: until the deadline).
        work: optional dict; ``work["iterations"]`` is set to the iterations run.
        stats: optional (NSTAT,) int64 counters (states, edges, walked edges, sub-intervals).
        unstick: optional ``unstick(q) -> list of q'``: called once, after
            ``stuck_after`` iterations, for each root whose tree has not grown (a pocket the
            covers close); each returned q' must be joined to q by an edge certified
            otherwise (the caller's guarantee) and is added as a child of that root.
        balance: a tree with more than ``balance`` times the other's nodes gives the other
            its turns (None: ``BALANCE``; 0: strict turns).

    Returns:
        (path (K, 6) or None, goal index or -1, status ``ok`` | ``exhausted`` (the iterations
        ran out) | ``timeout`` (the deadline passed) | ``full`` (the trees filled up)). Every
        edge of a returned path passed :func:`edge_free` (certified against the covers, hence
        the exact geometry).
    """
    ch = checker
    balance = BALANCE if balance is None else balance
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
    model = ch.cover_model
    done = 0
    n_goals = len(goals)
    work = work if work is not None else {}
    limit = math.inf if max_iterations is None else int(max_iterations)
    while True:
        k = int(min(chunk, limit - done))
        a, b = rrtc_run(T, par, counts, lo, hi, float(step), k, s, float(balance),
                        int(max_walk), model, st)  # fmt: skip
        s = -1
        done += k
        work["iterations"] = done
        if unstick is not None and a < 0 and done >= stuck_after:
            _unstick(T, par, counts, n_goals, unstick)
            unstick = None
        if a >= 0:
            break
        if a == -2:
            return None, -1, "full"
        if done >= limit:
            return None, -1, "exhausted"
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
                    stats: np.ndarray | None = None,
                    min_gain: float = 0.0, greedy_gain: float = 0.0) -> np.ndarray:  # fmt: skip
    """Shorten a cover-certified path: the greedy skip-ahead pass, then up to
    ``rounds`` random shortcuts (in chunks between deadline checks), every new edge certified
    by :func:`edge_free` (random candidates gaining less than ``min_gain`` [rad] of length, and
    greedy jumps gaining less than ``greedy_gain``, are not checked). Same seed, same result
    (given the same rounds completed)."""
    model = checker.cover_model
    st = stats if stats is not None else np.zeros(NSTAT, np.int64)
    buf = np.zeros((len(path) + 2 * max(rounds, 0) + 2, path.shape[1]))
    buf[: len(path)] = path
    n = greedy_shortcut(buf, len(path), int(max_walk), model, st, float(greedy_gain))
    s = int(seed) & 0x7FFFFFFF
    done = 0
    while done < rounds and n >= 3 and time.perf_counter() < deadline:
        k = min(chunk, rounds - done)
        n = random_shortcut(buf, n, k, s, int(max_walk), model, st, float(min_gain))
        s = -1
        done += k
    return buf[:n].copy()


def sphere_edge(checker, max_walk: int = 400) -> Callable[[np.ndarray, np.ndarray], bool]:
    """``edge(qa, qb) -> bool``: the covers certify the straight segment (no exact call);
    ``max_walk`` adaptive walk steps per tight sub-interval (0: reject such edges)."""
    model = checker.cover_model
    st = np.zeros(NSTAT, np.int64)

    def edge(qa: np.ndarray, qb: np.ndarray) -> bool:
        qa = np.ascontiguousarray(qa, dtype=float)
        qb = np.ascontiguousarray(qb, dtype=float)
        return bool(edge_free(qa, qb, model, int(max_walk), st))

    return edge


def warm_up(checker) -> None:
    """Compile (or load from numba's cache) the search kernels outside any timed call."""
    q = np.zeros(checker.arm.dof)
    checker.warm_up()  # the screen and the certified walk (escapes use it)
    sphere_edge(checker, 0)(q, q + 1e-3)
    sphere_rrtc_solve(checker, q, q[None] + 1e-3, seed=0, step=0.5, deadline=0.0, chunk=1)
    path = np.array([q, q + 1e-3, q + 2e-3, q + 3e-3])
    sphere_shortcut(checker, path, seed=0, rounds=1, deadline=time.perf_counter() + 1.0)
    bent = np.zeros((5, checker.arm.dof))  # a corner greedy_shortcut keeps, for random_shortcut
    bent[1, 0] = bent[2, 0] = bent[2, 1] = 1e-3
    # min_gain passed as sphere_shortcut passes it (an omitted default is another signature)
    random_shortcut(bent, 3, 1, 0, 0, checker.cover_model, np.zeros(NSTAT, np.int64), 0.0)

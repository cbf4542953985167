"""One-waypoint detours around the blocked point of a straight transit.

A transit whose straight joint segment ``q_from -> q_to`` is blocked usually touches the
obstacle over a short stretch of it. Rather than a planned path with several corners (each
one a near-stop for the timing), :func:`detour_candidates` samples via points around the
segment's first colliding configuration ``q_c`` (offsets of a few scales, each joint's offset
proportional to its velocity limit, so the time metric sees them evenly) and returns the
two-segment paths ``q_from -> via -> q_to`` whose via point is free, cheapest first in the
time metric of :mod:`planning.picking.shorten`. The caller certifies them in that order and
keeps the first that certifies, so a detour is proven like every other transit path.
"""

from __future__ import annotations

import numpy as np

from planning.picking.shorten import path_cost

#: Via points sampled per blocked segment, and the offset scales [s] (time-metric radius:
#: joint j moves by about scale * vmax_j).
SAMPLES = 240
SCALES = (0.15, 0.3, 0.5)
#: Candidates probed per batch, probe points per segment (a cheap rejection before the
#: caller's certificate).
CHUNK = 32
PROBES = 12
#: Detours handed back (the cheapest), each certified by the caller until one passes.
KEEP = 6


def detour_candidates(
    checker,
    q_from: np.ndarray,
    q_to: np.ndarray,
    t_blocked: float,
    vmax: np.ndarray,
    *,
    seed: int = 0,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Two-segment paths (3, dof) around the blocked point of ``q_from -> q_to``.

    Args:
        checker: collision checker (``in_collision_batch``) of the transit.
        q_from, q_to: ends of the blocked straight segment [rad], shape (dof,).
        t_blocked: where on the segment it was found blocked, in [0, 1] (outside: 0.5).
        vmax: joint velocity limits [rad/s], shape (dof,).
        seed: seed of the sampled offsets (deterministic).
        lower, upper: joint limits [rad] the via points must lie within.

    Returns:
        up to ``KEEP`` paths with a collision-free via point, cheapest first in the time
        metric; their segments are not certified here.
    """
    q_from = np.asarray(q_from, dtype=float)
    q_to = np.asarray(q_to, dtype=float)
    vmax = np.asarray(vmax, dtype=float)
    t = float(t_blocked) if 0.0 <= t_blocked <= 1.0 else 0.5
    q_c = q_from + t * (q_to - q_from)
    rng = np.random.default_rng(seed)
    per = int(np.ceil(SAMPLES / len(SCALES)))
    dof = q_from.shape[0]
    offsets = [rng.normal(0.0, s, (per, dof)) for s in SCALES]
    offsets = np.vstack(offsets)
    vias = q_c + offsets * vmax
    if lower is not None and upper is not None:
        inside = np.all((vias >= lower) & (vias <= upper), axis=1)
        vias = vias[inside]
    if vias.shape[0] == 0:
        return []
    vias = vias[~np.asarray(checker.in_collision_batch(vias), dtype=bool)]
    paths = [np.vstack([q_from, v, q_to]) for v in vias]
    paths.sort(key=lambda p: path_cost(p, vmax))
    kept = []
    for start in range(0, len(paths), CHUNK):
        chunk = paths[start : start + CHUNK]
        free = _samples_free(checker, chunk)
        kept += [p for p, ok in zip(chunk, free, strict=True) if ok]
        if len(kept) >= KEEP:
            break
    return kept[:KEEP]


def _samples_free(checker, paths: list[np.ndarray]) -> np.ndarray:
    """(len(paths),) bool: every one of ``PROBES`` points per segment is collision-free.

    The points are tested in rounds, coarse to fine (:data:`PROBE_ROUNDS`), each round only
    on the paths with no colliding point yet: the same answer as testing them all at once, in
    about a third of the checks (most blocked detours are blocked at a coarse point)."""
    u_all = np.linspace(0.0, 1.0, PROBES + 2)[1:-1]
    order = _coarse_to_fine(PROBES)
    free = np.ones(len(paths), dtype=bool)
    start = 0
    for size in PROBE_ROUNDS:
        pick = order[start : start + size]
        start += size
        alive = np.flatnonzero(free)
        if alive.size == 0 or pick.size == 0:
            break
        u = u_all[pick][:, None]
        Q = np.vstack(
            [
                a + u * (b - a)
                for k in alive
                for a, b in zip(paths[k][:-1], paths[k][1:], strict=True)
            ]
        )
        hit = np.asarray(checker.in_collision_batch(Q), dtype=bool)
        free[alive[hit.reshape(alive.size, -1).any(axis=1)]] = False
    return free


#: Probe points per round of :func:`_samples_free` (their sum is at least PROBES).
PROBE_ROUNDS = (3, 3, PROBES)


def _coarse_to_fine(n: int) -> np.ndarray:
    """Indices 0..n-1 in bisection order (middle first, then the middles of the halves...)."""
    order, spans = [], [(0, n - 1)]
    while spans:
        nxt = []
        for lo, hi in spans:
            if lo > hi:
                continue
            mid = (lo + hi) // 2
            order.append(mid)
            nxt += [(lo, mid - 1), (mid + 1, hi)]
        spans = nxt
    return np.array(order, dtype=int)

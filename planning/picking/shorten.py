"""Time-aware shortening of certified transit paths (before they are timed).

A planned transit (or a detour through the ready posture) is a joint-space polyline whose
segments are certified collision-free. The planner shortens in joint length; the arm's time
is set by the slowest joint, so this module shortens in the time metric

    cost(a, b) = max_j |b_j - a_j| / vmax_j          [s]

(the cruise time of a straight segment; a polyline's cost is the sum over its segments). It
first drops waypoints greedily (from each waypoint the farthest later one reachable by a
certified edge: the planner's own shortcutting is cut short by its time budget), then tries
random shortcuts between two points anywhere on the path (not only waypoints), keeping a
shortcut when it costs less and its edge is certified. The number of shortcut tries is a
count, not a clock (same path, same result); each edge gets at most ``max_steps`` cover
checks (and ``exact_steps`` exact distance checks where the covers are too coarse), so a
hard edge is abandoned rather than ground through.

The caller times both paths with the same time parameterisation and keeps the faster
(:func:`planning.picking.stages.plan_transit`), so shortening never makes a transit slower.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ShortenOptions:
    """How hard a path is shortened.

    Attributes:
        tries: random two-point shortcuts tried after the greedy pass.
        max_steps: most cover-bound certification checks per edge tried [-].
        exact_steps: most exact-distance checks per edge where the covers are too coarse
            (0: the covers alone, a sound but conservative certificate; a near-contact edge
            is then rejected fast, so many more tries fit the same time: on 5 orchard
            scenes 0 with 200 tries gave shorter transits in less time than 60 with 24).
        min_gain: a shortcut is certified only if it saves at least this much cost [s].
        seed: seed of the random shortcut points (deterministic).
    """

    tries: int = 100
    max_steps: int = 150
    exact_steps: int = 0
    min_gain: float = 0.01
    seed: int = 0


def segment_costs(path: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Time-metric cost of each segment of ``path`` (K, dof) [rad]: shape (K-1,) [s]."""
    return np.max(np.abs(np.diff(path, axis=0)) / vmax, axis=1)


def path_cost(path: np.ndarray, vmax: np.ndarray) -> float:
    """Time-metric cost of the polyline ``path`` (K, dof) [s]."""
    path = np.asarray(path, dtype=float)
    return float(segment_costs(path, vmax).sum()) if path.shape[0] > 1 else 0.0


def shorten_path(
    checker, path: np.ndarray, vmax: np.ndarray, options: ShortenOptions = ShortenOptions()
) -> np.ndarray:
    """A path (K', dof) with the same ends as ``path`` and no greater time-metric cost.

    Args:
        checker: the collision checker the path was certified with (``certify_edge``).
        path: certified joint waypoints [rad], shape (K, dof).
        vmax: joint velocity limits [rad/s], shape (dof,).
        options: tries, per-edge certification budget, minimum gain, seed.

    Every segment of the result is either a segment of ``path`` or an edge certified here.
    """
    path = np.asarray(path, dtype=float)
    vmax = np.asarray(vmax, dtype=float)
    if path.shape[0] <= 2:
        return path.copy()
    path = _greedy(checker, path, options)
    rng = np.random.default_rng(options.seed)
    for _ in range(options.tries):
        if path.shape[0] <= 2:
            break
        path = _random_shortcut(checker, path, vmax, rng, options)
    return path


def _free(checker, a: np.ndarray, b: np.ndarray, options: ShortenOptions) -> bool:
    exact = options.exact_steps > 0
    steps = dict(max_exact_steps=options.exact_steps) if exact else {}
    return bool(checker.certify_edge(a, b, exact=exact, max_steps=options.max_steps, **steps).ok)


def _greedy(checker, path: np.ndarray, options: ShortenOptions) -> np.ndarray:
    """From each kept waypoint, jump to the farthest later waypoint with a certified edge."""
    keep = [path[0]]
    i, n = 0, path.shape[0]
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not _free(checker, path[i], path[j], options):
            j -= 1
        keep.append(path[j])
        i = j
    return np.array(keep)


def _point_at(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """(segment index, point) at cost ``s`` along the path (cumulative costs ``cum``)."""
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, path.shape[0] - 2))
    span = cum[k + 1] - cum[k]
    u = 0.0 if span <= 0 else (s - cum[k]) / span
    return k, path[k] + u * (path[k + 1] - path[k])


def _random_shortcut(checker, path, vmax, rng, options) -> np.ndarray:
    """One try: join two random points of the path straight if cheaper and certified."""
    cum = np.concatenate([[0.0], np.cumsum(segment_costs(path, vmax))])
    s1, s2 = np.sort(rng.uniform(0.0, cum[-1], size=2))
    i, a = _point_at(path, cum, s1)
    j, b = _point_at(path, cum, s2)
    if j <= i:  # both points on one segment: nothing to gain
        return path
    old = s2 - s1
    new = float(np.max(np.abs(b - a) / vmax))
    if old - new < options.min_gain or not _free(checker, a, b, options):
        return path
    # a and b lie on certified segments, so path[i] -> a and b -> path[j + 1] stay certified
    head = [path[: i + 1]] + ([a[None]] if np.max(np.abs(a - path[i])) > 1e-9 else [])
    tail = ([b[None]] if np.max(np.abs(b - path[j + 1])) > 1e-9 else []) + [path[j + 1 :]]
    return np.vstack(head + tail)

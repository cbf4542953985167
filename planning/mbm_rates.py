"""Check rates of the cover screen for the header of ``bench mbm``: state and edge checks a second.

On one scene per family, a fixed seeded workload is timed inside single compiled calls (one
core, process time, best of a few repeats, so another process on the core costs little):
uniform random states within the joint limits (most collide, as most of a search's samples
do) and edges of ``EDGE_LENGTH`` [rad] in random directions from random states the covers
clear (the search's extensions). Each gain in the kernels shows in these two figures.
"""

from __future__ import annotations

import time

import numpy as np

STATES = 4000  # random states timed per scene
EDGES = 400  # random edges timed per scene
EDGE_LENGTH = 0.5  # [rad] the spheres search's default extension step
REPEATS = 3  # timed repeats; the best is kept


def _best(fn) -> float:
    best = np.inf
    for _ in range(REPEATS):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return max(best, 1e-9)


def check_rates(checkers: list, seed: int = 0) -> dict[str, float]:
    """States and edges checked per second [1/s] by the cover screen over ``checkers``
    (CollisionChecker, one per scene), with the share of free states and free edges."""
    from planning.collision import kernels as K
    from planning.collision.cover_edges import edges_free

    n_states = n_edges = free_states = free_edges = 0
    t_states = t_edges = 0.0
    for k, ch in enumerate(checkers):
        rng = np.random.default_rng(seed + k)
        lo, hi = ch.arm.limits.lower, ch.arm.limits.upper
        Q = np.ascontiguousarray(lo + rng.random((STATES, ch.arm.dof)) * (hi - lo))
        free = np.empty(STATES, np.bool_)
        model = ch.cover_model
        K.states_free(Q[:2], model, free[:2])  # compiled outside the timing
        t_states += _best(lambda: K.states_free(Q, model, free))  # noqa: B023 - used at once
        n_states += STATES
        free_states += int(free.sum())
        starts = Q[free]
        if not len(starts):
            continue
        QA = np.ascontiguousarray(starts[rng.integers(0, len(starts), EDGES)])
        u = rng.normal(size=QA.shape)
        QB = np.ascontiguousarray(QA + EDGE_LENGTH * u / np.linalg.norm(u, axis=1, keepdims=True))
        ok = np.empty(EDGES, np.bool_)
        stats = np.zeros(4, np.int64)
        edges_free(QA[:1], QB[:1], model, 400, ok[:1], stats)
        t_edges += _best(lambda: edges_free(QA, QB, model, 400, ok, stats))  # noqa: B023
        n_edges += EDGES
        free_edges += int(ok.sum())
    return {
        "state_checks_per_s": n_states / t_states if t_states else float("nan"),
        "edge_checks_per_s": n_edges / t_edges if t_edges else float("nan"),
        "free_states_pct": 100.0 * free_states / n_states if n_states else float("nan"),
        "free_edges_pct": 100.0 * free_edges / n_edges if n_edges else float("nan"),
    }

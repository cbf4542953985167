"""Where a picking platform stops so that its arm reaches the fruits: a greedy set cover.

A tree's fruits spread wider than one arm's reach (a UR5e reaches about 0.85 m from its
shoulder; an apple tree's fruit zone is metres wide), so a platform drives to a few stops.
Candidate stops are base positions on a grid at the platform's height, base axis vertical,
clear of the trunk, branches and leaves. A fruit counts as within reach of a stop when its
centre lies in a shell around the shoulder; the stop covering most fruits not yet covered is
taken first, until no stop adds ``min_new`` fruits or ``max_stops`` are taken. The planner
decides the real reachability at each stop; the shell only chooses where to stand.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class StopOptions:
    """Options of :func:`platform_stops` (lengths in [m], in the world frame W).

    Attributes:
        reach: (inner, outer) distance from the shoulder to a fruit centre counted as in reach.
        shoulder_height: height of the shoulder above the base (UR5e: d1 = 0.1625).
        x_range, y_range: the candidate grid's extent; ``spacing`` its step.
        base_clearance: free radius around the base column (platform and arm base).
        column: (bottom, top) of the base column checked for clearance, relative to the base.
        max_stops: at most this many stops. min_new: a stop must add this many fruits.
    """

    reach: tuple[float, float] = (0.3, 0.75)
    shoulder_height: float = 0.1625
    x_range: tuple[float, float] = (-0.5, 1.0)
    y_range: tuple[float, float] = (-1.8, 1.8)
    spacing: float = 0.1
    base_clearance: float = 0.15
    column: tuple[float, float] = (-0.6, 0.25)
    max_stops: int = 4
    min_new: int = 2


@dataclass
class Stop:
    """One platform stop: base position p_WB [m] (3,) and the fruit indices it covers."""

    p_WB: np.ndarray
    covers: list[int] = field(default_factory=list)

    @property
    def X_WB(self) -> np.ndarray:
        """The base pose in W (4, 4): translation only, base z up."""
        X = np.eye(4)
        X[:3, 3] = self.p_WB
        return X


def base_is_clear(p_WB: np.ndarray, obstacles: list, options: StopOptions) -> bool:
    """True when the base column at ``p_WB`` keeps ``base_clearance`` from every solid."""
    from planning.orchard import _clear_of

    solids = [o for o in obstacles if o.type != "plane"]
    for z in np.arange(options.column[0], options.column[1] + 1e-9, 0.05):
        if not _clear_of(p_WB + np.array([0.0, 0.0, z]), options.base_clearance, solids, 0.0):
            return False
    return True


def platform_stops(
    centres: np.ndarray, obstacles: list, options: StopOptions | None = None
) -> list[Stop]:
    """Stops covering the fruit ``centres`` (N, 3) [m, W]; sorted along y (driving order).

    Every fruit covered by some stop is assigned to the first stop (greedy order) covering it.
    """
    o = options or StopOptions()
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    xs = np.arange(o.x_range[0], o.x_range[1] + 1e-9, o.spacing)
    ys = np.arange(o.y_range[0], o.y_range[1] + 1e-9, o.spacing)
    grid = np.array([[x, y, 0.0] for x in xs for y in ys])
    shoulder = grid + np.array([0.0, 0.0, o.shoulder_height])
    d = np.linalg.norm(centres[None, :, :] - shoulder[:, None, :], axis=2)
    within = (d >= o.reach[0]) & (d <= o.reach[1])
    clear = np.zeros(len(grid), dtype=bool)
    covered = np.zeros(len(centres), dtype=bool)
    checked = np.zeros(len(grid), dtype=bool)
    stops: list[Stop] = []
    while len(stops) < o.max_stops:
        gain = (within & ~covered[None, :]).sum(axis=1)
        # distance to the fruits breaks ties: stand where the covered fruits are nearest
        order = np.lexsort((np.where(within, d, 0.0).sum(axis=1), -gain))
        chosen = None
        for k in order:
            if gain[k] < o.min_new:
                break
            if not checked[k]:
                checked[k] = True
                clear[k] = base_is_clear(grid[k], obstacles, o)
            if clear[k]:
                chosen = k
                break
        if chosen is None:
            break
        new = np.flatnonzero(within[chosen] & ~covered)
        covered[new] = True
        stops.append(Stop(grid[chosen].copy(), new.tolist()))
    stops.sort(key=lambda s: float(s.p_WB[1]))
    return stops

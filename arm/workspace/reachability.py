"""The reachability map: per voxel, which approach directions the TCP reached, and how well.

Zacharias, Borst and Hirzinger (2007), "Capturing robot workspace structure: representing
robot capabilities", IROS: the reachability index of a voxel is the fraction of a fixed sphere
of directions for which the voxel is reachable. Here a direction counts as reached when at
least one FK sample ended in the voxel with its TCP approach (z) axis nearest to it: an
under-estimate that converges as samples grow (see :func:`arm.workspace.spot_check`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.workspace.directions import DirectionSet
from arm.workspace.grid import VoxelGrid


@dataclass(frozen=True)
class ReachabilityMap:
    """Direction bit sets, sample counts and best manipulability per voxel.

    Attributes:
        grid: the voxel grid (base frame B).
        directions: the fixed sphere of approach directions.
        bits: reached directions per voxel, shape (V, W) uint64.
        counts: FK samples per voxel, shape (V,).
        best_manipulability: largest Yoshikawa manipulability |det J| seen per voxel [m^3],
            shape (V,) (0 where empty or not computed).
    """

    grid: VoxelGrid
    directions: DirectionSet
    bits: np.ndarray
    counts: np.ndarray
    best_manipulability: np.ndarray

    @property
    def occupied(self) -> np.ndarray:
        """Voxel numbers holding at least one sample, shape (K,)."""
        return np.flatnonzero(self.counts)

    def direction_counts(self) -> np.ndarray:
        """Number of reached directions per voxel, shape (V,)."""
        return np.bitwise_count(self.bits).sum(axis=1)

    def index(self) -> np.ndarray:
        """Reachability index (reached directions / all directions) per voxel, shape (V,)."""
        return self.direction_counts() / self.directions.count

    def reached(self, flat: np.ndarray) -> np.ndarray:
        """Reached-direction masks of voxels ``flat`` (N,), shape (N, D) bool."""
        return self.directions.unpack(self.bits[np.asarray(flat, dtype=np.int64)])

    def index_at(self, p_B: np.ndarray) -> np.ndarray:
        """Reachability index at points ``p_B`` [m] (N, 3); 0 outside the grid, shape (N,)."""
        flat = self.grid.flat_index(p_B)
        ri = self.index()
        return np.where(flat >= 0, ri[np.maximum(flat, 0)], 0.0)

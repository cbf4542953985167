"""An axis-aligned voxel grid in the arm base frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput

MAX_VOXELS = 30_000_000


@dataclass(frozen=True)
class VoxelGrid:
    """Cubic voxels of edge ``h`` [m] from the corner ``lo`` [m] (3,), ``shape`` cells per axis.

    Voxels are numbered ``(ix * ny + iy) * nz + iz``.
    """

    lo: np.ndarray
    h: float
    shape: tuple[int, int, int]

    @property
    def size(self) -> int:
        """Number of voxels."""
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def hi(self) -> np.ndarray:
        """Upper corner [m], shape (3,)."""
        return self.lo + self.h * np.array(self.shape)

    @property
    def voxel_volume(self) -> float:
        """Volume of one voxel [m^3]."""
        return self.h**3

    def flat_index(self, p: np.ndarray) -> np.ndarray:
        """Voxel numbers of points ``p`` [m] (N, 3), -1 for points outside the grid, shape (N,)."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        f = np.floor((p - self.lo) * (1.0 / self.h))  # as the compiled kernels do
        shape = np.array(self.shape)
        inside = np.all((f >= 0) & (f < shape), axis=1)
        i = np.where(inside[:, None], f, 0).astype(np.int64)
        flat = (i[:, 0] * self.shape[1] + i[:, 1]) * self.shape[2] + i[:, 2]
        return np.where(inside, flat, -1)

    def centers(self, flat: np.ndarray) -> np.ndarray:
        """Centres [m] of voxels ``flat`` (N,), shape (N, 3)."""
        flat = np.asarray(flat, dtype=np.int64)
        nx, ny, nz = self.shape
        i = np.column_stack([flat // (ny * nz), (flat // nz) % ny, flat % nz])
        return self.lo + (i + 0.5) * self.h

    def axis_centers(self, axis: int) -> np.ndarray:
        """Centres of the cells along ``axis`` (0 x, 1 y, 2 z) [m]."""
        return self.lo[axis] + (np.arange(self.shape[axis]) + 0.5) * self.h


def cube_grid(half_width: float, h: float, field: str = "voxel") -> VoxelGrid:
    """A grid covering the cube [-half_width, half_width]^3 [m] with voxels of edge ``h`` [m]."""
    if not np.isfinite(h) or h <= 0:
        raise InvalidInput(field, h, "a positive voxel size [m]")
    n = max(1, int(np.ceil(2 * half_width / h)))
    if n**3 > MAX_VOXELS:
        smallest = 2 * half_width / MAX_VOXELS ** (1 / 3)
        raise InvalidInput(field, h, f"a voxel size >= {smallest:.4f} m for this arm")
    lo = np.full(3, -0.5 * n * h)
    return VoxelGrid(lo=lo, h=float(h), shape=(n, n, n))

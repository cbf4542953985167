"""Figures of a sampled workspace: extents, fitted ellipsoid, volumes, angular range."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from arm.workspace.grid import VoxelGrid


@dataclass(frozen=True)
class Extents:
    """Extents of the TCP point cloud in the base frame.

    Attributes:
        lo, hi: smallest and largest x, y, z reached [m], shape (3,).
        r_min, r_max: smallest and largest distance from the base origin [m].
    """

    lo: np.ndarray
    hi: np.ndarray
    r_min: float
    r_max: float

    @property
    def size(self) -> np.ndarray:
        """hi - lo [m], shape (3,)."""
        return self.hi - self.lo


@dataclass(frozen=True)
class Ellipsoid:
    """A solid ellipsoid with the same first and second moments as the occupied voxels.

    Attributes:
        center: centre [m], shape (3,).
        semi_axes: semi-axis lengths [m], largest first, shape (3,).
        axes: unit axis directions as columns (matching ``semi_axes``), shape (3, 3).
    """

    center: np.ndarray
    semi_axes: np.ndarray
    axes: np.ndarray

    @property
    def volume(self) -> float:
        """4/3 pi a b c [m^3]."""
        return float(4.0 / 3.0 * np.pi * np.prod(self.semi_axes))


def fit_ellipsoid(points: np.ndarray) -> Ellipsoid:
    """Moment fit: a uniform solid ellipsoid has variance a^2 / 5 along a semi-axis a.

    Args:
        points: points spread uniformly over the solid [m], shape (N, 3) (voxel centres).
    """
    center = points.mean(axis=0)
    cov = np.cov((points - center).T) if points.shape[0] > 1 else np.zeros((3, 3))
    values, vectors = np.linalg.eigh(cov)
    order = np.argsort(values)[::-1]
    return Ellipsoid(
        center=center,
        semi_axes=np.sqrt(5.0 * np.maximum(values[order], 0.0)),
        axes=vectors[:, order],
    )


def boundary_voxels(grid: VoxelGrid, occupied: np.ndarray) -> np.ndarray:
    """Occupied voxels with at least one empty face neighbour (or on the grid edge).

    Args:
        occupied: occupancy, shape (V,) bool.

    Returns:
        bool mask, shape (V,).
    """
    solid = occupied.reshape(grid.shape)
    padded = np.pad(solid, 1, constant_values=False)
    inner = np.ones_like(solid)
    for axis in range(3):
        for step in (-1, 1):
            inner &= np.roll(padded, step, axis=axis)[1:-1, 1:-1, 1:-1]
    return (solid & ~inner).ravel()


def hull_volume(points: np.ndarray) -> float:
    """Volume of the convex hull of ``points`` [m^3] (0 for flat or too few points)."""
    if points.shape[0] < 4:
        return 0.0
    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def azimuth_span(hist_xy: np.ndarray, lo: float, h: float, bins: int = 360) -> float:
    """Angular range of the workspace about the base z axis [rad].

    360 deg minus the widest azimuth gap with no sample, from the XY projection histogram.

    Args:
        hist_xy: samples per XY pixel, shape (n, n).
        lo: lower corner of the histogram in x and y [m]; h: pixel size [m].
    """
    ix, iy = np.nonzero(hist_xy)
    x = lo + (ix + 0.5) * h
    y = lo + (iy + 0.5) * h
    keep = np.hypot(x, y) > 1.5 * h  # pixels on the axis have every azimuth
    if not keep.any():
        return 0.0
    az = np.arctan2(y[keep], x[keep])
    filled = np.zeros(bins, dtype=bool)
    filled[((az + np.pi) / (2 * np.pi) * bins).astype(int) % bins] = True
    if filled.all():
        return 2 * np.pi
    # longest run of empty bins on the circle
    empty = np.concatenate([~filled, ~filled])
    best = run = 0
    for e in empty:
        run = run + 1 if e else 0
        best = max(best, run)
    best = min(best, bins)
    return float(2 * np.pi * (bins - best) / bins)

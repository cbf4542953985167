"""A fixed sphere of approach directions and a fast nearest-direction lookup."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from arm.errors import InvalidInput

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))  # [rad]
MAX_DIRECTIONS = 512


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` near-uniform unit directions on the sphere (Fibonacci lattice), shape (n, 3)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_DIRECTIONS:
        raise InvalidInput("directions", n, f"an integer 2..{MAX_DIRECTIONS}")
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    rho = np.sqrt(1.0 - z * z)
    phi = GOLDEN_ANGLE * np.arange(n)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


@dataclass(frozen=True)
class DirectionSet:
    """Unit approach directions and a cube-map table giving the nearest one to any unit vector.

    Attributes:
        vectors: unit directions, shape (D, 3).
        table: cube-map lookup, shape (6, n, n) int32: face (+x, -x, +y, -y, +z, -z), then the
            two remaining coordinates divided by the largest one, binned over [-1, 1].
        spacing: typical angle between neighbouring directions [rad] (sqrt(4 pi / D)).
    """

    vectors: np.ndarray
    table: np.ndarray
    spacing: float

    @property
    def count(self) -> int:
        """Number of directions D."""
        return int(self.vectors.shape[0])

    @property
    def words(self) -> int:
        """64-bit words needed for a bit set over the directions."""
        return (self.count + 63) // 64

    def nearest(self, a: np.ndarray) -> np.ndarray:
        """Exact nearest direction index for unit vectors ``a``, shape (N, 3) -> (N,)."""
        return np.argmax(np.asarray(a, dtype=float) @ self.vectors.T, axis=1)

    def within_cone(self, axis: np.ndarray, half_angle: float) -> np.ndarray:
        """Which directions lie within ``half_angle`` [rad] of each unit ``axis`` (N, 3) -> (N, D).

        A cone narrower than the direction spacing still keeps the nearest direction, so a
        picking cone never comes out empty only because of the discretisation.
        """
        axis = np.atleast_2d(np.asarray(axis, dtype=float))
        dots = axis @ self.vectors.T
        inside = dots >= np.cos(half_angle)
        inside[np.arange(axis.shape[0]), np.argmax(dots, axis=1)] = True
        return inside

    def pack(self, mask: np.ndarray) -> np.ndarray:
        """Bool masks (N, D) as bit sets (N, W) uint64 (bit d of word d // 64)."""
        mask = np.atleast_2d(mask)
        out = np.zeros((mask.shape[0], self.words), dtype=np.uint64)
        for d in range(self.count):
            out[:, d >> 6] |= mask[:, d].astype(np.uint64) << np.uint64(d & 63)
        return out

    def unpack(self, bits: np.ndarray) -> np.ndarray:
        """Bit sets (N, W) uint64 as bool masks (N, D)."""
        bits = np.atleast_2d(bits)
        d = np.arange(self.count)
        return ((bits[:, d >> 6] >> (d & 63).astype(np.uint64)) & np.uint64(1)).astype(bool)


@lru_cache(maxsize=8)
def direction_set(n: int, table_cells: int = 96) -> DirectionSet:
    """A Fibonacci sphere of ``n`` directions with its cube-map lookup table.

    Args:
        n: number of directions (2..512).
        table_cells: cells per cube-face side; 96 gives cells of about 1.2 deg, far finer than
            the spacing of 200 directions (about 14 deg), so the lookup differs from the exact
            nearest direction only next to Voronoi borders (about 2% of unit vectors for 100
            directions, each then off by a fraction of a degree).

    Cached: the same (n, table_cells) returns the same (read-only) object.
    """
    vectors = fibonacci_sphere(n)
    centres = (np.arange(table_cells) + 0.5) / table_cells * 2.0 - 1.0
    u, v = np.meshgrid(centres, centres, indexing="ij")
    ones = np.ones_like(u)
    faces = [
        (ones, u, v),
        (-ones, u, v),
        (u, ones, v),
        (u, -ones, v),
        (u, v, ones),
        (u, v, -ones),
    ]
    table = np.empty((6, table_cells, table_cells), dtype=np.int32)
    for f, (x, y, z) in enumerate(faces):
        a = np.stack([x, y, z], axis=-1).reshape(-1, 3)
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        table[f] = np.argmax(a @ vectors.T, axis=1).reshape(table_cells, table_cells)
    vectors.setflags(write=False)
    table.setflags(write=False)
    return DirectionSet(vectors=vectors, table=table, spacing=float(np.sqrt(4 * np.pi / n)))

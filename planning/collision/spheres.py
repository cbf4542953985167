"""Conservative sphere covers: sets of spheres whose union CONTAINS a body's geometry.

Because every cover contains its geometry, the distance between covers (or from a cover to an
obstacle) is a lower bound on the exact distance, and a cover that touches nothing proves the
exact geometry touches nothing. Covers never under-approximate; they are only as tight as the
chosen sphere size. Each function returns an array (S, 4): centre x, y, z [m] and radius [m],
in the geometry's own frame. Mesh covers (:func:`cover_mesh`) place their centres inside the
body, so each sphere pokes out of the mesh by at most a stated tolerance.
"""

from __future__ import annotations

import numpy as np

from arm.errors import InvalidInput
from planning.collision.mesh_cover import cached_medial_cover, medial_cover

MESH_TOLERANCE = 0.002  # [m] default outward excess of mesh covers


def cover_mesh(
    vertices: np.ndarray,
    triangles: np.ndarray,
    tolerance: float = MESH_TOLERANCE,
    *,
    cell: float | None = None,
    cache: bool = False,
) -> np.ndarray:
    """Spheres containing every triangle of a mesh, each poking out of the body by at most
    ``tolerance`` [m] (centres inside the body; see :mod:`planning.collision.mesh_cover`).

    Args:
        vertices: (V, 3) [m]. triangles: (T, 3) vertex indices.
        tolerance: largest outward excess of a sphere over the body [m] (closed, outward
            oriented meshes; the containment holds for any triangle soup).
        cell: when given, the surface cover of :func:`cover_surface` with this grid size [m]
            instead (spheres centred on the surface, excess up to about the cell size).
        cache: reuse covers stored on disk (``~/.cache/harvest-arm/mesh-covers``).
    """
    if cell is not None:
        return cover_surface(vertices, triangles, cell)
    if not tolerance > 0:
        raise InvalidInput("tolerance", tolerance, "a positive distance [m]")
    return (cached_medial_cover if cache else medial_cover)(vertices, triangles, tolerance)


def cover_surface(vertices: np.ndarray, triangles: np.ndarray, cell: float = 0.03) -> np.ndarray:
    """Spheres containing every triangle of a mesh, centred on the surface.

    Triangles are split (edge midpoints) until no edge is longer than ``cell / 2``; each piece
    goes to the grid cell of edge ``cell`` [m] holding its centroid, and each cell gets the
    smallest sphere about its pieces' bounding-box centre that contains all their vertices.
    A ball containing a triangle's three vertices contains the triangle (balls are convex), so
    the union contains the mesh surface exactly, without sampling error.

    Args:
        vertices: (V, 3) [m]. triangles: (T, 3) vertex indices. cell: grid size [m].
    """
    tri = np.asarray(vertices, float)[np.asarray(triangles, np.int64)]  # (T, 3, 3)
    limit = cell / 2
    while True:
        edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        long = edges > limit
        if not long.any():
            break
        t = tri[long]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        split = np.concatenate(
            [np.stack(s, axis=1) for s in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
        )
        tri = np.concatenate([tri[~long], split])
    keys = np.floor(tri.mean(axis=1) / cell).astype(np.int64)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    n = int(group.max()) + 1
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    for k in range(3):
        np.minimum.at(lo, group, tri[:, k])
        np.maximum.at(hi, group, tri[:, k])
    center = (lo + hi) / 2
    radius = np.zeros(n)
    for k in range(3):
        np.maximum.at(radius, group, np.linalg.norm(tri[:, k] - center[group], axis=1))
    return np.column_stack([center, radius * (1 + 1e-9) + 1e-9])


def cover_segment(p_from: np.ndarray, p_to: np.ndarray, radius: float) -> np.ndarray:
    """Spheres containing a capsule of ``radius`` [m] about the segment p_from -> p_to [m].

    Centres are spaced s <= radius along the axis with radius sqrt(r^2 + (s/2)^2): each ball
    contains the slab of the capsule within s/2 of its centre (and the end caps).
    """
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    length = float(np.linalg.norm(p_to - p_from))
    count = max(1, int(np.ceil(length / radius)))
    s = length / count
    t = np.linspace(0.0, 1.0, count + 1)
    centers = p_from + t[:, None] * (p_to - p_from)
    r = np.full(count + 1, np.hypot(radius, s / 2) * (1 + 1e-9))
    return np.column_stack([centers, r])


def cover_cylinder(radius: float, length: float) -> np.ndarray:
    """Spheres containing a cylinder along local z, centred at the origin."""
    half = np.array([0.0, 0.0, length / 2])
    return cover_segment(-half, half, radius)


def cover_box(size: np.ndarray, cell: float = 0.05) -> np.ndarray:
    """Spheres containing a box of edge lengths ``size`` [m] centred at the origin.

    The box is cut into a grid of sub-boxes with edges <= ``cell``; each gets its circumsphere.
    """
    size = np.asarray(size, float)
    counts = np.maximum(1, np.ceil(size / cell).astype(int))
    step = size / counts
    axes = [(-size[k] / 2 + step[k] * (np.arange(counts[k]) + 0.5)) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.full(len(grid), np.linalg.norm(step) / 2 * (1 + 1e-9))
    return np.column_stack([grid, r])


def transform_spheres(X_AB: np.ndarray, spheres_B: np.ndarray) -> np.ndarray:
    """Sphere centres moved from frame B to frame A (radii unchanged)."""
    c = spheres_B[:, :3] @ X_AB[:3, :3].T + X_AB[:3, 3]
    return np.column_stack([c, spheres_B[:, 3]])

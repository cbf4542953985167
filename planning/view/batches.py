"""Unit shapes, the fruits as one batched (instanced) mesh, and ground planes as grid lines.

A browser draws each scene node with its own draw call; 72 fruits as one node each spent a
software renderer's frame on those calls. The fruits are instances of a unit sphere scaled
and placed in B, all in one node; the batch keeps the table from instance index to fruit id
(:attr:`Batch.ids`), so a click reports which fruit, and moving a fruit (picked, in the bin)
re-sends only the instance positions. Obstacles, which never move, are merged into plain
meshes instead (:mod:`planning.view.merged`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import viser

from planning.scene import Scene
from planning.view.scene_nodes import ground_size, node_name
from planning.view.scene_nodes import wxyz as quaternion
from planning.view.style import RGB, obstacle_color

#: [m] between the lines drawn for a ground plane (each long line costs a software renderer
#: per scan line it crosses: 0.5 m took about twice as long)
GRID_CELL = 1.0


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """A cube of edge 1 centred at the origin: vertices (24, 3), triangles (12, 3).

    Each face has its own four vertices, so the flat faces shade flat.
    """
    V, F = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            base = len(V)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = 0.5 * sign, 0.5 * a, 0.5 * b
                V.append(p)
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            F += [(base + i, base + j, base + k) for i, j, k in quad]
    return np.array(V), np.array(F, dtype=np.int64)


def unit_sphere(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A sphere of radius 1 centred at the origin: an icosahedron whose triangles are split
    in four ``subdivisions`` times, new vertices pushed out to the sphere (80 triangles at 1:
    software WebGL pays per triangle, and fruits are small on screen)."""
    t = (1 + 5**0.5) / 2
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]  # fmt: skip
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]  # fmt: skip
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions):
        middle: dict[tuple[int, int], int] = {}

        def mid(i: int, j: int, middle: dict = middle) -> int:
            key = (min(i, j), max(i, j))
            if key not in middle:
                m = V[i] + V[j]
                V.append(m / np.linalg.norm(m))
                middle[key] = len(V) - 1
            return middle[key]

        F = [
            f
            for a, b, c in F
            for f in ((a, mid(a, b), mid(c, a)), (b, mid(b, c), mid(a, b)),
                      (c, mid(c, a), mid(b, c)), (mid(a, b), mid(b, c), mid(c, a)))
        ]  # fmt: skip
    return np.array(V), np.array(F, dtype=np.int64)


def unit_cylinder(segments: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of radius 1 and length 1 along z, centred at the origin, with flat caps."""
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    side = [np.column_stack([ring, np.full(segments, z)]) for z in (-0.5, 0.5)]
    V = np.vstack([*side, *side, [[0, 0, -0.5], [0, 0, 0.5]]])
    F = []
    n = segments
    for k in range(n):
        a, b = k, (k + 1) % n
        F += [(a, b, n + b), (a, n + b, n + a)]  # side
        F += [(4 * n, 2 * n + b, 2 * n + a)]  # bottom cap, facing -z
        F += [(4 * n + 1, 3 * n + a, 3 * n + b)]  # top cap, facing +z
    return V, np.array(F, dtype=np.int64)


UNIT_MESHES = {"box": unit_box, "sphere": unit_sphere, "cylinder": unit_cylinder}


@dataclass
class Batch:
    """Instances of one unit shape: poses in B, scales, colours and what each one draws.

    Attributes:
        shape: ``box``, ``sphere`` or ``cylinder``.
        positions: instance origins in B [m], shape (N, 3).
        wxyzs: instance orientations (w, x, y, z), shape (N, 4).
        scales: per-axis scales of the unit shape [m], shape (N, 3).
        colors: RGB, shape (N, 3).
        ids: instance k draws obstacle or fruit ``ids[k]``.
    """

    shape: str
    positions: list = field(default_factory=list)
    wxyzs: list = field(default_factory=list)
    scales: list = field(default_factory=list)
    colors: list = field(default_factory=list)
    ids: list[str] = field(default_factory=list)

    def add(self, X: np.ndarray, scale: float | Sequence[float], color: RGB, name: str) -> None:
        self.positions.append(np.asarray(X[:3, 3], float))
        self.wxyzs.append(quaternion(X))
        self.scales.append(np.asarray(scale, float) * np.ones(3))
        self.colors.append(color)
        self.ids.append(name)


def grid_lines(size: float, cell: float = GRID_CELL) -> np.ndarray:
    """Line segments (L, 2, 3) [m] of a square grid of edge ``size`` in the local z = 0 plane,
    centred at the origin, lines ``cell`` apart (the outline included)."""
    n = max(1, int(np.ceil(size / cell / 2)))
    half = n * cell
    ticks = np.linspace(-half, half, 2 * n + 1)
    lines = [((x, -half, 0.0), (x, half, 0.0)) for x in ticks]
    lines += [((-half, y, 0.0), (half, y, 0.0)) for y in ticks]
    return np.array(lines, dtype=float)


def draw_batch(
    server: viser.ViserServer, name: str, batch: Batch, opacity: float | None = None
) -> viser.BatchedMeshHandle:
    """One batched mesh node ``name`` drawing every instance of ``batch``."""
    V, F = UNIT_MESHES[batch.shape]()
    return server.scene.add_batched_meshes_simple(
        name,
        V,
        F,
        batched_wxyzs=np.array(batch.wxyzs, dtype=float).reshape(-1, 4),
        batched_positions=np.array(batch.positions, dtype=float).reshape(-1, 3),
        batched_scales=np.array(batch.scales, dtype=float).reshape(-1, 3),
        batched_colors=np.array(batch.colors, dtype=np.uint8).reshape(-1, 3),
        opacity=opacity,
        lod="off",
        cast_shadow=False,
        receive_shadow=False,
    )


def add_planes(server: viser.ViserServer, scene: Scene) -> dict[str, str]:
    """Each plane (ground) as grid lines on it, node ``/scene/obstacles/plane_<name>`` posed
    at the plane's frame X_BO; returns {node: obstacle name}."""
    size = ground_size(scene)
    drawn = {}
    for o in scene.obstacles:
        if o.type != "plane":
            continue
        name = node_name("scene", "obstacles", f"plane_{o.name}")
        color, _ = obstacle_color(o)
        server.scene.add_line_segments(
            name, grid_lines(size), color, thickness=1.5, thickness_units="screen",
            wxyz=quaternion(o.X_BO), position=o.X_BO[:3, 3],
        )  # fmt: skip
        drawn[name] = o.name
    return drawn

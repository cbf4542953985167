"""Helpers of the viewer's scene nodes: node names, quaternions, the capsule mesh and the size
of the drawn ground; poses are in the arm base frame B (the viewer's world)."""

from __future__ import annotations

import re

import numpy as np

from planning.scene import Scene

GROUND_MARGIN = 1.0  # [m] beyond the farthest obstacle or fruit


def node_name(*parts: str) -> str:
    """A viser node path from parts (``/`` and spaces inside a part become ``_``)."""
    return "/" + "/".join(re.sub(r"[/\s]+", "_", str(p)) or "_" for p in parts)


def wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (the top-left 3x3 of ``R``).

    Shepperd's method: the largest of the four squared components is taken from the trace
    or a diagonal, the others from the off-diagonal sums and differences (no square root of
    a small number). The sign makes w >= 0.
    """
    m = np.asarray(R, float)[:3, :3]
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        w = 0.5 * np.sqrt(1.0 + trace)
        q = [w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
             (m[1, 0] - m[0, 1]) / (4 * w)]  # fmt: skip
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(4)
        v[1 + i] = 0.5 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0))
        v[0] = (m[k, j] - m[j, k]) / (4 * v[1 + i])
        v[1 + j] = (m[j, i] + m[i, j]) / (4 * v[1 + i])
        v[1 + k] = (m[k, i] + m[i, k]) / (4 * v[1 + i])
        q = v
    q = np.asarray(q, float)
    return q if q[0] >= 0 else -q


def capsule_mesh(radius: float, length: float, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m] and triangles (F, 3) of a capsule along z centred at the origin.

    A UV sphere of ``radius`` whose upper half is moved up and lower half down by
    ``length / 2``; the band between the two equator rings is the cylinder.
    """
    rings = segments // 2  # latitude steps per hemisphere
    vertices = []
    for i in range(2 * rings + 2):  # rings 0..rings upper hemisphere, rings+1.. lower
        upper = i <= rings
        theta = (np.pi / 2) * (1 - i / rings) if upper else -(np.pi / 2) * ((i - rings - 1) / rings)
        z = radius * np.sin(theta) + (length / 2 if upper else -length / 2)
        r = radius * np.cos(theta)
        for k in range(segments):
            phi = 2 * np.pi * k / segments
            vertices.append((r * np.cos(phi), r * np.sin(phi), z))
    faces = []
    for i in range(2 * rings + 1):
        for k in range(segments):
            a, b = i * segments + k, i * segments + (k + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, c, b), (b, c, d)]
    return np.array(vertices), np.array(faces, dtype=np.int64)


def ground_size(scene: Scene) -> float:
    """Edge [m] of the square drawn for a ground plane: the scene's extent plus a margin."""
    points = [o.center[:2] for o in scene.obstacles if o.type != "plane"]
    points += [f.center[:2] for f in scene.fruits]
    reach = float(np.max(np.abs(points))) if points else 1.0
    return 2 * (max(reach, 1.0) + GROUND_MARGIN)

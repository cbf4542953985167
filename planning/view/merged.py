"""Static obstacles merged into one mesh per material: one node, one draw call each.

Obstacles do not move, so each one is placed in the arm base frame B once (in Python) and
the obstacles of one contact class and colour are concatenated into a single plain mesh.
In a software renderer (headless Chromium's SwiftShader) this costs far less than
instancing: viser draws batched meshes with a per-instance matrix read from a texture at
every vertex, and the bench orchard's 474 leaves as instances took 17-23 ms of each frame
against 5 ms merged. Each mesh keeps the table from piece to obstacle (:attr:`MergedMesh.ids`,
:attr:`MergedMesh.starts`), so the tests check that every obstacle is drawn where the scene
puts it. Ground planes are drawn as grid lines instead (:func:`planning.view.batches.add_planes`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import viser

from planning.scene import Primitive, Scene
from planning.view.batches import unit_box, unit_cylinder, unit_sphere
from planning.view.scene_nodes import capsule_mesh, node_name
from planning.view.style import RGB, contact_class, obstacle_color, obstacle_material

#: Around a capsule's axis: 144 triangles, or 84 for one thinner than THIN_CAPSULE (branches,
#: wires: a software renderer pays about a microsecond per triangle)
CAPSULE_SEGMENTS = 8
THIN_CAPSULE_SEGMENTS = 6
THIN_CAPSULE = 0.05  # [m] radius
SPHERE_SUBDIVISIONS = 1  # icosahedron splits: 80 triangles
CYLINDER_SEGMENTS = 12
#: [m] a box no thicker than this (a leaf) is drawn as its two broad faces: 4 triangles, not
#: 12 (its four sides would be slivers; 474 leaves took 5-10 ms of a frame as whole boxes)
LEAF_THICKNESS = 0.02


@dataclass(frozen=True)
class MergedMesh:
    """Obstacles of one material as one mesh in B.

    Attributes:
        color: RGB of the whole mesh.
        opacity: None (opaque) or the see-through opacity in (0, 1).
        vertices: (V, 3) [m] in B, the pieces one after another.
        faces: (F, 3) vertex indices.
        ids: piece k draws obstacle ``ids[k]``.
        starts: piece k is ``vertices[starts[k]:starts[k + 1]]``; (K + 1,).
    """

    color: RGB
    opacity: float | None
    vertices: np.ndarray
    faces: np.ndarray
    ids: list[str]
    starts: np.ndarray

    @classmethod
    def from_pieces(
        cls, color: RGB, opacity: float | None, pieces: list[tuple[str, np.ndarray, np.ndarray]]
    ) -> MergedMesh:
        """Concatenate ``pieces`` (name, vertices (n, 3) [m] in B, triangles (m, 3))."""
        sizes = [len(V) for _, V, _ in pieces]
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        offsets = zip(pieces, starts[:-1], strict=True)
        faces = [np.asarray(F, dtype=np.int64) + s for (_, _, F), s in offsets]
        return cls(
            color,
            opacity,
            np.vstack([V for _, V, _ in pieces]),
            np.vstack(faces),
            [name for name, _, _ in pieces],
            starts,
        )

    def piece(self, k: int) -> np.ndarray:
        """Vertices (n, 3) [m] in B of piece ``k``."""
        return self.vertices[self.starts[k] : self.starts[k + 1]]


def broad_faces(size: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The two faces of the unit box across its thinnest axis (of a box of edges ``size``):
    vertices (8, 3), triangles (4, 3), facing outwards."""
    V, F = unit_box()
    axis = int(np.argmin(size))
    keep = [f for f in F if np.ptp(V[f, axis]) == 0.0]  # in the face at -1/2 or +1/2
    used = np.unique(keep)
    index = -np.ones(len(V), dtype=np.int64)
    index[used] = np.arange(len(used))
    return V[used], index[np.array(keep)]


def primitive_mesh(p: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m] in B and triangles (F, 3) of a box, sphere, cylinder or capsule
    posed at X_BO (a capsule or cylinder along the local z, centred at the origin)."""
    if p.type == "box":
        V, F = unit_box() if min(p.size) > LEAF_THICKNESS else broad_faces(p.size)
        V = V * np.asarray(p.size, float)
    elif p.type == "sphere":
        V, F = unit_sphere(SPHERE_SUBDIVISIONS)
        V = V * p.radius
    elif p.type == "cylinder":
        V, F = unit_cylinder(CYLINDER_SEGMENTS)
        V = V * np.array([p.radius, p.radius, p.length])
    elif p.type == "capsule":
        thin = p.radius < THIN_CAPSULE
        V, F = capsule_mesh(p.radius, p.length, THIN_CAPSULE_SEGMENTS if thin else CAPSULE_SEGMENTS)
    else:
        raise ValueError(f"no mesh for a {p.type}")
    X = np.asarray(p.X_BO, float)
    return V @ X[:3, :3].T + X[:3, 3], F


def obstacle_meshes(scene: Scene) -> dict[str, MergedMesh]:
    """The scene's obstacles but planes, merged by ``<contact class>_<material>`` (e.g.
    ``hard_wood``, ``hard_wire``, ``soft_canopy``) in the scene's order."""
    pieces: dict[str, list] = {}
    looks: dict[str, tuple[RGB, float | None]] = {}
    for o in scene.obstacles:
        if o.type == "plane":
            continue  # drawn as grid lines: a filled plane costs a software renderer dearly
        contact = contact_class(o)
        key = f"{contact}_{obstacle_material(o)}"
        color, opacity = obstacle_color(o)
        looks.setdefault(key, (color, opacity if opacity < 1.0 else None))
        pieces.setdefault(key, []).append((o.name, *primitive_mesh(o)))
    return {key: MergedMesh.from_pieces(*looks[key], pieces[key]) for key in pieces}


def add_obstacle_meshes(server: viser.ViserServer, scene: Scene) -> dict[str, MergedMesh]:
    """Draw every obstacle but planes as nodes ``/scene/obstacles/<class>_<material>``;
    returns the meshes by node name."""
    drawn = {}
    for key, mesh in obstacle_meshes(scene).items():
        name = node_name("scene", "obstacles", key)
        server.scene.add_mesh_simple(
            name, mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32),
            color=mesh.color, opacity=mesh.opacity, cast_shadow=False, receive_shadow=False,
        )  # fmt: skip
        drawn[name] = mesh
    return drawn

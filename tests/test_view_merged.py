"""Static obstacles merged into one mesh per material: every obstacle is one piece of a mesh,
and every piece lies on the surface the scene file describes (checked against the file's
own numbers: centres, radii, segment ends, half extents)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from planning.scene import scene_from_dict
from planning.view.merged import obstacle_meshes
from planning.view.style import SOFT_OPACITY

SCENE = {
    "obstacles": [
        {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3},
        {"name": "trunk", "type": "cylinder", "radius": 0.08, "length": 1.8,
         "xyz": [1.2, 0.0, 0.3], "rpy": [0.1, 0.2, 0.3]},
        {"name": "branch", "type": "capsule", "from": [1.2, 0.0, 0.5], "to": [0.8, 0.5, 0.9],
         "radius": 0.03},
        {"name": "wire", "type": "wire", "from": [0.5, -1.0, 0.2], "to": [0.5, 1.0, 0.2],
         "radius": 0.004},
        {"name": "leaf", "type": "box", "size": [0.06, 0.04, 0.01], "xyz": [0.9, 0.3, 0.8],
         "rpy": [0.2, 0.1, 0.4], "contact": "soft"},
        {"name": "leaf2", "type": "box", "size": [0.05, 0.05, 0.01], "xyz": [0.7, 0.2, 0.9],
         "contact": "soft"},
        {"name": "hedge", "type": "box", "size": [0.3, 0.5, 0.1], "xyz": [0.2, 0.9, 0.0],
         "rpy": [0.0, 0.3, 0.0], "contact": "soft"},
        {"name": "post", "type": "capsule", "from": [0.0, 1.2, -0.3], "to": [0.0, 1.2, 0.8],
         "radius": 0.08},
        {"name": "stone", "type": "sphere", "center": [0.6, -0.8, -0.2], "radius": 0.1},
    ],
    "fruits": [],
}  # fmt: skip


def _segment_distance(P: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    u = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + u[:, None] * ab), axis=1)


def _pieces() -> tuple[dict, dict[str, np.ndarray]]:
    meshes = obstacle_meshes(scene_from_dict(SCENE))
    by_name = {}
    for mesh in meshes.values():
        assert mesh.starts[-1] == len(mesh.vertices) and len(mesh.starts) == len(mesh.ids) + 1
        assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
        for k, name in enumerate(mesh.ids):
            assert name not in by_name  # each obstacle is drawn once
            by_name[name] = mesh.piece(k)
    return meshes, by_name


def test_one_mesh_per_contact_class_and_material():
    meshes, by_name = _pieces()
    assert {k: v.ids for k, v in meshes.items()} == {
        "hard_wood": ["trunk", "branch", "post"],
        "hard_wire": ["wire"],
        "soft_canopy": ["leaf", "leaf2", "hedge"],
        "hard_solid": ["stone"],
    }
    assert meshes["soft_canopy"].opacity == SOFT_OPACITY
    assert all(meshes[k].opacity is None for k in ("hard_wood", "hard_wire", "hard_solid"))
    assert set(by_name) == {o["name"] for o in SCENE["obstacles"]} - {"ground"}  # grid lines


def test_every_piece_lies_on_its_obstacle():
    _, by_name = _pieces()
    stone = by_name["stone"]
    np.testing.assert_allclose(np.linalg.norm(stone - [0.6, -0.8, -0.2], axis=1), 0.1, atol=1e-9)
    # capsules (a branch, a wire): every vertex one radius from the segment, both ends reached
    for name, r in (("branch", 0.03), ("wire", 0.004), ("post", 0.08)):
        o = next(o for o in SCENE["obstacles"] if o["name"] == name)
        a, b = np.array(o["from"], float), np.array(o["to"], float)
        V = by_name[name]
        np.testing.assert_allclose(_segment_distance(V, a, b), r, atol=1e-9)
        t = (V - a) @ ((b - a) / np.linalg.norm(b - a))  # along the axis from a
        assert np.isclose(t.min(), -r) and np.isclose(t.max(), np.linalg.norm(b - a) + r)
    # boxes: the rotated half extents around the centre (every vertex is a corner)
    for name, rpy, centre, half in (
        ("leaf", [0.2, 0.1, 0.4], [0.9, 0.3, 0.8], [0.03, 0.02, 0.005]),
        ("hedge", [0.0, 0.3, 0.0], [0.2, 0.9, 0.0], [0.15, 0.25, 0.05]),
    ):
        local = (by_name[name] - centre) @ Rotation.from_euler("xyz", rpy).as_matrix()
        np.testing.assert_allclose(np.abs(local), np.broadcast_to(half, local.shape))
    # cylinder: radius 8 cm about its axis, 0.9 m either side of the centre along it
    R = Rotation.from_euler("xyz", [0.1, 0.2, 0.3]).as_matrix()
    local = (by_name["trunk"] - [1.2, 0.0, 0.3]) @ R
    radial = np.linalg.norm(local[:, :2], axis=1)
    assert np.allclose(radial.max(), 0.08) and np.all(radial <= 0.08 + 1e-12)
    assert np.allclose(np.abs(local[:, 2]), 0.9)


def _triangles(meshes: dict, name: str) -> int:
    mesh = next(m for m in meshes.values() if name in m.ids)
    k = mesh.ids.index(name)
    first = mesh.faces[:, 0]
    return int(np.sum((first >= mesh.starts[k]) & (first < mesh.starts[k + 1])))


def test_leaves_and_thin_capsules_take_fewer_triangles():
    meshes, by_name = _pieces()
    # a leaf (no thicker than 2 cm): its two broad faces, the corners of both
    assert _triangles(meshes, "leaf") == 4 and len(by_name["leaf"]) == 8
    assert _triangles(meshes, "hedge") == 12  # a thicker box keeps its sides
    # capsules: 6 segments around a branch or wire, 8 around a trunk or post
    assert _triangles(meshes, "branch") == _triangles(meshes, "wire") == 2 * 6 * 7
    assert _triangles(meshes, "post") == 2 * 8 * 9


def test_faces_of_each_piece_face_outwards():
    meshes, _ = _pieces()
    for mesh in meshes.values():
        V, F = mesh.vertices, mesh.faces
        for k in range(len(mesh.ids)):
            lo, hi = mesh.starts[k], mesh.starts[k + 1]
            mine = F[(F[:, 0] >= lo) & (F[:, 0] < hi)]
            assert np.all((mine >= lo) & (mine < hi))  # a piece's triangles use its vertices
            n = np.cross(V[mine[:, 1]] - V[mine[:, 0]], V[mine[:, 2]] - V[mine[:, 0]])
            big = np.linalg.norm(n, axis=1) > 1e-12  # the capsule poles' slivers have none
            out = V[mine].mean(axis=1) - V[lo:hi].mean(axis=0)  # convex pieces
            assert np.all(np.einsum("ij,ij->i", n[big], out[big]) > 0)

"""The unit shapes the viewer draws (closed, facing outwards, of unit size) and the ground's
grid lines."""

from __future__ import annotations

import numpy as np
import pytest

from planning.scene import scene_from_dict
from planning.view.batches import unit_box, unit_cylinder, unit_sphere

SCENE = {  # the ground and a stone 2.5 m out: the grid reaches beyond it
    "obstacles": [
        {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3},
        {"name": "stone", "type": "sphere", "center": [2.5, -0.8, -0.2], "radius": 0.1},
    ],
    "fruits": [],
}


@pytest.mark.parametrize("make", [unit_box, unit_cylinder, unit_sphere])
def test_unit_shapes_are_closed_and_face_outwards(make):
    V, F = make()
    # closed surface: each edge (between vertex positions; faces keep their own vertices for
    # flat shading) is shared by exactly two triangles
    _, same = np.unique(np.round(V, 9), axis=0, return_inverse=True)
    G = same.reshape(-1)[F]
    edges = np.sort(np.concatenate([G[:, [0, 1]], G[:, [1, 2]], G[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    centroids = V[F].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)  # convex, centred at 0
    if make is unit_sphere:
        np.testing.assert_allclose(np.linalg.norm(V, axis=1), 1.0, atol=1e-12)
    else:
        extent = [0.5, 0.5, 0.5] if make is unit_box else [1, 1, 0.5]
        np.testing.assert_allclose(np.abs(V).max(axis=0), extent, atol=1e-12)


def test_ground_grid_covers_the_scene_in_its_plane():
    from planning.view.batches import GRID_CELL, grid_lines
    from planning.view.scene_nodes import ground_size

    size = ground_size(scene_from_dict(SCENE))
    L = grid_lines(size)
    assert np.all(L[..., 2] == 0.0)  # in the plane's own z = 0 (the node carries X_BO)
    assert np.abs(L[..., :2]).max() >= size / 2  # reaches the edge of the drawn square
    ticks = np.unique(L[:, 0, 0][L[:, 0, 0] == L[:, 1, 0]])  # lines along y, by their x
    np.testing.assert_allclose(np.diff(ticks), GRID_CELL)

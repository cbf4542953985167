"""The eroded primitives a soft checker is built from are computed once per scene, and again
when the scene's bodies change."""

from __future__ import annotations

import dataclasses

import numpy as np

from planning.collision.soft import eroded, eroded_primitives
from planning.scene import scene_from_dict

DOC = {
    "obstacles": [
        {"name": "leaf0", "type": "box", "size": [0.06, 0.04, 0.002], "xyz": [0.5, 0, 0.4]},
        {
            "name": "branch0",
            "type": "capsule",
            "radius": 0.02,
            "from": [0.4, 0, 0.5],
            "to": [0.6, 0, 0.5],
        },
    ],  # fmt: skip
    "fruits": [{"id": "a", "kind": "apple", "center": [0.5, 0.1, 0.4], "radius": 0.04}],
}


def _same(a, b) -> bool:
    return (
        a.name == b.name
        and a.type == b.type
        and np.allclose(a.X_BO, b.X_BO)
        and all(np.allclose(getattr(a, k), getattr(b, k)) for k in ("size", "radius", "length"))
    )


def test_cached_erosion_is_the_erosion_and_follows_a_changed_scene():
    scene = scene_from_dict(DOC)
    first = eroded_primitives(scene)
    assert eroded_primitives(scene) is first  # computed once
    fresh = [eroded(p) for p in scene.primitives()]
    assert len(first) == len(fresh) and all(_same(a, b) for a, b in zip(first, fresh, strict=True))
    leaf = next(p for p in first if p.name == "leaf0")
    assert leaf.size[2] < DOC["obstacles"][0]["size"][2]  # a soft leaf is eroded
    scene.obstacles.pop()  # the scene changed in place: eroded again
    assert [p.name for p in eroded_primitives(scene)] == ["leaf0", "fruit:a"]
    other = dataclasses.replace(scene, fruits=[])
    assert [p.name for p in eroded_primitives(other)] == ["leaf0"]

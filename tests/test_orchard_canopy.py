"""The orchard canopy generator (planning/canopy.py): the geometry it promises, measured here.

Distances are computed in this file from the primitives' end points and poses (point-segment
distances, points sampled along lines of sight), not with the generator's own helpers.
Tolerances: touching cluster fruit have a centre distance within [r1 + r2, r1 + r2 + 2 mm]
(``TOUCH_GAP``); a fruit against a branch has its surface within [0, 4 mm] of the branch's
(``BRANCH_GAP``); every other fruit keeps >= 5 mm (``CLEARANCE``) from every hard body; 1e-9 m
is allowed for rounding.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planning.canopy import BRANCH_GAP, CLEARANCE, TOUCH_GAP, VIEW_POINT
from planning.contact import CATEGORIES, THIN_BRANCH_DIAMETER
from planning.orchard import generate_orchard
from planning.scene import scene_to_dict

FORMS = [("apple", "spindle"), ("apple", "planar"), ("citrus", "round")]
EPS = 1e-9


def _scenes(kind, form, seeds=range(3)):
    return [generate_orchard(s, canopy="orchard", kind=kind, form=form, trees=3, fruits=72)
            for s in seeds]  # fmt: skip


def _ends(o):
    z, c = o.X_BO[:3, 2], o.X_BO[:3, 3]
    return c - o.length / 2 * z, c + o.length / 2 * z


def _point_segment(p, a, b):
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _surface_gap(fruit, o):
    """Gap [m] between a fruit sphere and a capsule or plane (negative: overlap)."""
    if o.type == "plane":
        n, p0 = o.X_BO[:3, 2], o.X_BO[:3, 3]
        return float((fruit.center - p0) @ n) - fruit.radius
    assert o.type == "capsule", o.type
    return _point_segment(fruit.center, *_ends(o)) - o.radius - fruit.radius


def _inside_box(p, o):
    local = o.X_BO[:3, :3].T @ (p - o.X_BO[:3, 3])
    return bool(np.all(np.abs(local) <= o.size / 2))


@pytest.fixture(scope="module", params=FORMS, ids=[f for _, f in FORMS])
def scenes(request):
    kind, form = request.param
    return kind, form, _scenes(kind, form)


def test_same_seed_same_scene_other_seed_other_scene(scenes):
    kind, form, (first, second, _) = scenes
    again = generate_orchard(0, canopy="orchard", kind=kind, form=form, trees=3, fruits=72)
    assert scene_to_dict(again) == scene_to_dict(first)
    assert scene_to_dict(second) != scene_to_dict(first)


def test_every_category_and_kind(scenes):
    kind, _, all_scenes = scenes
    fruits = [f for s in all_scenes for f in s.fruits]
    assert {f.category for f in fruits} == set(CATEGORIES)
    assert {f.kind for f in fruits} == {kind}
    assert all(len(s.fruits) >= 15 for s in all_scenes)


def test_no_fruits_overlap_and_clusters_touch(scenes):
    for scene in scenes[2]:
        fruits = scene.fruits
        for a, b in itertools.combinations(fruits, 2):
            assert np.linalg.norm(a.center - b.center) >= a.radius + b.radius - EPS
        touching = {
            (a.id, b.id)
            for a, b in itertools.combinations(fruits, 2)
            if np.linalg.norm(a.center - b.center) <= a.radius + b.radius + TOUCH_GAP + EPS
        }
        # clusters: the groups of touching fruit; each is all `cluster` and 2-5 fruits
        group = {f.id: {f.id} for f in fruits}
        for i, j in touching:
            merged = group[i] | group[j]
            for k in merged:
                group[k] = merged
        by_id = {f.id: f for f in fruits}
        for f in fruits:
            if f.category == "cluster":
                assert 2 <= len(group[f.id]) <= 5, (scene.name, f.id, group[f.id])
                assert all(by_id[k].category == "cluster" for k in group[f.id])


def test_fruit_against_branches_and_clear_of_other_hard_bodies(scenes):
    for scene in scenes[2]:
        hard = [o for o in scene.obstacles if o.contact == "hard"]
        branches = [o for o in hard if "branch" in o.name]
        for f in scene.fruits:
            gaps = {o.name: _surface_gap(f, o) for o in hard}
            if f.category == "against_branch":
                rest = min((o.name for o in branches), key=gaps.get)
                assert -EPS <= gaps[rest] <= BRANCH_GAP + EPS, (scene.name, f.id, gaps[rest])
                gaps.pop(rest)
            worst = min(gaps, key=gaps.get)
            assert gaps[worst] >= CLEARANCE - EPS, (scene.name, f.id, worst, gaps[worst])


def test_interior_fruit_behind_a_leaf_from_the_arm(scenes):
    for scene in scenes[2]:
        leaves = [o for o in scene.obstacles if o.name.split("_")[-1].startswith("leaf")]
        interior = [f for f in scene.fruits if f.category == "interior"]
        for f in interior:
            # points every 0.5 mm on the line of sight up to the fruit's surface
            n = int(np.linalg.norm(f.center - VIEW_POINT) / 0.0005)
            u = np.linspace(0.0, 1.0, n)[:, None]
            ray = VIEW_POINT + u * (f.center - VIEW_POINT)
            ray = ray[np.linalg.norm(ray - f.center, axis=1) > f.radius]
            near = [o for o in leaves if np.linalg.norm(o.center - f.center) < 0.3]
            assert any(any(_inside_box(p, o) for p in ray) for o in near), (scene.name, f.id)


def test_contact_classes_of_the_bodies(scenes):
    for scene in scenes[2]:
        for o in scene.obstacles:
            base = o.name.split("_", 1)[-1] if o.name.startswith("tree") else o.name
            if base.startswith("leaf"):
                assert (o.contact, o.max_depth) == ("soft", 0.05)
            elif base.startswith("shoot"):
                assert o.contact == "soft" and 2 * o.radius <= THIN_BRANCH_DIAMETER
            elif base.startswith(("branch", "trunk", "wire")) or o.type == "plane":
                assert o.contact == "hard", o.name
                if base.startswith("branch"):
                    assert 2 * o.radius > THIN_BRANCH_DIAMETER
            else:
                raise AssertionError(f"unexpected body {o.name}")
        assert all(f.contact == "soft" for f in scene.fruits)


def test_planar_has_wires_and_bad_options_are_named():
    scene = generate_orchard(0, canopy="orchard", form="planar")
    assert any(o.name.startswith("wire") and o.contact == "hard" for o in scene.obstacles)
    from arm.errors import UnknownName

    with pytest.raises(UnknownName, match="^canopy: got 'dense'"):
        generate_orchard(0, canopy="dense")
    with pytest.raises(UnknownName, match="^form: got 'round'"):
        generate_orchard(0, canopy="orchard", kind="apple", form="round")
    with pytest.raises(UnknownName, match="^kind: got 'citrus'"):
        generate_orchard(0, kind="citrus")  # the sparse canopy has no citrus


def test_grape_row_is_the_trellis_with_categories():
    """Grapes in the orchard canopy: the trellis row as before, each bunch ``isolated``."""
    grape = generate_orchard(2, canopy="orchard", kind="grape", fruits=6)
    before = generate_orchard(2, kind="grape", fruits=6)
    assert [f.category for f in grape.fruits] == ["isolated"] * len(before.fruits)
    for a, b in zip(grape.fruits, before.fruits, strict=True):
        np.testing.assert_array_equal(a.center, b.center)
    assert [o.name for o in grape.obstacles] == [o.name for o in before.obstacles]

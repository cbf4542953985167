"""Scene files, MoveIt import (against values read by hand), and the orchard generator."""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput
from planning.mbm import DEFAULT_DIR, problems_root
from planning.moveit_import import load_moveit_request, load_moveit_scene
from planning.orchard import generate_orchard
from planning.scene import load_scene, scene_from_dict, scene_to_dict

SCENE = {
    "obstacles": [
        {
            "name": "post",
            "type": "box",
            "size": [0.1, 0.2, 1.0],
            "xyz": [1, 0, 0.5],
            "rpy": [0, 0, 0.3],
        },
        {"name": "ball", "type": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1},
        {"name": "pipe", "type": "cylinder", "radius": 0.05, "length": 0.4, "xyz": [0, 1, 0]},
        {"name": "branch", "type": "capsule", "from": [0, 0, 1], "to": [1, 0, 1.5], "radius": 0.03},
        {"name": "wire", "type": "wire", "from": [-1, -1, 2], "to": [-1, 1, 2]},
        {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.5},
        {
            "name": "canopy",
            "type": "points",
            "voxel": 0.1,
            "points": [[0.01, 0.01, 0.01], [0.02, 0.03, 0.04], [0.31, 0.0, 0.0]],
        },
    ],
    "fruits": [
        {
            "id": "a1",
            "kind": "apple",
            "center": [0.6, 0.1, 0.9],
            "radius": 0.04,
            "maturity": 0.8,
            "stem": {"point": [0.6, 0.1, 0.94], "axis": [0, 0, 2]},
        },
    ],
    "home": [0, -1.57, 1.57, -1.57, -1.57, 0],
    "bin": {"xyz": [-0.4, 0, 0.2], "rpy": [3.14159, 0, 0]},
}


def test_scene_dict_round_trip(tmp_path):
    scene = scene_from_dict(SCENE)
    names = [o.name for o in scene.obstacles]
    assert names[:6] == ["post", "ball", "pipe", "branch", "wire", "ground"]
    assert len([o for o in scene.obstacles if o.group == "canopy"]) == 2  # two occupied voxels
    assert scene.fruits[0].stem.axis == pytest.approx([0, 0, 1])
    again = scene_from_dict(scene_to_dict(scene))
    for a, b in zip(scene.obstacles, again.obstacles, strict=True):
        assert a.type == b.type and a.radius == pytest.approx(b.radius)
        assert np.allclose(a.X_BO[:3, 3], b.X_BO[:3, 3])
        assert np.allclose(a.size, b.size)
    branch = scene.obstacles[3]
    assert branch.length == pytest.approx(np.hypot(1.0, 0.5))
    path = tmp_path / "s.yaml"
    import yaml

    path.write_text(yaml.safe_dump(SCENE))
    assert len(load_scene(path).obstacles) == len(scene.obstacles)


def test_world_frame_scene_is_moved_into_the_base_frame():
    d = {
        "frame": "world",
        "robot_base": {"xyz": [1, 2, 0], "rpy": [0, 0, np.pi / 2]},
        "obstacles": [{"name": "b", "type": "sphere", "center": [1, 3, 0.5], "radius": 0.1}],
    }
    # world point (1, 3, 0.5) is 1 m along world y from the base, which is base x
    assert scene_from_dict(d).obstacles[0].center == pytest.approx([1, 0, 0.5])


def test_bad_scene_entries_name_the_field():
    with pytest.raises(InvalidInput, match=r"obstacles\[0\]\.type"):
        scene_from_dict({"obstacles": [{"type": "cone"}]})
    with pytest.raises(InvalidInput, match=r"obstacles\[0\]\.size"):
        scene_from_dict({"obstacles": [{"type": "box", "size": [1, -1, 1]}]})
    with pytest.raises(InvalidInput, match=r"fruits\[0\]\.center"):
        scene_from_dict({"fruits": [{"id": "x", "center": [1, 2]}]})


@pytest.fixture(scope="module")
def mbm_root():
    if not (DEFAULT_DIR / "problems.tar.bz2").exists():
        pytest.skip("MotionBenchMaker data absent")
    return problems_root()


def _yaw(q):
    x, y, z, w = q
    return 2 * np.arctan2(z, w)


def test_moveit_import_reproduces_the_cage_scene(mbm_root):
    """cage_ur5/scene0001.yaml read by hand: 8 boxes; 'base' is 0.7 x 0.7 x 0.04 at
    (0.2087649, 0.7522271, 0.5371388), rotated about z by 2 atan2(0.638043, 0.770001)."""
    scene = load_moveit_scene(mbm_root / "cage_ur5" / "scene0001.yaml")
    assert len(scene.obstacles) == 8
    assert {o.type for o in scene.obstacles} == {"box"}
    base = next(o for o in scene.obstacles if o.name == "base")
    assert base.size == pytest.approx([0.7, 0.7, 0.04])
    assert base.center == pytest.approx(
        [0.2087649192765714, 0.7522271298442013, 0.5371387767074634]
    )
    yaw = _yaw([0, 0, 0.6380427775893096, 0.77000091815927])
    assert base.X_BO[:3, 0] == pytest.approx([np.cos(yaw), np.sin(yaw), 0])


def test_moveit_object_pose_composes_with_primitive_pose(mbm_root):
    """table_pick scene0001 'Cube': object pose (t, yaw) times primitive pose (0.75, 0.4, 0.85)."""
    scene = load_moveit_scene(mbm_root / "table_pick_ur5" / "scene0001.yaml")
    cube = next(o for o in scene.obstacles if o.name == "Cube")
    t = np.array([-0.08791923452392993, -0.08940951248661265, 0.08705641176758652])
    yaw = _yaw([0, 0, 0.9974531188710987, 0.07132514040868118])
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    assert cube.center == pytest.approx(R @ [0.75, 0.4, 0.85] + t)
    assert cube.size == pytest.approx([0.25, 0.25, 0.25])
    names = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ]
    q0, q1 = load_moveit_request(mbm_root / "table_pick_ur5" / "request0001.yaml", names)
    assert q0 == pytest.approx([1.57, -1.5707, 0, -1.5707, -1.57, 3.14])
    assert q1[0] == pytest.approx(1.438775553350176)


def test_orchard_is_seeded_and_follows_the_fruit_distribution():
    a, b = generate_orchard(seed=3), generate_orchard(seed=3)
    assert scene_to_dict(a) == scene_to_dict(b)
    assert scene_to_dict(generate_orchard(seed=4)) != scene_to_dict(a)
    opt_ground = -0.6
    trunk = next(o for o in a.obstacles if o.name == "trunk")
    assert len(a.fruits) == 12
    for f in a.fruits:
        height = f.center[2] - opt_ground
        radial = np.linalg.norm(f.center[:2] - trunk.center[:2])
        assert 1.0 <= height <= 2.0 and 1.0 <= radial <= 2.0
        for o in a.obstacles:
            if o.type == "capsule":  # no fruit inside a branch
                z = o.X_BO[:3, 2]
                t = np.clip((f.center - o.center) @ z, -o.length / 2, o.length / 2)
                assert np.linalg.norm(f.center - o.center - t * z) > f.radius + o.radius
    grapes = generate_orchard(seed=1, kind="grape", fruits=5)
    top = max(o.center[2] for o in grapes.obstacles if o.group == "wires")
    assert top == pytest.approx(2.0 + opt_ground)
    assert all(g.stem is not None and g.stem.point[2] < top for g in grapes.fruits)
    with pytest.raises(InvalidInput, match="kind"):
        generate_orchard(kind="banana")


def _capsule_gap(p: np.ndarray, o) -> float:
    """Distance [m] from point p to capsule o's surface (closed form)."""
    z = o.X_BO[:3, 2]
    t = np.clip((p - o.center) @ z, -o.length / 2, o.length / 2)
    return float(np.linalg.norm(p - o.center - t * z) - o.radius)


def test_a_row_of_trees_shares_the_fruits_and_keeps_each_clear():
    row = generate_orchard(seed=5, trees=3, fruits=25, tree_spacing=1.4)
    trunks = sorted(
        (o for o in row.obstacles if o.name.endswith("trunk")), key=lambda o: o.center[1]
    )
    assert [t.name for t in trunks] == ["tree2_trunk", "trunk", "tree1_trunk"]
    np.testing.assert_allclose([t.center[1] for t in trunks], [-1.4, 0.0, 1.4])
    assert len(row.fruits) == 25 and len({f.id for f in row.fruits}) == 25
    # each fruit hangs 1-2 m from one of the trunks, inside no branch or trunk of any tree
    for f in row.fruits:
        radial = [np.linalg.norm(f.center[:2] - t.center[:2]) for t in trunks]
        assert any(1.0 <= r <= 2.0 + 1e-9 for r in radial)
        for o in row.obstacles:
            if o.type == "capsule":
                assert _capsule_gap(f.center, o) > f.radius
    for i, f in enumerate(row.fruits):  # no two fruits overlap
        for g in row.fruits[i + 1 :]:
            assert np.linalg.norm(f.center - g.center) > f.radius + g.radius
    assert scene_to_dict(row) == scene_to_dict(
        generate_orchard(seed=5, trees=3, fruits=25, tree_spacing=1.4)
    )
    with pytest.raises(InvalidInput, match="trees"):
        generate_orchard(trees=0)
    with pytest.raises(InvalidInput, match="tree_spacing"):
        generate_orchard(trees=2, tree_spacing=float("nan"))


GOOD_FRUIT = {"id": "a", "kind": "apple", "center": [0.5, 0.2, 0.5], "radius": 0.04}


@pytest.mark.parametrize(
    ("scene", "message"),
    [
        # a box given a sphere's "center" was silently placed at the origin
        (
            {"obstacles": [{"type": "box", "size": [0.2, 0.2, 0.2], "center": [1, 0, 0]}]},
            "obstacles[0].center: got 'center', expected one of type, name, group, contact, "
            "max_depth, size, xyz, rpy",
        ),
        # an rpy in degrees was read as 90 rad
        (
            {"obstacles": [{"type": "box", "size": [0.2] * 3, "rpy": [0, 0, 90]}]},
            "obstacles[0].rpy[2]: got 90, expected an angle [rad], |a| <= 2 pi (degrees?)",
        ),
        # a fruit in millimetres (radius 40) was kept as a 40 m ball
        (
            {"fruits": [GOOD_FRUIT, {"id": "mm", "center": [400, 0, 500], "radius": 40}]},
            "fruits[1].radius: got 40, expected metres, <= 0.5 (millimetres?)",
        ),
        (
            {"fruits": [dict(GOOD_FRUIT, kind=7)]},
            "fruits[0].kind: got 7, expected a fruit kind name (apple, citrus, grape, ...)",
        ),
        # a home in degrees was accepted and planned from
        (
            {"home": [0, -90, 90, -90, -90, 0]},
            "home[1]: got -90, expected joint angles [rad], |q| <= 2 pi (degrees? convert)",
        ),
        (
            {"bin": {"q": [3.0, -1.57, 1.57, -1.57, -95, 0]}},
            "bin.q[4]: got -95, expected joint angles [rad], |q| <= 2 pi (degrees? convert)",
        ),
    ],
)
def test_unit_slips_and_ignored_keys_are_refused(scene, message):
    with pytest.raises(InvalidInput) as caught:
        scene_from_dict(scene)
    assert str(caught.value) == message


def test_the_same_entries_in_si_units_load(tmp_path):
    scene = scene_from_dict(
        {
            "obstacles": [{"type": "box", "size": [0.2] * 3, "xyz": [1, 0, 0], "rpy": [0, 0, 1.5]}],
            "fruits": [GOOD_FRUIT, {"id": "b", "center": [0.4, 0, 0.5], "radius": 0.04}],
            "home": [0, -1.57, 1.57, -1.57, -1.57, 0],
            "bin": {"q": [3.0, -1.57, 1.57, -1.57, -1.57, 0]},
        }
    )
    np.testing.assert_allclose(scene.obstacles[0].X_BO[:3, 3], [1, 0, 0])
    np.testing.assert_allclose(scene.obstacles[0].X_BO[:2, 0], [np.cos(1.5), np.sin(1.5)])
    assert [f.kind for f in scene.fruits] == ["apple", "apple"]
    # a generated orchard round-trips through the stricter reader
    orchard = generate_orchard(seed=3)
    again = scene_from_dict(scene_to_dict(orchard))
    assert [f.id for f in again.fruits] == [f.id for f in orchard.fruits]
    assert len(again.obstacles) == len(orchard.obstacles)


def test_an_empty_scene_file_says_so(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("")
    with pytest.raises(InvalidInput) as caught:
        load_scene(path)
    assert str(caught.value) == f"{path}: got 'an empty file', expected a YAML scene mapping"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        # before: numpy's "expected non-negative integer" / a TypeError about SeedSequence
        ({"seed": -1}, "seed: got -1, expected an integer >= 0"),
        ({"seed": "3"}, "seed: got '3', expected an integer >= 0"),
        # before: one message printing the whole OrchardOptions for any bad field
        ({"fruits": -1}, "fruits: got -1, expected an integer >= 0"),
        ({"fruits": 2.5}, "fruits: got 2.5, expected an integer >= 0"),
        ({"distance": 0.0}, "distance: got 0.0, expected a distance > 0 [m]"),
        (
            {"fruit_radius": (0.05, 0.01)},
            "fruit_radius: got (0.05, 0.01), expected (lo, hi) [m] with 0 < lo <= hi",
        ),
    ],
)
def test_generate_orchard_names_the_bad_option(kwargs, message):
    with pytest.raises(InvalidInput) as caught:
        generate_orchard(**kwargs)
    assert str(caught.value) == message


def test_a_cartesian_line_from_a_start_in_degrees_is_refused():
    from arm.model import load_arm
    from planning.cartesian import cartesian_path
    from planning.collision import CollisionChecker
    from planning.scene import Scene

    arm = load_arm("ur5e")
    checker = CollisionChecker(arm, Scene([], []))
    q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    X_goal = arm.fk(q)
    X_goal[2, 3] -= 0.05
    # before: "start_in_collision" (the arm folded into itself at -90 rad), a wrong diagnosis
    with pytest.raises(InvalidInput) as caught:
        cartesian_path(checker, np.degrees(q), X_goal)
    assert str(caught.value) == (
        f"q_start[1]: got {float(np.degrees(-1.57))!r}, expected within the joint limits "
        "[-6.28319, 6.28319] rad"
    )
    line = cartesian_path(checker, q, X_goal)  # the same start in radians: a 5 cm line down
    assert line.ok
    np.testing.assert_allclose(arm.fk(line.path[-1])[:3, 3], X_goal[:3, 3], atol=1e-6)


def _moveit(position=(0.5, 0.0, 0.2), dims=(0.1, 0.2, 0.3), **obj):
    return {
        "world": {
            "collision_objects": [
                {
                    "id": "shelf",
                    "primitives": [{"type": "box", "dimensions": list(dims)}],
                    "primitive_poses": [{"position": list(position), "orientation": [0, 0, 0, 1]}],
                    **obj,
                }
            ]
        }
    }


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        # before: a NaN size or position made a NaN box that every check then trusted
        (
            _moveit(dims=(0.1, float("nan"), 0.3)),
            "world.collision_objects[0].primitives[0].dimensions: got [0.1, nan, 0.3], "
            "expected finite numbers",
        ),
        (
            _moveit(position=(0.5, float("nan"), 0.2)),
            "world.collision_objects[0].primitive_poses[0].position: got [0.5, nan, 0.2], "
            "expected finite numbers",
        ),
        # before: ValueError / AttributeError tracebacks
        (
            _moveit(dims=("wide", 1, 1)),
            "world.collision_objects[0].primitives[0].dimensions: got ['wide', 1, 1], "
            "expected 3 numbers",
        ),
        ({"world": [1, 2]}, "world: got [1, 2], expected a mapping"),
        (
            _moveit(primitives={"type": "box"}),
            "world.collision_objects[0].primitives: got {'type': 'box'}, expected a list",
        ),
    ],
)
def test_bad_moveit_scenes_name_the_field(doc, message):
    with pytest.raises(InvalidInput) as caught:
        scene_from_dict(doc)
    assert str(caught.value) == message


def test_a_good_moveit_box_lands_where_its_pose_says():
    (shelf,) = scene_from_dict(_moveit()).obstacles
    np.testing.assert_allclose(shelf.X_BO[:3, 3], [0.5, 0.0, 0.2])
    np.testing.assert_allclose(shelf.size, [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        (
            {"goal_constraints": [{"joint_constraints": [{"joint_name": "a", "position": "up"}]}]},
            "goal_constraints[0].joint_constraints[0].position: got 'up', expected a finite "
            "joint position [rad]",
        ),
        (
            {"goal_constraints": [{"joint_constraints": [{"position": 1.0}]}]},
            "goal_constraints[0].joint_constraints[0]: got {'position': 1.0}, expected a mapping "
            "with joint_name and position",
        ),
        (
            {
                "start_state": {"joint_state": {"name": ["a"], "position": [float("nan")]}},
                "goal_constraints": [{"joint_constraints": [{"joint_name": "a", "position": 1}]}],
            },
            "start_state.joint_state.position: got [nan], expected finite numbers",
        ),
    ],
)
def test_bad_moveit_requests_name_the_field(doc, message):
    from planning.moveit_import import request_from_moveit

    with pytest.raises(InvalidInput) as caught:
        request_from_moveit(doc, ["a"])
    assert str(caught.value) == message
    good = {"goal_constraints": [{"joint_constraints": [{"joint_name": "a", "position": 1.5}]}]}
    q0, q1 = request_from_moveit(good, ["a"])
    assert q0.tolist() == [0.0] and q1.tolist() == [1.5]

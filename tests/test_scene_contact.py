"""Contact classes and fruit categories in scene files: defaults, overrides, bad input."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from arm.errors import InvalidInput
from planning.scene import load_scene, scene_from_dict, scene_to_dict

SCENE = {
    "obstacles": [
        {"name": "trunk", "type": "capsule", "from": [1, 0, -1], "to": [1, 0, 1], "radius": 0.08},
        # 3 cm diameter: above the 2 cm threshold -> hard; 1.6 cm -> a thin shoot, soft
        {"name": "branch3", "type": "capsule", "from": [1, 0, 0], "to": [1, 1, 0], "radius": 0.015},
        {"name": "branch4", "type": "capsule", "from": [1, 0, 0], "to": [1, 1, 0], "radius": 0.008},
        {"name": "leaf0", "type": "box", "size": [0.05, 0.04, 0.01], "xyz": [0.8, 0, 0]},
        {"name": "w", "type": "wire", "from": [0, -1, 1], "to": [0, 1, 1]},
        {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -1.0},
        {"name": "platform", "type": "box", "size": [1, 1, 0.1], "xyz": [0, 0, -0.1]},
        # a leaf by its group, and a hard default made soft per obstacle
        {"name": "p7", "type": "box", "size": [0.05, 0.04, 0.01], "group": "foliage"},
        {
            "name": "net",
            "type": "box",
            "size": [0.5, 0.5, 0.01],
            "contact": "soft",
            "max_depth": 0.03,
        },
        {"name": "cloud", "type": "points", "voxel": 0.1, "points": [[2, 0, 0], [2.3, 0, 0]]},
    ],
    "groups": {"cloud": {"contact": "soft", "max_depth": 0.01}},
    "fruits": [
        {"id": "a", "center": [0.7, 0, 0.2], "radius": 0.04, "category": "cluster"},
        {"id": "b", "center": [0.7, 0.08, 0.2], "radius": 0.04, "max_depth": 0.015},
        {"id": "c", "center": [0.7, 0.3, 0.2], "radius": 0.04, "contact": "hard"},
    ],
}


def _classes(scene):
    out = {o.name: (o.contact, o.max_depth) for o in scene.obstacles}
    out.update({f"fruit:{f.id}": (f.contact, f.max_depth) for f in scene.fruits})
    return out


def test_defaults_and_overrides_follow_the_stated_rules():
    got = _classes(scene_from_dict(SCENE))
    assert got == {
        "trunk": ("hard", 0.0),
        "branch3": ("hard", 0.0),
        "branch4": ("soft", 0.01),
        "leaf0": ("soft", 0.05),
        "w": ("hard", 0.0),
        "ground": ("hard", 0.0),
        "platform": ("hard", 0.0),
        "p7": ("soft", 0.05),
        "net": ("soft", 0.03),
        "cloud[0]": ("soft", 0.01),
        "cloud[1]": ("soft", 0.01),
        "fruit:a": ("soft", 0.02),
        "fruit:b": ("soft", 0.015),
        "fruit:c": ("hard", 0.0),
    }


def test_group_fruits_sets_every_fruit_without_its_own_class():
    scene = scene_from_dict({**SCENE, "groups": {"fruits": {"contact": "hard"}}})
    assert [(f.contact, f.max_depth) for f in scene.fruits] == [
        ("hard", 0.0),
        ("soft", 0.015),
        ("hard", 0.0),
    ]


def test_classes_and_categories_round_trip_through_yaml(tmp_path):
    scene = scene_from_dict(SCENE)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scene_to_dict(scene)))
    again = load_scene(path)
    assert _classes(again) == _classes(scene)
    assert [f.category for f in again.fruits] == ["cluster", None, None]
    assert {o.name: o.group for o in again.obstacles}["p7"] == "foliage"


def test_transformed_scene_keeps_classes():
    import numpy as np

    scene = scene_from_dict(SCENE)
    X = np.eye(4)
    X[:3, 3] = (0.1, 0.2, 0.3)
    assert _classes(scene.transformed(X)) == _classes(scene)
    assert scene.transformed(X).fruits[0].category == "cluster"


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"contact": "squishy"}, "obstacles[0].contact: got 'squishy', expected one of hard, soft"),
        ({"max_depth": -0.01}, "obstacles[0].max_depth: got -0.01, expected a finite depth >= 0"),
        ({"max_depth": float("inf")}, "obstacles[0].max_depth: got inf, expected a finite"),
        ({"max_depth": "2cm"}, "obstacles[0].max_depth: got '2cm', expected a finite"),
        ({"max_depth": 20}, "obstacles[0].max_depth: got 20, expected metres"),
        ({"contact": "hard", "max_depth": 0.01}, "expected 0 for a hard body"),
    ],
)
def test_bad_contact_fields_name_the_field(entry, message):
    scene = {"obstacles": [{"type": "sphere", "center": [1, 0, 0], "radius": 0.1, **entry}]}
    with pytest.raises(InvalidInput, match=message.replace("[", r"\[").replace("(", r"\(")):
        scene_from_dict(scene)


def test_bad_fruit_category_and_group_are_refused():
    with pytest.raises(InvalidInput, match=r"fruits\[0\]\.category: got 'bunch'"):
        scene_from_dict({"fruits": [{"id": "a", "center": [1, 0, 0], "category": "bunch"}]})
    with pytest.raises(InvalidInput, match=r"groups\.x\.contact: got 'jelly'"):
        scene_from_dict({"groups": {"x": {"contact": "jelly"}}})
    with pytest.raises(InvalidInput, match=r"groups\.x\.depth"):
        scene_from_dict({"groups": {"x": {"depth": 0.01}}})


def test_plan_cli_exits_2_with_one_line_on_a_bad_contact_class(tmp_path):
    scene = tmp_path / "bad.yaml"
    bad = {**SCENE, "obstacles": [{**SCENE["obstacles"][0], "contact": "squishy"}]}
    scene.write_text(yaml.safe_dump(bad))
    out = tmp_path / "plan.json"
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            "from planning.cli import main; main()",
            "plan",
            "--arm",
            "ur5e",
            "--scene",
            str(scene),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.strip().splitlines() if line]
    assert len(lines) == 1 and "obstacles[0].contact: got 'squishy'" in lines[0]
    assert "Traceback" not in run.stderr
    assert not out.exists()

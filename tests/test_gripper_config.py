"""Gripper files (``--gripper gripper.yaml``): parsing, bad input, and a tool that is the gripper.

The in-tool check compares two set-ups that describe the same hardware: the shipped UR5e (its
``tool:`` is the flange) with a 16 cm gripper, and the same arm whose spec's ``tool:`` already
ends 16 cm out with the same gripper declared (or detected) as that tool. The flange must end
up at the same pose for every grasp and the gripper body at the same place on the flange, i.e.
the gripper is not added twice.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml

from arm.errors import InvalidInput, UnknownName
from planning.picking.grasps import round_fruit_grasps
from planning.picking.gripper import Gripper
from planning.picking.gripper_file import gripper_from_dict, load_gripper

FINGERS = {"kind": "fingers", "length": 0.16, "radius": 0.035}


def _tool(z: float) -> np.ndarray:
    X = np.eye(4)
    X[2, 3] = z
    return X


def test_defaults_per_kind_and_units():
    g = gripper_from_dict(FINGERS)
    assert (g.kind, g.length, g.radius, g.holds_sphere, g.in_tool) == (
        "fingers", 0.16, 0.035, True, False,
    )  # fmt: skip
    # the hard-wired default gripper is this file with the fingers' defaults
    assert g.X_TG.tolist() == Gripper().X_TG.tolist() and g.body() == Gripper().body()
    mm = gripper_from_dict({"kind": "vacuum_tube", "length": 250, "radius": 30, "units": "mm"})
    assert mm.length == pytest.approx(0.25) and mm.radius == pytest.approx(0.03)
    assert mm.holds_sphere and mm.surface_offset == 0.0
    cutter = gripper_from_dict({"kind": "cutter", "length": 0.14, "radius": 0.025})
    assert not cutter.holds_sphere


@pytest.mark.parametrize(
    "change, field",
    [
        ({"length": None}, "gripper.length"),
        ({"radius": 0}, "gripper.radius"),
        ({"radius": -0.01}, "gripper.radius"),
        ({"length": float("nan")}, "gripper.length"),
        ({"close_time": 0}, "gripper.close_time"),
        ({"open_time": -1}, "gripper.open_time"),
        ({"clearance": 0.2}, "gripper.clearance"),
        ({"length": 160}, "gripper.length"),  # millimetres under units: m
        ({"kind": "claw"}, "gripper.kind"),
        ({"kind": None}, "gripper.kind"),
        ({"lenght": 0.16}, "gripper.lenght"),
        ({"in_tool": "maybe"}, "gripper.in_tool"),
        ({"units": "inch"}, "gripper.units"),
    ],
)
def test_bad_gripper_names_the_field(change, field):
    d = {**FINGERS, **change}
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(InvalidInput, match=f"^{field}: got"):
        gripper_from_dict(d)


def test_unknown_kind_lists_the_kinds():
    with pytest.raises(UnknownName, match="one of fingers, vacuum_tube, cutter"):
        gripper_from_dict({**FINGERS, "kind": "claw"})


@pytest.mark.parametrize("declared", [True, "auto"])
def test_a_tool_that_is_the_gripper_is_not_added_twice(declared):
    X_FT = _tool(0.16)
    plain = gripper_from_dict(FINGERS)  # on the flange (tool = identity)
    own = gripper_from_dict({**FINGERS, "in_tool": declared}, X_FT=X_FT)
    assert own.in_tool and own.reach == 0.0
    kw = dict(nominal=np.array([1.0, 0, 0]), half_angle=0.6, n_directions=7, n_rolls=2)
    a = round_fruit_grasps([0.6, 0.1, 0.4], 0.04, plain, standoff=0.12, **kw)
    b = round_fruit_grasps([0.6, 0.1, 0.4], 0.04, own, standoff=0.12, **kw)
    for ca, cb in zip(a, b, strict=True):
        # X_BF = X_BT X_FT^-1: the flange at the same pose in both set-ups
        np.testing.assert_allclose(cb.X_BT @ np.linalg.inv(X_FT), ca.X_BT, atol=1e-12)
    # the body and the held fruit at the same place relative to the flange
    for key in ("from", "to"):
        assert own.body()[key][2] + 0.16 == pytest.approx(plain.body()[key][2])
    assert own.held_fruit(0.04)["center"][2] + 0.16 == pytest.approx(
        plain.held_fruit(0.04)["center"][2]
    )


def test_auto_keeps_a_gripper_beyond_a_different_tool():
    """A 2 cm tool plate is not the 16 cm gripper: the gripper goes on beyond it."""
    assert not gripper_from_dict(FINGERS, X_FT=_tool(0.02)).in_tool
    assert not gripper_from_dict({**FINGERS, "in_tool": False}, X_FT=_tool(0.16)).in_tool
    tilted = _tool(0.16)
    tilted[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    assert not gripper_from_dict(FINGERS, X_FT=tilted).in_tool


def test_load_gripper_file_errors_name_the_path(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({**FINGERS, "radius": 0}))
    with pytest.raises(InvalidInput, match=r"g\.yaml: gripper\.radius: got 0"):
        load_gripper(path)
    path.write_text("kind: [fingers\n")
    with pytest.raises(InvalidInput, match="invalid YAML"):
        load_gripper(path)


needs_cli = pytest.mark.skipif(shutil.which("harvest-arm") is None, reason="no console script")

SCENE = {
    "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3}],
    "fruits": [{"id": "a", "kind": "apple", "center": [0.5, 0.2, 0.4], "radius": 0.04}],
}


def _plan(tmp_path, *extra):
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(SCENE))
    out = tmp_path / "plan.json"
    cmd = ["harvest-arm", "plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(out)]
    proc = subprocess.run(
        [*cmd, "--no-progress", *extra], capture_output=True, text=True, timeout=240
    )
    return proc, out


@needs_cli
@pytest.mark.parametrize(
    "change, field",
    [({"length": -0.1}, "gripper.length"), ({"kind": "claw"}, "gripper.kind")],
)
def test_plan_bad_gripper_exits_2_one_line_nothing_written(tmp_path, change, field):
    g = tmp_path / "g.yaml"
    g.write_text(yaml.safe_dump({**FINGERS, **change}))
    proc, out = _plan(tmp_path, "--gripper", str(g))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and field in lines[0]
    assert not out.exists()


@needs_cli
def test_plan_uses_the_gripper_file(tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text(yaml.safe_dump({"kind": "vacuum_tube", "length": 0.22, "radius": 0.03}))
    proc, out = _plan(tmp_path, "--gripper", str(g))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    grip = doc["gripper"]
    assert grip["kind"] == "vacuum_tube" and grip["X_TG"][2][3] == pytest.approx(0.22)
    assert grip["body"]["radius"] == pytest.approx(0.03)
    (fruit,) = doc["fruits"]
    assert fruit["status"] == "planned", fruit["reason"]
    # the grasp point G = T + 0.22 z_T sits on the fruit surface (vacuum: offset 0)
    X_BT = np.array(fruit["grasp"]["X_BT"])
    p_BG = X_BT[:3, 3] + 0.22 * X_BT[:3, 2]
    assert np.linalg.norm(p_BG - SCENE["fruits"][0]["center"]) == pytest.approx(0.04, abs=1e-9)


@needs_cli
def test_bench_orchard_bad_gripper_exits_2_nothing_written(tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text(yaml.safe_dump({**FINGERS, "radius": 0}))
    out = tmp_path / "b.json"
    proc = subprocess.run(
        ["harvest-arm", "bench", "orchard", "--scenes", "1", "--gripper", str(g), "--out",
         str(out)],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "gripper.radius: got 0" in lines[0]
    assert not out.exists() and not out.with_suffix(".png").exists()

"""Bad input to ``plan``, ``bench orchard`` and ``demo`` is refused up front, in one line.

Each case runs the ``harvest-arm`` console script: exit code 2, one ``error:`` line naming the
flag or field and the value, no traceback, and nothing planned or written. A detection that
``locate`` drops is printed with its reason next to the fruits that were planned.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM

from arm.errors import InvalidInput
from arm.model import load_arm
from planning.picking.validate import check_scene_joints
from planning.scene import DropPose, Fruit, Scene

#: Two fruits the UR5e picks in a second (see tests/test_picking_cli.py's scene).
FRUITS = [
    {"id": "c1", "kind": "apple", "center": [0.55, 0.35, 0.55], "radius": 0.04},
    {"id": "c2", "kind": "apple", "center": [0.45, -0.1, 0.75], "radius": 0.04},
]
TRUNK = {"name": "trunk", "type": "cylinder", "radius": 0.08, "length": 1.6}
TRUNK["xyz"] = [0.95, -0.35, 0.5]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*HARVEST_ARM, *args], capture_output=True, text=True, timeout=240, check=False
    )


def write_scene(folder: Path, **changes) -> Path:
    doc = {
        "name": "input-test",
        "obstacles": [
            {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3},
            TRUNK,
        ],
        "fruits": FRUITS,
    }
    doc.update(changes)
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single ``error:`` line of a refused command (exit 2, no traceback)."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    lines = proc.stderr.strip().split("\n")
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


@pytest.mark.parametrize(
    "flag, value, expected",
    [
        ("--min-confidence", "2", "--min-confidence: got 2.0, expected a value in [0, 1]"),
        ("--min-confidence", "nan", "--min-confidence: got nan"),
        ("--min-maturity", "nan", "--min-maturity: got nan, expected a value in [0, 1]"),
        ("--min-maturity", "-0.1", "--min-maturity: got -0.1"),
        ("--drop-every", "0", "--drop-every: got 0, expected an integer >= 1"),
        ("--standoff", "-0.1", "--standoff: got -0.1, expected a positive number"),
    ],
)
def test_plan_refuses_bad_flag_values(tmp_path, flag, value, expected):
    scene = write_scene(tmp_path)
    out = tmp_path / "p.json"
    proc = run_cli("plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(out), flag, value)
    assert expected in one_error_line(proc)
    assert not out.exists()


@pytest.mark.parametrize("case", ["under_a_file", "a_folder"])
def test_plan_checks_the_output_path_before_planning(tmp_path, case):
    scene = write_scene(tmp_path)
    blocker = tmp_path / "blocker"
    blocker.write_text("a regular file\n")
    out = str(blocker / "p.json") if case == "under_a_file" else str(tmp_path)
    # with the progress bar on: a refusal before planning prints no bar, only the error
    proc = run_cli("plan", "--arm", "ur5e", "--scene", str(scene), "--out", out)
    line = one_error_line(proc)
    assert line.startswith(f"error: --out: got {out!r}, expected ")
    assert ("parent" in line) if case == "under_a_file" else ("folder" in line)
    assert "planning" not in proc.stderr


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({"home": [0, 1]}, "home: got [0.0, 1.0], expected 6 joint values"),
        ({"home": [0.0] * 7}, "home: got [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], expected 6 joint"),
        ({"bin": {"q": [0, 1]}}, "bin.q: got [0.0, 1.0], expected 6 joint values"),
        # the UR5e's elbow turns within +-pi (its datasheet): 3.5 rad is beyond it
        ({"home": [0, -1.5, 3.5, 0, 0, 0]}, "home[3]: got 3.5, expected within joint 3's limits"),
    ],
)
def test_plan_checks_scene_joint_vectors_against_the_arm(tmp_path, changes, expected):
    scene = write_scene(tmp_path, **changes)
    out = tmp_path / "p.json"
    args = ("plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(out), "--no-progress")
    assert expected in one_error_line(run_cli(*args))
    assert not out.exists()


def test_check_scene_joints_without_the_cli():
    arm = load_arm("ur5e")
    fruit = Fruit("a", "apple", np.array([0.5, 0.0, 0.5]), 0.04)
    check_scene_joints(Scene([], [fruit], np.zeros(6), DropPose(None, np.zeros(6))), arm)
    with pytest.raises(InvalidInput, match=r"^bin\.q: .*expected 6 joint values"):
        check_scene_joints(Scene([], [fruit], None, DropPose(None, np.zeros(5))), arm)
    with pytest.raises(InvalidInput, match=r"^home\[2\]: got nan"):
        check_scene_joints(Scene([], [fruit], np.array([0, math.nan, 0, 0, 0, 0])), arm)


def test_plan_fruits_checks_the_scenes_joint_vectors():
    """The library call refuses a 2-value home by name (it was a numpy broadcast error)."""
    from planning.picking.planner import plan_fruits

    arm = load_arm("ur5e")
    fruit = Fruit("a", "apple", np.array([0.5, 0.0, 0.5]), 0.04)
    with pytest.raises(InvalidInput, match=r"^home: got \[0\.0, 1\.0\], expected 6 joint values"):
        plan_fruits(arm, Scene([], [fruit], np.array([0.0, 1.0])))


def test_plan_error_after_the_progress_bar_starts_on_its_own_line(tmp_path):
    """A fruit inside the trunk is found once planning has started (the bar is up): the
    error still comes out as a line of its own, not after the bar's text."""
    ghost = {"id": "ghost", "kind": "apple", "center": [0.95, -0.35, 0.6], "radius": 0.04}
    scene = write_scene(tmp_path, fruits=[*FRUITS, ghost])
    proc = run_cli("plan", "--arm", "ur5e", "--scene", str(scene), "--out", str(tmp_path / "p"))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.split("\n")
    assert [k for k, line in enumerate(lines) if "error" in line] == [len(lines) - 2]
    assert lines[-2].startswith("error: fruits[2].center: ") and "inside trunk" in lines[-2]
    assert lines[-1] == ""
    assert "planning" in proc.stderr  # the bar was there (stderr is a pipe: its text stays)


def test_plan_prints_the_detections_locate_dropped(tmp_path):
    # a camera 0.6 m above the base looking along the base x axis (optical z = base x)
    X_BC = [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.6], [0, 0, 0, 1]]
    camera = {"fx": 615.3, "fy": 615.9, "cx": 320, "cy": 240, "width": 640, "height": 480}

    def detection(i: int, **changes) -> dict:
        d = {"id": f"d{i}", "class": "apple", "confidence": 0.9, "bbox": [300, 220, 340, 260]}
        return {**d, "depth": 0.55, **changes}

    detections = [detection(0), detection(1, depth=math.nan), detection(2, bbox=[1, 2, 3])]
    path = tmp_path / "detections.json"
    doc = {"camera": camera, "mount": {"type": "eye_to_hand", "X_BC": X_BC}}
    path.write_text(json.dumps({**doc, "detections": detections}))
    scene = write_scene(tmp_path, fruits=[])
    out = tmp_path / "p.json"
    proc = run_cli(
        "plan", "--arm", "ur5e", "--scene", str(scene), "--detections", str(path), "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    planned = [line.split() for line in lines if line.startswith("d0 ")]
    assert len(planned) == 1 and planned[0][2] == "planned"  # the good detection is picked
    assert "2 detections dropped by locate (not planned):" in lines
    assert "  d1 (detections[1]): depth is nan (not finite)" in lines
    assert any(line.startswith("  d2 (detections[2]): ") and "4 numbers" in line for line in lines)
    plan = json.loads(out.read_text())
    assert [d["id"] for d in plan["dropped_detections"]] == ["d1", "d2"]


@pytest.mark.parametrize(
    "flag, value, expected",
    [
        ("--scenes", "0", "--scenes: got 0, expected an integer >= 1"),
        ("--fruits", "-1", "--fruits: got -1, expected an integer >= 1"),
        ("--trees", "0", "--trees: got 0, expected an integer >= 1"),
        ("--seed", "-1", "--seed: got -1, expected an integer >= 0"),
        ("--out", "UNDER_A_FILE", "--out: got"),
        ("--canopy", "dense", "--canopy: got 'dense', expected one of sparse, orchard"),
        ("--form", "round", "--form: got 'round', expected one of spindle, planar"),
    ],
)
def test_bench_orchard_refuses_bad_counts(tmp_path, flag, value, expected):
    if value == "UNDER_A_FILE":  # a folder --out is fine (bench-orchard.json in it)
        (tmp_path / "blocker").write_text("")
        value = str(tmp_path / "blocker" / "b.json")
    out = ["--out", str(tmp_path / "b.json")] if flag != "--out" else []
    proc = run_cli("bench", "orchard", *out, flag, value)
    assert expected in one_error_line(proc)  # no WARNING line from a fallback generator
    assert not (tmp_path / "b.json").exists()


def test_orchard_scene_does_not_hide_generator_errors(monkeypatch):
    import planning
    from planning.picking.orchard import orchard_scene

    with pytest.raises(InvalidInput, match="fruits: got -1"):
        orchard_scene(0, fruits=-1)

    def broken(seed, **kw):
        raise RuntimeError("generator bug")

    monkeypatch.setattr(planning, "generate_orchard", broken, raising=False)
    with pytest.raises(RuntimeError, match="generator bug"):
        orchard_scene(0, fruits=4)


@pytest.mark.parametrize("case", ["negative_seed", "out_is_a_file"])
def test_demo_refuses_bad_seed_and_output(tmp_path, case):
    blocker = tmp_path / "blocker"
    blocker.write_text("a regular file\n")
    if case == "negative_seed":
        args, expected = ["--out", str(tmp_path / "d"), "--seed", "-1"], "--seed: got -1"
    else:
        args, expected = ["--out", str(blocker)], f"--out: got {str(blocker)!r}, expected a folder"
    assert expected in one_error_line(run_cli("demo", "--no-plots", *args))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker"]

"""End-to-end: ``harvest-arm plan`` on a scene, every segment re-checked independently.

The scene holds free fruits, one beyond reach, one in a closed cage, one behind another fruit
inside an open-front cage (picked only after the fruit in front of it), and one with a low
detection confidence. The plan is read back and every planned segment is verified with the
trajectory verifier and certified collision-free with a checker built here from the plan's
own gripper geometry and allowed names.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM
from planning_cases import box_shell

from arm.model import load_arm
from arm.trajectory import Trajectory, verify_trajectory
from planning.picking.recheck import stage_spans

SHOULDER_Z = 0.1625


def scene_document() -> dict:
    obstacles = [
        {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3},
        {
            "name": "trunk",
            "type": "cylinder",
            "radius": 0.08,
            "length": 1.6,
            "xyz": [0.95, -0.35, 0.5],
        },
        {
            "name": "branch_b7",
            "type": "capsule",
            "from": [0.95, -0.35, 0.9],
            "to": [0.6, 0.2, 1.0],
            "radius": 0.02,
        },
    ]
    obstacles += box_shell("cage", [0.5, -0.45, 0.45], 0.07, 0.01)
    obstacles += box_shell("nest", [0.74, 0.0, SHOULDER_Z], 0.08, 0.01, open_side="-x")
    fruits = [
        {"id": "c1", "kind": "apple", "center": [0.55, 0.35, 0.55], "radius": 0.04},
        {"id": "c2", "kind": "apple", "center": [0.45, -0.1, 0.75], "radius": 0.04},
        {"id": "far", "kind": "apple", "center": [1.6, 0.2, 0.5], "radius": 0.04},
        {"id": "caged", "kind": "apple", "center": [0.5, -0.45, 0.45], "radius": 0.04},
        {"id": "behind", "kind": "apple", "center": [0.74, 0.0, SHOULDER_Z], "radius": 0.04},
        {"id": "front", "kind": "apple", "center": [0.63, 0.0, SHOULDER_Z], "radius": 0.035},
        {
            "id": "unsure",
            "kind": "apple",
            "center": [0.55, -0.2, 0.95],
            "radius": 0.04,
            "confidence": 0.2,
        },
    ]
    return {"name": "test-orchard", "obstacles": obstacles, "fruits": fruits}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*HARVEST_ARM, *args], capture_output=True, text=True, timeout=240, check=False
    )


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plan")
    scene_path = folder / "scene.yaml"
    scene_path.write_text(yaml.safe_dump(scene_document()))
    out = folder / "plan.json"
    proc = run_cli("plan", "--arm", "ur5e", "--scene", str(scene_path), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text()), proc, scene_path


def segment_checker_factory(doc: dict, scene_path: Path):
    """Collision checkers built from the plan's gripper geometry, per allowed-name set."""
    from planning.collision import Attached, CollisionChecker
    from planning.scene import box, capsule, load_scene, sphere

    arm = load_arm(doc["arm"])
    scene = load_scene(scene_path)
    # python-fcl's capsule/half-space distance crashes the process: the ground plane is
    # checked as the equivalent large box below it
    obstacles = []
    for o in scene.obstacles:
        if o.type == "plane":
            X = o.X_BO.copy()
            X[:3, 3] -= X[:3, 2] * 20.0
            o = box(o.name, [40.0, 40.0, 40.0], X)
        obstacles.append(o)
    scene = dataclasses.replace(scene, obstacles=obstacles)
    body, held = doc["gripper"]["body"], doc["gripper"]["held"]
    fingers = held["center"][2] - held["radius"]  # where the held sphere meets the gripper
    cache: dict = {}

    def checker(segment):
        # as `harvest-arm execute` re-checks: the plan's one held-fruit sphere on the
        # segments that hold a fruit, none on the others
        radius = float(held["radius"]) if segment.get("attached") else 0.0
        key = (tuple(sorted(segment["allowed"])), radius)
        if key not in cache:
            shape = capsule(body["name"], body["from"], body["to"], body["radius"])
            attached = (Attached(body["name"], "tcp", shape),)
            if radius > 0:
                ball = sphere(held["name"], [0.0, 0.0, fingers + radius], radius)
                attached += (Attached(held["name"], "tcp", ball),)
            cache[key] = CollisionChecker(arm, scene, attached=attached, allowed=key[0])
        return cache[key]

    return arm, checker


def test_every_fruit_once_with_the_right_status(planned):
    doc, proc, _ = planned
    ids = [f["id"] for f in doc["fruits"]]
    assert sorted(ids) == sorted(f["id"] for f in scene_document()["fruits"])
    status = {f["id"]: f for f in doc["fruits"]}
    assert status["c1"]["status"] == "planned"
    assert status["c2"]["status"] == "planned"
    assert status["far"]["status"] == "unreachable"
    assert "beyond reach" in status["far"]["reason"]
    assert status["caged"]["status"] == "in_collision"
    assert "cage" in status["caged"]["reason"]
    assert status["unsure"]["status"] == "rejected"
    assert "confidence 0.20 below 0.5" in status["unsure"]["reason"]
    # the occluded fruit is picked after the fruit in front of it
    assert status["front"]["status"] == "planned"
    assert status["behind"]["status"] == "planned", status["behind"]["reason"]
    assert status["behind"]["order"] > status["front"]["order"]
    orders = sorted(f["order"] for f in doc["fruits"] if f["status"] == "planned")
    assert orders == list(range(len(orders)))
    s = doc["summary"]
    assert s["planned"] == 4 and s["not_planned"] == 3
    assert "planned 4 of 7 fruits" in proc.stdout
    for f in doc["fruits"]:
        assert f["id"] in proc.stdout


def test_every_segment_verified_and_certified(planned):
    doc, _, scene_path = planned
    arm, checker = segment_checker_factory(doc, scene_path)
    q_prev = np.asarray(doc["start"])
    n = 0
    for fruit in sorted(
        (f for f in doc["fruits"] if f["status"] == "planned"), key=lambda f: f["order"]
    ):
        stages = [span.name for seg in fruit["segments"] for span, _ in stage_spans(seg)]
        assert stages[0] == "transit" and "approach" in stages and "place" in stages
        for seg in fruit["segments"]:
            traj = Trajectory.from_dict(seg)
            assert np.allclose(traj.q_start, q_prev, atol=1e-6)  # continuous across segments
            q_prev = traj.q_end
            # every segment starts and ends at rest (executors run them one by one)
            assert np.abs(traj.sample([0.0, traj.duration]).qd).max() < 1e-9, seg["name"]
            toppra = any(s.name in ("transit", "place") for s, _ in stage_spans(seg))
            report = verify_trajectory(traj, arm.limits, rate_hz=1000, check_jerk=not toppra)
            assert report.ok, (fruit["id"], seg["name"], report.reasons)
            spans = stage_spans(seg)
            for (_, first), (_, after) in zip(spans[:-1], spans[1:], strict=True):
                # joined stages meet at the same position and velocity, and the velocity is
                # along the Cartesian stage's line (not at rest: that is the point)
                a = first.sample([first.duration])
                b = after.sample([0.0])
                assert np.allclose(a.q, b.q, atol=1e-9) and np.allclose(a.qd, b.qd, atol=1e-6)
                assert np.abs(a.qd).max() > 1e-3
            for span, motion in spans:
                if span.name not in ("transit", "place"):  # Cartesian stages keep jerk limits
                    report = verify_trajectory(motion, arm.limits, rate_hz=1000)
                    assert report.ok, (fruit["id"], span.name, report.reasons)
                span_seg = {"allowed": list(span.allowed), "attached": list(span.attached)}
                Q = motion.sample(motion.sample_times(100.0)).q
                cert = checker(span_seg).certify_path(Q)
                assert cert.ok, (fruit["id"], span.name, cert.reason)
            n += 1
    assert n >= 4 * 2  # per planned fruit: transit(+approach) and (detach+)place at least


def test_grasp_puts_tool_z_through_fruit_centre(planned):
    doc, _, _ = planned
    arm = load_arm("ur5e")
    for fruit in doc["fruits"]:
        if fruit["status"] != "planned":
            continue
        approach = next(s for s in fruit["segments"] if s["name"].endswith("approach"))
        assert approach.get("gripper") == "close"  # at rest at the grasp: its segment's end
        X = arm.fk(np.asarray(approach["q"][-1]))
        z, p = X[:3, 2], X[:3, 3]
        c = np.asarray(fruit["target"]["center"])
        v = c - p
        assert np.linalg.norm(v - (v @ z) * z) < 1e-3  # within 1 mm of the centre
        assert v @ z > 0
        # the TCP stops gripper length + radius + offset (16 + r - 1 cm) before the centre
        assert v @ z == pytest.approx(0.16 + fruit["target"]["radius"] - 0.01, abs=1e-3)


def _scene_with(tmp_path: Path, **changes) -> Path:
    doc = scene_document()
    doc.update(changes)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(
    "case, expect",
    [
        ("bad_yaml", "invalid YAML"),
        ("nan_target", "fruits[0].center[1]"),
        ("inside_trunk", "fruits[1].center"),
        ("unknown_arm", "ur99"),
        ("empty", "fruits"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, case, expect):
    scene = _scene_with(tmp_path)
    arm = "ur5e"
    extra: list[str] = []
    if case == "bad_yaml":
        scene.write_text("obstacles: [ {type: box\n")
    elif case == "nan_target":
        targets = tmp_path / "targets.json"
        targets.write_text('{"frame": "base", "fruits": [{"id": "x", "center": [0.5, NaN, 0.5]}]}')
        extra = ["--targets", str(targets)]
    elif case == "inside_trunk":
        fruits = scene_document()["fruits"][:1] + [
            {"id": "ghost", "kind": "apple", "center": [0.95, -0.35, 0.6], "radius": 0.04}
        ]
        scene = _scene_with(tmp_path, fruits=fruits)
    elif case == "unknown_arm":
        arm = "ur99"
    elif case == "empty":
        scene = _scene_with(tmp_path, fruits=[])
    proc = run_cli(
        "plan",
        "--arm",
        arm,
        "--scene",
        str(scene),
        "--out",
        str(tmp_path / "p.json"),
        "--no-progress",
        *extra,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert expect in lines[0]
    if case == "inside_trunk":
        assert "inside trunk" in lines[0]
    assert not (tmp_path / "p.json").exists()


def test_bench_recheck_passes_the_plan_and_catches_an_obstacle_on_its_path(planned):
    """The orchard bench's re-check (recheck_plan) finds the planned segments free, and the
    same plan fails it once a ball sits where the tool passes mid-transit."""
    from planning.picking.bench import recheck_plan
    from planning.scene import load_scene, sphere

    doc, _, scene_path = planned
    arm = load_arm(doc["arm"])
    scene = load_scene(scene_path)
    n, bad_verify, bad_collision, _ = recheck_plan(doc, scene, arm)
    assert n >= 4 * 2 and bad_verify == 0 and bad_collision == 0
    first = min((f for f in doc["fruits"] if f["status"] == "planned"), key=lambda f: f["order"])
    traj = Trajectory.from_dict(first["segments"][0])
    p_BT = arm.fk(traj.sample([0.5 * traj.duration]).q[0])[:3, 3]
    blocked = dataclasses.replace(scene, obstacles=[*scene.obstacles, sphere("pin", p_BT, 0.02)])
    _, _, bad_collision, _ = recheck_plan(doc, blocked, arm)
    assert bad_collision >= 1

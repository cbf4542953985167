"""``harvest-arm demo``: the whole chain runs, and what it writes is consistent.

Checks against independent facts: every target the plan lists came from the targets file,
located targets lie near a true fruit (the simulated camera's noise is millimetres), the plan
file re-verifies segment by segment, and the simulated arm ran it to the end.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM

from arm.model import load_arm
from planning.picking.recheck import verify_segment


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    proc = subprocess.run(
        [*HARVEST_ARM, "demo", "--out", str(out), "--fruits", "8", "--seed", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc


def _stops(out):
    return sorted(p for p in out.iterdir() if p.is_dir() and p.name.startswith("stop"))


def test_demo_writes_the_chain(demo):
    out, proc = demo
    for name in ("summary.json", "truth.yaml", "scene.png", "times.png"):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    truth = yaml.safe_load((out / "truth.yaml").read_text())["fruits"]
    true_centres = np.array([t["center"] for t in truth])
    stops = _stops(out)
    assert len(stops) == len(summary["stops"]) >= 1
    planned, errors = 0, []
    for k, folder in enumerate(stops):
        for name in ("plan.json", "targets.json", "scene.yaml", "execution.png", "view.html"):
            assert (folder / name).exists(), f"{folder.name}/{name}"
        plan = json.loads((folder / "plan.json").read_text())
        targets = json.loads((folder / "targets.json").read_text())["fruits"]
        # every target appears once in the plan, with a status
        assert sorted(f["id"] for f in plan["fruits"]) == sorted(t["id"] for t in targets)
        assert all(f["status"] for f in plan["fruits"])
        planned += plan["summary"]["planned"]
        # targets are in the stop's base frame: the world centre is p_WB + p_B
        p_WB = np.asarray(summary["stops"][k]["p_WB"])
        for t in targets:
            d = np.min(np.linalg.norm(true_centres - (p_WB + np.asarray(t["center"])), axis=1))
            status = next(f["status"] for f in plan["fruits"] if f["id"] == t["id"])
            if d > 0.03:
                assert status == "rejected"  # a false detection (low confidence)
            else:
                errors.append(d)
        assert summary["stops"][k]["execution"]["status"] == "completed"
    # real detections lie near a true fruit: depth noise 4 mm, 1 px at about 0.45 m
    assert errors and max(errors) < 0.02 and np.median(errors) < 0.008
    # every true fruit is accounted for once; picked ones were planned at some stop
    assert sorted(e["fruit"] for e in summary["fruits"]) == sorted(t["id"] for t in truth)
    assert summary["picked"] == sum(e["outcome"] == "picked" for e in summary["fruits"])
    assert 1 <= summary["picked"] <= planned
    # the demo shows the product working: most fruits of the generated tree are picked
    assert summary["picked"] >= 0.6 * len(truth)
    assert all(e.get("reason") for e in summary["fruits"] if e["outcome"] != "picked")
    assert "picked" in proc.stdout and "wrote" in proc.stdout


def test_demo_plan_segments_verify(demo):
    out, _ = demo
    arm = load_arm("ur5e")
    n = 0
    for folder in _stops(out):
        plan = json.loads((folder / "plan.json").read_text())
        for fruit in plan["fruits"]:
            for seg in fruit["segments"]:
                assert not verify_segment(seg, arm.limits), (fruit["id"], seg["name"])
                n += 1
    assert n >= 4


def test_times_by_stage_leave_only_the_gripper_dwell(demo):
    """times.png's split: each planned fruit's motion stages (joined segments split by their
    ``stages`` spans) sum to its segments' durations, and what is left of its arm time is the
    gripper's close + open time the plan's header states (the arm is still meanwhile)."""
    from planning.picking.demo_plots import STAGES, stage_times

    out, _ = demo
    checked = 0
    for folder in _stops(out):
        plan = json.loads((folder / "plan.json").read_text())
        dwell = plan["gripper"]["close_time_s"] + plan["gripper"]["open_time_s"]
        for fruit in (f for f in plan["fruits"] if f["status"] == "planned"):
            times = stage_times(fruit)
            assert set(times) <= set(STAGES), times
            total = sum(s["t"][-1] for s in fruit["segments"])
            assert sum(times.values()) == pytest.approx(total, abs=1e-9)
            assert fruit["motion_time_s"] - total == pytest.approx(dwell, abs=1e-6)
            assert fruit["reason"].startswith(f"{len(times) + 2} stages")  # + grasp, release
            checked += 1
    assert checked >= 1

"""``harvest-arm demo``: the whole chain runs, and what it writes is consistent.

Checks against independent facts: every target the plan lists came from the targets file,
located targets lie near a true fruit (the simulated camera's noise is millimetres), the plan
file re-verifies segment by segment, and the simulated arm ran it to the end.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml

from arm.model import load_arm
from arm.trajectory import Trajectory, verify_trajectory

pytestmark = pytest.mark.skipif(shutil.which("harvest-arm") is None, reason="no console script")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    proc = subprocess.run(
        ["harvest-arm", "demo", "--out", str(out), "--fruits", "14", "--seed", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_demo_writes_the_chain(demo):
    out, proc = demo
    for name in (
        "summary.json",
        "plan.json",
        "targets.json",
        "scene.yaml",
        "truth.yaml",
        "scene.png",
        "times.png",
        "execution.png",
    ):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    targets = json.loads((out / "targets.json").read_text())["fruits"]
    truth = yaml.safe_load((out / "truth.yaml").read_text())["fruits"]
    # every target appears once in the plan, with a status
    assert sorted(f["id"] for f in plan["fruits"]) == sorted(t["id"] for t in targets)
    assert all(f["status"] for f in plan["fruits"])
    assert summary["plan"]["planned"] >= 1
    # real detections are located within a centimetre of a true fruit; false ones are rejected
    true_centres = np.array([t["center"] for t in truth])
    for t in targets:
        d = np.min(np.linalg.norm(true_centres - np.asarray(t["center"]), axis=1))
        status = next(f["status"] for f in plan["fruits"] if f["id"] == t["id"])
        if d > 0.02:
            assert status == "rejected"  # a false detection (low confidence)
        else:
            assert d < 0.015
    assert summary["execution"]["status"] == "completed"
    assert "planned" in proc.stdout and "wrote" in proc.stdout


def test_demo_plan_segments_verify(demo):
    out, _ = demo
    plan = json.loads((out / "plan.json").read_text())
    arm = load_arm("ur5e")
    n = 0
    for fruit in plan["fruits"]:
        for seg in fruit["segments"]:
            traj = Trajectory.from_dict(seg)
            toppra = seg["name"] in ("transit", "place")
            assert verify_trajectory(traj, arm.limits, check_jerk=not toppra).ok
            n += 1
    assert n >= 4

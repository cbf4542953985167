"""``harvest-arm execute`` re-checks each holding segment with that segment's own held fruit.

A hand-built plan holds two fruits of different radii. The small fruit's retreat passes an
obstacle that its own sphere clears but the plan's (largest) held sphere would hit; the
premise is established with forward kinematics and sphere-sphere distances, independently of
the collision module. With per-segment ``held_radius`` the plan runs; without it (the rule for
plans that do not record one) the same segment is refused.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM

from arm.controller.demo_motion import quintic_duration, quintic_segment
from arm.controller.plan import plan_from_dict
from arm.errors import FileFormatError
from arm.model import load_arm
from arm.trajectory import concatenate
from planning.picking.gripper import Gripper
from planning.picking.plan_proof import held_sphere

ARM = load_arm("ur5e")
GRIP = Gripper()
BIG, SMALL = 0.05, 0.03  # [m] fruit radii
OBSTACLE_R = 0.01  # [m]
Q_MID = np.array([0.6, -1.2, 1.35, -1.75, -1.571, 0.6])


def _centre(radius: float) -> float:
    """Tool-z coordinate [m] of a held fruit of ``radius``: it rests against the point
    ``length + surface_offset`` in front of the TCP (the gripper's own geometry)."""
    return GRIP.length + GRIP.surface_offset + radius


def _obstacle() -> np.ndarray:
    """Obstacle centre: 2 cm beyond the small fruit along the tool axis at Q_MID, so the
    small sphere clears it by 1 cm and the big one overlaps it by 1 cm."""
    X = ARM.fk(Q_MID)
    return X[:3, :3] @ [0, 0, _centre(SMALL) + SMALL + 0.02] + X[:3, 3]


def _segment(q_a, q_b, *, name, attached, held_radius):
    traj = quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, ARM.limits, 0.5))
    seg = {"name": name, **traj.to_dict(rate_hz=100), "allowed": [], "attached": attached}
    if held_radius is not None:
        seg["held_radius"] = held_radius
    return seg, traj


def _plan(per_segment: bool):
    """Fruit ``big`` moves in from far away holding the big fruit; fruit ``small`` then
    retreats past the obstacle holding the small one."""
    q_far, q_a, q_b = Q_MID.copy(), Q_MID.copy(), Q_MID.copy()
    q_far[0] -= 1.0
    q_a[0] -= 0.25
    q_b[0] += 0.25
    big, t_big = _segment(
        q_far, q_a, name="retreat", attached=["big"], held_radius=BIG if per_segment else None
    )
    small, t_small = _segment(
        q_a, q_b, name="retreat", attached=["small"], held_radius=SMALL if per_segment else None
    )
    doc = {
        "arm": "ur5e",
        "gripper": {
            "body": GRIP.body(),
            "held": GRIP.held_fruit(BIG),  # the plan's one held sphere: the largest fruit
            "close_time_s": 0.1,
            "open_time_s": 0.1,
        },
        "fruits": [
            {"id": "big", "status": "planned", "order": 0, "segments": [big]},
            {"id": "small", "status": "planned", "order": 1, "segments": [small]},
        ],
    }
    return doc, t_big, t_small


def _gap(traj, radius: float) -> float:
    """Smallest distance [m] between the held sphere of ``radius`` and the obstacle over
    dense samples of ``traj`` (sphere-sphere: centre distance minus radii)."""
    p_obs = _obstacle()
    gaps = []
    for q in traj.sample(np.linspace(0, traj.duration, 801)).q:
        X = ARM.fk(q)
        c = X[:3, :3] @ [0, 0, _centre(radius)] + X[:3, 3]
        gaps.append(np.linalg.norm(c - p_obs) - radius - OBSTACLE_R)
    return float(min(gaps))


def test_held_sphere_resized_like_the_gripper_builds_it():
    for r in (0.02, 0.035, 0.05, 0.07):
        out = held_sphere(GRIP.held_fruit(BIG), r)
        assert np.allclose(out["center"], [0, 0, _centre(r)], atol=1e-12)
        assert out["radius"] == r


def test_plan_segments_read_their_held_radius():
    doc, _, _ = _plan(per_segment=True)
    plan = plan_from_dict(doc)
    assert [s.held_radius for s in plan.segments] == [BIG, SMALL]
    assert plan_from_dict(_plan(per_segment=False)[0]).segments[1].held_radius is None
    for bad in ("3 cm", -0.01, float("nan"), True):
        doc["fruits"][1]["segments"][0]["held_radius"] = bad
        with pytest.raises(FileFormatError, match=r"segments\[0\]\.held_radius"):
            plan_from_dict(doc)


def _scene(tmp_path):
    p = _obstacle()
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        f"obstacles:\n  - {{name: twig, type: sphere, center: [{p[0]}, {p[1]}, {p[2]}], "
        f"radius: {OBSTACLE_R}, contact: hard}}\n"  # a twig is soft by default: not here
    )
    return scene


def _execute(path):
    out = subprocess.run(
        [*HARVEST_ARM, "execute", str(path), "--mode", "kinematic", "--json"],
        capture_output=True,
        text=True,
        # a bound for a hang only: the first execute on a machine compiles the collision
        # proof's kernels (tens of seconds of CPU), which took over 120 s on a loaded one
        timeout=600,
    )
    return out, json.loads(out.stdout) if out.stdout.strip() else {}




def test_execute_checks_each_segment_with_its_own_held_fruit(tmp_path):
    scene = _scene(tmp_path)
    doc, t_big, t_small = _plan(per_segment=True)
    # the premise, from forward kinematics alone
    assert _gap(t_small, SMALL) == pytest.approx(0.01, abs=1e-3)
    assert _gap(t_small, BIG) < -0.005
    assert _gap(t_big, BIG) > 0.03
    for per_segment, code in ((True, 0), (False, 1)):
        doc = _plan(per_segment)[0]
        doc["scene"] = str(scene)
        path = tmp_path / f"plan_{per_segment}.json"
        path.write_text(json.dumps(doc))
        out, result = _execute(path)
        assert out.returncode == code, out.stdout + out.stderr
        status = {s["name"]: s["status"] for s in result["segments"]}
        assert status["big/retreat"] == "completed"
        if per_segment:
            assert status["small/retreat"] == "completed"
        else:
            assert status["small/retreat"] == "refused"
            assert "collision" in result["segments"][1]["reason"]


def test_joined_stages_are_checked_each_with_its_own_held_fruit(tmp_path):
    """One segment of two joined stages (holding the big fruit, then the small one past the
    obstacle): checked span by span it runs; with the small span given the big radius, or
    with no spans (the segment's rules: the plan's one held sphere), it is refused, and the
    refusal points into the small fruit's span."""
    scene = _scene(tmp_path)
    doc, t_big, t_small = _plan(per_segment=True)
    joined = concatenate([t_big, t_small])
    t1, t2 = t_big.duration, joined.duration
    seg = {"name": "retreat+retreat", **joined.to_dict(rate_hz=100)}
    seg.update(allowed=[], attached=["big", "small"])
    spans = [
        {"name": "retreat", "t": [0.0, t1], "allowed": [], "attached": ["big"]},
        {"name": "retreat", "t": [t1, t2], "allowed": [], "attached": ["small"]},
    ]
    doc["scene"] = str(scene)
    doc["fruits"] = [{"id": "both", "status": "planned", "order": 0, "segments": [seg]}]
    cases = (("own", BIG, SMALL, 0), ("big", BIG, BIG, 1), ("none", None, None, 1))
    for label, r_a, r_b, code in cases:
        spans[0]["held_radius"], spans[1]["held_radius"] = r_a, r_b
        seg["stages"] = spans if r_a is not None else None
        path = tmp_path / f"joined_{label}.json"
        path.write_text(json.dumps(doc))
        out, result = _execute(path)
        assert out.returncode == code, (label, out.stdout + out.stderr)
        if code:
            reason = result["segments"][0]["reason"]
            assert "collision" in reason
            # the failing span is named with its times: the small fruit's (or, without
            # spans, the whole segment, whose proof fails after the big fruit's part)
            start, end = (float(v) for v in reason.split("[")[1].split("]")[0].split(","))
            if label == "big":
                assert start == pytest.approx(t1, abs=1e-3) and end == pytest.approx(t2, abs=1e-3)
            else:
                assert start == 0.0 and end == pytest.approx(t2, abs=1e-3)
                chord = int(reason.split("segment ")[-1].split(":")[0])
                assert chord * 0.01 > t1 - 0.05  # the chord that fails lies in the small span

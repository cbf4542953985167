"""A fruit resting against a hard branch is picked from its free side, the branch untouched.

The references are closed-form geometry computed here from forward kinematics and the plan
file's own gripper geometry: segment-to-segment distances between the gripper body's axis
and the branch's, and point-to-segment distances of the held fruit's centre to the branch
axis. Nothing is taken from the collision module.
"""

from __future__ import annotations

import numpy as np
import pytest

from arm.model import load_arm
from planning.collision.soft import shrinks
from planning.picking.checking import MIN_CLEARANCE
from planning.picking.plan_io import plan_document
from planning.picking.planner import plan_fruits
from planning.picking.recheck import stage_spans
from planning.scene import scene_from_dict

ARM = load_arm("ur5e")
C = np.array([0.55, 0.15, 0.35])  # the fruit's centre [m], in front of the arm
R = 0.04
BRANCH_R = 0.02
GAP = 3e-4  # the fruit's surface 0.3 mm from the branch's: under MIN_CLEARANCE


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [m] of points p (N, 3) to the segment a-b."""
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _segment_segment(a0, a1, b0, b1, n: int = 4001) -> float:
    """Distance [m] between segments a0-a1 and b0-b1 (a dense walk along the first, each
    point's distance to the second in closed form; error under 1e-7 m for these lengths)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(_point_segment(a0 + s * (a1 - a0), b0, b1).min())


def _scene(side: np.ndarray) -> dict:
    """The fruit with a horizontal 4 cm branch (hard) touching it, GAP away, on ``side``."""
    u = side / np.linalg.norm(side)
    axis = np.cross(u, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    p = C + (R + BRANCH_R + GAP) * u
    return {
        "obstacles": [
            {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3},
            {
                "name": "branch0",
                "type": "capsule",
                "radius": BRANCH_R,
                "from": (p - 0.3 * axis).tolist(),
                "to": (p + 0.3 * axis).tolist(),
            },
        ],
        "fruits": [{"id": "a", "kind": "apple", "center": C.tolist(), "radius": R}],
    }


def _branch(doc: dict) -> tuple[np.ndarray, np.ndarray]:
    entry = doc["obstacles"][1]
    return np.asarray(entry["from"]), np.asarray(entry["to"])


def test_fruit_resting_on_a_branch_is_planned_from_the_free_side():
    # the branch behind the fruit as the arm sees it (and a little to one side)
    doc = _scene(np.array([1.0, 0.3, 0.0]))
    scene = scene_from_dict(doc)
    assert {o.name: o.contact for o in scene.obstacles}["branch0"] == "hard"
    plan, context = plan_fruits(ARM, scene)
    (f,) = plan.fruits
    assert f.status == "planned", f.reason
    plan_doc = plan_document(
        plan, arm="ur5e", scene=None, gripper=context.gripper, held_radius=context.held_radius
    )
    (entry,) = plan_doc["fruits"]
    body, held = plan_doc["gripper"]["body"], plan_doc["gripper"]["held"]
    b0, b1 = _branch(doc)
    fingers = held["center"][2] - held["radius"]  # the held sphere's innermost point, on T's z
    motions = [m for seg in entry["segments"] for m in stage_spans(seg)]
    spans = [span for span, _ in motions]
    names = [s.name for s in spans]
    assert "approach" in names and "detach" in names
    # the held fruit's sphere is the fruit's own, smaller by the clearance it lacks
    holding = [s for s in spans if s.attached]
    assert holding
    for s in holding:
        assert s.held_radius == pytest.approx(R - (MIN_CLEARANCE - GAP) - 2e-4, abs=1e-9)
    # the grasp: where the approach ends (the gripper closes at the end of its segment)
    approach = next(traj for span, traj in motions if span.name == "approach")
    X = ARM.fk(approach.q_end)
    # the fruit is approached from its free side: the approach axis points at the branch's
    # side of the fruit (so the pull back moves it away)
    a = X[:3, 2]
    centre = X[:3, :3] @ [0.0, 0.0, fingers + R] + X[:3, 3]
    assert np.linalg.norm(centre - C) < 1e-4  # the full-size held fruit is the fruit
    s = np.clip((C - b0) @ (b1 - b0) / ((b1 - b0) @ (b1 - b0)), 0.0, 1.0)
    toward = b0 + s * (b1 - b0) - C
    assert a @ toward > 0.0
    # the gripper body keeps MIN_CLEARANCE from the branch at the grasp (closed form)
    e0 = X[:3, :3] @ body["from"] + X[:3, 3]
    e1 = X[:3, :3] @ body["to"] + X[:3, 3]
    assert _segment_segment(e0, e1, b0, b1) - body["radius"] - BRANCH_R >= MIN_CLEARANCE
    # along every motion after the grasp the real fruit (full radius) never comes nearer
    # the branch than it rested, and the gripper body never within MIN_CLEARANCE of it
    for span, traj in motions:
        if span.name in ("transit", "approach"):
            continue
        Q = traj.sample(np.linspace(0.0, traj.duration, 200)).q
        X_BT = np.array([ARM.fk(q) for q in Q])
        if span.attached:
            p = np.einsum("nij,j->ni", X_BT[:, :3, :3], [0.0, 0.0, fingers + R]) + X_BT[:, :3, 3]
            gap = _point_segment(p, b0, b1) - R - BRANCH_R
            assert gap.min() >= GAP - 1e-6, span.name
        for X_k in X_BT[::10]:
            e0 = X_k[:3, :3] @ body["from"] + X_k[:3, 3]
            e1 = X_k[:3, :3] @ body["to"] + X_k[:3, 3]
            clear = _segment_segment(e0, e1, b0, b1, 801) - body["radius"] - BRANCH_R
            assert clear >= MIN_CLEARANCE - 1e-6, span.name


def test_fruit_resting_on_a_branch_between_it_and_the_arm_is_refused_naming_it():
    # the branch on the arm's side: every approach from the arm would drag the fruit along it
    # or push the gripper through it
    plan, _ = plan_fruits(ARM, scene_from_dict(_scene(np.array([-1.0, -0.3, 0.0]))))
    (f,) = plan.fruits
    assert f.status == "in_collision"
    assert "branch0 (hard)" in f.reason


def test_leaf_erosion_spends_the_depth_budget_on_the_thin_side_first():
    # a 6 x 6 cm leaf 4 mm thick: every point within 5 cm of its centre, so it erodes to a
    # point; the equal split of earlier versions (d / sqrt(3) off each half extent) kept a
    # 1.1 cm square plate a fruit could not be pushed through
    cut = shrinks(np.array([0.03, 0.03, 0.002]), 0.05)
    assert np.allclose(cut, [0.03, 0.03, 0.002])
    # a 9 x 9 cm leaf: its corners end exactly d from the eroded plate (the budget all used)
    half = np.array([0.045, 0.045, 0.002])
    cut = shrinks(half, 0.05)
    assert np.linalg.norm(cut) == pytest.approx(0.05)
    assert cut[2] == pytest.approx(0.002) and cut[0] == pytest.approx(cut[1])
    # thick boxes keep the equal split
    assert np.allclose(shrinks(np.array([0.1, 0.2, 0.3]), 0.03), 0.03 / np.sqrt(3))

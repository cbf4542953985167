"""A small scene and a plan JSON in DESIGN.md's format for the viewer tests.

The plan is built from quintic trajectories (not by the planner, so the tests run in
seconds): ``apple0`` planned (a joined ``transit+approach`` with stages, a grasp, a detach and
a place holding it, a release), ``apple1`` unreachable and ``apple2`` in collision, each with a
reason. The arm starts at the scene's ``home`` and ends at the bin, so the TCP moves between
the two ends of the timeline.
"""

from __future__ import annotations

import numpy as np

from arm.model import load_arm
from arm.trajectory.profiles import plan_profile

Q_HOME = [0.0, -1.9, 1.9, -1.6, -1.57, 0.0]
Q_PRE = [0.35, -1.2, 1.5, -1.9, -1.57, 0.3]
Q_GRASP = [0.35, -1.1, 1.35, -1.85, -1.57, 0.3]
Q_BIN = [3.0, -1.3, 1.6, -1.9, -1.57, 0.0]
REASON_1 = "pre_grasp_ik: no IK: 0.31 m beyond reach"
REASON_2 = "every approach blocked by branch1"


def scene_dict() -> dict:
    """A scene YAML mapping: one obstacle of each type and three fruits."""
    arm = load_arm("ur5e")
    p_grasp = arm.fk(np.array(Q_GRASP))
    # apple0 sits 4 cm beyond the TCP at the grasp, on the tool axis
    center = (p_grasp @ np.array([0.0, 0.0, 0.04, 1.0]))[:3]
    return {
        "name": "view-case",
        "obstacles": [
            {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.6},
            {"name": "trunk", "type": "cylinder", "radius": 0.08, "length": 1.8,
             "xyz": [1.2, 0.0, 0.3], "rpy": [0, 0, 0]},
            {"name": "branch1", "type": "capsule", "from": [1.2, 0.0, 0.5],
             "to": [0.8, 0.5, 0.9], "radius": 0.03},
            {"name": "wire", "type": "wire", "from": [1.0, -1.0, 0.2], "to": [1.0, 1.0, 0.2],
             "radius": 0.004},
            {"name": "leaf", "type": "box", "size": [0.06, 0.04, 0.01],
             "xyz": [0.9, 0.3, 0.8], "rpy": [0.2, 0.1, 0.0]},
            {"name": "stone", "type": "sphere", "center": [0.6, -0.8, -0.5], "radius": 0.1},
        ],
        "fruits": [
            {"id": "apple0", "kind": "apple", "center": center.round(6).tolist(), "radius": 0.04},
            {"id": "apple1", "kind": "apple", "center": [1.5, 0.6, 1.2], "radius": 0.04},
            {"id": "apple2", "kind": "apple", "center": [0.95, 0.42, 0.82], "radius": 0.04},
        ],
        "home": Q_HOME,
    }  # fmt: skip


def _traj(*qs, arm) -> dict:
    result = plan_profile("quintic", np.array(qs, dtype=float), arm.limits)
    assert result.ok, result.report
    return result.trajectory.to_dict()


def plan_dict(scene: dict) -> dict:
    """A plan mapping (as ``harvest-arm plan`` writes) for :func:`scene_dict`'s scene."""
    arm = load_arm("ur5e")
    fruits = {f["id"]: f for f in scene["fruits"]}
    transit = _traj(Q_HOME, Q_PRE, arm=arm)
    approach = _traj(Q_PRE, Q_GRASP, arm=arm)
    t_transit = transit["t"][-1]
    joined = {
        "name": "transit+approach",
        "t": transit["t"] + [t_transit + t for t in approach["t"][1:]],
        "q": transit["q"] + approach["q"][1:],
        "qd": transit["qd"] + approach["qd"][1:],
        "qdd": transit["qdd"] + approach["qdd"][1:],
        "gripper": "close",
        "allowed": ["fruit:apple0"],
        "attached": [],
        "stages": [
            {"name": "transit", "t": [0.0, t_transit], "allowed": [], "attached": []},
            {"name": "approach", "t": [t_transit, t_transit + approach["t"][-1]],
             "allowed": ["fruit:apple0"], "attached": []},
        ],
    }  # fmt: skip
    detach = {"name": "detach", **_traj(Q_GRASP, Q_PRE, arm=arm), "attached": ["apple0"]}
    place = {
        "name": "place",
        **_traj(Q_PRE, Q_BIN, arm=arm),
        "attached": ["apple0"],
        "gripper": "open",
    }

    def entry(fid, status, reason, order, segments):
        f = fruits[fid]
        return {
            "id": fid,
            "kind": "apple",
            "status": status,
            "reason": reason,
            "order": order,
            "target": {"id": fid, "kind": "apple", "center": f["center"], "radius": f["radius"]},
            "segments": segments,
        }

    return {
        "arm": "ur5e",
        "scene": "scene.yaml",
        "fruits_from": "scene",
        "start": Q_HOME,
        "fruits": [
            entry("apple0", "planned", "3 segments", 0, [joined, detach, place]),
            entry("apple1", "unreachable", REASON_1, None, []),
            entry("apple2", "in_collision", REASON_2, None, []),
        ],
        "summary": {"planned": 1, "not_planned": 2},
        "gripper": {
            "name": "soft-finger gripper",
            "body": {"name": "gripper", "type": "capsule", "frame": "tcp",
                     "from": [0, 0, 0.035], "to": [0, 0, 0.115], "radius": 0.035},
            "close_time_s": 0.25,
            "open_time_s": 0.2,
        },
    }  # fmt: skip


def last_q(plan: dict) -> np.ndarray:
    """The joints at the very end of the plan (last segment of the last fruit picked)."""
    picked = [f for f in plan["fruits"] if f["status"] == "planned" and f["segments"]]
    last = max(picked, key=lambda f: f["order"])
    return np.array(last["segments"][-1]["q"][-1])


def plan_duration(plan: dict) -> float:
    """Sum of segment durations plus gripper times, from the JSON alone [s]."""
    total = 0.0
    for f in plan["fruits"]:
        if f["status"] != "planned":
            continue
        for s in f["segments"]:
            total += s["t"][-1] - s["t"][0]
            if s.get("gripper"):
                total += plan["gripper"][f"{s['gripper']}_time_s"]
    return total

"""Approach lines screened by their swept corridor, and a fruit that only a dense search of
approach lines reaches past a branch.

References are closed-form geometry computed here: point-to-segment and segment-to-segment
distances between the axes of the gripper body, the held-fruit sphere's path and the capsule
branches (their radii added), nothing taken from the collision module.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arm.model import load_arm
from planning.picking import stages
from planning.picking.context import PickContext
from planning.picking.corridor import CORRIDOR_MARGIN, Corridors
from planning.picking.grasps import round_fruit_grasps
from planning.picking.gripper import Gripper
from planning.picking.orchard import orchard_scene
from planning.picking.planner import plan_fruits
from planning.scene import scene_from_dict

ARM = load_arm("ur5e")


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [m] of points p (N, 3) to the segment a-b."""
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _segment_segment(a0, a1, b0, b1, n: int = 2001) -> float:
    """Distance [m] between segments a0-a1 and b0-b1 (a dense walk along the first, each
    point's distance to the second in closed form; error under 1e-7 m here)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(_point_segment(a0 + s * (a1 - a0), b0, b1).min())


def _ends(p) -> tuple[np.ndarray, np.ndarray]:
    """The axis end points [m] (3,) of a capsule primitive."""
    half = 0.5 * p.length * p.X_BO[:3, 2]
    return p.X_BO[:3, 3] - half, p.X_BO[:3, 3] + half


def test_corridor_matches_closed_form_sweeps():
    """For 240 approach lines around a fruit beside a hard branch and a soft neighbour (2 cm
    budget), the corridor test says free exactly when the gripper's and the held sphere's
    swept capsules keep CORRIDOR_MARGIN from the branch and from the neighbour shrunk by its
    budget."""
    c, r = np.array([0.55, 0.15, 0.35]), 0.04
    doc = {
        "obstacles": [
            {
                "name": "branch0",
                "type": "capsule",
                "radius": 0.02,
                "from": [0.45, 0.0, 0.40],
                "to": [0.45, 0.30, 0.40],
            },  # fmt: skip
        ],
        "fruits": [
            {"id": "a", "kind": "apple", "center": c.tolist(), "radius": r},
            {"id": "b", "kind": "apple", "center": [0.47, 0.24, 0.30], "radius": 0.04},
        ],
    }
    scene = scene_from_dict(doc)
    gripper = Gripper()
    context = PickContext(ARM, scene, gripper)
    corridors = Corridors(context, "a")
    branch = scene.obstacles[0]
    b0, b1 = _ends(branch)
    z_from, z_to = gripper.body()["from"][2], gripper.body()["to"][2]
    z_held = gripper.held_fruit(r)["center"][2]
    nb, rb = np.array(doc["fruits"][1]["center"]), 0.04 - 0.02  # the neighbour, eroded
    cands = round_fruit_grasps(
        c, r, gripper, nominal=np.array([1.0, 0.3, -0.1]) / np.linalg.norm([1.0, 0.3, -0.1]),
        half_angle=np.radians(85), n_directions=120, n_rolls=2, standoff=0.1,
    )  # fmt: skip
    free_count = compared = 0
    for cand in cands:
        p0, p1, z = cand.X_BT_pre[:3, 3], cand.X_BT[:3, 3], cand.X_BT[:3, 2]
        g0, g1 = p0 + z_from * z, p1 + z_to * z
        h0, h1 = p0 + z_held * z, p1 + z_held * z
        gaps = [
            _segment_segment(g0, g1, b0, b1) - branch.radius - gripper.radius,
            _segment_segment(h0, h1, b0, b1) - branch.radius - r,
            float(_point_segment(nb[None], g0, g1)[0]) - rb - gripper.radius,
            float(_point_segment(nb[None], h0, h1)[0]) - rb - r,
        ]
        if min(abs(g - CORRIDOR_MARGIN) for g in gaps) < 1e-4:
            continue  # too near the boundary for the reference's accuracy
        compared += 1
        expected = min(gaps) > CORRIDOR_MARGIN
        free_count += expected
        assert corridors.free(cand) == expected, (cand.direction, gaps)
    assert compared > 200 and 0 < free_count < compared  # both outcomes were exercised


def _line_under_branch(gap: float):
    """(context, candidate, closed-form gap [m]): a fruit approached along +x under a hard
    branch (a capsule across the line, parallel to y) whose surface is ``gap`` above the
    held sphere's swept capsule (the branch's axis over the middle of the sweep)."""
    from types import SimpleNamespace

    from planning.picking.grasps import frame_from_axes

    c, r, rb = np.array([0.6, 0.0, 0.4]), 0.04, 0.015
    a = np.array([1.0, 0.0, 0.0])
    z_branch = c[2] + r + rb + gap
    doc = {
        "obstacles": [
            {
                "name": "branch0",
                "type": "capsule",
                "radius": rb,
                "from": [c[0] - 0.05, -0.2, z_branch],
                "to": [c[0] - 0.05, 0.2, z_branch],
            },
        ],  # fmt: skip
        "fruits": [{"id": "a", "kind": "apple", "center": c.tolist(), "radius": r}],
    }
    scene = scene_from_dict(doc)
    gripper = Gripper()
    context = PickContext(ARM, scene, gripper)
    p_BT = c - (r + gripper.surface_offset) * a - gripper.reach * a
    X_BT = frame_from_axes(a, np.array([0.0, 1.0, 0.0]), p_BT)
    X_pre = X_BT.copy()
    X_pre[:3, 3] = p_BT - 0.1 * a
    # the reference: the held sphere's centre sweeps c - 0.1 a -> c (radius r), the
    # gripper body (radius 0.035 < r) on the same axis behind it
    z_held = gripper.held_fruit(r)["center"][2]
    h0, h1 = X_pre[:3, 3] + z_held * a, X_BT[:3, 3] + z_held * a
    b0, b1 = np.array(doc["obstacles"][0]["from"]), np.array(doc["obstacles"][0]["to"])
    closed = _segment_segment(h0, h1, b0, b1) - rb - r
    return context, SimpleNamespace(X_BT=X_BT, X_BT_pre=X_pre), closed


@pytest.mark.parametrize("gap", [0.0005, 0.0009, 0.0011, 0.0015, 0.005])
def test_corridor_keeps_its_margin_from_a_branch(gap):
    """A line whose held-fruit sweep passes a hard branch closer than CORRIDOR_MARGIN (1 mm)
    is refused, a line farther from it is free (the gap measured in closed form); without
    the margin the 0.5 mm line was free (bench orchard seed 11 apple11: the lines
    the dense search kept grazed branch7, and the certified approach of each then failed on
    it; with the margin a line clear of it is kept and the fruit is planned)."""
    context, cand, closed = _line_under_branch(gap)
    assert abs(closed - gap) < 1e-6  # the scene is what the reference says
    assert Corridors(context, "a").free(cand) == (closed > CORRIDOR_MARGIN)
    assert Corridors(context, "a", margin=0.0).free(cand)


def _near_fruit(seed: int, fruit_id: str, radius: float):
    """Orchard scene ``seed`` cut down to one fruit and the obstacles near it."""
    scene = orchard_scene(seed, trees=3, fruits=72, canopy="orchard")
    fruit = next(f for f in scene.fruits if f.id == fruit_id)
    near = [
        o
        for o in scene.obstacles
        if o.type == "plane"
        or np.linalg.norm(o.center - fruit.center) < radius + o.bounding_radius()
    ]
    return dataclasses.replace(scene, obstacles=near, fruits=[fruit])


def test_fruit_against_branch_planned_by_the_dense_line_search(monkeypatch):
    """Bench orchard seed 1 apple10 (against a branch): every one of the 6 + 12 approach
    lines the planner tried before meets branch5 with the held fruit's corridor; the dense,
    corridor-screened search finds a free one. The planned approach keeps the gripper body
    and the held sphere clear of every hard capsule (closed form, every 1 ms)."""
    scene = _near_fruit(1, "apple10", 0.35)
    monkeypatch.setitem(stages.Approach.__init__.__kwdefaults__, "dense", 0)
    plan, _ = plan_fruits(ARM, scene, strict=False)
    assert plan.fruits[0].status == "in_collision"
    assert "branch5 (hard)" in plan.fruits[0].reason
    monkeypatch.undo()

    plan, context = plan_fruits(ARM, scene, strict=False)
    fruit = plan.fruits[0]
    assert fruit.status == "planned", fruit.reason
    approach = next(s for s in fruit.segments if s.name == "approach")
    traj = approach.trajectory
    Q = traj.sample(traj.sample_times(1000.0)).q
    g = context.gripper
    z_from, z_to = g.body()["from"][2], g.body()["to"][2]
    radius = approach.held_radius
    z_held = g.held_fruit(radius)["center"][2]
    hard = [o for o in scene.obstacles if o.type == "capsule" and not o.soft]
    assert any(o.name == "branch5" for o in hard)
    worst = np.inf
    for q in Q[:: max(1, len(Q) // 400)]:
        X = ARM.fk(q)
        p, z = X[:3, 3], X[:3, 2]
        for o in hard:
            a, b = _ends(o)
            body = _segment_segment(p + z_from * z, p + z_to * z, a, b, n=201)
            held = float(_point_segment((p + z_held * z)[None], a, b)[0])
            worst = min(worst, body - o.radius - g.radius, held - o.radius - radius)
    assert worst > 0, worst


if __name__ == "__main__":
    pytest.main([__file__, "-q"])

"""Library-level picking behaviour: one bad fruit never stops the others, view planning,
grape stem cuts, and statuses without the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput
from arm.model import load_arm
from hand_eye.frames import invert
from planning.picking import GRAPE_CUTTER, plan_fruits
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.stages import Approach
from planning.picking.view import plan_view
from planning.scene import Fruit, Scene, Stem, capsule, cylinder, plane


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def small_scene(extra=()):
    X = np.eye(4)
    X[:3, 3] = [0.95, -0.35, 0.5]
    fruits = [
        Fruit("a", "apple", np.array([0.55, 0.35, 0.55]), 0.04),
        Fruit("b", "apple", np.array([0.45, -0.1, 0.75]), 0.04),
        *extra,
    ]
    return Scene([plane("ground", [0, 0, 1], -0.3), cylinder("trunk", 0.08, 1.6, X)], fruits)


def test_a_stage_raising_fails_only_that_fruit(arm, monkeypatch):
    original = Approach.run

    def flaky(self, context, state):
        if self.fruit.id == "a":
            raise RuntimeError("simulated planner crash")
        return original(self, context, state)

    monkeypatch.setattr(Approach, "run", flaky)
    plan, _ = plan_fruits(arm, small_scene())
    status = {f.fruit.id: f for f in plan.fruits}
    assert status["a"].status == "failed"
    assert "simulated planner crash" in status["a"].reason
    assert status["b"].status == "planned"


def test_fruit_inside_trunk_is_bad_input_or_rejected_when_lenient(arm):
    ghost = Fruit("ghost", "apple", np.array([0.95, -0.35, 0.6]), 0.04)
    with pytest.raises(InvalidInput, match=r"fruits\[2\]\.center.*inside trunk"):
        plan_fruits(arm, small_scene([ghost]))
    plan, _ = plan_fruits(arm, small_scene([ghost]), strict=False)
    status = {f.fruit.id: f for f in plan.fruits}
    assert [f.fruit.id for f in plan.fruits] == ["a", "b", "ghost"]
    assert status["ghost"].status == "rejected" and "inside trunk" in status["ghost"].reason
    assert status["a"].status == status["b"].status == "planned"


def test_view_looks_at_the_target_from_the_distance(arm):
    scene = small_scene()
    context = PickContext(arm, scene, Gripper())
    X_TC = np.eye(4)
    X_TC[:3, 3] = [0.0, -0.06, 0.04]
    target = np.array([0.6, 0.1, 0.6])
    view = plan_view(context, target, X_TC=X_TC, distance=0.45, depth_range=(0.2, 3.0))
    assert view is not None
    X_BC = arm.fk(view.q) @ X_TC  # the camera where the arm actually puts it
    assert np.allclose(X_BC, view.X_BC, atol=1e-9)
    p_C = invert(X_BC) @ np.append(target, 1.0)
    assert np.allclose(p_C[:2], 0.0, atol=1e-9)  # on the optical axis
    assert p_C[2] == pytest.approx(0.45, abs=1e-9)
    assert X_BC[2, 1] < 0  # image y points down
    assert not context.free_checker().in_collision(view.q)
    with pytest.raises(InvalidInput, match="depth range"):
        plan_view(context, target, X_TC=X_TC, distance=0.1, depth_range=(0.2, 3.0))


def test_grape_is_cut_at_the_stem_with_the_blade_across_it(arm):
    point = np.array([0.55, 0.1, 0.75])
    grape = Fruit(
        "g",
        "grape",
        point - np.array([0, 0, 0.1]),
        0.06,
        stem=Stem(point, np.array([0.0, 0.0, 1.0])),
    )
    wire = capsule("wire", [0.62, -1.0, 0.8], [0.62, 1.0, 0.8], 0.003)
    scene = Scene([plane("ground", [0, 0, 1], -0.3), wire], [grape])
    plan, context = plan_fruits(arm, scene)
    assert context.gripper is GRAPE_CUTTER
    (f,) = plan.fruits
    assert f.status == "planned", f.reason
    approach = next(s for s in f.segments if s.name == "approach")
    X_BT = arm.fk(approach.trajectory.q_end)
    X_BG = X_BT @ GRAPE_CUTTER.X_TG
    assert np.linalg.norm(X_BG[:3, 3] - point) < 1e-3  # the blade at the cut point
    assert abs(X_BG[:3, 1] @ [0, 0, 1]) > 1 - 1e-6  # blade plane across the stem
    assert abs(X_BG[:3, 2] @ [0, 0, 1]) < 1e-6


def test_empty_fruit_list_is_bad_input(arm):
    with pytest.raises(InvalidInput, match="fruits"):
        plan_fruits(arm, Scene([], []))


def test_low_confidence_fruit_is_rejected_but_stays_an_obstacle(arm):
    """`harvest-arm execute` re-checks plans against the scene file, which holds every fruit:
    a fruit rejected for its confidence must stay a collision sphere for the planner too."""
    unsure = Fruit("unsure", "apple", np.array([0.5, 0.1, 0.65]), 0.05, confidence=0.2)
    plan, context = plan_fruits(arm, small_scene([unsure]))
    status = {f.fruit.id: f for f in plan.fruits}
    assert status["unsure"].status == "rejected" and "confidence 0.20" in status["unsure"].reason
    assert "unsure" in {f.id for f in context.scene.fruits}

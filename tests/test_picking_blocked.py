"""A reachable fruit whose every sampled approach is blocked gets a dense search of the cone."""

from __future__ import annotations

import pytest

from arm.errors import InvalidInput
from arm.model import load_arm
from planning.picking.bench import BenchOptions, pickable
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.options import PickOptions
from planning.picking.orchard import orchard_scene
from planning.picking.planner import plan_fruits


def test_a_gap_between_the_wide_samples_is_found():
    # bench orchard seed 29's apple14: behind branch6 for all 48 x 2 wide-cone candidates,
    # free through a gap the exhaustive search (the bench's definition of pickable) finds
    arm = load_arm("ur5e")
    scene = orchard_scene(29, trees=3, fruits=72)
    fruit = next(f for f in scene.fruits if f.id == "apple14")
    probe = PickContext(arm, scene, Gripper(), PickOptions())
    assert pickable(probe, fruit, BenchOptions())
    sparse, _ = plan_fruits(arm, scene, [fruit], options=PickOptions(blocked_directions=0))
    assert sparse.fruits[0].status == "in_collision"
    assert "every approach blocked by branch6" in sparse.fruits[0].reason
    dense, _ = plan_fruits(arm, scene, [fruit], options=PickOptions())
    assert dense.fruits[0].status == "planned", dense.fruits[0].reason


@pytest.mark.parametrize("name", ["wide_directions", "blocked_directions", "blocked_rolls"])
def test_negative_candidate_counts_are_refused(name):
    with pytest.raises(InvalidInput, match=f"options.{name}: got -1"):
        PickOptions(**{name: -1})
